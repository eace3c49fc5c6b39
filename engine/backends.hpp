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

// Marks the region a profiler started with `ncu --profile-from-start off` looks at
// (cudaProfilerStart / cudaProfilerStop): the bench brackets its timed steps with it, so
// the settling before them is not profiled. Does nothing without the CUDA backend.
void cuda_profiler_range(bool on);

// "cpu", "cuda" (throws std::runtime_error when unavailable) or "auto" (CUDA where this
// build has it and a device is present, else CPU).
Backend backend_from_name(const std::string& name);

// One GPU per MPI rank: makes device local_rank % (visible device count) the calling host
// thread's current CUDA device and returns its index; returns -1 and does nothing when
// this build has no CUDA backend or no device is visible (such ranks run on the CPU).
// local_rank numbers the ranks of one node 0, 1, ... (OMPI_COMM_WORLD_LOCAL_RANK), so
// consecutive ranks take distinct devices and a node with more ranks than GPUs shares
// them round-robin. Where the launcher already gives each rank its own device
// (CUDA_VISIBLE_DEVICES per task, as Slurm's --gpus-per-task does), the count is 1 and
// every rank takes its one visible device. The CUDA runtime keeps the current device per
// host thread: call this in every thread that creates simulations. Throws
// std::runtime_error when a visible device cannot be selected.
int select_cuda_device_for_local_rank(int local_rank);

}  // namespace engine
