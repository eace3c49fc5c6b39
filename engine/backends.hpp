#pragma once
// Choosing a backend. Kept apart from the Simulation base class so that the engine core
// does not depend on the CUDA library; only this small library links both.
#include <memory>
#include <string>

#include "engine/cuda_execution.hpp"
#include "engine/simulation.hpp"

namespace engine {

// Throws std::runtime_error for Backend::Cuda when this build has no CUDA backend or no
// device is present. `cuda` tunes how the CUDA backend runs (ignored by the CPU backend).
std::unique_ptr<Simulation> make_simulation(const Scene& scene, Backend backend,
                                            const CudaExecution& cuda = {});

// True when this build has the CUDA backend and a CUDA device can be used; otherwise
// false, with the reason in why_not.
bool cuda_backend_available(std::string* why_not = nullptr);

// The CUDA device's copy bandwidth (read + write bytes per second), 0 without a device.
double cuda_copy_bandwidth();

// "cpu", "cuda" (throws std::runtime_error when unavailable) or "auto" (CUDA where this
// build has it and a device is present, else CPU).
Backend backend_from_name(const std::string& name);

}  // namespace engine
