#!/usr/bin/env bash
# scripts/plot_study.py on a made-up report: a point evaluated after settling at rest, one
# whose settling was cut off at max_time (settled_at_rest 0, drawn hollow), a failed one,
# and a record older than schema 3 (no settled_at_rest column at all). Each plot must be
# written; then the objective k, censored runs, --quiet and the helpers' values. Skips where Debian's python3-matplotlib is missing ("SKIPPED: ").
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
# The objective k: the table holds -k (what the optimiser minimises); the plots show k in
# 1/s, best the largest. Times stay as they are, best the smallest. Censored runs are drawn.
mkdir -p "$tmp/k"
printf 'index,search,L_b/L,W_b/R,seed,status,objective,objective_name,k_per_s\n0,0,0.5,0.5,1,ok,-0.2,k,0.2\n1,0,1,0.5,1,censored,-0.1,k,0.1\n2,0,0.5,0.8,1,ok,-0.3,k,0.3\n3,0,1,0.8,1,ok,-0.25,k,0.25\n4,0,0.75,0.65,1,censored,,k,-0.01\n' > "$tmp/k/evaluations.csv"
printf 'index,time_s,lacey\n0,0,0\n0,1,0.9\n' > "$tmp/k/curves.csv"
check "k: the script runs" '"$python" "$src/scripts/plot_study.py" --quiet "$tmp/k" demo > "$tmp/k.log" 2>&1'
check "k: --quiet names nothing" '[ ! -s "$tmp/k.log" ]'
check "k: contour.png without N_b" '[ -s "$tmp/k/contour.png" ]'
check "k, times: values, labels and best so far" '(cd "$src/scripts" && PYTHONDONTWRITEBYTECODE=1 "$python" - "$tmp/k/evaluations.csv") > "$tmp/k_values.log" 2>&1 <<PY
import sys, plot_study as p
rows = p.read_csv(sys.argv[1])
y, label, larger = p.objective_axis(rows)
# The last fit failed: no objective, so drawn as failed, whatever k_per_s holds.
assert y[:4] == [0.2, 0.1, 0.3, 0.25] and y[4] != y[4] and label == "k [1/s]" and larger, (y, label, larger)
assert p.best_so_far(y[:4], [True] * 4, larger) == [0.2, 0.2, 0.3, 0.3]
rows = rows[:4]
t = [dict(r, objective_name="t90_fit", objective=str(v)) for r, v in zip(rows, [3, 2, 4, 1])]
y, label, larger = p.objective_axis(t)
assert label == "t90_fit [s]" and not larger
assert p.best_so_far(y, [True, False, True, True], larger) == [3, 3, 3, 1]
assert p.safe("/drum/rpm") == "drum_rpm" and p.safe("L_b/L") == "L_b_L"
assert p.curve_label(rows[0], ["L_b/L", "W_b/R"]) == "#0 L_b/L=0.5 W_b/R=0.5 seed 1"
assert p.curve_label(dict(rows[0], **{"L_b/L": "0.5706579724568086", "seed": "2"}), ["L_b/L"]) == "#0 L_b/L=0.5707 seed 2"
assert p.curve_label(dict(rows[0], arrangement="alternate"), ["arrangement"]) == "#0 arrangement=alternate seed 1"
PY'
[ "$fails" -eq 0 ] || { cat "$tmp"/*.log; exit 1; }
