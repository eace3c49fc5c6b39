// The study verbs end to end through the executable on a tiny real sweep (CPU): tables
// and plots produced; a sweep killed with SIGKILL loses no completed point and a rerun
// completes it from the cache; bad study files exit 2 and write nothing.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <functional>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include "engine/backends.hpp"
#include "engine/errors.hpp"
#include "study/hdf5_file.hpp"
#include "study/result_record.hpp"
#include "study/study_file.hpp"
#include "csv_rows.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kTumbler = TUMBLER_EXECUTABLE;
const std::string kStudy = std::string(TUMBLER_SOURCE_DIR) + "/studies/smoke_sweep.json";

struct Outcome {
  int code = -1;
  std::string err;
};

// env: "NAME=value ..." set for this command only (none when empty).
Outcome run(const std::string& args, const fs::path& dir, const std::string& env = "") {
  const fs::path err = dir / "stderr.txt";
  const std::string cmd = "cd '" + dir.string() + "' && " + (env.empty() ? "" : "env " + env + " ") + "'" +
                          kTumbler + "' " + args + " > /dev/null 2> '" + err.string() + "'";
  const int status = std::system(cmd.c_str());
  Outcome o;
  o.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream f(err);
  std::stringstream ss;
  ss << f.rdbuf();
  o.err = ss.str();
  return o;
}

std::map<std::string, std::string> cache_files(const fs::path& cache) {
  std::map<std::string, std::string> out;
  if (!fs::exists(cache)) return out;
  for (const auto& e : fs::directory_iterator(cache)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name.size() == 19 && name.substr(16) == ".h5") {
      std::ifstream f(e.path(), std::ios::binary);
      std::stringstream ss;
      ss << f.rdbuf();
      out[name] = ss.str();
    }
  }
  return out;
}

}  // namespace

TEST(StudyCli, TinySweepWritesTablesAndPlots) {
  // The plots need Debian's python3-matplotlib (scripts/setup.sh installs it); a machine
  // without it (the GPU test machine) sweeps with --no-plots and checks the tables only.
  const bool plots = std::system("/usr/bin/python3 -c 'import matplotlib' > /dev/null 2>&1") == 0;
  TempDir tmp;
  const Outcome o = run("sweep '" + kStudy + "' --cache cache --out report --threads 1" +
                            std::string(plots ? "" : " --no-plots"),
                        tmp.path);
  ASSERT_EQ(o.code, 0) << o.err;
  // It starts by saying which backend and cache it uses (the smoke study names cpu).
  EXPECT_EQ(o.err.rfind("smoke_sweep: backend cpu; cache cache\n", 0), 0u) << o.err;
  EXPECT_EQ(cache_files(tmp.path / "cache").size(), 4u);
  for (const char* f : {"evaluations.csv", "evaluations.h5", "curves.csv"}) {
    EXPECT_TRUE(fs::exists(tmp.path / "report" / f)) << f;
  }
  for (const char* f : {"mixing_curves.png", "history.png", "objective_vs_L_b_L.png", "objective_vs_N_b.png"}) {
    EXPECT_EQ(fs::exists(tmp.path / "report" / f), plots) << f;
  }
  std::ifstream csv(tmp.path / "report" / "evaluations.csv");
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 5);  // header + 4 evaluations

  // `report` reads the same table back from the cache without evaluating anything.
  const Outcome r = run("report '" + kStudy + "' --cache cache --out again --no-plots", tmp.path);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("4 of 4 evaluations from the cache, 0 not evaluated"), std::string::npos) << r.err;

  // backend auto says what it became: cuda where a device is usable, else cpu and why (a
  // study sized for a GPU would run on the CPU without a word). All four are cache hits.
  const Outcome a = run("sweep '" + kStudy + "' --cache cache --out auto --no-plots --backend auto", tmp.path);
  ASSERT_EQ(a.code, 0) << a.err;
  std::string why;
  const std::string became = engine::cuda_backend_available(&why) ? "backend auto -> cuda; cache cache\n"
                                                                  : "backend auto -> cpu (no usable CUDA device: ";
  EXPECT_EQ(a.err.rfind("smoke_sweep: " + became, 0), 0u) << a.err;

  // The plot script takes the study's name and the output path as arguments, never through
  // a shell (a name with a quote broke the command, and `$(...)` in it ran); --quiet names
  // no plot written.
  if (plots) {
    nlohmann::json quoted = nlohmann::json::parse(std::ifstream(kStudy));
    quoted["name"] = "it's $(touch pwned)";
    quoted["base_scene"] = std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/tiny_baffled.json";
    std::ofstream(tmp.path / "quoted.json") << quoted.dump();
    const Outcome q = run("report quoted.json --cache cache --out \"o'ut\" --quiet", tmp.path);
    ASSERT_EQ(q.code, 0) << q.err;
    EXPECT_TRUE(fs::exists(tmp.path / "o'ut" / "history.png"));
    EXPECT_FALSE(fs::exists(tmp.path / "pwned"));
    EXPECT_EQ(q.err.find("wrote"), std::string::npos) << q.err;
  }

  // A corrupt entry is bad input by default: report and sweep stop with exit 2 naming the
  // file, leave it byte for byte as it is and evaluate nothing. With --quarantine-corrupt,
  // report (which only reads the cache) says so even under --quiet, lists the point as
  // missing and leaves the file as it is; the sweep moves it to the quarantine and
  // evaluates the point again.
  const auto entries = cache_files(tmp.path / "cache");
  ASSERT_EQ(entries.size(), 4u);
  const fs::path bad = tmp.path / "cache" / entries.begin()->first;
  {
    std::ofstream f(bad, std::ios::binary | std::ios::trunc);
    f << entries.begin()->second.substr(0, entries.begin()->second.size() / 2);
  }
  const std::string truncated = cache_files(tmp.path / "cache").at(entries.begin()->first);
  for (const char* verb : {"report", "sweep"}) {
    const Outcome stop = run(std::string(verb) + " '" + kStudy + "' --cache cache --out stopped --no-plots --quiet" +
                                 (std::string(verb) == "sweep" ? " --threads 1" : ""),
                             tmp.path);
    EXPECT_EQ(stop.code, 2) << verb << ": " << stop.err;
    // The file as the command names it: under --cache cache, relative to the working directory.
    EXPECT_NE(stop.err.find((fs::path("cache") / bad.filename()).string() + ": /: expected a valid cache record"),
              std::string::npos)
        << stop.err;
    EXPECT_NE(stop.err.find("--quarantine-corrupt"), std::string::npos) << stop.err;
    // The file named once (its reason said "result file 'X': file 'X' is damaged"), and what
    // was not done as this verb would have done it: report evaluates nothing anyway.
    const std::string name = bad.filename().string();
    EXPECT_EQ(stop.err.find(name), stop.err.rfind(name)) << stop.err;
    EXPECT_NE(stop.err.find(std::string(verb) == "report" ? "nothing was written" : "its point was not evaluated"),
              std::string::npos)
        << stop.err;
    EXPECT_EQ(cache_files(tmp.path / "cache").at(entries.begin()->first), truncated) << verb;
    EXPECT_EQ(cache_files(tmp.path / "cache").size(), 4u) << verb;
    EXPECT_FALSE(fs::exists(tmp.path / "cache" / "quarantine")) << verb;
    EXPECT_FALSE(fs::exists(tmp.path / "stopped" / "evaluations.csv")) << verb;
  }
  const Outcome q =
      run("report '" + kStudy + "' --cache cache --out again --no-plots --quiet --quarantine-corrupt", tmp.path);
  EXPECT_EQ(q.code, 0) << q.err;
  EXPECT_NE(q.err.find(bad.filename().string()), std::string::npos) << q.err;
  EXPECT_NE(q.err.find("left in place"), std::string::npos) << q.err;
  EXPECT_EQ(cache_files(tmp.path / "cache").at(entries.begin()->first), truncated);
  EXPECT_FALSE(fs::exists(tmp.path / "cache" / "quarantine"));
  const auto again = tumbler_test::read_csv_rows(tmp.path / "again" / "evaluations.csv");
  int missing = 0;
  for (const auto& row : again) missing += row.at("status") == "not_evaluated";
  EXPECT_EQ(missing, 1);
  const Outcome s2 = run("sweep '" + kStudy + "' --cache cache --out report --no-plots --quiet --threads 1 --quarantine-corrupt",
                        tmp.path);
  EXPECT_EQ(s2.code, 0) << s2.err;
  EXPECT_TRUE(fs::is_directory(tmp.path / "cache" / "quarantine"));
  EXPECT_EQ(cache_files(tmp.path / "cache").size(), 4u);
  if (!plots) GTEST_SKIP() << "tables checked; the plots need python3-matplotlib";
}

