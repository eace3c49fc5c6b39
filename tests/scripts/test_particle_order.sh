#!/usr/bin/env bash
# scripts/particle_order.py on a made-up snapshot file: 200 grains of diameter 1 in a row
# along x, 1 apart, so the close pairs are exactly the 199 neighbours in the row. Frame 0
# has ids in row order (every pair 1 id apart); frame 1 has id = 37 i mod 200 (a
# permutation: every pair 37 or 163 ids apart). Exit 0 when the printed figures are those,
# else 1 with the failed checks.
set -u -o pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
python=${PYTHON:-/usr/bin/python3}
[ -x "$python" ] || python=python3
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
"$python" - "$tmp/snapshots.h5" <<'PY' || { echo "FAILED: could not write the test file"; exit 1; }
import sys
import h5py, numpy as np
n = 200
pos = np.zeros((n, 3)); pos[:, 0] = np.arange(n, dtype=float)
with h5py.File(sys.argv[1], "w") as f:
    for k, ids in enumerate([np.arange(n), (37 * np.arange(n)) % n]):
        g = f.create_group(f"frames/{k:06d}")
        g.attrs["time"] = 0.5 * k
        g["position"] = pos
        g["radius"] = np.full(n, 0.5)
        g["id"] = ids.astype(np.uint32)
PY
out=$("$python" "$src/scripts/particle_order.py" "$tmp/snapshots.h5") || { echo "FAILED: the script exited $?"; exit 1; }
echo "$out"
fails=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAILED: $1"; fails=$((fails + 1)); fi; }
line() { echo "$out" | sed -n "${1}p"; }
check "frame 0 has the 199 pairs of the row" '[[ "$(line 1)" == *"pairs    199"* ]]'
check "frame 0's pairs are 1 id apart" '[[ "$(line 1)" == *"median |d id|       1"* && "$(line 1)" == *"< 32: 1.00"* ]]'
check "frame 1's pairs are 37 or 163 ids apart" '[[ "$(line 2)" == *"< 32: 0.00"* && "$(line 2)" == *"< 256: 1.00"* ]]'
# 36 of the 199 pairs wrap round (163 apart), 163 do not (37): mean 59.79, over n 0.299.
check "frame 1's mean gap over n" '[[ "$(line 2)" == *"median |d id|      37  mean/n 0.299"* ]]'
check "the random order of frame 0 is printed last" '[[ "$(line 3)" == *"in a random order"* && "$(line 3)" == *"pairs    199"* ]]'
[ $fails -eq 0 ] || exit 1
