#!/usr/bin/env bash
# scripts/plot_study.py on a made-up report: a point evaluated after settling at rest, one
# whose settling was cut off at max_time (settled_at_rest 0, drawn hollow), a failed one,
# and a record older than schema 3 (no settled_at_rest column at all). Each plot must be
# written. Skips where Debian's python3-matplotlib is missing ("SKIPPED: ").
set -u -o pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
python=${PYTHON:-/usr/bin/python3}
[ -x "$python" ] || python=python3
if ! "$python" -c "import matplotlib" 2>/dev/null; then echo "SKIPPED: no matplotlib for $python"; exit 0; fi
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fails=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAILED: $1"; fails=$((fails + 1)); fi; }
mkdir -p "$tmp/new" "$tmp/old"
printf 'index,search,N_b,seed,status,objective,objective_name,settled_at_rest\n0,0,2,1,ok,1.5,t90_fit,1\n1,0,4,1,ok,1.2,t90_fit,0\n2,0,6,1,failed,nan,t90_fit,\n' > "$tmp/new/evaluations.csv"
printf 'index,search,N_b,seed,status,objective,objective_name\n0,0,2,1,ok,1.5,t90_fit\n1,0,4,1,censored,1.2,t90_fit\n' > "$tmp/old/evaluations.csv"
for d in new old; do
  printf 'index,time_s,lacey\n0,0,0\n0,1,0.9\n1,0,0\n1,1,0.95\n' > "$tmp/$d/curves.csv"
  check "$d: the script runs" '"$python" "$src/scripts/plot_study.py" "$tmp/$d" demo > "$tmp/$d.log" 2>&1'
  for f in mixing_curves objective_vs_N_b history; do check "$d: $f.png written" '[ -s "$tmp/$d/$f.png" ]'; done
done
[ "$fails" -eq 0 ] || { cat "$tmp"/*.log; exit 1; }
