#!/usr/bin/env bash
# Builds the binaries the GPU machine runs (Release, sm_90, build/) and packs them with
# their libraries into .devpack/ (git-ignored; ../shared/GPU.md), for a device call with
# carry [".devpack.tar.xz"] (or [".devpack"]) that runs scripts/device_run.sh. The binaries are configured with this
# checkout as the source tree (/work/main; device_run.sh links it there). Packed: tumbler,
# the device tests and the synccheck probe; with --cpu-tests also the CPU test binaries
# (stage cpu_tests), which make the pack about 52 MB uncompressed (over the 64 MiB a call
# may carry beside the tracked tree, 29 MB on 2026-12-15; compressed it should fit, not
# tried). It prints what would travel and stops if that is over the limit.
# --fmad: the same binaries with multiply-add contraction in device code (the experiment
# TUMBLER_CUDA_FMAD, engine/cuda/CMakeLists.txt), built in build-fmad/ and packed as
# .devpack_fmad.tar.xz (holding .devpack/, like the main pack), the A side of
# `AB_A=.devpack_fmad scripts/device_ab.sh`; carry it beside .devpack.tar.xz.
#   bash scripts/device_pack.sh [--cpu-tests | --fmad]
set -euo pipefail
cd "$(dirname "$0")/.."
devpack=../shared/device/devpack
[ -x "$devpack" ] || { echo "device_pack.sh: $devpack not found (../shared/GPU.md)" >&2; exit 2; }
export PATH=/usr/local/cuda/bin:$PATH
bdir=build fmad=OFF stage=. archive=.devpack.tar.xz other=.devpack_fmad.tar.xz cpu_tests=
case "$*" in
  "") ;;
  --cpu-tests) cpu_tests=1 ;;
  --fmad) bdir=build-fmad fmad=ON stage=build-fmad/stage archive=.devpack_fmad.tar.xz other=.devpack.tar.xz
          mkdir -p "$stage" ;;
  *) echo "usage: bash scripts/device_pack.sh [--cpu-tests | --fmad]" >&2; exit 2 ;;
esac
cmake -S . -B "$bdir" -DCMAKE_BUILD_TYPE=Release -DTUMBLER_CUDA=ON -DTUMBLER_CUDA_FMAD=$fmad > /dev/null
bins="app/tumbler tests/cuda_tests tests/synccheck_conditional_probe"
[ -n "$cpu_tests" ] && bins="$bins tests/unit_tests tests/physics_tests tests/cli_tests"
targets=$(for b in $bins; do basename "$b"; done)
cmake --build "$bdir" -j"$(nproc)" --target $targets
rm -rf "$stage/.devpack"
"$devpack" "$stage/.devpack" $(for b in $bins; do echo "$bdir/$b"; done)
tar -C "$stage" -cf - .devpack | xz -T0 -6 > "$archive.tmp" && mv "$archive.tmp" "$archive"
pack=$(stat -c %s "$archive")
tree=$(git ls-files -z | xargs -0 du -cb 2>/dev/null | tail -1 | cut -f1)
untracked=$(git ls-files -z --others --exclude-standard | xargs -0 -r du -cb 2>/dev/null | tail -1 | cut -f1)
# The other pack, where it exists, is counted too: the A/B call carries both.
beside=0; [ -f "$other" ] && beside=$(stat -c %s "$other")
total=$(( pack + beside + tree + ${untracked:-0} ))
echo "travels (carrying $archive, and $other beside it if carried too; its .devpack is $(du -sb "$stage/.devpack" | cut -f1)): $pack + $beside + tracked $tree + untracked ${untracked:-0} = $total bytes (limit 67108864)"
[ $total -le 67108864 ] || { echo "device_pack.sh: over the 64 MiB a call may carry" >&2; exit 1; }
