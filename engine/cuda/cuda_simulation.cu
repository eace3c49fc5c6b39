// The CUDA backend. The whole state lives on the device in double precision; snapshots and
// a few reduced diagnostics are the only traffic.
//
// One step, on the Simulation's own stream, is five kernels:
//   clear_cells, bin_particles, build_neighbours, finish_rebuild   (return at once unless
//                                                                   a rebuild is due)
//   step   gather: thread i sums the force on particle i from its neighbour list and the
//          walls with the shared physics headers, integrates it, reads buffer cur and
//          writes buffer 1 - cur (ping-pong: no atomics on the state, deterministic), and
//          flags a rebuild when i moved more than skin/2 since the last build.
// Many steps are captured into one CUDA graph and replayed, which removes most of the
// launch cost; the plain launches remain for short chunks.
//
// Bit-for-bit agreement with the CPU reference: the kernels call the same inline physics
// in the same order (neighbours sorted by partner id, then the walls), device code is built
// with --fmad=false, the plates' directions come from a table the host fills with the same
// cos/sin calls and the same accumulated drum angle as the CPU backend, and a rebuild
// happens at exactly the steps where the CPU backend rebuilds. The device never reorders
// particles, so a particle's array index is its persistent id.
#include <cuda_runtime.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include "engine/cuda/cuda_check.hpp"
#include "engine/cuda/device_array.hpp"
#include "engine/cuda/cuda_simulation.hpp"
#include "engine/packing.hpp"
#include "engine/physics/contact_kinematics.hpp"
#include "engine/physics/contact_law.hpp"
#include "engine/physics/leapfrog.hpp"
#include "engine/physics/walls.hpp"
#include "engine/physics_setup.hpp"

