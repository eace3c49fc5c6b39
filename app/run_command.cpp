// tumbler run SCENE.json: one point, with progress, result.h5, summary.json, snapshots.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include "app/backend_option.hpp"
#include "app/commands.hpp"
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
  double snapshot_interval = -1.0;
};

int run(const RunArgs& a) {
  apply_threads(a.threads);
  engine::Scene scene = engine::read_scene_file(a.scene);
  if (a.snapshot_interval >= 0.0) {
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
  // none behind (discard_partial_output below).
  const bool out_existed = std::filesystem::exists(out);
  std::filesystem::create_directories(out);

  std::unique_ptr<study::SnapshotWriter> snapshots;
  study::RunOptions options;
  options.backend = backend;
  ProgressPrinter progress(a.quiet);
  options.on_progress = [&](const study::RunProgress& p) { progress(p); };
  if (scene.output.snapshot_interval > 0.0) {
    snapshots = std::make_unique<study::SnapshotWriter>(out.string(), "snapshots");
    options.on_snapshot = [&](const engine::Snapshot& s) { snapshots->write(s); };
  }
  if (!a.quiet) {
    std::cerr << "tumbler run: " << a.scene << " (" << scene.particles.count << " particles, dt "
              << scene.time.dt << " s, backend " << engine::to_string(backend) << ") -> "
              << out.string() << "\n";
  }
  // A run that does not finish leaves nothing half-written: its snapshots (a partial
  // series of a run that has no result) go, and so does the directory if this run made it.
  auto discard_partial_output = [&] {
    std::error_code ec;
    if (snapshots) {
      const std::string h5 = snapshots->h5_path(), xdmf = snapshots->xdmf_path();
      snapshots.reset();
      std::filesystem::remove(xdmf, ec);
      std::filesystem::remove(h5, ec);
    }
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
  study::write_result((out / "result.h5").string(), r);
  const std::string summary = study::summary_json(r).dump(2) + "\n";
  study::write_text_atomically(out / "summary.json", summary);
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
  cmd->add_option("--snapshot-interval", args->snapshot_interval,
                  "seconds between particle snapshots (HDF5 + XDMF); overrides the scene");
  add_backend_option(*cmd, args->backend);
  add_threads_option(*cmd, args->threads);
  return [args] { return run(*args); };
}

}  // namespace app
