// The study drivers with an analytic objective plugged into the Evaluator in place of the
// engine: the optimiser must find the known minimum per baffle count (the integer outer
// loop) and overall; every point goes through the cache (a second run costs nothing).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <random>
#include <set>
#include <mutex>
#include <omp.h>
#include <thread>

#include "engine/errors.hpp"
#include "study/drivers.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;
using namespace study;

namespace {

// Known minima: for N_b = n the best design is L* = 0.3 + 0.1 n, W* = 0.9 - 0.1 n, with
// the value 5 + (n - 3)^2, so N_b = 3 is the optimum overall.
double analytic(double l, double w, int n) {
  const double dl = l - (0.3 + 0.1 * n), dw = w - (0.9 - 0.1 * n);
  return 5.0 + (n - 3) * (n - 3) + 4.0 * dl * dl + 2.0 * dw * dw + 1.5 * dl * dw;
}

RunResult analytic_runner(const engine::Scene& s, int* calls) {
  ++*calls;
  RunResult r;
  r.status = RunStatus::Ok;
  r.particle_count = s.particles.count;
  r.mixing.fit_ok = r.mixing.reached = true;
  r.mixing.t_fit = analytic(s.baffles.length_ratio, s.baffles.width_ratio, s.baffles.count);
  r.mixing.t_raw = r.mixing.t_fit;
  r.mixing95 = r.mixing;
  r.curve.time = {0.0, 1.0};
  r.curve.index = {0.0, 0.9};
  r.curve.axial_index = {0.0, 0.9};
  return r;
}

std::string write_study(const fs::path& dir, const std::string& driver_block) {
  const fs::path p = dir / "study.json";
  std::ofstream(p) << R"({
    "name": "analytic",
    "base_scene": {"drum": {"radius": 0.02, "length": 0.03}, "particles": {"fill": 0.3},
                   "baffles": {"arrangement": "alternate"}},
    "parameters": [{"name": "L_b/L", "min": 0.2, "max": 1.0},
                   {"name": "W_b/R", "min": 0.1, "max": 0.9},
                   {"name": "N_b", "values": [2, 3, 4]}],
    "cache_dir": ")" + (dir / "cache").string() + R"(",
    )" + driver_block + "}";
  return p.string();
}

}  // namespace

