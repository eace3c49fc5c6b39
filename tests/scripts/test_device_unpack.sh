#!/usr/bin/env bash
# scripts/device_unpack.sh on made-up device archives in a scratch checkout: a new cache
# entry is copied; one this checkout already has is never overwritten, even when the
# device's differs; a file that does not open as HDF5 is not copied; the checkpoint of a
# point not yet cached is copied, that of a finished point is not, and a stale local one
# is removed; a confirm folder is copied, but not one that lacks its confirm.csv; an archive whose last part is missing gives
# what it held. Exit 0 when all hold, else 1 with the failed checks.
set -u -o pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
python=${PYTHON:-/usr/bin/python3}
"$python" -c 'import h5py' 2>/dev/null || { echo "SKIPPED: no h5py (scripts/setup.sh installs it)"; exit 0; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fails=0
check() { if eval "$2"; then echo "ok: $1"; else echo "FAILED: $1"; fails=$((fails + 1)); fi; }
h5() { "$python" -c 'import h5py, sys; f = h5py.File(sys.argv[1], "w"); f.attrs["v"] = sys.argv[2]; f.close()' "$1" "$2"; }
attr() { "$python" -c 'import h5py, sys; print(h5py.File(sys.argv[1], "r").attrs["v"])' "$1"; }

# The checkout: the script, one cache entry, one stale checkpoint (its point is cached).
co=$tmp/checkout
mkdir -p "$co/scripts" "$co/results/paper/cache/checkpoints"
cp "$src/scripts/device_unpack.sh" "$co/scripts/"
h5 "$co/results/paper/cache/aaaa.h5" here
h5 "$co/results/paper/cache/checkpoints/aaaa.h5" stale

# What the device sent: the entry it shares with the checkout (its own, different
# version), a new one, one cut short, two checkpoints and a confirm folder.
dev=$tmp/device
mkdir -p "$dev/results/paper/cache/checkpoints" "$dev/results/paper/x_confirm_fine"
h5 "$dev/results/paper/cache/aaaa.h5" device
h5 "$dev/results/paper/cache/bbbb.h5" new
h5 "$dev/results/paper/cache/cccc.h5" whole
head -c 100 "$dev/results/paper/cache/cccc.h5" > "$dev/results/paper/cache/dddd.h5"
h5 "$dev/results/paper/cache/checkpoints/bbbb.h5" finished
h5 "$dev/results/paper/cache/checkpoints/eeee.h5" running
echo "design,mean" > "$dev/results/paper/x_confirm_fine/confirm.csv"
files=$tmp/files; mkdir -p "$files"
tar -C "$dev" -czf "$files/paper.tgz" --exclude=results/paper/cache/checkpoints results/paper
tar -C "$dev" -czf "$tmp/ck.tgz" results/paper/cache/checkpoints
# The checkpoints' archive comes in two parts, the second lost: it still gives what the
# first part held (at least nothing broken), and the script must not fail on it.
split -b $(( $(stat -c %s "$tmp/ck.tgz") - 20 )) "$tmp/ck.tgz" "$files/paper_checkpoints.tgz.part-"
rm -f "$files/paper_checkpoints.tgz.part-ab"

out=$(bash "$co/scripts/device_unpack.sh" "$files" 2>&1); rc=$?
echo "$out"
c=$co/results/paper/cache
check "it exits 0" "[ $rc -eq 0 ]"
check "the checkout's own entry is kept" "[ \"\$(attr $c/aaaa.h5)\" = here ]"
check "the clash is named" "grep -q 'differs, kept this checkout.s: aaaa.h5' <<< \"\$out\""
check "the new entries are copied" "[ \"\$(attr $c/bbbb.h5)\" = new ] && [ \"\$(attr $c/cccc.h5)\" = whole ]"
check "a file that does not open is not copied" "[ ! -e $c/dddd.h5 ] && grep -q 'does not open, not copied: dddd.h5' <<< \"\$out\""
check "no checkpoint of a finished point" "[ ! -e $c/checkpoints/bbbb.h5 ] && [ ! -e $c/checkpoints/aaaa.h5 ]"
check "the cut-off archive is said so" "grep -q 'archive cut short' <<< \"\$out\""
check "the confirm folder is copied" "[ -f $co/results/paper/x_confirm_fine/confirm.csv ]"

# The same checkpoints archive whole: the running point's checkpoint is copied.
cp "$tmp/ck.tgz" "$files/paper_checkpoints.tgz"; rm -f "$files"/paper_checkpoints.tgz.part-*
bash "$co/scripts/device_unpack.sh" "$files" > /dev/null 2>&1
check "the checkpoint of a point still running is copied" "[ \"\$(attr $c/checkpoints/eeee.h5)\" = running ]"
check "a second unpack changes no entry" "[ \"\$(attr $c/aaaa.h5)\" = here ] && [ \"\$(attr $c/bbbb.h5)\" = new ]"
# A later call on the same warm machine: its confirm folder holds only the git-ignored
# curves.csv the machine kept (session 19). It must not replace the full folder here.
later=$tmp/later; mkdir -p "$later/results/paper/x_confirm_fine" "$tmp/files2"
echo "t,M" > "$later/results/paper/x_confirm_fine/curves.csv"
tar -C "$later" -czf "$tmp/files2/paper.tgz" results/paper
out=$(bash "$co/scripts/device_unpack.sh" "$tmp/files2" 2>&1)
check "a confirm folder without confirm.csv leaves the full one" "[ -f $co/results/paper/x_confirm_fine/confirm.csv ] && grep -q 'x_confirm_fine skipped' <<< \"\$out\""
[ $fails -eq 0 ] || { echo "$fails check(s) failed"; exit 1; }
