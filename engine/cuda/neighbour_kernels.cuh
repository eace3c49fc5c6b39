#pragma once
// The device neighbour list: a counting sort of the particles by cell, then one row per
// particle (candidates within R_i + R_j + skin, sorted by partner id) with the
// tangential history of every persisting contact carried over by partner id.
//
// Why a counting sort (and not linked lists per cell, the previous version): the 27 cells
// around a particle are 9 runs of 3 cells that are contiguous in the sorted order, so a
// row's candidates come from 9 index ranges whose 18 bounds load at once, instead of a
// chain of dependent loads through every cell's list. Rebuilds are frequent at the
// screening fidelity's time step (every few tens of steps), so their latency counts.
//
// Phases (each a kernel below, and a phase of the persistent kernel, sharing these device
// functions):
//   clear    cell_start[c] = 0 for every cell and the end entry
//   count    particle_rank[i] = atomicAdd(cell_start[cell of i], 1): counts in place
//   scan     cell_start becomes the exclusive prefix sum of the counts (three passes:
//            chunk sums, a scan of the chunk sums, each chunk's scan), so cell c holds
//            sorted[cell_start[c] .. cell_start[c + 1])
//   scatter  sorted[cell_start[cell of i] + particle_rank[i]] = i
//   rows     build_row
// The order inside a cell depends on the atomics, but a row is sorted by partner id,
// so the rows (and the results) are deterministic.
// Every kernel returns at once unless flags[0] says a rebuild is due, so the plain launch
// path can enqueue them every step; the graph path runs them only when due (a
// conditional node).
#include <cuda_runtime.h>

#include <cub/block/block_reduce.cuh>
#include <cub/block/block_scan.cuh>

#include "engine/cuda/device_view.cuh"

