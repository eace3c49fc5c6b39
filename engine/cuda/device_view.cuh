#pragma once
// What every kernel of the CUDA backend sees: raw pointers into the device state and the
// scene's constants, passed by value (one struct, so a CUDA graph node holds it all).
#include <cuda_runtime.h>

#include "engine/core/vec3.hpp"
#include "engine/cuda/cell_grid.hpp"
#include "engine/physics/contact_law.hpp"
#include "engine/physics/stability.hpp"
#include "engine/physics/walls.hpp"

namespace engine::cuda {

constexpr int kBlock = 128;
// Compile-time bound of a neighbour row (the rebuild keeps the old row in registers /
// local memory while it merges the history): the polydisperse bound; monodisperse scenes
// use fewer slots at run time (DeviceView::k_max).
constexpr int kMaxNeighbours = 44;
// The row capacity of a monodisperse scene (a dense bed has at most about 12-14 centres
// within d + skin (0.2 d); 20 leaves room for compressed beds). Every scene's rows have at
// least this many slots (bench/pending/first_batch_beside_row_length.patch relies on it).
constexpr int kMonoNeighbours = 20;
static_assert(kMonoNeighbours <= kMaxNeighbours, "the monodisperse row fits the bound");
// Bit k < kWallBit of DeviceView::touched: pair slot k touched at the last step (its history
// may be nonzero); bit kWallBit + wi: wall wi did. A contact that ends has its history
// zeroed once, instead of every non-touching slot being rewritten every step.
constexpr int kWallBit = kMaxNeighbours;
static_assert(kWallBit + kFixedWalls + kMaxPlates <= 64, "one 64-bit mask per particle");

// DeviceView::flags: the host's three words, then the persistent kernel's rotation.
constexpr int kRotationFlag = 3;
constexpr int kFlagWords = kRotationFlag + 3;

// The uniform grid of cubic cells over the drum's box is GridSpec (cell_grid.hpp). The
// particles are counting-sorted by cell at each rebuild (neighbour_kernels.cuh): no
// capacity that a dense cell could overflow.

struct DeviceView {
  int n, k_max, plates;
  const double *radius, *inv_mass, *inv_inertia;
  // > 0 when every particle has this radius / inverse moment of inertia (a monodisperse
  // scene): the kernels then take it from here instead of gathering it per partner (the
  // same value, so the same arithmetic).
  double uniform_radius, uniform_inv_inertia;
  Vec3 *x[2], *v[2], *w[2];  // ping-pong: a step reads [cur] and writes [1 - cur]
  Vec3* x_build;             // positions at the last rebuild
  // [n]: the persistent id of the particle at array index i. The arrays start in id order
  // and are sorted by cell from time to time (reorder_kernels.cuh); ids travel with them.
  unsigned* id;
  int* nbr_count;
  unsigned* nbr_idx;  // [slot * n + i]: the partner's array index, rows sorted by partner id
  Vec3* hist;         // [slot * n + i]: i's copy of the tangential history
  Vec3* wall_hist;    // [wall * n + i]
  unsigned long long* touched;  // see kWallBit
  double* overlap_max;  // running max of overlap / d per particle since the last check
  double* stability_max;  // running max of the grain's leap-frog stability number, likewise
  int* pair_contacts;   // touching pairs of i at the last step
  int* wall_contacts;
  int* contacts[2];  // touching contacts of i, ping-pong with the state: the step reads
                     // the previous step's counts (rolling-friction cap) from [cur]
  int* cell_start;     // [cells + 1]: cell c holds sorted[cell_start[c] .. cell_start[c + 1])
  int* particle_cell;  // [n]: the cell of i at the last rebuild
  int* particle_rank;  // [n]: i's place among its cell's particles
  unsigned* sorted;    // [n]: particle indices by cell
  int* scan_sums;      // [scan chunks]: the prefix-sum passes' chunk sums
  // [0] rebuild due, [1] neighbour row full, [2] rebuilds done, [kRotationFlag ..
  // kRotationFlag + 2] the persistent kernel's own rebuild flags (persistent_kernel.cuh;
  // zero between its launches)
  int* flags;
  const double2* plate_dir;  // [step of the chunk][plate]: (cos, sin) of phi_k + theta
  ContactParams pp, pw;
  double lag_pp, lag_pw;  // dt + 2 gamma_n of each contact type (physics/stability.hpp)
  WallSet walls;
  Vec3 gravity;
  double dt, skin, rebuild_threshold2;
  GridSpec grid;
};

__device__ inline double radius_of(const DeviceView& d, unsigned j) {
  return d.uniform_radius > 0.0 ? d.uniform_radius : d.radius[j];
}
__device__ inline double inv_inertia_of(const DeviceView& d, unsigned j) {
  return d.uniform_inv_inertia > 0.0 ? d.uniform_inv_inertia : d.inv_inertia[j];
}

// Contact of a sphere with wall wi (0..2 the fixed walls, then the plates at the step's
// row of the direction table).
__device__ inline WallContact wall_at(const DeviceView& d, int wi, Vec3 x, double radius,
                                      int table_row) {
  if (wi < kFixedWalls) return wall_contact(d.walls, wi, x, radius);
  const int k = wi - kFixedWalls;
  const double2 dir = d.plate_dir[table_row * d.plates + k];
  return plate_wall_contact(d.walls, k, x, radius, dir.x, dir.y);
}

}  // namespace engine::cuda
