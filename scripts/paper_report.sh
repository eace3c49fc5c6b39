#!/usr/bin/env bash
# The paper tables (issue 7) from the committed cache, without a GPU: for every table of
# studies/paper/, `tumbler report` reads its points from results/paper/cache and writes
# results/paper/<table>/ (evaluations.csv, curves.csv, the plots); then
# scripts/paper_tables.py writes results/paper/tables.md (mean +- sd over the seeds per
# point) and the combined charts. Points not in the cache yet are listed as "not
# evaluated" (not an error); a broken study file or cache stops the script.
#
#   bash scripts/paper_report.sh            # after the build (scripts/build.sh)
#
# The cache itself comes from the GPU machine: scripts/device_run.sh's `paper` stage runs
# studies/paper/campaign_*.json (or single tables) with --cache results/paper/cache.
set -euo pipefail
cd "$(dirname "$0")/.."
tumbler="${TUMBLER:-build/app/tumbler}"
python=/usr/bin/python3
[ -x "$python" ] || python=python3
# report CACHE OUT SUFFIX TABLE...: each table's report from CACHE into OUT/TABLE, then the
# combined tables and charts of OUT.
report() {
  local cache=$1 out=$2 suffix=$3 table; shift 3
  for table in "$@"; do
    "$tumbler" report "studies/paper/$table$suffix.json" --cache "$cache" --out "$out/$table" --quiet
  done
  "$python" scripts/paper_tables.py "$out"
}
report results/paper/cache results/paper "" \
  arrangements baffle_length baffle_width baffle_count fill speed diameter drum_size optimum \
  optimum_first_pass optimum_first_pass_best optimum_best
# The half-scale drum's tables on the CPU (R = 25 mm, L = 50 mm, 1,754 grains; run on the dev
# VM while the GPU machine could not be started; docs/reproduction.md), from their own cache.
report results/paper/half_scale_cpu/cache results/paper/half_scale_cpu _half_scale_cpu \
  arrangements baffle_length baffle_width baffle_count fill speed diameter drum_size \
  optimum_first_pass optimum optimum_best
