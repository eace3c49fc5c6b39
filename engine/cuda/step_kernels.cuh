#pragma once
// The step kernel: L threads (a tile) per particle, gather formulation.
//
// Why a tile and a task queue: one thread walking all of a particle's neighbour slots and
// walls diverges, because the 32 particles of a warp touch at different slots, so the warp
// pays for the expensive contact law at nearly every slot (the first version measured
// 34 µs per base-case step this way). Here the tile first tests its particle's candidates
// and walls L at a time with the cheap touching test (spheres_touch / the wall geometry),
// packs the touching ones into a queue in shared memory (pairs by slot, then walls, the
// CPU backend's order), then evaluates the queue L contacts at a time, every lane busy.
// Lane 0 adds the contributions in queue order, so the force is summed in exactly the
// order of the CPU reference and the result is bit for bit the same for every L.
#include <cooperative_groups.h>
#include <cuda_runtime.h>

#include "engine/cuda/device_view.cuh"
#include "engine/cuda/pool_entry.hpp"
#include "engine/physics/contact_kinematics.hpp"
#include "engine/physics/contact_law.hpp"
#include "engine/physics/leapfrog.hpp"

namespace engine::cuda {

// Queue entries: a pair slot k < kWallTask, a wall wi as kWallTask + wi.
// Resident blocks per SM the step kernel is compiled for (caps its registers): the base
// case's 14,030 x 4 threads then run in a single wave (440 blocks <= 132 x 4).
constexpr int kStepBlocksPerSm = 4;
constexpr int kWallTask = 64;
constexpr int kMaxTasks = kMaxNeighbours + kFixedWalls + kMaxPlates;
static_assert(kMaxNeighbours <= kWallTask && kWallTask + kFixedWalls + kMaxPlates <= 255,
              "queue entries are bytes");

// Where a step says that the next one must rebuild: the graph path's conditional node of
// the next step (active; 0: plain launches, no node), and the word to set (null:
// flags[0]; the persistent kernel passes its own, persistent_kernel.cuh).
struct RebuildSignal {
  cudaGraphConditionalHandle next = 0;
  int active = 0;
  int* due = nullptr;
};

// Flags a rebuild when particle i moved more than skin/2 since the last build: a pair can
// close by twice the largest displacement. The first thread to flag it also opens the
// next step's conditional node (graph path: exactly one caller, since flags[0] is 0 at the
// start of every step, the rebuild before it having cleared it; the persistent kernel's
// words are cleared two steps ahead, persistent_kernel.cuh).
__device__ inline void flag_rebuild_if_due(const DeviceView& d, int i, Vec3 x, RebuildSignal sig) {
  if (norm2(x - d.x_build[i]) > d.rebuild_threshold2) {
    const int was = atomicOr(sig.due ? sig.due : &d.flags[0], 1);
    if (sig.active && was == 0) cudaGraphSetConditional(sig.next, 1);
  }
}

// A block's shared memory for L threads per particle: each tile's task queue and the
// contributions of one round. With several lanes the touching pairs' partner indices ride
// along in the queue (partner[tile][p] for p < pairs), so the evaluation does not load
// the neighbour row a second time (the lane that evaluates a pair is not the one that
// loaded it). One lane per particle keeps the queue only (it sums in registers, and the
// partner array would cost 22 KB per block, holding the card to 6 blocks per SM); it
// reloads the row's index, from L1.
template <int L>
struct StepShared {
  unsigned char queue[kBlock / L][kMaxTasks];
  unsigned partner[kBlock / L][kMaxNeighbours];
  double part[kBlock / L][L][7];  // force, torque, normal stiffness
};
template <>
struct StepShared<1> {
  unsigned char queue[kBlock][kMaxTasks];
};

// The pooled evaluation (CudaExecution::pooling): the touching contacts of all 32 / L
// particles of a warp are evaluated 32 at a time, whichever particle owns them, so a warp
// pays ceil(sum of its particles' contacts / 32) rounds of the contact law instead of the
// largest particle's ceil(contacts / L). end[tile]: the inclusive prefix of the warp's task
// counts (block-level tile index); part: one round's results, one slot per lane (force,
// torque, normal stiffness, overlap / d), read back by the owners in queue order.
template <int L>
struct PoolShared {
  int end[kBlock / L];
  double part[kBlock / 32][32][8];
};

// One queued contact of particle i (state si), entry p of its tile's queue (block-level
// tile index `slot`): its kinematics (a pair or a wall), the shared law with the contact's
// history updated in place, and the overlap / d it reached. Both evaluations of phase 2 (per
// tile, pooled) call this, so they cannot differ in what a contact computes.
template <int L, class Real>
__device__ inline double evaluate_task(const DeviceView& d, int cur, int table_row, double omega, int i,
                                       const ParticleState& si, int slot, int p, const StepShared<L>& sh,
                                       const ContactParamsT<Real>& pp, const ContactParamsT<Real>& pw,
                                       Real dt, ContactForce& cf) {
  // Only the kinematics differ between a pair and a wall; the law (most of a contact's
  // square roots and divisions) is one call for both, so a warp whose round mixes pairs
  // and walls runs it once, not once per branch.
  const int n = d.n;
  const int task = sh.queue[slot][p];
  const bool pair = task < kWallTask;
  const double inv_d = 0.5 / si.radius;
  ContactKinematicsT<Real> ck;
  Vec3* history;
  double ratio;
  if (pair) {
    unsigned j;
    if constexpr (L > 1) {
      j = sh.partner[slot][p];
    } else {
      j = d.nbr_idx[task * n + i];
    }
    const ParticleState sj{d.x[cur][j], d.v[cur][j], d.w[cur][j], radius_of(d, j),
                           inv_inertia_of(d, j), d.contacts[cur][j]};
    pair_kinematics(si, sj, ck);  // touches: the same test as phase 1
    history = &d.hist[task * n + i];
    ratio = static_cast<double>(ck.overlap) * inv_d;
  } else {
    const int wi = task - kWallTask;
    const WallContact wc = wall_at(d, wi, si.x, si.radius, table_row);
    ck = wall_kinematics<Real>(si, wc, omega);
    history = &d.wall_hist[wi * n + i];
    ratio = wc.overlap * inv_d;  // the geometry's, as on the CPU
  }
  Vec3T<Real> h = vec3_cast<Real>(*history);
  cf = contact_force_cast<double>(contact_force(select_contact_params(pair, pp, pw), ck, dt, h));
  *history = vec3_cast<double>(h);
  return ratio;
}

// Phase 2 of a pooled step (PoolShared): lane q of the warp evaluates entry base + q of the
// warp's tasks laid end to end (tile after tile, each tile's queue in order), for
// whichever particle owns it; then lane 0 of each tile adds the entries of its particle
// that the round holds, in queue order. The owner adds exactly the same contributions in
// exactly the same order as the per-tile evaluation, so the sums are bit for bit the same
// (the device-vs-CPU tests run this path too). Every lane of the warp calls this.
template <int L, class Real>
__device__ void pooled_contacts(const DeviceView& d, int cur, int table_row, double omega, int tid,
                                int tasks, int pairs, StepShared<L>& sh, PoolShared<L>& pool,
                                const ContactParamsT<Real>& pp, const ContactParamsT<Real>& pw, Real dt,
                                bool owner_lane, Vec3& f, Vec3& t, double& stiffness_pp,
                                double& stiffness_pw, double& max_ratio) {
  constexpr int kTiles = 32 / L;  // tiles of a warp
  const int lane = static_cast<int>(threadIdx.x & 31u);
  const int warp = static_cast<int>(threadIdx.x >> 5);
  const int first_tile = warp * kTiles;  // block-level index of the warp's first tile
  // Inclusive prefix of the task counts over the warp's tiles (every lane of a tile holds
  // its tile's count, so shifting by k tiles is shifting by k * L lanes).
  int end = tasks;
#pragma unroll
  for (int k = 1; k < kTiles; k *= 2) {
    const int before = __shfl_up_sync(0xffffffffu, end, k * L);
    if (lane >= k * L) end += before;
  }
  const int total = __shfl_sync(0xffffffffu, end, 31);
  const int begin = end - tasks;
  if (owner_lane) pool.end[tid] = end;
  __syncwarp();
  double(&part)[32][8] = pool.part[warp];
  for (int base = 0; base < total; base += 32) {
    const int g = base + lane;
    if (g < total) {
      // The owner: the first of the warp's tiles whose prefix end exceeds g.
      const PoolEntry entry = pool_entry(&pool.end[first_tile], kTiles, g);
      const int ot = first_tile + entry.tile;
      const int p = entry.place;
      const int oi = blockIdx.x * (kBlock / L) + ot;
      const ParticleState si{d.x[cur][oi], d.v[cur][oi], d.w[cur][oi], radius_of(d, oi),
                             inv_inertia_of(d, oi), d.contacts[cur][oi]};
      ContactForce cf;
      const double ratio = evaluate_task<L, Real>(d, cur, table_row, omega, oi, si, ot, p, sh, pp, pw, dt, cf);
      double* mine = part[lane];
      mine[0] = cf.force.x, mine[1] = cf.force.y, mine[2] = cf.force.z;
      mine[3] = cf.torque.x, mine[4] = cf.torque.y, mine[5] = cf.torque.z;
      mine[6] = cf.stiffness;
      mine[7] = ratio;
    }
    __syncwarp();
    if (owner_lane) {
      const int from = begin > base ? begin : base;
      const int to = end < base + 32 ? end : base + 32;
      for (int q = from; q < to; ++q) {
        const double* c = part[q - base];
        f += Vec3{c[0], c[1], c[2]};
        t += Vec3{c[3], c[4], c[5]};
        if (q - begin < pairs) {
          stiffness_pp += c[6];
        } else {
          stiffness_pw += c[6];
        }
        max_ratio = fmax(max_ratio, c[7]);
      }
    }
    __syncwarp();
  }
}

// One step of particle i by its tile (slot tid of the block's tiles). Real is the
// precision of each contact's touching test, kinematics and law (numerics.force_precision),
// exactly as in the CPU backend: history, sums and state stay double, the contact converts
// at its boundary. For double every cast is the identity.
//
// Pool (pooled_step_kernel): phase 2 runs over the whole warp (PoolShared above). Every
// lane of the warp must then take part, so the kernel calls this for particles past the
// last too (i >= n): they touch nothing, load only particle 0's state and write nothing.
//
// Warp-wide control flow: every ballot, barrier and shuffle runs over all the lanes of
// the warp that hold a particle at once (`lanes`), and every loop that contains one runs
// to a bound the same for all of them (the warp's longest row, its most tasks), the
// shorter tiles' extra rounds predicated off. A tile-wide ballot inside a loop whose trip
// count differs between the tiles of a warp leaves the warp diverged there, and the
// compiler's fallback for a diverged warp runs the vote once per tile, one after
// another: ncu on the settled base case (session 20, bench/RESULTS.md) found every warp
// on that path at each ballot, 8 votes per ballot at 4 lanes, about 12 % of the kernel's
// stall samples. The callers give the tiles of a warp consecutive particles, so the tiles
// past the last particle are the warp's last ones (and a pooled step has every lane).
//
// TouchOnly (touch_phase_kernel, `tumbler bench --phases` only): phase 1 alone, to split
// the kernel's time between finding the touching contacts and evaluating them. It writes
// what phase 1 decides (the contact counts and touched mask, the histories of contacts
// that ended: what the next full step would write too), so the compiler keeps its work,
// and it leaves the state, the histories of live contacts and the rebuild flag alone.
// The queue in shared memory is not read then, so the compiler may drop its stores: the
// figure is of the loads and tests, a little below phase 1 inside the whole kernel.
template <int L, class Real = double, bool Pool = false, bool TouchOnly = false>
__device__ void step_particle(const DeviceView& d, int cur, int table_row, double omega,
                              RebuildSignal sig, int i_in, int tid, StepShared<L>& sh,
                              const cooperative_groups::thread_block_tile<L>& tile,
                              PoolShared<L>* pool = nullptr) {
  auto& queue = sh.queue;
  const int r = static_cast<int>(tile.thread_rank());
  const int n = d.n;
  const unsigned below = (1u << r) - 1u;
  const bool active = !Pool || i_in < n;  // always true without Pool (the caller checks)
  const int i = active ? i_in : 0;
  const int shift = static_cast<int>(threadIdx.x & 31u) - r;  // the tile's first lane in the warp
  unsigned lanes = 0xffffffffu;  // the lanes of the warp in this call (see above)
  if constexpr (!Pool) {
    const int tiles = min(32 / L, n - (i_in - shift / L));
    if (tiles * L < 32) lanes = (1u << (tiles * L)) - 1u;
  }
  // The tile's bits of a warp-wide ballot.
  auto tile_ballot = [&](bool p) -> unsigned {
    if constexpr (L == 1) {
      return p ? 1u : 0u;
    } else {
      return (__ballot_sync(lanes, p) >> shift) & ((1u << L) - 1u);
    }
  };

  // 1. Which contacts touch. A batch of up to 16 candidates has all its loads issued before
  // any test, so the tile waits for memory about twice per batch (indices, then
  // positions), not twice per round of L; a dense bed's row (<= 13) is one batch. A
  // contact that ended has its history zeroed once (the touched mask).
  constexpr int kRounds = L >= 4 ? 16 / L : 4;  // rounds of L slots per batch
  // The particle's own state is loaded here, with the row's length, so that its latency
  // overlaps the candidates' loads instead of following the tests (loads do not move
  // across the tile's barrier on their own).
  const Vec3 xi = d.x[cur][i];
  const double ri = radius_of(d, i);
  const ParticleState si{xi, d.v[cur][i], d.w[cur][i], ri, inv_inertia_of(d, i), d.contacts[cur][i]};
  const double ratio_before = r == 0 && active ? d.overlap_max[i] : 0.0;
  const int count = active ? d.nbr_count[i] : 0;
  const unsigned long long was = active ? d.touched[i] : 0ull;
  // One lane per particle has no warp-wide operation in its loops: its own bounds.
  const int rounds_count = L == 1 ? count : __reduce_max_sync(lanes, count);
  unsigned long long now = 0;
  int tasks = 0;
  for (int batch = 0; batch < rounds_count; batch += kRounds * L) {
    unsigned cand[kRounds];
    Vec3 xj[kRounds];
    double rj[kRounds];
#pragma unroll
    for (int q = 0; q < kRounds; ++q) {
      const int k = batch + q * L + r;
      cand[q] = k < count ? d.nbr_idx[k * n + i] : 0u;
    }
#pragma unroll
    for (int q = 0; q < kRounds; ++q) {
      if (batch + q * L + r < count) {
        xj[q] = d.x[cur][cand[q]];
        rj[q] = radius_of(d, cand[q]);
      }
    }
#pragma unroll
    for (int q = 0; q < kRounds; ++q) {
      const int base = batch + q * L;
      if (base >= rounds_count) break;
      const int k = base + r;
      const bool touch = k < count && spheres_touch<Real>(xi, ri, xj[q], rj[q]);
      if (k < count && !touch && ((was >> k) & 1ull)) d.hist[k * n + i] = Vec3{};
      const unsigned m = tile_ballot(touch);
      if (touch) {
        const int p = tasks + __popc(m & below);
        queue[tid][p] = static_cast<unsigned char>(k);
        if constexpr (L > 1) sh.partner[tid][p] = cand[q];
      }
      tasks += __popc(m);
      now |= static_cast<unsigned long long>(m) << base;
    }
  }
  const int pairs = tasks;
  // The same number of wall rounds for every lane (a pooled step's idle lanes test none).
  const int walls_all = kFixedWalls + d.plates;
  const int nw = active ? walls_all : 0;
  for (int base = 0; base < walls_all; base += L) {
    const int wi = base + r;
    bool touch = false;
    if (wi < nw) {
      touch = wall_at(d, wi, xi, ri, table_row).touching;  // the geometry is double
      if (!touch && ((was >> (kWallBit + wi)) & 1ull)) d.wall_hist[wi * n + i] = Vec3{};
    }
    const unsigned m = tile_ballot(touch);
    if (touch) queue[tid][tasks + __popc(m & below)] = static_cast<unsigned char>(kWallTask + wi);
    tasks += __popc(m);
    now |= static_cast<unsigned long long>(m) << (kWallBit + base);
  }
  __syncwarp(lanes);  // the tile's queue (a pooled step: the other tiles' too) is read below
  if constexpr (TouchOnly) {
    if (r == 0 && active) {
      d.pair_contacts[i] = pairs;
      d.wall_contacts[i] = tasks - pairs;
      if (now != was) d.touched[i] = now;
    }
    return;
  }

  // 2. Evaluate the touching contacts, L at a time.
  const ContactParamsT<Real> pp = contact_params_cast<Real>(d.pp);
  const ContactParamsT<Real> pw = contact_params_cast<Real>(d.pw);
  const Real dt = static_cast<Real>(d.dt);
  double max_ratio = ratio_before;
  Vec3 f{}, t{};
  double stiffness_pp = 0.0, stiffness_pw = 0.0;
  if constexpr (Pool) {
    pooled_contacts<L, Real>(d, cur, table_row, omega, tid, tasks, pairs, sh, *pool, pp, pw, dt, r == 0,
                             f, t, stiffness_pp, stiffness_pw, max_ratio);
  } else {
  const int rounds_tasks = L == 1 ? tasks : __reduce_max_sync(lanes, tasks);
  for (int base = 0; base < rounds_tasks; base += L) {
    const int p = base + r;
    ContactForce cf;
    if (p < tasks) {
      max_ratio = fmax(max_ratio, evaluate_task<L, Real>(d, cur, table_row, omega, i, si, tid, p, sh, pp, pw, dt, cf));
    }
    // The stiffness sums follow the CPU's order too: pairs, then walls (queue order).
    if constexpr (L == 1) {
      if (p < tasks) {
        f += cf.force;
        t += cf.torque;
        if (p < pairs) {
          stiffness_pp += cf.stiffness;
        } else {
          stiffness_pw += cf.stiffness;
        }
      }
    } else {
      double* mine = sh.part[tid][r];
      mine[0] = cf.force.x, mine[1] = cf.force.y, mine[2] = cf.force.z;
      mine[3] = cf.torque.x, mine[4] = cf.torque.y, mine[5] = cf.torque.z;
      mine[6] = cf.stiffness;
      __syncwarp(lanes);
      if (r == 0) {
        const int in_round = tasks - base < L ? tasks - base : L;
        for (int q = 0; q < in_round; ++q) {
          const double* c = sh.part[tid][q];
          f += Vec3{c[0], c[1], c[2]};
          t += Vec3{c[3], c[4], c[5]};
          if (base + q < pairs) {
            stiffness_pp += c[6];
          } else {
            stiffness_pw += c[6];
          }
        }
      }
      __syncwarp(lanes);
    }
  }
  }  // not Pool
  for (int offset = L / 2; offset > 0; offset /= 2) {
    max_ratio = fmax(max_ratio, __shfl_down_sync(lanes, max_ratio, offset, L));
  }
  if (r != 0 || !active) return;

  // 3. Lane 0 integrates its particle.
  Vec3 x = si.x, v = si.v, w = si.w;
  leapfrog_update(x, v, w, f, t, d.inv_mass[i], si.inv_inertia, d.gravity, d.dt);
  const int nxt = 1 - cur;
  d.x[nxt][i] = x;
  d.v[nxt][i] = v;
  d.w[nxt][i] = w;
  // Running maxima, written only when they grow (most steps they do not).
  if (max_ratio > ratio_before || max_ratio != max_ratio) d.overlap_max[i] = max_ratio;
  const double stability =
      grain_stability_number(stiffness_pp, stiffness_pw, d.lag_pp, d.lag_pw, d.inv_mass[i], d.dt);
  if (stability > d.stability_max[i]) d.stability_max[i] = stability;
  d.pair_contacts[i] = pairs;
  d.wall_contacts[i] = tasks - pairs;
  d.contacts[nxt][i] = tasks;
  if (now != was) d.touched[i] = now;
  flag_rebuild_if_due(d, i, x, sig);
}

// B: the resident blocks per SM the kernel is compiled for (registers <= 64K / (128 B));
// more blocks hide more latency when several scenes share the card, at the price of
// spilled registers (CudaExecution::blocks_per_sm, measured in bench/RESULTS.md).
template <int L, int B = kStepBlocksPerSm, class Real = double>
__global__ void __launch_bounds__(kBlock, B) step_kernel(DeviceView d, int cur, int table_row,
                                                      double omega, RebuildSignal sig) {
  __shared__ StepShared<L> sh;
  const auto tile = cooperative_groups::tiled_partition<L>(cooperative_groups::this_thread_block());
  const int tid = threadIdx.x / L;
  const int i = blockIdx.x * (kBlock / L) + tid;
  if (i < d.n) step_particle<L, Real>(d, cur, table_row, omega, sig, i, tid, sh, tile);
}

// The step kernel with pooled contact evaluation (PoolShared; CudaExecution::pooling): the
// default register budget, every thread of the grid in step_particle (see Pool there).
template <int L, class Real = double>
__global__ void __launch_bounds__(kBlock, kStepBlocksPerSm)
    pooled_step_kernel(DeviceView d, int cur, int table_row, double omega, RebuildSignal sig) {
  __shared__ StepShared<L> sh;
  __shared__ PoolShared<L> pool;
  const auto tile = cooperative_groups::tiled_partition<L>(cooperative_groups::this_thread_block());
  const int tid = threadIdx.x / L;
  const int i = blockIdx.x * (kBlock / L) + tid;
  step_particle<L, Real, true>(d, cur, table_row, omega, sig, i, tid, sh, tile, &pool);
}

// Phase 1 of the step kernel alone (step_particle's TouchOnly), with the default kernel's
// launch shape and register budget, for `tumbler bench --phases`.
template <int L>
__global__ void __launch_bounds__(kBlock, kStepBlocksPerSm) touch_phase_kernel(DeviceView d, int cur,
                                                                             int table_row) {
  __shared__ StepShared<L> sh;
  const auto tile = cooperative_groups::tiled_partition<L>(cooperative_groups::this_thread_block());
  const int tid = threadIdx.x / L;
  const int i = blockIdx.x * (kBlock / L) + tid;
  if (i < d.n) step_particle<L, double, false, true>(d, cur, table_row, 0.0, RebuildSignal{}, i, tid, sh, tile);
}

// The graph's first node: the first step's conditional node opens when a rebuild is due
// from before the graph started.
__global__ void load_rebuild_condition(DeviceView d, cudaGraphConditionalHandle first) {
  if (threadIdx.x == 0 && blockIdx.x == 0) cudaGraphSetConditional(first, d.flags[0] ? 1 : 0);
}

// After a new state: the contacts of the state as it is (the first step's rolling cap),
// touching in the force precision, as in the step.
template <class Real = double>
__global__ void count_contacts_kernel(DeviceView d, int cur) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= d.n) return;
  const ParticleState si{d.x[cur][i], d.v[cur][i], d.w[cur][i], radius_of(d, i), inv_inertia_of(d, i), 0};
  int touching = 0;
  for (int k = 0; k < d.nbr_count[i]; ++k) {
    const unsigned j = d.nbr_idx[k * d.n + i];
    if (spheres_touch<Real>(si.x, si.radius, d.x[cur][j], radius_of(d, j))) ++touching;
  }
  for (int wi = 0; wi < kFixedWalls + d.plates; ++wi) {
    touching += wall_at(d, wi, si.x, si.radius, 0).touching;
  }
  d.contacts[cur][i] = touching;
}

}  // namespace engine::cuda
