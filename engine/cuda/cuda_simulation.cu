// The CUDA backend. The whole state lives on the device in double precision; snapshots and
// a few reduced diagnostics are the only traffic.
//
// One step, on the Simulation's own stream:
//   rebuild   a counting sort of the particles by cell, then the neighbour rows
//             (neighbour_kernels.cuh), only when the previous step flagged it
//   step      gather with L threads per particle (step_kernels.cuh): sums the force on
//             particle i from its neighbour row and the walls with the shared physics
//             headers, integrates it, reads buffer cur and writes buffer 1 - cur
//             (ping-pong: no atomics on the state, deterministic), and flags a rebuild
//             when i moved more than skin/2 since the last build.
// Two step paths, with identical results:
//   graph  100 steps as one CUDA graph; each step's rebuild is a conditional (IF) node
//          that the previous step opens, so a step without a rebuild is one kernel node
//          plus one closed conditional node.
//   plain  every kernel launched every step; the rebuild kernels return at once unless
//          flagged. Short chunks always take this path.
//
// Bit-for-bit agreement with the CPU reference: the kernels call the same inline physics
// and add the contacts in the same order (neighbours sorted by partner id, then the
// walls), device code is built with --fmad=false, the plates' directions come from a
// table the host fills with the same cos/sin calls and the same accumulated drum angle as
// the CPU backend, and a rebuild happens at exactly the steps where the CPU backend
// rebuilds.
//
// Where neighbours.reorder_every > 0 (the default, 50; the CPU backend's cadence too),
// particles are sorted by cell from time to time (reorder_kernels.cuh), at the first chunk
// of steps after a new state and then whenever the host has seen neighbours.reorder_every
// more rebuilds at its checks than at the last sort (session 26, H200: 1.2x on a
// randomly ordered base-case bed, 1.7x at 1e6 particles; bench/RESULTS.md): a particle's
// array index is then not its persistent id (DeviceView::id). Snapshots and saved states are put back in id order
// on the host; the rows stay sorted by partner id, so the sums do not change.
#include <cuda_runtime.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/cuda/cuda_check.hpp"
#include "engine/cuda/cuda_simulation.hpp"
#include "engine/cuda/cuda_events.hpp"
#include "engine/cuda/device_array.hpp"
#include "engine/cuda/device_view.cuh"
#include "engine/cuda/neighbour_kernels.cuh"
#include "engine/cuda/persistent_kernel.cuh"
#include "engine/cuda/reorder_kernels.cuh"
#include "engine/cuda/step_kernels.cuh"
#include "engine/errors.hpp"
#include "engine/packing.hpp"
#include "engine/physics/particle_measures.hpp"
#include "engine/physics/walls.hpp"
#include "engine/physics_setup.hpp"

