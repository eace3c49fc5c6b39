// tumbler run SCENE.json: one point, with progress, result.h5, summary.json, snapshots.
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <vector>

#include "app/backend_option.hpp"
#include "app/commands.hpp"
#include "app/output_directory.hpp"
#include "app/progress_printer.hpp"
#include "engine/errors.hpp"
#include "engine/json_file.hpp"
#include "engine/scene_file.hpp"
#include "study/atomic_text_file.hpp"
#include "study/fidelity_levels.hpp"
#include "study/result_record.hpp"
#include "study/scene_run.hpp"
#include "study/snapshot_writer.hpp"
#include "study/study_file.hpp"

namespace app {

namespace {

struct RunArgs {
  std::string scene;
  std::string out;
  std::string backend = "cpu";
  int threads = 0;
  bool dry_run = false;
  bool quiet = false;
  double snapshot_interval = 0.0;
  const CLI::Option* snapshot_option = nullptr;  // given: overrides the scene's
  const CLI::Option* backend_option = nullptr;   // not given for a study: the study's backend
};

// The files a finished run leaves in its directory.
constexpr const char* kRunFiles[] = {"result.h5", "summary.json", "snapshots.h5", "snapshots.xdmf"};
constexpr const char* kStagingPrefix = ".run-partial-";

std::string host_name() {
  char buf[256] = {};
  return ::gethostname(buf, sizeof buf - 1) == 0 ? std::string(buf) : std::string("host");
}

// A run's output directory, changed only once the run has finished. Until then its
// snapshots go to DIR/.run-partial-<host>-<pid>/ (the .xdmf names the .h5 relative to
// itself, so the pair moves up unchanged), so that a run that fails, goes unstable or is
// killed leaves an earlier run's files in DIR as they were. The destructor removes the
// staging, and the directories this run made (DIR and any new parents) if they are left
// empty, on every way out (exceptions included). A run killed by a signal leaves its staging; the next run into DIR on the
// same host removes those of processes that are gone (a run has no signal handlers: Ctrl-C
// ends it at once, where a study's points stop at their next sample).
class RunOutput {
 public:
  RunOutput(std::filesystem::path dir, const std::string& source, const std::string& field) : dir_(std::move(dir)) {
    namespace fs = std::filesystem;
    check_output_directory(dir_.string(), source, field);
    for (const char* name : kRunFiles) {
      std::error_code ec;
      const fs::path p = dir_ / name;
      if (fs::exists(fs::symlink_status(p, ec)) && !fs::is_regular_file(p, ec))
        throw engine::InputError(source, field, "'" + p.string() + "' is in the way: expected a file there or none");
    }
    // DIR as the directory it names (symbolic links and ".." resolved), made one level at a
    // time: the directories this call creates (results/ too on a fresh checkout) are
    // recorded, so that a run that stores nothing removes exactly those, if still empty,
    // and never one that was there before or that another process made meanwhile.
    std::error_code ec;
    dir_ = fs::weakly_canonical(fs::absolute(dir_), ec);
    if (ec) throw engine::InputError(source, field, "cannot resolve the output directory: " + ec.message());
    if (dir_.filename().empty()) dir_ = dir_.parent_path();  // a trailing '/'
    std::vector<fs::path> missing;
    for (fs::path p = dir_; !fs::exists(p); p = p.parent_path()) {
      missing.push_back(p);
      if (p == p.parent_path()) break;
    }
    try {
      for (auto it = missing.rbegin(); it != missing.rend(); ++it) {
        if (fs::create_directory(*it)) made_.push_back(*it);
      }
    } catch (const fs::filesystem_error& e) {
      throw engine::InputError(source, field, "cannot make the output directory: " + std::string(e.what()));
    }
    remove_stale_staging();
    staging_ = dir_ / (kStagingPrefix + host_name() + "-" + std::to_string(::getpid()));
  }
  ~RunOutput() {
    std::error_code ec;
    std::filesystem::remove_all(staging_, ec);
    if (committed_) return;
    for (auto it = made_.rbegin(); it != made_.rend(); ++it) {  // the deepest first
      if (!std::filesystem::is_empty(*it, ec) || ec || !std::filesystem::remove(*it, ec)) break;
    }
  }
  RunOutput(const RunOutput&) = delete;
  RunOutput& operator=(const RunOutput&) = delete;

