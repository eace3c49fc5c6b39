#pragma once
// How the CUDA backend executes its steps. Every choice gives bit-for-bit the same
// results (tests/test_cuda_backend.cpp); they differ only in speed (bench/RESULTS.md).

namespace engine {

struct CudaExecution {
  // Threads that share one particle's contacts: 1, 2, 4 or 8; 0 = chosen from the
  // particle count (several for small, latency-bound scenes, one for large ones).
  int threads_per_particle = 0;
  // true: 100 steps per CUDA graph with conditional rebuild nodes; false: plain launches.
  bool graph = true;
};

}  // namespace engine
