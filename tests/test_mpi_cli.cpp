// The study verbs under mpirun, end to end through the executable on tiny real studies
// (CPU): the table of `mpirun -n 3` equals the serial run's; a worker killed with SIGKILL
// leaves no table and loses no stored point, and the rerun completes the study from the
// cache; bad input exits 2 with one message; verbs and builds that cannot share work
// refuse a launcher. Skipped where the build has no MPI (except the refusal tests).
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include "csv_rows.hpp"
#include "temp_dir.hpp"

namespace fs = std::filesystem;

namespace {

const std::string kTumbler = TUMBLER_EXECUTABLE;
const std::string kSource = TUMBLER_SOURCE_DIR;
const std::string kMpiexec = TUMBLER_MPIEXEC;            // empty without MPI
const std::string kMpiexecFlags = TUMBLER_MPIEXEC_FLAGS;  // Open MPI: root, 2-core CI
constexpr bool kBuiltWithMpi = TUMBLER_BUILT_WITH_MPI;

#define SKIP_WITHOUT_MPI()                                                              \
  if (!kBuiltWithMpi || kMpiexec.empty()) GTEST_SKIP() << "this build has no MPI"

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

struct Outcome {
  int code = -1;
  std::string out, err;
};

// Runs `prefix tumbler args` in dir (prefix: an environment or the MPI launcher).
Outcome run(const std::string& prefix, const std::string& args, const fs::path& dir) {
  const fs::path out = dir / "stdout.txt", err = dir / "stderr.txt";
  const std::string cmd = "cd '" + dir.string() + "' && " + prefix + " '" + kTumbler + "' " + args + " > '" +
                          out.string() + "' 2> '" + err.string() + "'";
  const int status = std::system(cmd.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
}

std::string mpirun(int ranks) { return "'" + kMpiexec + "' " + kMpiexecFlags + " -n " + std::to_string(ranks); }

using Row = std::map<std::string, std::string>;
const auto read_csv = tumbler_test::read_csv_rows;

// The columns that measure the run rather than the point: wall times and the finishing
// time. Every other column (parameters, seeds, objectives, curves' digest, cache keys,
// backend, device, provenance) must be identical between a serial and an MPI run.
const std::set<std::string> kRunDependent = {"settle_wall_s", "mixing_wall_s", "total_wall_s",
                                              "particle_steps_per_s", "finished_utc"};

void expect_same_table(const fs::path& serial, const fs::path& mpi) {
  const auto a = read_csv(serial / "evaluations.csv"), b = read_csv(mpi / "evaluations.csv");
  ASSERT_FALSE(a.empty());
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].size(), b[i].size()) << "row " << i;
    for (const auto& [column, value] : a[i]) {
      if (kRunDependent.count(column)) continue;
      EXPECT_EQ(b[i].at(column), value) << "row " << i << ", column " << column;
    }
  }
  EXPECT_EQ(slurp(mpi / "curves.csv"), slurp(serial / "curves.csv"));
  EXPECT_TRUE(fs::exists(mpi / "evaluations.h5"));
}

std::map<std::string, std::string> cache_files(const fs::path& cache) {
  std::map<std::string, std::string> out;
  if (!fs::exists(cache)) return out;
  for (const auto& e : fs::directory_iterator(cache)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && name.size() == 19 && name.substr(16) == ".h5") out[name] = slurp(e.path());
  }
  return out;
}

// A sweep of the tiny CI scene written into dir: L_b/L x N_b.
fs::path write_sweep(const fs::path& dir, const std::string& l_values) {
  const fs::path p = dir / "sweep.json";
  std::ofstream(p) << R"({"name": "mpi_sweep", "base_scene": ")" + kSource +
                          R"(/tests/scenes/tiny_baffled.json",
    "parameters": [{"name": "L_b/L", "values": )" + l_values +
                          R"(}, {"name": "N_b", "values": [2, 4]}],
    "backend": "cpu", "driver": "sweep"})";
  return p;
}

// The processes mpirun started (its children), with their MPI rank.
std::map<int, pid_t> ranks_of(pid_t launcher) {
  std::map<int, pid_t> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::istringstream stat(slurp(e.path() / "stat"));
    std::string pid, comm, state;
    pid_t ppid = 0;
    stat >> pid >> comm >> state >> ppid;
    if (ppid != launcher) continue;
    const std::string env = slurp(e.path() / "environ");
    for (const char* var : {"OMPI_COMM_WORLD_RANK=", "PMI_RANK="}) {
      const std::size_t at = env.find(std::string("\0", 1) + var);
      if (at != std::string::npos) {
        out[std::atoi(env.c_str() + at + 1 + std::string(var).size())] = std::stoi(name);
        break;
      }
    }
  }
  return out;
}

bool alive(pid_t pid) {
  const std::string stat = slurp("/proc/" + std::to_string(pid) + "/stat");
  if (stat.empty()) return false;
  const std::size_t close = stat.rfind(')');
  return close != std::string::npos && close + 2 < stat.size() && stat[close + 2] != 'Z';
}

}  // namespace

