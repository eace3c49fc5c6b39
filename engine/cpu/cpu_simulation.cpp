#include "engine/cpu/cpu_simulation.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>
#include <stdexcept>
#include <string>

#include "engine/packing.hpp"
#include "engine/physics_setup.hpp"
#include "engine/physics/contact_kinematics.hpp"
#include "engine/physics/leapfrog.hpp"
#include "engine/physics/particle_measures.hpp"
#include "engine/physics/stability.hpp"

namespace engine {

namespace {
// Below this many particles the OpenMP fork costs more than the loop (validation cases).
constexpr std::size_t kParallelMin = 512;

}  // namespace

CpuSimulation::CpuSimulation(const Scene& scene)
    : Simulation(scene),
      pp_(contact_params(scene.particle_particle)),
      pw_(wall_contact_params(scene.particle_particle, scene.particle_wall)),
      walls_(make_wall_set(scene)),
      gravity_{scene.gravity[0], scene.gravity[1], scene.gravity[2]},
      dt_(scene.time.dt),
      skin_(scene.neighbours.skin) {
  InitialPacking packing = initial_packing(scene);
  const std::size_t n = packing.position.size();
  set_state(packing.position, std::vector<Vec3>(n), std::vector<Vec3>(n), packing.radius);
}

void CpuSimulation::set_state(const std::vector<Vec3>& position, const std::vector<Vec3>& velocity,
                              const std::vector<Vec3>& angular_velocity,
                              const std::vector<double>& radius) {
  const std::size_t n = position.size();
  if (velocity.size() != n || angular_velocity.size() != n || radius.size() != n) {
    throw std::invalid_argument("set_state: arrays of different lengths");
  }
  x_ = position;
  v_ = velocity;
  w_ = angular_velocity;
  radius_ = radius;
  force_.assign(n, Vec3{});
  torque_.assign(n, Vec3{});
  species_.assign(n, 0);
  contacts_prev_.assign(n, 0);
  contacts_now_.assign(n, 0);
  contacts_known_ = false;
  id_.resize(n);
  std::iota(id_.begin(), id_.end(), 0u);
  wall_history_.assign(n * walls_.count(), Vec3{});
  nlist_.clear();
  need_rebuild_ = true;
  set_masses();
  reset_energy_budget();
}

EngineState CpuSimulation::state() const {
  const std::size_t n = x_.size();
  const int nw = walls_.count();
  EngineState s;
  s.step = steps_;
  s.time = time_;
  s.drum_angle = theta_;
  s.omega = omega_;
  s.rebuilds = rebuilds_;
  s.position.resize(n);
  s.velocity.resize(n);
  s.angular_velocity.resize(n);
  s.radius.resize(n);
  s.species.resize(n);
  if (contacts_known_) s.contacts.resize(n);
  const Vec3 zero{};
  auto nonzero = [&](const Vec3& h) { return h.x != zero.x || h.y != zero.y || h.z != zero.z; };
  for (std::size_t a = 0; a < n; ++a) {  // a: array index; the state is by id
    const std::uint32_t i = id_[a];
    s.position[i] = x_[a];
    s.velocity[i] = v_[a];
    s.angular_velocity[i] = w_[a];
    s.radius[i] = radius_[a];
    s.species[i] = species_[a];
    if (contacts_known_) s.contacts[i] = contacts_prev_[a];
    // Rows exist once the list was built; before the first step there is no history.
    if (nlist_.stride() > 0) {
      const std::uint32_t* partner = nlist_.partner_row(a);
      const Vec3* hist = nlist_.history_row(a);
      for (int k = 0; k < nlist_.count(a); ++k) {
        if (nonzero(hist[k])) s.pairs.push_back({i, partner[k], hist[k]});
      }
    }
    for (int w = 0; w < nw; ++w) {
      const Vec3& h = wall_history_[a * static_cast<std::size_t>(nw) + w];
      if (nonzero(h)) s.walls.push_back({i, w, h});
    }
  }
  return s;
}

void CpuSimulation::restore(const EngineState& s) {
  const std::size_t n = x_.size();
  const int nw = walls_.count();
  if (s.position.size() != n || s.velocity.size() != n || s.angular_velocity.size() != n ||
      s.radius.size() != n || s.species.size() != n || (!s.contacts.empty() && s.contacts.size() != n)) {
    throw std::invalid_argument("restore: a state of " + std::to_string(s.position.size()) +
                                " particles for a scene of " + std::to_string(n));
  }
  set_state(s.position, s.velocity, s.angular_velocity, s.radius);  // index = id from here
  species_ = s.species;
  if (!s.contacts.empty()) {
    contacts_prev_ = s.contacts;
    contacts_known_ = true;
  }
  for (const EngineState::WallHistory& h : s.walls) {
    if (h.i >= n || h.wall < 0 || h.wall >= nw) throw std::invalid_argument("restore: a wall history out of range");
    wall_history_[h.i * static_cast<std::size_t>(nw) + h.wall] = h.h;
  }
  // The rows that the pair histories go into, built without rebuild()'s reorder: the
  // lookups below take array index = id.
  nlist_.build(x_, radius_, id_, skin_);
  x_at_build_ = x_;
  need_rebuild_ = false;
  steps_since_build_ = 0;
  rebuilds_ = s.rebuilds;
  for (const EngineState::PairHistory& h : s.pairs) {
    if (h.i >= n) throw std::invalid_argument("restore: a pair history out of range");
    const std::uint32_t* partner = nlist_.partner_row(h.i);
    const int count = nlist_.count(h.i);
    const std::uint32_t* at = std::lower_bound(partner, partner + count, h.j);
    // A contact with history touched at the last step, so its partner is well inside the
    // skin of a list built on the same positions.
    if (at == partner + count || *at != h.j) {
      throw std::invalid_argument("restore: particle " + std::to_string(h.j) + " is not a neighbour of " +
                                  std::to_string(h.i) + ", whose contact history it carries");
    }
    nlist_.history_row(h.i)[at - partner] = h.h;
  }
  time_ = s.time;
  theta_ = s.drum_angle;
  omega_ = s.omega;
  steps_ = s.step;
  reset_overlap_record();
}

void CpuSimulation::set_masses() {
  const std::size_t n = x_.size();
  inv_mass_.resize(n);
  inv_inertia_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double r = radius_[i];
    const double m = sphere_mass(scene_.particles.density, r);
    inv_mass_[i] = 1.0 / m;
    inv_inertia_[i] = 1.0 / sphere_inertia(m, r);
  }
}