TEST(StudyCli, SweepKilledMidwayResumesWithoutLosingPoints) {
  TempDir tmp;
  const fs::path cache = tmp.path / "cache";
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    if (chdir(tmp.path.c_str()) != 0) _exit(99);
    execl(kTumbler.c_str(), kTumbler.c_str(), "sweep", kStudy.c_str(), "--cache", "cache",
          "--out", "report", "--quiet", "--no-plots", "--threads", "1", static_cast<char*>(nullptr));
    _exit(98);
  }
  // Kill it as soon as the first point is stored (or give up after 60 s).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (cache_files(cache).empty() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  const auto before = cache_files(cache);
  ASSERT_GE(before.size(), 1u);
  ASSERT_LT(before.size(), 4u) << "the sweep finished before it could be killed";

  const Outcome o = run("sweep '" + kStudy + "' --cache cache --out report --no-plots --threads 1", tmp.path);
  ASSERT_EQ(o.code, 0) << o.err;
  const auto after = cache_files(cache);
  EXPECT_EQ(after.size(), 4u);
  for (const auto& [name, bytes] : before) {
    ASSERT_TRUE(after.count(name)) << name << " was lost";
    EXPECT_EQ(after.at(name), bytes) << name << " was rewritten instead of reused";
  }
  const std::string hits = std::to_string(before.size()) + (before.size() == 1 ? " cache hit, " : " cache hits, ") +
                           std::to_string(4 - before.size()) + " evaluated";
  EXPECT_NE(o.err.find(hits), std::string::npos) << o.err;
}

