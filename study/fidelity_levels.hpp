#pragma once
// Named fidelity levels (issue 5): how cheaply a study may evaluate its points. Each level
// is a rule that turns a scene into a cheaper (or the reference) version of itself: soften
// the grains by a factor, take the time step as a multiple of the softened grains' Hertz
// criterion, evaluate the contact arithmetic in a given precision. The table in
// fidelity_levels.cpp is the one place the levels are defined; docs/speed_accuracy.md
// shows the same table with the error and speed-up measured for each level (a test checks
// that the two agree).
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "engine/scene.hpp"

namespace study {

struct FidelityLevel {
  std::string name;
  double youngs_scale = 1.0;      // Y of the grains and of the walls is multiplied by this
  // Target dt as a multiple of the softened scene's dt_Hertz; the dt used is the largest
  // value of the 1-2-5 series at or below it that keeps the sample (and snapshot) interval
  // a whole number of steps (fidelity_time_step), so that levels land on round steps such
  // as the base case's 1e-6 s and share cache points with hand-written scenes.
  double dt_over_dt_hertz = 0.0;
  engine::ForcePrecision force_precision = engine::ForcePrecision::Double;
  std::string purpose;
};

// Every level, in order of increasing cost.
const std::vector<FidelityLevel>& fidelity_levels();

// The level of that name; an unknown name is an InputError(file, pointer) listing them.
const FidelityLevel& fidelity_level(const std::string& name, const std::string& file,
                                    const std::string& pointer);

// A scene's "fidelity" label (engine::Scene::fidelity; "" = none) must name a level: an
// unknown one is an InputError(file, pointer) listing them. Such a scene is already
// resolved at that level (softened, its dt); the label is not checked against its fields
// (Y scaled by a level cannot be told from a hand-chosen Y).
void check_fidelity_label(const std::string& label, const std::string& file, const std::string& pointer);

// engine::read_scene_file with the label checked: how the commands read a scene file
// (the engine's reader knows no levels).
engine::Scene read_labelled_scene_file(const std::string& path);

// The largest 1, 2, 5 x 10^k <= target dividing both intervals (0 for none; snapshot
// interval 0 = no snapshots).
double fidelity_time_step(double target, double sample_interval, double snapshot_interval);

// The user-form scene `scene` at `level`: Y (grains and walls) scaled, dt set by the rule
// (allow_unstable_dt set when that dt is above min(dt_R, dt_H), the level's measured
// margin being the reason), numerics.force_precision set, and "fidelity" naming the
// level. The scene must be valid and must not carry a "fidelity" label already (that
// scene is resolved at a level: a second one would soften its grains again); the result
// is valid (errors name `source`).
nlohmann::json apply_fidelity(const FidelityLevel& level, const nlohmann::json& scene,
                              const std::string& source);

// The scene fields a level sets, which a study at that level may not also vary.
const std::vector<std::string>& fidelity_fields();

}  // namespace study
