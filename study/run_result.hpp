#pragma once
// study::RunResult: everything one evaluated scene produced. It is what `tumbler run`
// writes to DIR/result.h5 and what the point cache stores per design point.
#include <cstdint>
#include <string>

#include "objectives/mixing_time.hpp"

namespace study {

// How an evaluation ended.
enum class RunStatus {
  Ok,        // reached the stop rule (M stayed >= stop level for a revolution)
  Censored,  // hit t_max below the target: the objective is the fitted extrapolation
  Unstable,  // stopped by the run-time instability detection
  Failed,    // any other error (message kept)
};
const char* to_string(RunStatus s);

struct Provenance {
  std::string tumbler_version;
  std::string git_commit;
  int physics_version = 0;
  std::string backend;  // "cpu" or "cuda"
  std::string device;   // CPU model / threads or GPU name
  std::string host;
  std::string started_utc;   // ISO 8601
  std::string finished_utc;  // ISO 8601
};

struct Timings {
  double settle_simulated = 0.0;  // [s]
  double settle_wall = 0.0;       // [s]
  long long settle_steps = 0;
  double mixing_simulated = 0.0;  // [s]
  double mixing_wall = 0.0;       // [s]
  long long mixing_steps = 0;
  double total_wall = 0.0;        // [s]
  double particle_steps_per_second = 0.0;  // over settling + mixing
};

struct RunResult {
  std::string scene_json;   // canonical resolved scene (engine::scene_to_json, dumped)
  std::int64_t particle_count = 0;
  RunStatus status = RunStatus::Ok;
  std::string message;      // why it failed / became unstable; empty when Ok
  objectives::MixingCurve curve;
  objectives::MixingTime mixing;  // at the scene's target (default 0.9)
  objectives::MixingTime mixing95;  // at 0.95 (a configurable objective)
  long long neighbour_rebuilds = 0;
  double final_kinetic_energy = 0.0;
  Timings timings;
  Provenance provenance;
};

}  // namespace study