  // Where the snapshot series is written while the run goes on (made here).
  std::string staging() {
    std::filesystem::create_directories(staging_);
    return staging_.string();
  }

  // The run finished: its files replace the directory's earlier ones, each by a rename
  // (the result and the summary are written atomically too). A run without snapshots
  // removes an earlier series, which would otherwise sit beside a result it does not
  // belong to. Call after the snapshot writer is closed.
  void commit(const study::RunResult& r, const std::string& summary, bool with_snapshots) {
    namespace fs = std::filesystem;
    study::write_result((dir_ / "result.h5").string(), r);
    study::write_text_atomically(dir_ / "summary.json", summary);
    for (const char* name : {"snapshots.h5", "snapshots.xdmf"}) {
      std::error_code ec;
      if (with_snapshots && fs::exists(staging_ / name)) {
        fs::rename(staging_ / name, dir_ / name);
      } else {
        fs::remove(dir_ / name, ec);
      }
    }
    committed_ = true;
  }

 private:
  void remove_stale_staging() const {
    namespace fs = std::filesystem;
    const std::string mine = kStagingPrefix + host_name() + "-";
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir_, ec)) {
      const std::string name = e.path().filename().string();
      if (name.rfind(mine, 0) != 0) continue;
      const std::string digits = name.substr(mine.size());
      if (digits.empty() || digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos)
        continue;  // not a pid this code wrote
      const long pid = std::stol(digits);
      if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) fs::remove_all(e.path(), ec);
    }
  }

  std::filesystem::path dir_, staging_;
  std::vector<std::filesystem::path> made_;  // the directories this run made, outermost first
  bool committed_ = false;
};

