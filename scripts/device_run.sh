#!/usr/bin/env bash
# Runs on the GPU test machine (see ../shared/GPU.md) over a copy of the working tree with
# .devpack/ carried: every test binary, the validation on the GPU, the sanitizers on a
# small scene, and the benchmarks. Logs go to $OUT (tarred at the end).
set -u
export LD_LIBRARY_PATH=$PWD/.devpack/lib
B=$PWD/.devpack/bin
# The test binaries were configured with /work/main as the source tree and
# /work/main/build/app/tumbler as the executable.
if [ ! -e /work/main ]; then mkdir -p /work && ln -s "$PWD" /work/main; fi
mkdir -p /work/main/build/app && ln -sf "$B/tumbler" /work/main/build/app/tumbler
L=$OUT/logs; mkdir -p "$L"
nvidia-smi > "$L/nvidia-smi.txt" 2>&1
nproc > "$L/nproc.txt"
step() { local name=$1; shift; echo "== $name"; local t0=$(date +%s); "$@" > "$L/$name.log" 2>&1; local rc=$?; echo "   rc=$rc ($(( $(date +%s) - t0 )) s)"; tail -n 4 "$L/$name.log"; }
step cuda_tests "$B/cuda_tests"
step validate_cuda "$B/tumbler" validate --backend cuda
step bench_cuda "$B/tumbler" bench --backend cuda --steps 2000 --repeats 7
step memcheck compute-sanitizer --tool memcheck --error-exitcode 9 "$B/tumbler" run tests/scenes/sanitizer_tiny.json --backend cuda --out "$L/memcheck_out" --quiet
step racecheck compute-sanitizer --tool racecheck --error-exitcode 9 "$B/tumbler" run tests/scenes/sanitizer_tiny.json --backend cuda --out "$L/racecheck_out" --quiet
step unit_tests "$B/unit_tests"
step physics_tests "$B/physics_tests"
step cli_tests "$B/cli_tests"
step bench_cpu "$B/tumbler" bench --backend cpu --steps 100 --repeats 3
rm -rf "$L/memcheck_out" "$L/racecheck_out"
tar -C "$OUT" -czf "$OUT/logs.tgz" logs && rm -rf "$L"
