cmake_minimum_required(VERSION 3.25)
project(tumbler VERSION 0.1.0 LANGUAGES C CXX)

# TUMBLER_CUDA: AUTO builds the CUDA targets where nvcc is found, ON requires it, OFF skips.
set(TUMBLER_CUDA AUTO CACHE STRING "Build the CUDA backend (AUTO, ON, OFF)")
set_property(CACHE TUMBLER_CUDA PROPERTY STRINGS AUTO ON OFF)
# TUMBLER_MPI: AUTO distributes studies over MPI ranks where an MPI library is found (Debian:
# libopenmpi-dev), ON requires it, OFF builds without (job arrays with --shard still work).
set(TUMBLER_MPI AUTO CACHE STRING "Distribute studies over MPI ranks (AUTO, ON, OFF)")
set_property(CACHE TUMBLER_MPI PROPERTY STRINGS AUTO ON OFF)
option(TUMBLER_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TUMBLER_BUILD_TESTS "Build the GoogleTest suites" ON)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The physics version enters every cache key: bump it whenever a change alters results.
set(TUMBLER_PHYSICS_VERSION 3)  # 3: the contact law's roots and divisions rearranged

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(NLopt REQUIRED)
# Debian ships the C library's config (NLopt::nlopt) and the C++ build's (NLopt::nlopt_cxx);
# nlopt.hpp is a header over the C API, so either serves.
if(TARGET NLopt::nlopt_cxx)
  set(TUMBLER_NLOPT_TARGET NLopt::nlopt_cxx)
else()
  set(TUMBLER_NLOPT_TARGET NLopt::nlopt)
endif()
find_package(CLI11 REQUIRED)

if(TUMBLER_CUDA STREQUAL "AUTO")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    set(TUMBLER_WITH_CUDA ON)
  else()
    set(TUMBLER_WITH_CUDA OFF)
  endif()
elseif(TUMBLER_CUDA)
  set(TUMBLER_WITH_CUDA ON)
else()
  set(TUMBLER_WITH_CUDA OFF)
endif()
if(TUMBLER_WITH_CUDA)
  if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
    set(CMAKE_CUDA_ARCHITECTURES 90)  # the H100/H200 of the GPU test machine
  endif()
  enable_language(CUDA)
  set(CMAKE_CUDA_STANDARD 17)
  set(CMAKE_CUDA_STANDARD_REQUIRED ON)
endif()
message(STATUS "tumbler: CUDA backend ${TUMBLER_WITH_CUDA}")

# Only MPI's C API is used (from C++), so the C component is all we need; the deprecated C++
# bindings are neither linked nor included (OMPI_SKIP_MPICXX in study/CMakeLists.txt).
if(TUMBLER_MPI STREQUAL "AUTO")
  find_package(MPI QUIET COMPONENTS C)
  set(TUMBLER_WITH_MPI ${MPI_C_FOUND})
elseif(TUMBLER_MPI)
  find_package(MPI REQUIRED COMPONENTS C)
  set(TUMBLER_WITH_MPI ON)
else()
  set(TUMBLER_WITH_MPI OFF)
endif()
if(TUMBLER_WITH_MPI)
  set(TUMBLER_WITH_MPI ON)
  message(STATUS "tumbler: MPI ON (MPI ${MPI_C_VERSION}, launcher ${MPIEXEC_EXECUTABLE})")
else()
  set(TUMBLER_WITH_MPI OFF)
  message(STATUS "tumbler: MPI OFF")
endif()

add_library(tumbler_warnings INTERFACE)
target_compile_options(tumbler_warnings INTERFACE
  $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wpedantic>)
# No fused multiply-add contraction in host code (the CUDA side builds with --fmad=false
# unless the experiment TUMBLER_CUDA_FMAD is on, engine/cuda/CMakeLists.txt):
# the CPU backend is the reference the GPU is compared with bit for bit, on any -march.
# The host half of the .cu files (the CUDA backend's drum angle and clock) goes through nvcc
# to the host compiler, so it gets the same flag.
add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>
                    $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-ffp-contract=off>)
if(TUMBLER_SANITIZE)
  target_compile_options(tumbler_warnings INTERFACE
    $<$<COMPILE_LANGUAGE:CXX>:-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined>)
  target_link_options(tumbler_warnings INTERFACE -fsanitize=address,undefined)
endif()

# Provenance recorded in every result file: the version and physics version at configure
# time (engine/version.hpp), the commit at every build (cmake/git_commit.cmake writes
# engine/git_commit.hpp; the two files that record it depend on the target).
find_package(Git QUIET)
configure_file(engine/version.hpp.in ${CMAKE_BINARY_DIR}/generated/engine/version.hpp @ONLY)
add_custom_target(tumbler_git_commit
  COMMAND ${CMAKE_COMMAND} -DGIT=${GIT_EXECUTABLE} -DSOURCE=${CMAKE_SOURCE_DIR}
          -DOUT=${CMAKE_BINARY_DIR}/generated/engine/git_commit.hpp -P ${CMAKE_SOURCE_DIR}/cmake/git_commit.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/engine/git_commit.hpp
  COMMENT "Stamping the git commit" VERBATIM)

add_subdirectory(engine)
add_subdirectory(objectives)
add_subdirectory(study)
add_subdirectory(app)
if(TUMBLER_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
