// Checkpoints of a running point (study/checkpoint.hpp): a run interrupted after a
// checkpoint and run again from it gives the uninterrupted run's result bit for bit (the
// mixing curve, the objectives, the axial diagnostics, the step counts); a file at the
// checkpoint's path that is not a checkpoint of that scene, or is damaged, is set aside in
// quarantine (not deleted) and the run starts from the beginning.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>
#include <string>

#include "engine/scene_file.hpp"
#include "study/evaluator.hpp"
#include "study/point_cache.hpp"
#include "study/scene_run.hpp"
#include "study/study_file.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace study;

namespace {

struct Interrupted {};

engine::Scene scene(std::uint64_t seed = 1) {
  engine::Scene s = engine::read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/tiny_baffled.json");
  s.time.t_max = 0.3;
  s.mixing.sample_interval = 0.02;
  // Snapshot times between the samples: the steps are advanced in chunks up to them, which a
  // resumed run must repeat (no snapshot callback is given, so none is written).
  s.output.snapshot_interval = 0.03;
  s.seed = seed;
  return s;
}

void expect_same_run(const RunResult& a, const RunResult& b) {
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.curve.time, b.curve.time);
  EXPECT_EQ(a.curve.index, b.curve.index);
  EXPECT_EQ(a.curve.axial_index, b.curve.axial_index);
  EXPECT_EQ(a.mixing.t_fit, b.mixing.t_fit);
  EXPECT_EQ(a.mixing.k, b.mixing.k);
  EXPECT_EQ(a.final_kinetic_energy, b.final_kinetic_energy);
  EXPECT_EQ(a.timings.settle_steps, b.timings.settle_steps);
  EXPECT_EQ(a.timings.settle_at_rest, b.timings.settle_at_rest);
  EXPECT_GE(a.timings.settle_at_rest, 0);  // known: the run settled
  EXPECT_EQ(a.timings.mixing_steps, b.timings.mixing_steps);
  EXPECT_EQ(a.timings.mixing_simulated, b.timings.mixing_simulated);
  for (int sp = 0; sp < 2; ++sp) {
    EXPECT_EQ(a.axial.series.up[sp], b.axial.series.up[sp]);
    EXPECT_EQ(a.axial.series.down[sp], b.axial.series.down[sp]);
    EXPECT_EQ(a.axial.series.mean_z[sp], b.axial.series.mean_z[sp]);
    EXPECT_EQ(a.axial.series.disp_var[sp], b.axial.series.disp_var[sp]);
  }
  EXPECT_EQ(a.axial.convective_share, b.axial.convective_share);
}


// The point of a one-point sweep study on the tiny drum, checkpointed at every sample
// through DIR/checkpoints/ and interrupted at its third mixing sample, and the same run
// uninterrupted: how the Evaluator's tests start.
struct InterruptedPoint {
  Study study;
  PointRequest point;
  engine::Scene scene;
  RunResult straight;
  fs::path dir;      // DIR/checkpoints
  std::string path;  // the point's checkpoint there
};

InterruptedPoint interrupted_point(const fs::path& tmp) {
  const fs::path file = tmp / "study.json";
  std::ofstream(file) << R"({"name": "checkpointed", "base_scene": ")" << TUMBLER_SOURCE_DIR
                      << R"(/tests/scenes/tiny_baffled.json",
      "scene_overrides": {"time": {"t_max": 0.3}, "mixing": {"sample_interval": 0.02}},
      "parameters": [{"name": "L_b/L", "values": [0.5]}, {"name": "N_b", "values": [2]}],
      "backend": "cpu", "driver": "sweep", "sweep": {}, "cache_dir": ")"
                      << (tmp / "cache").string() << R"("})";
  InterruptedPoint ip;
  ip.study = read_study_file(file.string());
  ip.point = PointRequest{{0.5, 2.0}, 1};
  ip.scene = scene_for_point(ip.study, ip.point.values, ip.point.seed);
  ip.straight = run_scene(ip.scene, {});
  ip.dir = tmp / "cache" / "checkpoints";
  fs::create_directories(ip.dir);
  ip.path = (ip.dir / (cache_key(ip.scene) + ".h5")).string();
  RunOptions first;
  first.checkpoint_path = ip.path;
  first.checkpoint_interval = 0.0;
  int samples = 0;
  first.on_progress = [&](const RunProgress& p) {
    if (p.phase == "mixing" && ++samples == 3) throw Interrupted{};
  };
  EXPECT_THROW(run_scene(ip.scene, first), Interrupted);
  return ip;
}

}  // namespace

