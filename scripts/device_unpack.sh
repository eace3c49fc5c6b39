#!/usr/bin/env bash
# Brings a device call's paper results into this checkout (scripts/device_run.sh paper):
#   bash scripts/device_unpack.sh FILES_AT
# FILES_AT is the folder the device tool put the call's files in (its reply's files_at).
# It unpacks paper.tgz (or its parts) and paper_checkpoints.tgz (or its parts) into a
# scratch folder, then copies into results/paper/:
#   - cache entries this checkout lacks; an entry it already has is never overwritten (the
#     cache is written once per point), and one that differs is named, so a clash is seen;
#   - checkpoints of points not yet cached (a point that finished needs none);
#   - each tgz's results/paper/*_confirm_* folders that hold a confirm.csv (a report,
#     rewritten by each confirm run); one without it is left alone here.
# Why a script: each device call's tree is this checkout again, so a result the device
# wrote is gone from the device at the next call unless it was copied here first; session
# 17 lost a call's points for a while by copying by hand from the wrong archive.
# An archive whose last part did not come back is unpacked as far as it goes; entries read
# from it are checked with h5py (a cut-off file would not open), the rest is reported.
set -u -o pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
src=${1:?usage: device_unpack.sh FILES_AT}
[ -d "$src" ] || { echo "device_unpack.sh: $src: no such folder" >&2; exit 2; }
python=${PYTHON:-/usr/bin/python3}
scratch=$(mktemp -d); trap 'rm -rf "$scratch"' EXIT
cache=$here/results/paper/cache

unpack() {  # unpack NAME: NAME.tgz or NAME.tgz.part-* from $src into $scratch
  local name=$1 parts
  if [ -f "$src/$name.tgz" ]; then parts=("$src/$name.tgz")
  else parts=("$src/$name".tgz.part-*); [ -e "${parts[0]}" ] || return 0; fi
  cat "${parts[@]}" | tar -xz -C "$scratch" 2>"$scratch/$name.err" ||
    echo "   $name: archive cut short ($(tail -n 1 "$scratch/$name.err")); keeping what it held"
}
unpack paper
unpack paper_checkpoints

readable() { "$python" -c 'import h5py, sys; h5py.File(sys.argv[1], "r").close()' "$1" 2>/dev/null; }

new=0 same=0 differ=0 broken=0
mkdir -p "$cache"
for f in "$scratch"/results/paper/cache/*.h5; do
  [ -e "$f" ] || break
  key=$(basename "$f")
  if [ -e "$cache/$key" ]; then
    if cmp -s "$f" "$cache/$key"; then same=$((same + 1)); else differ=$((differ + 1)); echo "   differs, kept this checkout's: $key"; fi
  elif readable "$f"; then cp "$f" "$cache/$key"; new=$((new + 1))
  else broken=$((broken + 1)); echo "   does not open, not copied: $key"; fi
done
echo "cache: $new new, $same already here, $differ differing (kept), $broken unreadable"

ck=0 stale=0
for f in "$scratch"/results/paper/cache/checkpoints/*.h5; do
  [ -e "$f" ] || break
  key=$(basename "$f")
  if [ -e "$cache/$key" ]; then stale=$((stale + 1)); continue; fi
  if readable "$f"; then mkdir -p "$cache/checkpoints"; cp "$f" "$cache/checkpoints/$key"; ck=$((ck + 1)); fi
done
# A checkpoint here whose point is now cached is of no more use.
for f in "$cache"/checkpoints/*.h5; do [ -e "$f" ] || break; [ -e "$cache/$(basename "$f")" ] && rm -f "$f"; done
echo "checkpoints: $ck copied, $stale of finished points skipped"

# Only a folder holding its confirm.csv replaces this checkout's: a warm device machine keeps
# git-ignored files between calls (the folder's curves.csv), so a later call's archive can
# hold a confirm folder with nothing else in it, which in session 19 replaced the whole
# production confirmation of table 7 with its curves until it was restored from the first
# call's archive.
for d in "$scratch"/results/paper/*_confirm_*; do
  [ -d "$d" ] || break
  name=$(basename "$d")
  if [ ! -f "$d/confirm.csv" ]; then
    echo "confirm: results/paper/$name skipped (no confirm.csv in this archive; kept as it was here)"
    continue
  fi
  rm -rf "$here/results/paper/$name"; cp -r "$d" "$here/results/paper/"
  echo "confirm: results/paper/$name"
done
echo "next: bash scripts/paper_report.sh"