namespace {

std::string read_file(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::size_t count_of(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// Starts `tumbler sweep STUDY` (2 points at once, stderr into err), waits until stderr holds
// `ready` twice (both points under way; with `ready` empty, until the cache's checkpoint
// folder exists, which the study's setup makes after the handlers are installed, and 1.5 s
// more, by which the two points are rotating), sends `sig` twice 200 ms apart (the second
// must change nothing) and returns the exit code (-1: killed, or still running after 60 s).
int sweep_until_signalled(const fs::path& dir, const std::string& study, const std::string& ready, int sig,
                          const fs::path& err) {
  const pid_t pid = fork();
  if (pid < 0) return -2;
  if (pid == 0) {
    if (chdir(dir.c_str()) != 0) _exit(99);
    if (!std::freopen(err.c_str(), "w", stderr)) _exit(97);
    execl(kTumbler.c_str(), kTumbler.c_str(), "sweep", study.c_str(), "--cache", "cache", "--out", "report",
          "--no-plots", "--threads", "1", "--concurrent", "2", "--checkpoint-every", "1000",
          static_cast<char*>(nullptr));
    _exit(98);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  auto wait_for = [&](const std::function<bool()>& ok) {
    while (!ok() && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
  };
  if (ready.empty()) {
    wait_for([&] { return fs::exists(dir / "cache" / "checkpoints"); });
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  } else {
    wait_for([&] { return count_of(read_file(err), ready) >= 2; });
  }
  kill(pid, sig);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(pid, sig);  // a second delivery (as from `timeout` and the process group) changes nothing
  int status = 0;
  const auto stop_by = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > stop_by) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

// SIGTERM / SIGINT (study/interrupt.hpp): the two running points write their checkpoints
// at their next sample and stop, the third point is not started, nothing is cached as a
// result, exit 4; the same command continues both points from their checkpoints, and
// stops again the same way on SIGINT, writing both checkpoints anew. The periodic
// checkpoints are off in effect (--checkpoint-every 1000 s), so the files are written
// only because of the signals.
TEST(StudyCli, SignalCheckpointsRunningPointsAndExitsFour) {
  TempDir tmp;
  const fs::path study = tmp.path / "long_points.json";
  std::ofstream(study) << R"({"name": "long_points", "base_scene": ")" << TUMBLER_SOURCE_DIR
                       << R"(/tests/scenes/tiny_baffled.json",
      "scene_overrides": {"time": {"t_max": 60.0}},
      "parameters": [{"name": "N_b", "values": [2, 3, 4]}],
      "backend": "cpu", "driver": "sweep", "sweep": {}})";
  const fs::path checkpoints = tmp.path / "cache" / "checkpoints";
  auto checkpoint_times = [&] {
    std::map<std::string, fs::file_time_type> out;
    if (fs::exists(checkpoints))
      for (const auto& e : fs::directory_iterator(checkpoints))
        if (e.path().extension() == ".h5") out[e.path().filename().string()] = e.last_write_time();
    return out;
  };

  const fs::path err1 = tmp.path / "err1.txt";
  const int first = sweep_until_signalled(tmp.path, study.string(), "", SIGTERM, err1);
  const std::string e1 = read_file(err1);
  EXPECT_EQ(first, 4) << e1;
  EXPECT_NE(e1.find("stopped by a signal: SIGTERM"), std::string::npos) << e1;
  EXPECT_NE(e1.find("Run the same command again to continue"), std::string::npos) << e1;
  const auto written = checkpoint_times();
  EXPECT_EQ(written.size(), 2u) << e1;
  EXPECT_TRUE(cache_files(tmp.path / "cache").empty()) << "an interrupted run was stored as a result";
  EXPECT_FALSE(fs::exists(tmp.path / "report" / "evaluations.csv"));

  const fs::path err2 = tmp.path / "err2.txt";
  const int second =
      sweep_until_signalled(tmp.path, study.string(), "continuing from checkpoint", SIGINT, err2);
  const std::string e2 = read_file(err2);
  EXPECT_EQ(second, 4) << e2;
  EXPECT_EQ(count_of(e2, "continuing from checkpoint"), 2u) << e2;
  EXPECT_NE(e2.find("stopped by a signal: SIGINT"), std::string::npos) << e2;
  const auto rewritten = checkpoint_times();
  ASSERT_EQ(rewritten.size(), 2u) << e2;
  for (const auto& [name, when] : written) {
    ASSERT_TRUE(rewritten.count(name)) << name;
    EXPECT_GT(rewritten.at(name), when) << name << " was not written again at the SIGINT";
  }
  EXPECT_TRUE(cache_files(tmp.path / "cache").empty());
}

// --stop-after: a sweep told to start nothing after 0 s evaluates nothing, writes no table
// and exits 4 with a message saying how to continue; after the full run, the same option
// only serves cache hits and the table is written (exit 0).
TEST(StudyCli, StopAfterStartsNoPointLaterAndExitsFour) {
  TempDir tmp;
  const Outcome stopped =
      run("sweep '" + kStudy + "' --cache cache --out report --no-plots --threads 1 --stop-after 0", tmp.path);
  EXPECT_EQ(stopped.code, 4) << stopped.err;
  EXPECT_NE(stopped.err.find("stopped by --stop-after 0 s"), std::string::npos) << stopped.err;
  EXPECT_NE(stopped.err.find("Run the same command again to continue"), std::string::npos) << stopped.err;
  // The point not started is named by its parameters (the smoke sweep's first: L_b/L = 0.5,
  // N_b = 2), not by its cache key alone.
  EXPECT_NE(stopped.err.find("when point L_b/L=0.5 N_b=2 (seed "), std::string::npos) << stopped.err;
  EXPECT_TRUE(cache_files(tmp.path / "cache").empty());
  EXPECT_FALSE(fs::exists(tmp.path / "report" / "evaluations.csv"));

  // A study of the base case at the screening level says, before any point runs, that its
  // step lies above the Hertz criterion (1.6 dt_H, study/fidelity_levels.cpp: 2e-5 s against
  // dt_H = 1.27e-5 s, SPEC §5) as the level allows.
  const fs::path screening = tmp.path / "screening.json";
  std::ofstream(screening) << R"({"name": "screening", "base_scene": ")" << TUMBLER_SOURCE_DIR
                           << R"(/studies/base_case.json", "fidelity": "screening",
      "parameters": [{"name": "N_b", "values": [2, 4]}],
      "backend": "cpu", "driver": "sweep", "sweep": {}})";
  const Outcome level = run("sweep '" + screening.string() + "' --cache cache --out screened --no-plots --stop-after 0", tmp.path);
  EXPECT_EQ(level.code, 4) << level.err;
  EXPECT_NE(level.err.find("fidelity screening: dt = 2e-05 s, 1.58 dt_H"), std::string::npos) << level.err;
  EXPECT_NE(level.err.find("above min(dt_R, dt_H), as the level allows"), std::string::npos) << level.err;
  EXPECT_TRUE(cache_files(tmp.path / "cache").empty());

  ASSERT_EQ(run("sweep '" + kStudy + "' --cache cache --out report --no-plots --threads 1", tmp.path).code, 0);
  fs::remove_all(tmp.path / "report");
  const Outcome hits =
      run("sweep '" + kStudy + "' --cache cache --out report --no-plots --threads 1 --stop-after 0", tmp.path);
  EXPECT_EQ(hits.code, 0) << hits.err;
  EXPECT_NE(hits.err.find("4 cache hits, 0 evaluated"), std::string::npos) << hits.err;
  EXPECT_TRUE(fs::exists(tmp.path / "report" / "evaluations.csv"));

  const Outcome negative =
      run("sweep '" + kStudy + "' --cache cache --out report --no-plots --stop-after -1", tmp.path);
  EXPECT_EQ(negative.code, 2) << negative.err;
  // NaN passes a "not below 0" check and would silently mean "never".
  for (const char* option : {"--stop-after", "--checkpoint-every"}) {
    fs::remove_all(tmp.path / "fresh");
    const Outcome nan = run("sweep '" + kStudy + "' --cache fresh --out report --no-plots " + option + " nan", tmp.path);
    EXPECT_EQ(nan.code, 2) << option << ": " << nan.err;
    EXPECT_NE(nan.err.find(option), std::string::npos) << nan.err;
    EXPECT_FALSE(fs::exists(tmp.path / "fresh")) << option;
  }
}

// A cache or report directory that cannot be made (a file in its place or on its path)
// is bad input naming the option, before anything runs; a command that only reads the
// cache (report, confirm) makes no directory for it.
TEST(StudyCli, OutputDirectoriesAreCheckedAndReadersMakeNone) {
  TempDir tmp;
  { std::ofstream(tmp.path / "a_file") << "x"; }
  for (const std::string& bad : {std::string("--cache a_file"), std::string("--cache a_file/sub"),
                                 std::string("--out a_file"), std::string("--out a_file/sub")}) {
    const Outcome o = run("sweep '" + kStudy + "' --no-plots --threads 1 " +
                              (bad.rfind("--cache", 0) == 0 ? "--out report " : "--cache cache ") + bad,
                          tmp.path);
    EXPECT_EQ(o.code, 2) << bad << ": " << o.err;
    EXPECT_NE(o.err.find("command line: " + bad.substr(0, bad.find(' ')) + ": expected an output directory"),
              std::string::npos)
        << o.err;
    EXPECT_FALSE(fs::exists(tmp.path / "cache")) << bad;
    EXPECT_FALSE(fs::exists(tmp.path / "report")) << bad;
  }
  // report only reads the cache: a file in its place is refused, a missing one is not made.
  const Outcome report_file = run("report '" + kStudy + "' --no-plots --cache a_file --out report", tmp.path);
  EXPECT_EQ(report_file.code, 2) << report_file.err;
  EXPECT_NE(report_file.err.find("command line: --cache: expected the cache directory, found a file"), std::string::npos)
      << report_file.err;
  // A missing cache is most likely a mistyped one, and its report (every point not
  // evaluated) would replace a real one at the same --out: bad input, nothing written.
  const Outcome report_none = run("report '" + kStudy + "' --no-plots --quiet --cache no_cache --out report", tmp.path);
  EXPECT_EQ(report_none.code, 2) << report_none.err;
  EXPECT_NE(report_none.err.find("command line: --cache: expected an existing cache directory: 'no_cache' does not exist"),
            std::string::npos)
      << report_none.err;
  EXPECT_FALSE(fs::exists(tmp.path / "no_cache"));
  EXPECT_FALSE(fs::exists(tmp.path / "report"));
  // An existing cache without this study's points: every point listed as not evaluated,
  // with no results: empty cells, not a default result's zeros.
  fs::create_directory(tmp.path / "other_cache");
  const Outcome report_empty = run("report '" + kStudy + "' --no-plots --quiet --cache other_cache --out report", tmp.path);
  EXPECT_EQ(report_empty.code, 0) << report_empty.err;
  const auto rows = tumbler_test::read_csv_rows(tmp.path / "report" / "evaluations.csv");
  EXPECT_EQ(rows.size(), 4u);
  for (const auto& row : rows) {
    EXPECT_EQ(row.at("status"), "not_evaluated");
    for (const char* column : {"objective", "t90_raw_s", "t90_fit_s", "t95_fit_s", "k_per_s", "m0", "censored",
                               "particle_count", "total_wall_s", "particle_steps_per_s", "physics_version"}) {
      EXPECT_EQ(row.at(column), "") << column;
    }
    EXPECT_FALSE(row.at("N_b").empty());  // the point's parameters are there
  }
  fs::remove_all(tmp.path / "report");
  const Outcome confirm = run("confirm '" + kStudy + "' --cache empty_cache --out confirmed", tmp.path);
  EXPECT_EQ(confirm.code, 2) << confirm.err;
  EXPECT_FALSE(fs::exists(tmp.path / "empty_cache"));
  EXPECT_FALSE(fs::exists(tmp.path / "confirmed"));
}

