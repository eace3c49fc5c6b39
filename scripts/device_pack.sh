#!/usr/bin/env bash
# Builds the binaries the GPU machine runs (sm_90, build/) and packs them with their
# libraries into .devpack/ (git-ignored; ../shared/GPU.md), for a device call with
# carry [".devpack"] that runs scripts/device_run.sh. The binaries are configured with this
# checkout as the source tree (/work/main; device_run.sh links it there).
#   bash scripts/device_pack.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH=/usr/local/cuda/bin:$PATH
[ -f build/CMakeCache.txt ] || cmake -S . -B build -DCMAKE_BUILD_TYPE=Release
targets="tumbler cuda_tests synccheck_conditional_probe"
make -C build -j"$(nproc)" $targets
rm -rf .devpack
../shared/device/devpack .devpack build/app/tumbler build/tests/cuda_tests build/tests/synccheck_conditional_probe
du -sh .devpack
