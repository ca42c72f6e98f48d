#!/bin/bash
# One shard of a cobot-track Monte-Carlo sweep per Slurm array task.
#
#   cd <repository>                           # relative paths below start here
#   sbatch deploy/slurm/sweep.sbatch          # prints "Submitted batch job <A>"
#   sbatch --dependency=afterok:<A> deploy/slurm/merge.sbatch
#
# Settings: the #SBATCH lines and the defaults below. Any of them can be given at
# submission instead, e.g.
#   sbatch --array=0-63 --cpus-per-task=8 \
#          --export=ALL,SHARDS=64,SAMPLES=1000000,OUT=big-shards deploy/slurm/sweep.sbatch
# Keep --array=0-(SHARDS-1) and SHARDS in step.
#
#SBATCH --job-name=cobot-sweep
#SBATCH --array=0-15
#SBATCH --cpus-per-task=4
#SBATCH --time=04:00:00
#SBATCH --output=cobot-sweep-%A_%a.out
#SBATCH --open-mode=append
#SBATCH --requeue
#SBATCH --signal=B:USR1@300

BIN=${COBOT_TRACK_BIN:-target/release/cobot-track}  # the cobot-track binary
SCENARIO=${SCENARIO:-scenarios/paper_sweep.toml}    # a scenario with a [sweep] table
SAMPLES=${SAMPLES:-100000}                          # sampled plants over all shards
SHARDS=${SHARDS:-16}                                # = number of array tasks
OUT=${OUT:-sweep-shards}                            # shard I is written to OUT/I
THREADS=${THREADS:-${SLURM_CPUS_PER_TASK:-1}}       # worker threads per shard

# What happens on interruption:
# - scancel, preemption or `scontrol requeue` send SIGTERM: cobot-track finishes the
#   samples in flight, writes OUT/I.checkpoint.json and exits 130.
# - 300 s before the time limit Slurm sends SIGUSR1 to this script (--signal above); it
#   stops cobot-track the same way and requeues the task.
# - A task that starts while its checkpoint exists (requeued, or resubmitted with
#   `sbatch --array=I ...`) continues with --resume; the result is the same bit for bit.
# - A task whose shard is already complete (requeued or resubmitted) does nothing, when the
#   shard is of this very sweep; cobot-track (--keep-current) compares the shard's
#   fingerprint with the scenario and recomputes a stale shard or checkpoint (a resubmitted
#   job with a changed scenario, model or sweep table), saying which and what changed.
set -uo pipefail

task=${SLURM_ARRAY_TASK_ID:?submit this file as an array job (sbatch --array=0-N)}
restarts=${SLURM_RESTART_COUNT:-0}
if ! [[ $SHARDS =~ ^[0-9]+$ ]] || (( task >= SHARDS )); then
    echo "array task $task does not fit SHARDS=$SHARDS (use --array=0-$((SHARDS - 1)))" >&2
    exit 2
fi
dir="$OUT/$task"
checkpoint="$dir.checkpoint.json"
echo "$(date -Is) task $task/$SHARDS (job ${SLURM_JOB_ID:-?}, restart $restarts) on $(hostname -s)"

args=(sweep "$SCENARIO" --samples "$SAMPLES" --shard "$task/$SHARDS"
      --threads "$THREADS" --out "$dir" --keep-current)
if [[ -f $checkpoint ]]; then
    echo "continuing from $checkpoint"
    args+=(--resume)
elif (( restarts > 0 )); then
    echo "no checkpoint (the task was killed without one): running the shard from the start"
fi
mkdir -p "$OUT"

# cobot-track runs in the background, in a process group of its own (set -m), so that
# this script can react to signals meanwhile and a signal to this script's whole process
# group reaches cobot-track once, through the script: the script forwards at most one
# SIGTERM, however many signals arrive. (Slurm may also signal every process of the step
# itself; cobot-track ignores repeats while it writes its checkpoint.)
requeue=0
forwarded=0
child=
# shellcheck disable=SC2329 # called by the traps below
stop() { # SIGNAL REQUEUE
    (( $2 )) && requeue=1
    if (( forwarded )); then
        echo "$(date -Is) received SIG$1: cobot-track is already stopping"
        return
    fi
    echo "$(date -Is) received SIG$1: stopping cobot-track (it writes its checkpoint)"
    if [[ -n $child ]]; then
        forwarded=1
        kill -TERM "$child" 2>/dev/null
    else
        pending=1 # forwarded as soon as cobot-track has started
    fi
}
pending=0
trap 'stop TERM 0' TERM
trap 'stop INT 0' INT
trap 'stop USR1 1' USR1
set -m
"$BIN" "${args[@]}" &
child=$!
set +m
if (( pending && !forwarded )); then
    forwarded=1
    kill -TERM "$child" 2>/dev/null
fi
rc=0
# A trapped signal cuts `wait` short; wait again until cobot-track has really exited.
while kill -0 "$child" 2>/dev/null; do
    wait "$child"
    rc=$?
done
wait "$child" 2>/dev/null
last=$?
(( last == 127 )) || rc=$last
echo "$(date -Is) cobot-track exited with $rc"

if (( requeue )) && [[ -f $checkpoint ]]; then
    echo "time limit near: requeueing job $SLURM_JOB_ID to continue from $checkpoint"
    scontrol requeue "$SLURM_JOB_ID" \
        || echo "requeue refused: submit task $task again (sbatch --array=$task, same settings)" >&2
fi
exit "$rc"
