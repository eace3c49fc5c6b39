// tumbler optimise | sweep | sample | report STUDY.json: the study drivers on the command
// line. Every point goes through the Evaluator and its cache, so rerunning a command after
// an interruption reuses every completed point; `report` only reads the cache. Started by
// an MPI launcher (mpirun -n K), the drivers run on an MPI task farm instead: rank 0 hands
// out the points (or, for optimise, the N_b searches) and writes the same report as a
// serial run (study/farm_drivers.hpp, study/mpi_task_farm.hpp).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <cerrno>
#include <charconv>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include "app/backend_option.hpp"
#include "app/commands.hpp"
#include "app/output_directory.hpp"
#include "app/progress_printer.hpp"
#include "engine/backends.hpp"
#include "engine/errors.hpp"
#include "engine/scene.hpp"
#include "study/confirm.hpp"
#include "study/drivers.hpp"
#include "study/farm_drivers.hpp"
#include "study/interrupt.hpp"
#include "study/mpi_task_farm.hpp"
#include "study/point_cache.hpp"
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
  bool quarantine_corrupt = false;  // --quarantine-corrupt: Evaluator::set_quarantine_corrupt
  engine::CudaExecution cuda;  // --lanes, --blocks-per-sm, --pooled / --no-pooled
  std::string path = "auto";   // --path: CudaExecution::path
  double stop_after = -1.0;    // --stop-after [s]; negative: never
  double checkpoint_every = 300.0;  // --checkpoint-every [s]; 0: none written (one there is still used)
};

using Clock = std::chrono::steady_clock;

// When the command began (the --stop-after clock starts here, before the study is read).
const Clock::time_point kCommandStart = Clock::now();

// What every Evaluator that simulates gets from the command line: quiet, the CUDA
// execution, --checkpoint-every and --stop-after (no point is started later than that many
// seconds after the command began; 1e9 s (32 years) or more means never: the clock's
// nanoseconds would overflow. The option refuses inf and NaN, finite_non_negative).
// The CUDA execution of the command line (--lanes, --blocks-per-sm, --pooled, --path),
// with --concurrent: the default lanes and path count every point on the card.
engine::CudaExecution cuda_execution(const StudyArgs& a) {
  engine::CudaExecution cuda = a.cuda;
  cuda.path = engine::step_path_from_name(a.path);
  cuda.concurrent_scenes = a.concurrent;
  return cuda;
}

void configure_evaluator(const StudyArgs& a, study::Evaluator& ev) {
  ev.set_quiet(a.quiet);
  ev.set_quarantine_corrupt(a.quarantine_corrupt);
  ev.set_cuda_execution(cuda_execution(a));
  ev.set_checkpoint_interval(a.checkpoint_every);
  if (a.stop_after < 0.0 || !(a.stop_after < 1e9)) return;
  ev.set_stop_time(kCommandStart +
                   std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(a.stop_after)));
}

int report_stop(const StudyArgs& a, const std::string& cache_dir, const study::StopTimeReached& e) {
  if (dynamic_cast<const study::Interrupted*>(&e)) {
    std::fprintf(stderr,
                 "tumbler: stopped by a signal: %s. The points that finished are in the cache %s, "
                 "the running ones' checkpoints in %s/checkpoints (where checkpoints are on); no "
                 "table was written. Run the same command again to continue.\n",
                 e.what(), cache_dir.c_str(), cache_dir.c_str());
    return kExitStopped;
  }
  std::fprintf(stderr,
               "tumbler: stopped by --stop-after %g s: %s. The points that finished are in the cache "
               "%s; no table was written. Run the same command again to continue.\n",
               a.stop_after, e.what(), cache_dir.c_str());
  return kExitStopped;
}

// One line per evaluation, with the study's ETA from the mean time of the misses so far.
class StudyProgress {
 public:
  StudyProgress(const study::Study& s, bool quiet, std::shared_ptr<ProgressPrinter> point = {},
                std::string prefix = {})
      : s_(s), quiet_(quiet), start_(Clock::now()), point_(std::move(point)), prefix_(std::move(prefix)) {}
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
      std::snprintf(value, sizeof value, "%s", study::objective_text(s_.objective, e.objective).c_str());
    } else {
      std::snprintf(value, sizeof value, "no %s", s_.objective.c_str());
    }
    // Why a point has no result, where it is said: before, only the table's message column
    // told an unstable or failed point's cause (a review, session 36). One write for both
    // lines, so that another thread's note cannot come between them.
    std::string cause;
    if ((e.result.status == study::RunStatus::Unstable || e.result.status == study::RunStatus::Failed) &&
        !e.result.message.empty()) {
      const std::string status = study::to_string(e.result.status);
      const std::string& why = e.result.message;  // an instability's begins "unstable: "
      cause = prefix_ + "    " + (why.rfind(status + ": ", 0) == 0 ? "" : status + ": ") + why + "\n";
    }
    std::fprintf(stderr, "%s%s %s seed %llu: %s (%s, %s, %.1f s)%s\n%s", prefix_.c_str(), count,
                 study::describe(s_, e.request.values).c_str(),
                 static_cast<unsigned long long>(e.request.seed), value,
                 study::to_string(e.result.status), e.cache_hit ? "cache hit" : "evaluated",
                 e.cache_hit ? 0.0 : e.result.timings.total_wall, eta, cause.c_str());
  }

 private:
  const study::Study& s_;
  bool quiet_;
  Clock::time_point start_;
  std::shared_ptr<ProgressPrinter> point_;
  std::string prefix_;  // "rank R: " on an MPI worker
  int misses_ = 0;
};

