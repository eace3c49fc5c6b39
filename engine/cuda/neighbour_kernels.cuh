#pragma once
// The device neighbour list: cell binning into linked lists, then one row per particle
// (candidates within R_i + R_j + skin, sorted by partner index) with the tangential
// history of every persisting contact carried over by partner index. Every kernel returns
// at once unless flags[0] says a rebuild is due, so the plain launch path can enqueue them
// every step; the graph path runs them only when due (a conditional node).
#include <cuda_runtime.h>

#include "engine/cuda/device_view.cuh"

namespace engine::cuda {

// The three phases as device functions of a global thread index (the separate kernels
// below and the persistent kernel share them).
__device__ inline void clear_cells_from(const DeviceView& d, int first, int stride) {
  const int total = d.grid.cells();
  for (int c = first; c < total; c += stride) d.cell_head[c] = -1;
}

__device__ inline void bin_particle(const DeviceView& d, int cur, int i) {
  d.cell_next[i] = atomicExch(&d.cell_head[cell_of(d.grid, d.x[cur][i])], i);
}

__device__ inline void build_row(const DeviceView& d, int cur, int i) {
  const int n = d.n;
  unsigned old_idx[kMaxNeighbours];
  Vec3 old_hist[kMaxNeighbours];
  const int old_count = d.nbr_count[i];
  for (int k = 0; k < old_count; ++k) {
    old_idx[k] = d.nbr_idx[k * n + i];
    old_hist[k] = d.hist[k * n + i];
  }
  const Vec3 xi = d.x[cur][i];
  const double ri = d.radius[i];
  const GridSpec& g = d.grid;
  const int cx = cell_coord(g, xi.x, 0), cy = cell_coord(g, xi.y, 1), cz = cell_coord(g, xi.z, 2);
  unsigned cand[kMaxNeighbours];
  int count = 0;
  for (int z = max(cz - 1, 0); z <= min(cz + 1, g.dims[2] - 1); ++z) {
    for (int y = max(cy - 1, 0); y <= min(cy + 1, g.dims[1] - 1); ++y) {
      for (int x = max(cx - 1, 0); x <= min(cx + 1, g.dims[0] - 1); ++x) {
        for (int j = d.cell_head[(z * g.dims[1] + y) * g.dims[0] + x]; j >= 0; j = d.cell_next[j]) {
          if (j == i) continue;
          const double reach = ri + d.radius[j] + d.skin;
          if (norm2(xi - d.x[cur][j]) >= reach * reach) continue;
          if (count >= d.k_max) {
            atomicOr(&d.flags[1], 1);
            continue;
          }
          const unsigned uj = static_cast<unsigned>(j);
          int p = count++;  // insertion sort by partner index
          while (p > 0 && cand[p - 1] > uj) {
            cand[p] = cand[p - 1];
            --p;
          }
          cand[p] = uj;
        }
      }
    }
  }
  const unsigned long long old_touched = d.touched[i];
  unsigned long long touched = old_touched & ~((1ull << kWallBit) - 1ull);  // the walls' bits
  int o = 0;
  for (int k = 0; k < count; ++k) {
    while (o < old_count && old_idx[o] < cand[k]) ++o;
    const bool kept = o < old_count && old_idx[o] == cand[k];
    d.nbr_idx[k * n + i] = cand[k];
    d.hist[k * n + i] = kept ? old_hist[o] : Vec3{};
    if (kept && ((old_touched >> o) & 1ull)) touched |= 1ull << k;
  }
  d.touched[i] = touched;
  d.nbr_count[i] = count;
  d.x_build[i] = xi;
}

__global__ void clear_cells(DeviceView d) {
  if (!d.flags[0]) return;
  clear_cells_from(d, blockIdx.x * blockDim.x + threadIdx.x, gridDim.x * blockDim.x);
}

__global__ void bin_particles(DeviceView d, int cur) {
  if (!d.flags[0]) return;
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i < d.n) bin_particle(d, cur, i);
}

__global__ void build_neighbours(DeviceView d, int cur) {
  if (!d.flags[0]) return;
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i < d.n) build_row(d, cur, i);
}

// Ends a rebuild (the next step may flag the next one).
__global__ void finish_rebuild(DeviceView d) {
  if (d.flags[0] && threadIdx.x == 0 && blockIdx.x == 0) {
    d.flags[0] = 0;
    d.flags[2] += 1;
  }
}

}  // namespace engine::cuda
