add_library(tumbler_study
  hdf5_file.cpp
  result_record.cpp
  snapshot_writer.cpp
  scene_run.cpp
  checkpoint.cpp
  interrupt.cpp
  sampling.cpp
  study_file.cpp
  fidelity_levels.cpp
  point_cache.cpp
  evaluator.cpp
  drivers.cpp
  farm_drivers.cpp
  report.cpp
  confirm.cpp
  atomic_text_file.cpp
  mpi_launch.cpp
)
target_include_directories(tumbler_study PUBLIC ${HDF5_INCLUDE_DIRS})
target_link_libraries(tumbler_study PUBLIC tumbler_backends tumbler_objectives ${HDF5_C_LIBRARIES}
  nlohmann_json::nlohmann_json
  ${TUMBLER_NLOPT_TARGET} PRIVATE tumbler_warnings)
target_compile_definitions(tumbler_study PUBLIC ${HDF5_DEFINITIONS})
add_dependencies(tumbler_study tumbler_git_commit)  # scene_run.cpp records the commit

# The MPI task farm: the real one where MPI was found, else a stub that throws (the CLI
# refuses an MPI launch of such a build first). Only this file includes mpi.h.
if(TUMBLER_WITH_MPI)
  target_sources(tumbler_study PRIVATE mpi_task_farm.cpp)
  target_link_libraries(tumbler_study PRIVATE MPI::MPI_C)
  # mpi.h in a C++ file: the C API only, not the deprecated C++ bindings.
  set_source_files_properties(mpi_task_farm.cpp PROPERTIES
    COMPILE_DEFINITIONS "OMPI_SKIP_MPICXX=1;MPICH_SKIP_MPICXX=1")
else()
  target_sources(tumbler_study PRIVATE mpi_task_farm_none.cpp)
endif()
