#!/usr/bin/env bash
# Builds the binaries the GPU machine runs (Release, sm_90, build/) and packs them with
# their libraries into .devpack/ (git-ignored; ../shared/GPU.md), for a device call with
# carry [".devpack.tar.xz"] (or [".devpack"]) that runs scripts/device_run.sh. The binaries are configured with this
# checkout as the source tree (/work/main; device_run.sh links it there). Packed: tumbler,
# the device tests and the synccheck probe; with --cpu-tests also the CPU test binaries
# (stage cpu_tests), which make the pack about 52 MB uncompressed (over the 64 MiB a call
# may carry beside the tracked tree, 29 MB on 2026-12-15; compressed it should fit, not
# tried). It prints what would travel and stops if that is over the limit.
#   bash scripts/device_pack.sh [--cpu-tests]
set -euo pipefail
cd "$(dirname "$0")/.."
devpack=../shared/device/devpack
[ -x "$devpack" ] || { echo "device_pack.sh: $devpack not found (../shared/GPU.md)" >&2; exit 2; }
export PATH=/usr/local/cuda/bin:$PATH
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DTUMBLER_CUDA=ON > /dev/null
bins="app/tumbler tests/cuda_tests tests/synccheck_conditional_probe"
[ "${1:-}" = --cpu-tests ] && bins="$bins tests/unit_tests tests/physics_tests tests/cli_tests"
targets=$(for b in $bins; do basename "$b"; done)
cmake --build build -j"$(nproc)" --target $targets
rm -rf .devpack
"$devpack" .devpack $(for b in $bins; do echo "build/$b"; done)
tar -cf - .devpack | xz -T0 -6 > .devpack.tar.xz.tmp && mv .devpack.tar.xz.tmp .devpack.tar.xz
pack=$(stat -c %s .devpack.tar.xz)
tree=$(git ls-files -z | xargs -0 du -cb 2>/dev/null | tail -1 | cut -f1)
untracked=$(git ls-files -z --others --exclude-standard | xargs -0 -r du -cb 2>/dev/null | tail -1 | cut -f1)
total=$(( pack + tree + ${untracked:-0} ))
echo "travels (carrying .devpack.tar.xz; .devpack itself is $(du -sb .devpack | cut -f1)): $pack + tracked $tree + untracked ${untracked:-0} = $total bytes (limit 67108864)"
[ $total -le 67108864 ] || { echo "device_pack.sh: over the 64 MiB a call may carry" >&2; exit 1; }
