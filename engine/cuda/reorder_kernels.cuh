#pragma once
// Sorting the particles by cell on the device, so that a particle's neighbours sit near it
// in memory and the step's gathers of the partners' state stay local.
//
// Why: the arrays start in the order of the initial packing, which is nearly spatial, but
// mixing scatters it (scripts/particle_order.py on a CPU run of studies/demo_small.json:
// touching pairs less than 32 ids apart fall from 41 % settled to 6 % after 4 s, 4 % for a
// random order; bench/RESULTS.md, session 20, part 8). At 1e6 particles the step kernel
// spends about half its stall samples on global loads, the partners' state most. The CPU
// backend sorts by cell too (CpuSimulation::reorder).
//
// What moves: every per-particle array, each contact history with its particle, and the
// persistent ids (DeviceView::id). The neighbour rows' partner indices are translated to
// the new places; their order (by partner id) stays, so the force sums are added in the
// same order as before and as on the CPU: a reorder changes no result, bit for bit.
//
// How, as plain launches between two chunks of steps (the host decides when; the step
// path's kernels and graphs keep their pointers, since the arrays are rewritten in place):
//   1. the rebuild's counting sort by cell (neighbour_kernels.cuh), with a view whose flags
//      say "due", so that the rebuild's own flags are left alone;
//   2. place_by_cell: the new index of each particle (cell_order.hpp, place_in_cell);
//   3. per pass of columns (permute_passes): each column moved to its new order into
//      scratch, then copied back. The scratch is the state buffers the next step writes
//      (x, v, w [1 - cur]): three arrays of n Vec3 that hold nothing between two steps, so a
//      reorder needs no memory beyond the ids.
#include <cuda_runtime.h>

#include "engine/cuda/cell_order.hpp"
#include "engine/cuda/device_view.cuh"

namespace engine::cuda {

// 2. The new index of the particle at index i, written over particle_rank (which the
// counting sort no longer needs).
__global__ void place_by_cell(DeviceView d) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= d.n) return;
  const int c = d.particle_cell[i];
  d.particle_rank[i] = place_in_cell(d.id, d.sorted, d.cell_start[c], d.cell_start[c + 1], d.id[i]);
}

// 3a. Every column of the pass to scratch, in the new order.
__global__ void permute_to_scratch(PermutePass pass, const int* place, int n) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  for (int c = 0; c < pass.count; ++c) move_to_scratch(pass.column[c], place, n, i);
}

// 3b. Every column of the pass back from scratch.
__global__ void copy_from_scratch(PermutePass pass, int n) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  for (int c = 0; c < pass.count; ++c) copy_from_scratch_element(pass.column[c], i);
}

}  // namespace engine::cuda