namespace engine::cuda {

namespace {

constexpr int kBlock = 128;
constexpr int kMaxNeighbours = 48;  // compile-time bound of the per-thread rebuild arrays
constexpr int kGraphSteps = 100;    // steps per captured graph (even: ping-pong returns)

// Uniform grid of cubic cells with a fixed capacity each, over the drum's box.
struct GridSpec {
  double origin[3];
  double cell;
  int dims[3];
  int capacity;
  __host__ __device__ int cells() const { return dims[0] * dims[1] * dims[2]; }
};

// Everything a kernel needs, by value.
struct DeviceView {
  int n, k_max, plates;
  const double *radius, *inv_mass, *inv_inertia;
  Vec3 *x[2], *v[2], *w[2];
  Vec3* x_build;
  int* nbr_count;
  unsigned* nbr_idx;  // [slot * n + i], sorted by partner index (= id)
  Vec3* hist;         // [slot * n + i]
  Vec3* wall_hist;    // [wall * n + i]
  double* overlap_max;  // running max of overlap / d per particle since the last check
  int* pair_contacts;   // touching pairs of i at the last step
  int* wall_contacts;
  int* contacts[2];     // touching contacts of i, ping-pong with the state: the step reads
                        // the previous step's counts (rolling-friction cap) from [cur]
  int* cell_count;
  unsigned* cell_items;
  int* flags;  // [0] rebuild due, [1] overflow (cell or neighbour list), [2] rebuilds done
  const double2* plate_dir;  // [step of the chunk][plate]: (cos, sin) of phi_k + theta
  ContactParams pp, pw;
  WallSet walls;
  Vec3 gravity;
  double dt, skin, rebuild_threshold2;
  GridSpec grid;
};

__device__ int cell_coord(const GridSpec& g, double v, int axis) {
  const double c = floor((v - g.origin[axis]) / g.cell);
  if (!(c >= 0.0)) return 0;
  if (c >= g.dims[axis] - 1) return g.dims[axis] - 1;
  return static_cast<int>(c);
}

__device__ int cell_of(const GridSpec& g, Vec3 x) {
  return (cell_coord(g, x.z, 2) * g.dims[1] + cell_coord(g, x.y, 1)) * g.dims[0] +
         cell_coord(g, x.x, 0);
}

__global__ void clear_cells(DeviceView d) {
  if (!d.flags[0]) return;
  const int total = d.grid.cells();
  for (int c = blockIdx.x * blockDim.x + threadIdx.x; c < total; c += gridDim.x * blockDim.x) {
    d.cell_count[c] = 0;
  }
}

__global__ void bin_particles(DeviceView d, int cur) {
  if (!d.flags[0]) return;
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= d.n) return;
  const int c = cell_of(d.grid, d.x[cur][i]);
  const int slot = atomicAdd(&d.cell_count[c], 1);
  if (slot < d.grid.capacity) {
    d.cell_items[c * d.grid.capacity + slot] = static_cast<unsigned>(i);
  } else {
    atomicOr(&d.flags[1], 1);
  }
}

// Rebuilds row i (candidates within R_i + R_j + skin, sorted by index) and carries the
// history of every contact that persists, matched by partner index (= persistent id).
__global__ void build_neighbours(DeviceView d, int cur) {
  if (!d.flags[0]) return;
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= d.n) return;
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
        const int c = (z * g.dims[1] + y) * g.dims[0] + x;
        const int in_cell = min(d.cell_count[c], g.capacity);
        for (int s = 0; s < in_cell; ++s) {
          const unsigned j = d.cell_items[c * g.capacity + s];
          if (j == static_cast<unsigned>(i)) continue;
          const double reach = ri + d.radius[j] + d.skin;
          if (norm2(xi - d.x[cur][j]) >= reach * reach) continue;
          if (count >= d.k_max) {
            atomicOr(&d.flags[1], 2);
            continue;
          }
          int p = count++;  // insertion sort by partner index
          while (p > 0 && cand[p - 1] > j) {
            cand[p] = cand[p - 1];
            --p;
          }
          cand[p] = j;
        }
      }
    }
  }
  int o = 0;
  for (int k = 0; k < count; ++k) {
    while (o < old_count && old_idx[o] < cand[k]) ++o;
    const bool kept = o < old_count && old_idx[o] == cand[k];
    d.nbr_idx[k * n + i] = cand[k];
    d.hist[k * n + i] = kept ? old_hist[o] : Vec3{};
  }
  d.nbr_count[i] = count;
  d.x_build[i] = xi;
}

__global__ void finish_rebuild(DeviceView d) {
  if (d.flags[0] && threadIdx.x == 0 && blockIdx.x == 0) {
    d.flags[0] = 0;
    d.flags[2] += 1;
  }
}

// After a new state: the contacts of the state as it is (the first step's rolling cap).
__global__ void count_contacts_kernel(DeviceView d, int cur) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= d.n) return;
  const ParticleState si{d.x[cur][i], d.v[cur][i], d.w[cur][i], d.radius[i], d.inv_inertia[i], 0};
  int touching = 0;
  for (int k = 0; k < d.nbr_count[i]; ++k) {
    const unsigned j = d.nbr_idx[k * d.n + i];
    const ParticleState sj{d.x[cur][j], d.v[cur][j], d.w[cur][j], d.radius[j], d.inv_inertia[j], 0};
    ContactKinematics ck;
    if (pair_kinematics(si, sj, ck)) ++touching;
  }
  for (int wi = 0; wi < kFixedWalls; ++wi) touching += wall_contact(d.walls, wi, si.x, si.radius).touching;
  for (int k = 0; k < d.plates; ++k) {
    const double2 dir = d.plate_dir[k];
    touching += plate_wall_contact(d.walls, k, si.x, si.radius, dir.x, dir.y).touching;
  }
  d.contacts[cur][i] = touching;
}