int run(const RunArgs& a) {
  apply_threads(a.threads);
  // A study file runs its base scene as one point (DESIGN: `run SCENE_OR_STUDY.json`); its
  // design points are the drivers' (sweep, sample, optimise).
  std::optional<study::Study> st;
  if (study::is_study_json(engine::read_json_file(a.scene, "scene or study file"))) st = study::read_study_file(a.scene);
  engine::Scene scene = st ? study::base_scene_of(*st) : study::read_labelled_scene_file(a.scene);
  if (a.snapshot_option && a.snapshot_option->count() > 0) {  // finite and >= 0 by its check
    // 0 means no snapshots; any other interval lands on the step grid, as in a scene file.
    const std::string problem =
        a.snapshot_interval > 0.0 ? engine::whole_steps_problem(a.snapshot_interval, scene.time.dt) : "";
    if (!problem.empty()) throw engine::InputError("command line", "--snapshot-interval", problem);
    scene.output.snapshot_interval = a.snapshot_interval;
  }
  // A study's base scene goes to results/<study name>_base: beside the study's own report
  // directory, results/<study name>, never into it (its base scene is often named as the
  // study through scene_overrides, and results/<scene name> was then the report's
  // directory; a review, session 37).
  const std::filesystem::path out = !a.out.empty() ? std::filesystem::path(a.out)
                                    : st           ? std::filesystem::path("results") / (st->name + "_base")
                                                   : std::filesystem::path("results") / scene.name;
  // The default directory comes from the scene's or the study's name, so an error there is
  // that file's.
  const std::string out_source = a.out.empty() ? a.scene : "command line";
  const std::string out_field = a.out.empty() ? "/name" : "--out";
  if (a.dry_run) {
    // The output directory a real run would write is checked (nothing made), so that a
    // dry run shows the same bad input.
    check_output_directory(out.string(), out_source, out_field);
    std::cout << engine::scene_to_json(scene).dump(2) << "\n";
    return kExitOk;
  }
  const bool study_backend = st && a.backend_option && a.backend_option->count() == 0;
  const engine::Backend backend = study_backend ? resolve_backend(st->backend, a.scene, "/backend")
                                                : resolve_backend(a.backend);
  RunOutput output(out, out_source, out_field);

  std::unique_ptr<study::SnapshotWriter> snapshots;  // closed before `output` commits or cleans up
  study::RunOptions options;
  options.backend = backend;
  ProgressPrinter progress(a.quiet);
  options.on_progress = [&](const study::RunProgress& p) { progress(p); };
  if (scene.output.snapshot_interval > 0.0) {
    snapshots = std::make_unique<study::SnapshotWriter>(output.staging(), "snapshots");
    options.on_snapshot = [&](const engine::Snapshot& s) { snapshots->write(s); };
  }
  if (!a.quiet) {
    if (st) {
      std::cerr << "tumbler run: " << a.scene << " is a study: running its base scene '" << scene.name
                << "' (seed " << scene.seed << ") as one point"
                << (study_backend ? " on the study's backend" : "")
                << "; sweep, sample or optimise run its points\n";
    }
    std::cerr << "tumbler run: " << a.scene << " (" << scene.particles.count << " particles, dt "
              << scene.time.dt << " s, backend " << engine::to_string(backend) << ") -> "
              << out.string() << "\n";
  }
  study::RunResult r;
  try {
    r = study::run_scene(scene, options);
  } catch (...) {
    progress.finish();
    throw;
  }
  progress.finish();
  if (r.status == study::RunStatus::Unstable) {
    std::cerr << "tumbler: " << r.message << "\n";
    return kExitUnstable;
  }
  const bool with_snapshots = snapshots != nullptr;
  snapshots.reset();
  const std::string summary = study::summary_json(r).dump(2) + "\n";
  output.commit(r, summary, with_snapshots);
  std::cout << summary;
  // The end in one line on stderr, as the drivers end theirs: how it went and where the
  // files are (before, only the summary on stdout said the first, and nothing the second).
  if (!a.quiet) {
    const objectives::MixingTime& m = r.mixing;
    char fit[96] = "fit failed";
    if (m.fit_ok && std::isfinite(m.t_fit)) {
      std::snprintf(fit, sizeof fit, "fit: %.4g s%s", m.t_fit, m.reached ? "" : ", extrapolated past t_max");
    }
    char times[200];
    if (m.reached) {
      std::snprintf(times, sizeof times, "M reached %g at t = %.4g s (%s)", m.target, m.t_raw, fit);
    } else {
      std::snprintf(times, sizeof times, "M never reached %g by t_max (%s)", m.target, fit);
    }
    std::cerr << "tumbler run: " << study::to_string(r.status) << "; " << times << "; wrote result.h5, summary.json"
              << (with_snapshots ? ", snapshots.h5, snapshots.xdmf" : "") << " in " << out.string() << "\n";
  }
  return kExitOk;
}

}  // namespace

Command add_run_command(CLI::App& root) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = root.add_subcommand("run", "Simulate one scene: settle, rotate, measure mixing");
  // No CLI11 file check: the scene reader reports a missing file as FILE: /: ... (exit 2).
  cmd->add_option("scene", args->scene, "scene file (JSON), or a study file: its base scene as one point")->required();
  cmd->add_option("--out", args->out,
                  "output directory (default results/<scene name>; for a study results/<study name>_base)")
      ->check(non_empty_path());
  cmd->add_flag("--dry-run", args->dry_run, "print the resolved scene as JSON and exit");
  cmd->add_flag("--quiet", args->quiet, "no progress on stderr");
  args->snapshot_option =
      cmd->add_option("--snapshot-interval", args->snapshot_interval,
                      "seconds between particle snapshots (HDF5 + XDMF; 0: none); overrides the scene")
          ->check(finite_non_negative());
  add_backend_option(*cmd, args->backend);
  args->backend_option = cmd->get_option("--backend");
  cmd->get_option("--backend")->description("cpu, cuda, or auto (CUDA where a device is present); default cpu, "
                                    "and for a study file the study's backend");
  add_threads_option(*cmd, args->threads);
  return [args] { return run(*args); };
}

}  // namespace app
