#!/usr/bin/env bash
# Speed against accuracy (issue 5), one command: runs a speed/accuracy study and the
# stability map through the point cache (already evaluated points cost nothing), then
# draws the chart, the stability map and the table into results/<study name>/.
#
#   bash scripts/speed_accuracy.sh [STUDY.json] [extra tumbler options...]
#
# Default: studies/speed_accuracy_small.json (reduced drum, about 10 minutes on 2 CPU
# cores). The base-case version, studies/speed_accuracy.json, wants the GPU:
#   bash scripts/speed_accuracy.sh studies/speed_accuracy.json --backend cuda --concurrent 8
# (its float points run on the CUDA backend's graph path, the default).
set -euo pipefail
cd "$(dirname "$0")/.."
study="${1:-studies/speed_accuracy_small.json}"
shift || true
tumbler="${TUMBLER:-build/app/tumbler}"
# Debian's interpreter, where python3-matplotlib lives (a pyenv python3 on PATH lacks it).
python=/usr/bin/python3
[ -x "$python" ] || python=python3
name="$("$python" -c 'import json,sys,os; s=json.load(open(sys.argv[1])); print(s.get("name", os.path.splitext(os.path.basename(sys.argv[1]))[0]))' "$study")"
"$tumbler" sweep "$study" --no-plots --concurrent 2 --threads 1 "$@"
"$tumbler" sweep studies/stability_map.json --no-plots --concurrent 2 --threads 1
"$python" scripts/speed_accuracy.py "$study" "results/$name" --stability-map results/stability_map
echo "speed/accuracy: results/$name/speed_accuracy.{png,md,csv}, results/$name/stability_map.png"
