#include "engine/backends.hpp"

#include <stdexcept>
#include <string>

#include "engine/cpu/cpu_simulation.hpp"

#ifdef TUMBLER_HAVE_CUDA
#include "engine/cuda/bandwidth_probe.hpp"
#include <cuda_profiler_api.h>
#include <cuda_runtime_api.h>  // cudaSetDevice: tumbler_cuda links the runtime publicly

#include "engine/cuda/cuda_simulation.hpp"
#endif

namespace engine {

bool cuda_backend_available(std::string* why_not) {
#ifdef TUMBLER_HAVE_CUDA
  return cuda::device_available(why_not);
#else
  if (why_not) *why_not = "this tumbler was built without the CUDA backend";
  return false;
#endif
}

double cuda_copy_bandwidth() {
  if (!cuda_backend_available()) return 0.0;
#ifdef TUMBLER_HAVE_CUDA
  return cuda::copy_bandwidth_bytes_per_second();
#else
  return 0.0;
#endif
}

void cuda_profiler_range(bool on) {
#ifdef TUMBLER_HAVE_CUDA
  if (!cuda_backend_available()) return;
  // Without a profiler attached both calls are no-ops that return success.
  if (on) {
    cudaProfilerStart();
  } else {
    cudaProfilerStop();
  }
#else
  (void)on;
#endif
}

Backend backend_from_name(const std::string& name) {
  if (name == "cpu") return Backend::Cpu;
  std::string why;
  const bool cuda = cuda_backend_available(&why);
  if (name == "cuda" && !cuda) throw std::runtime_error("backend cuda: " + why);
  if (name != "cuda" && name != "auto") throw std::invalid_argument("unknown backend " + name);
  return cuda ? Backend::Cuda : Backend::Cpu;
}

int select_cuda_device_for_local_rank(int local_rank) {
#ifdef TUMBLER_HAVE_CUDA
  int count = 0;
  if (cudaGetDeviceCount(&count) != cudaSuccess || count <= 0) {
    cudaGetLastError();  // clear the sticky error of a missing driver; this rank runs on the CPU
    return -1;
  }
  const int device = (local_rank < 0 ? 0 : local_rank) % count;
  const cudaError_t e = cudaSetDevice(device);
  if (e != cudaSuccess) {
    throw std::runtime_error("cudaSetDevice(" + std::to_string(device) + ") for local rank " +
                             std::to_string(local_rank) + ": " + cudaGetErrorString(e));
  }
  return device;
#else
  (void)local_rank;
  return -1;
#endif
}

std::unique_ptr<Simulation> make_simulation(const Scene& scene, Backend backend,
                                            const CudaExecution& cuda) {
  if (backend == Backend::Cpu) return std::make_unique<CpuSimulation>(scene);
  std::string why;
  if (!cuda_backend_available(&why)) throw std::runtime_error("CUDA backend unavailable: " + why);
#ifdef TUMBLER_HAVE_CUDA
  return cuda::make_cuda_simulation(scene, cuda);
#else
  (void)cuda;
  return nullptr;
#endif
}

}  // namespace engine
