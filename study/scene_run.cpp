#include "study/scene_run.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <limits>
#include <optional>

#include "engine/backends.hpp"
#include "engine/errors.hpp"
#include "engine/scene_file.hpp"
#include "engine/git_commit.hpp"
#include "engine/version.hpp"
#include "objectives/axial_transport.hpp"
#include "objectives/lacey.hpp"
#include "study/checkpoint.hpp"
#include "study/interrupt.hpp"
#include "study/mixing_stop_rule.hpp"
#include "study/point_cache.hpp"

namespace study {

namespace {
constexpr double kPi = 3.141592653589793238462643383279502884;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}
}  // namespace

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string host_name() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof buf - 1) != 0) return "unknown";
  return buf;
}

RunResult run_scene(const engine::Scene& scene, const RunOptions& options) {
  RunResult r;
  r.scene_json = canonical_scene_json(scene);
  r.particle_count = scene.particles.count;
  r.provenance.tumbler_version = engine::kVersion;
  r.provenance.git_commit = engine::kGitCommit;
  r.provenance.physics_version = engine::kPhysicsVersion;
  r.provenance.backend = engine::to_string(options.backend);
  r.provenance.host = host_name();
  r.provenance.started_utc = utc_now();
  r.curve.cell_size = scene.mixing.cell_size;
  r.curve.axial_slices = scene.mixing.axial_slices;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.mixing.t_raw = r.mixing.t_fit = nan;
  r.mixing95 = r.mixing;
  r.axial.convective_share = r.axial.share_until = nan;
  for (auto& f : r.axial.dispersion) f.D = f.D_se = f.sigma0_2 = nan;

  const auto start = Clock::now();
  auto sim = engine::make_simulation(scene, options.backend, options.cuda);
  r.provenance.device = sim->device_name();
  r.provenance.backend = sim->backend_name();
  const double dt = scene.time.dt;
  const long long sample_steps = std::llround(scene.mixing.sample_interval / dt);
  const long long snapshot_steps =
      scene.output.snapshot_interval > 0.0 ? std::llround(scene.output.snapshot_interval / dt) : 0;
  const double revolution = scene.drum.omega != 0.0 ? 2.0 * kPi / std::abs(scene.drum.omega) : 0.0;
  const double n = static_cast<double>(scene.particles.count);

  // The axial diagnostics see the same samples as the Lacey index.
  objectives::AxialTracker axial(scene.drum.length);
  std::vector<double> z;
  auto sample = [&](const engine::Snapshot& s) {
    z.resize(s.position.size());
    bool finite = true;
    for (std::size_t i = 0; i < z.size(); ++i) {
      z[i] = s.position[i].z;
      finite = finite && std::isfinite(z[i]);
    }
    // Every sample is taken right after Simulation::check_stability() (checked_sample
    // below), so a non-finite position cannot reach here from a blow-up; skipping such a
    // sample is only a guard. Ids and species are the engine's contract: a violation throws.
    if (finite) axial.add_sample(s.time, z, s.species, s.id);
    const auto m3 = objectives::lacey_index_cells(s.position, s.species, scene.drum.radius,
                                                  scene.drum.length, scene.mixing.cell_size,
                                                  scene.mixing.n_min);
    const auto mz = objectives::lacey_index_axial(s.position, s.species, scene.drum.length,
                                                  scene.mixing.axial_slices, scene.mixing.n_min);
    r.curve.time.push_back(s.time);
    r.curve.index.push_back(m3.index);
    r.curve.axial_index.push_back(mz.index);
    return m3.index;
  };

  // A checkpoint to continue from (study/checkpoint.hpp), and whether to write them.
  const bool checkpoints = !options.checkpoint_path.empty() && sim->can_save_state() && !options.on_snapshot;
  // Whether this run writes checkpoints: not where told not to (--checkpoint-every 0, which
  // still continues from one that is there), and not over a file at the path that it did
  // not use and could not set aside (a review, session 34: a foreign checkpoint "left in
  // place" was overwritten by the run's own half a second later).
  bool write_checkpoints = checkpoints && options.write_checkpoints;
  auto keep_unused_file = [&](std::string& note) {
    std::error_code ec;
    if (write_checkpoints && std::filesystem::exists(options.checkpoint_path, ec)) {
      write_checkpoints = false;
      note += "; this run writes no checkpoint, so as not to replace it";
    }
  };
  std::optional<RunCheckpoint> resumed;
  if (checkpoints) {
    std::string note;
    resumed = read_checkpoint(options.checkpoint_path, r.scene_json,
                              options.checkpoint_quarantine_dir.empty()
                                  ? std::filesystem::path(options.checkpoint_path).parent_path().string()
                                  : options.checkpoint_quarantine_dir,
                              &note);
    if (!resumed) keep_unused_file(note);
    if (!note.empty() && options.on_note) options.on_note(note);
  }
  double mixing_wall_before = 0.0;  // wall seconds of rotation in earlier processes
  double total_wall_before = 0.0;
  auto last_checkpoint = Clock::now();
  auto note = [&](const std::string& text) {
    if (options.on_note) options.on_note(text);
  };
  if (resumed) {
    // A checkpoint that reads but does not fit this simulation is set aside, and the point
    // starts from the beginning on a fresh one: a checkpoint never makes a point fail.
    try {
      sim->restore(resumed->engine);
      axial.restore(resumed->tracker);
    } catch (const std::exception& e) {
      std::string where = "left in place";
      try {
        const std::filesystem::path p(options.checkpoint_path);
        where = "moved to " + quarantine_file(options.checkpoint_quarantine_dir.empty()
                                                  ? p.parent_path().string()
                                                  : options.checkpoint_quarantine_dir,
                                              p.stem().string(), p.string());
      } catch (const std::exception&) {
      }
      std::string text = "checkpoint '" + options.checkpoint_path + "' not used (" + e.what() + "); " + where;
      keep_unused_file(text);
      note(text);
      resumed.reset();
      sim = engine::make_simulation(scene, options.backend, options.cuda);
      axial = objectives::AxialTracker(scene.drum.length);
    }
  }
  const bool resumed_from_checkpoint = resumed.has_value();

  try {
    if (resumed) {
      // Everything up to the checkpoint comes from it; the run goes on from its last sample.
      sim->restore(resumed->engine);
      const RunResult& p = resumed->partial;
      r.curve = p.curve;
      r.timings = p.timings;
      r.provenance.started_utc = p.provenance.started_utc;
      axial.restore(resumed->tracker);
      mixing_wall_before = resumed->mixing_wall;
      total_wall_before = p.timings.total_wall;
      note("continuing from checkpoint '" + options.checkpoint_path + "' at t = " +
           std::to_string(resumed->engine.time) + " s of rotation");
    } else {
    // Settling, in pieces so that progress can be shown.
    {
      const auto t0 = Clock::now();
      const engine::SettleReport settle = sim->settle([&](const engine::SettleReport& so_far) {
        // A signal while settling stops the point at once: there is no checkpoint before
        // rotation, so it starts again next time (settling is a small part of a point).
        if (const int sig = interrupt_signal()) {
          throw Interrupted(signal_name(sig) + " while settling (t = " + std::to_string(so_far.simulated_time) +
                            " s); no checkpoint before rotation, so the point will start again");
        }
        if (!options.on_progress) return;
        RunProgress p;
        p.phase = "settling";
        p.simulated_time = so_far.simulated_time;
        p.phase_end = scene.settling.max_time;
        p.steps = so_far.steps;
        p.steps_per_second = so_far.steps / std::max(1e-9, so_far.wall_seconds);
        // Not below 0: the last look may be a step past max_time's rounding ("ETA <= -0 s").
        p.eta_seconds = std::max(0.0, (scene.settling.max_time - so_far.simulated_time) / dt /
                                          std::max(1e-9, p.steps_per_second));
        options.on_progress(p);
      });
      r.timings.settle_simulated = settle.simulated_time;
      r.timings.settle_steps = settle.steps;
      r.timings.settle_wall = seconds_since(t0);
      r.timings.settle_at_rest = settle.reached_rest ? 1 : 0;
      if (options.on_progress) {
        RunProgress p;
        p.phase = "settled";
        p.reached_rest = settle.reached_rest;
        p.simulated_time = settle.simulated_time;
        p.phase_end = scene.settling.max_time;
        p.steps = settle.steps;
        p.steps_per_second = settle.steps / std::max(1e-9, r.timings.settle_wall);
        options.on_progress(p);
      }
    }
    sim->start_mixing();
    }
    const auto t_mix = Clock::now();
    const long long s_mix = resumed ? resumed->mixing_start_step : sim->step_count();
    // The rate shown is this run's: a point continued from a checkpoint has s_mix in an
    // earlier run, whose steps took none of this run's wall time (it showed 2.7x the rate).
    const long long s_this_run = sim->step_count();
    MixingStopRule stop_rule(scene.mixing.stop_level, revolution, dt, resumed ? resumed->above_since : nan);
    // The engine checks its state every diagnostics.check_interval steps, which need not
    // divide the steps between samples: check here too, so that no sample (and no status
    // Ok or Censored) is ever taken from a state that has blown up since the last check.
    auto checked_sample = [&] {
      sim->check_stability();
      return sample(sim->snapshot(false));
    };
    double m = resumed ? r.curve.index.back() : checked_sample();
    if (!resumed && options.on_snapshot && snapshot_steps > 0) options.on_snapshot(sim->snapshot(true));
    long long mixing_steps = resumed ? resumed->mixing_steps : 0;
    // The first snapshot step after the steps done (what the uninterrupted run has there).
    long long next_snapshot = snapshot_steps > 0 ? (mixing_steps / snapshot_steps + 1) * snapshot_steps : 0;
    resumed.reset();  // its arrays are not needed any more
    // Writes the point's checkpoint now (study/checkpoint.hpp); false if it could not be.
    auto save_checkpoint = [&]() -> bool {
      RunCheckpoint c;
      c.partial = r;
      c.partial.timings.mixing_wall = 0.0;
      c.partial.timings.total_wall = total_wall_before + seconds_since(start);
      c.engine = sim->state();
      c.tracker = axial.state();
      c.mixing_start_step = s_mix;
      c.mixing_steps = mixing_steps;
      c.above_since = stop_rule.above_since();
      c.mixing_wall = mixing_wall_before + seconds_since(t_mix);
      bool written = true;
      try {
        write_checkpoint(options.checkpoint_path, c);
      } catch (const std::exception& e) {
        // A full disk must not end a run of hours: the point goes on without this one.
        note("checkpoint '" + options.checkpoint_path + "' not written: " + e.what());
        written = false;
      }
      last_checkpoint = Clock::now();  // the interval runs from the end of a write
      return written;
    };
    // SIGTERM / SIGINT (study/interrupt.hpp): the run stops at a sample (at the top of the
    // loop, so a run that has just finished is not interrupted), after its checkpoint, so
    // that the next evaluation continues from here.
    auto stop_if_interrupted = [&] {
      const int sig = interrupt_signal();
      if (sig == 0) return;
      std::string where = resumed_from_checkpoint && !write_checkpoints
                              ? "it writes no checkpoint, so it will continue from the one it started from"
                              : "checkpoints are off for this run, so it will start again";
      if (write_checkpoints) {
        where = save_checkpoint() ? "its checkpoint is '" + options.checkpoint_path + "'"
                                  : "its checkpoint could not be written, so it will start again";
      }
      throw Interrupted(signal_name(sig) + " at t = " + std::to_string(sim->time()) +
                        " s of rotation; " + where);
    };
    stop_rule.observe(sim->time(), m);
    for (;;) {
      if (stop_rule.done(sim->time())) break;
      if (sim->time() >= scene.time.t_max - 0.5 * dt) break;
      stop_if_interrupted();
      // Advance to the next sample, stopping at snapshot times on the way.
      long long left = sample_steps;
      while (left > 0) {
        long long chunk = left;
        if (snapshot_steps > 0) chunk = std::min(chunk, next_snapshot - mixing_steps);
        sim->advance(chunk);
        mixing_steps += chunk;
        left -= chunk;
        if (snapshot_steps > 0 && mixing_steps == next_snapshot) {
          if (options.on_snapshot) options.on_snapshot(sim->snapshot(true));
          next_snapshot += snapshot_steps;
        }
      }
      m = checked_sample();
      stop_rule.observe(sim->time(), m);
      if (write_checkpoints && seconds_since(last_checkpoint) >= options.checkpoint_interval) {
        save_checkpoint();
      }
      if (options.on_progress) {
        const double wall = seconds_since(t_mix);
        RunProgress p;
        p.phase = "mixing";
        p.simulated_time = sim->time();
        p.phase_end = scene.time.t_max;
        p.lacey = m;
        p.steps = sim->step_count() - s_mix;
        p.steps_per_second = static_cast<double>(sim->step_count() - s_this_run) / std::max(1e-9, wall);
        p.eta_seconds =
            std::max(0.0, (scene.time.t_max - sim->time()) / dt / std::max(1e-9, p.steps_per_second));
        options.on_progress(p);
      }
    }
    r.timings.mixing_simulated = sim->time();
    r.timings.mixing_steps = sim->step_count() - s_mix;
    r.timings.mixing_wall = mixing_wall_before + seconds_since(t_mix);
    r.mixing = objectives::mixing_time(r.curve, scene.mixing.target, scene.drum.omega);
    r.mixing95 = objectives::mixing_time(r.curve, 0.95, scene.drum.omega);
    r.status = r.mixing.reached ? RunStatus::Ok : RunStatus::Censored;
    // The share sums over the mixing period: to the raw mixing time, or the whole run if
    // the target was never reached (axial_transport.hpp says why it stops there).
    r.axial.share_until = r.mixing.reached ? r.mixing.t_raw : r.curve.time.back();
    r.axial.convective_share = objectives::convective_share(axial.series(), r.axial.share_until);
    for (int sp = 0; sp < 2; ++sp)
      r.axial.dispersion[sp] = objectives::fit_dispersion(
          axial.series().time, axial.series().disp_var[sp], scene.drum.length);
    const engine::Diagnostics d = sim->diagnostics();
    r.neighbour_rebuilds = d.rebuilds;
    r.final_kinetic_energy = d.kinetic_energy;
  } catch (const engine::InstabilityError& e) {
    r.status = RunStatus::Unstable;
    r.message = e.what();
  }
  // The series up to the end (or the instability) is kept either way; an unstable run
  // keeps NaN scalars like its other objectives.
  r.axial.present = true;
  r.axial.series = axial.series();
  r.timings.total_wall = total_wall_before + seconds_since(start);
  const double steps = static_cast<double>(r.timings.settle_steps + r.timings.mixing_steps);
  r.timings.particle_steps_per_second =
      steps * n / std::max(1e-9, r.timings.settle_wall + r.timings.mixing_wall);
  r.provenance.finished_utc = utc_now();
  return r;
}

}  // namespace study
