#!/usr/bin/env bash
# Installs, idempotently and only where missing, what cobot-track needs to build and run:
#   - Debian's libosmesa6-dev (offscreen rendering without a display) and
#     fonts-dejavu-core (the font of the figures),
#   - MuJoCo 3.17.0's shared library and headers, taken from PyPI's mujoco==3.17.0 wheel,
#     into the git-ignored folder .deps/mujoco of this repository.
# With --tests (the test command), also what only the tests use: chromium (the test that
# lays out report.html in a headless browser) and valgrind (the instruction counts).
# Nothing is downloaded from anywhere but the package registries.
set -euo pipefail
packages=(libosmesa6-dev fonts-dejavu-core)
if [ "${1:-}" = "--tests" ]; then
    packages+=(chromium valgrind)
fi

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="$root/.deps/mujoco"
version="3.17.0"

log() { printf 'setup: %s\n' "$*" >&2; }

# --- Debian packages ----------------------------------------------------------
missing=()
for pkg in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
        missing+=("$pkg")
    fi
done
if [ "${#missing[@]}" -gt 0 ]; then
    log "installing ${missing[*]}"
    sudo_cmd=""
    if [ "$(id -u)" -ne 0 ]; then sudo_cmd="sudo"; fi
    $sudo_cmd apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# --- MuJoCo -----------------------------------------------------------------
if [ ! -f "$dest/lib/libmujoco.so.$version" ] || [ ! -f "$dest/include/mujoco/mujoco.h" ]; then
    log "fetching MuJoCo $version from the PyPI wheel"
    tmp="$(mktemp -d)"
    trap 'rm -rf "$tmp"' EXIT
    python3 -m pip download --quiet --no-deps --only-binary=:all: \
        --python-version 3.11 --platform manylinux_2_28_x86_64 \
        "mujoco==$version" -d "$tmp"
    wheel="$(ls "$tmp"/mujoco-"$version"-*.whl | head -n 1)"
    python3 - "$wheel" "$tmp/x" <<'PY'
import sys, zipfile
wheel, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as z:
    for name in z.namelist():
        if name.startswith("mujoco/include/") or name.startswith("mujoco/libmujoco.so"):
            z.extract(name, out)
PY
    rm -rf "$dest.partial"
    mkdir -p "$dest.partial/lib" "$dest.partial/include"
    cp "$tmp/x/mujoco/libmujoco.so.$version" "$dest.partial/lib/"
    cp -r "$tmp/x/mujoco/include/." "$dest.partial/include/"
    ln -sf "libmujoco.so.$version" "$dest.partial/lib/libmujoco.so"
    rm -rf "$dest"
    mv "$dest.partial" "$dest"
fi
log "MuJoCo $version in .deps/mujoco; present: ${packages[*]}"