namespace engine::cuda {

// The device indexes a particle's neighbour slots and wall histories as slot * n + i in
// int: the most particles a scene file may ask for must fit (engine/scene.hpp).
static_assert(kMaxParticleCount * kMaxNeighbours <= std::numeric_limits<int>::max(),
              "slot * n + i must stay within int for every scene a file may describe");
static_assert(kMaxParticleCount * (kFixedWalls + kMaxPlates) <= std::numeric_limits<int>::max(),
              "wall * n + i must stay within int for every scene a file may describe");

namespace {

constexpr int kGraphSteps = 100;  // steps per captured graph (even: ping-pong returns)

// Per-block partial reductions for the diagnostics; the host adds the blocks in order.
struct Partial {
  double kinetic;
  double max_speed2;
  double max_overlap;
  double max_stability;
  long long pairs, walls, escaped;
  int max_neighbours;
};

__global__ void diagnostics_kernel(DeviceView d, int cur, double drum_radius, double drum_length,
                                   Partial* out) {
  __shared__ Partial s[kBlock];
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  Partial p{0.0, 0.0, 0.0, 0.0, 0, 0, 0, 0};
  if (i < d.n) {
    const Vec3 x = d.x[cur][i], v = d.v[cur][i], w = d.w[cur][i];
    p.kinetic = kinetic_energy(v, w, d.inv_mass[i], d.inv_inertia[i]);
    p.max_speed2 = norm2(v);
    p.max_overlap = d.overlap_max[i];
    p.max_stability = d.stability_max[i];
    p.pairs = d.pair_contacts[i];
    p.walls = d.wall_contacts[i];
    p.escaped = escaped_drum(x, d.radius[i], drum_radius, drum_length) ? 1 : 0;
    p.max_neighbours = d.nbr_count[i];
  }
  s[threadIdx.x] = p;
  __syncthreads();
  for (int half = blockDim.x / 2; half > 0; half /= 2) {
    if (threadIdx.x < half) {
      Partial& a = s[threadIdx.x];
      const Partial& b = s[threadIdx.x + half];
      a.kinetic += b.kinetic;
      a.max_speed2 = fmax(a.max_speed2, b.max_speed2);
      // NaN must survive the reduction so the stability check sees it.
      a.max_overlap = (isnan(a.max_overlap) || isnan(b.max_overlap)) ? NAN
                                                                    : fmax(a.max_overlap, b.max_overlap);
      a.max_stability = fmax(a.max_stability, b.max_stability);
      a.pairs += b.pairs;
      a.walls += b.walls;
      a.escaped += b.escaped;
      a.max_neighbours = max(a.max_neighbours, b.max_neighbours);
    }
    __syncthreads();
  }
  if (threadIdx.x == 0) out[blockIdx.x] = s[0];
}

int blocks_for(int n) { return std::max(1, (n + kBlock - 1) / kBlock); }

// The step kernel of the default register budget for L threads per particle.
template <class Real>
void* default_budget_step(int lanes) {
  switch (lanes) {
    case 1: return reinterpret_cast<void*>(&step_kernel<1, kStepBlocksPerSm, Real>);
    case 2: return reinterpret_cast<void*>(&step_kernel<2, kStepBlocksPerSm, Real>);
    case 4: return reinterpret_cast<void*>(&step_kernel<4, kStepBlocksPerSm, Real>);
    case 8: return reinterpret_cast<void*>(&step_kernel<8, kStepBlocksPerSm, Real>);
    default: throw std::invalid_argument("CUDA backend: threads_per_particle must be 1, 2, 4 or 8");
  }
}

// The step kernel, and the persistent kernel, for L threads per particle.
// Other register budgets (blocks_per_sm 6, 8) exist for the default lane counts only, and
// float forces for the default budget only.
void* step_function(int lanes, int blocks_per_sm, bool float_forces, bool pooled) {
  if (pooled) {
    if (float_forces || blocks_per_sm != kStepBlocksPerSm || (lanes != 1 && lanes != 4)) {
      throw std::invalid_argument("CUDA backend: pooled contacts are compiled for double forces, "
                                  "the default register budget and 1 or 4 threads per particle");
    }
    return lanes == 1 ? reinterpret_cast<void*>(&pooled_step_kernel<1>)
                      : reinterpret_cast<void*>(&pooled_step_kernel<4>);
  }
  if (float_forces) {
    if (blocks_per_sm != kStepBlocksPerSm) {
      throw std::invalid_argument("CUDA backend: float forces have one register budget "
                                  "(blocks_per_sm 0 or 4)");
    }
    return default_budget_step<float>(lanes);
  }
  if (blocks_per_sm == kStepBlocksPerSm) return default_budget_step<double>(lanes);
  if (blocks_per_sm == 6 && lanes == 1) return reinterpret_cast<void*>(&step_kernel<1, 6>);
  if (blocks_per_sm == 6 && lanes == 4) return reinterpret_cast<void*>(&step_kernel<4, 6>);
  if (blocks_per_sm == 8 && lanes == 1) return reinterpret_cast<void*>(&step_kernel<1, 8>);
  if (blocks_per_sm == 8 && lanes == 4) return reinterpret_cast<void*>(&step_kernel<4, 8>);
  throw std::invalid_argument("CUDA backend: blocks_per_sm must be 4, or 6 or 8 with 1 or 4 "
                              "threads per particle");
}

// Phase 1 of the default step kernel alone (bench --phases), for L threads per particle.
void* touch_phase_function(int lanes) {
  switch (lanes) {
    case 1: return reinterpret_cast<void*>(&touch_phase_kernel<1>);
    case 2: return reinterpret_cast<void*>(&touch_phase_kernel<2>);
    case 4: return reinterpret_cast<void*>(&touch_phase_kernel<4>);
    case 8: return reinterpret_cast<void*>(&touch_phase_kernel<8>);
    default: throw std::invalid_argument("CUDA backend: threads_per_particle must be 1, 2, 4 or 8");
  }
}

void* persistent_function(int lanes) {
  switch (lanes) {
    case 1: return reinterpret_cast<void*>(&persistent_steps<1>);
    case 2: return reinterpret_cast<void*>(&persistent_steps<2>);
    case 4: return reinterpret_cast<void*>(&persistent_steps<4>);
    case 8: return reinterpret_cast<void*>(&persistent_steps<8>);
    default: throw std::invalid_argument("CUDA backend: threads_per_particle must be 1, 2, 4 or 8");
  }
}

class CudaSimulation final : public Simulation {
 public:
  CudaSimulation(const Scene& scene, const CudaExecution& execution)
      : Simulation(scene) {
    if (scene.neighbours.rebuild_every != 0) {
      throw std::invalid_argument(
          "the CUDA backend rebuilds on displacement only: neighbours.rebuild_every must be 0");
    }
    check_cuda_execution(execution);
    float_forces_ = scene.numerics.force_precision == ForcePrecision::Float;
    if (float_forces_ && (execution.pooling == Pooling::On || execution.blocks_per_sm == 6 || execution.blocks_per_sm == 8)) {
      throw InputError("scene \"" + scene.name + "\"", "/numerics/force_precision",
                       "float forces run with the default register budget and without --pooled; use "
                       "\"double\" or leave out --pooled and --blocks-per-sm 6|8");
    }
    if (float_forces_ && execution.path == StepPath::Persistent) {
      throw InputError("scene \"" + scene.name + "\"", "/numerics/force_precision",
                       "float forces run on the graph and plain CUDA step paths, not on the "
                       "persistent one; use \"double\" or another path");
    }
    walls_ = make_wall_set(scene);
    InitialPacking packing = initial_packing(scene);
    const std::size_t n = packing.position.size();
    lanes_ = threads_per_particle(execution, n, float_forces_);
    path_ = resolved_step_path(execution, static_cast<long long>(n), float_forces_);
    if (path_ == StepPath::Persistent && execution.path == StepPath::Auto && !cooperative_launch()) {
      path_ = StepPath::Graph;  // the default falls back; an explicit persistent path is refused below
    }
    blocks_per_sm_ = execution.blocks_per_sm > 0 ? execution.blocks_per_sm : kStepBlocksPerSm;
    pooled_ = resolved_pooled(execution, static_cast<long long>(n), float_forces_);
    cell_order_ = execution.cell_order;
    step_function(lanes_, blocks_per_sm_, float_forces_, pooled_);  // the lanes chosen by size too
    // Everything that may refuse the scene has run: from here the stream is owned, and a
    // later failure destroys it before the exception leaves (no destructor runs then).
    TUMBLER_CUDA_CHECK(cudaStreamCreateWithFlags(&stream_, cudaStreamNonBlocking));
    try {
      construct_on_device(packing);
    } catch (...) {
      cudaStreamDestroy(stream_);
      throw;
    }
  }

 private:
  static bool cooperative_launch() {
    int dev = 0, cooperative = 0;
    TUMBLER_CUDA_CHECK(cudaGetDevice(&dev));
    TUMBLER_CUDA_CHECK(cudaDeviceGetAttribute(&cooperative, cudaDevAttrCooperativeLaunch, dev));
    return cooperative != 0;
  }

  // The rest of the constructor: device memory, the persistent grid, the first state.
  void construct_on_device(const InitialPacking& packing) {
    const std::size_t n = packing.position.size();
    allocate(n);
    // The arrays were zeroed on the legacy stream, which the scene's stream does not wait for.
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(cudaStreamLegacy));
    // Only after that zeroing: uploaded on the scene's stream before it, the zeroing could
    // land last (the streams are not ordered), and every sort by cell would then see "not
    // due" and scatter the particles by a stale cell count (a review, session 37).
    open_gate_.upload({1, 0, 0}, stream_);  // "a rebuild is due", for the reorder's counting sort
    if (path_ == StepPath::Persistent) {
      // A cooperative launch must fit the card at once: at most the resident blocks.
      int dev = 0, sms = 0, per_sm = 0;
      TUMBLER_CUDA_CHECK(cudaGetDevice(&dev));
      if (!cooperative_launch()) throw std::runtime_error("CUDA backend: this device has no cooperative launch");
      TUMBLER_CUDA_CHECK(cudaDeviceGetAttribute(&sms, cudaDevAttrMultiProcessorCount, dev));
      TUMBLER_CUDA_CHECK(cudaOccupancyMaxActiveBlocksPerMultiprocessor(
          &per_sm, persistent_function(lanes_), kBlock, 0));
      persistent_blocks_ = std::max(1, std::min(step_blocks(), per_sm * sms));
    }
    set_state(packing.position, std::vector<Vec3>(n), std::vector<Vec3>(n), packing.radius);
  }

 public:
  ~CudaSimulation() override {
    for (cudaGraphExec_t g : graph_exec_) {
      if (g) cudaGraphExecDestroy(g);
    }
    if (stream_) cudaStreamDestroy(stream_);
  }

  std::int64_t particle_count() const override { return n_; }
  std::string backend_name() const override { return "cuda"; }
  std::string device_name() const override {
    int dev = 0;
    cudaDeviceProp p{};
    TUMBLER_CUDA_CHECK(cudaGetDevice(&dev));
    TUMBLER_CUDA_CHECK(cudaGetDeviceProperties(&p, dev));
    return std::string(p.name) + " (sm_" + std::to_string(p.major) + std::to_string(p.minor) + ")";
  }

  std::size_t device_memory_bytes() const override { return device_bytes_; }

