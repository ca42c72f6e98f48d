#!/bin/bash
# Merges the shards written by sweep.sbatch into one result, after the whole array:
#
#   sbatch --dependency=afterok:<array job id> deploy/slurm/merge.sbatch
#
# Settings: the #SBATCH lines and the defaults below (or sbatch --export=ALL,OUT=...).
# OUT must be the OUT of sweep.sbatch.
#
#SBATCH --job-name=cobot-sweep-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
#SBATCH --output=cobot-sweep-merge-%j.out

BIN=${COBOT_TRACK_BIN:-target/release/cobot-track}  # the cobot-track binary
OUT=${OUT:-sweep-shards}                            # the shard folders OUT/0, OUT/1, ...
MERGED=${MERGED:-sweep-result}                      # where the merged result goes

set -euo pipefail
# Every complete shard folder (holding shard.json) is passed on; cobot-track checks that
# they belong to one sweep and names the shards that are missing.
shards=()
for f in "$OUT"/*/shard.json; do
    [[ -f $f ]] && shards+=("${f%/shard.json}")
done
if (( ${#shards[@]} == 0 )); then
    echo "no complete shard in $OUT" >&2
    exit 1
fi
echo "$(date -Is) merging ${#shards[@]} shards of $OUT into $MERGED"
exec "$BIN" sweep-merge "${shards[@]}" --out "$MERGED"