TEST(StudyCli, BadStudyFilesExitTwoAndWriteNothing) {
  TempDir tmp;
  const fs::path dir = fs::path(TUMBLER_SOURCE_DIR) / "tests" / "bad_studies";
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".json") continue;
    ++files;
    // What the study reader says in-process (test_study_file.cpp holds each file's pointer
    // and words): the command line must print exactly that, naming the file at fault (the
    // study, or the base scene it points to), the field and what was expected.
    std::string expected_what;
    try {
      study::read_study_file(e.path().string());
    } catch (const engine::InputError& error) {
      expected_what = error.what();
    }
    ASSERT_FALSE(expected_what.empty()) << e.path() << " is read without an error";
    for (const char* verb : {"sweep", "optimise", "report"}) {
      const Outcome o = run(std::string(verb) + " '" + e.path().string() + "' --cache cache --out out", tmp.path);
      EXPECT_EQ(o.code, 2) << verb << " " << e.path() << ": " << o.err;
      EXPECT_NE(o.err.find(expected_what), std::string::npos) << "expected " << expected_what << "\nin " << o.err;
      EXPECT_FALSE(fs::exists(tmp.path / "cache")) << e.path();
      EXPECT_FALSE(fs::exists(tmp.path / "out")) << e.path();
    }
  }
  EXPECT_GE(files, 15);
}

// Job-array mode: two shards run separately, then `report` gathers every point.
TEST(StudyCli, ShardsThenReportGatherEveryPoint) {
  TempDir tmp;
  for (const char* shard : {"0/2", "1/2"}) {
    // The second shard names an output directory: the hint to report carries it too.
    const bool out = std::string(shard) == "1/2";
    const Outcome o = run("sweep '" + kStudy + "' --cache cache --shard " + shard + " --threads 1" +
                              (out ? " --out gathered" : ""),
                          tmp.path);
    ASSERT_EQ(o.code, 0) << o.err;
    EXPECT_NE(o.err.find("`tumbler report " + kStudy + " --cache 'cache'" + (out ? " --out 'gathered'" : "") +
                         "` gathers all shards"),
              std::string::npos)
        << o.err;
    if (std::string(shard) == "0/2") {
      // Half the points are in: the report counts both kinds.
      const Outcome half = run("report '" + kStudy + "' --cache cache --out half --no-plots", tmp.path);
      ASSERT_EQ(half.code, 0) << half.err;
      EXPECT_NE(half.err.find("2 of 4 evaluations from the cache, 2 not evaluated"), std::string::npos)
          << half.err;
    }
  }
  EXPECT_EQ(cache_files(tmp.path / "cache").size(), 4u);
  const Outcome r = run("report '" + kStudy + "' --cache cache --out report --no-plots", tmp.path);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("4 of 4 evaluations from the cache, 0 not evaluated"), std::string::npos) << r.err;
  EXPECT_EQ(run("sweep '" + kStudy + "' --cache cache --shard 2/2", tmp.path).code, 2);

  // A Slurm job array's task is the shard when --shard is not given; an optimisation,
  // which is not split, takes none (an array may run one optimisation per task), and a
  // task outside the array is an error naming the variable.
  const std::string task_1_of_2 = "SLURM_ARRAY_TASK_ID=1 SLURM_ARRAY_TASK_COUNT=2 SLURM_ARRAY_TASK_MIN=0";
  const std::string sweep = "sweep '" + kStudy + "' --cache slurm_cache --out slurm --no-plots --threads 1";
  const Outcome task = run(sweep, tmp.path, task_1_of_2);
  EXPECT_EQ(task.code, 0) << task.err;
  EXPECT_EQ(cache_files(tmp.path / "slurm_cache").size(), 2u);
  const Outcome outside = run(sweep, tmp.path, "SLURM_ARRAY_TASK_ID=5 SLURM_ARRAY_TASK_COUNT=2");
  EXPECT_EQ(outside.code, 2) << outside.err;
  EXPECT_NE(outside.err.find("environment: SLURM_ARRAY_TASK_ID: expected a job array's task"), std::string::npos)
      << outside.err;
  // Not a whole number: refused, where atoi read "x" as task 0 and "1x" as task 1, so that
  // every task of a mistyped array ran the same shard.
  for (const char* id : {"x", "1x", "1.5", ""}) {
    const Outcome typo = run(sweep, tmp.path, std::string("SLURM_ARRAY_TASK_ID='") + id + "' SLURM_ARRAY_TASK_COUNT=2");
    EXPECT_EQ(typo.code, 2) << id << ": " << typo.err;
    EXPECT_NE(typo.err.find("environment: SLURM_ARRAY_TASK_ID: expected a whole number >= 0"), std::string::npos)
        << typo.err;
  }
  const Outcome min_typo = run(sweep, tmp.path, "SLURM_ARRAY_TASK_ID=1 SLURM_ARRAY_TASK_MIN=o SLURM_ARRAY_TASK_COUNT=2");
  EXPECT_EQ(min_typo.code, 2) << min_typo.err;
  EXPECT_NE(min_typo.err.find("SLURM_ARRAY_TASK_MIN: expected a whole number"), std::string::npos) << min_typo.err;
  EXPECT_EQ(cache_files(tmp.path / "slurm_cache").size(), 2u);  // none of them ran a point
  {
    std::ofstream f(tmp.path / "optimise.json");
    f << R"({"name": "opt", "base_scene": ")" << TUMBLER_SOURCE_DIR << R"(/tests/scenes/tiny_baffled.json",
      "parameters": [{"name": "L_b/L", "min": 0.4, "max": 1.0}, {"name": "N_b", "values": [2]}],
      "driver": "optimise", "optimise": {"maxeval": 2}})";
  }
  // --stop-after 0 starts no point: exit 4, where a shard taken from the array would be 2.
  const Outcome opt = run("optimise optimise.json --cache opt_cache --out opt --no-plots --stop-after 0", tmp.path,
                          task_1_of_2);
  EXPECT_EQ(opt.code, 4) << opt.err;
  EXPECT_EQ(opt.err.find("--shard"), std::string::npos) << opt.err;
}

