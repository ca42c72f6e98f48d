#!/usr/bin/env bash
# Set-up-and-go for the tests: installs what they need (idempotent), then runs the fast tier:
# the crate's tests with MuJoCo, the MuJoCo-free core on its own (no MuJoCo library
# linked), and the Python package in a fresh virtual environment. The slow tier (the full
# reproduction, the soak, large fuzz counts, long learning runs: the tests marked
# #[ignore = "slow tier ..."]) runs in .ci/run.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh --tests
cargo test --release "$@"
bash scripts/test-core.sh
# The Python package, as a user installs it: a fresh virtual environment, `pip install
# ./python`, then pytest on python/tests (the API, errors, the gymnasium env, Ctrl-C).
bash scripts/test-python.sh
