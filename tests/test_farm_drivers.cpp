// The drivers on a task farm (what an MPI run does, with an in-process farm whose results
// arrive out of order) against the serial drivers, with an analytic objective plugged
// into the Evaluator: the same evaluations in the same order, the same optimum, workers'
// bad input surfacing as bad input, and the launcher environment read as documented.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>

#include "engine/errors.hpp"
#include "study/farm_drivers.hpp"
#include "study/mpi_task_farm.hpp"
#include "thread_task_farm.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace study;

namespace {

// A smooth bowl per baffle count (minimum at L = 0.3 + 0.1 n, W = 0.9 - 0.1 n), plus a
// seed-dependent offset so replicates differ.
RunResult analytic_runner(const engine::Scene& s) {
  const int n = s.baffles.count;
  const double dl = s.baffles.length_ratio - (0.3 + 0.1 * n), dw = s.baffles.width_ratio - (0.9 - 0.1 * n);
  RunResult r;
  r.status = RunStatus::Ok;
  r.particle_count = s.particles.count;
  r.mixing.fit_ok = r.mixing.reached = true;
  r.mixing.t_fit = 5.0 + (n - 3) * (n - 3) + 4.0 * dl * dl + 2.0 * dw * dw + 0.01 * static_cast<double>(s.seed);
  r.mixing.t_raw = r.mixing.t_fit;
  r.mixing95 = r.mixing;
  r.curve.time = {0.0, 1.0};
  r.curve.index = {0.0, 0.9};
  r.curve.axial_index = {0.0, 0.9};
  return r;
}

Study write_study(const fs::path& dir, const std::string& parameters, const std::string& driver_block) {
  const fs::path p = dir / "study.json";
  std::ofstream(p) << R"({
    "name": "farm",
    "base_scene": {"drum": {"radius": 0.02, "length": 0.03}, "particles": {"fill": 0.3},
                   "baffles": {"arrangement": "alternate"}},
    "parameters": )" + parameters + R"(,
    "replicates": 2,
    "cache_dir": ")" + (dir / "cache").string() + R"(",
    )" + driver_block + "}";
  return read_study_file(p.string());
}

const char* kSweepParameters = R"([{"name": "L_b/L", "values": [0.3, 0.5, 0.7]},
                                   {"name": "W_b/R", "values": [0.4, 0.6]},
                                   {"name": "N_b", "values": [2, 3]}])";
const char* kOptimiseParameters = R"([{"name": "L_b/L", "min": 0.2, "max": 1.0},
                                      {"name": "W_b/R", "min": 0.1, "max": 0.9},
                                      {"name": "N_b", "values": [2, 3, 4]}])";

void expect_same_evaluation(const Evaluation& a, const Evaluation& b, std::size_t i) {
  EXPECT_EQ(a.request.values, b.request.values) << i;
  EXPECT_EQ(a.request.seed, b.request.seed) << i;
  EXPECT_EQ(a.request.search, b.request.search) << i;
  EXPECT_EQ(a.cache_key, b.cache_key) << i;
  EXPECT_EQ(a.cache_hit, b.cache_hit) << i;
  EXPECT_EQ(a.evaluated, b.evaluated) << i;
  EXPECT_EQ(a.objective, b.objective) << i;
  EXPECT_EQ(a.result.status, b.result.status) << i;
  EXPECT_EQ(a.result.curve.index, b.result.curve.index) << i;
}

}  // namespace