namespace engine::cuda {

// Cells per scan chunk: one block of kBlock threads, kScanItems consecutive cells each.
constexpr int kScanItems = 16;
constexpr int kScanChunk = kBlock * kScanItems;

using ScanBlock = cub::BlockScan<int, kBlock>;
using SumBlock = cub::BlockReduce<int, kBlock>;
union ScanShared {
  typename ScanBlock::TempStorage scan;
  typename SumBlock::TempStorage sum;
};

// Entries of cell_start: every cell and the end entry (= n after the scan).
__host__ __device__ inline int cell_entries(const GridSpec& g) { return g.cells() + 1; }
__host__ __device__ inline int scan_chunks(const GridSpec& g) {
  return (cell_entries(g) + kScanChunk - 1) / kScanChunk;
}

__device__ inline void clear_cells_from(const DeviceView& d, int first, int stride) {
  const int total = cell_entries(d.grid);
  for (int c = first; c < total; c += stride) d.cell_start[c] = 0;
}

__device__ inline void count_particle(const DeviceView& d, int cur, int i) {
  const int c = cell_of(d.grid, d.x[cur][i]);
  d.particle_cell[i] = c;
  d.particle_rank[i] = atomicAdd(&d.cell_start[c], 1);
}

// Scan pass 1, by a whole block: the sum of chunk b's counts.
__device__ inline void sum_chunk(const DeviceView& d, int b, ScanShared& sh) {
  const int total = cell_entries(d.grid);
  const int first = b * kScanChunk + threadIdx.x * kScanItems;
  int s = 0;
#pragma unroll
  for (int k = 0; k < kScanItems; ++k) s += first + k < total ? d.cell_start[first + k] : 0;
  const int chunk = SumBlock(sh.sum).Sum(s);
  if (threadIdx.x == 0) d.scan_sums[b] = chunk;
  __syncthreads();  // sh is reused by the block's next chunk
}

// Scan pass 2, by one block: the chunk sums become their exclusive prefix sums.
__device__ inline void scan_chunk_sums(const DeviceView& d, ScanShared& sh) {
  const int chunks = scan_chunks(d.grid);
  int carry = 0;
  for (int base = 0; base < chunks; base += kBlock) {
    const int c = base + threadIdx.x;
    const int v = c < chunks ? d.scan_sums[c] : 0;
    int prefix = 0, total = 0;
    ScanBlock(sh.scan).ExclusiveSum(v, prefix, total);
    if (c < chunks) d.scan_sums[c] = carry + prefix;
    carry += total;
    __syncthreads();
  }
}

// Scan pass 3, by a whole block: chunk b's counts become cell starts.
__device__ inline void scan_chunk(const DeviceView& d, int b, ScanShared& sh) {
  const int total = cell_entries(d.grid);
  const int first = b * kScanChunk + threadIdx.x * kScanItems;
  int v[kScanItems];
  int s = 0;
#pragma unroll
  for (int k = 0; k < kScanItems; ++k) {
    v[k] = first + k < total ? d.cell_start[first + k] : 0;
    s += v[k];
  }
  int before = 0;
  ScanBlock(sh.scan).ExclusiveSum(s, before);
  before += d.scan_sums[b];
#pragma unroll
  for (int k = 0; k < kScanItems; ++k) {
    if (first + k < total) d.cell_start[first + k] = before;
    before += v[k];
  }
  __syncthreads();
}

__device__ inline void scatter_particle(const DeviceView& d, int i) {
  d.sorted[d.cell_start[d.particle_cell[i]] + d.particle_rank[i]] = static_cast<unsigned>(i);
}

// Row of particle i, at most K slots (the scene's k_max; K sizes the local arrays).
template <int K>
__device__ inline void build_row(const DeviceView& d, int cur, int i) {
  const int n = d.n;
  const GridSpec& g = d.grid;
  const Vec3 xi = d.x[cur][i];
  const double ri = radius_of(d, i);
  const int c[3] = {cell_coord(g, xi.x, 0), cell_coord(g, xi.y, 1), cell_coord(g, xi.z, 2)};
  // The 9 runs of consecutive cells around i's (cell_run: 3 cells along the grid's fastest
  // axis each): all bounds loaded before any is used.
  int lo[9], hi[9];
#pragma unroll
  for (int q = 0; q < 9; ++q) {
    int first = 0, last = -1;
    const bool inside = cell_run(g, c, q, first, last);
    lo[q] = inside ? d.cell_start[first] : 0;
    hi[q] = inside ? d.cell_start[last + 1] : 0;
  }
  // Only a touching contact carries history (a slot whose touched bit is clear has zero
  // history: the step zeroes a contact's history when it ends), so only those are read.
  // Rows hold array indices but are sorted by the partners' persistent ids (d.id), so the
  // force sums keep the CPU reference's order whatever the arrays' order; the old row is
  // sorted the same way (a reorder translates its indices and keeps its order).
  const unsigned long long old_touched = d.touched[i];
  const int old_count = d.nbr_count[i];
  unsigned old_idx[K], old_key[K];
  Vec3 old_hist[K];
  for (int k = 0; k < old_count; ++k) {
    old_idx[k] = d.nbr_idx[k * n + i];
    old_hist[k] = (old_touched >> k) & 1ull ? d.hist[k * n + i] : Vec3{};
  }
  for (int k = 0; k < old_count; ++k) old_key[k] = d.id[old_idx[k]];
  unsigned cand[K], key[K];
  int count = 0;
#pragma unroll
  for (int q = 0; q < 9; ++q) {
    for (int s = lo[q]; s < hi[q]; ++s) {
      const unsigned uj = d.sorted[s];
      const int j = static_cast<int>(uj);
      if (j == i) continue;
      const double reach = ri + radius_of(d, j) + d.skin;
      // Written as the CPU's test (neighbour_list.cpp), so that a NaN distance lists no
      // partner on either backend.
      if (!(norm2(xi - d.x[cur][j]) < reach * reach)) continue;
      if (count >= d.k_max) {
        atomicOr(&d.flags[1], 1);
        continue;
      }
      const unsigned kj = d.id[j];
      int p = count++;  // insertion sort by partner id
      while (p > 0 && key[p - 1] > kj) {
        cand[p] = cand[p - 1];
        key[p] = key[p - 1];
        --p;
      }
      cand[p] = uj;
      key[p] = kj;
    }
  }
  unsigned long long touched = old_touched & ~((1ull << kWallBit) - 1ull);  // the walls' bits
  int o = 0;
  for (int k = 0; k < count; ++k) {
    while (o < old_count && old_key[o] < key[k]) ++o;
    const bool kept = o < old_count && old_key[o] == key[k];
    d.nbr_idx[k * n + i] = cand[k];
    d.hist[k * n + i] = kept ? old_hist[o] : Vec3{};
    if (kept && ((old_touched >> o) & 1ull)) touched |= 1ull << k;
  }
  d.touched[i] = touched;
  d.nbr_count[i] = count;
  d.x_build[i] = xi;
}

// The row capacity the scene needs: the monodisperse bound or the polydisperse one
// (device_view.cuh).
__device__ inline void build_row_any(const DeviceView& d, int cur, int i) {
  if (d.k_max <= kMonoNeighbours) {
    build_row<kMonoNeighbours>(d, cur, i);
  } else {
    build_row<kMaxNeighbours>(d, cur, i);
  }
}

__global__ void clear_cells(DeviceView d) {
  if (!d.flags[0]) return;
  clear_cells_from(d, blockIdx.x * blockDim.x + threadIdx.x, gridDim.x * blockDim.x);
}

__global__ void count_particles(DeviceView d, int cur) {
  if (!d.flags[0]) return;
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i < d.n) count_particle(d, cur, i);
}

// One block per scan chunk.
__global__ void sum_chunks(DeviceView d) {
  if (!d.flags[0]) return;
  __shared__ ScanShared sh;
  sum_chunk(d, blockIdx.x, sh);
}

__global__ void scan_sums_kernel(DeviceView d) {
  if (!d.flags[0]) return;
  __shared__ ScanShared sh;
  scan_chunk_sums(d, sh);
}

__global__ void scan_chunks_kernel(DeviceView d) {
  if (!d.flags[0]) return;
  __shared__ ScanShared sh;
  scan_chunk(d, blockIdx.x, sh);
}

__global__ void scatter_particles(DeviceView d) {
  if (!d.flags[0]) return;
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i < d.n) scatter_particle(d, i);
}

__global__ void build_neighbours(DeviceView d, int cur) {
  if (!d.flags[0]) return;
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i < d.n) build_row_any(d, cur, i);
}

// Ends a rebuild (the next step may flag the next one).
__global__ void finish_rebuild(DeviceView d) {
  if (d.flags[0] && threadIdx.x == 0 && blockIdx.x == 0) {
    d.flags[0] = 0;
    d.flags[2] += 1;
  }
}

}  // namespace engine::cuda
