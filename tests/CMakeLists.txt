include(GoogleTest)
find_package(GTest REQUIRED)

# Labels: "unit" tests are fast and run under the sanitizers in CI; "physics" tests run
# whole simulations (validation against closed forms); "cli" tests drive the executable.
function(tumbler_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE tumbler_study tumbler_validation tumbler_objectives
    tumbler_backends tumbler_engine GTest::gtest_main tumbler_warnings)
  target_compile_definitions(${name} PRIVATE
    TUMBLER_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    TUMBLER_EXECUTABLE="$<TARGET_FILE:tumbler>")
  # ctest runs the tests side by side (-j): one OpenMP thread each, and threads that sleep
  # rather than spin while they wait, so parallel tests never oversubscribe the cores.
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60
    ENVIRONMENT "OMP_NUM_THREADS=1;OMP_WAIT_POLICY=PASSIVE")
endfunction()

tumbler_test(unit_tests unit
  test_contact_law.cpp
  test_wall_geometry.cpp
  test_scene_file.cpp
  test_bad_scenes.cpp
  test_lacey.cpp
  test_mixing_time.cpp
  test_angle_of_repose.cpp
  test_result_record.cpp
  test_snapshot_writer.cpp
  test_neighbour_list.cpp
  test_sampling.cpp
  test_study_file.cpp
  test_point_cache.cpp
  test_drivers.cpp
  test_fidelity_levels.cpp
)

tumbler_test(physics_tests physics
  test_validation_cases.cpp
  test_engine_invariants.cpp
  test_drum_repose.cpp
  test_stability_detection.cpp
)

tumbler_test(cli_tests cli
  test_cli.cpp
  test_study_cli.cpp
)
add_dependencies(cli_tests tumbler)

# GPU tests: built wherever the CUDA targets are, skipped at run time without a device.
if(TUMBLER_WITH_CUDA)
  tumbler_test(cuda_tests gpu
    test_cuda_contact_law.cpp
    test_cuda_backend.cpp
  )
  target_link_libraries(cuda_tests PRIVATE tumbler_cuda)
endif()
