add_library(tumbler_study
  hdf5_file.cpp
  result_record.cpp
  snapshot_writer.cpp
  scene_run.cpp
  sampling.cpp
  study_file.cpp
  fidelity_levels.cpp
  point_cache.cpp
  evaluator.cpp
  drivers.cpp
  report.cpp
  atomic_text_file.cpp
)
target_include_directories(tumbler_study PUBLIC ${HDF5_INCLUDE_DIRS})
target_link_libraries(tumbler_study PUBLIC tumbler_backends tumbler_objectives ${HDF5_C_LIBRARIES}
  nlohmann_json::nlohmann_json
  ${TUMBLER_NLOPT_TARGET} PRIVATE tumbler_warnings)
target_compile_definitions(tumbler_study PUBLIC ${HDF5_DEFINITIONS})
