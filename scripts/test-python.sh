#!/usr/bin/env bash
# The Python package's tests, as a user would meet it: a fresh virtual environment in
# .venv-test-python/ (git-ignored), the package installed from the repository with the one
# command docs/python.md gives (`pip install ./python`), pytest and gymnasium beside it, then
# the suite in python/tests/. Needs python3 (3.11+) with venv, a C compiler (cc), Rust, and
# PyPI. The cobot-track binary is built too: the tests compare with its run folders.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
VENV=.venv-test-python
rm -rf "$VENV"
python3 -m venv "$VENV"
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install --quiet ./python
"$VENV/bin/python" -m pip install --quiet pytest gymnasium
cargo build --release --quiet
# From the repository's root, `import cobot_track` is the installed package (python/ holds
# its sources, without the native module).
COBOT_TRACK_BIN="$PWD/target/release/cobot-track" "$VENV/bin/python" -m pytest -q -p no:cacheprovider python/tests "$@"
