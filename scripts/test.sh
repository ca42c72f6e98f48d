#!/usr/bin/env bash
# Set-up-and-go: installs what the tests need (idempotent), then runs the whole test suite.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
cargo test --release "$@"