// A setup NLopt refuses (BOBYQA: a start on the upper bounds with a step that takes its
// trust region past them) is bad input naming the study file and the field, before any
// point is evaluated; a setup it accepts passes the same check.
TEST(Optimise, ASetupNloptRefusesIsBadInputBeforeAnyPoint) {
  TempDir tmp;
  const Study bad = read_study_file(write_study(
      tmp.path, R"("driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": 4,
                   "start": [1.0, 0.9], "initial_step": [0.5, 0.5]})"));
  int calls = 0;
  Evaluator ev(bad, [&](const engine::Scene& sc) { return analytic_runner(sc, &calls); });
  ev.set_quiet(true);
  for (const int concurrency : {1, 3}) {
    try {
      run_optimise(bad, ev, {}, concurrency);
      FAIL() << "NLopt's refusal was not reported";
    } catch (const engine::InputError& e) {
      EXPECT_EQ(e.file(), bad.file);
      EXPECT_EQ(e.json_path(), "/optimise/initial_step");
      EXPECT_NE(std::string(e.what()).find("LN_BOBYQA"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(calls, 0);
  EXPECT_TRUE(ev.history().empty());
  TempDir ok_dir;
  const Study ok = read_study_file(write_study(
      ok_dir.path, R"("driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": 4,
                   "start": [0.6, 0.5], "initial_step": [0.1, 0.1]})"));
  EXPECT_NO_THROW(check_search_setup(ok));
}

// A start whose first steps would leave the bounds: NLopt does not refuse it but changes
// the search without a word (LN_BOBYQA moves the start, LN_COBYLA shrinks the step,
// LN_SBPLX and LN_NELDERMEAD cut it at the bound; their first points recorded with NLopt
// 2.7.1 in session 35), so it is bad input naming the start, or the step where the start
// is the default midpoint. Starts each algorithm takes as asked pass, on a bound too.
// Bounds: L_b/L [0.2, 1], W_b/R [0.1, 0.9]; the default step is a quarter of the range.
TEST(Optimise, AStartNearerABoundThanItsStepIsBadInput) {
  struct Case {
    const char* block;
    const char* field;  // "" where the setup is accepted
  };
  const Case cases[] = {
      {R"("algorithm": "LN_BOBYQA", "start": [0.25, 0.5])", "/optimise/start"},  // moved to 0.4
      {R"("algorithm": "LN_BOBYQA", "start": [1.0, 0.1], "initial_step": [0.1, 0.1])", ""},  // on bounds
      {R"("algorithm": "LN_BOBYQA", "start": [0.4, 0.3], "initial_step": [0.2, 0.2])", ""},  // meets them exactly
      {R"("algorithm": "LN_COBYLA", "start": [0.6, 0.5], "initial_step": [0.1, 0.45])", "/optimise/start"},
      {R"("algorithm": "LN_COBYLA", "start": [1.0, 0.5], "initial_step": [0.1, 0.1])", ""},   // steps down
      {R"("algorithm": "LN_COBYLA", "start": [0.25, 0.5], "initial_step": [0.2, 0.2])", ""},  // steps up
      {R"("algorithm": "LN_SBPLX", "initial_step": [0.1, 0.45])", "/optimise/initial_step"},  // 0.95 cut to 0.9
      {R"("algorithm": "LN_SBPLX", "start": [1.0, 0.5], "initial_step": [0.1, 0.1])", ""},    // steps down
      {R"("algorithm": "LN_NELDERMEAD", "start": [0.95, 0.5], "initial_step": [0.2, 0.2])", "/optimise/start"},
      {R"("algorithm": "LN_NELDERMEAD", "start": [0.25, 0.5], "initial_step": [0.2, 0.2])", ""},
      {R"("algorithm": "GN_DIRECT_L", "start": [0.25, 0.5])", ""},  // a global search takes no step
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.block);
    TempDir tmp;
    const Study s = read_study_file(
        write_study(tmp.path, std::string(R"("driver": "optimise", "optimise": {"maxeval": 4, )") + c.block + "}"));
    if (std::string(c.field).empty()) {
      EXPECT_NO_THROW(check_search_setup(s));
      continue;
    }
    try {
      check_search_setup(s);
      ADD_FAILURE() << "accepted";
    } catch (const engine::InputError& e) {
      EXPECT_EQ(e.file(), s.file);
      EXPECT_EQ(e.json_path(), c.field);
      EXPECT_NE(std::string(e.what()).find("without a word"), std::string::npos) << e.what();
    }
  }
}

TEST(Optimise, FindsTheKnownMinimumPerBaffleCountAndOverall) {
  TempDir tmp;
  const Study s = read_study_file(write_study(
      tmp.path, R"("driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": 80,
                   "xtol_abs": 1e-6})"));
  int calls = 0;
  Evaluator ev(s, [&](const engine::Scene& sc) { return analytic_runner(sc, &calls); });
  ev.set_quiet(true);
  const OptimiseResult r = run_optimise(s, ev, {});
  ASSERT_EQ(r.searches.size(), 3u);
  for (const SearchResult& sr : r.searches) {
    const int n = static_cast<int>(sr.level.at(0));
    EXPECT_NEAR(sr.best_values[0], 0.3 + 0.1 * n, 1e-3) << "N_b = " << n;
    EXPECT_NEAR(sr.best_values[1], 0.9 - 0.1 * n, 1e-3) << "N_b = " << n;
    EXPECT_NEAR(sr.best_objective, 5.0 + (n - 3) * (n - 3), 1e-5);
    EXPECT_LE(sr.evaluations, 80);
  }
  ASSERT_GE(r.best, 0);
  EXPECT_EQ(r.searches[r.best].level.at(0), 3.0);

  // The same study again: every point is a cache hit, the runner is never called.
  const int first = calls;
  Evaluator again(s, [&](const engine::Scene& sc) { return analytic_runner(sc, &calls); });
  again.set_quiet(true);
  const OptimiseResult r2 = run_optimise(s, again, {});
  EXPECT_EQ(calls, first);
  EXPECT_EQ(again.misses(), 0);
  EXPECT_EQ(r2.searches[r2.best].best_objective, r.searches[r.best].best_objective);
}

// The best point's censored replicates are counted (the printed optimum says its objective
// is an extrapolation): a runner that censors every run with N_b = 3, the optimum level,
// and none of the others.
TEST(Optimise, TheBestPointsCensoredRunsAreCounted) {
  TempDir tmp;
  const Study s = read_study_file(write_study(
      tmp.path, R"("replicates": 2, "driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": 6})"));
  int calls = 0;
  Evaluator ev(s, [&](const engine::Scene& sc) {
    RunResult r = analytic_runner(sc, &calls);
    if (sc.baffles.count == 3) {
      r.status = RunStatus::Censored;
      r.mixing.reached = false;
    }
    return r;
  });
  ev.set_quiet(true);
  const OptimiseResult r = run_optimise(s, ev, {});
  ASSERT_EQ(r.searches.size(), 3u);
  for (const SearchResult& sr : r.searches) {
    EXPECT_EQ(sr.best_censored, sr.level.at(0) == 3.0 ? 2 : 0) << "N_b = " << sr.level.at(0);
  }
}

// A report of a search that has not ended (cache-only replay) lists the designs cached so
// far and then exactly one not evaluated: the design the real search asks for next. A
// 6-evaluation run fills the cache; a 12-evaluation run in another cache is the reference
// for what comes next.
TEST(Optimise, ReplayOfAnUnfinishedSearchEndsAtTheNextDesign) {
  TempDir tmp;
  const std::string block = R"("driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": MAXEVAL,
                   "start": [0.6, 0.5], "initial_step": [0.1, 0.1]})";
  auto study_with = [&](const std::string& sub, int maxeval) {
    std::string b = block;
    b.replace(b.find("MAXEVAL"), 7, std::to_string(maxeval));
    fs::create_directories(tmp.path / sub);
    return read_study_file(write_study(tmp.path / sub, b));
  };
  const Study partial = study_with("partial", 6);
  const Study full = study_with("full", 12);
  int calls = 0;
  auto runner = [&](const engine::Scene& sc) { return analytic_runner(sc, &calls); };
  Evaluator run6(partial, runner), run12(full, runner);
  run6.set_quiet(true);
  run12.set_quiet(true);
  run_optimise(partial, run6, {});
  run_optimise(full, run12, {});

  Study replayed = full;  // the 12-evaluation study, reading the 6-evaluation run's cache
  replayed.cache_dir = partial.cache_dir;
  Evaluator replay(replayed, [](const engine::Scene&) -> RunResult { throw std::logic_error("no"); });
  replay.set_cache_only(true);
  replay.set_quiet(true);
  const OptimiseResult r = run_optimise(replayed, replay, {});
  ASSERT_EQ(r.searches.size(), 3u);
  for (const SearchResult& sr : r.searches) {
    const double n = sr.level.at(0);
    std::vector<Evaluation> got, want;
    for (const Evaluation& e : replay.history()) {
      if (e.request.values[2] == n) got.push_back(e);
    }
    for (const Evaluation& e : run12.history()) {
      if (e.request.values[2] == n) want.push_back(e);
    }
    ASSERT_EQ(got.size(), 7u) << "N_b = " << n << ": the 6 cached designs and the next";
    ASSERT_GT(want.size(), 7u);
    for (std::size_t k = 0; k < got.size(); ++k) {
      EXPECT_EQ(got[k].evaluated, k < 6) << "N_b = " << n << ", design " << k;
      EXPECT_EQ(got[k].request.values, want[k].request.values) << "N_b = " << n << ", design " << k;
    }
    EXPECT_EQ(sr.evaluations, 6);
    EXPECT_NE(sr.stop_reason.find("not in the cache"), std::string::npos) << sr.stop_reason;
  }
}

// NLopt's point to the study's values (search_point_values): the continuous parameters
// (L_b/L in [0.2, 1], W_b/R in [0.1, 0.9]) clamped into their bounds from either side,
// inside values as they are, the integer one (N_b) from the level; a point of another
// dimension is refused.
TEST(Optimise, APointOutsideTheBoundsIsClampedIntoThem) {
  TempDir tmp;
  const Study s = read_study_file(write_study(tmp.path, R"("driver": "optimise", "optimise": {"maxeval": 4})"));
  EXPECT_EQ(study::search_point_values(s, {1.2, -0.1}, {3.0}), (std::vector<double>{1.0, 0.1, 3.0}));
  EXPECT_EQ(study::search_point_values(s, {0.2 - 1e-12, 0.9 + 1e-12}, {2.0}), (std::vector<double>{0.2, 0.9, 2.0}));
  EXPECT_EQ(study::search_point_values(s, {0.35, 0.5}, {4.0}), (std::vector<double>{0.35, 0.5, 4.0}));
  EXPECT_THROW(study::search_point_values(s, {0.5}, {2.0}), std::invalid_argument);
  EXPECT_THROW(study::search_point_values(s, {0.5, 0.5}, {}), std::invalid_argument);
}

// Every point evaluated lies within the bounds (NLopt's bound constraints; the driver's
// clamp only guards against a step a rounding error outside, which SBPLX does not take
// here: the clamp is tested on its own below), and failures are recorded.
TEST(Optimise, PointsStayWithinTheBoundsAndFailuresAreRecorded) {
  TempDir tmp;
  const Study s = read_study_file(write_study(
      tmp.path, R"("driver": "optimise", "optimise": {"algorithm": "LN_SBPLX", "maxeval": 15,
                   "start": [0.5, 0.7]})"));
  int calls = 0;
  // A runner that fails for wide baffles: the failure is stored, not lost, and NLopt sees
  // the penalty.
  Evaluator ev(s, [&](const engine::Scene& sc) -> RunResult {
    ++calls;
    if (sc.baffles.width_ratio > 0.7) throw std::runtime_error("synthetic failure");
    return analytic_runner(sc, &calls);
  });
  ev.set_quiet(true);
  run_optimise(s, ev, {});
  bool failed_seen = false;
  for (const Evaluation& e : ev.history()) {
    for (std::size_t k = 0; k < s.parameters.size(); ++k) {
      if (!s.parameters[k].has_bounds) continue;  // a list of values (N_b), not a range
      EXPECT_GE(e.request.values[k], s.parameters[k].min) << s.parameters[k].name;
      EXPECT_LE(e.request.values[k], s.parameters[k].max) << s.parameters[k].name;
    }
    if (e.result.status == RunStatus::Failed) {
      failed_seen = true;
      EXPECT_NE(e.result.message.find("synthetic failure"), std::string::npos);
      EXPECT_TRUE(std::isnan(e.objective));
    }
  }
  // The failed points are in the cache with their status.
  Evaluator replay(s, [&](const engine::Scene&) -> RunResult { throw std::logic_error("no"); });
  replay.set_cache_only(true);
  replay.set_quiet(true);
  for (const Evaluation& e : ev.history()) {
    const Evaluation h = replay.evaluate(e.request);
    EXPECT_TRUE(h.cache_hit);
    EXPECT_EQ(h.result.status, e.result.status);
  }
  EXPECT_TRUE(failed_seen);  // the start point itself fails

  // Evaluating (not cache-only) retries a failed point: a failure is the engine's or the
  // machine's, not the design's. The old record is kept under failed/, never deleted.
  int retried = 0, failures = 0;
  Evaluator retry(s, [&](const engine::Scene& sc) {
    ++retried;
    return analytic_runner(sc, &calls);
  });
  retry.set_quiet(true);
  std::set<std::string> failed_keys;
  for (const Evaluation& e : ev.history()) {
    if (e.result.status != RunStatus::Failed || !failed_keys.insert(e.cache_key).second) continue;
    ++failures;
    const Evaluation h = retry.evaluate(e.request);
    EXPECT_FALSE(h.cache_hit);
    EXPECT_EQ(h.result.status, RunStatus::Ok);
    EXPECT_FALSE(std::isnan(h.objective));
    EXPECT_TRUE(retry.evaluate(e.request).cache_hit);  // and now the result is the hit
  }
  EXPECT_EQ(retried, failures);
  int kept = 0;
  for (const auto& f : fs::directory_iterator(fs::path(s.cache_dir) / "failed")) {
    EXPECT_EQ(f.path().extension(), ".h5");
    ++kept;
  }
  EXPECT_EQ(kept, failures);
}

TEST(Sweep, FullFactorialTimesReplicates) {
  TempDir tmp;
  const fs::path p = tmp.path / "sweep.json";
  std::ofstream(p) << R"({"name": "sweep", "base_scene": {"drum": {"radius": 0.02, "length": 0.03},
     "particles": {"fill": 0.3}}, "cache_dir": ")" + (tmp.path / "cache").string() + R"(",
     "parameters": [{"name": "L_b/L", "values": [0.5, 0.75, 1.0]}, {"name": "N_b", "values": [2, 4]}],
     "replicates": 2, "base_seed": 5, "driver": "sweep", "sweep": {}})";
  const Study s = read_study_file(p.string());
  const auto points = sweep_points(s);
  ASSERT_EQ(points.size(), 12u);
  EXPECT_EQ(points[0].seed, 5u);
  EXPECT_EQ(points[1].seed, 6u);
  EXPECT_EQ(points[0].values, points[1].values);
  int calls = 0;
  Evaluator ev(s, [&](const engine::Scene& sc) { return analytic_runner(sc, &calls); });
  ev.set_quiet(true);
  const auto evals = evaluate_points(points, ev, {});
  EXPECT_EQ(calls, 12);
  EXPECT_EQ(evals.size(), 12u);
  // Far more points asked for at once than there are points (the driver starts one thread
  // per point at most: 100,000 aborted the command where the system refused threads): the
  // same evaluations in the same order.
  std::mutex m;
  int concurrent_calls = 0;
  Study again = s;
  again.cache_dir = (tmp.path / "cache_concurrent").string();
  Evaluator many(again, [&](const engine::Scene& sc) {
    std::lock_guard<std::mutex> g(m);
    return analytic_runner(sc, &concurrent_calls);
  });
  many.set_quiet(true);
  const auto at_once = evaluate_points(points, many, {}, 1024);
  EXPECT_EQ(concurrent_calls, 12);
  ASSERT_EQ(at_once.size(), evals.size());
  for (std::size_t k = 0; k < evals.size(); ++k) {
    EXPECT_EQ(at_once[k].request.values, evals[k].request.values);
    EXPECT_EQ(at_once[k].objective, evals[k].objective);
  }
}