// ---------------------------------------------------------------------------------------
// Issue 5: every unstable setting of a stability-map-like sweep is caught before it writes
// a result. A tiny drum of soft grains (Y = 2e6 and 5e6 Pa, dt_H = 4.0e-5 and 2.5e-5 s) at
// dt = 4e-6 s (dt_H/10 and dt_H/6.3: stable) and dt = 5e-4 s (12.5 and 19.7 dt_H, past the
// measured boundary of 5-7 dt_H, docs/speed_accuracy.md): the unstable points are
// stored with status "unstable" in the cache and the report, their objective is empty
// (never "nan" or a number), the sweep itself succeeds, and the stable points have a
// finite objective.
namespace {

using tumbler_test::csv_fields;
using tumbler_test::read_csv_rows;

// Bad input: exit 2, a message containing `names`, and no report directory `out`.
void expect_bad_input(const Outcome& o, const std::string& names, const fs::path& out) {
  EXPECT_EQ(o.code, 2) << o.err;
  EXPECT_NE(o.err.find(names), std::string::npos) << o.err;
  EXPECT_FALSE(fs::exists(out)) << out;
}

}  // namespace

TEST(StudyCli, StabilitySweepStoresUnstablePointsAndNeverANanObjective) {
  TempDir tmp;
  const fs::path study = tmp.path / "stability.json";
  {
    std::ofstream f(study);
    f << R"({
      "name": "stability",
      "base_scene": {
        "name": "tiny",
        "drum": {"radius": 0.012, "length": 0.012},
        "baffles": {"arrangement": "none"},
        "particles": {"diameter": 0.003, "fill": 0.3, "youngs_modulus": 2e6},
        "time": {"dt": 4e-6, "t_max": 0.1, "allow_unstable_dt": true},
        "settling": {"min_time": 0.05, "max_time": 0.1},
        "mixing": {"sample_interval": 0.05, "cell_size_d": 2, "n_min": 2}
      },
      "parameters": [
        {"path": "/time/dt", "values": [4e-6, 5e-4]},
        {"path": "/particles/youngs_modulus", "values": [2e6, 5e6]}
      ],
      "driver": "sweep"
    })";
  }
  const Outcome o = run("sweep '" + study.string() + "' --cache cache --out report --no-plots --quiet --threads 1",
                        tmp.path);
  ASSERT_EQ(o.code, 0) << o.err;

  std::ifstream csv(tmp.path / "report" / "evaluations.csv");
  std::string line;
  ASSERT_TRUE(std::getline(csv, line));
  const std::vector<std::string> header = csv_fields(line);
  std::map<std::string, std::size_t> col;
  for (std::size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  for (const char* c : {"/time/dt", "status", "objective", "message", "instability_cause", "cache_key"})
    ASSERT_TRUE(col.count(c)) << c;
  // evaluations.h5 holds the same table: an unstable row's objective is NaN there (no
  // value, as the empty CSV cell), every other row's a finite number.
  std::vector<double> h5_objective;
  {
    const auto guard = study::h5::lock();
    const study::h5::File f =
        study::h5::File::open_read_only((tmp.path / "report" / "evaluations.h5").string());
    h5_objective = f.open_group("table").read_doubles("objective");
  }
  std::size_t row_index = 0;
  int unstable = 0, stable = 0;
  for (; std::getline(csv, line); ++row_index) {
    const std::vector<std::string> row = csv_fields(line);
    ASSERT_EQ(row.size(), header.size()) << line;
    ASSERT_LT(row_index, h5_objective.size());
    EXPECT_EQ(std::isnan(h5_objective[row_index]), row[col["status"]] == "unstable") << line;
    const double dt = std::stod(row[col["/time/dt"]]);
    const std::string& status = row[col["status"]];
    const std::string& objective = row[col["objective"]];
    // The cache holds the same verdict.
    const study::RunResult r =
        study::read_result((tmp.path / "cache" / (row[col["cache_key"]] + ".h5")).string());
    EXPECT_EQ(study::to_string(r.status), status);
    if (dt > 1e-4) {
      ++unstable;
      EXPECT_EQ(status, "unstable") << line;
      EXPECT_EQ(objective, "") << line;
      EXPECT_EQ(r.message.rfind("unstable: ", 0), 0u) << r.message;
      EXPECT_NE(r.message.find("try dt <="), std::string::npos) << r.message;
      const std::string cause = row[col["instability_cause"]];
      EXPECT_TRUE(cause == "stiffness" || cause == "overlap" || cause == "NaN" ||
                  cause == "energy growth" || cause == "escape")
          << cause;
    } else {
      ++stable;
      EXPECT_TRUE(status == "ok" || status == "censored") << line;
      ASSERT_NE(objective, "") << line;
      EXPECT_TRUE(std::isfinite(std::stod(objective))) << line;
    }
  }
  EXPECT_EQ(unstable, 2);
  EXPECT_EQ(stable, 2);
  EXPECT_EQ(h5_objective.size(), row_index);
  // Said where the points are listed too, with the time step to try (from the cache now).
  const Outcome again = run("sweep '" + study.string() + "' --cache cache --out report2 --no-plots --threads 1", tmp.path);
  ASSERT_EQ(again.code, 0) << again.err;
  std::size_t said = 0;
  for (std::size_t at = again.err.find("\n    unstable: "); at != std::string::npos;
       at = again.err.find("\n    unstable: ", at + 1)) {
    ++said;
    EXPECT_NE(again.err.find("try dt <=", at), std::string::npos) << again.err;
  }
  EXPECT_EQ(said, 2u) << again.err;
}

// The CUDA execution options are checked at the command line (exit 2 naming the option),
// like every other bad input, before anything is evaluated.
TEST(StudyCli, CudaExecutionOptionsAreChecked) {
  TempDir tmp;
  const std::string study = std::string(TUMBLER_SOURCE_DIR) + "/studies/paper/baffle_count.json";
  // Most parse but are combinations no step kernel is compiled for: refused
  // before anything runs, on any machine, rather than stored as failed points.
  for (const char* bad : {"--lanes 3", "--blocks-per-sm 5", "--pooled --lanes 2", "--pooled --blocks-per-sm 8",
                          "--blocks-per-sm 6 --lanes 8", "--path fastest", "--pooled --path persistent",
                          "--blocks-per-sm 8 --lanes 1 --path persistent", "--pooled --no-pooled"}) {
    const Outcome o = run(std::string("sweep '") + study + "' --cache cache --out out " + bad, tmp.path);
    EXPECT_EQ(o.code, 2) << bad << ": " << o.err;
    const std::string option = std::string(bad).substr(0, std::string(bad).find(' '));
    EXPECT_NE(o.err.find(option), std::string::npos) << o.err;
    if (option != "--lanes") {
      EXPECT_EQ(o.err.find("error: command line: --lanes:"), std::string::npos) << "the wrong option named: " << o.err;
    }
    EXPECT_FALSE(fs::exists(tmp.path / "cache")) << bad;
  }
}

