// The card's device-to-device copy bandwidth, for the benchmark's roofline ratio: the
// median of several cudaMemcpy of a buffer far larger than the L2 cache.
#include <cuda_runtime.h>

#include <algorithm>
#include <vector>

#include "engine/cuda/bandwidth_probe.hpp"
#include "engine/cuda/cuda_check.hpp"
#include "engine/cuda/device_array.hpp"

namespace engine::cuda {

double copy_bandwidth_bytes_per_second() {
  constexpr std::size_t kBytes = std::size_t{1} << 30;  // 1 GiB, 20x the H100's L2
  DeviceArray<unsigned char> a(kBytes), b(kBytes);
  cudaEvent_t start, stop;
  TUMBLER_CUDA_CHECK(cudaEventCreate(&start));
  TUMBLER_CUDA_CHECK(cudaEventCreate(&stop));
  std::vector<double> rates;
  for (int r = 0; r < 7; ++r) {
    TUMBLER_CUDA_CHECK(cudaEventRecord(start));
    TUMBLER_CUDA_CHECK(cudaMemcpy(b.get(), a.get(), kBytes, cudaMemcpyDeviceToDevice));
    TUMBLER_CUDA_CHECK(cudaEventRecord(stop));
    TUMBLER_CUDA_CHECK(cudaEventSynchronize(stop));
    float ms = 0.0f;
    TUMBLER_CUDA_CHECK(cudaEventElapsedTime(&ms, start, stop));
    rates.push_back(2.0 * kBytes / (1e-3 * ms));  // read + write
  }
  cudaEventDestroy(start);
  cudaEventDestroy(stop);
  std::sort(rates.begin(), rates.end());
  return rates[rates.size() / 2];
}

}  // namespace engine::cuda
