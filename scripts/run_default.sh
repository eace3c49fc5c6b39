#!/usr/bin/env bash
# The README's main job: installs the packages, builds, and runs the default study (until
# the study layer lands: one run of the small demo drum, a few minutes on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
./build/app/tumbler run studies/demo_small.json --out results/demo_small
