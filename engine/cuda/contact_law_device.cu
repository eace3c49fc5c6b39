#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

#include "engine/cuda/contact_law_device.hpp"
#include "engine/cuda/cuda_check.hpp"

namespace engine::cuda {

namespace {

__global__ void contact_kernel(ContactParams p, const ContactKinematics* k, double dt,
                               Vec3* history, ContactForce* out, int n) {
  const int c = blockIdx.x * blockDim.x + threadIdx.x;
  if (c < n) out[c] = contact_force(p, k[c], dt, history[c]);
}

template <class T>
struct DeviceBuffer {
  T* ptr = nullptr;
  explicit DeviceBuffer(std::size_t n) { TUMBLER_CUDA_CHECK(cudaMalloc(&ptr, n * sizeof(T) + 1)); }
  ~DeviceBuffer() { cudaFree(ptr); }
  DeviceBuffer(const DeviceBuffer&) = delete;
  DeviceBuffer& operator=(const DeviceBuffer&) = delete;
};

}  // namespace

bool device_available(std::string* why_not) {
  int count = 0;
  const cudaError_t e = cudaGetDeviceCount(&count);
  if (e != cudaSuccess || count == 0) {
    if (why_not) *why_not = e != cudaSuccess ? cudaGetErrorString(e) : "no CUDA device";
    cudaGetLastError();  // clear the sticky error of a missing driver
    return false;
  }
  return true;
}

std::vector<ContactForce> contact_forces_on_device(const ContactParams& p,
                                                   const std::vector<ContactKinematics>& k,
                                                   double dt, std::vector<Vec3>& history) {
  const int n = static_cast<int>(k.size());
  DeviceBuffer<ContactKinematics> dk(n);
  DeviceBuffer<Vec3> dh(n);
  DeviceBuffer<ContactForce> df(n);
  TUMBLER_CUDA_CHECK(cudaMemcpy(dk.ptr, k.data(), n * sizeof(ContactKinematics), cudaMemcpyHostToDevice));
  TUMBLER_CUDA_CHECK(cudaMemcpy(dh.ptr, history.data(), n * sizeof(Vec3), cudaMemcpyHostToDevice));
  contact_kernel<<<(n + 127) / 128, 128>>>(p, dk.ptr, dt, dh.ptr, df.ptr, n);
  TUMBLER_CUDA_LAUNCHED("contact_kernel");
  TUMBLER_CUDA_CHECK(cudaDeviceSynchronize());
  std::vector<ContactForce> out(n);
  TUMBLER_CUDA_CHECK(cudaMemcpy(out.data(), df.ptr, n * sizeof(ContactForce), cudaMemcpyDeviceToHost));
  TUMBLER_CUDA_CHECK(cudaMemcpy(history.data(), dh.ptr, n * sizeof(Vec3), cudaMemcpyDeviceToHost));
  return out;
}

}  // namespace engine::cuda
