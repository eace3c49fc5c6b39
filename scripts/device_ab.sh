#!/usr/bin/env bash
# Runs on the GPU test machine after scripts/device_run.sh has unpacked the current pack
# (.devpack/): times it (B) against an earlier pack carried as .devpack_prev.tar.xz (A,
# git-ignored; e.g. `cp .devpack.tar.xz .devpack_prev.tar.xz` before repacking), so that a
# kernel change is compared on the same card in the same call. Each case runs A, B, A, B
# (separate processes, bench medians), so a drift of the card's clock shows up as a
# difference between the rounds rather than between A and B. Logs: $OUT/ab.tgz.
#   AB_A (default .devpack_prev): the A pack, a name in the tree's root, carried as
#   AB_A.tar.xz (holding .devpack/),
#   e.g. .devpack_fmad (scripts/device_pack.sh --fmad: the same code with multiply-add
#   contraction).
#   AB_CASES (default "base c16 1e6"): base = the base case with --phases, c16 = 16
#   concurrent base cases (c16l1: with 1 thread per particle), 1e6 = 996,130 particles with
#   1 thread per particle. AB_ARGS: more bench options for B only (e.g. "--pooled"; against
#   an A pack from before commit 3a6f079, which pools nothing by default and knows no
#   --no-pooled, give B "--no-pooled" so that the 1e6 case compares the same kernel);
#   AB_TAG: a suffix for the log names and the archive (ab$AB_TAG.tgz), to run it twice.
#   AB_PATH (default graph): the step path of both sides, so that a pack whose default
#   path differs (auto since session 21) compares the same path.
#   AB_B (default .devpack): the B pack, a directory in the tree's root already unpacked
#   (scripts/device_pending.sh unpacks each pending patch's binaries so and times them
#   against the current pack as A).
# The us/step column: 8th from the end, 9th since the sorts column (session 21) ends a row.
set -u -o pipefail
BP=${AB_B:-.devpack}
case $BP in /*|*..*|*' '*) echo "device_ab.sh: AB_B is a name in the tree's root, such as .devpack" >&2; exit 2 ;; esac
[ -d "$BP" ] || { echo "device_ab.sh: no $BP (run scripts/device_run.sh first)" >&2; exit 2; }
A=${AB_A:-.devpack_prev}
case $A in /*|*..*|*' '*) echo "device_ab.sh: AB_A is a name in the tree's root, such as .devpack_fmad" >&2; exit 2 ;; esac
# A carried archive replaces whatever a warm machine kept from an earlier call (as
# device_run.sh does for the main pack), and is removed once unpacked.
if [ -f "$A.tar.xz" ]; then
  rm -rf "$A" "$A.x" && mkdir "$A.x" && tar -xJf "$A.tar.xz" -C "$A.x" &&
    mv "$A.x/.devpack" "$A" && rm -rf "$A.x" "$A.tar.xz" || exit 2
fi
[ -d "$A" ] || { echo "device_ab.sh: no $A.tar.xz carried" >&2; exit 2; }
echo "A: $A, B: $BP"
D=$OUT/ab; mkdir -p "$D"
# The static instruction mix of both sides' base-case step kernels (scripts/sass_mix.sh):
# what the A build changed in the code, beside what it changed in the time.
for side in A B; do
  pack=$BP; [ $side = A ] && pack=$A
  bash scripts/sass_mix.sh "$pack/bin/tumbler" 'step_kernelILi4ELi4EdE|persistent_stepsILi4EE' > "$D/sass_mix_$side.txt" 2>&1
  echo "$side: $(head -n 1 "$D/sass_mix_$side.txt" | cut -d: -f2-)"
done
# --foreground: this timeout stays in the caller's process group, so that a timeout around
# this whole script (scripts/device_pending.sh) stops the running bench too, rather than
# leaving it on the card beside the next one.
bench() { local pack=$1; shift; LD_LIBRARY_PATH=$PWD/$pack/lib timeout --foreground -k 5 120 "$PWD/$pack/bin/tumbler" bench --backend cuda "$@"; }
for round in 1 2; do
  for c in ${AB_CASES:-base c16 1e6}; do
    # (the case's options, then the same --path for A and B)
    case $c in
      base) args="--steps 1000 --repeats 3 --phases" ;;
      c16) args="--skip-base --steps 1000 --repeats 3 --concurrent 16" ;;
      1e6) args="--skip-base --steps 300 --repeats 3 --sizes 1e6 --lanes 1" ;;
      c16l1) args="--skip-base --steps 1000 --repeats 3 --concurrent 16 --lanes 1" ;;
      *) echo "unknown case $c"; continue ;;
    esac
    args="$args --path ${AB_PATH:-graph}"
    for side in A B; do
      pack=$BP; extra=${AB_ARGS:-}; [ $side = A ] && pack=$A extra=
      bench $pack $args $extra > "$D/${c}_${side}${AB_TAG:-}_$round.log" 2>&1
      echo "$c $side${AB_TAG:-} ${extra} round $round: rc=$? $(grep -E '^(base case|long drum)' "$D/${c}_${side}${AB_TAG:-}_$round.log" | awk '{k = ($NF ~ /\./) ? NF-7 : NF-8; printf "%s us/step; ", $k}')"
    done
  done
done
tar -C "$OUT" -czf "$OUT/ab${AB_TAG:-}.tgz" ab && rm -rf "$D"
