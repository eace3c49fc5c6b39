// tumbler run SCENE.json: one point, with progress, result.h5, summary.json, snapshots.
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include "app/backend_option.hpp"
#include "app/commands.hpp"
#include "app/output_directory.hpp"
#include "app/progress_printer.hpp"
#include "engine/errors.hpp"
#include "engine/scene_file.hpp"
#include "study/atomic_text_file.hpp"
#include "study/result_record.hpp"
#include "study/scene_run.hpp"
#include "study/snapshot_writer.hpp"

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
};

// Where a run's snapshot series is written until the run has finished: a run that fails
// or goes unstable must leave the directory's earlier output as it was (its result.h5 and
// summary.json stay until a new run succeeds, so must the snapshots beside them). The
// .xdmf names the .h5 relative to itself, so the pair moves up unchanged.
std::filesystem::path staging_dir(const std::filesystem::path& out) {
  return out / (".run-partial-" + std::to_string(::getpid()));
}

int run(const RunArgs& a) {
  apply_threads(a.threads);
  engine::Scene scene = engine::read_scene_file(a.scene);
  if (a.snapshot_option && a.snapshot_option->count() > 0) {
    if (!(a.snapshot_interval >= 0.0) || !std::isfinite(a.snapshot_interval))
      throw engine::InputError("command line", "--snapshot-interval",
                               "expected a number of seconds >= 0 (0: no snapshots), found " +
                                   std::to_string(a.snapshot_interval));
    const double steps = a.snapshot_interval / scene.time.dt;
    if (a.snapshot_interval > 0.0 && std::abs(steps - std::round(steps)) > 1e-6 * steps) {
      throw engine::InputError("command line", "--snapshot-interval",
                               "expected a whole number of time steps (dt = " +
                                   std::to_string(scene.time.dt) + " s)");
    }
    scene.output.snapshot_interval = a.snapshot_interval;
  }
  if (a.dry_run) {
    std::cout << engine::scene_to_json(scene).dump(2) << "\n";
    return kExitOk;
  }
  const engine::Backend backend = resolve_backend(a.backend);
  const std::filesystem::path out =
      a.out.empty() ? std::filesystem::path("results") / scene.name : std::filesystem::path(a.out);
  // The directory is made only for what is written; a run that does not finish leaves
  // none behind, nor changes what an earlier run left there (discard_partial_output).
  // The default directory comes from the scene's name, so an error there is the scene's.
  const std::string out_source = a.out.empty() ? a.scene : "command line";
  const std::string out_field = a.out.empty() ? "/name" : "--out";
  check_output_directory(out.string(), out_source, out_field);
  const bool out_existed = std::filesystem::exists(out);
  const std::filesystem::path staging = staging_dir(out);
  try {
    std::filesystem::create_directories(staging);
  } catch (const std::filesystem::filesystem_error& e) {
    throw engine::InputError(out_source, out_field, "cannot make the output directory: " + std::string(e.what()));
  }

  std::unique_ptr<study::SnapshotWriter> snapshots;
  study::RunOptions options;
  options.backend = backend;
  ProgressPrinter progress(a.quiet);
  options.on_progress = [&](const study::RunProgress& p) { progress(p); };
  if (scene.output.snapshot_interval > 0.0) {
    snapshots = std::make_unique<study::SnapshotWriter>(staging.string(), "snapshots");
    options.on_snapshot = [&](const engine::Snapshot& s) { snapshots->write(s); };
  }
  if (!a.quiet) {
    std::cerr << "tumbler run: " << a.scene << " (" << scene.particles.count << " particles, dt "
              << scene.time.dt << " s, backend " << engine::to_string(backend) << ") -> "
              << out.string() << "\n";
  }
  // A run that does not finish leaves nothing half-written: its staged snapshots (a
  // partial series of a run that has no result) go, and so does the directory if this run
  // made it; an earlier run's files there are not touched.
  auto discard_partial_output = [&] {
    std::error_code ec;
    snapshots.reset();
    std::filesystem::remove_all(staging, ec);
    if (!out_existed && std::filesystem::is_empty(out, ec)) std::filesystem::remove(out, ec);
  };
  study::RunResult r;
  try {
    r = study::run_scene(scene, options);
  } catch (...) {
    progress.finish();
    discard_partial_output();
    throw;
  }
  progress.finish();
  if (r.status == study::RunStatus::Unstable) {
    std::cerr << "tumbler: " << r.message << "\n";
    discard_partial_output();
    return kExitUnstable;
  }
  // Finished: this run's files replace the directory's earlier ones, each by a rename
  // (the result and summary are written atomically too). A run without snapshots removes
  // an earlier run's series, so that none is left beside a result it does not belong to.
  study::write_result((out / "result.h5").string(), r);
  const std::string summary = study::summary_json(r).dump(2) + "\n";
  study::write_text_atomically(out / "summary.json", summary);
  for (const char* name : {"snapshots.h5", "snapshots.xdmf"}) {
    std::error_code ec;
    if (snapshots && std::filesystem::exists(staging / name)) {
      std::filesystem::rename(staging / name, out / name);
    } else {
      std::filesystem::remove(out / name, ec);
    }
  }
  snapshots.reset();
  std::error_code ec;
  std::filesystem::remove_all(staging, ec);
  std::cout << summary;
  return kExitOk;
}

}  // namespace

Command add_run_command(CLI::App& root) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = root.add_subcommand("run", "Simulate one scene: settle, rotate, measure mixing");
  // No CLI11 file check: the scene reader reports a missing file as FILE: /: ... (exit 2).
  cmd->add_option("scene", args->scene, "scene file (JSON)")->required();
  cmd->add_option("--out", args->out, "output directory (default results/<scene name>)");
  cmd->add_flag("--dry-run", args->dry_run, "print the resolved scene as JSON and exit");
  cmd->add_flag("--quiet", args->quiet, "no progress on stderr");
  args->snapshot_option =
      cmd->add_option("--snapshot-interval", args->snapshot_interval,
                      "seconds between particle snapshots (HDF5 + XDMF; 0: none); overrides the scene");
  add_backend_option(*cmd, args->backend);
  add_threads_option(*cmd, args->threads);
  return [args] { return run(*args); };
}

}  // namespace app