  void set_state(const std::vector<Vec3>& position, const std::vector<Vec3>& velocity,
                 const std::vector<Vec3>& angular_velocity,
                 const std::vector<double>& radius) override {
    const std::size_t n = position.size();
    if (n != static_cast<std::size_t>(n_) || velocity.size() != n ||
        angular_velocity.size() != n || radius.size() != n) {
      throw std::invalid_argument("set_state: the CUDA backend keeps its particle count");
    }
    // The cell grid was sized from the scene's largest grain (allocate): a larger one
    // would reach past the neighbouring cells and miss neighbours silently. (The CPU
    // backend sizes its grid from the radii it is given.)
    for (const double r : radius) {  // each one, so that a NaN is refused wherever it is
      if (!(2.0 * r + scene_.neighbours.skin <= grid_.cell)) {
        throw std::invalid_argument("set_state: a radius of " + std::to_string(r) +
                                    " m does not fit the CUDA backend's cell grid (" + std::to_string(grid_.cell) +
                                    " m), which was made for the scene's grains");
      }
    }
    uncounted_builds_ = 0;
    std::vector<double> inv_mass(n), inv_inertia(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double m = sphere_mass(scene_.particles.density, radius[i]);
      inv_mass[i] = 1.0 / m;
      inv_inertia[i] = 1.0 / sphere_inertia(m, radius[i]);
    }
    // Monodisperse: the kernels read the one radius and inverse inertia from the view.
    const bool uniform =
        n > 0 && std::all_of(radius.begin(), radius.end(), [&](double r) { return r == radius[0]; });
    uniform_radius_ = uniform ? radius[0] : 0.0;
    uniform_inv_inertia_ = uniform ? inv_inertia[0] : 0.0;
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
    // The graphs hold the view by value: rebuilt at the next advance with the new one.
    for (cudaGraphExec_t& g : graph_exec_) {
      if (g) TUMBLER_CUDA_CHECK(cudaGraphExecDestroy(g));
      g = nullptr;
    }
    cur_ = 0;
    x_[0].upload(position, stream_);
    v_[0].upload(velocity, stream_);
    w_[0].upload(angular_velocity, stream_);
    radius_.upload(radius, stream_);
    std::vector<unsigned> ids(n);
    std::iota(ids.begin(), ids.end(), 0u);
    id_.upload(ids, stream_);  // uploaded before the first build, which sorts rows by id
    identity_order_ = true;
    rebuilds_seen_ = 0;
    next_reorder_at_ = 0;  // sorted by cell before the first step, as the CPU backend
    inv_mass_.upload(inv_mass, stream_);
    inv_inertia_.upload(inv_inertia, stream_);
    nbr_count_.zero(stream_);
    hist_.zero(stream_);
    wall_hist_.zero(stream_);
    touched_.zero(stream_);
    overlap_max_.zero(stream_);
    stability_max_.zero(stream_);
    pair_contacts_.zero(stream_);
    wall_contacts_.zero(stream_);
    contacts_[0].zero(stream_);
    contacts_[1].zero(stream_);
    const std::vector<int> flags = {1, 0, 0};  // a build is due before the first step
    TUMBLER_CUDA_CHECK(cudaMemcpyAsync(flags_.get(), flags.data(), 3 * sizeof(int),
                                       cudaMemcpyHostToDevice, stream_));
    count_initial_contacts();
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
    species_.assign(n, 0);
    reset_energy_budget();
  }

  // The engine's half of a checkpoint (engine::EngineState), in persistent id order
  // (by_id). Written for the device test
  // CudaBackend.ContinuingFromASavedStateIsTheUninterruptedRun.
  bool can_save_state() const override { return true; }
  EngineState state() const override {
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
    EngineState s;
    s.step = steps_;
    s.time = time_;
    s.drum_angle = theta_;
    s.omega = omega_;
    const std::vector<int> flags = flags_.download(stream_);
    check_rows(flags);  // a state of truncated rows is no state to continue from
    s.rebuilds = flags[2] + uncounted_builds_;
    const std::vector<unsigned> id = ids_if_sorted();
    s.position = by_id(x_[cur_].download(stream_), id);
    s.velocity = by_id(v_[cur_].download(stream_), id);
    s.angular_velocity = by_id(w_[cur_].download(stream_), id);
    s.radius = by_id(radius_.download(stream_), id);
    s.species = species_;
    s.contacts = by_id(contacts_[cur_].download(stream_), id);
    const std::vector<int> count = nbr_count_.download(stream_);
    const std::vector<unsigned> idx = nbr_idx_.download(stream_);
    const std::vector<Vec3> hist = hist_.download(stream_), wall_hist = wall_hist_.download(stream_);
    const std::size_t n = static_cast<std::size_t>(n_);
    const int nw = walls_.count();
    auto nonzero = [](const Vec3& h) { return h.x != 0.0 || h.y != 0.0 || h.z != 0.0; };
    for (std::size_t i = 0; i < n; ++i) {
      for (int k = 0; k < count[i]; ++k) {
        const Vec3& h = hist[k * n + i];
        if (nonzero(h)) s.pairs.push_back({id_of(id, i), id_of(id, idx[k * n + i]), h});
      }
      for (int w = 0; w < nw; ++w) {
        const Vec3& h = wall_hist[w * n + i];
        if (nonzero(h)) s.walls.push_back({id_of(id, i), w, h});
      }
    }
    return s;
  }

