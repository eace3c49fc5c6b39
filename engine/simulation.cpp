#include "engine/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "engine/errors.hpp"

namespace engine {

namespace {
constexpr double kPi = 3.141592653589793238462643383279502884;

double mean_particle_mass(const Scene& s) {
  const double r = 0.5 * s.particles.diameter;
  return s.particles.density * 4.0 / 3.0 * kPi * r * r * r;
}
}  // namespace

const char* to_string(Backend b) { return b == Backend::Cpu ? "cpu" : "cuda"; }

EngineState Simulation::state() const {
  throw std::logic_error("the " + backend_name() + " backend cannot save its state yet");
}

void Simulation::restore(const EngineState&) {
  throw std::logic_error("the " + backend_name() + " backend cannot continue from a saved state yet");
}

Simulation::Simulation(const Scene& scene) : scene_(scene) {}

SettleReport Simulation::settle(const std::function<void(const SettleReport&)>& on_check) {
  const auto start = std::chrono::steady_clock::now();
  omega_ = 0.0;
  const double dt = scene_.time.dt;
  const double t0 = time_;
  const long long s0 = steps_;
  const double m = mean_particle_mass(scene_);
  const double v = scene_.settling.velocity;
  const double rest_energy = 0.5 * m * v * v;
  // Look at the kinetic energy every 10 ms of simulated time (at least every step).
  const long long chunk = std::max(1LL, std::llround(0.01 / dt));
  SettleReport report;
  const double n = static_cast<double>(std::max<std::int64_t>(1, particle_count()));
  // Rest counts only once the bed has moved: the lattice starts at rest, so "no kinetic
  // energy" at the start means "not yet fallen", not "settled".
  bool moved = false;
  for (;;) {
    const double elapsed = time_ - t0;
    const double eps = 0.5 * dt;
    if (steps_ > s0) {
      const double ke = diagnostics().kinetic_energy / n;
      report.kinetic_energy_per_particle = ke;
      moved = moved || ke >= rest_energy;
      if (on_check) {
        report.simulated_time = elapsed;
        report.steps = steps_ - s0;
        report.wall_seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        on_check(report);
      }
      if (moved && elapsed >= scene_.settling.min_time - eps && ke < rest_energy) {
        report.reached_rest = true;
        break;
      }
    }
    if (elapsed >= scene_.settling.max_time - eps) break;
    // Look at least every 10 ms and never step past min_time or max_time.
    const double next = elapsed < scene_.settling.min_time - eps ? scene_.settling.min_time
                                                                 : scene_.settling.max_time;
    advance(std::max(1LL, std::min(chunk, std::llround((next - elapsed) / dt))));
  }
  report.simulated_time = time_ - t0;
  report.steps = steps_ - s0;
  report.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

void Simulation::start_mixing() {
  const Snapshot s = snapshot(false);
  std::vector<std::uint8_t> species(s.position.size(), 0);
  if (scene_.mixing.split == SpeciesSplit::Axial) {
    const double mid = 0.5 * scene_.drum.length;
    for (std::size_t i = 0; i < species.size(); ++i) species[i] = s.position[i].z < mid ? 0 : 1;
  } else {
    // Radial split: A below the horizontal plane through the bed's median height, so the
    // two species are as equal in number as the bed allows.
    std::vector<double> y(s.position.size());
    for (std::size_t i = 0; i < y.size(); ++i) y[i] = s.position[i].y;
    std::vector<double> sorted = y;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double median = sorted.empty() ? 0.0 : sorted[sorted.size() / 2];
    for (std::size_t i = 0; i < species.size(); ++i) species[i] = y[i] < median ? 0 : 1;
  }
  set_species(species);
  time_ = 0.0;
  omega_ = scene_.drum.omega;
}

void Simulation::advance(long long n) {
  if (!budget_set_) {
    // Energy the bed can plausibly hold: a fall across the drum plus being flung at twice
    // the wall speed, per particle, plus whatever it was given at the start. Ten times
    // that is a blow-up, not physics.
    const double g = std::sqrt(scene_.gravity[0] * scene_.gravity[0] +
                               scene_.gravity[1] * scene_.gravity[1] +
                               scene_.gravity[2] * scene_.gravity[2]);
    const double wall_speed = std::abs(scene_.drum.omega) * scene_.drum.radius;
    const double per_particle =
        mean_particle_mass(scene_) * (g * 2.0 * scene_.drum.radius + 2.0 * wall_speed * wall_speed);
    const double n_particles = static_cast<double>(particle_count());
    energy_limit_ = 10.0 * (per_particle * n_particles + diagnostics().kinetic_energy);
    budget_set_ = true;
  }
  const long long interval = std::max(1, scene_.diagnostics.check_interval);
  while (n > 0) {
    const long long chunk = std::min(n, interval - steps_ % interval);
    step_n(chunk);
    n -= chunk;
    if (steps_ % interval == 0) check_stability();
  }
}

Diagnostics Simulation::check_stability() { return check_state(true); }

Diagnostics Simulation::check_state(bool start_new_record) {
  const Diagnostics d = diagnostics();
  const double limit = time_step_criteria(scene_).limit();
  const double suggested = 0.5 * std::min(scene_.time.dt, limit);
  auto fail = [&](const std::string& cause, const std::string& detail) {
    throw InstabilityError(cause, d.step, d.time, suggested, detail);
  };
  char buf[320];
  if (!std::isfinite(d.kinetic_energy) || !std::isfinite(d.max_overlap_ratio)) {
    fail("NaN", "the particle state is no longer finite");
  }
  if (d.max_overlap_ratio > scene_.diagnostics.max_overlap_ratio) {
    std::snprintf(buf, sizeof buf, "largest overlap %.3g %% of a diameter exceeds %.3g %%",
                  100.0 * d.max_overlap_ratio, 100.0 * scene_.diagnostics.max_overlap_ratio);
    fail("overlap", buf);
  }
  if (d.kinetic_energy > energy_limit_) {
    std::snprintf(buf, sizeof buf, "kinetic energy %.3g J exceeds the plausible %.3g J",
                  d.kinetic_energy, energy_limit_);
    fail("energy growth", buf);
  }
  if (d.stability_number >= scene_.diagnostics.max_stability_number) {
    // The step that would bring the same contacts to 1/2: dt' (dt' + 2 gamma) =
    // dt (dt + 2 gamma) / (2 S), with the larger damping of the two contact types.
    const double gamma = std::max(scene_.particle_particle.damping, scene_.particle_wall.damping);
    const double dt = scene_.time.dt;
    const double resolving =
        -gamma + std::sqrt(gamma * gamma + dt * (dt + 2.0 * gamma) / (2.0 * d.stability_number));
    std::snprintf(buf, sizeof buf,
                  "a grain's contacts give a leap-frog stability number dt (dt + 2 gamma_n) "
                  "(sum_walls k + 2 sum_pairs k) / 4m = %.3g >= %.3g: the step may not resolve "
                  "the stiffest mode of these contacts (they would need dt <= %.3g s)",
                  d.stability_number, scene_.diagnostics.max_stability_number, resolving);
    fail("stiffness", buf);
  }
  if (d.escaped > 0) {
    std::snprintf(buf, sizeof buf, "%lld particle(s) left the drum", d.escaped);
    fail("escape", buf);
  }
  if (start_new_record) reset_overlap_record();
  return d;
}

}  // namespace engine
