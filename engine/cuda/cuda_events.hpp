#pragma once
// A set of CUDA events, for timing parts of a step on the device (Simulation::phase_times).
#include <cuda_runtime.h>

#include <cstddef>
#include <vector>

#include "engine/cuda/cuda_check.hpp"

namespace engine::cuda {

class Events {
 public:
  explicit Events(std::size_t n) : events_(n, nullptr) {
    try {
      for (cudaEvent_t& e : events_) TUMBLER_CUDA_CHECK(cudaEventCreate(&e));
    } catch (...) {
      destroy();  // no destructor runs for a constructor that throws
      throw;
    }
  }
  ~Events() { destroy(); }
  Events(const Events&) = delete;
  Events& operator=(const Events&) = delete;

  void record(std::size_t k, cudaStream_t stream) {
    TUMBLER_CUDA_CHECK(cudaEventRecord(events_[k], stream));
  }
  cudaEvent_t operator[](std::size_t k) const { return events_[k]; }
  // Microseconds from event a to event b (both complete).
  double microseconds(std::size_t a, std::size_t b) const {
    float ms = 0.0f;
    TUMBLER_CUDA_CHECK(cudaEventElapsedTime(&ms, events_[a], events_[b]));
    return 1e3 * static_cast<double>(ms);
  }
  std::size_t size() const { return events_.size(); }

 private:
  void destroy() {
    for (cudaEvent_t& e : events_) {
      if (e) cudaEventDestroy(e);
      e = nullptr;
    }
  }
  std::vector<cudaEvent_t> events_;
};

}  // namespace engine::cuda
