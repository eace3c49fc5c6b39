#pragma once
// study::RunResult: everything one evaluated scene produced. It is what `tumbler run`
// writes to DIR/result.h5 and what the point cache stores per design point.
#include <array>
#include <cstdint>
#include <limits>
#include <string>

#include "objectives/axial_transport.hpp"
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
  // How settling ended (SPEC §3: "until at rest (or a settle time)"): 1 the bed came to
  // rest, 0 settling.max_time cut it off, -1 not known (a record written before this field,
  // or a result that never settled).
  int settle_at_rest = -1;
};

// The axial transport diagnostics of the mixing phase (objectives/axial_transport.hpp),
// sampled with the Lacey index. They do not change the physics, so they are not part of
// the cache key; a record written before they existed (schema version 1) has none:
// present is false and the scalars are NaN.
struct AxialDiagnostics {
  bool present = false;
  objectives::AxialSeries series;
  std::array<objectives::DispersionFit, 2> dispersion;  // species A, B
  double convective_share = std::numeric_limits<double>::quiet_NaN();  // NaN: unknown
  double share_until = std::numeric_limits<double>::quiet_NaN();  // end of the share's period [s]
};

struct RunResult {
  std::string scene_json;   // canonical resolved scene (engine::scene_to_json, dumped)
  std::int64_t particle_count = 0;
  RunStatus status = RunStatus::Ok;
  std::string message;      // why it failed / became unstable; empty when Ok
  objectives::MixingCurve curve;
  objectives::MixingTime mixing;  // at the scene's target (default 0.9)
  objectives::MixingTime mixing95;  // at 0.95 (a configurable objective)
  AxialDiagnostics axial;
  long long neighbour_rebuilds = 0;
  double final_kinetic_energy = 0.0;
  Timings timings;
  Provenance provenance;
};

}  // namespace study
