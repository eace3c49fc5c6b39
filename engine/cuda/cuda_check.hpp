#pragma once
// Every CUDA call and launch is checked; a failure becomes an exception naming the call.
#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

namespace engine::cuda {

inline void check(cudaError_t e, const char* call, const char* file, int line) {
  if (e != cudaSuccess) {
    throw std::runtime_error(std::string("CUDA: ") + call + " failed at " + file + ":" +
                             std::to_string(line) + ": " + cudaGetErrorString(e));
  }
}

}  // namespace engine::cuda

#define TUMBLER_CUDA_CHECK(call) ::engine::cuda::check((call), #call, __FILE__, __LINE__)
#define TUMBLER_CUDA_LAUNCHED(name) \
  ::engine::cuda::check(cudaGetLastError(), "launch of " name, __FILE__, __LINE__)
