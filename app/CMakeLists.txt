add_executable(tumbler
  main.cpp
  run_command.cpp
  validate_command.cpp
  bench_command.cpp
  bench_scenes.cpp
  progress_printer.cpp
  backend_option.cpp
  output_directory.cpp
  json_output.cpp
  study_commands.cpp
  mpi_launch_check.cpp
  parse_error.cpp
)
target_link_libraries(tumbler PRIVATE tumbler_study tumbler_validation tumbler_objectives
  tumbler_engine CLI11::CLI11 tumbler_warnings)
target_compile_definitions(tumbler PRIVATE TUMBLER_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
add_dependencies(tumbler tumbler_git_commit)  # main.cpp prints the commit (--version)