// A CUDA backend the machine cannot run (no device here, as in CI) is bad input: exit 2
// naming where the choice came from (the study file's /backend, or --backend), and
// nothing written. On a machine with a GPU the test skips, decided before the commands
// run (not from their exit codes, which a silent fall-back to the CPU would pass).
TEST(StudyCli, ACudaBackendWithoutADeviceExitsTwoNamingItsSource) {
  if (engine::cuda_backend_available()) GTEST_SKIP() << "a CUDA device is present";
  TempDir tmp;
  nlohmann::json study = nlohmann::json::parse(std::ifstream(kStudy));
  study["base_scene"] = std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/tiny_baffled.json";
  study["backend"] = "cuda";
  const fs::path file = tmp.path / "cuda_study.json";
  std::ofstream(file) << study.dump(2);
  const Outcome from_file = run("sweep '" + file.string() + "' --cache cache --out out --stop-after 0", tmp.path);
  EXPECT_EQ(from_file.code, 2) << from_file.err;
  EXPECT_NE(from_file.err.find(file.string() + ": /backend: expected a backend this machine can run, found \"cuda\""),
            std::string::npos)
      << from_file.err;
  const Outcome from_option = run("sweep '" + kStudy + "' --backend cuda --cache cache --out out", tmp.path);
  EXPECT_EQ(from_option.code, 2) << from_option.err;
  EXPECT_NE(from_option.err.find("command line: --backend: expected a backend this machine can run"),
            std::string::npos)
      << from_option.err;
  EXPECT_FALSE(fs::exists(tmp.path / "cache"));
  EXPECT_FALSE(fs::exists(tmp.path / "out"));
}

// `report` simulates nothing, so the options of how points run are not its options: given
// one, it says so (exit 2) rather than accept and ignore it (`report --lanes 2 --pooled`
// used to exit 0 where the drivers refuse that combination).
TEST(StudyCli, ReportRefusesTheSimulationOptions) {
  TempDir tmp;
  const std::string study = std::string(TUMBLER_SOURCE_DIR) + "/studies/paper/baffle_count.json";
  for (const char* option : {"--backend cpu", "--threads 2", "--concurrent 4", "--lanes 2", "--blocks-per-sm 4",
                             "--path graph", "--pooled", "--no-pooled", "--shard 0/2", "--stop-after 5",
                             "--checkpoint-every 5"}) {
    const Outcome o = run(std::string("report '") + study + "' --cache cache --out out --no-plots " + option, tmp.path);
    EXPECT_EQ(o.code, 2) << option << ": " << o.err;
    const std::string name = std::string(option).substr(0, std::string(option).find(' '));
    EXPECT_NE(o.err.find(name), std::string::npos) << option << ": " << o.err;
    EXPECT_FALSE(fs::exists(tmp.path / "out")) << option;
  }
}

// The cache's checkpoints/ directory (a review, session 36). A file in its place is bad
// input before any point (it made every point fail, exit 0, the cause only in the
// records), and nothing is written. A file at a point's checkpoint path that the run can
// neither use nor set aside (the quarantine cannot be made) is said to be left in place,
// and it is: storing the point's result no longer removes it.
TEST(StudyCli, TheCheckpointDirectoryAndAForeignCheckpointAreKept) {
  TempDir tmp;
  ASSERT_EQ(run("sweep '" + kStudy + "' --cache cache --out out --no-plots --threads 2 --quiet", tmp.path).code, 0);
  const auto records = cache_files(tmp.path / "cache");
  ASSERT_EQ(records.size(), 4u);
  const std::string key = records.begin()->first;  // "<16 hex>.h5"
  fs::remove(tmp.path / "cache" / key);
  fs::remove_all(tmp.path / "cache" / "checkpoints");
  { std::ofstream(tmp.path / "cache" / "checkpoints") << "not a directory"; }
  const Outcome file = run("sweep '" + kStudy + "' --cache cache --out out2 --no-plots --threads 2", tmp.path);
  EXPECT_EQ(file.code, 2) << file.err;
  EXPECT_NE(file.err.find("--cache: expected 'cache/checkpoints' to be a directory"), std::string::npos) << file.err;
  EXPECT_EQ(cache_files(tmp.path / "cache").size(), 3u);
  EXPECT_FALSE(fs::exists(tmp.path / "out2"));

  fs::remove(tmp.path / "cache" / "checkpoints");
  fs::create_directories(tmp.path / "cache" / "checkpoints");
  const std::string foreign = "these bytes are no checkpoint";
  { std::ofstream(tmp.path / "cache" / "checkpoints" / key, std::ios::binary) << foreign; }
  { std::ofstream(tmp.path / "cache" / "checkpoints" / "quarantine") << "a file, so no quarantine directory"; }
  const Outcome kept = run("sweep '" + kStudy + "' --cache cache --out out2 --no-plots --threads 2", tmp.path);
  ASSERT_EQ(kept.code, 0) << kept.err;
  EXPECT_NE(kept.err.find("left in place"), std::string::npos) << kept.err;
  EXPECT_EQ(cache_files(tmp.path / "cache").size(), 4u);  // the point ran and was stored
  auto bytes = [&] {
    std::ifstream f(tmp.path / "cache" / "checkpoints" / key, std::ios::binary);
    std::stringstream now;
    now << f.rdbuf();
    return now.str();
  };
  EXPECT_EQ(bytes(), foreign);
  // Nor by a later command, which finds the point in the cache.
  const Outcome hit = run("sweep '" + kStudy + "' --cache cache --out out3 --no-plots --threads 2", tmp.path);
  ASSERT_EQ(hit.code, 0) << hit.err;
  EXPECT_NE(hit.err.find("4 cache hits"), std::string::npos) << hit.err;
  EXPECT_EQ(bytes(), foreign);
}

