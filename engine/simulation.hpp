#pragma once
// engine::Simulation: one scene being integrated, whatever the backend. Backends own the
// state and the loops (engine/cpu, engine/cuda); the protocol that every evaluation
// follows (settle with the drum at rest, split the species, rotate) and the run-time
// instability checks live here once, on top of a few primitives.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "engine/core/vec3.hpp"
#include "engine/scene.hpp"

namespace engine {

// Host copy of the particle state: the only way objectives see the engine.
struct Snapshot {
  long long step = 0;        // steps since the simulation was created
  double time = 0.0;         // [s] since settling began; reset to 0 when rotation starts
  double drum_angle = 0.0;   // theta [rad] of the drum frame
  std::vector<Vec3> position;
  std::vector<Vec3> velocity;          // empty unless requested
  std::vector<Vec3> angular_velocity;  // empty unless requested
  std::vector<double> radius;
  std::vector<std::uint8_t> species;   // 0 = A, 1 = B
  std::vector<std::uint32_t> id;       // persistent particle id
};

struct Diagnostics {
  long long step = 0;
  double time = 0.0;
  double kinetic_energy = 0.0;     // translational + rotational [J]
  double max_overlap_ratio = 0.0;  // largest overlap / d since the previous stability check
  double max_speed = 0.0;          // [m/s]
  long long contacts = 0;          // touching pairs + wall contacts, at the last step
  long long rebuilds = 0;          // neighbour-list rebuilds so far
  // Sorts of the particles by cell since construction (neighbours.reorder_every; on the
  // CUDA backend with phase_times' forced ones).
  long long reorders = 0;
  long long escaped = 0;           // particles outside the drum by more than a diameter
  int max_neighbours = 0;          // longest neighbour list at the last rebuild
  // Largest leap-frog stability number over the grains (engine/physics/stability.hpp) of
  // the current contacts; below 1 the step resolves every normal mode of the contacts (a
  // Gershgorin bound; >= 1 it may not). Negative
  // when the backend does not compute it.
  double stability_number = -1.0;
};

struct SettleReport {
  double simulated_time = 0.0;  // [s]
  double wall_seconds = 0.0;
  long long steps = 0;
  double kinetic_energy_per_particle = 0.0;  // at the end [J]
  bool reached_rest = false;  // false: stopped at settling.max_time
};

// Everything the integration needs to go on exactly as it would have (the engine's half of
// a checkpoint of a running point): arrays indexed by persistent particle id, the contact
// history by the ids of both particles, the clock. A backend that continues from it
// (Simulation::restore) computes the same steps as the run it was taken from, bit for bit:
// the forces are summed in partner-id order, so neither the array order nor when the
// neighbour lists are rebuilt changes them. The instability checks' records (largest
// overlap, energy budget) start again, as after set_state.
struct EngineState {
  long long step = 0;
  double time = 0.0, drum_angle = 0.0, omega = 0.0;
  long long rebuilds = 0;  // neighbour rebuilds so far (diagnostics only)
  std::vector<Vec3> position, velocity, angular_velocity;
  std::vector<double> radius;
  std::vector<std::uint8_t> species;
  // Touching contacts of each particle at the last step (the rolling-friction cap of the
  // next); empty when the state was just replaced and they are still to be counted.
  std::vector<int> contacts;
  struct PairHistory {
    std::uint32_t i, j;  // i's copy of the tangential history of its contact with j
    Vec3 h;
  };
  struct WallHistory {
    std::uint32_t i;
    int wall;  // as in the backends: the fixed walls, then the plates
    Vec3 h;
  };
  std::vector<PairHistory> pairs;  // nonzero histories only
  std::vector<WallHistory> walls;
};

// One measured part of a step (`tumbler bench --phases`): what, how much, in which unit.
struct PhaseTime {
  std::string name;
  double value = 0.0;
  std::string unit;  // "us/step", "us", "per 1000 steps"
};

enum class Backend { Cpu, Cuda };
const char* to_string(Backend b);

class Simulation {
 public:
  explicit Simulation(const Scene& scene);
  virtual ~Simulation() = default;
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  const Scene& scene() const { return scene_; }