void CpuSimulation::reset_overlap_record() {
  max_overlap_ratio_ = 0.0;
  max_stability_number_ = 0.0;
}

void CpuSimulation::set_species(const std::vector<std::uint8_t>& species) { species_ = species; }

std::string CpuSimulation::device_name() const {
  std::string model = "unknown CPU";
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line; std::getline(cpuinfo, line);) {
    if (line.rfind("model name", 0) == 0) {
      model = line.substr(line.find(':') + 2);
      break;
    }
  }
  return model + ", " + std::to_string(omp_get_max_threads()) + " OpenMP threads";
}

void CpuSimulation::step_n(long long n) {
  for (long long s = 0; s < n; ++s) step_once();
}

void CpuSimulation::step_once() {
  const int every = scene_.neighbours.rebuild_every;
  if (need_rebuild_ || (every > 0 && steps_since_build_ >= every)) {
    // A state that blew up between two regular checks must stop here, before the grid
    // is built over it. The records go on to the next periodic check, as on the device.
    if (rebuilds_ > 0 && need_rebuild_) check_stability_keeping_record();
    rebuild();
  }
  if (!contacts_known_) count_contacts();
  compute_forces();
  integrate();
  theta_ += omega_ * dt_;
  time_ += dt_;
  ++steps_;
  ++steps_since_build_;
}

void CpuSimulation::rebuild() {
  const int reorder_every = scene_.neighbours.reorder_every;
  if (reorder_every > 0 && rebuilds_ % reorder_every == 0) reorder();
  nlist_.build(x_, radius_, id_, skin_);
  x_at_build_ = x_;
  need_rebuild_ = false;
  steps_since_build_ = 0;
  ++rebuilds_;
}

