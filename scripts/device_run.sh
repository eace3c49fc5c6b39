#!/usr/bin/env bash
# Runs on the GPU test machine (see ../shared/GPU.md) over a copy of the working tree with
# .devpack/ or .devpack.tar.xz carried (scripts/device_pack.sh): the named stages (default: all), logs to $OUT (tarred at the end).
#   cuda_tests cuda_tests_new pooled speed_accuracy validate bench sizes sizes_persistent concurrent concurrent_persistent ncu
#   overheads phases occupancy ncu_settled sanitizers sync_probe cpu_tests bench_cpu bed paper mpi_one_gpu
#   mpi_multi_gpu ncu_lines shuffled flowing pooled_concurrent cell_order
# paper and speed_accuracy pass --checkpoint-every CKPT (default 120 s): once the CUDA
# backend saves its state (after its device test), a point cut off by a call's limit
# continues in the next call from results/.../cache/checkpoints/ (which travels back in the
# archive).
# paper: the study files named in PAPER (default: arrangements) from studies/paper/, CONC
# points at once (default 16), each stage at most PAPER_TIMEOUT s, starting no point in its
# last PAPER_DRAIN s (--stop-after; finished points stay in the cache), cache results/paper/cache and tables tarred to $OUT/paper.tgz (or paper.tgz.part-*, send_back),
# the checkpoints of points cut off to paper_checkpoints.tgz where they fit. Unpack both here
# (bash scripts/device_unpack.sh FILES_AT)
# before the next call: each call's tree is this checkout again, so a result the device
# wrote that was not copied back here is gone from it at the next call (session 17 lost
# one call's points that way until they were found in its archive). LANES and
# BLOCKS_SM pass --lanes / --blocks-per-sm (pick them from the occupancy stage); CONFIRM
# (a study of studies/paper/) then confirms its best designs (below).
# occupancy: the step kernel's register budgets (BLOCKS, default 4 6 8 blocks/SM) with 1
# and 4 threads per particle on one scene and 16 concurrent scenes, and for 1e6 particles
# with LANES_1E6 (default 1 2) threads per particle.
set -u -o pipefail
# DEADLINE_S (default 570): no stage runs past this many seconds from the start, so the
# logs are always packed before the device call's own limit (600 s) ends it.
T_START=$(date +%s)
# A call may carry the pack compressed (scripts/device_pack.sh writes .devpack.tar.xz); it
# replaces any .devpack a warm machine kept from an earlier call, and is removed once
# unpacked, so that a later call on the same machine carrying .devpack itself does not get
# this call's binaries back.
if [ -f .devpack.tar.xz ]; then
  rm -rf .devpack
  tar -xJf .devpack.tar.xz || { echo "device_run.sh: .devpack.tar.xz did not unpack" >&2; exit 2; }
  rm -f .devpack.tar.xz