TEST(Sample, StratifiedByBaffleCountWithReplicates) {
  TempDir tmp;
  const fs::path p = tmp.path / "sample.json";
  std::ofstream(p) << R"({"name": "sample", "base_scene": {"drum": {"radius": 0.02, "length": 0.03},
     "particles": {"fill": 0.3}}, "cache_dir": ")" + (tmp.path / "cache").string() + R"(",
     "parameters": [{"name": "L_b/L", "min": 0.2, "max": 1.0}, {"name": "W_b/R", "min": 0.1, "max": 0.9},
                    {"name": "N_b", "values": [2, 4]}],
     "replicates": 2, "driver": "sample", "sample": {"method": "lhs", "points": 5, "seed": 3}})";
  const Study s = read_study_file(p.string());
  const auto points = sample_points(s);
  ASSERT_EQ(points.size(), 2u * 5u * 2u);
  int per_level[5] = {0, 0, 0, 0, 0};
  for (const PointRequest& q : points) {
    ++per_level[static_cast<int>(q.values[2])];
    EXPECT_GE(q.values[0], 0.2);
    EXPECT_LE(q.values[0], 1.0);
    EXPECT_GE(q.values[1], 0.1);
    EXPECT_LE(q.values[1], 0.9);
  }
  EXPECT_EQ(per_level[2], 10);
  EXPECT_EQ(per_level[4], 10);
}

