#pragma once
// study::run_scene: the evaluation protocol of one scene (SPEC §3, §6): settle with the
// drum at rest, split the species, rotate while sampling the Lacey index every
// delta_t_sample, stop when M stayed >= stop_level for one revolution or at t_max, then
// compute the mixing times. Every driver (run, sweep, optimise, sample) goes through it.
#include <functional>
#include <string>

#include "engine/cuda_execution.hpp"
#include "engine/simulation.hpp"
#include "study/run_result.hpp"

namespace study {

struct RunProgress {
  std::string phase;           // "settling" or "mixing"
  double simulated_time = 0.0; // [s] within the phase
  double phase_end = 0.0;      // [s] the phase's limit (settling.max_time or t_max)
  double lacey = 0.0;          // current M (mixing)
  double steps_per_second = 0.0;
  double eta_seconds = 0.0;    // wall time left at the current rate, to the phase's limit
  long long steps = 0;
  // "settled": whether the bed came to rest, or settling stopped at settling.max_time
  // (SPEC §3 allows either: "until at rest (or a settle time)"); also recorded in the
  // result (Timings::settle_at_rest).
  bool reached_rest = false;
};

struct RunOptions {
  engine::Backend backend = engine::Backend::Cpu;
  // How the CUDA backend runs its steps (threads per particle, register budget): speed
  // only, every choice gives the same results, so it is not part of a point's cache key.
  engine::CudaExecution cuda;
  std::function<void(const RunProgress&)> on_progress;         // after every sample
  std::function<void(const engine::Snapshot&)> on_snapshot;    // every snapshot_interval
  // Checkpoints (study/checkpoint.hpp): with a path, the run continues from the checkpoint
  // there if it is one of this scene, and writes one there at the first sample after every
  // checkpoint_interval seconds of wall time (0: at every sample). Only on a backend that
  // can save its state (engine::Simulation::can_save_state) and without on_snapshot (a
  // snapshot file would not continue); otherwise the path is ignored. A file there that is
  // not a usable checkpoint goes to checkpoint_quarantine_dir/quarantine/ and on_note says so.
  // write_checkpoints false (--checkpoint-every 0): the run continues from a checkpoint at
  // the path but writes none (the one it continued from stays until the result is stored).
  // A file at the path that the run could not use and could not set aside is never
  // replaced: the run then writes none either.
  std::string checkpoint_path;
  double checkpoint_interval = 300.0;
  bool write_checkpoints = true;
  std::string checkpoint_quarantine_dir;
  std::function<void(const std::string&)> on_note;
};

// Runs the scene; an instability ends the run with status Unstable and the message (the
// curve up to that point is kept, the objectives are left unset).
RunResult run_scene(const engine::Scene& scene, const RunOptions& options);

// ISO 8601 UTC time now, and the host name: provenance.
std::string utc_now();
std::string host_name();

}  // namespace study
