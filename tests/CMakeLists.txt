include(GoogleTest)
find_package(GTest REQUIRED)

# Labels: "unit" tests are fast and run under the sanitizers in CI; "physics" tests run
# whole simulations (validation against closed forms); "cli" tests drive the executable;
# "mpi" tests (also labelled cli) drive it under mpirun.
function(tumbler_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tumbler_study tumbler_validation tumbler_objectives
    tumbler_backends tumbler_engine GTest::gtest_main tumbler_warnings)
  target_compile_definitions(${name} PRIVATE
    TUMBLER_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    TUMBLER_EXECUTABLE="$<TARGET_FILE:tumbler>")
  # ctest runs the tests side by side (-j): one OpenMP thread each, so parallel tests never
  # oversubscribe the cores. DISCOVERY_TIMEOUT comes before PROPERTIES (after it, it ends
  # the property list and ENVIRONMENT was never applied), and ENVIRONMENT holds one entry:
  # gtest_discover_tests loses the second entry of a list-valued property.
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${label}
    ENVIRONMENT "OMP_NUM_THREADS=1")
endfunction()

tumbler_test(unit_tests unit
  test_contact_law.cpp
  test_wall_geometry.cpp
  test_scene_file.cpp
  test_bad_scenes.cpp
  test_lacey.cpp
  test_axial_transport.cpp
  test_mixing_time.cpp
  test_angle_of_repose.cpp
  test_result_record.cpp
  test_report.cpp
  test_snapshot_writer.cpp
  test_neighbour_list.cpp
  test_sampling.cpp
  test_study_file.cpp
  test_point_cache.cpp
  test_drivers.cpp
  test_fidelity_levels.cpp
  test_farm_drivers.cpp
  test_paper_studies.cpp
  test_pool_entry.cpp
  test_cell_order.cpp
  test_cell_grid.cpp
  test_checkpoint.cpp
  test_cuda_execution.cpp
  test_mixing_stop_rule.cpp
)

tumbler_test(physics_tests physics
  test_validation_cases.cpp
  test_engine_invariants.cpp
  test_drum_repose.cpp
  test_stability_detection.cpp
  test_scene_run.cpp
)

tumbler_test(cli_tests cli
  test_cli.cpp
  test_study_cli.cpp
)
add_dependencies(cli_tests tumbler)

# The device tooling's unpacking of a call's archives (scripts/device_unpack.sh), on
# made-up archives: a lost or overwritten result there is work lost on the GPU.
add_test(NAME Scripts.DeviceUnpackKeepsEveryResult
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_device_unpack.sh)
set_tests_properties(Scripts.DeviceUnpackKeepsEveryResult PROPERTIES
  LABELS cli SKIP_REGULAR_EXPRESSION "SKIPPED: " TIMEOUT 240)  # 10 s alone; 60 s under a full -j run on a loaded machine was not enough (session 36)

# The multi-GPU record's helpers (scripts/compare_tables.py, scripts/mpi_gpu_rate.py; issue 8)
# on made-up tables, caches and nvidia-smi logs.
add_test(NAME Scripts.TableCompareAndGpuRate
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_table_scripts.sh)
set_tests_properties(Scripts.TableCompareAndGpuRate PROPERTIES LABELS cli TIMEOUT 60)

# The study plots (scripts/plot_study.py) on a made-up report, runs that settled at rest
# and runs cut off at settling.max_time among them.
add_test(NAME Scripts.PlotStudy
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_plot_study.sh)
set_tests_properties(Scripts.PlotStudy PROPERTIES
  LABELS cli SKIP_REGULAR_EXPRESSION "SKIPPED: " TIMEOUT 60)

# The build-time stamp of the commit (cmake/git_commit.cmake) on a throw-away repository.
add_test(NAME Scripts.GitCommitStamp
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_git_commit_stamp.sh)
set_tests_properties(Scripts.GitCommitStamp PROPERTIES
  LABELS cli SKIP_REGULAR_EXPRESSION "SKIPPED: " TIMEOUT 60)

