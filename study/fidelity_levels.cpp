#include "study/fidelity_levels.hpp"

#include <cmath>

#include "engine/errors.hpp"
#include "engine/scene_file.hpp"

namespace study {

// Measured on the reduced scene of studies/speed_accuracy_small.json (CPU) and on the base
// case of studies/speed_accuracy.json (H100, 2026-12-15); the numbers behind each choice
// are in docs/speed_accuracy.md (keep the two tables identical).
const std::vector<FidelityLevel>& fidelity_levels() {
  static const std::vector<FidelityLevel> levels = {
      // The material as it is (no softening: softened 4x, the baffled base case overlapped
      // more than 5 % of d in every run, see the doc) and a coarse step, 1.6 dt_H.
      {"screening", 1.0, 1.6, engine::ForcePrecision::Double,
       "rank designs cheaply (the grains as they are, dt = 1.6 dt_Hertz, 20x the reference "
       "step); confirm the best at production"},
      // Between the two: the step at 0.8 dt_H (1e-5 s on the base case) with float forces,
      // the coarsest setting of the base-case sweep measured inside the reference's
      // seed-to-seed noise in both the curve and t90, with 2 seeds (double at that step sat
      // at 1.5x the band, so the true error is likely between the two; see the doc).
      {"fine", 1.0, 0.8, engine::ForcePrecision::Float,
       "confirm designs at about a tenth of production's work (base case: dt = 1e-5 s, float "
       "forces; measured within the reference's seed-to-seed noise with 2 seeds)"},
      {"production", 1.0, 0.08, engine::ForcePrecision::Double,
       "the reference settings (base case: Y = 2e7 Pa, dt = 1e-6 s, double)"},
  };
  return levels;
}

const FidelityLevel& fidelity_level(const std::string& name, const std::string& file,
                                    const std::string& pointer) {
  std::string names;
  for (const FidelityLevel& l : fidelity_levels()) {
    if (l.name == name) return l;
    names += (names.empty() ? "\"" : ", \"") + l.name + "\"";
  }
  throw engine::InputError(file, pointer,
                           "expected one of the fidelity levels " + names + ", found \"" + name +
                               "\"");
}

const std::vector<std::string>& fidelity_fields() {
  static const std::vector<std::string> fields = {
      "/time/dt", "/time/allow_unstable_dt", "/particles/youngs_modulus", "/walls/youngs_modulus",
      "/numerics/force_precision"};
  return fields;
}

namespace {
bool whole_steps(double interval, double dt) {
  const double n = interval / dt;
  return std::round(n) >= 1.0 && std::fabs(n - std::round(n)) <= 1e-6 * n;
}
}  // namespace

double fidelity_time_step(double target, double sample_interval, double snapshot_interval) {
  // 1, 2, 5 x 10^k from the decade of the target down, six decades at most.
  const int top = static_cast<int>(std::ceil(std::log10(target)));
  for (int k = top; k > top - 7; --k) {
    for (double m : {5.0, 2.0, 1.0}) {
      const double dt = m * std::pow(10.0, k);
      if (dt > target * (1.0 + 1e-12)) continue;
      if (!whole_steps(sample_interval, dt)) continue;
      if (snapshot_interval > 0.0 && !whole_steps(snapshot_interval, dt)) continue;
      return dt;
    }
  }
  return 0.0;
}

void check_fidelity_label(const std::string& label, const std::string& file, const std::string& pointer) {
  if (!label.empty()) fidelity_level(label, file, pointer);
}

engine::Scene read_labelled_scene_file(const std::string& path) {
  engine::Scene s = engine::read_scene_file(path);
  check_fidelity_label(s.fidelity, path, "/fidelity");
  return s;
}

nlohmann::json apply_fidelity(const FidelityLevel& level, const nlohmann::json& scene,
                              const std::string& source) {
  engine::Scene s = engine::scene_from_json(scene, source);
  if (!s.fidelity.empty()) {
    throw engine::InputError(
        source, "/fidelity",
        "the scene is already resolved at fidelity level \"" + s.fidelity +
            "\" (its Young's moduli and time step are that level's); level \"" + level.name +
            "\" would soften its grains again: give the scene without \"fidelity\"");
  }
  s.particle_particle.youngs_modulus *= level.youngs_scale;
  s.particle_wall.youngs_modulus *= level.youngs_scale;
  const engine::TimeStepCriteria c = engine::time_step_criteria(s);
  const double target = level.dt_over_dt_hertz * c.hertz;
  const double dt = fidelity_time_step(target, s.mixing.sample_interval, s.output.snapshot_interval);
  if (!(dt > 0.0))
    throw engine::InputError(source, "/mixing/sample_interval",
                             "fidelity level \"" + level.name + "\" wants dt <= " +
                                 std::to_string(target) +
                                 " s, and no 1-2-5 value below it divides the sample interval");

  nlohmann::json out = scene;
  out["particles"]["youngs_modulus"] = s.particle_particle.youngs_modulus;
  out["walls"]["youngs_modulus"] = s.particle_wall.youngs_modulus;
  out["time"]["dt"] = dt;
  out["time"]["allow_unstable_dt"] = dt > c.limit();
  out["numerics"]["force_precision"] = engine::to_string(level.force_precision);
  out["fidelity"] = level.name;
  engine::scene_from_json(out, source);  // the level must give a valid scene
  return out;
}

}  // namespace study
