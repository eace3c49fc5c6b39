#pragma once
// The persistent step path: one cooperative launch runs a whole chunk of steps, with a
// grid-wide barrier where the separate kernels would end. A step without a rebuild costs
// one barrier (GPU.md: 1.2 µs on the H100) instead of a graph's kernel and conditional
// nodes. The grid is at most what the card holds at once (cooperative launch requires
// it); larger scenes loop over their particles. The phases are the same device functions
// as the separate kernels, in the same order, so the results are identical.
#include <cooperative_groups.h>
#include <cuda_runtime.h>

#include "engine/cuda/device_view.cuh"
#include "engine/cuda/neighbour_kernels.cuh"
#include "engine/cuda/step_kernels.cuh"

namespace engine::cuda {

template <int L>
__global__ void __launch_bounds__(kBlock, kStepBlocksPerSm)
    persistent_steps(DeviceView d, int cur, int steps, double omega) {
  namespace cg = cooperative_groups;
  __shared__ StepShared<L> sh;
  __shared__ ScanShared scan;
  const cg::grid_group grid = cg::this_grid();
  const auto tile = cg::tiled_partition<L>(cg::this_thread_block());
  const int tid = threadIdx.x / L;
  const int tiles_in_grid = gridDim.x * (kBlock / L);
  const int thread = blockIdx.x * blockDim.x + threadIdx.x;
  const int threads = gridDim.x * blockDim.x;
  // The rebuild flag of step s is its own word w_s: flags[0] for the first step (what the
  // host or the last chunk left there), then rotation[s % 3]. Step s reads w_s after the
  // barrier that ended step s - 1, and its particles set w_{s+1}. One word would not do:
  // a fast block that flags a rebuild in step s could set it before a slow one had read
  // it for step s, which would then rebuild alone, with grid barriers the others never
  // reach (a review, session 37). Thread 0 clears w_{s-1} during step s: every read of it
  // was before the barrier that ended step s - 1, and the next step to set that word is
  // s + 1, after the barrier that ends step s. The words are zero between launches.
  int* const rotation = d.flags + kRotationFlag;
  auto word = [&](int k) { return k == 0 ? d.flags : rotation + k % 3; };  // w_k
  for (int s = 0; s < steps; ++s) {
    const bool due = *static_cast<volatile int*>(word(s)) != 0;
    if (thread == 0 && s > 0) *word(s - 1) = 0;
    const RebuildSignal sig{0, 0, word(s + 1)};
    if (due) {
      clear_cells_from(d, thread, threads);
      grid.sync();
      for (int i = thread; i < d.n; i += threads) count_particle(d, cur, i);
      grid.sync();
      const int chunks = scan_chunks(d.grid);
      for (int b = blockIdx.x; b < chunks; b += gridDim.x) sum_chunk(d, b, scan);
      grid.sync();
      if (blockIdx.x == 0) scan_chunk_sums(d, scan);
      grid.sync();
      for (int b = blockIdx.x; b < chunks; b += gridDim.x) scan_chunk(d, b, scan);
      grid.sync();
      for (int i = thread; i < d.n; i += threads) scatter_particle(d, i);
      grid.sync();
      for (int i = thread; i < d.n; i += threads) build_row_any(d, cur, i);
      if (thread == 0) d.flags[2] += 1;
      grid.sync();
    }
    for (int i = blockIdx.x * (kBlock / L) + tid; i < d.n; i += tiles_in_grid) {
      step_particle<L>(d, cur, s, omega, sig, i, tid, sh, tile);
    }
    grid.sync();
    cur = 1 - cur;
  }
  // After the last barrier: what the last step flagged goes to flags[0], where the next
  // launch of any path looks, and the rotation is left zero for the next chunk.
  if (thread == 0 && steps > 0) {
    d.flags[0] = *word(steps);
    rotation[0] = rotation[1] = rotation[2] = 0;
  }
}

}  // namespace engine::cuda
