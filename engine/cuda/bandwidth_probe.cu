// The card's device-to-device copy bandwidth, for the benchmark's roofline ratio: the
// median of several cudaMemcpy of a buffer far larger than the L2 cache.
#include <cuda_runtime.h>

#include <algorithm>
#include <vector>

#include "engine/cuda/bandwidth_probe.hpp"
#include "engine/cuda/cuda_check.hpp"
#include "engine/cuda/cuda_events.hpp"
#include "engine/cuda/device_array.hpp"

namespace engine::cuda {

double copy_bandwidth_bytes_per_second() {
  constexpr std::size_t kBytes = std::size_t{1} << 30;  // 1 GiB, 20x the H100's L2
  DeviceArray<unsigned char> a(kBytes), b(kBytes);
  Events marks(2);  // destroyed on every way out, a failed call's too
  std::vector<double> rates;
  for (int r = 0; r < 7; ++r) {
    marks.record(0, nullptr);
    TUMBLER_CUDA_CHECK(cudaMemcpy(b.get(), a.get(), kBytes, cudaMemcpyDeviceToDevice));
    marks.record(1, nullptr);
    TUMBLER_CUDA_CHECK(cudaEventSynchronize(marks[1]));
    rates.push_back(2.0 * kBytes / (1e-6 * marks.microseconds(0, 1)));  // read + write
  }
  std::sort(rates.begin(), rates.end());
  return rates[rates.size() / 2];
}

}  // namespace engine::cuda