// Several points at once (as the CUDA backend runs concurrent simulations on one GPU):
// the same results in the same order as one at a time, and every point cached once.
TEST(Concurrency, BatchesAndParallelSearchesGiveTheSequentialResults) {
  TempDir seq_dir, par_dir;
  const std::string block = R"("driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": 30})";
  const Study seq = read_study_file(write_study(seq_dir.path, block));
  const Study par = read_study_file(write_study(par_dir.path, block));
  std::atomic<int> calls{0}, running{0}, most{0};
  std::atomic<bool> wait_for_company{false};
  auto runner = [&](const engine::Scene& sc) {
    const int now = ++running;
    int prev = most.load();
    while (now > prev && !most.compare_exchange_weak(prev, now)) {
    }
    // In the concurrent run, a point waits (at most 5 s) until a second one runs beside it,
    // so that the overlap asserted below does not rest on timing: under a sanitizer, on a
    // loaded machine, the cache writes between points outlasted the 2 ms sleep and the
    // searches happened to run one at a time (CI, session 37). A driver that never
    // overlaps its searches still fails: the wait ends and `most` stays 1.
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (wait_for_company && most.load() < 2) {
      if (std::chrono::steady_clock::now() > until) wait_for_company = false;  // once: then fail fast
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    int c = 0;
    RunResult r = analytic_runner(sc, &c);
    ++calls;
    --running;
    return r;
  };
  Evaluator a(seq, runner), b(par, runner);
  a.set_quiet(true);
  b.set_quiet(true);
  const OptimiseResult ra = run_optimise(seq, a, {}, 1);
  const int sequential_calls = calls.exchange(0);
  most = 0;
  wait_for_company = true;
  const OptimiseResult rb = run_optimise(par, b, {}, 3);
  wait_for_company = false;
  EXPECT_GE(most.load(), 2);  // the three searches really overlapped
  // Each point simulated once in either run: the concurrent searches simulate no point
  // twice, and a repeat of a search is answered from its cache alone.
  EXPECT_GT(sequential_calls, 3);
  EXPECT_EQ(calls.exchange(0), sequential_calls);
  run_optimise(par, b, {}, 3);
  EXPECT_EQ(calls.load(), 0);
  ASSERT_EQ(ra.searches.size(), rb.searches.size());
  for (std::size_t i = 0; i < ra.searches.size(); ++i) {
    EXPECT_EQ(ra.searches[i].best_values, rb.searches[i].best_values);
    EXPECT_EQ(ra.searches[i].best_objective, rb.searches[i].best_objective);
    EXPECT_EQ(ra.searches[i].evaluations, rb.searches[i].evaluations);
  }
  EXPECT_EQ(ra.best, rb.best);
  // The table in the serial run's order, though the searches' points finished interleaved.
  ASSERT_EQ(ra.evaluations.size(), rb.evaluations.size());
  for (std::size_t k = 0; k < ra.evaluations.size(); ++k) {
    EXPECT_EQ(ra.evaluations[k].cache_key, rb.evaluations[k].cache_key) << k;
    EXPECT_EQ(ra.evaluations[k].request.search, rb.evaluations[k].request.search) << k;
    EXPECT_EQ(ra.evaluations[k].objective, rb.evaluations[k].objective) << k;
  }
  EXPECT_TRUE(std::is_sorted(rb.evaluations.begin(), rb.evaluations.end(),
                             [](const Evaluation& x, const Evaluation& y) { return x.request.search < y.request.search; }));
  EXPECT_EQ(ra.evaluations.size(), a.history().size());

  std::vector<PointRequest> batch;
  for (int k = 0; k < 12; ++k) batch.push_back({{0.2 + 0.05 * k, 0.5, 2.0 + k % 3}, 1});
  TempDir batch_dir;  // a cache of its own: none of the searches' points in it
  const Study fresh = read_study_file(write_study(batch_dir.path, block));
  Evaluator c(fresh, runner);
  c.set_quiet(true);
  std::vector<int> order;
  const auto evals = evaluate_points(batch, c, [&](int i, int, const Evaluation&) { order.push_back(i); }, 4);
  ASSERT_EQ(evals.size(), batch.size());
  for (std::size_t k = 0; k < batch.size(); ++k) {
    EXPECT_EQ(evals[k].request.values, batch[k].values);
    EXPECT_EQ(evals[k].objective, analytic(batch[k].values[0], 0.5, static_cast<int>(batch[k].values[2])));
    EXPECT_EQ(order[k], static_cast<int>(k));  // reported in request order
  }
  EXPECT_EQ(calls.exchange(0), 12);  // twelve distinct points, each simulated once
  evaluate_points(batch, c, [](int, int, const Evaluation&) {}, 4);
  EXPECT_EQ(calls.load(), 0);  // and then cached
}

// --threads N sets OpenMP's count on the calling thread only; the threads that run
// concurrent points must get the same count (else each takes every core).
TEST(Concurrency, ConcurrentPointsKeepTheCallersOpenMPThreadCount) {
  TempDir tmp;
  const Study s = read_study_file(write_study(tmp.path, R"("driver": "optimise")"));
  const int before = omp_get_max_threads();
  omp_set_num_threads(3);
  std::mutex m;
  std::vector<int> seen;
  Evaluator ev(s, [&](const engine::Scene& sc) {
    {
      std::lock_guard<std::mutex> g(m);
      seen.push_back(omp_get_max_threads());
    }
    int c = 0;
    return analytic_runner(sc, &c);
  });
  ev.set_quiet(true);
  std::vector<PointRequest> batch;
  for (int k = 0; k < 6; ++k) batch.push_back({{0.2 + 0.1 * k, 0.5, 2.0}, 1});
  evaluate_points(batch, ev, {}, 3);
  omp_set_num_threads(before);
  ASSERT_EQ(seen.size(), 6u);
  for (int t : seen) EXPECT_EQ(t, 3);
}

// The threads of a finished search are handed on: two searches at once, one of them quick,
// share the budget (1 thread x --concurrent, at most the cores); once the quick one has
// ended, the other's later points run on all of it. The caller's own count is left as it
// was. With --concurrent 2 for the two searches, and with 16 (more workers asked for than
// there are searches: the count of searches still running must start at 2, not 16, or
// the finished search's threads are never handed on).
TEST(Concurrency, AFinishedSearchHandsItsThreadsOn) {
  if (omp_get_num_procs() < 2) GTEST_SKIP() << "one core: nothing to hand on";
  TempDir tmp;
  const std::string path = write_study(
      tmp.path, R"("driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": 8})");
  std::string text;
  {
    std::ifstream f(path);
    text.assign(std::istreambuf_iterator<char>(f), {});
  }
  const std::string three = "[2, 3, 4]";
  text.replace(text.find(three), three.size(), "[2, 3]");
  std::ofstream(path) << text;
  for (const int concurrency : {2, 16}) {
    SCOPED_TRACE("--concurrent " + std::to_string(concurrency));
    Study s = read_study_file(path);
    s.cache_dir = (tmp.path / ("cache_" + std::to_string(concurrency))).string();
    const int before = omp_get_max_threads();
    omp_set_num_threads(1);
    std::mutex m;
    std::vector<int> quick_threads, slow_threads;
    std::atomic<int> quick_calls{0};
    Evaluator ev(s, [&](const engine::Scene& sc) {
      const bool quick = sc.baffles.count == 2;
      const int threads = omp_get_max_threads();
      {
        std::lock_guard<std::mutex> g(m);
        (quick ? quick_threads : slow_threads).push_back(threads);
      }
      if (quick) {
        ++quick_calls;
      } else if (slow_threads.size() == 1) {
        // Hold the slow search's first point until the quick search has gone quiet (ended).
        int seen = -1;
        for (int waited = 0; waited < 5000 && seen != quick_calls.load(); waited += 100) {
          seen = quick_calls.load();
          std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
      }
      int c = 0;
      return analytic_runner(sc, &c);
    });
    ev.set_quiet(true);
    const OptimiseResult r = run_optimise(s, ev, {}, concurrency);
    const int after = omp_get_max_threads();
    omp_set_num_threads(before);
    EXPECT_EQ(after, 1);
    ASSERT_EQ(r.searches.size(), 2u);
    ASSERT_GE(quick_threads.size(), 2u);
    ASSERT_GE(slow_threads.size(), 3u);
    // Two cores or more: the budget is min(1 x concurrency, cores) >= 2, shared by the two
    // searches, then the slow one's alone (at most what the budget holds).
    const int budget = std::min(concurrency, omp_get_num_procs());
    for (int t : quick_threads) EXPECT_EQ(t, budget / 2);
    EXPECT_EQ(slow_threads.front(), budget / 2);
    for (std::size_t k = 1; k < slow_threads.size(); ++k) EXPECT_EQ(slow_threads[k], budget) << "point " << k;
  }
}

// Two shards of a sample together are exactly the unsharded sample (job arrays).
TEST(Shards, TwoShardsOfASampleMakeTheWholeSample) {
  TempDir tmp;
  const fs::path p = tmp.path / "sample.json";
  std::ofstream(p) << R"({"name": "sample", "base_scene": {"drum": {"radius": 0.02, "length": 0.03},
     "particles": {"fill": 0.3}}, "cache_dir": ")" + (tmp.path / "cache").string() + R"(",
     "parameters": [{"name": "L_b/L", "min": 0.2, "max": 1.0}, {"name": "N_b", "values": [2, 4]}],
     "replicates": 2, "driver": "sample", "sample": {"method": "sobol", "points": 7, "seed": 3}})";
  const Study s = read_study_file(p.string());
  const auto all = sample_points(s);
  const auto a = shard_of(all, 0, 2), b = shard_of(all, 1, 2);
  ASSERT_EQ(a.size() + b.size(), all.size());
  for (std::size_t i = 0; i < all.size(); ++i) {
    const PointRequest& q = i % 2 == 0 ? a[i / 2] : b[i / 2];
    EXPECT_EQ(q.values, all[i].values);
    EXPECT_EQ(q.seed, all[i].seed);
  }
  EXPECT_THROW(shard_of(all, 2, 2), std::invalid_argument);
}