__global__ void step_kernel(DeviceView d, int cur, int table_row, double omega) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= d.n) return;
  const int n = d.n;
  const ParticleState si{d.x[cur][i], d.v[cur][i], d.w[cur][i], d.radius[i], d.inv_inertia[i],
                        d.contacts[cur][i]};
  const double inv_d = 0.5 / si.radius;
  double max_ratio = d.overlap_max[i];
  int pairs = 0, walls = 0;
  Vec3 f{}, t{};
  const int count = d.nbr_count[i];
  for (int k = 0; k < count; ++k) {
    const unsigned j = d.nbr_idx[k * n + i];
    const ParticleState sj{d.x[cur][j], d.v[cur][j], d.w[cur][j], d.radius[j], d.inv_inertia[j],
                          d.contacts[cur][j]};
    ContactKinematics ck;
    if (!pair_kinematics(si, sj, ck)) {
      d.hist[k * n + i] = Vec3{};
      continue;
    }
    Vec3 h = d.hist[k * n + i];
    const ContactForce cf = contact_force(d.pp, ck, d.dt, h);
    d.hist[k * n + i] = h;
    f += cf.force;
    t += cf.torque;
    max_ratio = fmax(max_ratio, ck.overlap * inv_d);
    ++pairs;
  }
  const int nw = kFixedWalls + d.plates;
  for (int wi = 0; wi < nw; ++wi) {
    WallContact wc;
    if (wi < kFixedWalls) {
      wc = wall_contact(d.walls, wi, si.x, si.radius);
    } else {
      const double2 dir = d.plate_dir[table_row * d.plates + (wi - kFixedWalls)];
      wc = plate_wall_contact(d.walls, wi - kFixedWalls, si.x, si.radius, dir.x, dir.y);
    }
    Vec3* slot = &d.wall_hist[wi * n + i];
    if (!wc.touching) {
      *slot = Vec3{};
      continue;
    }
    const ContactKinematics ck = wall_kinematics(si, wc, omega);
    Vec3 h = *slot;
    const ContactForce cf = contact_force(d.pw, ck, d.dt, h);
    *slot = h;
    f += cf.force;
    t += cf.torque;
    max_ratio = fmax(max_ratio, ck.overlap * inv_d);
    ++walls;
  }
  Vec3 x = si.x, v = si.v, w = si.w;
  leapfrog_update(x, v, w, f, t, d.inv_mass[i], si.inv_inertia, d.gravity, d.dt);
  const int nxt = 1 - cur;
  d.x[nxt][i] = x;
  d.v[nxt][i] = v;
  d.w[nxt][i] = w;
  d.overlap_max[i] = max_ratio;
  d.pair_contacts[i] = pairs;
  d.wall_contacts[i] = walls;
  d.contacts[nxt][i] = pairs + walls;
  // A pair can close by twice the largest displacement: rebuild before that eats the skin.
  if (norm2(x - d.x_build[i]) > d.rebuild_threshold2) atomicOr(&d.flags[0], 1);
}

// Per-block partial reductions for the diagnostics; the host adds the blocks in order.
struct Partial {
  double kinetic;
  double max_speed2;
  double max_overlap;
  long long pairs, walls, escaped;
  int max_neighbours;
};

