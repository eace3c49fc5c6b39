// The study verbs end to end through the executable on a tiny real sweep (CPU): tables
// and plots produced; a sweep killed with SIGKILL loses no completed point and a rerun
// completes it from the cache; bad study files exit 2 and write nothing.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;

namespace {

const std::string kTumbler = TUMBLER_EXECUTABLE;
const std::string kStudy = std::string(TUMBLER_SOURCE_DIR) + "/studies/smoke_sweep.json";

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("tumbler_study_cli_" + std::to_string(std::random_device{}()));
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
};

struct Outcome {
  int code = -1;
  std::string err;
};

Outcome run(const std::string& args, const fs::path& dir) {
  const fs::path err = dir / "stderr.txt";
  const std::string cmd = "cd '" + dir.string() + "' && '" + kTumbler + "' " + args + " > /dev/null 2> '" +
                          err.string() + "'";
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
  // without it (the GPU test machine) skips this test rather than fail it.
  if (std::system("/usr/bin/python3 -c 'import matplotlib' > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "python3-matplotlib is not installed";
  }
  TempDir tmp;
  const Outcome o = run("sweep '" + kStudy + "' --cache cache --out report --threads 1", tmp.path);
  ASSERT_EQ(o.code, 0) << o.err;
  EXPECT_EQ(cache_files(tmp.path / "cache").size(), 4u);
  for (const char* f : {"evaluations.csv", "evaluations.h5", "curves.csv", "mixing_curves.png",
                        "history.png", "objective_vs_L_b_L.png", "objective_vs_N_b.png"}) {
    EXPECT_TRUE(fs::exists(tmp.path / "report" / f)) << f;
  }
  std::ifstream csv(tmp.path / "report" / "evaluations.csv");
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 5);  // header + 4 evaluations

  // `report` reads the same table back from the cache without evaluating anything.
  const Outcome r = run("report '" + kStudy + "' --cache cache --out again --no-plots", tmp.path);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("4 evaluations from the cache, 0 not evaluated"), std::string::npos) << r.err;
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
  const std::string hits = std::to_string(before.size()) + " cache hits, " +
                           std::to_string(4 - before.size()) + " evaluated";
  EXPECT_NE(o.err.find(hits), std::string::npos) << o.err;
}

TEST(StudyCli, BadStudyFilesExitTwoAndWriteNothing) {
  TempDir tmp;
  const fs::path dir = fs::path(TUMBLER_SOURCE_DIR) / "tests" / "bad_studies";
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.path().extension() != ".json") continue;
    ++files;
    for (const char* verb : {"sweep", "optimise", "report"}) {
      const Outcome o = run(std::string(verb) + " '" + e.path().string() + "' --cache cache --out out", tmp.path);
      EXPECT_EQ(o.code, 2) << verb << " " << e.path() << ": " << o.err;
      // The message names the file at fault: the study, or the base scene it points to.
      EXPECT_NE(o.err.find(".json"), std::string::npos) << o.err;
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
    const Outcome o = run("sweep '" + kStudy + "' --cache cache --shard " + shard + " --threads 1", tmp.path);
    ASSERT_EQ(o.code, 0) << o.err;
  }
  EXPECT_EQ(cache_files(tmp.path / "cache").size(), 4u);
  const Outcome r = run("report '" + kStudy + "' --cache cache --out report --no-plots", tmp.path);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("4 evaluations from the cache, 0 not evaluated"), std::string::npos) << r.err;
  EXPECT_EQ(run("sweep '" + kStudy + "' --cache cache --shard 2/2", tmp.path).code, 2);
}
