#!/usr/bin/env bash
# Set-up-and-go for the tests: installs what they need (idempotent), then runs the fast tier:
# the crate's tests with MuJoCo, then the MuJoCo-free core on its own (no MuJoCo library
# linked). The slow tier (the full reproduction, the soak, large fuzz counts, long learning
# runs: the tests marked #[ignore = "slow tier ..."]) runs in .ci/run.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh --tests
cargo test --release "$@"
bash scripts/test-core.sh