// A record without a seal (as one from before records were sealed) stops a study even
// under --quarantine-corrupt, naming the file and the script that seals an old cache; it
// is left byte for byte, and nothing goes to the quarantine (a whole old cache would have
// been moved aside and evaluated again: a review, session 36).
TEST(StudyCli, AnUnsealedRecordIsNeverQuarantined) {
  TempDir tmp;
  ASSERT_EQ(run("sweep '" + kStudy + "' --cache cache --out out --no-plots --threads 2 --quiet", tmp.path).code, 0);
  const auto records = cache_files(tmp.path / "cache");
  ASSERT_EQ(records.size(), 4u);
  const std::string key = records.begin()->first;
  const std::string unsealed = records.begin()->second.substr(512);
  ASSERT_EQ(unsealed.substr(1, 3), "HDF");
  { std::ofstream(tmp.path / "cache" / key, std::ios::binary | std::ios::trunc) << unsealed; }
  for (const char* verb : {"sweep", "report"}) {
    const Outcome o = run(std::string(verb) + " '" + kStudy + "' --cache cache --out out2 --no-plots --quarantine-corrupt", tmp.path);
    EXPECT_EQ(o.code, 2) << verb << ": " << o.err;
    EXPECT_NE(o.err.find(key + ": /: expected a sealed cache record"), std::string::npos) << verb << ": " << o.err;
    EXPECT_NE(o.err.find("scripts/seal_legacy_records.py"), std::string::npos) << verb << ": " << o.err;
    EXPECT_EQ(cache_files(tmp.path / "cache").at(key), unsealed) << verb;
    EXPECT_FALSE(fs::exists(tmp.path / "cache" / "quarantine")) << verb;
    EXPECT_FALSE(fs::exists(tmp.path / "out2")) << verb;
  }
}

// `tumbler confirm` (issue 7's production confirmation): after the tiny sweep, the design
// with the lowest objective in the sweep's own table (found here from the CSV, not by the
// code under test) is evaluated again at `production` with 2 seeds; its rows carry that
// design, seeds 1 and 2, and the level's time step (the largest 1-2-5 value at or below
// 0.08 dt_Hertz); confirm.csv sets the screening mean beside the confirmed one; the cache
// keeps both. Bad input exits 2 and writes nothing: an unknown level (naming --fidelity),
// and a study with nothing in its cache yet.
TEST(StudyCli, ConfirmReevaluatesTheBestDesignAtAnotherFidelity) {
  TempDir tmp;
  ASSERT_EQ(run("sweep '" + kStudy + "' --cache cache --out sweep --no-plots --threads 2", tmp.path).code, 0);
  std::string best_l, best_n;
  double best = HUGE_VAL;
  for (const auto& row : read_csv_rows(tmp.path / "sweep" / "evaluations.csv")) {
    ASSERT_FALSE(row.at("objective").empty());
    if (std::stod(row.at("objective")) < best) {
      best = std::stod(row.at("objective"));
      best_l = row.at("L_b/L");
      best_n = row.at("N_b");
    }
  }
  ASSERT_TRUE(std::isfinite(best));

  const fs::path conf = tmp.path / "conf";
  expect_bad_input(run("confirm '" + kStudy + "' --cache cache --out conf --fidelity draft --threads 2", tmp.path),
                   "--fidelity", conf);
  expect_bad_input(run("confirm '" + kStudy + "' --cache cache --out conf --shard 0/2", tmp.path), "--shard", conf);
  // A study that varies the time step cannot be confirmed at a level that sets it.
  expect_bad_input(run("confirm '" + std::string(TUMBLER_SOURCE_DIR) +
                           "/studies/stability_map.json' --cache cache --out conf",
                       tmp.path),
                   "/parameters/", conf);
  // A cache directory that does not exist (a mistyped --cache) is named as such, as by
  // report; an existing one without this study's points says to run the study first.
  expect_bad_input(run("confirm '" + kStudy + "' --cache empty --out conf --threads 2", tmp.path),
                   "expected an existing cache directory: 'empty' does not exist", conf);
  EXPECT_FALSE(fs::exists(tmp.path / "empty"));
  fs::create_directories(tmp.path / "empty");
  expect_bad_input(run("confirm '" + kStudy + "' --cache empty --out conf --threads 2", tmp.path),
                   "run the study first", conf);
  // A corrupt screening record stops the confirmation even under --quarantine-corrupt:
  // ranked without it, another design could be confirmed. The record stays as it was.
  fs::copy(tmp.path / "cache", tmp.path / "cache_bad", fs::copy_options::recursive);
  const auto screened = cache_files(tmp.path / "cache_bad");
  const fs::path bad = tmp.path / "cache_bad" / screened.begin()->first;
  { std::ofstream(bad, std::ios::binary | std::ios::trunc) << "not a record"; }
  for (const char* flag : {"", " --quarantine-corrupt"}) {
    expect_bad_input(run("confirm '" + kStudy + "' --cache cache_bad --out conf --threads 2" + flag, tmp.path),
                     bad.filename().string(), conf);
    EXPECT_EQ(cache_files(tmp.path / "cache_bad").at(screened.begin()->first), "not a record") << flag;
    EXPECT_EQ(cache_files(tmp.path / "cache_bad").size(), screened.size()) << flag;
    EXPECT_FALSE(fs::exists(tmp.path / "cache_bad" / "quarantine")) << flag;
  }
  EXPECT_NE(run("confirm '" + kStudy + "' --cache cache_bad --out conf --quarantine-corrupt", tmp.path)
                .err.find("could confirm another design"),
            std::string::npos);

  // More designs asked for than the cache ranks: said, then those it has are confirmed
  // (--stop-after 0 starts none of them, exit 4, the cache unchanged).
  std::set<std::string> designs;
  for (const auto& row : read_csv_rows(tmp.path / "sweep" / "evaluations.csv")) designs.insert(row.at("L_b/L") + "," + row.at("N_b"));
  const Outcome more = run("confirm '" + kStudy + "' --cache cache --out conf_more --best 99 --stop-after 0 --threads 2", tmp.path);
  EXPECT_EQ(more.code, 4) << more.err;
  EXPECT_NE(more.err.find("--best 99 asked for 99 designs; the cache 'cache' ranks " + std::to_string(designs.size()) +
                          " by "),
            std::string::npos)
      << more.err;
  // Designs whose runs never reached the target are marked as optimise marks them.
  int censored_rows = 0;
  for (const auto& row : read_csv_rows(tmp.path / "sweep" / "evaluations.csv")) censored_rows += row.at("status") == "censored";
  EXPECT_GT(censored_rows, 0) << "the smoke study's short runs end censored: the test needs one";
  std::size_t marks = 0;
  for (std::size_t at = more.err.find("[censored: 1 of 1 seed never reached the target"); at != std::string::npos;
       at = more.err.find("[censored: 1 of 1 seed never reached the target", at + 1)) {
    ++marks;
  }
  EXPECT_EQ(marks, static_cast<std::size_t>(censored_rows)) << more.err;
  EXPECT_EQ(cache_files(tmp.path / "cache").size(), 4u);

  const Outcome o = run("confirm '" + kStudy + "' --cache cache --out conf --best 1 --replicates 2 --no-plots --threads 2", tmp.path);
  ASSERT_EQ(o.code, 0) << o.err;
  // The level's time step is said before any point runs; production's is below both criteria.
  EXPECT_NE(o.err.find("fidelity production: dt = "), std::string::npos) << o.err;
  EXPECT_EQ(o.err.find("above min(dt_R, dt_H)"), std::string::npos) << o.err;
  std::vector<std::string> seeds;
  for (const auto& row : read_csv_rows(conf / "evaluations.csv")) {
    EXPECT_EQ(row.at("L_b/L"), best_l);
    EXPECT_EQ(row.at("N_b"), best_n);
    EXPECT_EQ(row.at("fidelity"), "production");
    seeds.push_back(row.at("seed"));
    const double dt = std::stod(row.at("dt_s")), dt_h = std::stod(row.at("dt_hertz_s"));
    EXPECT_LE(dt, 0.08 * dt_h * (1 + 1e-12));
    EXPECT_GT(dt, 0.08 * dt_h / 2.5);  // the next 1-2-5 value down is at most 2.5x smaller
    // Both criteria are reported (SPEC §4). For one material they scale alike with Y, R and
    // rho, so their ratio is nu's alone: dt_R / dt_H = pi sqrt(2 (1 + nu)) /
    // ((0.8766 + 0.163 nu) 0.1 sqrt(20 pi (1 - nu^2))), 7.2385 at this scene's nu = 0.3
    // (SPEC §4's two formulas; the walls are of the grains' material).
    const double nu = 0.3, pi = 3.141592653589793;
    const double ratio = pi * std::sqrt(2 * (1 + nu)) / ((0.8766 + 0.163 * nu) * 0.1 * std::sqrt(20 * pi * (1 - nu * nu)));
    EXPECT_NEAR(std::stod(row.at("dt_rayleigh_s")) / dt_h, ratio, 1e-9 * ratio);
    // The mixing times in revolutions too (SPEC §6): seconds x omega / 2 pi, the same
    // factor for every column of the row.
    const double per_s = std::stod(row.at("t90_fit_revolutions")) / std::stod(row.at("t90_fit_s"));
    EXPECT_NEAR(per_s, 30.0 / 60.0, 1e-12);  // 30 rpm
    EXPECT_NEAR(std::stod(row.at("t95_fit_revolutions")), per_s * std::stod(row.at("t95_fit_s")), 1e-9);
    if (!row.at("t90_raw_s").empty()) {
      EXPECT_NEAR(std::stod(row.at("t90_raw_revolutions")), per_s * std::stod(row.at("t90_raw_s")), 1e-9);
    }
  }
  EXPECT_EQ(seeds, (std::vector<std::string>{"1", "2"}));
  EXPECT_EQ(cache_files(tmp.path / "cache").size(), 6u);  // 4 screened + 2 confirmed

  const auto summary = read_csv_rows(conf / "confirm.csv");
  ASSERT_EQ(summary.size(), 1u);
  const auto& row = summary[0];
  EXPECT_EQ(row.at("L_b/L"), best_l);
  EXPECT_DOUBLE_EQ(std::stod(row.at("screening_mean")), best);
  EXPECT_EQ(row.at("confirm_fidelity"), "production");
  EXPECT_EQ(row.at("confirm_seeds"), "2");
  EXPECT_FALSE(row.at("confirm_mean").empty());
}

