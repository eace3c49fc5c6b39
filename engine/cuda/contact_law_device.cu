#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

#include "engine/cuda/contact_law_device.hpp"
#include "engine/cuda/cuda_check.hpp"
#include "engine/cuda/device_array.hpp"

namespace engine::cuda {

namespace {

__global__ void contact_kernel(ContactParams p, const ContactKinematics* k, double dt,
                               Vec3* history, ContactForce* out, int n) {
  const int c = blockIdx.x * blockDim.x + threadIdx.x;
  if (c < n) out[c] = contact_force(p, k[c], dt, history[c]);
}

}  // namespace

bool device_available(std::string* why_not) {
  int count = 0;
  const cudaError_t e = cudaGetDeviceCount(&count);
  if (e != cudaSuccess || count == 0) {
    if (why_not) {
      *why_not = e != cudaSuccess ? std::string("no usable CUDA device (cudaGetDeviceCount: ") +
                                        cudaGetErrorString(e) + ")"
                                  : std::string("no CUDA device");
    }
    cudaGetLastError();  // clear the sticky error of a missing driver
    return false;
  }
  return true;
}

std::vector<ContactForce> contact_forces_on_device(const ContactParams& p,
                                                   const std::vector<ContactKinematics>& k,
                                                   double dt, std::vector<Vec3>& history) {
  const int n = static_cast<int>(k.size());
  if (n == 0) return {};  // a grid of no blocks is an invalid launch
  DeviceArray<ContactKinematics> dk(n);
  DeviceArray<Vec3> dh(n);
  DeviceArray<ContactForce> df(n);
  dk.upload(k);
  dh.upload(history);
  contact_kernel<<<(n + 127) / 128, 128>>>(p, dk.get(), dt, dh.get(), df.get(), n);
  TUMBLER_CUDA_LAUNCHED("contact_kernel");
  TUMBLER_CUDA_CHECK(cudaDeviceSynchronize());
  std::vector<ContactForce> out = df.download(nullptr);
  history = dh.download(nullptr);
  return out;
}

}  // namespace engine::cuda
