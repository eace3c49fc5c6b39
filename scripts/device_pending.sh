#!/usr/bin/env bash
# Runs on the GPU test machine over a copy of the tree carrying what
# scripts/pending_packs.sh built: the current pack (.devpack.tar.xz) and, for each change
# waiting in bench/pending/, .devpack_pending_NAME.tar.xz. In one call:
#   1. the current pack's device tests (scripts/device_run.sh cuda_tests; AngleOfRepose,
#      14 s of a full revolution, left out);
#   2. for each pending pack, in the order of PENDING (default: every one carried, by
#      name): its device tests (all but AngleOfRepose, as in step 1), then, only if they
#      ran and passed, scripts/device_ab.sh with A = the current pack and B = it (two
#      rounds of A, B; AB_CASES, default "base c16"), so that each patch is timed against
#      the code without it on the same card in the same call; then the base case on the
#      persistent path (its default alone) the same way, where the time allows.
# A patch (about 200 s) is not started with less than PENDING_NEED_S (default 150) s left before
# DEADLINE_S (default 560) from the start, so the logs are packed before the call's limit.
# Logs: $OUT/logs.tgz (step 1), $OUT/pending_tests.tgz and $OUT/ab_pending.tar, which
# holds ab_NAME.tgz and ab_NAME_persistent.tgz of each patch timed (step 2).
set -u -o pipefail
T0=$(date +%s)
deadline=${DEADLINE_S:-560}
DEADLINE_S=$(( deadline < 120 ? deadline : 120 )) CUDA_FILTER='-*AngleOfRepose*' bash scripts/device_run.sh cuda_tests
[ -d .devpack ] || { echo "device_pending.sh: no .devpack (carry .devpack.tar.xz)" >&2; exit 2; }
names=${PENDING:-$(ls .devpack_pending_*.tar.xz 2>/dev/null | sed 's/^\.devpack_pending_//; s/\.tar\.xz$//')}
T=$OUT/pending_tests; mkdir -p "$T"
for n in $names; do
  left=$(( deadline - ($(date +%s) - T0) ))
  if [ $left -lt "${PENDING_NEED_S:-150}" ]; then echo "== $n: skipped, $left s left"; continue; fi
  dir=.devpack_pending_$n
  [ -f "$dir.tar.xz" ] || { echo "== $n: no $dir.tar.xz carried"; continue; }
  rm -rf "$dir" && tar -xJf "$dir.tar.xz" && rm -f "$dir.tar.xz" && ln -s ../.devpack/lib "$dir/lib" ||
    { echo "== $n: did not unpack"; continue; }
  echo "== $n ($left s left)"
  LD_LIBRARY_PATH=$PWD/$dir/lib timeout -k 5 90 "$dir/bin/cuda_tests" --gtest_filter='-*AngleOfRepose*' > "$T/$n.log" 2>&1
  rc=$?; echo "   device tests rc=$rc: $(grep -E '^\[  (PASSED|FAILED) ' "$T/$n.log" | tr '\n' ' ')"
  if [ $rc -ne 0 ]; then echo "   not timed: its device tests failed"; continue; fi
  # A skipped test (no device seen) or none run proves nothing: no timing either.
  if grep -q '^\[  SKIPPED \]' "$T/$n.log" || ! grep -qE '^\[  PASSED  \] [1-9]' "$T/$n.log"; then
    echo "   not timed: its device tests were skipped or none ran"; continue; fi
  left=$(( deadline - ($(date +%s) - T0) ))  # after the tests
  if [ $left -lt 60 ]; then echo "   not timed: $left s left"; continue; fi
  AB_A=.devpack AB_B=$dir AB_TAG=_$n AB_CASES=${AB_CASES:-base c16} timeout -k 5 $(( left - 20 )) bash scripts/device_ab.sh
  [ -d "$OUT/ab" ] && tar -C "$OUT" -czf "$OUT/ab_${n}_partial.tgz" ab && rm -rf "$OUT/ab"
  # The base case alone takes the persistent path by default: time it there too, where
  # the time allows (PENDING_PERSISTENT=0 leaves it out).
  left=$(( deadline - ($(date +%s) - T0) ))
  if [ "${PENDING_PERSISTENT:-1}" = 1 ] && [ $left -gt 70 ]; then
    AB_A=.devpack AB_B=$dir AB_TAG=_${n}_persistent AB_PATH=persistent AB_CASES=base timeout -k 5 $(( left - 20 )) bash scripts/device_ab.sh
    [ -d "$OUT/ab" ] && tar -C "$OUT" -czf "$OUT/ab_${n}_persistent_partial.tgz" ab && rm -rf "$OUT/ab"
  fi
done
tar -C "$OUT" -czf "$OUT/pending_tests.tgz" pending_tests && rm -rf "$T"
# One file for all the A/B archives: at most 8 files come back from a call.
abs=$(cd "$OUT" && ls ab_*.tgz 2>/dev/null)
[ -n "$abs" ] && tar -C "$OUT" -cf "$OUT/ab_pending.tar" $abs && (cd "$OUT" && rm -f $abs)
echo "device_pending.sh: done at $(( $(date +%s) - T0 )) s"