TEST(Checkpoint, AnInterruptedRunContinuesAsTheUninterruptedOne) {
  TempDir tmp;
  const engine::Scene s = scene();
  const RunResult straight = run_scene(s, {});
  ASSERT_GE(straight.curve.time.size(), 10u);

  const std::string path = (tmp.path / "point.h5").string();
  RunOptions first;
  first.checkpoint_path = path;
  first.checkpoint_interval = 0.0;  // at every sample
  int samples = 0;
  first.on_progress = [&](const RunProgress& p) {
    if (p.phase == "mixing" && ++samples == 6) throw Interrupted{};  // as if killed here
  };
  EXPECT_THROW(run_scene(s, first), Interrupted);
  ASSERT_TRUE(fs::exists(path));

  // Continued, and interrupted again four samples later (a resumed run checkpoints too).
  RunOptions second = first;
  samples = 0;
  second.on_progress = [&](const RunProgress& p) {
    if (p.phase == "mixing" && ++samples == 4) throw Interrupted{};
  };
  EXPECT_THROW(run_scene(s, second), Interrupted);

  RunOptions again;
  again.checkpoint_path = path;
  again.checkpoint_interval = 1e9;  // no new ones
  std::string notes;
  again.on_note = [&](const std::string& n) { notes += n + "\n"; };
  int mixing_samples = 0;
  again.on_progress = [&](const RunProgress& p) { mixing_samples += p.phase == "mixing"; };
  const RunResult resumed = run_scene(s, again);
  EXPECT_NE(notes.find("continuing from checkpoint"), std::string::npos) << notes;
  // It went on from the tenth sample: only the rest was simulated again.
  EXPECT_EQ(mixing_samples + 10 + 1, static_cast<int>(straight.curve.time.size())) << notes;
  expect_same_run(straight, resumed);
}

// A checkpoint that cannot be written (here: its directory does not exist) is reported and
// the run goes on to its result: a checkpoint never makes a point fail.
TEST(Checkpoint, ACheckpointThatCannotBeWrittenDoesNotStopTheRun) {
  TempDir tmp;
  const engine::Scene s = scene();
  const RunResult straight = run_scene(s, {});
  RunOptions o;
  o.checkpoint_path = (tmp.path / "no such dir" / "point.h5").string();
  o.checkpoint_interval = 0.0;
  std::string notes;
  o.on_note = [&](const std::string& n) { notes += n + "\n"; };
  const RunResult r = run_scene(s, o);
  EXPECT_NE(notes.find("not written"), std::string::npos) << notes;
  expect_same_run(straight, r);
}

TEST(Checkpoint, AFileThatIsNotACheckpointOfTheSceneIsSetAsideNotUsed) {
  TempDir tmp;
  const engine::Scene s = scene();
  const RunResult straight = run_scene(s, {});
  const std::string path = (tmp.path / "point.h5").string();

  // Another scene's checkpoint at this path (seed 2), then a file of garbage.
  RunOptions other;
  other.checkpoint_path = path;
  other.checkpoint_interval = 0.0;
  other.on_progress = [](const RunProgress& p) {
    if (p.phase == "mixing") throw Interrupted{};
  };
  EXPECT_THROW(run_scene(scene(2), other), Interrupted);
  ASSERT_TRUE(fs::exists(path));
  for (int round = 0; round < 2; ++round) {
    if (round == 1) std::ofstream(path) << "not a checkpoint";
    RunOptions o;
    o.checkpoint_path = path;
    o.checkpoint_interval = 1e9;
    std::string notes;
    o.on_note = [&](const std::string& n) { notes += n + "\n"; };
    const RunResult r = run_scene(s, o);
    EXPECT_NE(notes.find("not used"), std::string::npos) << notes;
    EXPECT_EQ(notes.find("continuing"), std::string::npos) << notes;
    expect_same_run(straight, r);
    EXPECT_FALSE(fs::exists(path));
  }
  // This scene's own checkpoint with one byte flipped in HDF5's metadata (unsealed, a flip
  // there could crash libhdf5 in the read and so block the point for good; the seal,
  // h5::seal_image, refuses it before HDF5 parses the file).
  RunOptions own = other;
  EXPECT_THROW(run_scene(s, own), Interrupted);
  ASSERT_TRUE(fs::exists(path));
  {
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    f.seekg(1855);
    char c = 0;
    f.get(c);
    f.seekp(1855);
    f.put(static_cast<char>(c ^ 0xa5));
  }
  RunOptions o;
  o.checkpoint_path = path;
  o.checkpoint_interval = 1e9;
  std::string notes;
  o.on_note = [&](const std::string& n) { notes += n + "\n"; };
  expect_same_run(straight, run_scene(s, o));
  EXPECT_NE(notes.find("is damaged"), std::string::npos) << notes;
  EXPECT_FALSE(fs::exists(path));
  int quarantined = 0;
  for (const auto& f : fs::directory_iterator(tmp.path / "quarantine")) quarantined += f.is_regular_file();
  EXPECT_EQ(quarantined, 3);  // all kept, none deleted
}

