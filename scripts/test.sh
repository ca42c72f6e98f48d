#!/usr/bin/env bash
# Set-up-and-go: installs what the tests need (idempotent), then runs the whole test suite:
# the crate with MuJoCo, then the MuJoCo-free core on its own (no MuJoCo library linked).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
cargo test --release "$@"
bash scripts/test-core.sh