// --stop-after (Evaluator::set_stop_time): once the time has passed, no point is started;
// the points running then finish and are cached, the caller gets StopTimeReached, and a
// second run evaluates exactly the points that were left.
TEST(StopTime, NoPointStartsAfterItThePointsInFlightFinishAndAreCached) {
  TempDir tmp;
  const fs::path p = tmp.path / "sweep.json";
  std::ofstream(p) << R"({"name": "sweep", "base_scene": {"drum": {"radius": 0.02, "length": 0.03},
     "particles": {"fill": 0.3}}, "cache_dir": ")" + (tmp.path / "cache").string() + R"(",
     "parameters": [{"name": "L_b/L", "values": [0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]}],
     "driver": "sweep", "sweep": {}})";
  const Study s = read_study_file(p.string());
  const auto points = sweep_points(s);
  ASSERT_EQ(points.size(), 8u);
  // The first two points run together; the first moves the stop time to now once the
  // second has started, then both finish.
  std::atomic<int> started{0}, finished{0};
  Evaluator* evp = nullptr;
  auto runner = [&](const engine::Scene& sc) {
    const int me = started++;
    if (me == 0) {
      const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      while (started.load() < 2 && std::chrono::steady_clock::now() < give_up) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      evp->set_stop_time(std::chrono::steady_clock::now());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));  // still running at the stop
    int c = 0;
    RunResult r = analytic_runner(sc, &c);
    ++finished;
    return r;
  };
  Evaluator ev(s, runner);
  evp = &ev;
  ev.set_quiet(true);
  EXPECT_THROW(evaluate_points(points, ev, {}, 2), StopTimeReached);
  EXPECT_EQ(started.load(), 2);
  EXPECT_EQ(finished.load(), 2);  // in flight at the stop: finished, not abandoned
  std::size_t cached = 0;
  for (const auto& f : fs::directory_iterator(tmp.path / "cache")) cached += f.path().extension() == ".h5";
  EXPECT_EQ(cached, 2u);

  // Cache hits are still served after the stop time; only a miss is refused.
  Evaluator late(s, runner);
  late.set_quiet(true);
  late.set_stop_time(std::chrono::steady_clock::now());
  int hits = 0;
  for (const PointRequest& q : points) {
    try {
      hits += late.evaluate(q).cache_hit ? 1 : 0;
    } catch (const StopTimeReached& e) {
      EXPECT_NE(std::string(e.what()).find("not started"), std::string::npos);
    }
  }
  EXPECT_EQ(hits, 2);
  EXPECT_EQ(started.load(), 2);

  // The rerun without a stop time evaluates the six that were left, and only those.
  Evaluator again(s, runner);
  again.set_quiet(true);
  const auto evals = evaluate_points(points, again, {}, 2);
  EXPECT_EQ(again.hits(), 2);
  EXPECT_EQ(again.misses(), 6);
  EXPECT_EQ(started.load(), 8);
  for (std::size_t k = 0; k < points.size(); ++k) {
    const engine::Scene sc = scene_for_point(s, points[k].values, points[k].seed);
    EXPECT_EQ(evals[k].objective, analytic(sc.baffles.length_ratio, sc.baffles.width_ratio, sc.baffles.count))
        << "point " << k;
  }
}

