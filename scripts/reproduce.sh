#!/usr/bin/env bash
# Set-up-and-go: installs what the tool needs (idempotent), then runs the main job, the paper
# reproduction on the bundled default scenarios, into out/paper (replaced on every run).
# Extra arguments go to `cobot-track reproduce`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
cargo run --release --quiet -- reproduce --force "$@"
