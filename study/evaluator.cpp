#include "study/evaluator.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <limits>

#include "engine/backends.hpp"
#include "engine/errors.hpp"
#include "study/drivers.hpp"  // describe(): a point by its parameters in messages
#include "study/hdf5_file.hpp"
#include "study/interrupt.hpp"
#include "study/scene_run.hpp"

namespace study {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

double objective_value(const RunResult& r, const std::string& objective) {
  if (r.status == RunStatus::Unstable || r.status == RunStatus::Failed) return kNaN;
  if (objective == "t90_fit") return r.mixing.fit_ok ? r.mixing.t_fit : kNaN;
  // SPEC §6: a run that never reached the level is censored and its objective is the
  // fitted extrapolation, for the raw objectives too (its status says it is censored).
  auto raw = [](const objectives::MixingTime& m) {
    return m.reached ? m.t_raw : (m.fit_ok ? m.t_fit : kNaN);
  };
  if (objective == "t90_raw") return raw(r.mixing);
  if (objective == "t95_fit") return r.mixing95.fit_ok ? r.mixing95.t_fit : kNaN;
  if (objective == "t95_raw") return raw(r.mixing95);
  if (objective == "k") return r.mixing.fit_ok ? -r.mixing.k : kNaN;
  return kNaN;
}

std::string objective_text(const std::string& objective, double value) {
  char text[96];
  if (!std::isfinite(value)) {
    // No point of a search reached a value (all unstable, say): never "k = -inf 1/s".
    std::snprintf(text, sizeof text, "no %s", objective.c_str());
  } else if (objective == "k") {
    std::snprintf(text, sizeof text, "k = %.4g 1/s", -value);
  } else {
    std::snprintf(text, sizeof text, "%s = %.4g s", objective.c_str(), value);
  }
  return text;
}

namespace {

// Removes a point's checkpoint once its result is stored, only where the file is one this
// program wrote, whole (its seal intact): a file the run could neither use nor set aside
// ("left in place", the quarantine not writable) is not the point's to delete, on this
// command's store or a later command's cache hit (a review, session 36).
void remove_served_checkpoint(const std::filesystem::path& checkpoint) {
  if (!h5::has_intact_seal(checkpoint.string())) return;
  std::error_code ec;
  std::filesystem::remove(checkpoint, ec);
}

}  // namespace

Evaluator::Evaluator(const Study& study, Runner runner)
    : study_(study), cache_(study.cache_dir), runner_(std::move(runner)) {
  if (!runner_) {
    // The backend is resolved when the first point runs, not here: a cache-only reader
    // (`report` of a CUDA study on a machine without a GPU) simulates nothing and needs none.
    runner_ = [this](const engine::Scene& scene) {
      RunOptions options;
      options.backend = engine::backend_from_name(study_.backend);
      options.cuda = cuda_;
      if (run_progress_) options.on_progress = run_progress_;
      // The point's checkpoint is always looked for: --checkpoint-every 0 writes none, but
      // continues from one an earlier run left (before, it ran the point from the start and
      // then deleted that checkpoint: a review, session 34).
      const std::filesystem::path dir = std::filesystem::path(study_.cache_dir) / "checkpoints";
      options.write_checkpoints = checkpoint_interval_ > 0.0;
      const std::string key = cache_key(scene);
      // A checkpoint never makes a point fail (the README): a directory that cannot be made
      // (a file named checkpoints, made after the command's own check) means none written.
      std::error_code made;
      if (options.write_checkpoints && !std::filesystem::create_directories(dir, made) && made) {
        options.write_checkpoints = false;
        if (!quiet_)
          std::fprintf(stderr, "cache: checkpoints of point %s cannot be written ('%s': %s); it runs without\n",
                       key.c_str(), dir.string().c_str(), made.message().c_str());
      }
      options.checkpoint_path = (dir / (key + ".h5")).string();
      options.checkpoint_interval = checkpoint_interval_;
      options.checkpoint_quarantine_dir = dir.string();
      options.on_note = [this](const std::string& note) {
        if (!quiet_) std::fprintf(stderr, "%s\n", note.c_str());
      };
      return run_scene(scene, options);
    };
  }
}

Evaluation Evaluator::evaluate(const PointRequest& p) {
  Evaluation e;
  e.request = p;
  const engine::Scene scene = scene_for_point(study_, p.values, p.seed);
  e.cache_key = cache_key(scene);
  // A corrupt cache file is bad input (unless --quarantine-corrupt): the lookup throws,
  // and the stop time is set to now, so the points of other threads (other N_b searches
  // of optimise --concurrent) start nothing more and the command ends soon with exit 2
  // (the first error is the one reported, study/drivers.cpp parallel_in_order).
  auto look_up = [&](bool read_only) {
    try {
      return cache_.lookup(scene, read_only, !quarantine_corrupt_);
    } catch (const engine::InputError&) {
      stop_at_.store(std::chrono::steady_clock::time_point::min().time_since_epoch().count(),
                     std::memory_order_relaxed);
      throw;
    }
  };
  CacheLookup found = look_up(read_only_);
  // A failure is not a result of the point: it is reported from the cache (cache-only
  // evaluations), but evaluating retries it, keeping the old record under failed/.
  if (found.kind == CacheLookup::Kind::Hit && found.result->status == RunStatus::Failed &&
      !cache_only_) {
    const std::optional<std::string> moved = cache_.set_aside_failed(scene);
    if (moved && !quiet_)
      std::fprintf(stderr, "cache: point %s had failed (%s); evaluating again, the record is in '%s'\n",
                   e.cache_key.c_str(), found.result->message.c_str(), moved->c_str());
    found = look_up(false);  // a result another process stored meanwhile is a hit
    if (found.kind == CacheLookup::Kind::Hit && found.result->status == RunStatus::Failed)
      found = CacheLookup{};  // its set-aside failed: evaluate anyway (a result then replaces it)
  }
  // Even under --quiet: a file moved out of the cache is something the user must hear of.
  if (found.kind == CacheLookup::Kind::Corrupt) {
    e.corrupt = true;
    std::fprintf(stderr, "cache: %s (%s)\n", found.message.c_str(),
                 cache_only_ ? "not evaluated: the point is missing until a study evaluates it"
                             : "evaluating again");
  }
  const std::filesystem::path checkpoint =
      std::filesystem::path(study_.cache_dir) / "checkpoints" / (e.cache_key + ".h5");
  if (found.kind == CacheLookup::Kind::Hit) {
    // A checkpoint left behind (its process stopped after storing the result) has served,
    // unless the record is a failure (a retry continues from it) or this evaluator only
    // reads the cache (`report` changes nothing in it).
    if (!read_only_ && found.result->status != RunStatus::Failed) remove_served_checkpoint(checkpoint);
    e.cache_hit = true;
    e.evaluated = true;
    e.result = *found.result;
    std::lock_guard<std::mutex> guard(mutex_);
    ++hits_;
  } else if (cache_only_) {
    e.evaluated = false;
  } else {
    if (interrupt_requested()) {
      throw Interrupted(signal_name(interrupt_signal()) + " had arrived when point " + describe(study_, p.values) +
                        " (seed " + std::to_string(p.seed) + ", key " + e.cache_key + ") was due; it was not started");
    }
    if (std::chrono::steady_clock::now().time_since_epoch().count() >=
        stop_at_.load(std::memory_order_relaxed)) {
      throw StopTimeReached("the stop time had passed when point " + describe(study_, p.values) + " (seed " +
                            std::to_string(p.seed) + ", key " + e.cache_key + ") was due; it was not started");
    }
    {
      std::lock_guard<std::mutex> guard(mutex_);
      ++misses_;
    }
    try {
      e.result = runner_(scene);
    } catch (const engine::InputError&) {
      throw;  // bad input is the user's to fix, not a failed point
    } catch (const Interrupted&) {
      throw;  // stopped by a signal, its checkpoint written: not a result of the point
    } catch (const std::exception& ex) {
      // Recorded, not lost: the failure is stored like any other result.
      e.result = RunResult{};
      e.result.status = RunStatus::Failed;
      e.result.message = ex.what();
      e.result.particle_count = scene.particles.count;
      e.result.mixing.t_raw = e.result.mixing.t_fit = kNaN;
      e.result.mixing95 = e.result.mixing;
      e.result.provenance.started_utc = e.result.provenance.finished_utc = utc_now();
      e.result.provenance.host = host_name();
    }
    if (!cache_.store(scene, e.result) && !quiet_) {
      std::fprintf(stderr, "cache: point %s failed here (%s); another process stored its record "
                   "meanwhile, which is kept\n", e.cache_key.c_str(), e.result.message.c_str());
    }
    // Stored: the point's checkpoint (if it had one) has served; the result supersedes it.
    // A failure keeps it, so that the retry continues from it instead of from the start.
    if (e.result.status != RunStatus::Failed) remove_served_checkpoint(checkpoint);
    e.evaluated = true;
  }
  e.objective = e.evaluated ? objective_value(e.result, study_.objective) : kNaN;
  std::lock_guard<std::mutex> guard(mutex_);
  history_.push_back(e);
  return e;
}

int Evaluator::hits() const {
  std::lock_guard<std::mutex> guard(mutex_);
  return hits_;
}

int Evaluator::misses() const {
  std::lock_guard<std::mutex> guard(mutex_);
  return misses_;
}

}  // namespace study
