#!/usr/bin/env bash
# The README's main job: installs the packages, builds, and runs the default study,
# studies/demo_optimise.json (NLopt over L_b/L and W_b/R for N_b = 2 and 4 on a reduced
# drum, about 5 minutes on 2 cores). Points land in results/cache/, the tables and plots
# in results/demo_optimise/. Rerunning reuses every cached point.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
./build/app/tumbler optimise studies/demo_optimise.json