// The stop time and bad input reach an optimisation's caller as themselves: NLopt's C++
// wrapper would turn an exception of the objective into a generic "nlopt failure" stop
// of that search.
TEST(StopTime, AnOptimisationStopsAndBadInputIsBadInput) {
  TempDir tmp;
  const Study s = read_study_file(write_study(
      tmp.path, R"("driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": 40})"));
  int calls = 0;
  Evaluator* evp = nullptr;
  Evaluator ev(s, [&](const engine::Scene& sc) {
    RunResult r = analytic_runner(sc, &calls);
    if (calls == 5) evp->set_stop_time(std::chrono::steady_clock::now());
    return r;
  });
  evp = &ev;
  ev.set_quiet(true);
  EXPECT_THROW(run_optimise(s, ev, {}), StopTimeReached);
  EXPECT_EQ(calls, 5);

  // The rerun replays the first five from the cache (NLopt is deterministic) and goes on.
  int calls_again = 0;
  Evaluator again(s, [&](const engine::Scene& sc) { return analytic_runner(sc, &calls_again); });
  again.set_quiet(true);
  const OptimiseResult r = run_optimise(s, again, {});
  EXPECT_EQ(again.hits(), 5);
  EXPECT_EQ(calls_again, again.misses());
  EXPECT_GT(calls_again, 0);
  ASSERT_EQ(r.searches.size(), 3u);

  TempDir other;
  const Study s2 = read_study_file(write_study(
      other.path, R"("driver": "optimise", "optimise": {"algorithm": "LN_BOBYQA", "maxeval": 40})"));
  Evaluator bad2(s2, [](const engine::Scene&) -> RunResult {
    throw engine::InputError("scene.json", "/baffles/width_ratio", "synthetic bad input");
  });
  bad2.set_quiet(true);
  try {
    run_optimise(s2, bad2, {});
    FAIL() << "bad input was swallowed";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.json_path(), "/baffles/width_ratio");
  }
}