TEST(FarmDrivers, SweepOnAFarmIsTheSerialSweepInRequestOrder) {
  TempDir serial_dir, farm_dir;
  const Study serial = write_study(serial_dir.path, kSweepParameters, R"("driver": "sweep")");
  const Study farmed = write_study(farm_dir.path, kSweepParameters, R"("driver": "sweep")");
  const auto points = sweep_points(serial);
  ASSERT_EQ(points.size(), 24u);  // 3 x 2 x 2 levels x 2 replicates

  Evaluator ev_serial(serial, analytic_runner);
  ev_serial.set_quiet(true);
  const auto expected = evaluate_points(points, ev_serial, {}, 1);

  std::atomic<int> calls{0};
  Evaluator worker(farmed, [&](const engine::Scene& sc) {
    ++calls;
    return analytic_runner(sc);
  });
  worker.set_quiet(true);
  ThreadTaskFarm farm(4);
  std::vector<int> order;
  const auto got = evaluate_points_on_farm(
      farmed, sweep_points(farmed), &worker, [&](int i, int n, const Evaluation&) {
        EXPECT_EQ(n, 24);
        order.push_back(i);
      },
      farm);
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    expect_same_evaluation(got[i], expected[i], i);
    EXPECT_EQ(order[i], static_cast<int>(i));  // reported in request order, whatever arrived first
  }
  EXPECT_EQ(calls.load(), 24);

  // Again: every point is a hit on the worker, and the manager's table says so.
  const auto again = evaluate_points_on_farm(farmed, sweep_points(farmed), &worker, {}, farm);
  EXPECT_EQ(calls.load(), 24);
  for (std::size_t i = 0; i < again.size(); ++i) {
    EXPECT_TRUE(again[i].cache_hit) << i;
    EXPECT_EQ(again[i].objective, expected[i].objective) << i;
  }
}

TEST(FarmDrivers, OptimiseOnAFarmIsTheSerialOptimise) {
  TempDir serial_dir, farm_dir;
  const std::string block = R"("driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": 25})";
  const Study serial = write_study(serial_dir.path, kOptimiseParameters, block);
  const Study farmed = write_study(farm_dir.path, kOptimiseParameters, block);

  Evaluator ev_serial(serial, analytic_runner);
  ev_serial.set_quiet(true);
  const OptimiseResult expected = run_optimise(serial, ev_serial, {}, 1);

  Evaluator worker(farmed, analytic_runner);
  worker.set_quiet(true);
  ThreadTaskFarm farm(3, 7);
  std::vector<int> ended;
  std::atomic<int> reported{0};
  const FarmOptimise got = run_optimise_on_farm(
      farmed, &worker, [&](int, int, const Evaluation&) { ++reported; }, farm,
      [&](const SearchResult& sr, int) { ended.push_back(static_cast<int>(sr.level.at(0))); });

  ASSERT_EQ(got.result.searches.size(), expected.searches.size());
  for (std::size_t i = 0; i < expected.searches.size(); ++i) {
    const SearchResult &a = got.result.searches[i], &b = expected.searches[i];
    EXPECT_EQ(a.level, b.level);
    EXPECT_EQ(a.best_values, b.best_values);  // bit for bit: the values crossed as JSON
    EXPECT_EQ(a.best_objective, b.best_objective);
    EXPECT_EQ(a.evaluations, b.evaluations);
    EXPECT_EQ(a.stop_reason, b.stop_reason);
  }
  EXPECT_EQ(got.result.best, expected.best);
  EXPECT_EQ(ended.size(), 3u);
  // The history of a serial run with one search at a time: level after level.
  const auto& history = ev_serial.history();
  ASSERT_EQ(got.history.size(), history.size());
  EXPECT_EQ(reported.load(), static_cast<int>(history.size()));
  for (std::size_t i = 0; i < history.size(); ++i) expect_same_evaluation(got.history[i], history[i], i);
}

TEST(FarmDrivers, BadInputOnAWorkerIsBadInputOnTheManager) {
  TempDir tmp;
  const Study s = write_study(tmp.path, kSweepParameters, R"("driver": "sweep")");
  Evaluator worker(s, [](const engine::Scene& sc) -> RunResult {
    if (sc.baffles.count == 3 && sc.baffles.length_ratio > 0.6) {
      throw engine::InputError("scene.json", "/baffles/count", "three is right out");
    }
    return analytic_runner(sc);
  });
  worker.set_quiet(true);
  ThreadTaskFarm farm(2);
  try {
    evaluate_points_on_farm(s, sweep_points(s), &worker, {}, farm);
    FAIL() << "no error";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.file(), "scene.json");
    EXPECT_EQ(e.json_path(), "/baffles/count");
    EXPECT_EQ(e.message(), "three is right out");
  }
}

