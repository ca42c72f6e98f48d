#!/usr/bin/env bash
# The core (dynamics, controllers, references, metrics, the extremum-seeking tuner) builds
# and tests without MuJoCo: the `mujoco` feature off, no MuJoCo library anywhere on the
# link line, and the test binaries checked not to load one.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export CARGO_TARGET_DIR=target/core
export MUJOCO_DYNAMIC_LINK_DIR=/nonexistent-mujoco
cargo test --release --no-default-features
found=0
# The library's unit tests, the core and allocation test binaries and the architecture test.
for bin in target/core/release/deps/{cobot_track,core,allocation,architecture}-*; do
    [ -x "$bin" ] && [ -f "$bin" ] || continue
    found=1
    if ldd "$bin" | grep -Ei 'mujoco|osmesa'; then
        echo "core test binary $bin links MuJoCo or OSMesa" >&2
        exit 1
    fi
done
[ "$found" = 1 ] || { echo "no core test binary found" >&2; exit 1; }
# The embedding example: PDR and the tuner in a user's own loop, built without MuJoCo. The
# tuner must lower the iteration cost from the first episode to the last.
cargo run --release --no-default-features --quiet --example hardware_loop | tee target/core/hardware_loop.txt
if ldd target/core/release/examples/hardware_loop | grep -Ei 'mujoco|osmesa'; then
    echo "the hardware_loop example links MuJoCo or OSMesa" >&2
    exit 1
fi
awk '/^episode/ { c[++n] = $4 } END { if (n < 2 || !(c[n] < c[1])) { print "hardware_loop: the cost did not fall (" c[1] " -> " c[n] ")" > "/dev/stderr"; exit 1 } }' target/core/hardware_loop.txt
echo "core tests passed without MuJoCo (no libmujoco, no OSMesa linked)"