  // SPEC §3: particles are placed by engine::initial_packing at construction; this
  // integrates with the drum at rest until the bed is at rest (or settling.max_time).
  // on_check, if given, sees the report so far at every look at the kinetic energy.
  SettleReport settle(const std::function<void(const SettleReport&)>& on_check = {});

  // Assigns species by the scene's split rule, sets the mixing clock to 0 and starts the
  // drum rotating at scene.drum.omega.
  void start_mixing();

  // Advances n steps, checking for instability every diagnostics.check_interval steps.
  // Throws InstabilityError when the state blew up or drifted.
  void advance(long long n);

  // Checks the current state now; throws InstabilityError if it is unstable.
  Diagnostics check_stability();

  double time() const { return time_; }  // mixing clock [s]
  long long step_count() const { return steps_; }
  double drum_angle() const { return theta_; }
  double omega() const { return omega_; }

  virtual Snapshot snapshot(bool with_velocities) const = 0;
  // The current diagnostics; max_overlap_ratio is the largest since the last stability
  // check (only check_stability() starts a new record, so no query can hide a peak).
  virtual Diagnostics diagnostics() = 0;
  virtual std::int64_t particle_count() const = 0;
  virtual std::string backend_name() const = 0;
  // A description of the device the backend runs on (CPU model and threads, or GPU).
  virtual std::string device_name() const = 0;
  // Bytes of accelerator memory the simulation holds (0 for the CPU backend).
  virtual std::size_t device_memory_bytes() const { return 0; }

  // For the benchmark: advances the state (no instability checks; the CUDA backend takes
  // `steps` rounded up to whole 100-step chunks through its step path, then up to 500
  // more as plain launches) while timing
  // each part of a step on the device (the step kernel, the neighbour rebuild, the step
  // path's overhead, the host's share). Empty where the backend has no such breakdown. A
  // benchmark tool only: it forces extra neighbour rebuilds, which no physics depends on
  // but which move the run off the CPU reference's rebuild steps.
  virtual std::vector<PhaseTime> phase_times(long long steps) {
    (void)steps;
    return {};
  }

  // The state to continue from (EngineState) and continuing from one, for checkpoints of
  // long runs. restore() takes a state of this scene (the same particle count; it throws
  // std::invalid_argument otherwise) from either backend. The CUDA backend does not have
  // them yet: the defaults throw std::logic_error.
  virtual bool can_save_state() const { return false; }
  virtual EngineState state() const;
  virtual void restore(const EngineState& s);

  // For validation scenes: replace the whole particle state (positions, velocities,
  // angular velocities, radii). Contact history is cleared.
  virtual void set_state(const std::vector<Vec3>& position, const std::vector<Vec3>& velocity,
                         const std::vector<Vec3>& angular_velocity,
                         const std::vector<double>& radius) = 0;

 protected:
  // Advance n steps without checks; the backend updates positions, theta and the clock
  // through integrate_bookkeeping().
  virtual void step_n(long long n) = 0;
  virtual void set_species(const std::vector<std::uint8_t>& species_by_index) = 0;
  virtual void reset_overlap_record() = 0;

  // check_stability() without starting a new record, for a backend's own extra checks (the
  // CPU's before each rebuild): the records then span the same steps on every backend, from
  // one periodic check to the next, so the backends' diagnostics can be compared exactly.
  Diagnostics check_stability_keeping_record() { return check_state(false); }

  // Backends call this whenever the particle state is replaced: the energy budget of the
  // blow-up check is taken again from the new state at the next advance().
  void reset_energy_budget() { budget_set_ = false; }

  Scene scene_;
  double time_ = 0.0;
  double theta_ = 0.0;
  double omega_ = 0.0;
  long long steps_ = 0;

 private:
  Diagnostics check_state(bool start_new_record);

  double energy_limit_ = 0.0;
  bool budget_set_ = false;
};

}  // namespace engine