// A worker that meets its stop time (--stop-after) stops the farm as that, not as a
// generic failure, so rank 0 exits 4; what the workers finished is in the cache.
TEST(FarmDrivers, StopTimeOnAWorkerIsTheStopTimeOnTheManager) {
  TempDir tmp;
  const Study s = write_study(tmp.path, kSweepParameters, R"("driver": "sweep")");
  std::atomic<int> calls{0};
  Evaluator* evp = nullptr;
  Evaluator worker(s, [&](const engine::Scene& sc) {
    if (++calls == 3) evp->set_stop_time(std::chrono::steady_clock::now());
    return analytic_runner(sc);
  });
  evp = &worker;
  worker.set_quiet(true);
  ThreadTaskFarm farm(2);
  EXPECT_THROW(evaluate_points_on_farm(s, sweep_points(s), &worker, {}, farm), StopTimeReached);
  EXPECT_GE(calls.load(), 3);
  EXPECT_LT(calls.load(), static_cast<int>(sweep_points(s).size()));
  int cached = 0;
  for (const auto& f : fs::directory_iterator(tmp.path / "cache")) cached += f.path().extension() == ".h5";
  EXPECT_EQ(cached, calls.load());  // every point that ran is stored
}

TEST(FarmDrivers, FingerprintChangesWithTheStudyNotWithItsSpelling) {
  TempDir a, b;
  const Study s1 = write_study(a.path, kSweepParameters, R"("driver": "sweep")");
  Study s2 = write_study(a.path, kSweepParameters, R"("driver": "sweep", "sweep": {})");
  EXPECT_EQ(study_fingerprint(s1), study_fingerprint(s2));
  EXPECT_EQ(study_fingerprint(s1).size(), 16u);
  s2.parameters[0].values[1] = 0.55;
  EXPECT_NE(study_fingerprint(s1), study_fingerprint(s2));
  const Study other_cache = write_study(b.path, kSweepParameters, R"("driver": "sweep")");
  EXPECT_NE(study_fingerprint(s1), study_fingerprint(other_cache));
}

namespace {
// Sets environment variables for one test and restores them after.
struct ScopedEnv {
  std::vector<std::pair<std::string, std::optional<std::string>>> saved;
  void set(const char* name, const char* value) {
    const char* old = std::getenv(name);
    saved.emplace_back(name, old ? std::optional<std::string>(old) : std::nullopt);
    if (value) {
      setenv(name, value, 1);
    } else {
      unsetenv(name);
    }
  }
  ~ScopedEnv() {
    for (auto it = saved.rbegin(); it != saved.rend(); ++it) {
      if (it->second) {
        setenv(it->first.c_str(), it->second->c_str(), 1);
      } else {
        unsetenv(it->first.c_str());
      }
    }
  }
};
}  // namespace

TEST(MpiLaunch, ReadsTheLaunchersEnvironment) {
  ScopedEnv env;
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "OMPI_COMM_WORLD_RANK", "PMI_SIZE", "PMI_RANK", "PMIX_RANK",
                        "SLURM_STEP_NUM_TASKS"}) {
    env.set(v, nullptr);
  }
  EXPECT_FALSE(mpi::launch_from_environment().under_launcher);
  env.set("SLURM_STEP_NUM_TASKS", "4");  // an srun step is not an MPI launch by itself
  EXPECT_FALSE(mpi::launch_from_environment().under_launcher);
  env.set("PMIX_RANK", "3");
  mpi::Launch l = mpi::launch_from_environment();
  EXPECT_TRUE(l.under_launcher);
  EXPECT_EQ(l.size, 4);
  EXPECT_EQ(l.rank, 3);
  env.set("OMPI_COMM_WORLD_SIZE", "6");
  env.set("OMPI_COMM_WORLD_RANK", "5");
  l = mpi::launch_from_environment();
  EXPECT_EQ(l.size, 6);
  EXPECT_EQ(l.rank, 5);
}