// Through the Evaluator (what every study command uses): a point whose checkpoint is in
// DIR/checkpoints/ continues from it, its result is stored, and the checkpoint is removed.
TEST(Checkpoint, TheEvaluatorContinuesAPointFromItsCheckpointAndRemovesIt) {
  TempDir tmp;
  const InterruptedPoint ip = interrupted_point(tmp.path);
  const Study& st = ip.study;
  const PointRequest& point = ip.point;
  const engine::Scene& s = ip.scene;
  const RunResult& straight = ip.straight;
  const fs::path& dir = ip.dir;
  const std::string& path = ip.path;
  ASSERT_TRUE(fs::exists(path));

  Evaluator ev(st);
  ev.set_quiet(true);
  int mixing_samples = 0;
  ev.set_run_progress([&](const RunProgress& p) { mixing_samples += p.phase == "mixing"; });
  const Evaluation e = ev.evaluate(point);
  EXPECT_FALSE(e.cache_hit);
  // It went on from the third sample: only the rest was simulated (a fresh run, which
  // gives the same result, would report every sample).
  EXPECT_EQ(mixing_samples + 3 + 1, static_cast<int>(straight.curve.time.size()));
  expect_same_run(straight, e.result);
  EXPECT_FALSE(fs::exists(path)) << "the checkpoint outlived the stored result";
  EXPECT_TRUE(fs::exists(tmp.path / "cache" / (cache_key(s) + ".h5")));
  EXPECT_TRUE(ev.evaluate(point).cache_hit);

  // A reader of the cache (`report`: read-only, cache-only) changes nothing in it, not even
  // a checkpoint its hit has made obsolete.
  std::ofstream(path) << "a checkpoint left behind";
  Evaluator reader(st);
  reader.set_quiet(true);
  reader.set_cache_only(true);
  reader.set_read_only(true);
  EXPECT_TRUE(reader.evaluate(point).cache_hit);
  EXPECT_TRUE(fs::exists(path)) << "report removed a file from the cache";

  // A point whose run fails keeps its checkpoint: the retry (a failure is retried) goes on
  // from it instead of from the start.
  const PointRequest other{{0.5, 2.0}, 2};
  const std::string other_path = (dir / (cache_key(scene_for_point(st, other.values, other.seed)) + ".h5")).string();
  std::ofstream(other_path) << "the checkpoint of a long run";
  Evaluator failing(st, [](const engine::Scene&) -> RunResult { throw std::runtime_error("device lost"); });
  failing.set_quiet(true);
  EXPECT_EQ(failing.evaluate(other).result.status, RunStatus::Failed);
  EXPECT_TRUE(fs::exists(other_path)) << "a failed point lost its checkpoint";
}

// --checkpoint-every 0 writes no checkpoint but still continues from one an earlier run
// left (before, the point ran from the start and the checkpoint was then deleted: hours of
// a base-case point lost, a review in session 34); while it runs, the checkpoint it
// started from stays byte for byte as it was, and it is removed once the result is stored.
TEST(Checkpoint, WithCheckpointsOffAPointStillContinuesFromOneThere) {
  TempDir tmp;
  const InterruptedPoint ip = interrupted_point(tmp.path);
  const Study& st = ip.study;
  const PointRequest& point = ip.point;
  const RunResult& straight = ip.straight;
  const std::string& path = ip.path;
  ASSERT_TRUE(fs::exists(path));
  auto bytes = [](const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string written = bytes(path);

  Evaluator ev(st);
  ev.set_quiet(true);
  ev.set_checkpoint_interval(0.0);
  int mixing_samples = 0;
  bool unchanged = true;
  ev.set_run_progress([&](const RunProgress& p) {
    mixing_samples += p.phase == "mixing";
    unchanged = unchanged && bytes(path) == written;
  });
  const Evaluation e = ev.evaluate(point);
  EXPECT_EQ(mixing_samples + 3 + 1, static_cast<int>(straight.curve.time.size()));  // from the third sample
  expect_same_run(straight, e.result);
  EXPECT_TRUE(unchanged) << "a checkpoint was written with checkpoints off";
  EXPECT_FALSE(fs::exists(path)) << "the checkpoint outlived the stored result";
}

// A file at the checkpoint's path that the run cannot use and cannot set aside (here the
// quarantine is blocked by a file of that name) is never replaced: the run writes no
// checkpoint and gives the uninterrupted result; before, its own first checkpoint
// overwrote the file it had just said was "left in place".
TEST(Checkpoint, AnUnusableFileThatCannotBeSetAsideIsNotOverwritten) {
  TempDir tmp;
  const engine::Scene s = scene();
  const RunResult straight = run_scene(s, {});
  const std::string path = (tmp.path / "point.h5").string();
  std::ofstream(path) << "another program's file";
  std::ofstream(tmp.path / "quarantine") << "a file where the quarantine folder would be";
  RunOptions o;
  o.checkpoint_path = path;
  o.checkpoint_interval = 0.0;  // at every sample, were it written
  std::string notes;
  o.on_note = [&](const std::string& n) { notes += n + "\n"; };
  expect_same_run(straight, run_scene(s, o));
  EXPECT_NE(notes.find("left in place"), std::string::npos) << notes;
  EXPECT_NE(notes.find("this run writes no checkpoint, so as not to replace it"), std::string::npos) << notes;
  std::ifstream in(path);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), "another program's file");
}