// SPEC §6: a run that ends below the level is censored and scored by the fitted
// extrapolation, whichever objective the study names. An exact exponential approach
// M = 1 - exp(-k t), sampled every 0.05 s, fits to t90 = ln(10) / k and t95 = ln(20) / k.
TEST(Objective, CensoredRawTimesAreTheFittedExtrapolation) {
  const double k = 0.2;  // 1/s: t90 = 11.5 s, t95 = 15.0 s
  auto run_until = [&](double t_end) {
    RunResult r;
    r.status = RunStatus::Ok;
    objectives::MixingCurve c;
    for (double t = 0.0; t <= t_end + 1e-9; t += 0.05) {
      c.time.push_back(t);
      c.index.push_back(1.0 - std::exp(-k * t));
    }
    r.mixing = objectives::mixing_time(c, 0.9, 0.0);
    r.mixing95 = objectives::mixing_time(c, 0.95, 0.0);
    return r;
  };
  const RunResult short_run = run_until(8.0);  // reaches neither level
  ASSERT_FALSE(short_run.mixing.reached);
  EXPECT_NEAR(objective_value(short_run, "t90_raw"), std::log(10.0) / k, 1e-6);
  EXPECT_NEAR(objective_value(short_run, "t95_raw"), std::log(20.0) / k, 1e-6);
  EXPECT_EQ(objective_value(short_run, "t90_raw"), objective_value(short_run, "t90_fit"));
  const RunResult middle = run_until(13.0);  // reaches 0.9, not 0.95
  ASSERT_TRUE(middle.mixing.reached);
  ASSERT_FALSE(middle.mixing95.reached);
  EXPECT_NEAR(objective_value(middle, "t90_raw"), std::log(10.0) / k, 0.05);  // a sample
  EXPECT_NEAR(objective_value(middle, "t95_raw"), std::log(20.0) / k, 1e-6);
}

// The objective k is a rate, maximised: the drivers minimise -k (the value stored), and
// what the commands print is k itself in 1/s, not "-0.2 s". The same exact exponential as
// above: its fitted k is 0.2 1/s.
TEST(Objective, RateIsMinimisedAsMinusKAndPrintedAsK) {
  RunResult r;
  r.status = RunStatus::Ok;
  objectives::MixingCurve c;
  for (double t = 0.0; t <= 20.0 + 1e-9; t += 0.05) {
    c.time.push_back(t);
    c.index.push_back(1.0 - std::exp(-0.2 * t));
  }
  r.mixing = objectives::mixing_time(c, 0.9, 0.0);
  const double stored = objective_value(r, "k");
  EXPECT_NEAR(stored, -0.2, 1e-6);
  EXPECT_EQ(objective_text("k", stored), "k = 0.2 1/s");
  EXPECT_EQ(objective_text("t90_fit", objective_value(r, "t90_fit")), "t90_fit = 11.51 s");
  EXPECT_EQ(objective_text("k", HUGE_VAL), "no k");  // a search without a finite point
  EXPECT_EQ(objective_text("t90_fit", std::nan("")), "no t90_fit");
}
