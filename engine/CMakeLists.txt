# The engine core: scene, packing, the Simulation protocol, and the CPU backend.
add_library(tumbler_engine
  scene.cpp
  scene_file.cpp
  json_file.cpp
  packing.cpp
  simulation.cpp
  physics_setup.cpp
  cpu/neighbour_list.cpp
  cpu/cpu_simulation.cpp
)
target_include_directories(tumbler_engine PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(tumbler_engine PUBLIC nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX
  PRIVATE tumbler_warnings)

if(TUMBLER_WITH_CUDA)
  add_subdirectory(cuda)
endif()

# make_simulation(): the one place that knows every backend.
add_library(tumbler_backends backends.cpp)
target_link_libraries(tumbler_backends PUBLIC tumbler_engine PRIVATE tumbler_warnings)
if(TUMBLER_WITH_CUDA)
  target_link_libraries(tumbler_backends PUBLIC tumbler_cuda)
  target_compile_definitions(tumbler_backends PUBLIC TUMBLER_HAVE_CUDA)
endif()

add_library(tumbler_validation
  validation/validation_cases.cpp
)
target_link_libraries(tumbler_validation PUBLIC tumbler_backends tumbler_objectives
  PRIVATE tumbler_warnings)