__global__ void diagnostics_kernel(DeviceView d, int cur, double drum_radius, double drum_length,
                                   Partial* out) {
  __shared__ Partial s[kBlock];
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  Partial p{0.0, 0.0, 0.0, 0, 0, 0, 0};
  if (i < d.n) {
    const Vec3 x = d.x[cur][i], v = d.v[cur][i], w = d.w[cur][i];
    p.kinetic = 0.5 * norm2(v) / d.inv_mass[i] + 0.5 * norm2(w) / d.inv_inertia[i];
    p.max_speed2 = norm2(v);
    p.max_overlap = d.overlap_max[i];
    p.pairs = d.pair_contacts[i];
    p.walls = d.wall_contacts[i];
    const double dia = 2.0 * d.radius[i];
    const double r = sqrt(x.x * x.x + x.y * x.y);
    p.escaped = (r <= drum_radius + dia && x.z >= -dia && x.z <= drum_length + dia) ? 0 : 1;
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

class CudaSimulation final : public Simulation {
 public:
  explicit CudaSimulation(const Scene& scene) : Simulation(scene) {
    if (scene.neighbours.rebuild_every != 0) {
      throw std::invalid_argument(
          "the CUDA backend rebuilds on displacement only: neighbours.rebuild_every must be 0");
    }
    TUMBLER_CUDA_CHECK(cudaStreamCreateWithFlags(&stream_, cudaStreamNonBlocking));
    walls_ = make_wall_set(scene);
    InitialPacking packing = initial_packing(scene);
    const std::size_t n = packing.position.size();
    allocate(n);
    set_state(packing.position, std::vector<Vec3>(n), std::vector<Vec3>(n), packing.radius);
  }

  ~CudaSimulation() override {
    if (graph_exec_) cudaGraphExecDestroy(graph_exec_);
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
    std::vector<double> inv_mass(n), inv_inertia(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double m = sphere_mass(scene_.particles.density, radius[i]);
      inv_mass[i] = 1.0 / m;
      inv_inertia[i] = 1.0 / (0.4 * m * radius[i] * radius[i]);
    }
    TUMBLER_CUDA_CHECK(cudaStreamSynchronize(stream_));
    cur_ = 0;
    x_[0].upload(position);
    v_[0].upload(velocity);
    w_[0].upload(angular_velocity);
    radius_.upload(radius);
    inv_mass_.upload(inv_mass);
    inv_inertia_.upload(inv_inertia);
    nbr_count_.zero(stream_);
    hist_.zero(stream_);
    wall_hist_.zero(stream_);
    overlap_max_.zero(stream_);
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

  Snapshot snapshot(bool with_velocities) const override {
    Snapshot s;
    s.step = steps_;
    s.time = time_;
    s.drum_angle = theta_;
    s.position = x_[cur_].download(stream_);
    s.radius = radius_.download(stream_);
    s.species = species_;
    s.id.resize(n_);
    std::iota(s.id.begin(), s.id.end(), 0u);
    if (with_velocities) {
      s.velocity = v_[cur_].download(stream_);
      s.angular_velocity = w_[cur_].download(stream_);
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
    if (flags[1] != 0) {
      throw std::runtime_error(
          (flags[1] & 2) ? "CUDA backend: a particle has more than " + std::to_string(k_max_) +
                               " neighbours (neighbour list full)"
                         : "CUDA backend: a cell of the neighbour grid overflowed");
    }
    Diagnostics d;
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
      pairs += p.pairs;
      walls += p.walls;
      d.escaped += p.escaped;
      d.max_neighbours = std::max(d.max_neighbours, p.max_neighbours);
    }
    d.max_speed = std::sqrt(d.max_speed);
    d.contacts = pairs / 2 + walls;
    d.rebuilds = flags[2];
    return d;
  }

 protected:
  void set_species(const std::vector<std::uint8_t>& species) override { species_ = species; }
  void reset_overlap_record() override { overlap_max_.zero(stream_); }

  void step_n(long long n) override {
    while (n > 0) {
      const int chunk = static_cast<int>(std::min<long long>(n, kGraphSteps));
      fill_plate_table(chunk);
      if (chunk == kGraphSteps) {
        run_graph();
      } else {
        enqueue_steps(chunk);
      }
      n -= chunk;
    }
  }

 private:
  void allocate(std::size_t n) {
    n_ = static_cast<int>(n);
    k_max_ = scene_.particles.diameter_spread > 0.0 ? kMaxNeighbours : 24;
    const int walls = walls_.count();
    for (int b = 0; b < 2; ++b) {
      x_[b] = DeviceArray<Vec3>(n);
      v_[b] = DeviceArray<Vec3>(n);
      w_[b] = DeviceArray<Vec3>(n);
    }
    x_build_ = DeviceArray<Vec3>(n);
    radius_ = DeviceArray<double>(n);
    inv_mass_ = DeviceArray<double>(n);
    inv_inertia_ = DeviceArray<double>(n);
    nbr_count_ = DeviceArray<int>(n);
    nbr_idx_ = DeviceArray<unsigned>(n * k_max_);
    hist_ = DeviceArray<Vec3>(n * k_max_);
    wall_hist_ = DeviceArray<Vec3>(n * walls);
    overlap_max_ = DeviceArray<double>(n);
    pair_contacts_ = DeviceArray<int>(n);
    wall_contacts_ = DeviceArray<int>(n);
    contacts_[0] = DeviceArray<int>(n);
    contacts_[1] = DeviceArray<int>(n);
    flags_ = DeviceArray<int>(3);
    partials_ = DeviceArray<Partial>(blocks_for(n_));
    plate_table_ = DeviceArray<double2>(static_cast<std::size_t>(kGraphSteps) *
                                        std::max(1, walls_.plate_count));
    // The grid covers the drum's box plus one cell; cells are at least d_max + skin and
    // are enlarged so there are at most about 4 per particle (a sparse validation scene).
    const double d_max = scene_.particles.diameter * (1.0 + scene_.particles.diameter_spread);
    const double d_min = scene_.particles.diameter * (1.0 - scene_.particles.diameter_spread);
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
    // Capacity: centres at least d_min apart inside a cube of side c have disjoint balls of
    // diameter d_min inside the cube of side c + d_min, so by Kepler's bound at most
    // 0.7405 (c + d_min)^3 / (pi d_min^3 / 6) of them fit (16 for c = 1.2 d; the loose
    // starting lattice alone can put 8 in a cell). Two more for overlapping contacts, and
    // never more than the particles there are.
    const double side = (cell + d_min) / d_min;
    const double per_cell = 0.7405 * side * side * side / (3.14159265358979 / 6.0);
    grid_.capacity = static_cast<int>(std::min<double>(n_, std::floor(per_cell) + 3.0));
    cell_count_ = DeviceArray<int>(grid_.cells());
    cell_items_ = DeviceArray<unsigned>(static_cast<std::size_t>(grid_.cells()) * grid_.capacity);
    device_bytes_ = 0;
    for (int b = 0; b < 2; ++b) device_bytes_ += x_[b].bytes() + v_[b].bytes() + w_[b].bytes();
    device_bytes_ += x_build_.bytes() + radius_.bytes() + inv_mass_.bytes() + inv_inertia_.bytes() +
                     nbr_count_.bytes() + nbr_idx_.bytes() + hist_.bytes() + wall_hist_.bytes() +
                     overlap_max_.bytes() + pair_contacts_.bytes() + wall_contacts_.bytes() +
                     contacts_[0].bytes() + contacts_[1].bytes() +
                     cell_count_.bytes() + cell_items_.bytes() + partials_.bytes() +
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
    for (int b = 0; b < 2; ++b) {
      d.x[b] = x_[b].get();
      d.v[b] = v_[b].get();
      d.w[b] = w_[b].get();
    }
    d.x_build = x_build_.get();
    d.nbr_count = nbr_count_.get();
    d.nbr_idx = nbr_idx_.get();
    d.hist = hist_.get();
    d.wall_hist = wall_hist_.get();
    d.overlap_max = overlap_max_.get();
    d.pair_contacts = pair_contacts_.get();
    d.wall_contacts = wall_contacts_.get();
    d.contacts[0] = contacts_[0].get();
    d.contacts[1] = contacts_[1].get();
    d.cell_count = cell_count_.get();
    d.cell_items = cell_items_.get();
    d.flags = flags_.get();
    d.plate_dir = plate_table_.get();
    d.pp = contact_params(scene_.particle_particle);
    d.pw = wall_contact_params(scene_.particle_particle, scene_.particle_wall);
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
    const int blocks = blocks_for(n_);
    clear_cells<<<std::min(1024, blocks_for(grid_.cells())), kBlock, 0, stream_>>>(d);
    bin_particles<<<blocks, kBlock, 0, stream_>>>(d, cur_);
    build_neighbours<<<blocks, kBlock, 0, stream_>>>(d, cur_);
    count_contacts_kernel<<<blocks, kBlock, 0, stream_>>>(d, cur_);
    TUMBLER_CUDA_LAUNCHED("count_initial_contacts");
  }

  void enqueue_steps(int steps) {
    const DeviceView d = view();
    const int blocks = blocks_for(n_);
    const int cell_blocks = std::min(1024, blocks_for(grid_.cells()));
    for (int s = 0; s < steps; ++s) {
      clear_cells<<<cell_blocks, kBlock, 0, stream_>>>(d);
      bin_particles<<<blocks, kBlock, 0, stream_>>>(d, cur_);
      build_neighbours<<<blocks, kBlock, 0, stream_>>>(d, cur_);
      finish_rebuild<<<1, 32, 0, stream_>>>(d);
      step_kernel<<<blocks, kBlock, 0, stream_>>>(d, cur_, s, omega_);
      cur_ = 1 - cur_;
    }
    TUMBLER_CUDA_LAUNCHED("the step kernels");
  }

  void run_graph() {
    if (!graph_exec_ || graph_omega_ != omega_) {
      if (graph_exec_) TUMBLER_CUDA_CHECK(cudaGraphExecDestroy(graph_exec_));
      graph_exec_ = nullptr;
      cudaGraph_t graph;
      const int cur = cur_;
      TUMBLER_CUDA_CHECK(cudaStreamBeginCapture(stream_, cudaStreamCaptureModeThreadLocal));
      enqueue_steps(kGraphSteps);
      TUMBLER_CUDA_CHECK(cudaStreamEndCapture(stream_, &graph));
      TUMBLER_CUDA_CHECK(cudaGraphInstantiate(&graph_exec_, graph, 0));
      TUMBLER_CUDA_CHECK(cudaGraphDestroy(graph));
      graph_omega_ = omega_;
      graph_cur_ = cur;
      cur_ = cur;  // capture only recorded the steps; nothing ran yet
    }
    if (cur_ != graph_cur_) {  // the graph starts from buffer graph_cur_: run one step plain
      throw std::logic_error("CUDA graph replay from the other ping-pong buffer");
    }
    TUMBLER_CUDA_CHECK(cudaGraphLaunch(graph_exec_, stream_));
    // kGraphSteps is even: the state is back in buffer cur_.
  }

  cudaStream_t stream_ = nullptr;
  cudaGraphExec_t graph_exec_ = nullptr;
  double graph_omega_ = 0.0;
  int graph_cur_ = 0;
  int n_ = 0, k_max_ = 0, cur_ = 0;
  WallSet walls_;
  GridSpec grid_{};
  std::vector<double2> table_;
  std::vector<std::uint8_t> species_;
  std::size_t device_bytes_ = 0;
  DeviceArray<Vec3> x_[2], v_[2], w_[2], x_build_, hist_, wall_hist_;
  DeviceArray<double> radius_, inv_mass_, inv_inertia_, overlap_max_;
  DeviceArray<int> nbr_count_, pair_contacts_, wall_contacts_, cell_count_, flags_;
  DeviceArray<int> contacts_[2];
  DeviceArray<unsigned> nbr_idx_, cell_items_;
  DeviceArray<Partial> partials_;
  DeviceArray<double2> plate_table_;
};

}  // namespace

std::unique_ptr<Simulation> make_cuda_simulation(const Scene& scene) {
  return std::make_unique<CudaSimulation>(scene);
}

}  // namespace engine::cuda