// What a command does with the cache: report only reads it (a read-only or shared cache
// can be reported), the others store points in it.
enum class CacheUse {
  Read,           // report: the cache must exist
  Store,          // the drivers: made where missing
  ReadThenStore,  // confirm: reads the study's own points first, so it must exist too
};

// Reads the study and checks, before anything runs, that the directories the command will
// write can be made (bad input otherwise). The report directory defaults to
// results/<name><out_suffix> (confirm writes results/<name>_confirm).
study::Study load(const StudyArgs& a, CacheUse cache_use, const std::string& out_suffix = "") {
  apply_threads(a.threads);
  study::Study s = study::read_study_file(a.study);
  if (!a.backend.empty()) s.backend = a.backend;
  if (!a.cache.empty()) s.cache_dir = a.cache;
  const bool default_cache = a.cache.empty() && s.cache_dir == study::Study{}.cache_dir;
  const std::string cache_source = a.cache.empty() ? s.file : "command line";
  const std::string cache_field =
      !a.cache.empty() ? "--cache" : default_cache ? "/cache_dir (not set: the default)" : "/cache_dir";
  if (cache_use != CacheUse::Read) {
    check_output_directory(s.cache_dir, cache_source, cache_field);
    // Its checkpoints/ directory too: a file there made every point fail (exit 0, the
    // cause only in the records; a review, session 36). Refused under --checkpoint-every 0
    // as well: such a run still looks for checkpoints there, and the next run would not.
    const std::filesystem::path checkpoints = std::filesystem::path(s.cache_dir) / "checkpoints";
    std::error_code ec;
    if (std::filesystem::exists(std::filesystem::symlink_status(checkpoints, ec)) &&
        !std::filesystem::is_directory(checkpoints, ec)) {
      throw engine::InputError(cache_source, cache_field,
                               "expected '" + checkpoints.string() +
                                   "' to be a directory (the checkpoints of points being simulated go there), "
                                   "found something else: move it away; nothing was written");
    }
  }
  if (cache_use != CacheUse::Store) {
    if (!std::filesystem::exists(s.cache_dir)) {
      // Most likely a mistyped --cache or cache_dir; a report of it would list every point
      // as not evaluated, and replace a real report at the same --out (confirm would say
      // no design was in the cache "yet").
      throw engine::InputError(cache_source, cache_field,
                               "expected an existing cache directory: '" + s.cache_dir +
                                   "' does not exist, so no point of this study was evaluated there "
                                   "(run the study first, or check the directory); nothing was written");
    } else if (!std::filesystem::is_directory(s.cache_dir)) {
      throw engine::InputError(cache_source, cache_field, "expected the cache directory, found a file: '" + s.cache_dir + "'");
    }
  }
  const std::string out = a.out.empty() ? (std::filesystem::path("results") / (s.name + out_suffix)).string() : a.out;
  const std::string out_source = a.out.empty() ? s.file : "command line";
  const std::string out_field = a.out.empty() ? "/name" : "--out";
  check_output_directory(out, out_source, out_field);
  // The reports (evaluations.h5 among them) would sit among the records, where a look over
  // the cache's files takes them for entries with bad names; one directory for both is
  // most likely a slip (a study named "cache" reports to results/cache, the default cache).
  const auto same_place = [](const std::string& x) {
    std::error_code ec;
    const std::filesystem::path p = std::filesystem::weakly_canonical(std::filesystem::absolute(x), ec);
    std::filesystem::path n = (ec ? std::filesystem::absolute(x) : p).lexically_normal();
    // "dir/" of a directory not made yet keeps an empty last element ("dir/" != "dir").
    if (n.filename().empty()) n = n.parent_path();
    return n;
  };
  if (same_place(out) == same_place(s.cache_dir)) {
    throw engine::InputError(out_source, out_field,
                             "expected a report directory other than the cache directory '" + s.cache_dir +
                                 "': the reports would be written among the cache's records (" +
                                 (a.out.empty() ? "give --out" : "give another --out") + ")");
  }
  // Only once every input is known good does the cache change: orphans of writers killed
  // mid-write (study::PointCache::remove_stale_temporaries). Before, a command then
  // refused with exit 2 had already removed them (a review, session 36).
  if (cache_use != CacheUse::Read) {
    for (const std::string& f : study::PointCache(s.cache_dir).remove_stale_temporaries()) {
      if (!a.quiet) std::fprintf(stderr, "cache: removed '%s', a temporary over an hour old (its writer died)\n", f.c_str());
    }
  }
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
// An optimisation is not split (one search per N_b): it takes no shard from a job array,
// so that an array job may run one optimisation per task (an explicit --shard is refused).
std::pair<int, int> shard_of_args(const StudyArgs& a, bool takes_array_task) {
  std::string spec = a.shard;
  const bool from_slurm = spec.empty();
  if (from_slurm) {
    const char* id = std::getenv("SLURM_ARRAY_TASK_ID");
    const char* count = std::getenv("SLURM_ARRAY_TASK_COUNT");
    if (!id || !count || !takes_array_task) return {0, 1};
    const char* min = std::getenv("SLURM_ARRAY_TASK_MIN");
    // Whole numbers, or bad input: atoi read "x" as 0 and "1x" as 1, so a mistyped array
    // ran the same shard in every task, silently.
    auto whole = [](const char* name, const char* text) {
      long long v = 0;
      const char* end = text + std::strlen(text);
      const auto [ptr, ec] = std::from_chars(text, end, v);
      if (ec != std::errc() || ptr != end || end == text || v < 0 || v > 1000000000LL) {
        throw engine::InputError("environment", name,
                                 std::string("expected a whole number >= 0 (a Slurm job array's task), found \"") +
                                     text + "\"; give --shard I/N to override it");
      }
      return v;
    };
    const long long task = whole("SLURM_ARRAY_TASK_ID", id) - (min ? whole("SLURM_ARRAY_TASK_MIN", min) : 0);
    spec = std::to_string(task) + "/" + std::to_string(whole("SLURM_ARRAY_TASK_COUNT", count));
  }
  int i = -1, n = 0;
  char extra = 0;
  if (std::sscanf(spec.c_str(), "%d/%d%c", &i, &n, &extra) != 2 || n < 1 || i < 0 || i >= n) {
    if (from_slurm) {
      throw engine::InputError("environment", "SLURM_ARRAY_TASK_ID",
                               "expected a job array's task (SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN "
                               "from 0 to SLURM_ARRAY_TASK_COUNT - 1), got the shard \"" + spec +
                                   "\"; give --shard I/N to override it");
    }
    throw engine::InputError("command line", "--shard",
                             "expected I/N with 0 <= I < N, got \"" + spec + "\"");
  }
  return {i, n};
}

// The points of a sweep or sample (this shard's), in the order of the report.
std::vector<study::PointRequest> points_of(const study::Study& s, std::pair<int, int> shard) {
  if (s.driver == study::Driver::Optimise) return {};
  const auto all = s.driver == study::Driver::Sweep ? study::sweep_points(s) : study::sample_points(s);
  return study::shard_of(all, shard.first, shard.second);
}

DriverRun run_driver(const study::Study& s, study::Evaluator& ev, const study::PointReport& report,
                     int concurrent, const std::vector<study::PointRequest>& points) {
  DriverRun run;
  if (s.driver == study::Driver::Optimise) {
    run.optimise = study::run_optimise(s, ev, report, concurrent);
    run.evaluations = run.optimise.evaluations;  // the serial order, whatever --concurrent
  } else {
    run.evaluations = study::evaluate_points(points, ev, report, concurrent);
  }
  for (const study::Evaluation& e : run.evaluations) run.search.push_back(e.request.search);
  return run;
}

// ", censored: 2 of 3 seeds fitted past t_max" where the best point's runs never reached
// the target (its objective is then an extrapolation), else nothing.
std::string censored_mark(int censored, int seeds) {
  if (censored == 0) return "";
  return "  [censored: " + std::to_string(censored) + " of " + std::to_string(seeds) +
         (seeds == 1 ? " seed" : " seeds") + " never reached the target, fitted past t_max]";
}
std::string censored_note(const study::Study& s, const study::SearchResult& sr) {
  return censored_mark(sr.best_censored, s.replicates);
}

void print_optimum(const study::Study& s, const study::OptimiseResult& r) {
  std::printf("best design per level:\n");
  for (const study::SearchResult& sr : r.searches) {
    std::printf("  %s  %s  (%d points, %s)%s\n", study::describe(s, sr.best_values).c_str(),
                study::objective_text(s.objective, sr.best_objective).c_str(), sr.evaluations,
                sr.stop_reason.c_str(), censored_note(s, sr).c_str());
  }
  if (r.best >= 0) {
    const study::SearchResult& b = r.searches[r.best];
    std::printf("best overall: %s  %s%s\n", study::describe(s, b.best_values).c_str(),
                study::objective_text(s.objective, b.best_objective).c_str(), censored_note(s, b).c_str());
  }
}

// Runs scripts/plot_study.py on the report in `dir`. The arguments go to the interpreter
// as they are (posix_spawn, no shell): a study name or --out path holding a quote or a
// `$(...)` is a name, never a command. Returns "" when the plots were drawn, else why not.
std::string make_plots(const std::string& dir, const study::Study& s, bool quiet) {
  const std::string python = "/usr/bin/python3";
  const std::string script = std::string(TUMBLER_SOURCE_DIR) + "/scripts/plot_study.py";
  std::vector<std::string> args{python, script};
  if (quiet) args.push_back("--quiet");
  args.push_back(dir);
  args.push_back(s.name);
  std::vector<char*> argv;
  for (std::string& x : args) argv.push_back(x.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (const int rc = posix_spawn(&pid, python.c_str(), nullptr, nullptr, argv.data(), environ); rc != 0) {
    return "could not start " + python + ": " + std::strerror(rc) + " (python3-matplotlib, scripts/setup.sh)";
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) return std::string("lost the plot script: ") + std::strerror(errno);
  }
  if (WIFSIGNALED(status)) return std::string("the plot script was stopped by ") + strsignal(WTERMSIG(status));
  if (WEXITSTATUS(status) != 0) {
    return "the plot script failed with exit status " + std::to_string(WEXITSTATUS(status)) +
           " (its message above; python3-matplotlib missing?)";
  }
  return "";
}

int report_files(const StudyArgs& a, const study::Study& s, const DriverRun& run) {
  const std::string dir = out_dir(a, s);
  const study::ReportFiles f = study::write_report(s, run.evaluations, run.search, dir);
  if (!a.quiet) std::fprintf(stderr, "wrote %s, %s, %s\n", f.evaluations_csv.c_str(),
                             f.evaluations_h5.c_str(), f.curves_csv.c_str());
  if (!a.no_plots) {
    const std::string why = make_plots(dir, s, a.quiet);
    if (!why.empty()) {
      std::fprintf(stderr, "tumbler: the tables are written, the plots not: %s\n", why.c_str());
      // Ctrl-C reaches the script too: the command was interrupted, not the plots broken.
      return study::interrupt_requested() ? kExitStopped : kExitFailed;
    }
  }
  return kExitOk;
}

// Everything a study command settles before it evaluates anything: bad input throws here.
struct StudySetup {
  study::Study study;
  std::pair<int, int> shard{0, 1};
  std::vector<study::PointRequest> points;  // sweep, sample: this shard's, in report order
};

StudySetup setup_study(const StudyArgs& a, study::Driver expected, const char* verb) {
  check_cuda_options(cuda_execution(a));
  StudySetup st;
  st.study = load(a, CacheUse::Store);
  const study::Study& s = st.study;
  if (s.driver != expected) {
    throw engine::InputError(a.study, "/driver",
                             std::string("this study's driver is not \"") + verb +
                                 "\" (run `tumbler " +
                                 (s.driver == study::Driver::Optimise ? "optimise"
                                  : s.driver == study::Driver::Sweep  ? "sweep"
                                                                      : "sample") +
                                 "` instead)");
  }
  // optimise has no --shard option (add_common) and takes none from a job array.
  st.shard = shard_of_args(a, s.driver != study::Driver::Optimise);
  st.points = points_of(s, st.shard);
  return st;
}

// The summary, the optimum and the report, from a serial run or rank 0 of an MPI run.
int finish_study(const StudyArgs& a, const StudySetup& st, const DriverRun& run) {
  const study::Study& s = st.study;
  if (!a.quiet) {
    int hits = 0;
    for (const study::Evaluation& e : run.evaluations) hits += e.cache_hit ? 1 : 0;
    std::fprintf(stderr, "%zu evaluation%s: %d cache hit%s, %zu evaluated (cache %s)\n", run.evaluations.size(),
                 run.evaluations.size() == 1 ? "" : "s", hits, hits == 1 ? "" : "s",
                 run.evaluations.size() - hits, s.cache_dir.c_str());
  }
  if (s.driver == study::Driver::Optimise) print_optimum(s, run.optimise);
  if (st.shard.second > 1) {
    // A shard's table would be partial: `tumbler report` gathers every shard's points.
    if (!a.quiet) {
      // The command as it must be typed: the cache and output directory given on this
      // command line too.
      const std::string cache = a.cache.empty() ? "" : " --cache '" + a.cache + "'";
      const std::string out = a.out.empty() ? "" : " --out '" + a.out + "'";
      std::fprintf(stderr, "shard %d/%d done; `tumbler report %s%s%s` gathers all shards\n",
                   st.shard.first, st.shard.second, a.study.c_str(), cache.c_str(), out.c_str());
    }
    return kExitOk;
  }
  return report_files(a, s, run);
}

// A study at a fidelity level runs at the time step the level sets, which may lie above
// min(dt_R, dt_H) (screening: 1.6 dt_H; study/fidelity_levels.cpp): choosing the level is
// the explicit request SPEC §4 asks for, and this line makes it visible before any point
// runs, with the base scene's criteria (a parameter such as the grain size moves them).
void print_fidelity_step(const study::Study& s) {
  if (s.fidelity.empty()) return;
  const engine::Scene base = study::base_scene_of(s);
  const engine::TimeStepCriteria c = engine::time_step_criteria(base);
  std::fprintf(stderr, "fidelity %s: dt = %g s, %.3g dt_H (base scene: dt_H = %g s, dt_R = %g s)%s\n",
               s.fidelity.c_str(), base.time.dt, base.time.dt / c.hertz, c.hertz, c.rayleigh,
               base.time.dt > c.limit() ? "; above min(dt_R, dt_H), as the level allows" : "");
}

// Where the study's backend was chosen: --backend, else the study file's /backend. Returns
// what it is, in words: "auto" says what it became and, for the CPU, why (a study sized
// for a GPU would otherwise run for days on the CPU without a word; a review, session 37).
std::string check_study_backend(const StudyArgs& a, const study::Study& s) {
  const engine::Backend b =
      a.backend.empty() ? resolve_backend(s.backend, s.file, "/backend") : resolve_backend(s.backend);
  std::string text = "backend " + s.backend;
  if (s.backend == "auto") {
    text += std::string(" -> ") + engine::to_string(b);
    std::string why;
    if (b == engine::Backend::Cpu && !engine::cuda_backend_available(&why)) text += " (no usable CUDA device: " + why + ")";
  }
  return text;
}

// The line a study command starts with: the study, its backend and cache.
void print_study_start(const study::Study& s, const std::string& backend) {
  std::fprintf(stderr, "%s: %s; cache %s\n", s.name.c_str(), backend.c_str(), s.cache_dir.c_str());
}

int run_study_serial(const StudyArgs& a, const StudySetup& st) {
  const study::Study& s = st.study;
  const std::string backend = check_study_backend(a, s);  // bad input (exit 2) before the evaluator or any output
  if (!a.quiet) print_study_start(s, backend);
  if (!a.quiet) print_fidelity_step(s);
  study::Evaluator ev(s);
  configure_evaluator(a, ev);
  // Progress within a point only when one point runs at a time (lines would interleave).
  auto point_progress = std::make_shared<ProgressPrinter>(a.quiet || a.concurrent > 1);
  ev.set_run_progress([point_progress](const study::RunProgress& p) { (*point_progress)(p); });
  StudyProgress progress(s, a.quiet, point_progress);
  const DriverRun run = run_driver(s, ev, std::ref(progress), a.concurrent, st.points);
  return finish_study(a, st, run);
}

// Each rank read the study itself. Rank 0 hears how every rank fared and decides for all,
// so that a study only some ranks could read (another working directory, a node without
// a GPU for backend cuda) stops the whole job with one message instead of leaving rank 0
// waiting for workers that gave up. Returns true on every rank to go on; rank 0 throws
// the first failure (its own, else the lowest rank's), a worker returns false.
bool agree_on_setup(const study::mpi::Session& session, const study::Study* s, std::exception_ptr failure) {
  using nlohmann::json;
  json mine;
  if (failure) {
    try {
      std::rethrow_exception(failure);
    } catch (const engine::InputError& e) {
      mine = {{"input_error", {e.file(), e.json_path(), e.message()}}};
    } catch (const std::exception& e) {
      mine = {{"error", e.what()}};
    }
  } else {
    mine = {{"fingerprint", study::study_fingerprint(*s)}};
  }
  const std::vector<std::string> all = session.gather(mine.dump());
  if (session.world().rank != 0) return session.broadcast(false);
  std::exception_ptr verdict = failure;
  for (std::size_t r = 1; r < all.size() && !verdict; ++r) {
    const json j = json::parse(all[r]);
    const std::string rank = "rank " + std::to_string(r) + ": ";
    if (j.contains("input_error")) {
      const json& e = j.at("input_error");
      verdict = std::make_exception_ptr(engine::InputError(
          e.at(0).get<std::string>(), e.at(1).get<std::string>(), rank + e.at(2).get<std::string>()));
    } else if (j.contains("error")) {
      verdict = std::make_exception_ptr(std::runtime_error(rank + j.at("error").get<std::string>()));
    } else if (j.at("fingerprint") != mine.at("fingerprint")) {
      verdict = std::make_exception_ptr(engine::InputError(
          s->file, "", rank + "read another study (fingerprint " + j.at("fingerprint").get<std::string>() +
                           ", rank 0 read " + mine.at("fingerprint").get<std::string>() +
                           "): every rank must read the same files from the same working directory"));
    }
  }
  session.broadcast(!verdict);
  if (verdict) std::rethrow_exception(verdict);
  return true;
}

int run_farm(const StudyArgs& a, const StudySetup& st, study::Evaluator* worker, study::TaskFarm& farm,
             const study::mpi::World& w);

// Under mpirun: rank 0 manages (hands out the points, or the N_b searches of optimise, and
// writes the report), ranks 1.. evaluate; see study/mpi_task_farm.hpp for the choices.
int run_study_distributed(const StudyArgs& a, study::Driver expected, const char* verb) {
  study::mpi::Session session;
  const study::mpi::World& w = session.world();
  const bool manager = w.rank == 0;
  std::optional<StudySetup> st;
  std::optional<study::Evaluator> ev;  // a worker's; rank 0 only reads the cache
  std::exception_ptr failure;
  try {
    st.emplace(setup_study(a, expected, verb));
  } catch (...) {
    failure = std::current_exception();
  }
  const bool wants_cuda = st && st->study.backend != "cpu";
  if (w.size == 1) {  // a launcher's world of one: the serial run
    if (failure) std::rethrow_exception(failure);
    try {
      return run_study_serial(a, *st);
    } catch (const study::StopTimeReached& e) {
      return report_stop(a, st->study.cache_dir, e);
    }
  }
  std::string where = "CPU", backend;
  if (st && !manager) {
    try {
      // One GPU per worker, chosen by its rank on the node (engine/backends.hpp); the
      // farm repeats the choice on each task's thread, where the simulations are made.
      if (wants_cuda) {
        const int device = engine::select_cuda_device_for_local_rank(w.local_rank);
        if (device >= 0) where = "CUDA device " + std::to_string(device);
      }
      // backend cuda without a device: exit 2, before any work; "auto" says what it became
      // on this rank's line below.
      backend = check_study_backend(a, st->study);
      ev.emplace(st->study);
      configure_evaluator(a, *ev);  // --stop-after by each worker's clock; the ranks start together
    } catch (...) {
      failure = std::current_exception();
    }
  }
  if (!agree_on_setup(session, st ? &st->study : nullptr, failure)) return kExitOk;
  const study::Study& s = st->study;
  if (!a.quiet) {
    if (manager) {
      std::fprintf(stderr, "MPI: %d ranks; rank 0 (%s) hands out the work, %d workers x %d at once; cache %s\n",
                   w.size, w.host.c_str(), w.size - 1, a.concurrent, s.cache_dir.c_str());
      print_fidelity_step(s);
    } else {
      std::fprintf(stderr, "MPI: rank %d on %s (local rank %d): %s; %s\n", w.rank, w.host.c_str(),
                   w.local_rank, where.c_str(), backend.c_str());
    }
  }
  const int threads = a.threads, local_rank = w.local_rank;
  study::mpi::MpiTaskFarm farm(session, a.concurrent, [threads, wants_cuda, local_rank] {
    apply_threads(threads);  // OpenMP's thread count is a per-thread setting
    if (wants_cuda) engine::select_cuda_device_for_local_rank(local_rank);
  });
  study::Evaluator* worker = ev ? &*ev : nullptr;
  try {
    return run_farm(a, *st, worker, farm, w);
  } catch (const study::StopTimeReached& e) {
    // Rank 0's farm stopped handing out work once a worker met its stop time.
    return report_stop(a, s.cache_dir, e);
  }
}

// The driver on the farm; rank 0 then writes the report.
int run_farm(const StudyArgs& a, const StudySetup& st, study::Evaluator* worker, study::TaskFarm& farm,
             const study::mpi::World& w) {
  const study::Study& s = st.study;
  const bool manager = w.rank == 0;
  DriverRun run;
  if (s.driver == study::Driver::Optimise) {
    // The searches report from the workers as they go; rank 0 says when each one ends.
    StudyProgress progress(s, a.quiet, {}, "rank " + std::to_string(w.rank) + ": ");
    const std::size_t searches = study::optimise_levels(s).size();
    std::size_t ended = 0;
    study::FarmOptimise fo = study::run_optimise_on_farm(
        s, worker, std::ref(progress), farm, [&](const study::SearchResult& sr, int from) {
          ++ended;
          if (a.quiet) return;
          std::fprintf(stderr, "search %zu/%zu ended on rank %d: best %s  %s (%d points, %s)\n",
                       ended, searches, from, study::describe(s, sr.best_values).c_str(),
                       study::objective_text(s.objective, sr.best_objective).c_str(), sr.evaluations,
                       sr.stop_reason.c_str());
        });
    run.optimise = std::move(fo.result);
    run.evaluations = std::move(fo.history);
  } else {
    StudyProgress progress(s, a.quiet);
    run.evaluations = study::evaluate_points_on_farm(s, st.points, worker, std::ref(progress), farm);
  }
  if (!manager) return kExitOk;
  for (const study::Evaluation& e : run.evaluations) run.search.push_back(e.request.search);
  return finish_study(a, st, run);
}

int run_study(const StudyArgs& a, study::Driver expected, const char* verb) {
  // A launcher's ranks join the MPI run (a build without MPI never gets here under a
  // launcher of several ranks: main refuses it first, app/mpi_launch_check.cpp).
  if (study::mpi::built_with_mpi() && study::mpi::launch_from_environment().under_launcher) {
    return run_study_distributed(a, expected, verb);
  }
  const StudySetup st = setup_study(a, expected, verb);
  try {
    return run_study_serial(a, st);
  } catch (const study::StopTimeReached& e) {
    return report_stop(a, st.study.cache_dir, e);
  }
}

int run_report(const StudyArgs& a) {
  const study::Study s = load(a, CacheUse::Read);  // a missing cache directory: exit 2
  study::Evaluator ev(s);
  ev.set_cache_only(true);
  ev.set_read_only(true);
  ev.set_quarantine_corrupt(a.quarantine_corrupt);
  ev.set_quiet(a.quiet);
  const DriverRun run = run_driver(s, ev, {}, 1, points_of(s, {0, 1}));
  int missing = 0;
  for (const auto& e : run.evaluations) missing += e.evaluated ? 0 : 1;
  if (!a.quiet) {
    std::fprintf(stderr, "%zu of %zu evaluations from the cache, %d not evaluated yet\n",
                 run.evaluations.size() - static_cast<std::size_t>(missing), run.evaluations.size(),
                 missing);
  }
  if (s.driver == study::Driver::Optimise && missing == 0) print_optimum(s, run.optimise);
  return report_files(a, s, run);
}

struct ConfirmArgs {
  StudyArgs study;
  int best = 1;
  std::string fidelity = "production";
  int replicates = 3;
};

void print_designs(const char* what, const study::Study& s, const std::vector<study::DesignSummary>& ds) {
  std::fprintf(stderr, "%s:\n", what);
  for (const study::DesignSummary& d : ds) {
    // Marked as optimise marks its best (censored_mark), so the same design reads the same.
    std::fprintf(stderr, "  %s  %s (mean of %d seed%s)%s\n", study::describe(s, d.values).c_str(),
                 study::objective_text(s.objective, d.mean).c_str(), d.finite, d.finite == 1 ? "" : "s",
                 censored_mark(d.censored, d.finite).c_str());
  }
}

// The K best designs of a study, from the cache, evaluated again at another fidelity with
// R seeds (study/confirm.hpp), on this process (several points at once with --concurrent).
int run_confirm(const ConfirmArgs& c) {
  const StudyArgs& a = c.study;
  check_cuda_options(cuda_execution(a));
  const study::Study s = load(a, CacheUse::ReadThenStore, "_confirm");
  // The level and the study's parameters are checked before the cache is even opened.
  study::check_confirmation(s, c.fidelity);
  const std::string backend = check_study_backend(a, s);  // backend cuda without a device: exit 2, before any work
  if (!a.quiet) print_study_start(s, backend);
  study::Evaluator reader(s);
  reader.set_cache_only(true);
  reader.set_read_only(true);
  reader.set_quarantine_corrupt(a.quarantine_corrupt);
  reader.set_quiet(true);
  const DriverRun screened = run_driver(s, reader, {}, 1, points_of(s, {0, 1}));
  // Ranked without a corrupt record, the screening could name another design as the best
  // and confirm that one (--quarantine-corrupt only reports them here: this look at the
  // cache only reads it). The study itself moves them aside and evaluates them again.
  std::vector<std::string> corrupt;
  for (const study::Evaluation& e : screened.evaluations) {
    if (e.corrupt) corrupt.push_back((std::filesystem::path(s.cache_dir) / (e.cache_key + ".h5")).string());
  }
  if (!corrupt.empty()) {
    throw engine::InputError(
        corrupt.front(), "",
        "expected a valid cache record: " + std::to_string(corrupt.size()) +
            " of the screening's records are corrupt (reported above, left in place), and ranking "
            "the designs without them could confirm another design than the best; run the study "
            "with --quarantine-corrupt (it moves them to the quarantine and evaluates their points "
            "again), then confirm");
  }
  const std::vector<study::DesignSummary> best = study::best_designs(screened.evaluations, c.best);
  if (best.empty()) {
    throw engine::InputError(s.file, "", "no design of this study has a " + s.objective +
                                             " in the cache " + s.cache_dir +
                                             " yet: run the study first, then confirm its best");
  }
  const study::Study cs = study::confirmation_study(s, best, c.fidelity, c.replicates);
  // Fewer ranked designs than --best asked for is not an error (the study may still be
  // running), but the user should not read the shorter table as the whole request.
  if (!a.quiet && best.size() < static_cast<std::size_t>(c.best)) {
    std::fprintf(stderr, "note: --best %d asked for %d designs; the cache '%s' ranks %zu by %s: confirming %s\n",
                 c.best, c.best, s.cache_dir.c_str(), best.size(), s.objective.c_str(),
                 best.size() == 1 ? "that one" : "those");
  }
  if (!a.quiet) print_designs(("the best of " + s.name + " (" + (s.fidelity.empty() ? "as given" : s.fidelity) +
                               "), to confirm at " + cs.fidelity).c_str(), s, best);
  if (!a.quiet) print_fidelity_step(cs);
  StudyArgs ca = a;
  ca.out = a.out.empty() ? (std::filesystem::path("results") / cs.name).string() : a.out;
  StudySetup st;
  st.study = cs;
  st.points = study::sweep_points(cs);
  study::Evaluator ev(st.study);
  configure_evaluator(a, ev);
  auto point_progress = std::make_shared<ProgressPrinter>(a.quiet || a.concurrent > 1);
  ev.set_run_progress([point_progress](const study::RunProgress& p) { (*point_progress)(p); });
  StudyProgress progress(st.study, a.quiet, point_progress);
  DriverRun run;
  try {
    run = run_driver(st.study, ev, std::ref(progress), a.concurrent, st.points);
  } catch (const study::StopTimeReached& e) {
    return report_stop(a, cs.cache_dir, e);
  }
  const int code = finish_study(ca, st, run);
  const std::vector<study::DesignSummary> confirmed = study::summarise_designs(run.evaluations);
  const std::string table = study::write_confirmation_table(s, best, confirmed, cs.fidelity, ca.out);
  if (!a.quiet) {
    print_designs(("confirmed at " + cs.fidelity).c_str(), cs, confirmed);
    std::fprintf(stderr, "wrote %s\n", table.c_str());
  }
  return code;
}

// What every study command takes, report included: the study, where its cache and report
// go, and how much it prints and plots.
void add_study_files(CLI::App* cmd, StudyArgs& a, const char* out_default = "results/<study name>") {
  cmd->add_option("study", a.study, "study file (JSON)")->required();
  cmd->add_option("--cache", a.cache, "cache directory (default: the study's, results/cache)")->check(non_empty_path());
  cmd->add_option("--out", a.out, std::string("report directory (default ") + out_default + ")")->check(non_empty_path());
  cmd->add_flag("--quiet", a.quiet, "no progress on stderr");
  cmd->add_flag("--no-plots", a.no_plots, "write the tables only");
  cmd->add_flag("--quarantine-corrupt", a.quarantine_corrupt,
                "a corrupt cache file is moved to CACHE/quarantine/ and its point evaluated again "
                "(report: listed as missing, the file left in place); default: stop, exit 2, "
                "naming the file and leaving it untouched");
}

// The commands that simulate: the files, then how and where the points run. confirm has
// its own default report directory. Only sweep and sample take shards (--shard): confirm
// evaluates its designs in one process, and an optimisation is one search per N_b (its
// --help listed --shard, which it then refused; a review, session 37).
enum class StudyCommand { Confirm, Optimise, Sharded };
void add_common(CLI::App* cmd, StudyArgs& a, StudyCommand which) {
  const bool confirm = which == StudyCommand::Confirm;
  add_study_files(cmd, a, confirm ? "results/<study name>_confirm" : "results/<study name>");
  cmd->add_option("--backend", a.backend, "cpu, cuda or auto (default: the study's)")
      ->check(CLI::IsMember({"cpu", "cuda", "auto"}));
  add_threads_option(*cmd, a.threads);
  cmd->add_option("--concurrent", a.concurrent,
                  "design points evaluated at once (separate simulations; on the CUDA backend "
                  "they share the GPU, each on its own stream); the search of each N_b is one "
                  "stream of points for optimise (whose searches still running take over the "
                  "--threads of those that ended); under mpirun, per worker rank; at most 1024")
      ->transform(whole_number(1, kMaxConcurrent));
  cmd->add_option("--lanes", a.cuda.threads_per_particle,
                  "CUDA threads per particle (1, 2, 4, 8; default: by the particles of all "
                  "--concurrent points together, engine/cuda_execution.hpp threads_per_particle)")
      ->check(CLI::IsMember({0, 1, 2, 4, 8}));
  cmd->add_option("--blocks-per-sm", a.cuda.blocks_per_sm,
                  "CUDA step kernel's register budget in resident blocks per SM (4, 6, 8; "
                  "default 4; 6 and 8 with 1 or 4 lanes)")
      ->check(CLI::IsMember({0, 4, 6, 8}));
  cmd->add_option("--path", a.path,
                  "CUDA step path: auto (default: persistent for one point at a time of at most 2e5 "
                  "particles, else graph), graph, persistent or plain; the same results")
      ->check(CLI::IsMember({"auto", "graph", "persistent", "plain"}));
  add_pooling_options(*cmd, a.cuda.pooling);
  if (which != StudyCommand::Sharded) return;
  cmd->add_option("--shard", a.shard,
                  "I/N: evaluate only the points with index % N == I (sweep, sample); default "
                  "from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT when set");
}

// sweep, sample, optimise and confirm (not report, which simulates nothing).
void add_stop_after(CLI::App* cmd, StudyArgs& a) {
  cmd->add_option("--checkpoint-every", a.checkpoint_every,
                  "checkpoint a point being simulated every SECONDS of wall time (default 300; 0: "
                  "none written, an existing one still continued from): a run stopped or killed continues from it when evaluated again "
                  "(CPU and CUDA backends; CACHE/checkpoints/, in the cache directory)")
      ->check(finite_non_negative());
  cmd->add_option("--stop-after", a.stop_after,
                  "start no new point after SECONDS of wall time (points running then finish and "
                  "are cached); exit 4 if any point was left, run the same command again to continue")
      ->check(finite_non_negative());
}

Command add_driver(CLI::App& root, const char* verb, const char* help, study::Driver driver) {
  auto args = std::make_shared<StudyArgs>();
  CLI::App* cmd = root.add_subcommand(verb, help);
  add_common(cmd, *args, driver == study::Driver::Optimise ? StudyCommand::Optimise : StudyCommand::Sharded);
  add_stop_after(cmd, *args);
  return [args, driver, verb] {
    study::install_interrupt_handlers();  // SIGTERM / SIGINT: checkpoint and exit 4
    return run_study(*args, driver, verb);
  };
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

Command add_confirm_command(CLI::App& root) {
  auto args = std::make_shared<ConfirmArgs>();
  CLI::App* cmd = root.add_subcommand(
      "confirm", "The best designs of a study (from its cache) again at another fidelity, with replicates");
  add_common(cmd, args->study, StudyCommand::Confirm);
  add_stop_after(cmd, args->study);
  cmd->add_option("--best", args->best, "how many of the best designs (default 1)")->transform(whole_number(1, 1000000));
  cmd->add_option("--fidelity", args->fidelity, "the confirmation's fidelity level (default production)");
  cmd->add_option("--replicates", args->replicates, "seeds per design (default 3)")->transform(whole_number(1, 1000000));
  return [args] {
    study::install_interrupt_handlers();
    return run_confirm(*args);
  };
}

Command add_report_command(CLI::App& root) {
  auto args = std::make_shared<StudyArgs>();
  CLI::App* cmd = root.add_subcommand("report", "Tables (CSV, HDF5) and plots from the cache");
  add_study_files(cmd, *args);  // it simulates nothing: no backend, threads or CUDA options
  return [args] { return run_report(*args); };
}

}  // namespace app
