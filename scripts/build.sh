#!/usr/bin/env bash
# Configures and builds tumbler (Release) in build/. CUDA targets are built where nvcc is
# found (TUMBLER_CUDA=AUTO); pass extra CMake arguments through, e.g. -DTUMBLER_CUDA=OFF.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ -d /usr/local/cuda/bin ] && ! command -v nvcc >/dev/null 2>&1; then
  export PATH="/usr/local/cuda/bin:$PATH"
fi
build_dir=${TUMBLER_BUILD_DIR:-build}
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=Release "$@"
cmake --build "$build_dir" -j "$(nproc)"
