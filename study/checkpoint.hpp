#pragma once
// Checkpoints of a running point: a long evaluation (a production-fidelity base case is
// 3e7 steps) outlives a batch job's or a leased machine's time limit, and without a
// checkpoint everything it had simulated is lost with it. run_scene writes one every few
// minutes of wall time (RunOptions::checkpoint_path / checkpoint_interval) and, given the
// path of one for the same scene, continues from it instead of starting again; the
// Evaluator keeps them beside the cache (DIR/checkpoints/<key>.h5) and removes a point's
// once its result is stored. A continued run is the uninterrupted one bit for bit, as long
// as it stays stable, on the CPU backend (tests/test_checkpoint.cpp; engine::EngineState
// says why) and on the CUDA backend (CudaBackend.ContinuingFromASavedStateIsTheUninterruptedRun,
// passed on an H100 on 2026-12-15). Across backends it is not bit for bit: the file does not
// say which backend wrote it (nor do the points' cache keys), and the same device test
// bounds a CPU state continued on the device by 1e-9 relative in positions after 1,050
// steps (the other direction is not tested). Within a backend, the instability checks'
// records (energy budget, largest overlap) start again at the restore, so a run that
// blows up may be stopped at another step or with another message. The neighbour-rebuild
// count (diagnostics only) differs too: the restore builds its own list. A checkpoint
// never makes a point fail: one that cannot be written is reported and skipped, one that
// cannot be used is set aside and the point starts again.
//
// File: HDF5, written atomically (temporary, fsync, rename). The root is the point's
// RunResult so far (result_record's layout: scene JSON, physics version, the curve, the
// timings and axial series up to the checkpoint), and /checkpoint holds the rest:
//   attributes  kind "tumbler-checkpoint", step, mixing_start_step, mixing_steps,
//               rebuilds, contacts_known (int64); time, drum_angle, omega, above_since,
//               mixing_wall (double)
//   position, velocity, angular_velocity   n x 3 double, by particle id
//   radius (double), species (uint8), contacts (int64, empty if not known)
//   pair_i, pair_j (uint32), pair_h (m x 3 double)    nonzero pair histories
//   wall_i (uint32), wall_w (int64), wall_h (k x 3 double)
//   tracker_ids (uint32), tracker_species, tracker_interior (uint8), tracker_z0,
//   tracker_z_prev (double)            the AxialTracker beyond its series
// A file that is not such a checkpoint of the requested scene at the current physics
// version is not used: it is moved to DIR/quarantine/ (never deleted) and the point
// starts from the beginning.
#include <optional>
#include <string>

#include "engine/simulation.hpp"
#include "objectives/axial_transport.hpp"
#include "study/run_result.hpp"

namespace study {

struct RunCheckpoint {
  RunResult partial;  // what run_scene has gathered so far (axial.series included)
  engine::EngineState engine;
  objectives::AxialTracker::State tracker;
  long long mixing_start_step = 0;  // the engine's step count when rotation began
  long long mixing_steps = 0;       // steps of rotation so far
  double above_since = 0.0;         // mixing time since M stayed >= stop_level (NaN: not)
  double mixing_wall = 0.0;         // wall seconds of rotation so far, over every process
};

// Atomic; throws Hdf5Error / std::system_error (the temporary is removed).
void write_checkpoint(const std::string& path, const RunCheckpoint& c);

// The checkpoint at `path` if it is one of the scene with this canonical JSON at the current
// physics version; nullopt if there is no file. Any other file there is moved to
// quarantine_dir/quarantine/ and `note` says so (nullopt too).
std::optional<RunCheckpoint> read_checkpoint(const std::string& path, const std::string& scene_json,
                                             const std::string& quarantine_dir, std::string* note);

}  // namespace study