TEST(MpiCli, SweepTableEqualsTheSerialRun) {
  SKIP_WITHOUT_MPI();
  TempDir tmp;
  const std::string study = "'" + kSource + "/studies/smoke_sweep.json'";
  fs::create_directories(tmp.path / "serial");
  fs::create_directories(tmp.path / "mpi");
  const Outcome s = run("", "sweep " + study + " --cache cache --out report --no-plots --threads 1", tmp.path / "serial");
  ASSERT_EQ(s.code, 0) << s.err;
  const Outcome m = run(mpirun(3), "sweep " + study + " --cache cache --out report --no-plots --threads 1",
                        tmp.path / "mpi");
  ASSERT_EQ(m.code, 0) << m.err;
  EXPECT_NE(m.err.find("MPI: 3 ranks"), std::string::npos) << m.err;
  EXPECT_NE(m.err.find("4 evaluations: 0 cache hits, 4 evaluated"), std::string::npos) << m.err;
  expect_same_table(tmp.path / "serial" / "report", tmp.path / "mpi" / "report");
}

TEST(MpiCli, OptimiseSearchesOnWorkersEqualTheSerialRun) {
  SKIP_WITHOUT_MPI();
  TempDir tmp;
  const fs::path p = tmp.path / "optimise.json";
  std::ofstream(p) << R"({"name": "mpi_optimise", "base_scene": ")" + kSource +
                          R"(/tests/scenes/tiny_baffled.json",
    "parameters": [{"name": "L_b/L", "min": 0.4, "max": 1.0}, {"name": "N_b", "values": [2, 3, 4]}],
    "backend": "cpu", "driver": "optimise", "optimise": {"algorithm": "LN_COBYLA", "maxeval": 2}})";
  const std::string args = "optimise '" + p.string() + "' --cache cache --out report --no-plots --threads 1";
  fs::create_directories(tmp.path / "serial");
  fs::create_directories(tmp.path / "mpi");
  const Outcome s = run("", args, tmp.path / "serial");
  ASSERT_EQ(s.code, 0) << s.err;
  const Outcome m = run(mpirun(3), args, tmp.path / "mpi");
  ASSERT_EQ(m.code, 0) << m.err;
  // Three searches ended, on the two workers, never on the manager.
  int ended = 0;
  for (std::size_t at = 0; (at = m.err.find("ended on rank ", at)) != std::string::npos; ++at) {
    ++ended;
    EXPECT_NE(m.err[at + 14], '0') << m.err;
  }
  EXPECT_EQ(ended, 3) << m.err;
  EXPECT_EQ(m.out, s.out);  // best design per level and overall
  EXPECT_NE(s.out.find("best overall"), std::string::npos) << s.out;
  expect_same_table(tmp.path / "serial" / "report", tmp.path / "mpi" / "report");
}