// Sorts the particles by cell so neighbours sit close in memory. Ids travel with them,
// and so does every contact history (the rows are keyed by partner id).
void CpuSimulation::reorder() {
  CellGrid grid;
  double r_max = 0.0;
  for (double r : radius_) r_max = std::max(r_max, r);
  grid.build(x_, 2.0 * r_max + skin_);
  const std::vector<std::uint32_t>& perm = grid.sorted;
  const std::size_t n = perm.size();
  const int nw = walls_.count();
  auto apply = [&](auto& a) {
    auto copy = a;
    for (std::size_t p = 0; p < n; ++p) a[p] = copy[perm[p]];
  };
  apply(x_);
  apply(v_);
  apply(w_);
  apply(radius_);
  apply(inv_mass_);
  apply(inv_inertia_);
  apply(species_);
  apply(id_);
  apply(contacts_prev_);
  std::vector<Vec3> wh(wall_history_.size());
  for (std::size_t p = 0; p < n; ++p) {
    std::copy_n(&wall_history_[perm[p] * nw], nw, &wh[p * nw]);
  }
  wall_history_ = std::move(wh);
  nlist_.permute_rows(perm);
  ++reorders_;
}

// After a new state the previous step's contact counts do not exist: count the contacts
// of the state as it is, so the first step's rolling cap is shared correctly too.
void CpuSimulation::count_contacts() {
  if (scene_.numerics.force_precision == ForcePrecision::Float) {
    count_contacts_in<float>();
  } else {
    count_contacts_in<double>();
  }
}

// In the force loop's precision, so that "touching" means the same in both.
template <class Real>
void CpuSimulation::count_contacts_in() {
  const std::size_t n = x_.size();
  const int nw = walls_.count();
  turn_walls(walls_, theta_);
  for (std::size_t i = 0; i < n; ++i) {
    const ParticleState si{x_[i], v_[i], w_[i], radius_[i], inv_inertia_[i], 0};
    int touching = 0;
    const std::uint32_t* nb = nlist_.index_row(i);
    for (int k = 0; k < nlist_.count(i); ++k) {
      const std::uint32_t j = nb[k];
      ContactKinematicsT<Real> ck;
      const ParticleState sj{x_[j], v_[j], w_[j], radius_[j], inv_inertia_[j], 0};
      if (pair_kinematics(si, sj, ck)) ++touching;
    }
    for (int w = 0; w < nw; ++w) touching += wall_contact(walls_, w, si.x, si.radius).touching;
    contacts_prev_[i] = touching;
  }
  contacts_known_ = true;
}

void CpuSimulation::compute_forces() {
  if (scene_.numerics.force_precision == ForcePrecision::Float) {
    compute_forces_in<float>();
  } else {
    compute_forces_in<double>();
  }
}