# The static instruction mix of a kernel (scripts/sass_mix.sh; issue 3) on a made-up
# disassembly.
add_test(NAME Scripts.SassMix
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_sass_mix.sh)
set_tests_properties(Scripts.SassMix PROPERTIES LABELS cli TIMEOUT 60)

# The particle-order diagnostic (scripts/particle_order.py; issue 3) on a made-up snapshot
# file whose close pairs and id gaps are known.
add_test(NAME Scripts.ParticleOrder
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/test_particle_order.sh)
set_tests_properties(Scripts.ParticleOrder PROPERTIES LABELS cli TIMEOUT 60)

# mpirun of the tiny studies. The launcher is the one CMake's FindMPI found; Open MPI's
# needs --allow-run-as-root (CI runs as root) and --oversubscribe (3 ranks on 2 cores).
# Built without MPI, the tests that need it skip and the refusal of a launch is tested.
# Registered with gtest_add_tests (test names read from the source) rather than
# gtest_discover_tests, whose PROPERTIES cannot carry a list such as LABELS "cli;mpi".
add_executable(mpi_cli_tests test_mpi_cli.cpp)
target_link_libraries(mpi_cli_tests PRIVATE GTest::gtest_main tumbler_warnings)
add_dependencies(mpi_cli_tests tumbler)
set(_mpiexec_flags "")
if(TUMBLER_WITH_MPI AND MPIEXEC_EXECUTABLE)
  execute_process(COMMAND ${MPIEXEC_EXECUTABLE} --version OUTPUT_VARIABLE _mpiexec_version
    ERROR_VARIABLE _mpiexec_version RESULT_VARIABLE _rc)
  if(_mpiexec_version MATCHES "Open MPI|OpenRTE")
    set(_mpiexec_flags "--allow-run-as-root --oversubscribe")
  endif()
endif()
if(TUMBLER_WITH_MPI)
  set(_built_with_mpi 1)
  set(_mpiexec "${MPIEXEC_EXECUTABLE}")
else()
  set(_built_with_mpi 0)
  set(_mpiexec "")
endif()
target_compile_definitions(mpi_cli_tests PRIVATE
  TUMBLER_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  TUMBLER_EXECUTABLE="$<TARGET_FILE:tumbler>"
  TUMBLER_BUILT_WITH_MPI=${_built_with_mpi}
  TUMBLER_MPIEXEC="${_mpiexec}"
  TUMBLER_MPIEXEC_FLAGS="${_mpiexec_flags}")
gtest_add_tests(TARGET mpi_cli_tests SOURCES test_mpi_cli.cpp TEST_LIST _mpi_cli_tests)
set_tests_properties(${_mpi_cli_tests} PROPERTIES
  LABELS "cli;mpi"
  SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]"
  ENVIRONMENT "OMP_NUM_THREADS=1;OMP_WAIT_POLICY=PASSIVE"
  TIMEOUT 180)

# GPU tests: built wherever the CUDA targets are, skipped at run time without a device.
if(TUMBLER_WITH_CUDA)
  tumbler_test(cuda_tests gpu
    test_cuda_contact_law.cpp
    test_cuda_backend.cpp
  )
  target_link_libraries(cuda_tests PRIVATE tumbler_cuda)
  # The contracted build (TUMBLER_CUDA_FMAD, an experiment) is held to the issue's 1e-9
  # against the CPU instead of bit-for-bit agreement (test_cuda_backend.cpp).
  if(TUMBLER_CUDA_FMAD)
    target_compile_definitions(cuda_tests PRIVATE TUMBLER_CUDA_FMAD_BUILD=1)
  endif()
  # Not a test: a diagnostic that scripts/device_run.sh runs under compute-sanitizer's
  # synccheck on the GPU machine (the file says what it answers).
  find_package(CUDAToolkit REQUIRED)
  add_executable(synccheck_conditional_probe cuda_probes/synccheck_conditional_probe.cu)
  target_link_libraries(synccheck_conditional_probe PRIVATE tumbler_cuda CUDA::cudart_static)
  target_compile_options(synccheck_conditional_probe PRIVATE --fmad=false -lineinfo --expt-relaxed-constexpr)
endif()
