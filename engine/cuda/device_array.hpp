#pragma once
// An owning, zero-initialised array in device memory; every CUDA call checked.
#include <cuda_runtime.h>

#include <algorithm>
#include <utility>
#include <vector>

#include "engine/cuda/cuda_check.hpp"

namespace engine::cuda {

template <class T>
class DeviceArray {
 public:
  DeviceArray() = default;
  explicit DeviceArray(std::size_t n) : n_(n) {
    TUMBLER_CUDA_CHECK(cudaMalloc(&p_, std::max<std::size_t>(1, n) * sizeof(T)));
    const cudaError_t zeroed = cudaMemset(p_, 0, std::max<std::size_t>(1, n) * sizeof(T));
    if (zeroed != cudaSuccess) {
      cudaFree(p_);  // no destructor runs for a constructor that throws
      p_ = nullptr;
      check(zeroed, "cudaMemset(p_, 0, ...)", __FILE__, __LINE__);
    }
  }
  ~DeviceArray() {
    if (p_) cudaFree(p_);
  }
  DeviceArray(DeviceArray&& o) noexcept : p_(o.p_), n_(o.n_) { o.p_ = nullptr; }
  DeviceArray& operator=(DeviceArray&& o) noexcept {
    std::swap(p_, o.p_);
    std::swap(n_, o.n_);
    return *this;
  }
  T* get() const { return p_; }
  std::size_t size() const { return n_; }
  std::size_t bytes() const { return n_ * sizeof(T); }
  // On stream s, ordered with the kernels that follow there (a plain cudaMemcpy runs on
  // the legacy stream, which a non-blocking stream does not wait for, and may return
  // before the data has reached the device). From pageable memory the call returns once
  // h is staged, so h may go at once. No stream: the legacy stream, synchronously.
  void upload(const std::vector<T>& h, cudaStream_t s = nullptr) {
    if (s) {
      TUMBLER_CUDA_CHECK(cudaMemcpyAsync(p_, h.data(), h.size() * sizeof(T), cudaMemcpyHostToDevice, s));
    } else {
      TUMBLER_CUDA_CHECK(cudaMemcpy(p_, h.data(), h.size() * sizeof(T), cudaMemcpyHostToDevice));
      TUMBLER_CUDA_CHECK(cudaDeviceSynchronize());
    }
  }
  std::vector<T> download(cudaStream_t s) const {
    std::vector<T> h(n_);
    TUMBLER_CUDA_CHECK(cudaMemcpyAsync(h.data(), p_, bytes(), cudaMemcpyDeviceToHost, s));
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(s));
    return h;
  }
  void zero(cudaStream_t s) { TUMBLER_CUDA_CHECK(cudaMemsetAsync(p_, 0, bytes(), s)); }

 private:
  T* p_ = nullptr;
  std::size_t n_ = 0;
};

}  // namespace engine::cuda
