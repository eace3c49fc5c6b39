# The CUDA backend. Kernels include the same physics headers as the CPU backend
# (engine/physics/); they are compiled without FMA contraction (--fmad=false) so that the
# device does the same double arithmetic as the host, operation for operation. -lineinfo
# maps the profiler's per-instruction counters (ncu source page) to source lines; it does
# not change the generated code.
#
# TUMBLER_CUDA_FMAD=ON (off by default) lets nvcc contract multiply-adds: an experiment only,
# to measure what the bit-for-bit agreement with the CPU costs in speed (scripts/device_pack.sh
# --fmad builds it in build-fmad/ for scripts/device_ab.sh). Its results differ from the CPU
# reference at rounding level, so the device tests that assert 0.0 fail with it by design.
option(TUMBLER_CUDA_FMAD "contract multiply-adds in device code (experiment; breaks bit-for-bit agreement)" OFF)
if(TUMBLER_CUDA_FMAD)
  set(tumbler_fmad --fmad=true)
else()
  set(tumbler_fmad --fmad=false)
endif()
# TUMBLER_PTXAS_REPORT=ON prints ptxas's resource report (registers, spills, shared memory
# per kernel) into the build log: the figures bench/RESULTS.md quotes. Off by default, as
# it adds about 150 lines to every build.
option(TUMBLER_PTXAS_REPORT "print ptxas's per-kernel resource report while building" OFF)
if(TUMBLER_PTXAS_REPORT)
  set(tumbler_ptxas_report -Xptxas=-v)
endif()
find_package(CUDAToolkit REQUIRED)
add_library(tumbler_cuda
  bandwidth_probe.cu
  contact_law_device.cu
  cuda_simulation.cu
)
target_link_libraries(tumbler_cuda PUBLIC tumbler_engine CUDA::cudart_static PRIVATE tumbler_warnings)
target_compile_options(tumbler_cuda PRIVATE
  $<$<COMPILE_LANGUAGE:CUDA>:${tumbler_fmad} -lineinfo ${tumbler_ptxas_report} --expt-relaxed-constexpr>)
set_target_properties(tumbler_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
