#!/usr/bin/env bash
# Cross-checks the nominal dynamics (H, C, G, bias and the one-pass model torque) against
# Pinocchio with bench/pinocchio_peer.py, 1000 random states on each of four models.
#   - makes, if missing, a venv ($PINOCCHIO_VENV, default .venv-pin in the repository root)
#     and installs bench/requirements-pinocchio.txt into it from PyPI,
#   - builds target/release/cobot-track if it is missing (unless $COBOT_TRACK_BIN is set),
#   - runs the check with the binary $COBOT_TRACK_BIN, else target/release/cobot-track.
# Extra arguments go to the peer (e.g. --n 200, --tol 1e-12, --time).
# Exit status: the peer's (0 within tolerance, 1 beyond it, 2 on a setup error).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

venv="${PINOCCHIO_VENV:-.venv-pin}"
req="bench/requirements-pinocchio.txt"

log() { printf 'pinocchio-check: %s\n' "$*" >&2; }

if [ ! -x "$venv/bin/python" ]; then
    log "creating the venv $venv"
    python3 -m venv "$venv"
fi
# pip skips what is already installed at the pinned versions, so this is quick on a rerun.
log "installing $req into $venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check \
    --only-binary=:all: -r "$req"

bin="${COBOT_TRACK_BIN:-target/release/cobot-track}"
if [ -z "${COBOT_TRACK_BIN:-}" ] && [ ! -x "$bin" ]; then
    log "building $bin"
    cargo build --release
fi
[ -x "$bin" ] || { log "no cobot-track binary at $bin"; exit 2; }

exec "$venv/bin/python" bench/pinocchio_peer.py --bin "$bin" --n 1000 \
    models/two_link.urdf tests/models/spatial4.urdf models/ur5e_class.urdf \
    tests/models/arm7.urdf "$@"
