# The CUDA backend. Kernels include the same physics headers as the CPU backend
# (engine/physics/); they are compiled without FMA contraction (--fmad=false) so that the
# device does the same double arithmetic as the host, operation for operation. -lineinfo
# maps the profiler's per-instruction counters (ncu source page) to source lines; it does
# not change the generated code.
find_package(CUDAToolkit REQUIRED)
add_library(tumbler_cuda
  bandwidth_probe.cu
  contact_law_device.cu
  cuda_simulation.cu
)
target_link_libraries(tumbler_cuda PUBLIC tumbler_engine CUDA::cudart_static PRIVATE tumbler_warnings)
target_compile_options(tumbler_cuda PRIVATE
  $<$<COMPILE_LANGUAGE:CUDA>:--fmad=false -lineinfo -Xptxas=-v --expt-relaxed-constexpr>)
set_target_properties(tumbler_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
