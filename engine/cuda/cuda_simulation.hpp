#pragma once
// The CUDA backend (see cuda_simulation.cu for how a step runs on the device).
#include <memory>
#include <string>

#include "engine/cuda_execution.hpp"
#include "engine/simulation.hpp"

namespace engine::cuda {

bool device_available(std::string* why_not);
std::unique_ptr<Simulation> make_cuda_simulation(const Scene& scene, const CudaExecution& execution);

}  // namespace engine::cuda