  void restore(const EngineState& s) override {
    const std::size_t n = static_cast<std::size_t>(n_);
    if (s.species.size() != n || (!s.contacts.empty() && s.contacts.size() != n)) {
      throw std::invalid_argument("restore: a state of another particle count");
    }
    // The clock first: set_state counts the contacts with the drum (plates) at theta_.
    time_ = s.time;
    theta_ = s.drum_angle;
    omega_ = s.omega;
    steps_ = s.step;
    // The new state with its neighbour list built (the build flag stays set, so the first
    // step builds again and carries the histories set below by partner index, as usual).
    set_state(s.position, s.velocity, s.angular_velocity, s.radius);
    // Rows that filled up on the restored state are said as such here, not as a history
    // whose partner is missing below (and the flags upload at the end would clear it).
    check_rows(flags_.download(stream_));
    species_ = s.species;
    if (!s.contacts.empty()) contacts_[cur_].upload(s.contacts, stream_);
    const std::vector<int> count = nbr_count_.download(stream_);
    const std::vector<unsigned> idx = nbr_idx_.download(stream_);
    const int nw = walls_.count();
    std::vector<Vec3> hist(n * static_cast<std::size_t>(k_max_)), wall_hist(n * static_cast<std::size_t>(nw));
    std::vector<unsigned long long> touched(n, 0ull);
    for (const EngineState::PairHistory& h : s.pairs) {
      if (h.i >= n) throw std::invalid_argument("restore: a pair history out of range");
      int slot = -1;
      for (int k = 0; k < count[h.i]; ++k) {
        if (idx[k * n + h.i] == h.j) slot = k;
      }
      if (slot < 0) {
        throw std::invalid_argument("restore: particle " + std::to_string(h.j) + " is not a neighbour of " +
                                    std::to_string(h.i) + ", whose contact history it carries");
      }
      hist[slot * n + h.i] = h.h;
      touched[h.i] |= 1ull << slot;
    }
    for (const EngineState::WallHistory& h : s.walls) {
      if (h.i >= n || h.wall < 0 || h.wall >= nw) throw std::invalid_argument("restore: a wall history out of range");
      wall_hist[static_cast<std::size_t>(h.wall) * n + h.i] = h.h;
      touched[h.i] |= 1ull << (kWallBit + h.wall);
    }
    hist_.upload(hist, stream_);
    wall_hist_.upload(wall_hist, stream_);
    touched_.upload(touched, stream_);
    // The first step's build only re-carries the restored histories (the CPU's restore()
    // builds without counting): it is counted in advance as one fewer, so the count goes on
    // from the saved one. It need not end as the uninterrupted run's: that build moves the
    // displacement reference to the restored positions, so later rebuilds fall on other
    // steps (on the device, 2026-12-15: 15 against 16 over 2,050 steps, positions equal).
    const std::vector<int> flags = {1, 0, static_cast<int>(s.rebuilds) - 1};
    TUMBLER_CUDA_CHECK(cudaMemcpyAsync(flags_.get(), flags.data(), 3 * sizeof(int), cudaMemcpyHostToDevice,
                                       stream_));
    rebuilds_seen_ = flags[2];
    next_reorder_at_ = rebuilds_seen_;  // sorted by cell before the first step, as after set_state
    // Until that first build has run, the device's count is one short of the saved one:
    // state() and diagnostics() add it back, so a state saved before any step carries
    // the count it was restored with (a review, session 37: each resume -> save -> resume
    // lost one).
    uncounted_builds_ = 1;
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
  }

  Snapshot snapshot(bool with_velocities) const override {
    // Snapshots are taken between the instability checks (study/scene_run.cpp), so the
    // rows are checked here too: a snapshot of forces from truncated rows is not written.
    check_rows(flags_.download(stream_));
    Snapshot s;
    s.step = steps_;
    s.time = time_;
    s.drum_angle = theta_;
    // In persistent id order, as species_ (set by the index of such a snapshot) is.
    const std::vector<unsigned> id = ids_if_sorted();
    s.position = by_id(x_[cur_].download(stream_), id);
    s.radius = by_id(radius_.download(stream_), id);
    s.species = species_;
    s.id.resize(n_);
    std::iota(s.id.begin(), s.id.end(), 0u);
    if (with_velocities) {
      s.velocity = by_id(v_[cur_].download(stream_), id);
      s.angular_velocity = by_id(w_[cur_].download(stream_), id);
    }
    return s;
  }

  Diagnostics diagnostics() override {
    const int blocks = blocks_for(n_);
    diagnostics_kernel<<<blocks, kBlock, 0, stream_>>>(view(), cur_, scene_.drum.radius,
                                                       scene_.drum.length, partials_.get());
    TUMBLER_CUDA_LAUNCHED("diagnostics_kernel");
    const std::vector<Partial> parts = partials_.download(stream_);
    const std::vector<int> flags = flags_.download(stream_);
    check_rows(flags);
    Diagnostics d;
    d.stability_number = 0.0;
    d.step = steps_;
    d.time = time_;
    long long pairs = 0, walls = 0;
    for (int b = 0; b < blocks; ++b) {
      const Partial& p = parts[b];
      d.kinetic_energy += p.kinetic;
      d.max_speed = std::max(d.max_speed, p.max_speed2);
      d.max_overlap_ratio = (std::isnan(p.max_overlap) || std::isnan(d.max_overlap_ratio))
                                ? NAN
                                : std::max(d.max_overlap_ratio, p.max_overlap);
      d.stability_number = std::max(d.stability_number, p.max_stability);
      pairs += p.pairs;
      walls += p.walls;
      d.escaped += p.escaped;
      d.max_neighbours = std::max(d.max_neighbours, p.max_neighbours);
    }
    d.max_speed = std::sqrt(d.max_speed);
    d.contacts = pairs / 2 + walls;
    d.rebuilds = flags[2] + uncounted_builds_;
    d.reorders = reorders_;
    rebuilds_seen_ = flags[2];  // when the next sort by cell is due (reorder_if_due)
    return d;
  }

  // A neighbour row that filled up (flags[1]) dropped candidates, possibly touching ones:
  // the forces since are wrong, so the run stops wherever the host looks next.
  void check_rows(const std::vector<int>& flags) const {
    if (flags[1] != 0) {
      throw std::runtime_error("CUDA backend: a particle has more than " +
                               std::to_string(k_max_) +
                               " neighbours within R_i + R_j + skin (neighbour row full); "
                               "a smaller neighbours.skin helps");
    }
  }

  std::vector<PhaseTime> phase_times(long long steps) override {
    using Clock = std::chrono::steady_clock;
    const int chunks = static_cast<int>(std::max<long long>(1, steps / kGraphSteps));
    const int total = chunks * kGraphSteps;
    std::vector<PhaseTime> out;
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));

    // 1. The configured path as advance() drives it (without the checks): device time
    //    from the first to the last step, and wall time with the host's enqueueing.
    const int built0 = rebuilds_done();
    const long long sorts_at_start = reorders_;
    Events span(2);
    const auto t0 = Clock::now();
    span.record(0, stream_);
    step_n(total);
    span.record(1, stream_);
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
    const double wall = std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
    const int built1 = rebuilds_done();
    const std::string path = to_string(path_);
    out.push_back({path + " path: device time", span.microseconds(0, 1) / total, "us/step"});
    out.push_back({path + " path: wall time (host enqueueing included)", wall / total, "us/step"});
    out.push_back({"neighbour rebuilds", 1000.0 * (built1 - built0) / total, "per 1000 steps"});

    // 2. Plain launches with an event before the rebuild kernels, between them and the
    //    step kernel, and after it: the step kernel's own time, and the rebuild kernels'
    //    when not due (eight launches that return at once) and when due.
    const int plain = kGraphSteps * std::min(chunks, 5);
    Events marks(3 * static_cast<std::size_t>(plain));
    for (int c = 0; c < plain / kGraphSteps; ++c) {
      fill_plate_table(kGraphSteps);
      enqueue_steps(kGraphSteps, &marks, c * kGraphSteps);
    }
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
    const int due = rebuilds_done() - built1;
    std::vector<double> kernel(plain), check(plain);
    for (int k = 0; k < plain; ++k) {
      check[k] = marks.microseconds(3 * k, 3 * k + 1);
      kernel[k] = marks.microseconds(3 * k + 1, 3 * k + 2);
    }
    std::sort(check.begin(), check.end());  // the `due` longest are the rebuilds
    out.push_back({"step kernel (plain launch), median", median(kernel), "us"});
    out.push_back({"rebuild kernels when not due (8 launches returning at once), median",
                   median(std::vector<double>(check.begin(), check.end() - due)), "us"});
    if (due > 0) {
      out.push_back({"rebuild kernels when due (" + std::to_string(due) + " seen), mean",
                     std::accumulate(check.end() - due, check.end(), 0.0) / due, "us"});
    }