TEST(MpiCli, KilledWorkerLeavesNoTableAndTheRerunCompletesFromTheCache) {
  SKIP_WITHOUT_MPI();
  TempDir tmp;
  const fs::path study = write_sweep(tmp.path, "[0.4, 0.55, 0.7, 0.85, 1.0]");  // 10 points
  const fs::path cache = tmp.path / "cache";
  const pid_t launcher = fork();
  ASSERT_GE(launcher, 0);
  if (launcher == 0) {
    if (chdir(tmp.path.c_str()) != 0) _exit(99);
    const int log = open("first_run.txt", O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(log, 1);
    dup2(log, 2);
    std::vector<std::string> args;
    std::istringstream flags(kMpiexecFlags);
    args.push_back(kMpiexec);
    for (std::string f; flags >> f;) args.push_back(f);
    for (const char* a : {"-n", "3"}) args.emplace_back(a);
    args.push_back(kTumbler);
    for (const char* a : {"sweep", "sweep.json", "--cache", "cache", "--out", "report", "--no-plots", "--threads", "1"}) {
      args.emplace_back(a);
    }
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(kMpiexec.c_str(), argv.data());
    _exit(98);
  }
  // Kill worker rank 1 as soon as the first point is stored (or give up after 60 s).
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (cache_files(cache).empty() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const std::map<int, pid_t> ranks = ranks_of(launcher);
  ASSERT_EQ(ranks.size(), 3u) << slurp(tmp.path / "first_run.txt");
  ASSERT_EQ(kill(ranks.at(1), SIGKILL), 0);
  int status = 0;
  waitpid(launcher, &status, 0);
  EXPECT_FALSE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the job should have been aborted";
  for (const auto& [rank, pid] : ranks) {  // mpirun takes the other ranks down with it
    while (alive(pid) && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ASSERT_FALSE(alive(pid)) << "rank " << rank << " outlived the job";
  }
  const auto before = cache_files(cache);
  ASSERT_GE(before.size(), 1u);
  ASSERT_LT(before.size(), 10u) << "the sweep finished before it could be killed";
  EXPECT_FALSE(fs::exists(tmp.path / "report" / "evaluations.csv")) << "a table without every point";

  const Outcome o = run(mpirun(3), "sweep sweep.json --cache cache --out report --no-plots --threads 1", tmp.path);
  ASSERT_EQ(o.code, 0) << o.err;
  const auto after = cache_files(cache);
  EXPECT_EQ(after.size(), 10u);
  for (const auto& [name, bytes] : before) {
    ASSERT_TRUE(after.count(name)) << name << " was lost";
    EXPECT_EQ(after.at(name), bytes) << name << " was evaluated again instead of reused";
  }
  const std::string hits = std::to_string(before.size()) + (before.size() == 1 ? " cache hit, " : " cache hits, ") +
                           std::to_string(10 - before.size()) + " evaluated";
  EXPECT_NE(o.err.find(hits), std::string::npos) << o.err;
  const auto rows = read_csv(tmp.path / "report" / "evaluations.csv");
  ASSERT_EQ(rows.size(), 10u);
  std::set<std::string> keys;
  for (const Row& r : rows) {
    EXPECT_NE(r.at("status"), "not_evaluated");
    keys.insert(r.at("cache_key") + ".h5");
  }
  for (const auto& [name, bytes] : after) EXPECT_TRUE(keys.count(name)) << name;
}

// --stop-after under mpirun: with workers (rank 0 stops handing out points once a worker
// meets its stop time) and in a launcher's world of one rank (the serial path), exit 4
// with one message, no table, no rank left hanging.
TEST(MpiCli, StopAfterExitsFourUnderMpirun) {
  SKIP_WITHOUT_MPI();
  const std::string study = "'" + kSource + "/studies/smoke_sweep.json'";
  for (const int ranks : {3, 1}) {
    TempDir tmp;
    const Outcome o = run(mpirun(ranks), "sweep " + study + " --cache cache --out report --no-plots --threads 1 --stop-after 0",
                          tmp.path);
    EXPECT_EQ(o.code, 4) << ranks << " ranks: " << o.err;
    const std::size_t first = o.err.find("stopped by --stop-after 0 s");
    ASSERT_NE(first, std::string::npos) << o.err;
    EXPECT_EQ(o.err.find("stopped by --stop-after", first + 1), std::string::npos) << "said more than once:\n" << o.err;
    EXPECT_FALSE(fs::exists(tmp.path / "report" / "evaluations.csv")) << ranks << " ranks";
  }
}

TEST(MpiCli, BadStudyExitsTwoWithOneMessageAndWritesNothing) {
  SKIP_WITHOUT_MPI();
  TempDir tmp;
  const std::string bad = kSource + "/tests/bad_studies/base_scene_bad_field.json";
  const Outcome o = run(mpirun(3), "sweep '" + bad + "' --cache cache --out out", tmp.path);
  EXPECT_EQ(o.code, 2) << o.err;
  const std::size_t first = o.err.find("tumbler: error: ");
  ASSERT_NE(first, std::string::npos) << o.err;
  EXPECT_EQ(o.err.find("tumbler: error: ", first + 1), std::string::npos) << "said more than once:\n" << o.err;
  EXPECT_NE(o.err.find(".json"), std::string::npos) << o.err;
  EXPECT_FALSE(fs::exists(tmp.path / "cache"));
  EXPECT_FALSE(fs::exists(tmp.path / "out"));
}

// The launcher's environment without a launcher: these refusals happen before MPI starts,
// so any build can be tested this way.
TEST(MpiCli, VerbsThatDoNotShareWorkRefuseSeveralRanks) {
  TempDir tmp;
  const std::string scene = "'" + kSource + "/tests/scenes/tiny_baffled.json'";
  const Outcome r0 = run("OMPI_COMM_WORLD_SIZE=3 OMPI_COMM_WORLD_RANK=0", "run " + scene + " --out out", tmp.path);
  EXPECT_EQ(r0.code, 2) << r0.err;
  EXPECT_NE(r0.err.find(kBuiltWithMpi ? "`tumbler run` does not use MPI" : "has no MPI"), std::string::npos)
      << r0.err;
  EXPECT_FALSE(fs::exists(tmp.path / "out"));
  const Outcome r1 = run("OMPI_COMM_WORLD_SIZE=3 OMPI_COMM_WORLD_RANK=1", "run " + scene + " --out out", tmp.path);
  EXPECT_EQ(r1.code, 2);
  EXPECT_EQ(r1.err, "");  // rank 0 alone says why
}

TEST(MpiCli, BuildWithoutMpiRefusesSeveralRanks) {
  if (kBuiltWithMpi) GTEST_SKIP() << "this build has MPI (MpiCli.SweepTableEqualsTheSerialRun runs instead)";
  TempDir tmp;
  const std::string study = "'" + kSource + "/studies/smoke_sweep.json'";
  const Outcome o = run("OMPI_COMM_WORLD_SIZE=3 OMPI_COMM_WORLD_RANK=0", "sweep " + study + " --cache cache", tmp.path);
  EXPECT_EQ(o.code, 2) << o.err;
  EXPECT_NE(o.err.find("this build of tumbler has no MPI"), std::string::npos) << o.err;
  EXPECT_FALSE(fs::exists(tmp.path / "cache"));
}
