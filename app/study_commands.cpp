// tumbler optimise | sweep | sample | report STUDY.json: the study drivers on the command
// line. Every point goes through the Evaluator and its cache, so rerunning a command after
// an interruption reuses every completed point; `report` only reads the cache.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>

#include "app/backend_option.hpp"
#include "app/commands.hpp"
#include "app/progress_printer.hpp"
#include "engine/errors.hpp"
#include "study/drivers.hpp"
#include "study/report.hpp"
#include "study/study_file.hpp"

namespace app {

namespace {

struct StudyArgs {
  std::string study;
  std::string backend;  // empty: the study's own
  std::string cache;    // empty: the study's own
  std::string out;      // empty: results/<study name>
  int threads = 0;
  int concurrent = 1;
  std::string shard;  // "I/N", or from SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT
  bool quiet = false;
  bool no_plots = false;
};

using Clock = std::chrono::steady_clock;

// One line per evaluation, with the study's ETA from the mean time of the misses so far.
class StudyProgress {
 public:
  StudyProgress(const study::Study& s, bool quiet, std::shared_ptr<ProgressPrinter> point = {})
      : s_(s), quiet_(quiet), start_(Clock::now()), point_(std::move(point)) {}
  void operator()(int index, int total, const study::Evaluation& e) {
    if (!e.cache_hit) ++misses_;
    if (quiet_) return;
    if (point_) point_->finish();
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    char eta[64] = "";
    if (total > 0 && misses_ > 0) {
      std::snprintf(eta, sizeof eta, "  study ETA <= %.0f s",
                    elapsed / misses_ * (total - index - 1));
    }
    char count[32];
    if (total > 0) {
      std::snprintf(count, sizeof count, "[%d/%d]", index + 1, total);
    } else {
      std::snprintf(count, sizeof count, "[%d]", index + 1);
    }
    // A point without an objective (unstable, failed, no fit) says so, never "nan".
    char value[64];
    if (std::isfinite(e.objective)) {
      std::snprintf(value, sizeof value, "%s = %.4g s", s_.objective.c_str(), e.objective);
    } else {
      std::snprintf(value, sizeof value, "no %s", s_.objective.c_str());
    }
    std::fprintf(stderr, "%s %s seed %llu: %s (%s, %s, %.1f s)%s\n", count,
                 study::describe(s_, e.request.values).c_str(),
                 static_cast<unsigned long long>(e.request.seed), value,
                 study::to_string(e.result.status), e.cache_hit ? "cache hit" : "evaluated",
                 e.cache_hit ? 0.0 : e.result.timings.total_wall, eta);
  }