    // 3. Forced rebuilds (extra ones: harmless to the physics, see the declaration).
    constexpr int kForced = 5;
    Events forced(2 * kForced);
    const DeviceView d = view();
    const int due_flag = 1;
    for (int r = 0; r < kForced; ++r) {
      TUMBLER_CUDA_CHECK(cudaMemcpyAsync(flags_.get(), &due_flag, sizeof(int), cudaMemcpyHostToDevice,
                                         stream_));
      forced.record(2 * r, stream_);
      enqueue_rebuild(d);
      forced.record(2 * r + 1, stream_);
    }
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
    std::vector<double> rebuild(kForced);
    for (int r = 0; r < kForced; ++r) rebuild[r] = forced.microseconds(2 * r, 2 * r + 1);
    out.push_back({"neighbour rebuild (forced, 8 kernels), median", median(rebuild), "us"});

    // 3b. Sorts by cell (reorder_kernels.cuh), forced likewise (they change no result);
    // only where this scene sorts (neighbours.reorder_every > 0).
    if (scene_.neighbours.reorder_every > 0) {
      const long long sorts_before = reorders_;
      Events sort_marks(2 * kForced);
      for (int r = 0; r < kForced; ++r) {
        sort_marks.record(2 * r, stream_);
        reorder();
        sort_marks.record(2 * r + 1, stream_);
      }
      TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
      std::vector<double> sort_us(kForced);
      for (int r = 0; r < kForced; ++r) sort_us[r] = sort_marks.microseconds(2 * r, 2 * r + 1);
      out.push_back({"sort by cell (forced: counting sort, places, " +
                         std::to_string(permute_passes(reorder_columns(), scratch_arrays().data(), 1).size()) +
                         " passes of moves), median",
                     median(sort_us), "us"});
      out.push_back({"sorts by cell in the timed steps", static_cast<double>(sorts_before - sorts_at_start), ""});
    }

    // 4. The instability check's device work and read-back, as the host waits for it.
    std::vector<double> diag(kForced);
    for (double& t : diag) {
      const auto a = Clock::now();
      diagnostics();
      t = std::chrono::duration<double, std::micro>(Clock::now() - a).count();
    }
    out.push_back({"diagnostics kernel + read-back (host wall), median", median(diag), "us"});

