#!/usr/bin/env bash
# Builds the `rlrt` wheel: the default env plugins in release mode, copied into the package (so a
# wheel works without an rlrt checkout), then the extension module with maturin, also in release
# mode — the host refuses plugins built in another profile.
#
#   bindings/python/build-wheel.sh [OUT_DIR]      (default: target/wheels)
#
# Needs `maturin` on PATH (`pip install maturin`).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
out=${1:-$root/target/wheels}
# What `rlrt.make` finds without RLRT_PLUGIN_PATH: the workspace's env plugins, and the random
# agent, so that a scenario file that names only these (e.g. scenarios/cartpole-random.ron) parses.
plugins=(carracing cartpole random)

cargo build --release --manifest-path "$root/Cargo.toml" $(printf ' -p rlrt-%s' "${plugins[@]}")
mkdir -p "$here/python/rlrt/plugins"
rm -f "$here/python/rlrt/plugins/"*.so
for p in "${plugins[@]}"; do
  cp "$root/target/release/librlrt_$p.so" "$here/python/rlrt/plugins/"
  strip --strip-debug "$here/python/rlrt/plugins/librlrt_$p.so"
done
maturin build --release --manifest-path "$here/Cargo.toml" --out "$out"