// A directory that cannot be made is found before any point runs, naming the option: the
// check makes (and removes) one directory where the output would go, since access() says
// yes to root everywhere and nothing of a virtual file system (/proc); a name longer than
// a directory entry holds is refused likewise. Before, such a sweep evaluated every point
// and then failed with exit 1.
TEST(StudyCli, AnOutputDirectoryThatCannotBeMadeIsRefusedBeforeAnyPoint) {
  if (!fs::is_directory("/proc/self")) GTEST_SKIP() << "no /proc here";
  TempDir tmp;
  const Outcome cache = run("sweep '" + kStudy + "' --cache /proc/tumbler_cache --out out", tmp.path);
  EXPECT_EQ(cache.code, 2) << cache.err;
  EXPECT_NE(cache.err.find("command line: --cache: expected an output directory"), std::string::npos) << cache.err;
  // Root passes access() and meets the probe; another user is refused by access() first.
  EXPECT_TRUE(cache.err.find("'/proc' does not take new directories") != std::string::npos ||
              cache.err.find("'/proc' is not writable by this user") != std::string::npos)
      << cache.err;
  const Outcome out = run("sweep '" + kStudy + "' --cache cache --out /proc/tumbler_out", tmp.path);
  EXPECT_EQ(out.code, 2) << out.err;
  EXPECT_NE(out.err.find("command line: --out: expected an output directory"), std::string::npos) << out.err;
  const Outcome long_name = run("sweep '" + kStudy + "' --cache cache --out 'a/" + std::string(300, 'n') + "'", tmp.path);
  EXPECT_EQ(long_name.code, 2) << long_name.err;
  EXPECT_NE(long_name.err.find("more than a directory entry holds (255)"), std::string::npos) << long_name.err;
  // A symbolic link to nothing: making the directory there would fail ("File exists").
  fs::create_symlink(tmp.path / "nowhere", tmp.path / "dangling");
  const Outcome dangling = run("sweep '" + kStudy + "' --cache cache --out dangling", tmp.path);
  EXPECT_EQ(dangling.code, 2) << dangling.err;
  EXPECT_NE(dangling.err.find("--out: expected an output directory"), std::string::npos) << dangling.err;
  EXPECT_NE(dangling.err.find("is a symbolic link to nothing"), std::string::npos) << dangling.err;
  EXPECT_FALSE(fs::exists(tmp.path / "nowhere"));
  EXPECT_FALSE(fs::exists(tmp.path / "cache"));
  EXPECT_FALSE(fs::exists(tmp.path / "a"));
  // The report directory the cache directory itself (spelt another way): the reports would
  // sit among the records. Refused for every study verb and for report, before any point.
  for (const std::string verb : {"sweep", "report"}) {
    fs::create_directories(tmp.path / "shared");
    const Outcome same = run(verb + " '" + kStudy + "' --cache shared --out ./shared/ --no-plots", tmp.path);
    EXPECT_EQ(same.code, 2) << verb << ": " << same.err;
    EXPECT_NE(same.err.find("--out: expected a report directory other than the cache directory 'shared'"),
              std::string::npos)
        << verb << ": " << same.err;
    // --out was given: the hint asks for another one, not for the option itself.
    EXPECT_NE(same.err.find("(give another --out)"), std::string::npos) << verb << ": " << same.err;
    EXPECT_TRUE(fs::is_empty(tmp.path / "shared")) << verb;
  }
  // A directory not made yet, written with a trailing slash or dot.
  for (const std::string out : {"newc/", "newc/.", "./newc"}) {
    const Outcome fresh = run("sweep '" + kStudy + "' --cache newc --out " + out + " --no-plots", tmp.path);
    EXPECT_EQ(fresh.code, 2) << out << ": " << fresh.err;
    EXPECT_NE(fresh.err.find("other than the cache directory"), std::string::npos) << out << ": " << fresh.err;
    EXPECT_FALSE(fs::exists(tmp.path / "newc")) << out;
  }
  for (const auto& e : fs::directory_iterator(tmp.path)) {
    EXPECT_EQ(e.path().filename().string().find(".tumbler-probe"), std::string::npos) << e.path();
  }
}
