#pragma once
// How the CUDA backend executes its steps. Every choice gives bit-for-bit the same
// results (tests/test_cuda_backend.cpp); they differ only in speed (bench/RESULTS.md).
#include <stdexcept>
#include <string>

namespace engine {

enum class StepPath {
  Graph,       // 100 steps per CUDA graph, the rebuild of each step a conditional node
  Plain,       // every kernel launched every step (the rebuild kernels return unless due)
  Persistent,  // one cooperative kernel per 100 steps, grid-wide barriers between phases
};

struct CudaExecution {
  // Threads that share one particle's contacts: 1, 2, 4 or 8; 0 = chosen from the
  // particle count (several for small, latency-bound scenes, one for large ones).
  int threads_per_particle = 0;
  StepPath path = StepPath::Graph;
  // Resident blocks per SM the step kernel's registers are budgeted for: 4 (0 = default,
  // no spills), or 6 / 8 (graph and plain paths, 1 or 4 threads per particle): more warps
  // to hide memory latency, some registers spilled. Measured in bench/RESULTS.md.
  int blocks_per_sm = 0;
  // Pooled contact evaluation: the touching contacts of a warp's particles are evaluated
  // 32 at a time whichever particle owns them, instead of L at a time per particle (graph
  // and plain paths, 1 or 4 threads per particle, the default budget, double forces).
  // Fewer rounds of the contact law where a warp's particles have uneven contact counts;
  // measured against the per-particle evaluation in bench/RESULTS.md.
  bool pooled = false;
};

inline const char* to_string(StepPath p) {
  return p == StepPath::Graph ? "graph" : p == StepPath::Plain ? "plain" : "persistent";
}

// "graph", "plain", "persistent"; throws std::invalid_argument otherwise.
inline StepPath step_path_from_name(const std::string& name) {
  if (name == "graph") return StepPath::Graph;
  if (name == "plain") return StepPath::Plain;
  if (name == "persistent") return StepPath::Persistent;
  throw std::invalid_argument("unknown CUDA step path " + name);
}

}  // namespace engine
