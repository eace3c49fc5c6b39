#!/usr/bin/env bash
# The multi-GPU record's helpers (issue 8), on made-up inputs:
# scripts/compare_tables.py passes two tables that differ only in where and how fast their
# points ran, and fails a table with one computed cell changed, a row missing, or a file
# missing (exit 2); scripts/mpi_gpu_rate.py counts a cache's entries (not its checkpoints),
# turns them into points per hour and averages each GPU's SM utilisation from an
# `nvidia-smi dmon -s u` log, skipping the header and unavailable ("-") samples.
# Exit 0 when all hold, else 1 with the failed checks.
set -u -o pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
python=${PYTHON:-/usr/bin/python3}
[ -x "$python" ] || python=python3
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fails=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAILED: $1"; fails=$((fails + 1)); fi; }
cmp_tables() { "$python" "$src/scripts/compare_tables.py" "$@" > "$tmp/out.txt" 2>&1; echo $?; }

# A table of three points, and copies: wall times, host and cache flag changed (the same
# table), one objective changed, one row dropped.
cat > "$tmp/a.csv" <<'CSV'
"index","N_b","seed","status","objective","t90_fit_s","total_wall_s","particle_steps_per_s","cache_hit","host","device","finished_utc"
0,2,1,"ok",10.5,10.5,89.2,1.1e8,0,"node-a","GPU 0","2026-12-16T04:00:00Z"
1,3,1,"ok",7.25,7.25,71.0,1.2e8,0,"node-a","GPU 0","2026-12-16T04:01:00Z"
2,4,1,"censored",29.7,29.7,120.4,1.0e8,0,"node-a","GPU 0","2026-12-16T04:02:00Z"
CSV
sed -e 's/89.2/45.0/; s/node-a/node-b/g; s/GPU 0/GPU 1/g; s/,0,"node/,1,"node/g; s/04:0/05:0/g' "$tmp/a.csv" > "$tmp/where.csv"
sed -e 's/7.25,7.25/7.26,7.25/' "$tmp/a.csv" > "$tmp/objective.csv"
head -n 3 "$tmp/a.csv" > "$tmp/short.csv"
check "a table equals itself" '[ "$(cmp_tables "$tmp/a.csv" "$tmp/a.csv")" = 0 ]'
check "where and how fast do not count" '[ "$(cmp_tables "$tmp/a.csv" "$tmp/where.csv")" = 0 ]'
check "a changed objective fails" '[ "$(cmp_tables "$tmp/a.csv" "$tmp/objective.csv")" = 1 ]'
check "... and is named" 'grep -q "row 1 objective" "$tmp/out.txt"'
check "a missing row fails" '[ "$(cmp_tables "$tmp/a.csv" "$tmp/short.csv")" = 1 ]'
check "a missing file is exit 2" '[ "$(cmp_tables "$tmp/a.csv" "$tmp/none.csv")" = 2 ]'

# A cache of 3 finished points and a checkpoint; 1,800 s; two GPUs, one sample unavailable.
mkdir -p "$tmp/cache/checkpoints"
touch "$tmp/cache/a.h5" "$tmp/cache/b.h5" "$tmp/cache/c.h5" "$tmp/cache/checkpoints/d.h5"
cat > "$tmp/dmon.log" <<'LOG'
# gpu     sm    mem    enc    dec    jpg    ofa
# Idx      %      %      %      %      %      %
    0     80     10      0      0      0      0
    1     40      5      0      0      0      0
    0    100     12      0      0      0      0
    1      -      -      -      -      -      -
# gpu     sm    mem    enc    dec    jpg    ofa
# Idx      %      %      %      %      %      %
    0     90     11      0      0      0      0
    1     60      6      0      0      0      0
LOG
line=$("$python" "$src/scripts/mpi_gpu_rate.py" 2 "$tmp/cache" 1000 2800 "$tmp/dmon.log")
echo "   $line"
check "3 points in 1800 s are 6 per hour" '[[ "$line" == "K=2: 3 points in 1800 s = 6 points/hour;"* ]]'
check "each GPU's mean SM utilisation, its samples counted" '[[ "$line" == *"gpu0 90% (3), gpu1 50% (2)"* ]]'
line=$("$python" "$src/scripts/mpi_gpu_rate.py" 1 "$tmp/cache" 0 3600 "$tmp/no_such.log")
check "no dmon log: said, not an error" '[[ "$line" == *"no samples"* ]]'

[ $fails -eq 0 ] && echo "all checks passed" || { echo "$fails check(s) failed"; exit 1; }
