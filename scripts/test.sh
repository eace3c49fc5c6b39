#!/usr/bin/env bash
# The README's test command: installs the packages, builds, and runs every test suite
# (unit, physics validation, CLI) through ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
ctest --test-dir "${TUMBLER_BUILD_DIR:-build}" --output-on-failure -j "$(nproc)"
