#pragma once
// The GPU tests' guard. Without a usable CUDA device (CI, a machine without a GPU) a GPU
// test skips. On the GPU test machine scripts/device_run.sh sets TUMBLER_REQUIRE_GPU=1,
// and there the same condition fails the test, naming why: a driver that is too old or a
// device that cannot be opened would otherwise turn the whole GPU stage into skips that
// exit 0, looking like a pass.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>

// available: a bool(std::string* why_not) check, e.g. engine::cuda_backend_available.
#define TUMBLER_REQUIRE_DEVICE(available)                                                      \
  do {                                                                                         \
    std::string tumbler_why_;                                                                  \
    if (!(available)(&tumbler_why_)) {                                                         \
      if (std::getenv("TUMBLER_REQUIRE_GPU") != nullptr)                                       \
        FAIL() << "TUMBLER_REQUIRE_GPU is set, but no CUDA device is usable: " << tumbler_why_; \
      GTEST_SKIP() << "no CUDA device: " << tumbler_why_;                                      \
    }                                                                                          \
  } while (0)
