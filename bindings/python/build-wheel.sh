#!/usr/bin/env bash
# Builds the `rlrt` wheel without pip: the default env plugins in release mode, copied into the
# package by the build backend's own code (build_backend/rlrt_build.py, which `pip install
# bindings/python` runs too), then the extension module with maturin, also in release mode — the
# host refuses plugins built in another profile.
#
#   bindings/python/build-wheel.sh [OUT_DIR]      (default: target/wheels)
#
# Needs `maturin` on PATH (`pip install maturin`) and python3.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
out=${1:-$root/target/wheels}

python3 "$here/build_backend/rlrt_build.py" release
maturin build --release --manifest-path "$here/Cargo.toml" --out "$out"
