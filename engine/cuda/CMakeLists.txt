# CUDA code. For now: the shared physics headers compiled for the device, with a kernel
# that evaluates the contact law on the GPU so a test can hold it bit-equal to the host.
# The full CUDA backend (issue 3) will live here too.
add_library(tumbler_cuda_physics contact_law_device.cu)
target_include_directories(tumbler_cuda_physics PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_options(tumbler_cuda_physics PRIVATE
  $<$<COMPILE_LANGUAGE:CUDA>:--fmad=false -Xptxas=-v>)
set_target_properties(tumbler_cuda_physics PROPERTIES CUDA_SEPARABLE_COMPILATION OFF
  POSITION_INDEPENDENT_CODE ON)
find_package(CUDAToolkit REQUIRED)
target_link_libraries(tumbler_cuda_physics PUBLIC CUDA::cudart)
