add_library(tumbler_engine
  scene.cpp
  scene_file.cpp
  packing.cpp
  cpu/neighbour_list.cpp
  cpu/cpu_simulation.cpp
  simulation.cpp
)
target_include_directories(tumbler_engine PUBLIC ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(tumbler_engine PUBLIC nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX
  PRIVATE tumbler_warnings)

add_library(tumbler_validation
  validation/validation_cases.cpp
)
target_link_libraries(tumbler_validation PUBLIC tumbler_engine tumbler_objectives PRIVATE tumbler_warnings)

if(TUMBLER_WITH_CUDA)
  add_subdirectory(cuda)
endif()