 private:
  const study::Study& s_;
  bool quiet_;
  Clock::time_point start_;
  std::shared_ptr<ProgressPrinter> point_;
  int misses_ = 0;
};

study::Study load(const StudyArgs& a) {
  apply_threads(a.threads);
  study::Study s = study::read_study_file(a.study);
  if (!a.backend.empty()) s.backend = a.backend;
  if (!a.cache.empty()) s.cache_dir = a.cache;
  return s;
}

std::string out_dir(const StudyArgs& a, const study::Study& s) {
  return a.out.empty() ? (std::filesystem::path("results") / s.name).string() : a.out;
}

// The driver's evaluations in order, and the search each belongs to (optimise).
struct DriverRun {
  std::vector<study::Evaluation> evaluations;
  std::vector<int> search;
  study::OptimiseResult optimise;
};

// --shard I/N, else a Slurm job array's task (SLURM_ARRAY_TASK_ID counted from
// SLURM_ARRAY_TASK_MIN, SLURM_ARRAY_TASK_COUNT tasks), else none (0/1).
std::pair<int, int> shard_of_args(const StudyArgs& a) {
  std::string spec = a.shard;
  if (spec.empty()) {
    const char* id = std::getenv("SLURM_ARRAY_TASK_ID");
    const char* count = std::getenv("SLURM_ARRAY_TASK_COUNT");
    if (!id || !count) return {0, 1};
    const char* min = std::getenv("SLURM_ARRAY_TASK_MIN");
    spec = std::to_string(std::atoi(id) - (min ? std::atoi(min) : 0)) + "/" + count;
  }
  int i = -1, n = 0;
  char extra = 0;
  if (std::sscanf(spec.c_str(), "%d/%d%c", &i, &n, &extra) != 2 || n < 1 || i < 0 || i >= n) {
    throw engine::InputError("command line", "--shard",
                             "expected I/N with 0 <= I < N, got \"" + spec + "\"");
  }
  return {i, n};
}

DriverRun run_driver(const study::Study& s, study::Evaluator& ev, const study::PointReport& report,
                     int concurrent, std::pair<int, int> shard = {0, 1}) {
  DriverRun run;
  if (s.driver == study::Driver::Optimise) {
    run.optimise = study::run_optimise(s, ev, report, concurrent);
    run.evaluations = ev.history();
    for (const study::Evaluation& e : run.evaluations) run.search.push_back(e.request.search);
  } else {
    const auto all = s.driver == study::Driver::Sweep ? study::sweep_points(s) : study::sample_points(s);
    const auto points = study::shard_of(all, shard.first, shard.second);
    run.evaluations = study::evaluate_points(points, ev, report, concurrent);
    run.search.assign(run.evaluations.size(), -1);
  }
  return run;
}

void print_optimum(const study::Study& s, const study::OptimiseResult& r) {
  std::printf("best design per level:\n");
  for (const study::SearchResult& sr : r.searches) {
    std::printf("  %s  %s = %.4g s  (%d points, %s)\n", study::describe(s, sr.best_values).c_str(),
                s.objective.c_str(), sr.best_objective, sr.evaluations, sr.stop_reason.c_str());
  }
  if (r.best >= 0) {
    const study::SearchResult& b = r.searches[r.best];
    std::printf("best overall: %s  %s = %.4g s\n", study::describe(s, b.best_values).c_str(),
                s.objective.c_str(), b.best_objective);
  }
}

int make_plots(const std::string& dir, const study::Study& s) {
  const std::string script = std::string(TUMBLER_SOURCE_DIR) + "/scripts/plot_study.py";
  const std::string cmd = "/usr/bin/python3 '" + script + "' '" + dir + "' '" + s.name + "'";
  return std::system(cmd.c_str());
}

int report_files(const StudyArgs& a, const study::Study& s, const DriverRun& run) {
  const std::string dir = out_dir(a, s);
  const study::ReportFiles f = study::write_report(s, run.evaluations, run.search, dir);
  if (!a.quiet) std::fprintf(stderr, "wrote %s, %s, %s\n", f.evaluations_csv.c_str(),
                             f.evaluations_h5.c_str(), f.curves_csv.c_str());
  if (!a.no_plots && make_plots(dir, s) != 0) {
    std::fprintf(stderr, "tumbler: the plots could not be drawn (python3-matplotlib?)\n");
    return kExitFailed;
  }
  return kExitOk;
}

int run_study(const StudyArgs& a, study::Driver expected, const char* verb) {
  const study::Study s = load(a);
  if (s.driver != expected) {
    throw engine::InputError(a.study, "/driver",
                             std::string("this study's driver is not \"") + verb +
                                 "\" (run `tumbler " +
                                 (s.driver == study::Driver::Optimise ? "optimise"
                                  : s.driver == study::Driver::Sweep  ? "sweep"
                                                                      : "sample") +
                                 "` instead)");
  }
  const std::pair<int, int> shard = shard_of_args(a);
  if (shard.second > 1 && s.driver == study::Driver::Optimise) {
    throw engine::InputError("command line", "--shard",
                             "shards split sweeps and samples; an optimisation is one search per N_b");
  }
  study::Evaluator ev(s);
  ev.set_quiet(a.quiet);
  // Progress within a point only when one point runs at a time (lines would interleave).
  auto point_progress = std::make_shared<ProgressPrinter>(a.quiet || a.concurrent > 1);
  ev.set_run_progress([point_progress](const study::RunProgress& p) { (*point_progress)(p); });
  StudyProgress progress(s, a.quiet, point_progress);
  const DriverRun run = run_driver(s, ev, std::ref(progress), a.concurrent, shard);
  if (!a.quiet) {
    std::fprintf(stderr, "%zu evaluations: %d cache hits, %d evaluated (cache %s)\n",
                 run.evaluations.size(), ev.hits(), ev.misses(), s.cache_dir.c_str());
  }
  if (s.driver == study::Driver::Optimise) print_optimum(s, run.optimise);
  if (shard.second > 1) {
    // A shard's table would be partial: `tumbler report` gathers every shard's points.
    if (!a.quiet) {
      std::fprintf(stderr, "shard %d/%d done; `tumbler report %s` gathers all shards\n",
                   shard.first, shard.second, a.study.c_str());
    }
    return kExitOk;
  }
  return report_files(a, s, run);
}

int run_report(const StudyArgs& a) {
  const study::Study s = load(a);
  study::Evaluator ev(s);
  ev.set_cache_only(true);
  ev.set_quiet(a.quiet);
  const DriverRun run = run_driver(s, ev, {}, 1);
  int missing = 0;
  for (const auto& e : run.evaluations) missing += e.evaluated ? 0 : 1;
  if (!a.quiet) {
    std::fprintf(stderr, "%zu evaluations from the cache, %d not evaluated yet\n",
                 run.evaluations.size(), missing);
  }
  if (s.driver == study::Driver::Optimise && missing == 0) print_optimum(s, run.optimise);
  return report_files(a, s, run);
}

void add_common(CLI::App* cmd, StudyArgs& a) {
  cmd->add_option("study", a.study, "study file (JSON)")->required();
  cmd->add_option("--cache", a.cache, "cache directory (default: the study's, results/cache)");
  cmd->add_option("--out", a.out, "report directory (default results/<study name>)");
  cmd->add_flag("--quiet", a.quiet, "no progress on stderr");
  cmd->add_flag("--no-plots", a.no_plots, "write the tables only");
  cmd->add_option("--backend", a.backend, "cpu, cuda or auto (default: the study's)")
      ->check(CLI::IsMember({"cpu", "cuda", "auto"}));
  add_threads_option(*cmd, a.threads);
  cmd->add_option("--concurrent", a.concurrent,
                  "design points evaluated at once (separate simulations; on the CUDA backend "
                  "they share the GPU, each on its own stream); the search of each N_b is one "
                  "stream of points for optimise")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--shard", a.shard,
                  "I/N: evaluate only the points with index % N == I (sweep, sample); default "
                  "from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT when set");
}

Command add_driver(CLI::App& root, const char* verb, const char* help, study::Driver driver) {
  auto args = std::make_shared<StudyArgs>();
  CLI::App* cmd = root.add_subcommand(verb, help);
  add_common(cmd, *args);
  return [args, driver, verb] { return run_study(*args, driver, verb); };
}

}  // namespace

Command add_optimise_command(CLI::App& root) {
  return add_driver(root, "optimise", "NLopt search of the baffle design per baffle count; resumable",
                    study::Driver::Optimise);
}

Command add_sweep_command(CLI::App& root) {
  return add_driver(root, "sweep", "Full-factorial parametric table; resumable", study::Driver::Sweep);
}

Command add_sample_command(CLI::App& root) {
  return add_driver(root, "sample", "Latin hypercube / Sobol design for surrogate data; resumable",
                    study::Driver::Sample);
}

Command add_report_command(CLI::App& root) {
  auto args = std::make_shared<StudyArgs>();
  CLI::App* cmd = root.add_subcommand("report", "Tables (CSV, HDF5) and plots from the cache");
  add_common(cmd, *args);
  return [args] { return run_report(*args); };
}

}  // namespace app