// Real is the precision of each contact's kinematics and law; the sums over a particle's
// contacts, the history and the state stay double.
template <class Real>
void CpuSimulation::compute_forces_in() {
  const std::size_t n = x_.size();
  const int nw = walls_.count();
  turn_walls(walls_, theta_);
  const double omega = omega_;
  const ContactParamsT<Real> pp = contact_params_cast<Real>(pp_);
  const ContactParamsT<Real> pw = contact_params_cast<Real>(pw_);
  const Real dt = static_cast<Real>(dt_);
  // dt + 2 gamma_n of each contact type, for the stability number (stability.hpp).
  const double lag_pp = stability_term(1.0, pp_.damping, dt_);
  const double lag_pw = stability_term(1.0, pw_.damping, dt_);
  double max_ratio = max_overlap_ratio_;
  double max_stability = max_stability_number_;
  long long pair_entries = 0, wall_contacts = 0;
#pragma omp parallel for schedule(static) if (n > kParallelMin) \
    reduction(max : max_ratio, max_stability) reduction(+ : pair_entries, wall_contacts)
  for (std::size_t i = 0; i < n; ++i) {
    const ParticleState si{x_[i], v_[i], w_[i], radius_[i], inv_inertia_[i], contacts_prev_[i]};
    const double inv_d = 0.5 / radius_[i];
    Vec3 f{}, t{};
    double stiffness_pp = 0.0, stiffness_pw = 0.0;
    int touching = 0;
    const std::uint32_t* nb = nlist_.index_row(i);
    Vec3* hist = nlist_.history_row(i);
    const int count = nlist_.count(i);
    for (int k = 0; k < count; ++k) {
      const std::uint32_t j = nb[k];
      const ParticleState sj{x_[j], v_[j], w_[j], radius_[j], inv_inertia_[j], contacts_prev_[j]};
      ContactKinematicsT<Real> ck;
      if (!pair_kinematics(si, sj, ck)) {
        hist[k] = Vec3{};  // the contact ended: its history goes with it
        continue;
      }
      Vec3T<Real> h = vec3_cast<Real>(hist[k]);
      const ContactForceT<Real> cf = contact_force(pp, ck, dt, h);
      hist[k] = vec3_cast<double>(h);
      f += vec3_cast<double>(cf.force);
      t += vec3_cast<double>(cf.torque);
      stiffness_pp += static_cast<double>(cf.stiffness);
      max_ratio = std::max(max_ratio, static_cast<double>(ck.overlap) * inv_d);
      ++pair_entries;
      ++touching;
    }
    Vec3* wh = &wall_history_[i * nw];
    for (int w = 0; w < nw; ++w) {
      const WallContact wc = wall_contact(walls_, w, si.x, si.radius);
      if (!wc.touching) {
        wh[w] = Vec3{};
        continue;
      }
      const ContactKinematicsT<Real> ck = wall_kinematics<Real>(si, wc, omega);
      Vec3T<Real> h = vec3_cast<Real>(wh[w]);
      const ContactForceT<Real> cf = contact_force(pw, ck, dt, h);
      wh[w] = vec3_cast<double>(h);
      f += vec3_cast<double>(cf.force);
      t += vec3_cast<double>(cf.torque);
      stiffness_pw += static_cast<double>(cf.stiffness);
      max_ratio = std::max(max_ratio, wc.overlap * inv_d);
      ++wall_contacts;
      ++touching;
    }
    force_[i] = f;
    torque_[i] = t;
    contacts_now_[i] = touching;
    max_stability = std::max(max_stability,
                             grain_stability_number(stiffness_pp, stiffness_pw, lag_pp, lag_pw, inv_mass_[i], dt_));
  }
  contacts_prev_.swap(contacts_now_);
  max_overlap_ratio_ = max_ratio;
  max_stability_number_ = max_stability;
  last_contacts_ = pair_entries / 2 + wall_contacts;
}

void CpuSimulation::integrate() {
  const std::size_t n = x_.size();
  double max_disp2 = 0.0;
#pragma omp parallel for schedule(static) if (n > kParallelMin) reduction(max : max_disp2)
  for (std::size_t i = 0; i < n; ++i) {
    leapfrog_update(x_[i], v_[i], w_[i], force_[i], torque_[i], inv_mass_[i], inv_inertia_[i],
                    gravity_, dt_);
    max_disp2 = std::max(max_disp2, norm2(x_[i] - x_at_build_[i]));
  }
  // A pair can close by twice the largest displacement: rebuild before that eats the skin.
  // (A NaN displacement compares false; the stability check reports it.)
  if (max_disp2 > 0.25 * skin_ * skin_) need_rebuild_ = true;
}

Snapshot CpuSimulation::snapshot(bool with_velocities) const {
  Snapshot s;
  s.step = steps_;
  s.time = time_;
  s.drum_angle = theta_;
  s.position = x_;
  s.radius = radius_;
  s.species = species_;
  s.id = id_;
  if (with_velocities) {
    s.velocity = v_;
    s.angular_velocity = w_;
  }
  return s;
}

Diagnostics CpuSimulation::diagnostics() {
  Diagnostics d;
  d.step = steps_;
  d.time = time_;
  const std::size_t n = x_.size();
  const double R = scene_.drum.radius, L = scene_.drum.length;
  double ke = 0.0, vmax2 = 0.0;
  long long escaped = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ke += kinetic_energy(v_[i], w_[i], inv_mass_[i], inv_inertia_[i]);
    vmax2 = std::max(vmax2, norm2(v_[i]));
    if (escaped_drum(x_[i], radius_[i], R, L)) ++escaped;
  }
  d.kinetic_energy = ke;
  d.max_speed = std::sqrt(vmax2);
  d.max_overlap_ratio = max_overlap_ratio_;
  d.contacts = last_contacts_;
  d.rebuilds = rebuilds_;
  d.reorders = reorders_;
  d.escaped = escaped;
  d.max_neighbours = nlist_.max_count();
  d.stability_number = max_stability_number_;
  return d;
}

}  // namespace engine
