#pragma once
// The CPU backend: the executable reference. OpenMP loops over particles in the gather
// formulation (each particle sums the force on itself and updates only its own contact
// history), so it is deterministic for any thread count.
#include <cstdint>
#include <vector>

#include "engine/cpu/neighbour_list.hpp"
#include "engine/physics/contact_law.hpp"
#include "engine/physics/walls.hpp"
#include "engine/simulation.hpp"

namespace engine {

class CpuSimulation final : public Simulation {
 public:
  explicit CpuSimulation(const Scene& scene);

  Snapshot snapshot(bool with_velocities) const override;
  Diagnostics diagnostics() override;
  std::int64_t particle_count() const override { return static_cast<std::int64_t>(x_.size()); }
  std::string backend_name() const override { return "cpu"; }
  std::string device_name() const override;
  void set_state(const std::vector<Vec3>& position, const std::vector<Vec3>& velocity,
                 const std::vector<Vec3>& angular_velocity,
                 const std::vector<double>& radius) override;

  bool can_save_state() const override { return true; }
  EngineState state() const override;
  void restore(const EngineState& s) override;
  // For tests: the force and torque of the last step, by array index, and the history.
  const std::vector<Vec3>& last_force() const { return force_; }
  const NeighbourList& neighbours() const { return nlist_; }

 protected:
  void step_n(long long n) override;
  void set_species(const std::vector<std::uint8_t>& species) override;
  void reset_overlap_record() override;

 private:
  void step_once();
  void rebuild();
  void reorder();
  void compute_forces();
  // The force loop in the scene's force precision (numerics.force_precision).
  template <class Real>
  void compute_forces_in();
  template <class Real>
  void count_contacts_in();
  void count_contacts();
  void integrate();
  void set_masses();

  ContactParams pp_, pw_;
  WallSet walls_;
  Vec3 gravity_;
  double dt_ = 0.0;
  double skin_ = 0.0;

  std::vector<Vec3> x_, v_, w_, force_, torque_, x_at_build_;
  std::vector<double> radius_, inv_mass_, inv_inertia_;
  std::vector<std::uint8_t> species_;
  std::vector<std::uint32_t> id_;
  // Touching contacts of each particle at the previous step (read) and this step
  // (written): the rolling-friction cap shares |w_rel| among a particle's contacts.
  std::vector<int> contacts_prev_, contacts_now_;
  bool contacts_known_ = false;
  std::vector<Vec3> wall_history_;  // [particle][wall]
  NeighbourList nlist_;

  bool need_rebuild_ = true;
  long long rebuilds_ = 0;
  long long reorders_ = 0;  // sorts by cell (reorder) since construction
  long long steps_since_build_ = 0;
  double max_overlap_ratio_ = 0.0;  // running max since the last stability check
  double max_stability_number_ = 0.0;  // running max since the last stability check
  long long last_contacts_ = 0;
};

}  // namespace engine