    // 5. The step kernel's phase 1 alone (touching tests and queue; step_kernels.cuh,
    //    TouchOnly) on the state as it is, against the whole kernel of section 2: what
    //    finding the contacts costs and what evaluating and integrating them adds. The
    //    default kernel only (double forces, default budget, not pooled). Last, because it
    //    rewrites the contact counts (with the values the next step would write).
    if (!float_forces_ && !pooled_ && blocks_per_sm_ == kStepBlocksPerSm) {
      void* touch = touch_phase_function(lanes_);
      constexpr int kTouchRuns = 50;
      Events touch_marks(2 * kTouchRuns);
      DeviceView dv = view();
      int row = 0;
      void* args[] = {&dv, &cur_, &row};
      for (int k = 0; k < kTouchRuns; ++k) {
        touch_marks.record(2 * k, stream_);
        TUMBLER_CUDA_CHECK(cudaLaunchKernel(touch, dim3(step_blocks()), dim3(kBlock), args, 0, stream_));
        touch_marks.record(2 * k + 1, stream_);
      }
      TUMBLER_CUDA_LAUNCHED("the touch-phase kernels");
      TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
      std::vector<double> touch_us(kTouchRuns);
      for (int k = 0; k < kTouchRuns; ++k) touch_us[k] = touch_marks.microseconds(2 * k, 2 * k + 1);
      out.push_back({"step kernel's phase 1 alone (touching tests, queue; plain launch), median",
                     median(touch_us), "us"});
    }
    return out;
  }

 protected:
  void set_species(const std::vector<std::uint8_t>& species) override { species_ = species; }
  void reset_overlap_record() override {
    overlap_max_.zero(stream_);
    stability_max_.zero(stream_);
  }

  void step_n(long long n) override {
    if (n > 0) uncounted_builds_ = 0;  // the first step's build after restore() counts now
    while (n > 0) {
      const int chunk = static_cast<int>(std::min<long long>(n, kGraphSteps));
      reorder_if_due();
      fill_plate_table(chunk);
      if (path_ == StepPath::Persistent) {
        run_persistent(chunk);
      } else if (path_ == StepPath::Graph && chunk == kGraphSteps) {
        run_graph();
      } else {
        enqueue_steps(chunk);
      }
      n -= chunk;
    }
  }

 private:
  void allocate(std::size_t n) {
    // Neighbour row capacity (kMonoNeighbours, device_view.cuh). A full row is reported,
    // never silently truncated (flags[1]).
    k_max_ = scene_.particles.diameter_spread > 0.0 ? kMaxNeighbours : kMonoNeighbours;
    const int walls = walls_.count();
    // The kernels index the slot-major arrays as slot * n + i in int. A scene file cannot
    // ask for that many particles (kMaxParticleCount, static_assert above); a scene made in
    // code can, and is refused here rather than indexed past the arrays.
    if (static_cast<double>(n) * std::max(k_max_, walls) > std::numeric_limits<int>::max()) {
      throw std::invalid_argument("CUDA backend: " + std::to_string(n) + " particles with " +
                                  std::to_string(std::max(k_max_, walls)) +
                                  " neighbour slots each exceed the device's 32-bit indices (at most " +
                                  std::to_string(kMaxParticleCount) + " particles, engine/scene.hpp)");
    }
    n_ = static_cast<int>(n);
    for (int b = 0; b < 2; ++b) {
      x_[b] = DeviceArray<Vec3>(n);
      v_[b] = DeviceArray<Vec3>(n);
      w_[b] = DeviceArray<Vec3>(n);
    }
    x_build_ = DeviceArray<Vec3>(n);
    id_ = DeviceArray<unsigned>(n);
    open_gate_ = DeviceArray<int>(3);  // set to "a rebuild is due" in construct_on_device
    radius_ = DeviceArray<double>(n);
    inv_mass_ = DeviceArray<double>(n);
    inv_inertia_ = DeviceArray<double>(n);
    nbr_count_ = DeviceArray<int>(n);
    nbr_idx_ = DeviceArray<unsigned>(n * k_max_);
    hist_ = DeviceArray<Vec3>(n * k_max_);
    wall_hist_ = DeviceArray<Vec3>(n * walls);
    touched_ = DeviceArray<unsigned long long>(n);
    overlap_max_ = DeviceArray<double>(n);
    stability_max_ = DeviceArray<double>(n);
    pair_contacts_ = DeviceArray<int>(n);
    wall_contacts_ = DeviceArray<int>(n);
    contacts_[0] = DeviceArray<int>(n);
    contacts_[1] = DeviceArray<int>(n);
    flags_ = DeviceArray<int>(kFlagWords);
    partials_ = DeviceArray<Partial>(blocks_for(n_));
    plate_table_ = DeviceArray<double2>(static_cast<std::size_t>(kGraphSteps) *
                                        std::max(1, walls_.plate_count));
    // The grid covers the drum's box plus one cell; cells are at least d_max + skin and
    // are enlarged so there are at most about 4 per particle (a sparse validation scene).
    const double d_max = scene_.particles.diameter * (1.0 + scene_.particles.diameter_spread);
    double cell = d_max + scene_.neighbours.skin;
    const double lo[3] = {-scene_.drum.radius - cell, -scene_.drum.radius - cell, -cell};
    const double ext[3] = {2 * scene_.drum.radius + 2 * cell, 2 * scene_.drum.radius + 2 * cell,
                           scene_.drum.length + 2 * cell};
    const double max_cells = std::max(4.0 * n_, 64.0);
    for (;;) {
      double total = 1.0;
      for (int a = 0; a < 3; ++a) total *= std::floor(ext[a] / cell) + 1.0;
      if (total <= max_cells) break;
      cell *= 1.25;
    }
    for (int a = 0; a < 3; ++a) {
      grid_.origin[a] = lo[a];
      grid_.dims[a] = static_cast<int>(std::floor(ext[a] / cell)) + 1;
    }
    grid_.cell = cell;
    set_cell_order(grid_, cell_order_);
    cell_start_ = DeviceArray<int>(cell_entries(grid_));
    particle_cell_ = DeviceArray<int>(n);
    particle_rank_ = DeviceArray<int>(n);
    sorted_ = DeviceArray<unsigned>(n);
    scan_sums_ = DeviceArray<int>(scan_chunks(grid_));
    rebuild_kernels_ = make_rebuild_kernels();
    if (rebuild_kernels_[kCellSortKernels - 1].func != reinterpret_cast<void*>(&scatter_particles)) {
      throw std::logic_error("CUDA backend: the counting sort is not the rebuild's first kCellSortKernels kernels");
    }
    device_bytes_ = 0;
    for (int b = 0; b < 2; ++b) device_bytes_ += x_[b].bytes() + v_[b].bytes() + w_[b].bytes();
    device_bytes_ += x_build_.bytes() + id_.bytes() + open_gate_.bytes() + radius_.bytes() + inv_mass_.bytes() + inv_inertia_.bytes() +
                     nbr_count_.bytes() + nbr_idx_.bytes() + hist_.bytes() + wall_hist_.bytes() + touched_.bytes() +
                     overlap_max_.bytes() + stability_max_.bytes() + pair_contacts_.bytes() + wall_contacts_.bytes() +
                     contacts_[0].bytes() + contacts_[1].bytes() + cell_start_.bytes() +
                     particle_cell_.bytes() + particle_rank_.bytes() + sorted_.bytes() +
                     scan_sums_.bytes() + flags_.bytes() + partials_.bytes() +
                     plate_table_.bytes();
  }

  DeviceView view() const {
    DeviceView d{};
    d.n = n_;
    d.k_max = k_max_;
    d.plates = walls_.plate_count;
    d.radius = radius_.get();
    d.inv_mass = inv_mass_.get();
    d.inv_inertia = inv_inertia_.get();
    d.uniform_radius = uniform_radius_;
    d.uniform_inv_inertia = uniform_inv_inertia_;
    for (int b = 0; b < 2; ++b) {
      d.x[b] = x_[b].get();
      d.v[b] = v_[b].get();
      d.w[b] = w_[b].get();
    }
    d.x_build = x_build_.get();
    d.id = id_.get();
    d.nbr_count = nbr_count_.get();
    d.nbr_idx = nbr_idx_.get();
    d.hist = hist_.get();
    d.wall_hist = wall_hist_.get();
    d.touched = touched_.get();
    d.overlap_max = overlap_max_.get();
    d.stability_max = stability_max_.get();
    d.pair_contacts = pair_contacts_.get();
    d.wall_contacts = wall_contacts_.get();
    d.contacts[0] = contacts_[0].get();
    d.contacts[1] = contacts_[1].get();
    d.cell_start = cell_start_.get();
    d.particle_cell = particle_cell_.get();
    d.particle_rank = particle_rank_.get();
    d.sorted = sorted_.get();
    d.scan_sums = scan_sums_.get();
    d.flags = flags_.get();
    d.plate_dir = plate_table_.get();
    d.pp = contact_params(scene_.particle_particle);
    d.pw = wall_contact_params(scene_.particle_particle, scene_.particle_wall);
    d.lag_pp = stability_term(1.0, d.pp.damping, scene_.time.dt);  // as the CPU backend
    d.lag_pw = stability_term(1.0, d.pw.damping, scene_.time.dt);
    d.walls = walls_;
    d.gravity = Vec3{scene_.gravity[0], scene_.gravity[1], scene_.gravity[2]};
    d.dt = scene_.time.dt;
    d.skin = scene_.neighbours.skin;
    d.rebuild_threshold2 = 0.25 * d.skin * d.skin;  // as the CPU backend computes it
    d.grid = grid_;
    return d;
  }

  // The drum angle advances on the host exactly as in the CPU backend (theta += omega dt
  // per step), and the plates' directions are evaluated with the host's cos/sin.
  void fill_plate_table(int steps) {
    const int p = walls_.plate_count;
    table_.resize(static_cast<std::size_t>(steps) * std::max(1, p));
    for (int s = 0; s < steps; ++s) {
      turn_walls(walls_, theta_);
      for (int k = 0; k < p; ++k) table_[s * p + k] = double2{walls_.cos_a[k], walls_.sin_a[k]};
      theta_ += omega_ * scene_.time.dt;
      time_ += scene_.time.dt;
      ++steps_;
    }
    // From pageable memory the copy is staged before the call returns, so table_ may be
    // refilled at once; on the stream it lands before the steps that read it.
    TUMBLER_CUDA_CHECK(cudaMemcpyAsync(plate_table_.get(), table_.data(),
                                       table_.size() * sizeof(double2), cudaMemcpyHostToDevice,
                                       stream_));
  }

  // Builds the neighbour list of the new state (leaving the build flag set, so the first
  // step builds it again exactly as the CPU backend does) and counts its contacts.
  void count_initial_contacts() {
    turn_walls(walls_, theta_);
    table_.assign(std::max(1, walls_.plate_count), double2{1.0, 0.0});
    for (int k = 0; k < walls_.plate_count; ++k) table_[k] = double2{walls_.cos_a[k], walls_.sin_a[k]};
    TUMBLER_CUDA_CHECK(cudaMemcpyAsync(plate_table_.get(), table_.data(),
                                       table_.size() * sizeof(double2), cudaMemcpyHostToDevice,
                                       stream_));
    const DeviceView d = view();
    enqueue_rebuild(d, false);
    if (float_forces_) {
      count_contacts_kernel<float><<<blocks_for(n_), kBlock, 0, stream_>>>(d, cur_);
    } else {
      count_contacts_kernel<double><<<blocks_for(n_), kBlock, 0, stream_>>>(d, cur_);
    }
    TUMBLER_CUDA_LAUNCHED("count_initial_contacts");
  }

  int cell_blocks() const { return std::min(1024, blocks_for(cell_entries(grid_))); }

  // The kernels of one neighbour rebuild, in order (neighbour_kernels.cuh), the last one
  // (finish_rebuild) clearing the rebuild flag; set once the grid is known (allocate), so
  // the plain path's every-step launches do not rebuild the list.
  struct RebuildKernel {
    void* func;
    int blocks, threads;
    bool takes_cur;  // (DeviceView, int cur) rather than (DeviceView)
  };
  std::vector<RebuildKernel> make_rebuild_kernels() const {
    const int chunks = scan_chunks(grid_);
    return {
        {reinterpret_cast<void*>(&clear_cells), cell_blocks(), kBlock, false},
        {reinterpret_cast<void*>(&count_particles), blocks_for(n_), kBlock, true},
        {reinterpret_cast<void*>(&sum_chunks), chunks, kBlock, false},
        {reinterpret_cast<void*>(&scan_sums_kernel), 1, kBlock, false},
        {reinterpret_cast<void*>(&scan_chunks_kernel), chunks, kBlock, false},
        {reinterpret_cast<void*>(&scatter_particles), blocks_for(n_), kBlock, false},
        {reinterpret_cast<void*>(&build_neighbours), blocks_for(n_), kBlock, true},
        {reinterpret_cast<void*>(&finish_rebuild), 1, 32, false},
    };
  }
  int step_blocks() const {
    return std::max(1, static_cast<int>((static_cast<long long>(n_) * lanes_ + kBlock - 1) / kBlock));
  }

  // The rebuild kernels (each returns at once unless flags[0] says a rebuild is due).
  void enqueue_rebuild(const DeviceView& view, bool finish = true) {
    enqueue_rebuild_kernels(view, rebuild_kernels_.size() - (finish ? 0 : 1));
  }
  // The first `kernels` of them (kCellSortKernels: the counting sort by cell alone).
  static constexpr std::size_t kCellSortKernels = 6;
  void enqueue_rebuild_kernels(const DeviceView& view, std::size_t kernels) {
    DeviceView d = view;
    int cur = cur_;
    void* args[] = {&d, &cur};
    for (std::size_t i = 0; i < kernels; ++i) {
      const RebuildKernel& k = rebuild_kernels_[i];
      TUMBLER_CUDA_CHECK(cudaLaunchKernel(k.func, dim3(k.blocks), dim3(k.threads), args, 0, stream_));
    }
  }

  // Plain launches of `steps` steps; with marks, events 3 (first + s) + 0/1/2 are recorded
  // before the rebuild kernels, before the step kernel and after it (phase_times).
  void enqueue_steps(int steps, Events* marks = nullptr, int first = 0) {
    DeviceView d = view();
    RebuildSignal none{};
    void* func = step_function(lanes_, blocks_per_sm_, float_forces_, pooled_);
    for (int s = 0; s < steps; ++s) {
      const std::size_t m = 3 * static_cast<std::size_t>(first + s);
      if (marks) marks->record(m, stream_);
      enqueue_rebuild(d);
      if (marks) marks->record(m + 1, stream_);
      int row = s;
      void* args[] = {&d, &cur_, &row, &omega_, &none};
      TUMBLER_CUDA_CHECK(cudaLaunchKernel(func, dim3(step_blocks()), dim3(kBlock), args, 0, stream_));
      if (marks) marks->record(m + 2, stream_);
      cur_ = 1 - cur_;
    }
    TUMBLER_CUDA_LAUNCHED("the step kernels");
  }

  int rebuilds_done() const { return flags_.download(stream_)[2] + uncounted_builds_; }

  // Sorts the particles by cell (reorder_kernels.cuh) when neighbours.reorder_every
  // rebuilds have been seen since the last sort, and before the first step of a state.
  void reorder_if_due() {
    const int every = scene_.neighbours.reorder_every;
    if (every <= 0 || rebuilds_seen_ < next_reorder_at_) return;
    reorder();
    next_reorder_at_ = rebuilds_seen_ + every;
  }

  // Every per-particle array the next step reads, in the order of passes below (the
  // scratch, x / v / w [1 - cur], is what the next step writes).
  std::vector<PermuteColumn> reorder_columns() const {
    const std::size_t n = static_cast<std::size_t>(n_);
    std::vector<PermuteColumn> c;
    auto add = [&c](void* p, int bytes, bool translate = false) {
      c.push_back(PermuteColumn{p, nullptr, bytes, translate ? 1 : 0});
    };
    add(x_[cur_].get(), sizeof(Vec3));
    add(v_[cur_].get(), sizeof(Vec3));
    add(w_[cur_].get(), sizeof(Vec3));
    add(x_build_.get(), sizeof(Vec3));
    for (int k = 0; k < k_max_; ++k) {
      add(hist_.get() + k * n, sizeof(Vec3));
      add(nbr_idx_.get() + k * n, sizeof(unsigned), true);
    }
    for (int w = 0; w < walls_.count(); ++w) add(wall_hist_.get() + w * n, sizeof(Vec3));
    for (double* p : {radius_.get(), inv_mass_.get(), inv_inertia_.get(), overlap_max_.get(), stability_max_.get()}) {
      add(p, sizeof(double));
    }
    add(touched_.get(), sizeof(unsigned long long));
    add(id_.get(), sizeof(unsigned));
    for (int* p : {nbr_count_.get(), contacts_[cur_].get(), pair_contacts_.get(), wall_contacts_.get()}) {
      add(p, sizeof(int));
    }
    return c;
  }

  void reorder() {
    static_assert(sizeof(Vec3) == kScratchBytes, "a scratch array is one state buffer");
    const DeviceView d = view();
    DeviceView gated = d;
    gated.flags = open_gate_.get();
    enqueue_rebuild_kernels(gated, kCellSortKernels);
    place_by_cell<<<blocks_for(n_), kBlock, 0, stream_>>>(d);
    for (const PermutePass& pass :
         permute_passes(reorder_columns(), scratch_arrays().data(), static_cast<std::size_t>(n_))) {
      permute_to_scratch<<<blocks_for(n_), kBlock, 0, stream_>>>(pass, d.particle_rank, n_);
      copy_from_scratch<<<blocks_for(n_), kBlock, 0, stream_>>>(pass, n_);
    }
    TUMBLER_CUDA_LAUNCHED("the reorder kernels");
    identity_order_ = false;
    ++reorders_;
  }

  // What the next step writes (x, v, w [1 - cur]): the sort's scratch.
  std::array<void*, kScratchArrays> scratch_arrays() const {
    return {x_[1 - cur_].get(), v_[1 - cur_].get(), w_[1 - cur_].get()};
  }

  // The persistent id of each index once sorted; empty while the arrays are in id order.
  std::vector<unsigned> ids_if_sorted() const {
    return identity_order_ ? std::vector<unsigned>{} : id_.download(stream_);
  }
  static std::uint32_t id_of(const std::vector<unsigned>& id, std::size_t i) {
    return id.empty() ? static_cast<std::uint32_t>(i) : id[i];
  }

  // a[i] of the particle at index i, put at its persistent id (no ids: a is in id order).
  template <class T>
  static std::vector<T> by_id(const std::vector<T>& a, const std::vector<unsigned>& id) {
    if (id.empty()) return a;
    std::vector<T> out(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) out[id[i]] = a[i];
    return out;
  }

  static double median(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  }

  void run_persistent(int steps) {
    DeviceView d = view();
    int cur = cur_;
    double omega = omega_;
    void* args[] = {&d, &cur, &steps, &omega};
    TUMBLER_CUDA_CHECK(cudaLaunchCooperativeKernel(persistent_function(lanes_), dim3(persistent_blocks_),
                                                   dim3(kBlock), args, 0, stream_));
    if (steps % 2 != 0) cur_ = 1 - cur_;
  }

  // Adds a kernel node after `after` (none when null) and returns it.
  static cudaGraphNode_t add_kernel(cudaGraph_t graph, cudaGraphNode_t after, void* func, int blocks,
                                    int threads, void** args) {
    cudaKernelNodeParams p{};
    p.func = func;
    p.gridDim = dim3(blocks);
    p.blockDim = dim3(threads);
    p.sharedMemBytes = 0;
    p.kernelParams = args;
    cudaGraphNode_t node;
    TUMBLER_CUDA_CHECK(cudaGraphAddKernelNode(&node, graph, after ? &after : nullptr, after ? 1 : 0, &p));
    return node;
  }

  // kGraphSteps steps as one graph, starting from buffer cur_: a node that loads the
  // pending rebuild flag into the first condition, then per step a conditional node with
  // the rebuild kernels and the step kernel, which opens the next step's condition
  // when it flags a rebuild. Every condition resets to 0 at launch.
  cudaGraphExec_t build_graph() {
    cudaGraph_t graph;
    TUMBLER_CUDA_CHECK(cudaGraphCreate(&graph, 0));
    // Destroyed on every way out (a failed node or instantiation throws).
    struct GraphOwner {
      cudaGraph_t g;
      ~GraphOwner() { cudaGraphDestroy(g); }
    } owner{graph};
    std::vector<cudaGraphConditionalHandle> handle(kGraphSteps);
    for (auto& h : handle) {
      TUMBLER_CUDA_CHECK(cudaGraphConditionalHandleCreate(&h, graph, 0, cudaGraphCondAssignDefault));
    }
    DeviceView d = view();
    cudaGraphNode_t prev = nullptr;
    {
      void* args[] = {&d, &handle[0]};
      prev = add_kernel(graph, prev, reinterpret_cast<void*>(&load_rebuild_condition), 1, 32, args);
    }
    int cur = cur_;
    double omega = omega_;
    void* step = step_function(lanes_, blocks_per_sm_, float_forces_, pooled_);
    for (int s = 0; s < kGraphSteps; ++s) {
      cudaGraphNodeParams cp{};
      cp.type = cudaGraphNodeTypeConditional;
      cp.conditional.handle = handle[s];
      cp.conditional.type = cudaGraphCondTypeIf;
      cp.conditional.size = 1;
      cudaGraphNode_t cond;
      TUMBLER_CUDA_CHECK(cudaGraphAddNode(&cond, graph, &prev, nullptr, 1, &cp));
      cudaGraph_t body = cp.conditional.phGraph_out[0];
      void* view_args[] = {&d};
      void* view_cur_args[] = {&d, &cur};
      cudaGraphNode_t b = nullptr;
      for (const RebuildKernel& k : rebuild_kernels_) {
        b = add_kernel(body, b, k.func, k.blocks, k.threads, k.takes_cur ? view_cur_args : view_args);
      }
      RebuildSignal sig{};
      if (s + 1 < kGraphSteps) sig = RebuildSignal{handle[s + 1], 1};
      int row = s;
      void* step_args[] = {&d, &cur, &row, &omega, &sig};
      prev = add_kernel(graph, cond, step, step_blocks(), kBlock, step_args);
      cur = 1 - cur;
    }
    cudaGraphExec_t exec = nullptr;
    TUMBLER_CUDA_CHECK(cudaGraphInstantiate(&exec, graph, 0));
    return exec;
  }

  // One graph per starting buffer (an odd plain chunk flips it), rebuilt when omega changes.
  void run_graph() {
    cudaGraphExec_t& exec = graph_exec_[cur_];
    if (!exec || graph_omega_[cur_] != omega_) {
      if (exec) TUMBLER_CUDA_CHECK(cudaGraphExecDestroy(exec));
      exec = nullptr;
      exec = build_graph();
      graph_omega_[cur_] = omega_;
    }
    TUMBLER_CUDA_CHECK(cudaGraphLaunch(exec, stream_));
    // kGraphSteps is even: the state is back in buffer cur_.
  }

  cudaStream_t stream_ = nullptr;
  cudaGraphExec_t graph_exec_[2] = {nullptr, nullptr};
  StepPath path_ = StepPath::Graph;
  int persistent_blocks_ = 1;
  double graph_omega_[2] = {0.0, 0.0};
  int n_ = 0, k_max_ = 0, cur_ = 0, lanes_ = 1, blocks_per_sm_ = kStepBlocksPerSm;
  bool pooled_ = false;
  CellOrder cell_order_ = CellOrder::Xyz;
  double uniform_radius_ = 0.0, uniform_inv_inertia_ = 0.0;  // see DeviceView
  bool float_forces_ = false;  // numerics.force_precision "float" (step_kernels.cuh)
  std::vector<RebuildKernel> rebuild_kernels_;
  WallSet walls_;
  GridSpec grid_{};
  std::vector<double2> table_;
  std::vector<std::uint8_t> species_;  // by persistent id
  std::size_t device_bytes_ = 0;
  // The sort by cell (reorder_if_due): whether the arrays are still in id order, the
  // rebuild count the host last read, the count at which the next sort is due, and the
  // sorts done (reported by phase_times).
  bool identity_order_ = true;
  long long rebuilds_seen_ = 0, next_reorder_at_ = 0, reorders_ = 0;
  // 1 from restore() to the first step: the build counted in advance as one fewer there.
  int uncounted_builds_ = 0;
  DeviceArray<Vec3> x_[2], v_[2], w_[2], x_build_, hist_, wall_hist_;
  DeviceArray<double> radius_, inv_mass_, inv_inertia_, overlap_max_, stability_max_;
  DeviceArray<int> nbr_count_, pair_contacts_, wall_contacts_, flags_, open_gate_;
  DeviceArray<int> cell_start_, particle_cell_, particle_rank_, scan_sums_;
  DeviceArray<int> contacts_[2];
  DeviceArray<unsigned> nbr_idx_, sorted_, id_;
  DeviceArray<unsigned long long> touched_;
  DeviceArray<Partial> partials_;
  DeviceArray<double2> plate_table_;
};

}  // namespace

std::unique_ptr<Simulation> make_cuda_simulation(const Scene& scene, const CudaExecution& execution) {
  return std::make_unique<CudaSimulation>(scene, execution);
}

}  // namespace engine::cuda