fi
export LD_LIBRARY_PATH=$PWD/.devpack/lib
B=$PWD/.devpack/bin
# The test binaries were configured with /work/main as the source tree and
# /work/main/build/app/tumbler as the executable.
if [ ! -e /work/main ]; then mkdir -p /work && ln -s "$PWD" /work/main; fi
mkdir -p /work/main/build/app && ln -sf "$B/tumbler" /work/main/build/app/tumbler
L=$OUT/logs; mkdir -p "$L"
nvidia-smi > "$L/nvidia-smi.txt" 2>&1
nproc > "$L/nproc.txt"
# STOP_ON_FAIL=1: a failing stage ends the run (e.g. no campaign on an engine whose device
# tests failed); the logs are tarred either way.
pack() { tar -C "$OUT" -czf "$OUT/${LOG_TAR:-logs}.tgz" logs && rm -rf "$L"; }
# send_back NAME PATH...: PATHs (under the tree) as $OUT/NAME.tgz, or, when that is over
# the 16 MiB a returned file may have (the checkpoints of several base-case points are),
# as NAME.tgz.part-aa, -ab, ... (here: cat NAME.tgz.part-* | tar -xz). The speed_accuracy
# archive of session 11 (8 checkpoints) did not come back whole.
# At most 8 files and 64 MiB come back in all: it says what it sent, and warns near that.
send_back() { local name=$1; shift
  [ $# -gt 0 ] || { echo "   send_back $name: nothing to send"; return 0; }
  tar -C "$PWD" -czf "$OUT/$name.tgz" "$@" || { echo "   send_back $name: tar failed"; return 1; }
  if [ "$(stat -c %s "$OUT/$name.tgz")" -gt 16000000 ]; then
    split -b 15000000 "$OUT/$name.tgz" "$OUT/$name.tgz.part-" && rm "$OUT/$name.tgz"; fi
  local files bytes; files=$(find "$OUT" -maxdepth 1 -type f | wc -l); bytes=$(du -sb "$OUT" | cut -f1)
  echo "   send_back $name: $(ls "$OUT" | grep -c "^$name\.tgz") file(s); \$OUT now $files files, $bytes bytes"
  if [ "$files" -gt 7 ] || [ "$bytes" -gt 60000000 ]; then echo "   WARNING: near the 8 files / 64 MiB that come back"; fi; }
# send_back_if_room NAME PATH...: send_back, then take it out again if $OUT would pass 7
# files or 62 MiB (room kept for the logs): what is sent this way only saves time (a
# checkpoint), so it must never push a result out of what comes back. Session 17's
# paper.tgz held the cache and 70 MiB of checkpoints in one archive; its last part did not
# come back, and with it went finished points written after the checkpoints.
send_back_if_room() { local name=$1; shift; send_back "$name" "$@" || return 1
  local files bytes; files=$(find "$OUT" -maxdepth 1 -type f | wc -l); bytes=$(du -sb "$OUT" | cut -f1)
  if [ "$files" -gt 7 ] || [ "$bytes" -gt 62000000 ]; then rm -f "$OUT/$name".tgz "$OUT/$name".tgz.part-*
    echo "   send_back $name: taken out again (no room: $files files, $bytes bytes); those runs start over in the next call"; fi; }
step() { local name=$1; shift; echo "== $name"; local t0=$(date +%s)
  local left=$(( ${DEADLINE_S:-570} - (t0 - T_START) )) limit=${STAGE_TIMEOUT:-300}
  [ $left -lt $limit ] && limit=$left
  if [ $limit -lt 5 ]; then echo "   skipped: deadline"; return; fi
  timeout -k 10 "$limit" "$@" > "$L/$name.log" 2>&1; local rc=$?; echo "   rc=$rc ($(( $(date +%s) - t0 )) s)"; tail -n 6 "$L/$name.log"
  if [ $rc -ne 0 ] && [ -n "${STOP_ON_FAIL:-}" ]; then echo "stopping: $name failed"; pack; exit 1; fi; }
# The synccheck question of the graph path on a probe kernel with block-uniform barriers by
# construction (tests/cuda_probes/synccheck_conditional_probe.cu; pack it with the
# binaries); part of the sanitizers stage, and a stage of its own (sync_probe).
sync_probe() {
  [ -x "$B/synccheck_conditional_probe" ] || { echo "   sync_probe: no probe in the pack"; return 0; }
  for m in plain graph conditional conditional_noflag; do
    STOP_ON_FAIL= step synccheck_probe_$m compute-sanitizer --tool synccheck --error-exitcode 9 --print-limit 4 "$B/synccheck_conditional_probe" $m
  done
  for m in plain graph conditional; do  # the engine's own sum_chunks
    STOP_ON_FAIL= step synccheck_engine_$m compute-sanitizer --tool synccheck --error-exitcode 9 --print-limit 4 "$B/synccheck_conditional_probe" $m engine
  done; }
# The MPI stages' launcher (root on the device machine; more ranks than cores at times).
mpi="mpirun --allow-run-as-root --oversubscribe -x LD_LIBRARY_PATH"
stages=${*:-cuda_tests validate bench sizes concurrent ncu sanitizers cpu_tests bench_cpu}
# Here a GPU test that finds no usable device fails instead of skipping
# (tests/require_device.hpp): a broken driver must not pass the stage as a row of skips.
export TUMBLER_REQUIRE_GPU=1
for s in $stages; do
  case $s in
    # CUDA_FILTER: a gtest filter for the device tests (default: all); cuda_tests_new runs
    # the tests of code that has not passed on a device yet (NEW_TESTS), never stopping the run.
    cuda_tests) step cuda_tests "$B/cuda_tests" --gtest_filter="${CUDA_FILTER:-*}" ;;
    # Checkpoints on the device only once the state round trip has passed there: if its
    # test did not pass in this call, the later stages write none (CKPT=0).
    cuda_tests_new) STOP_ON_FAIL= step cuda_tests_new "$B/cuda_tests" --gtest_filter="${NEW_TESTS:-*Pooled*:*SavedState*}"
      grep -q '^\[       OK \] CudaBackend.ContinuingFromASavedState' "$L/cuda_tests_new.log" || { CKPT=0; echo "   no device checkpoints in this call (state round trip not passed)"; } ;;
    validate) step validate_cuda "$B/tumbler" validate --backend cuda ;;
    # Where the time goes: each single scene's step split into its parts (bench --phases),
    # at the reference and the screening fidelity, and for 1e6 particles.
    # PHASE_SETS (default: base screening 1e6; also pooled_1e6, skin, float, float_1e6) picks which.
    phases) for ps in ${PHASE_SETS:-base screening 1e6}; do case $ps in
           base) step phases_base "$B/tumbler" bench --backend cuda --steps 1000 --repeats 3 --phases ;;
           screening) step phases_screening "$B/tumbler" bench --backend cuda --steps 1000 --repeats 3 --phases --fidelity screening ;;
           # --no-pooled: the per-particle kernel, whose phase 1 can be timed alone and which
           # the float step (no pooled kernel) is compared with; the pooled default is set
           # pooled_1e6.
           1e6) step phases_1e6 "$B/tumbler" bench --backend cuda --skip-base --steps 500 --repeats 3 --sizes 1e6 --lanes 1 --phases --no-pooled ;;
           pooled_1e6) step phases_pooled_1e6 "$B/tumbler" bench --backend cuda --skip-base --steps 500 --repeats 3 --sizes 1e6 --lanes 1 --phases --pooled ;;
           # the base case with half the Verlet skin (studies/bench/README.md)
           skin) step phases_skin "$B/tumbler" bench --backend cuda --base-case studies/bench/base_case_skin_0.1d.json --steps 1000 --repeats 3 --phases ;;
           # the base case with the contact law in float (studies/bench/README.md) against
           # the same in double: how much of the step is the law's FP64 chain
           # Both on the graph path: float forces have no persistent kernel, and the double
           # base case would otherwise take it (auto), mixing the path into the comparison.
           float) step phases_double_graph "$B/tumbler" bench --backend cuda --steps 1000 --repeats 3 --phases --path graph
                  step phases_float "$B/tumbler" bench --backend cuda --base-case studies/bench/base_case_float_forces.json --steps 1000 --repeats 3 --phases --path graph ;;
           # the same at 1e6 particles (1 thread each), where the card is full and the
           # FP64 pipe's throughput, not one warp's chain, could bound the step (session 26:
           # float saved 2 % of the base case's step kernel); its double twin is set 1e6.
           float_1e6) step phases_float_1e6 "$B/tumbler" bench --backend cuda --base-case studies/bench/base_case_float_forces.json --skip-base --steps 500 --repeats 3 --sizes 1e6 --lanes 1 --phases ;;
           *) echo "unknown phase set $ps" ;;
         esac; done ;;
    occupancy) for b in ${BLOCKS:-4 6 8}; do
           for l in 1 4; do
             step occupancy_base_${l}_$b "$B/tumbler" bench --backend cuda --steps 1000 --repeats 3 --lanes $l --blocks-per-sm $b --concurrent 1 16 --skip-base --path graph
           done
           for l in ${LANES_1E6:-1 2}; do
             # 6 and 8 blocks/SM are compiled for 1 and 4 lanes only
             [ $b -ne 4 ] && [ $l -ne 1 ] && [ $l -ne 4 ] && continue
             # --no-pooled: every budget on the same (per-particle) kernel
             step occupancy_1e6_${l}_$b "$B/tumbler" bench --backend cuda --skip-base --steps 300 --repeats 3 --sizes 1e6 --lanes $l --blocks-per-sm $b --no-pooled
           done
         done ;;
    # Pooled contact evaluation against the per-particle one, in the same call: the base
    # case (one scene, 16 concurrent) with 4 and 1 lanes, and 1e6 particles with 1 lane.
    # Both sides named (--no-pooled, --pooled): the default pools at 1e6 since session 28.
    # POOLED_LANES (default 4 1) and POOLED_1E6 (default 1; 0 leaves the 1e6 pair out).
    pooled) for l in ${POOLED_LANES:-4 1}; do
           for p in --no-pooled --pooled; do
             step pooled_base_${l}_${p#--} "$B/tumbler" bench --backend cuda --skip-base --steps 1000 --repeats 3 --lanes $l --concurrent 1 16 --path graph $p
           done
         done
         for p in --no-pooled --pooled; do
           [ "${POOLED_1E6:-1}" = 0 ] && break
           step pooled_1e6_${p#--} "$B/tumbler" bench --backend cuda --skip-base --steps 300 --repeats 3 --sizes 1e6 --lanes 1 $p
         done ;;
    # The pooled evaluation on a settled and on a flowing bed (bench --flow-time FLOW_TIME,
    # default 0.5 s of the drum turning after the settling; bench/RESULTS.md session 27:
    # a flowing bed's warps have more idle contact-law rounds): the base case (graph, 4
    # lanes) and 1e6 particles (1 lane), each --no-pooled and --pooled.
    flowing) for f in 0 ${FLOW_TIME:-0.5}; do
           for p in --no-pooled --pooled; do
             step flow_${f}_base_${p#--} "$B/tumbler" bench --backend cuda --skip-base --flow-time $f --steps 1000 --repeats 3 --concurrent 1 --lanes 4 --path graph $p
             step flow_${f}_1e6_${p#--} "$B/tumbler" bench --backend cuda --skip-base --flow-time $f --steps 300 --repeats 3 --sizes 1e6 --lanes 1 $p
           done
         done ;;
    # Whether the default should pool concurrent scenes too (engine/cuda_execution.hpp
    # resolved_pooled pools only one lane on a full card; session 28 measured 16 base cases
    # once: pooled at 1 lane 1.8 % slower settled, 6 % faster flowing than 2 lanes per
    # particle): 4, 16 and 32 concurrent base cases, settled and after FLOW_TIME of flow.
    pooled_concurrent) for f in ${FLOW_TIME:-0.5} 0; do
           for p in "--no-pooled" "--pooled --lanes 1"; do
             step conc_${f}_${p//[ -]/} "$B/tumbler" bench --backend cuda --skip-base --flow-time $f --steps 1000 --repeats 3 --concurrent 4 16 32 $p
           done
         done ;;
    # The cells numbered x fastest (the default) against along the drum's axis first
    # (bench --cell-order axial, engine/cuda/cell_grid.hpp: the initial lattice's order,
    # which stepped 6 % faster at 1e6 unsorted than the same bed sorted x fastest in
    # session 28), on a shuffled bed (both sort it before the first step) and after
    # FLOW_TIME of flow: 1e6 particles, the base case and 16 concurrent base cases.
    cell_order) for o in xyz axial; do
           step cells_${o}_1e6_shuffled "$B/tumbler" bench --backend cuda --skip-base --steps 300 --repeats 3 --sizes 1e6 --lanes 1 --shuffled --cell-order $o
           step cells_${o}_1e6_flow "$B/tumbler" bench --backend cuda --skip-base --flow-time ${FLOW_TIME:-0.5} --steps 300 --repeats 3 --sizes 1e6 --lanes 1 --cell-order $o
           step cells_${o}_base "$B/tumbler" bench --backend cuda --steps 1000 --repeats 3 --shuffled --concurrent 16 --cell-order $o
         done ;;
    # Particle order and the sort by cell: the settled lattice's nearly spatial order never
    # sorted (--reorder-every 0, the benchmark's layout before session 21), a random order
    # (bench --shuffled: the layout after mixing) sorted by cell before the first step
    # (the default, neighbours.reorder_every 50), and a random order never sorted; the base
    # case, 16 concurrent base cases and 1e6 particles.
    shuffled) for o in settled shuffled unsorted; do
           case $o in settled) opt="--reorder-every 0" ;; shuffled) opt="--shuffled" ;; unsorted) opt="--shuffled --reorder-every 0" ;; esac
           step order_base_$o "$B/tumbler" bench --backend cuda --steps 1000 --repeats 3 $opt
           step order_16_$o "$B/tumbler" bench --backend cuda --skip-base --steps 1000 --repeats 3 --concurrent 16 $opt
           step order_1e6_$o "$B/tumbler" bench --backend cuda --skip-base --steps 300 --repeats 3 --sizes 1e6 --lanes 1 $opt
         done ;;
    bench) step bench_cuda "$B/tumbler" bench --backend cuda --steps 2000 --repeats 7 --variants ;;
    sizes) step bench_sizes "$B/tumbler" bench --backend cuda --skip-base --steps 1000 --repeats 3 --sizes 1e5 1e6 1e7 ;;
    sizes_persistent) step bench_sizes_persistent "$B/tumbler" bench --backend cuda --skip-base --steps 1000 --repeats 3 --sizes 1e5 1e6 --path persistent ;;
    concurrent_persistent) step bench_concurrent_persistent "$B/tumbler" bench --backend cuda --skip-base --steps 1000 --repeats 3 --concurrent 1 4 16 --path persistent ;;
    concurrent) step bench_concurrent "$B/tumbler" bench --backend cuda --skip-base --steps 1000 --repeats 3 --concurrent 1 4 16 32 ;;
    # ncu cannot profile kernel nodes of graphs with conditional nodes: profile the plain
    # path (settle 1000 step kernels + 100 warm-up, then the timed ones).
    ncu) M=gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum,lts__t_bytes.sum,sm__warps_active.avg.pct_of_peak_sustained_active,smsp__inst_executed.sum,sm__pipe_fp64_cycles_active.avg.pct_of_peak_sustained_active
         step ncu_base ncu --clock-control none -k regex:step_kernel -s 1150 -c 1 --metrics $M --section WarpStateStats \
           "$B/tumbler" bench --backend cuda --skip-base --settle-time 0.001 --steps 100 --repeats 1 --concurrent 1 --path plain --lanes 4
         step ncu_1e6 ncu --clock-control none -k regex:step_kernel -s 1150 -c 1 --metrics $M \
           "$B/tumbler" bench --backend cuda --skip-base --settle-time 0.001 --steps 100 --repeats 1 --sizes 1e6 --path plain --lanes 1 ;;
    # The step kernel of the settled bed (bench settles 0.1 s first; ncu looks only at the
    # timed steps, which bench brackets with cudaProfilerStart/Stop, and skips 10 of them):
    # its duration with warm caches, the full section set, and per-instruction stall
    # samples (source page, SASS with line info). The machine code and resource use of
    # every kernel go along (cuobjdump).
    # NCU_SCENE (default --concurrent 1: the base case) picks the scene, e.g. "--sizes 1e6".
    ncu_settled) R=$L/step_settled
         step ncu_settled ncu --clock-control none --cache-control none --profile-from-start off -k regex:step_kernel -s 10 -c 1 --set full -o "$R" \
           "$B/tumbler" bench --backend cuda --skip-base --settle-time 0.1 --steps 100 --repeats 1 ${NCU_SCENE:---concurrent 1} --path plain --lanes ${LANES:-4}
         step ncu_settled_details ncu -i "$R.ncu-rep" --page details
         step ncu_settled_source ncu -i "$R.ncu-rep" --page source --print-source sass --csv
         rm -f "$R.ncu-rep"
         step sass bash -c "set -o pipefail; cuobjdump -sass '$B/tumbler' | gzip > '$L/sass.txt.gz'"
         step res_usage cuobjdump -res-usage "$B/tumbler" ;;
    # Where the warps of the settled scene's step kernel wait, per SASS instruction, sampled
    # every 32 cycles (session 20: ncu's CUDA-source page came back without metrics, and
    # the phase-1 kernel of bench --phases was not found by -k regex:touch_phase).
    ncu_lines) R=$L/lines; A="--clock-control none --cache-control none --warp-sampling-interval 0 --section WarpStateStats --section SourceCounters --section InstructionStats"
         step ncu_lines ncu $A --profile-from-start off -k regex:step_kernel -s 10 -c 1 -o "$R" \
           "$B/tumbler" bench --backend cuda --skip-base --settle-time 0.1 --steps 100 --repeats 1 ${NCU_SCENE:---concurrent 1} --path plain --lanes ${LANES:-4}
         for r in "$R"; do
           ncu -i "$r.ncu-rep" --page source --print-source cuda --csv > "$r.cuda.csv" 2>&1
           ncu -i "$r.ncu-rep" --page source --print-source sass --csv 2>&1 | gzip > "$r.sass.csv.gz"
           ncu -i "$r.ncu-rep" --page details > "$r.details.txt" 2>&1
           rm -f "$r.ncu-rep"
         done ;;
    # GPU time per 100 steps of the graph and persistent paths (warm caches), to separate
    # the in-graph overhead from the host round trip every 100 steps.
    overheads) T="$B/tumbler bench --backend cuda --skip-base --settle-time 0.001 --steps 200 --repeats 1 --concurrent 1 --lanes 4"
         step ncu_persistent ncu --clock-control none --cache-control none -k regex:persistent -s 12 -c 3 --metrics gpu__time_duration.sum $T --path persistent
         step ncu_graph ncu --clock-control none --cache-control none --graph-profiling graph -c 40 --metrics gpu__time_duration.sum $T --path graph
         step bench_json "$B/tumbler" bench --backend cuda --steps 2000 --repeats 3 --json --lanes 4 --path persistent ;;
    sanitizers)
      step memcheck compute-sanitizer --tool memcheck --error-exitcode 9 "$B/tumbler" run tests/scenes/sanitizer_tiny.json --backend cuda --out "$L/memcheck_out" --quiet
      step racecheck compute-sanitizer --tool racecheck --error-exitcode 9 "$B/tumbler" run tests/scenes/sanitizer_tiny.json --backend cuda --out "$L/racecheck_out" --quiet
      # synccheck on the graph path (tumbler run's default before session 21) reports 128 "divergent thread(s)
      # in warp" barrier errors in CUB's BlockReduce of sum_chunks, a rebuild kernel inside
      # a conditional node's body, and aborts it; the same kernels launched plainly are clean
      # (H100, 2026-12-15; README, issue 3). Both are run: the plain path must stay clean,
      # the graph path's report is kept (not stopping the run) until it is explained.
      S="$B/tumbler bench --backend cuda --base-case tests/scenes/sanitizer_tiny.json --skip-base --settle-time 0.001 --steps 100 --repeats 1 --concurrent 1"
      step synccheck_plain compute-sanitizer --tool synccheck --error-exitcode 9 $S --path plain --lanes 4
      STOP_ON_FAIL= step synccheck_graph compute-sanitizer --tool synccheck --error-exitcode 9 --print-limit 4 $S --path graph --lanes 4
      sync_probe
      # The pooled kernel's warp-level exchanges run on a tiny scene only under --pooled (the
      # default pools above 7e4 particles on the card): racecheck and synccheck see them through bench.
      P="$B/tumbler bench --backend cuda --base-case tests/scenes/sanitizer_tiny.json --skip-base --settle-time 0.001 --steps 100 --repeats 1 --concurrent 1 --path plain --pooled"
      step racecheck_pooled4 compute-sanitizer --tool racecheck --error-exitcode 9 $P --lanes 4
      step synccheck_pooled4 compute-sanitizer --tool synccheck --error-exitcode 9 $P --lanes 4
      step racecheck_pooled1 compute-sanitizer --tool racecheck --error-exitcode 9 $P --lanes 1
      rm -rf "$L/memcheck_out" "$L/racecheck_out" ;;
    sync_probe) sync_probe ;;
    cpu_tests)
      step unit_tests "$B/unit_tests"
      step physics_tests "$B/physics_tests"
      step cli_tests "$B/cli_tests" ;;
    paper)
      for p in ${PAPER:-arrangements}; do
        driver=sweep; grep -q '"driver": *"optimise"' studies/paper/$p.json && driver=optimise
        # --stop-after: no point starts later than PAPER_DRAIN s (default 200, about one
        # 30-s screening point with 8 on the card) before the stage's limit, so the points
        # in flight finish and are cached instead of being killed with the stage (exit 4:
        # points left for the next call).
        lim=${PAPER_TIMEOUT:-${STAGE_TIMEOUT:-300}}; left=$(( ${DEADLINE_S:-570} - ($(date +%s) - T_START) ))
        [ $left -lt $lim ] && lim=$left
        stop=$(( lim - ${PAPER_DRAIN:-200} )); [ $stop -lt 0 ] && stop=0
        STOP_ON_FAIL= STAGE_TIMEOUT=$lim step paper_$p "$B/tumbler" $driver studies/paper/$p.json --cache results/paper/cache --concurrent "${CONC:-16}" ${LANES:+--lanes $LANES} ${BLOCKS_SM:+--blocks-per-sm $BLOCKS_SM} ${POOLED:+--pooled} --stop-after $stop --checkpoint-every ${CKPT:-120} --no-plots
      done
      # CONFIRM: `tumbler confirm` of that study's CONFIRM_BEST best designs (default 1) at
      # CONFIRM_FIDELITY (default fine: docs/speed_accuracy.md) with CONFIRM_REPS seeds
      # (default 3), in the time left.
      # CONFIRM_FIDELITY may name several levels, confirmed one after the other, each into
      # results/paper/<CONFIRM>_confirm_<level>/ (confirm.csv: scripts/paper_tables.py).
      # A production run (dt = 1e-6 s) of the best design is about 1e7 steps (it stops once
      # M >= 0.95 for a revolution): list the cheap level first.
      if [ -n "${CONFIRM:-}" ]; then
        for fid in ${CONFIRM_FIDELITY:-fine}; do
          lim=$(( ${DEADLINE_S:-570} - ($(date +%s) - T_START) )); stop=$(( lim - ${PAPER_DRAIN:-200} )); [ $stop -lt 0 ] && stop=0
          STOP_ON_FAIL= STAGE_TIMEOUT=$lim step confirm_${CONFIRM}_$fid "$B/tumbler" confirm studies/paper/$CONFIRM.json --cache results/paper/cache --best "${CONFIRM_BEST:-1}" --replicates "${CONFIRM_REPS:-3}" --fidelity "$fid" --concurrent "${CONC:-16}" ${LANES:+--lanes $LANES} ${BLOCKS_SM:+--blocks-per-sm $BLOCKS_SM} ${POOLED:+--pooled} --stop-after $stop --checkpoint-every ${CKPT:-120} --no-plots --out "results/paper/${CONFIRM}_confirm_$fid"
        done
      fi
      # The finished points and tables first and whole; the checkpoints of points cut off
      # (up to 25 MiB each at R = 100 mm) after them, only where they fit.
      send_back paper --exclude=results/paper/cache/checkpoints $(ls -d results/paper/cache results/paper_* results/paper/*_confirm_* 2>/dev/null)
      [ -d results/paper/cache/checkpoints ] && send_back_if_room paper_checkpoints results/paper/cache/checkpoints ;;
    # Speed against accuracy on the base case (issue 5): studies/speed_accuracy.json (31
    # points, t_max 5 s; estimated from session 3's concurrent rate, not run: about 515 s
    # of card time in all) with SA_CONC points at once (default 6: the study lists its six
    # reference-step points first, 5.3e6 steps each, about 345 s together; the others then
    # about 80 s), no point started in the
    # stage's last SA_DRAIN s (default 120); give it a call of its own (after cuda_tests at
    # most). The cache comes back as speed_accuracy.tgz (or its parts, send_back). Here: unpack it, then
    #   bash scripts/speed_accuracy.sh studies/speed_accuracy.json --cache results/speed_accuracy/cache
    speed_accuracy)
      lim=${SA_TIMEOUT:-${STAGE_TIMEOUT:-300}}; left=$(( ${DEADLINE_S:-570} - ($(date +%s) - T_START) ))
      [ $left -lt $lim ] && lim=$left
      stop=$(( lim - ${SA_DRAIN:-120} )); [ $stop -lt 0 ] && stop=0
      STOP_ON_FAIL= STAGE_TIMEOUT=$lim step speed_accuracy "$B/tumbler" sweep studies/speed_accuracy.json --backend cuda --cache results/speed_accuracy/cache --concurrent "${SA_CONC:-6}" --stop-after $stop --checkpoint-every ${CKPT:-120} --no-plots
      send_back speed_accuracy results/speed_accuracy ;;
    # Pictures of the bed (issue 7): none / traditional / alternate at the screening level,
    # 10 s of rotation, snapshots every 5 s (scripts/plot_bed.py draws them).
    bed) for a in none traditional alternate; do
           STOP_ON_FAIL= step bed_$a "$B/tumbler" run studies/paper/bed_$a.json --backend cuda --snapshot-interval 5 --out results/paper_bed/$a --quiet
         done
         # The machine's python3 has matplotlib and h5py.
         STOP_ON_FAIL= step bed_plot python3 scripts/plot_bed.py results/paper_bed/bed.png results/paper_bed/none results/paper_bed/traditional results/paper_bed/alternate --label none --label traditional --label alternate
         STOP_ON_FAIL= step bed_plot_start python3 scripts/plot_bed.py results/paper_bed/bed_start.png results/paper_bed/none results/paper_bed/traditional results/paper_bed/alternate --label none --label traditional --label alternate --frame 0 ;;
    # Issue 8 on a one-GPU machine: the baffle-count table (screening) once in one process
    # (CONC points at once) and once as mpirun -n RANKS (rank 0 hands out points; the
    # workers share the GPU, each point on its own stream); wall times in the logs, and
    # the two tables compared column by column (every column but wall times and hosts).
    mpi_one_gpu)
      # MPI_STUDY (default baffle_count) from studies/paper/, MPI_BACKEND (default: the
      # study's), e.g. cuda for the half-scale table (baffle_count_half_scale_cpu: 1,754
      # grains and 20 s of mixing a point against the base table's 14,030 and 30 s).
      ms=studies/paper/${MPI_STUDY:-baffle_count}.json
      # Not --quiet: each point's wall time is in the logs. MPI_TIMEOUT (default 2.5x
      # STAGE_TIMEOUT) for the ranks: in session 16 (H200, 4 workers, baffle_count_half_scale_cpu
      # on cuda) the serial run took 89 s and the ranks had not finished in 150 s (likely,
      # not measured: four processes' contexts time-slice the card, where one process's
      # streams share it). A cut-off
      # run still says its rate: the cache entries it finished, with their times.
      rm -rf /tmp/mpi_c1 /tmp/mpi_c2  # a warm machine keeps /tmp: each run starts from an empty cache
      STOP_ON_FAIL= step mpi_serial "$B/tumbler" sweep $ms ${MPI_BACKEND:+--backend $MPI_BACKEND} --cache /tmp/mpi_c1 --out "$L/mpi_serial" --concurrent "${CONC:-4}" --no-plots
      # MPS=1: the ranks share the card through an MPS daemon of this call's own (pipe and
      # log directories under /tmp, quit after the ranks; the card's compute mode is left
      # alone), to test whether the contexts' time-slicing is what made them slower.
      echo "MPS daemon before the ranks: $(pgrep -a nvidia-cuda-mps || echo none); MPS=${MPS:-0}" | tee "$L/mpi_mps.txt"
      mps_x=
      if [ "${MPS:-0}" = 1 ]; then
        if ! command -v nvidia-cuda-mps-control > /dev/null; then
          echo "MPS=1 but no nvidia-cuda-mps-control here: the ranks run without MPS" | tee -a "$L/mpi_mps.txt"
        else
          # A warm machine may keep a killed call's pipes: start from empty directories.
          echo quit | CUDA_MPS_PIPE_DIRECTORY=/tmp/mps_pipe timeout 10 nvidia-cuda-mps-control > /dev/null 2>&1
          rm -rf /tmp/mps_pipe /tmp/mps_log && mkdir -p /tmp/mps_pipe /tmp/mps_log
          export CUDA_MPS_PIPE_DIRECTORY=/tmp/mps_pipe CUDA_MPS_LOG_DIRECTORY=/tmp/mps_log
          if nvidia-cuda-mps-control -d >> "$L/mpi_mps.txt" 2>&1; then
            mps_x="-x CUDA_MPS_PIPE_DIRECTORY -x CUDA_MPS_LOG_DIRECTORY"
            echo "MPS daemon started" | tee -a "$L/mpi_mps.txt"
          else
            echo "MPS daemon did not start: the ranks run without MPS" | tee -a "$L/mpi_mps.txt"
            unset CUDA_MPS_PIPE_DIRECTORY CUDA_MPS_LOG_DIRECTORY
          fi
        fi
      fi
      STOP_ON_FAIL= STAGE_TIMEOUT=${MPI_TIMEOUT:-$(( ${STAGE_TIMEOUT:-300} * 5 / 2 ))} step mpi_ranks $mpi $mps_x -n "${RANKS:-5}" "$B/tumbler" sweep $ms ${MPI_BACKEND:+--backend $MPI_BACKEND} --cache /tmp/mpi_c2 --out "$L/mpi_ranks" --no-plots
      if [ -n "$mps_x" ]; then
        echo quit | timeout 10 nvidia-cuda-mps-control >> "$L/mpi_mps.txt" 2>&1
        cp /tmp/mps_log/control.log "$L/mps_control.log" 2>/dev/null
        unset CUDA_MPS_PIPE_DIRECTORY CUDA_MPS_LOG_DIRECTORY
      fi
      for c in /tmp/mpi_c1 /tmp/mpi_c2; do echo "$c: $(ls $c/*.h5 2>/dev/null | wc -l) points cached"; stat -c '%y %n' $c/*.h5 2>/dev/null | sort; done > "$L/mpi_cached_points.txt"
      head -n 1 "$L/mpi_cached_points.txt"; grep "points cached" "$L/mpi_cached_points.txt" | tail -n 1
      STOP_ON_FAIL= step mpi_compare python3 scripts/compare_tables.py "$L/mpi_serial/evaluations.csv" "$L/mpi_ranks/evaluations.csv" ;;
    # Issue 8 on a machine of G >= 2 GPUs (a kind with several lent): the table MPI_STUDY
    # (default baffle_count) once for each K of MPI_GPUS (default 1 2 4 8; those above G are
    # skipped) as `mpirun -n K+1`: rank 0 hands out the points, worker r (local rank r) runs
    # on GPU r % G (engine::select_cuda_device_for_local_rank), CONC points at once (default
    # 4), each K into its own cache. Meanwhile `nvidia-smi dmon` samples every GPU's
    # utilisation once a second (mpi_gpus_K_dmon.log). mpi_gpus_rates.txt: each K's points
    # cached, wall seconds and points per hour, and the mean SM utilisation of each GPU over
    # the samples; then each K's table is compared with K = 1's (the same seeds), column by
    # column. Each K is one step (STAGE_TIMEOUT): size MPI_STUDY and DEADLINE_S so that they
    # all fit, or pass fewer MPI_GPUS. The half-scale table (MPI_STUDY=
    # baffle_count_half_scale_cpu: 15 points of 1,754 grains) took 89 s in one process at
    # CONC=4 on one H200 (bench/RESULTS.md); the base drum's table 4 is 8x the grains.
    # Not yet run: no kind with several GPUs has been lent (scripts/mpi_gpu_rate.py and
    # compare_tables.py are tested on made-up inputs: tests/scripts/test_table_scripts.sh).
    mpi_multi_gpu)
      ms=studies/paper/${MPI_STUDY:-baffle_count}.json
      G=$(nvidia-smi -L 2>/dev/null | grep -c '^GPU')
      echo "   $G GPU(s)"; : > "$L/mpi_gpus_rates.txt"
      for K in ${MPI_GPUS:-1 2 4 8}; do
        [ "$K" -le "$G" ] || { echo "   K = $K: skipped ($G GPUs)"; continue; }
        rm -rf /tmp/mpi_g$K  # a warm machine keeps /tmp: old entries would count as points
        nvidia-smi dmon -s u -d 1 > "$L/mpi_gpus_${K}_dmon.log" 2>&1 & dmon=$!
        t0=$(date +%s.%N)
        STOP_ON_FAIL= step mpi_gpus_$K $mpi -n $(( K + 1 )) "$B/tumbler" sweep $ms --backend cuda --cache /tmp/mpi_g$K --out "$L/mpi_gpus_$K" --concurrent "${CONC:-4}" --no-plots
        t1=$(date +%s.%N); kill $dmon 2>/dev/null; wait $dmon 2>/dev/null
        python3 scripts/mpi_gpu_rate.py "$K" /tmp/mpi_g$K "$t0" "$t1" "$L/mpi_gpus_${K}_dmon.log" | tee -a "$L/mpi_gpus_rates.txt"
      done
      for K in ${MPI_GPUS:-1 2 4 8}; do
        [ "$K" -gt 1 ] && [ "$K" -le "$G" ] || continue
        STOP_ON_FAIL= step mpi_gpus_compare_$K python3 scripts/compare_tables.py "$L/mpi_gpus_1/evaluations.csv" "$L/mpi_gpus_$K/evaluations.csv"
      done ;;
    bench_cpu) step bench_cpu "$B/tumbler" bench --backend cpu --steps 100 --repeats 3 --sizes 1e5 ;;
    *) echo "unknown stage $s" ;;
  esac
done
pack
