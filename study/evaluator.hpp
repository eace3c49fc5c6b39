#pragma once
// study::Evaluator: the one way every driver (optimise, sweep, sample, report) turns a
// design point into a result. A point is looked up in the cache first; a hit costs
// nothing; a miss is simulated (or, in tests, computed by a plugged-in runner), stored
// with its status whatever it is (ok, censored, unstable, failed), and returned.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <vector>

#include "engine/scene.hpp"
#include "study/point_cache.hpp"
#include "study/run_result.hpp"
#include "study/scene_run.hpp"
#include "study/stop_time.hpp"
#include "study/study_file.hpp"

namespace study {

struct PointRequest {
  std::vector<double> values;  // one per study parameter, in the study's order
  std::uint64_t seed = 1;
  int search = -1;  // which optimisation search asked (metadata for the report, not the key)
};

struct Evaluation {
  PointRequest request;
  std::string cache_key;
  bool cache_hit = false;
  bool evaluated = false;  // false only in cache-only mode for a point not in the cache
  // Its cache file was corrupt (under --quarantine-corrupt: reported, then moved to the
  // quarantine, or left in place by a read-only evaluator; the point evaluated again
  // unless cache-only).
  bool corrupt = false;
  RunResult result;
  double objective = 0.0;  // the study's objective; NaN when the run gives none
};

// The study objective of a result: t90_fit (default), t90_raw, t95_fit, t95_raw, or k
// (maximised, so the value is -k). A raw time of a run that never reached its level is
// the fitted extrapolation (SPEC §6, censored). NaN for unstable or failed runs and for
// a fit that failed.
double objective_value(const RunResult& r, const std::string& objective);
// "t90_fit = 10.5 s", or for the objective k (minimised as -k, the value stored) "k = 1.214
// 1/s": the objective's own value and unit, for what the commands print; "no k" where
// the value is not finite.
std::string objective_text(const std::string& objective, double value);

class Evaluator {
 public:
  using Runner = std::function<RunResult(const engine::Scene&)>;

  // runner: how a miss is computed (default: study::run_scene with the study's backend).
  Evaluator(const Study& study, Runner runner = {});

  // Cache-only mode (`tumbler report`): misses are returned with evaluated = false.
  void set_cache_only(bool on) { cache_only_ = on; }
  // A command that stores nothing (report, confirm's look at the screening): with
  // set_quarantine_corrupt, a corrupt cache file is reported and left in place
  // (PointCache::lookup's read_only), so a read-only or shared cache can be read. The MPI manager, which reads back what its
  // workers stored, is cache-only but not read-only.
  void set_read_only(bool on) { read_only_ = on; }
  // A corrupt cache file: by default bad input (PointCache::lookup's stop_on_corrupt, exit
  // 2, the file untouched); on, it is moved to the quarantine (left in place when read-only)
  // and the point evaluated again (--quarantine-corrupt).
  void set_quarantine_corrupt(bool on) { quarantine_corrupt_ = on; }
  void set_quiet(bool on) { quiet_ = on; }
  // Progress within one point (settling, mixing, ETA), for the default runner.
  void set_run_progress(std::function<void(const RunProgress&)> f) { run_progress_ = std::move(f); }
  // CUDA step execution for the default runner (speed only; results are identical).
  void set_cuda_execution(const engine::CudaExecution& e) { cuda_ = e; }
  // Checkpoints of the points being simulated (study/checkpoint.hpp), for the default
  // runner: DIR/checkpoints/<key>.h5 beside the cache, written every `seconds` of wall time
  // (<= 0: none written), continued from when the point is evaluated again (also at <= 0),
  // removed once its result is stored. Default 300 s.
  void set_checkpoint_interval(double seconds) { checkpoint_interval_ = seconds; }
  // From this time on, a point that is not in the cache is not simulated: evaluate()
  // throws StopTimeReached instead (cache hits are still returned). Thread-safe, so it
  // may be moved while points run. `--stop-after` sets it.
  void set_stop_time(std::chrono::steady_clock::time_point t) {
    stop_at_.store(t.time_since_epoch().count(), std::memory_order_relaxed);
  }

  // Thread-safe: several points may be evaluated at once (concurrent simulations, each
  // with its own CUDA stream on one GPU); history() then holds them in completion order.
  Evaluation evaluate(const PointRequest& p);

  // Every evaluation made so far, in order (the history the drivers report).
  const std::vector<Evaluation>& history() const { return history_; }
  const Study& study() const { return study_; }
  int hits() const;
  int misses() const;

 private:
  const Study& study_;
  PointCache cache_;
  Runner runner_;
  bool cache_only_ = false;
  bool read_only_ = false;
  bool quarantine_corrupt_ = false;
  bool quiet_ = false;
  mutable std::mutex mutex_;  // guards the counters and the history
  int hits_ = 0, misses_ = 0;
  std::vector<Evaluation> history_;
  std::function<void(const RunProgress&)> run_progress_;
  engine::CudaExecution cuda_;
  double checkpoint_interval_ = 300.0;
  std::atomic<std::chrono::steady_clock::rep> stop_at_{
      std::chrono::steady_clock::time_point::max().time_since_epoch().count()};
};

}  // namespace study
