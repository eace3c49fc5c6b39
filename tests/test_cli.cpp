// The `tumbler` executable, driven as a user drives it: through a shell, with stdout and
// stderr captured separately and the exit status checked against the contract
//   0 success, 1 other failure, 2 bad input ("FILE: /json/pointer: what was expected"),
//   3 instability.
// Every test works in a fresh temporary directory (also the working directory of the
// commands, so a stray default output under results/ would be seen) removed afterwards.
#include <gtest/gtest.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "engine/backends.hpp"
#include "engine/errors.hpp"
#include "engine/scene_file.hpp"
#include "study/hdf5_file.hpp"
#include "study/result_record.hpp"
#include "expect_case_within_tolerance.hpp"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kTumbler = TUMBLER_EXECUTABLE;
const std::string kSourceDir = TUMBLER_SOURCE_DIR;
const std::string kBaseCase = kSourceDir + "/studies/base_case.json";
const fs::path kBadScenes = kSourceDir + "/tests/bad_scenes";

// A fresh directory under the system temp directory, removed with everything in it.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (fs::temp_directory_path() / "tumbler_cli_XXXXXX").string();
    std::vector<char> buf(pattern.begin(), pattern.end());
    buf.push_back('\0');
    if (mkdtemp(buf.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = buf.data();
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }
  std::string str() const { return path_.string(); }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'')
      q += "'\\''";
    else
      q += c;
  }
  return q + "'";
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream f(p, std::ios::binary | std::ios::trunc);
  f << text;
  ASSERT_TRUE(f.good()) << "cannot write " << p;
}

struct Outcome {
  int code = -1;  // exit status; -1 if the process did not exit normally
  std::string out;
  std::string err;
  std::string command;
};

std::ostream& operator<<(std::ostream& os, const Outcome& o) {
  return os << "command: " << o.command << "\nexit: " << o.code << "\nstdout:\n"
            << o.out.substr(0, 2000) << "\nstderr:\n"
            << o.err.substr(0, 2000);
}

// Runs `tumbler ARGS` with the working directory cwd; stdout and stderr go to files in
// capture_dir (not inside cwd, so that cwd's contents stay the command's own).
Outcome tumbler(const std::vector<std::string>& args, const fs::path& cwd) {
  static TempDir capture;
  static int counter = 0;
  const int k = counter++;
  const fs::path out = capture / ("out" + std::to_string(k));
  const fs::path err = capture / ("err" + std::to_string(k));
  std::string cmd = shell_quote(kTumbler);
  for (const auto& a : args) cmd += " " + shell_quote(a);
  Outcome o;
  o.command = "cd " + shell_quote(cwd.string()) + " && " + cmd;
  const std::string full = o.command + " >" + shell_quote(out.string()) + " 2>" +
                           shell_quote(err.string()) + " </dev/null";
  const int status = std::system(full.c_str());
  if (status != -1 && WIFEXITED(status)) o.code = WEXITSTATUS(status);
  o.out = slurp(out);
  o.err = slurp(err);
  fs::remove(out);
  fs::remove(err);
  return o;
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

bool dir_is_empty(const fs::path& p) { return fs::directory_iterator(p) == fs::directory_iterator(); }

std::vector<std::string> dir_listing(const fs::path& p) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(p)) names.push_back(e.path().filename().string());
  return names;
}

std::vector<std::string> sorted_listing(const fs::path& p) {
  std::vector<std::string> names = dir_listing(p);
  std::sort(names.begin(), names.end());
  return names;
}

std::vector<fs::path> bad_scene_files() {
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(kBadScenes))
    if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  return files;
}

// The tiny scene: a small unbaffled drum of a few dozen soft grains, a fraction of a
// second of mixing, two snapshot intervals.
json tiny_scene() {
  return json::parse(R"({
    "name": "tiny",
    "drum": {"radius": 0.012, "length": 0.012},
    "baffles": {"arrangement": "none"},
    "particles": {"diameter": 0.003, "fill": 0.3, "youngs_modulus": 2e6},
    "time": {"dt": 1e-5, "t_max": 0.2},
    "settling": {"min_time": 0.05, "max_time": 0.1},
    "mixing": {"sample_interval": 0.05, "cell_size_d": 2, "n_min": 2},
    "output": {"snapshot_interval": 0.1}
  })");
}

// The tiny scene at another time step. sample_interval and snapshot_interval must be a
// whole number of steps (the reader enforces it), so they are rounded to the nearest
// whole number of the new steps; t_max stays 0.2 s.
json tiny_scene_with_dt(double dt, bool allow_unstable_dt) {
  json s = tiny_scene();
  s["time"]["dt"] = dt;
  if (allow_unstable_dt) s["time"]["allow_unstable_dt"] = true;
  const double steps = std::max(1.0, std::round(0.05 / dt));
  s["mixing"]["sample_interval"] = steps * dt;
  s["output"]["snapshot_interval"] = 2.0 * steps * dt;
  return s;
}

// `tumbler run --dry-run FILE`, parsed; fails the test if it does not succeed.
json dry_run(const fs::path& scene, const fs::path& cwd) {
  const Outcome o = tumbler({"run", "--dry-run", scene.string()}, cwd);
  EXPECT_EQ(o.code, 0) << o;
  try {
    return json::parse(o.out);
  } catch (const json::exception& e) {
    ADD_FAILURE() << "dry run output is not JSON: " << e.what() << "\n" << o;
    return json::object();
  }
}

// ---------------------------------------------------------------------------------------
// 1. Bad scene files: exit 2, the same "FILE: /pointer: message" the reader produces,
//    nothing written.

TEST(CliBadScenes, EveryBadSceneIsRejectedWithItsPointerAndWritesNothing) {
  const std::vector<fs::path> files = bad_scene_files();
  ASSERT_GE(files.size(), 18u);  // the directory is really there
  for (const fs::path& file : files) {
    const std::string path = file.string();
    SCOPED_TRACE(path);
    // The in-process reader is the one source of truth for what must be printed.
    std::string expected_what, expected_prefix;
    try {
      engine::read_scene_file(path);
      ADD_FAILURE() << "the reader accepts " << path;
      continue;
    } catch (const engine::InputError& e) {
      expected_what = e.what();
      expected_prefix =
          e.file() + ": " + (e.json_path().empty() ? std::string("/") : e.json_path()) + ": ";
      EXPECT_EQ(e.file(), path);
    }
    TempDir tmp;
    const fs::path out = tmp / "x";
    const Outcome o = tumbler({"run", path, "--out", out.string()}, tmp.path());
    EXPECT_EQ(o.code, 2) << o;
    EXPECT_TRUE(contains(o.err, file.filename().string())) << o;
    EXPECT_TRUE(contains(o.err, expected_prefix)) << "expected " << expected_prefix << "\n" << o;
    EXPECT_TRUE(contains(o.err, expected_what)) << "expected " << expected_what << "\n" << o;
    EXPECT_EQ(o.out, "") << o;
    EXPECT_FALSE(fs::exists(out)) << o;
    EXPECT_FALSE(fs::exists(tmp / "results")) << o;
    EXPECT_EQ(dir_listing(tmp.path()), std::vector<std::string>{}) << o;

    const Outcome d = tumbler({"run", "--dry-run", path}, tmp.path());
    EXPECT_EQ(d.code, 2) << d;
    EXPECT_TRUE(contains(d.err, expected_what)) << d;
    EXPECT_EQ(d.out, "") << d;
    EXPECT_TRUE(dir_is_empty(tmp.path())) << d;
  }
}

// ---------------------------------------------------------------------------------------
// 2. The dry run of the base case: the resolved scene as JSON, nothing written.

TEST(CliDryRun, BaseCaseResolvesAndWritesNothing) {
  TempDir cwd;
  const Outcome o = tumbler({"run", "--dry-run", kBaseCase}, cwd.path());
  ASSERT_EQ(o.code, 0) << o;
  json j;
  ASSERT_NO_THROW(j = json::parse(o.out)) << o;
  ASSERT_TRUE(j.contains("derived")) << o;
  const json& d = j["derived"];
  EXPECT_EQ(d.at("particle_count").get<long long>(), 14030);
  EXPECT_NEAR(d.at("dt_rayleigh").get<double>(), 9.18e-5, 1e-3 * 9.18e-5);
  EXPECT_NEAR(d.at("dt_hertz").get<double>(), 1.27e-5, 2e-3 * 1.27e-5);
  EXPECT_EQ(j.at("particles").at("count").get<long long>(), 14030);
  EXPECT_TRUE(dir_is_empty(cwd.path())) << "written: " << ::testing::PrintToString(dir_listing(cwd.path()));
}

// `run STUDY.json` (DESIGN: run SCENE_OR_STUDY.json) runs the study's base scene as one
// point: with scene_overrides applied and seed base_seed, the same resolved scene as
// running that scene file with the same seed and override written by hand.
TEST(CliDryRun, StudyFileRunsItsBaseScene) {
  TempDir cwd;
  const std::string base = std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/tiny_baffled.json";
  write_text(cwd / "study.json", R"({"name": "s", "base_scene": ")" + base + R"(",
    "scene_overrides": {"drum": {"rpm": 20}}, "base_seed": 7,
    "parameters": [{"name": "N_b", "values": [2, 4]}], "driver": "sweep", "sweep": {}})");
  json by_hand = json::parse(slurp(base));
  by_hand["drum"]["rpm"] = 20;
  by_hand["seed"] = 7;
  write_text(cwd / "by_hand.json", by_hand.dump());
  const json from_study = dry_run(cwd / "study.json", cwd.path());
  EXPECT_EQ(from_study, dry_run(cwd / "by_hand.json", cwd.path()));
  EXPECT_EQ(from_study.at("seed"), 7);
  // A defect of the study is reported as the study's, not as a scene's unknown keys.
  write_text(cwd / "bad.json", R"({"name": "s", "base_scene": ")" + base + R"(", "driver": "sweep",
    "sweep": {}, "parameters": [{"name": "N_b", "values": [2, 4]}], "replicates": 0})");
  const Outcome bad = tumbler({"run", "--dry-run", (cwd / "bad.json").string()}, cwd.path());
  EXPECT_EQ(bad.code, 2) << bad;
  EXPECT_TRUE(contains(bad.err, "bad.json: /replicates")) << bad;
}

// The canonical form is a scene file too: dry-running it gives it back unchanged.
TEST(CliDryRun, CanonicalOutputRoundTrips) {
  TempDir cwd;
  const json first = dry_run(kBaseCase, cwd.path());
  write_text(cwd / "canonical.json", first.dump(2));
  const json second = dry_run(cwd / "canonical.json", cwd.path());
  EXPECT_EQ(first, second);
}

// ---------------------------------------------------------------------------------------
// 3. A tiny end-to-end run.

// `run STUDY.json` writes its base scene's point to results/<study name>_base, beside the
// study's report directory results/<study name>, never into it: a study's base scene is
// often named as the study (scene_overrides), and results/<scene name> was then the
// report's own directory (a review, session 37). The run's last stderr line says how it
// ended and where the files went.
TEST(CliRun, AStudyRunsItsBaseSceneBesideItsReportDirectory) {
  TempDir cwd;
  const std::string base = std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/tiny_baffled.json";
  write_text(cwd / "study.json", R"({"name": "s", "base_scene": ")" + base + R"(",
    "scene_overrides": {"name": "s"}, "parameters": [{"name": "N_b", "values": [2, 4]}],
    "driver": "sweep", "sweep": {}})");
  const Outcome o = tumbler({"run", "study.json", "--threads", "2"}, cwd.path());
  ASSERT_EQ(o.code, 0) << o;
  EXPECT_TRUE(fs::exists(cwd / "results" / "s_base" / "result.h5")) << o;
  EXPECT_TRUE(fs::exists(cwd / "results" / "s_base" / "summary.json")) << o;
  EXPECT_FALSE(fs::exists(cwd / "results" / "s")) << o;
  const std::size_t at = o.err.rfind("tumbler run: ");
  ASSERT_NE(at, std::string::npos) << o;
  const std::string last = o.err.substr(at);
  EXPECT_TRUE(contains(last, "wrote result.h5, summary.json in ")) << o;
  EXPECT_TRUE(contains(last, (fs::path("results") / "s_base").string() + "\n")) << o;
  const json summary = json::parse(o.out);
  const bool reached = summary.at("status").get<std::string>() == "ok";
  EXPECT_TRUE(contains(last, reached ? "M reached 0.9 at t = " : "M never reached 0.9 by t_max")) << o;
}

TEST(CliRun, TinySceneEndToEnd) {
  TempDir tmp;
  const fs::path scene = tmp / "tiny.json";
  write_text(scene, tiny_scene().dump(2));
  const json resolved = dry_run(scene, tmp.path());
  ASSERT_TRUE(resolved.contains("derived"));
  const long long count = resolved["derived"]["particle_count"].get<long long>();
  EXPECT_GT(count, 10);
  EXPECT_LT(count, 200);

  const fs::path out = tmp / "out";
  const Outcome o =
      tumbler({"run", scene.string(), "--out", out.string(), "--quiet", "--threads", "2"}, tmp.path());
  ASSERT_EQ(o.code, 0) << o;
  EXPECT_EQ(o.err, "") << "--quiet run printed on stderr\n" << o;
  EXPECT_FALSE(fs::exists(tmp / "results")) << "wrote to results/ despite --out";

  ASSERT_TRUE(fs::exists(out / "result.h5")) << o;
  ASSERT_TRUE(fs::exists(out / "summary.json")) << o;
  EXPECT_FALSE(fs::exists(out / "summary.json.tmp"));
  json summary;
  ASSERT_NO_THROW(summary = json::parse(slurp(out / "summary.json")));
  json printed;
  ASSERT_NO_THROW(printed = json::parse(o.out)) << o;
  EXPECT_EQ(printed, summary) << "stdout and summary.json differ";

  EXPECT_EQ(summary.at("particle_count").get<long long>(), count);
  const std::string status = summary.at("status").get<std::string>();
  EXPECT_TRUE(status == "ok" || status == "censored") << "status " << status;
  const double t_max = 0.2, sample_interval = 0.05;
  const long long points = std::llround(t_max / sample_interval) + 1;
  ASSERT_TRUE(summary.contains("curve_points"));
  EXPECT_EQ(summary["curve_points"].get<long long>(), points);
  // Mixing ran the whole t_max (0.2 s at dt 1e-5) unless the stop rule ended it early.
  if (status == "censored") {
    EXPECT_EQ(summary.at("steps").at("mixing").get<long long>(), 20000);
  }

  // The HDF5 record says the same.
  const study::RunResult r = study::read_result((out / "result.h5").string());
  EXPECT_EQ(r.particle_count, count);
  EXPECT_EQ(static_cast<long long>(r.curve.time.size()), points);
  EXPECT_EQ(study::to_string(r.status), status);
  // The axial diagnostics: one entry per Lacey sample, every particle counted, and the
  // net crossings of each species equal to the change of its count above z = L/2 between
  // the first and the last sample, read independently from the snapshot frames at the same
  // times (0 and 0.2 s).
  ASSERT_TRUE(r.axial.present);
  EXPECT_EQ(r.axial.series.time, r.curve.time);
  EXPECT_EQ(r.axial.series.count[0] + r.axial.series.count[1], count);
  EXPECT_TRUE(summary.at("axial").is_object());
  {
    const double half = 0.5 * 0.012;
    auto above = [&](const std::string& frame) {
      auto held = study::h5::lock();
      const study::h5::File f = study::h5::File::open_read_only((out / "snapshots.h5").string());
      const study::h5::Group g = f.open_group("frames").open_group(frame);
      const std::vector<double> pos = g.read_doubles_2d("position", 3);
      const std::vector<std::uint8_t> sp = g.read_uint8s("species");
      std::array<long long, 2> n{{0, 0}};
      for (std::size_t i = 0; i < sp.size(); ++i) n[sp[i]] += pos[3 * i + 2] >= half;
      return n;
    };
    const auto first = above("000000"), last = above("000002");
    for (int sp = 0; sp < 2; ++sp) {
      long long net = 0;
      for (std::size_t k = 0; k < r.axial.series.time.size(); ++k)
        net += r.axial.series.up[sp][k] - r.axial.series.down[sp][k];
      EXPECT_EQ(net, last[sp] - first[sp]) << "species " << sp;
    }
  }

  // Snapshots: one frame at the start of mixing and one every 0.1 s.
  ASSERT_TRUE(fs::exists(out / "snapshots.h5"));
  ASSERT_TRUE(fs::exists(out / "snapshots.xdmf"));
  const std::string xdmf = slurp(out / "snapshots.xdmf");
  const std::regex time_re("<Time Value=\"([^\"]+)\"");
  std::vector<double> times;
  for (auto it = std::sregex_iterator(xdmf.begin(), xdmf.end(), time_re); it != std::sregex_iterator();
       ++it)
    times.push_back(std::stod((*it)[1].str()));
  ASSERT_EQ(times.size(), 3u) << xdmf;
  EXPECT_NEAR(times[0], 0.0, 1e-9);
  EXPECT_NEAR(times[1], 0.1, 1e-6);
  EXPECT_NEAR(times[2], 0.2, 1e-6);

  // scripts/plot_bed.py draws the last frame. Without Debian's h5py and matplotlib
  // (scripts/setup.sh installs them) that part cannot run, and the test says so as a skip
  // rather than passing (the checks above have run by then).
  if (std::system("/usr/bin/python3 -c 'import h5py, matplotlib' > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "python3 h5py / matplotlib missing: scripts/plot_bed.py not checked";
  const fs::path png = tmp / "bed.png";
  const std::string cmd = "/usr/bin/python3 '" + std::string(TUMBLER_SOURCE_DIR) +
                          "/scripts/plot_bed.py' '" + png.string() + "' '" + out.string() +
                          "' > /dev/null 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_TRUE(fs::exists(png) && fs::file_size(png) > 1000) << png;
}

// ---------------------------------------------------------------------------------------
// 4./5. Time steps above the stability criteria.

double tiny_dt_hertz(const TempDir& tmp) {
  const fs::path scene = tmp / "tiny.json";
  write_text(scene, tiny_scene().dump(2));
  const json resolved = dry_run(scene, tmp.path());
  const double dt_hertz = resolved.at("derived").at("dt_hertz").get<double>();
  EXPECT_GT(dt_hertz, 0.0);
  return dt_hertz;
}

// The leap-frog limit of this scene's stiffest contact, in closed form: the fastest
// impact is a grain falling the drum's diameter (v = sqrt(2 g 2R)) onto another; the Hertz
// law F = (2/3) E sqrt(Rbar) delta^1.5 (E = Y / (1 - nu^2), Rbar = r/2, reduced mass m/2)
// stops it at delta_max = (15 (m/2) v^2 / (8 E sqrt(Rbar)))^0.4, where its tangent
// stiffness is k = E sqrt(Rbar delta_max), and leap-frog resolves that spring only for
// dt < 2 sqrt((m/2) / k). For the tiny scene that is 7.8 dt_H.
double tiny_pair_impact_limit(const json& resolved) {
  const json& p = resolved.at("particles");
  const double r = 0.5 * p.at("diameter").get<double>();
  const double m = p.at("density").get<double>() * 4.0 / 3.0 * std::acos(-1.0) * r * r * r;
  const double nu = p.at("poisson_ratio").get<double>();
  const double E = p.at("youngs_modulus").get<double>() / (1.0 - nu * nu);
  const double rbar = 0.5 * r, mu = 0.5 * m;
  const double v2 = 2.0 * 9.81 * 2.0 * resolved.at("drum").at("radius").get<double>();
  const double delta = std::pow(15.0 * mu * v2 / (8.0 * E * std::sqrt(rbar)), 0.4);
  return 2.0 * std::sqrt(mu / (E * std::sqrt(rbar * delta)));
}

// 12 and 25 dt_H are each at least 1.5x that closed-form limit, so each must be reported
// as unstable with exit code 3, whether the blow-up is caught at a regular check or at a
// neighbour-list rebuild between two checks. (3 and 4 dt_H run: the impacts are slower
// than the bound's worst case; 5 dt_H is already caught by the stability number.)
TEST(CliInstability, StepsFarAboveHertzAreReportedUnstable) {
  {
    TempDir tmp;
    const fs::path scene = tmp / "tiny.json";
    write_text(scene, tiny_scene().dump(2));
    const json resolved = dry_run(scene, tmp.path());
    const double limit = tiny_pair_impact_limit(resolved);
    const double dt_hertz = resolved.at("derived").at("dt_hertz").get<double>();
    EXPECT_GT(12.0 * dt_hertz, 1.5 * limit) << "limit " << limit / dt_hertz << " dt_H";
    EXPECT_LT(3.0 * dt_hertz, limit);
  }
  for (double factor : {12.0, 25.0}) {
  TempDir tmp;
  const double dt_hertz = tiny_dt_hertz(tmp);
  const fs::path scene = tmp / "unstable.json";
  // The scene asks for snapshots: their files are made before the run starts, and must
  // go with the rest when it does not finish (nothing half-written).
  write_text(scene, tiny_scene_with_dt(factor * dt_hertz, true).dump(2));
  // Under a parent that does not exist yet either (as results/ on a fresh checkout): the
  // run removes every directory it made.
  const fs::path out = tmp / "made" / "out";
  const Outcome o =
      tumbler({"run", scene.string(), "--out", out.string(), "--quiet", "--threads", "2"}, tmp.path());
  EXPECT_EQ(o.code, 3) << o;
  EXPECT_TRUE(contains(o.err, "unstable")) << o;
  EXPECT_TRUE(contains(o.err, "try dt")) << o;
  EXPECT_FALSE(fs::exists(out)) << o;
  EXPECT_FALSE(fs::exists(tmp / "made")) << o;
  // A directory that was there before stays, even empty, however the path names it.
  fs::create_directories(tmp / "keep");
  for (const std::string via : {"keep/sub/deeper", "ghost/../keep/sub", "keep/sub/"}) {
    const Outcome again = tumbler({"run", scene.string(), "--out", via, "--quiet", "--threads", "2"}, tmp.path());
    EXPECT_EQ(again.code, 3) << again;
    EXPECT_TRUE(fs::is_directory(tmp / "keep")) << via;
    EXPECT_TRUE(fs::is_empty(tmp / "keep")) << via;
    EXPECT_FALSE(fs::exists(tmp / "ghost")) << via;
  }
  }
}

// A run into a directory that holds an earlier run's output, which then goes unstable,
// leaves that output exactly as it was: its snapshots are staged beside it and only
// replace the earlier ones once the run has finished.
TEST(CliInstability, UnstableRunLeavesAnEarlierRunsOutputAsItWas) {
  TempDir tmp;
  const double dt_hertz = tiny_dt_hertz(tmp);
  const fs::path stable = tmp / "stable.json", unstable = tmp / "unstable.json";
  write_text(stable, tiny_scene_with_dt(dt_hertz / 10.0, false).dump(2));
  write_text(unstable, tiny_scene_with_dt(10.0 * dt_hertz, true).dump(2));
  const fs::path out = tmp / "out";
  const Outcome first =
      tumbler({"run", stable.string(), "--out", out.string(), "--quiet", "--threads", "2"}, tmp.path());
  ASSERT_EQ(first.code, 0) << first;
  const std::vector<std::string> files = {"result.h5", "snapshots.h5", "snapshots.xdmf", "summary.json"};
  ASSERT_EQ(sorted_listing(out), files);
  std::vector<std::string> before;
  for (const std::string& f : files) before.push_back(slurp(out / f));
  const Outcome second =
      tumbler({"run", unstable.string(), "--out", out.string(), "--quiet", "--threads", "2"}, tmp.path());
  EXPECT_EQ(second.code, 3) << second;
  EXPECT_EQ(sorted_listing(out), files) << second;  // no staging directory left either
  for (std::size_t k = 0; k < files.size(); ++k) EXPECT_EQ(slurp(out / files[k]), before[k]) << files[k];
  // A finished run without snapshots replaces the result and removes the earlier series,
  // which would otherwise sit beside a result it does not belong to.
  const Outcome third = tumbler({"run", stable.string(), "--out", out.string(), "--quiet", "--threads", "2",
                                 "--snapshot-interval", "0"},
                                tmp.path());
  EXPECT_EQ(third.code, 0) << third;
  EXPECT_EQ(sorted_listing(out), (std::vector<std::string>{"result.h5", "summary.json"})) << third;

  // A run killed by a signal leaves its staging directory; the next run into the
  // directory on this host removes those of processes that are gone, and no other.
  char host[256] = {};
  ASSERT_EQ(gethostname(host, sizeof host - 1), 0);
  const pid_t gone = fork();
  if (gone == 0) _exit(0);
  ASSERT_GT(gone, 0);
  ASSERT_EQ(waitpid(gone, nullptr, 0), gone);
  const std::string stale = ".run-partial-" + std::string(host) + "-" + std::to_string(gone);
  const std::string alive = ".run-partial-" + std::string(host) + "-" + std::to_string(getpid());
  const std::string elsewhere = ".run-partial-another-host-" + std::to_string(gone);
  for (const std::string& d : {stale, alive, elsewhere}) {
    fs::create_directories(out / d);
    write_text(out / d / "snapshots.h5", "left by a killed run");
  }
  const Outcome fourth = tumbler({"run", stable.string(), "--out", out.string(), "--quiet", "--threads", "2",
                                  "--snapshot-interval", "0"},
                                 tmp.path());
  EXPECT_EQ(fourth.code, 0) << fourth;
  std::vector<std::string> expected = {alive, elsewhere, "result.h5", "summary.json"};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(sorted_listing(out), expected) << fourth;
}

TEST(CliInstability, TenthOfHertzStepRuns) {
  TempDir tmp;
  const double dt_hertz = tiny_dt_hertz(tmp);
  const fs::path scene = tmp / "stable.json";
  write_text(scene, tiny_scene_with_dt(dt_hertz / 10.0, false).dump(2));
  const fs::path out = tmp / "out";
  const Outcome o =
      tumbler({"run", scene.string(), "--out", out.string(), "--quiet", "--threads", "2"}, tmp.path());
  EXPECT_EQ(o.code, 0) << o;
  EXPECT_TRUE(fs::exists(out / "result.h5")) << o;
  json summary;
  ASSERT_NO_THROW(summary = json::parse(slurp(out / "summary.json"))) << o;
  const std::string status = summary.at("status").get<std::string>();
  EXPECT_TRUE(status == "ok" || status == "censored") << status;
}

TEST(CliInstability, StepAboveCriteriaIsRefusedWithoutAllowUnstable) {
  TempDir tmp;
  const double dt_hertz = tiny_dt_hertz(tmp);
  const fs::path scene = tmp / "refused.json";
  write_text(scene, tiny_scene_with_dt(3.0 * dt_hertz, false).dump(2));
  const fs::path out = tmp / "out";
  const Outcome o = tumbler({"run", scene.string(), "--out", out.string(), "--quiet"}, tmp.path());
  EXPECT_EQ(o.code, 2) << o;
  EXPECT_TRUE(contains(o.err, scene.string() + ": /time/dt: ")) << o;
  EXPECT_TRUE(contains(o.err, "allow_unstable_dt")) << o;
  EXPECT_FALSE(fs::exists(out)) << o;
  const Outcome d = tumbler({"run", "--dry-run", scene.string()}, tmp.path());
  EXPECT_EQ(d.code, 2) << d;
  EXPECT_TRUE(contains(d.err, "/time/dt")) << d;
}

// ---------------------------------------------------------------------------------------
// 6. tumbler validate --json

TEST(CliValidate, JsonTableAllPass) {
  TempDir cwd;
  const Outcome o = tumbler({"validate", "--json", "--threads", "2"}, cwd.path());
  EXPECT_EQ(o.code, 0) << o;
  json j;
  ASSERT_NO_THROW(j = json::parse(o.out)) << o;
  ASSERT_TRUE(j.is_array()) << o;
  ASSERT_FALSE(j.empty()) << o;
  std::set<std::string> names;
  for (const json& c : j) {
    SCOPED_TRACE(c.dump());
    ASSERT_TRUE(c.is_object());
    ASSERT_TRUE(c.contains("name") && c["name"].is_string());
    EXPECT_TRUE(names.insert(c["name"].get<std::string>()).second) << "duplicate case name";
    for (const char* key : {"expected", "measured", "tolerance"})
      EXPECT_TRUE(c.contains(key) && c[key].is_number()) << key;
    ASSERT_TRUE(c.contains("pass") && c["pass"].is_boolean());
    ASSERT_TRUE(c.contains("tolerance_is_relative") && c["tolerance_is_relative"].is_boolean());
    expect_case_within_tolerance(c["name"].get<std::string>(), c["expected"].get<double>(),
                                 c["measured"].get<double>(), c["tolerance"].get<double>(),
                                 c["tolerance_is_relative"].get<bool>(), c["pass"].get<bool>());
  }
  EXPECT_TRUE(dir_is_empty(cwd.path()));
  // --out writes the same table, whatever is printed (the cases are deterministic).
  const Outcome written = tumbler({"validate", "--threads", "2", "--out", "v"}, cwd.path());
  EXPECT_EQ(written.code, 0) << written;
  EXPECT_TRUE(contains(written.out, "all cases pass")) << written;
  EXPECT_EQ(json::parse(slurp(cwd / "v" / "validation.json")), j);
  // An --out that is a file is bad input before any case runs.
  const Outcome bad = tumbler({"validate", "--out", (cwd / "v" / "validation.json").string()}, cwd.path());
  EXPECT_EQ(bad.code, 2) << bad;
  EXPECT_TRUE(contains(bad.err, "--out: expected an output directory")) << bad;
}

// `validate --repose` on a drum too narrow for the protocol: 2R = 8.8 mm splits into one
// surface column (columns as close as possible to 2 d = 6 mm), and a fit needs two, so no
// sample can have an angle whatever the grains do. That is a failed measurement (exit 1,
// saying why and naming the scene), not a NaN angle with exit 0; --json is JSON then too,
// with null where there is no number.
TEST(CliValidate, ReposeWithoutAFittableSurfaceFailsAndSaysWhy) {
  TempDir cwd;
  const fs::path scene = cwd / "narrow.json";
  json narrow = tiny_scene();
  narrow["name"] = "narrow";
  narrow["drum"] = {{"radius", 0.0044}, {"length", 0.06}};
  narrow["particles"]["fill"] = 0.1;
  write_text(scene, narrow.dump());
  const Outcome o = tumbler({"validate", "--repose", scene.string(), "--json", "--threads", "2", "--out", "r"},
                            cwd.path());
  EXPECT_EQ(o.code, 1) << o;
  // --out writes the failed measurement too (angle null): no earlier file is left
  // looking like this run's.
  EXPECT_TRUE(json::parse(slurp(cwd / "r" / "repose.json")).at("angle_degrees").is_null()) << o;
  EXPECT_TRUE(contains(o.err, scene.string() + ": no dynamic angle of repose")) << o;
  json j;
  ASSERT_NO_THROW(j = json::parse(o.out)) << o;
  EXPECT_TRUE(j.at("angle_degrees").is_null()) << o;
  EXPECT_EQ(j.at("scene"), "narrow");
  EXPECT_EQ(j.at("samples").size(), 5u) << o;
  EXPECT_LT(j.at("min_columns").get<int>(), 2) << o;
  const Outcome text = tumbler({"validate", "--repose", scene.string(), "--threads", "2"}, cwd.path());
  EXPECT_EQ(text.code, 1) << text;
  EXPECT_FALSE(contains(text.out, "nan")) << text;
}

// ---------------------------------------------------------------------------------------
// 7. Help, version and bad command lines.

TEST(CliCommandLine, HelpExitsZero) {
  TempDir cwd;
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{"--help"}, {"run", "--help"}, {"validate", "--help"},
                                             {"bench", "--help"}, {"--version"}}) {
    const Outcome o = tumbler(args, cwd.path());
    EXPECT_EQ(o.code, 0) << o;
    EXPECT_FALSE(o.out.empty()) << o;
  }
  const Outcome run_help = tumbler({"run", "--help"}, cwd.path());
  EXPECT_TRUE(contains(run_help.out, "--dry-run")) << run_help;
  EXPECT_TRUE(contains(run_help.out, "--out")) << run_help;
  EXPECT_TRUE(dir_is_empty(cwd.path()));
}

// `run --backend cuda` on a machine without a CUDA device (CI) is bad input, exit 2, naming
// --backend and what to use instead, with nothing written. Where a device is present the
// test skips, decided before the command runs: a skip decided from the command's exit
// code would also skip a run that fell back to the CPU silently, the regression to catch.
TEST(CliRun, CudaBackendWithoutADeviceExitsTwo) {
  if (engine::cuda_backend_available()) GTEST_SKIP() << "a CUDA device is present";
  TempDir cwd;
  const std::string scene = kSourceDir + "/tests/scenes/tiny_baffled.json";
  const Outcome o = tumbler({"run", scene, "--backend", "cuda", "--out", "out", "--quiet"}, cwd.path());
  EXPECT_EQ(o.code, 2) << o;
  EXPECT_TRUE(contains(o.err, "command line: --backend: expected a backend this machine can run, found \"cuda\""))
      << o;
  EXPECT_TRUE(contains(o.err, "use \"cpu\"")) << o;
  EXPECT_TRUE(dir_is_empty(cwd.path())) << o;
}

// Each bad command line is exit 2 with a message in the form of every other bad input
// ("tumbler: error: command line: ...") that names what was wrong (the option or word, or
// what was expected) and the help to read, and nothing is written.
TEST(CliCommandLine, BadCommandLinesExitTwo) {
  TempDir cwd;
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{}, "no command: expected one of run, validate, bench"},
      {{"frobnicate"}, "unknown command 'frobnicate': expected one of run, validate, bench"},
      {{"--frobnicate"}, "unknown option '--frobnicate': expected one of run, validate, bench"},
      {{"run", "--frobnicate", "--dry-run", kBaseCase}, "'tumbler run' does not take this argument: --frobnicate"},
      {{"run"}, "scene"},  // the positional it needs
      {{"run", "--dry-run", kBaseCase, "--threads", "-1"}, "--threads: expected a whole number from 0 to 4096, found -1"},
      // Counts: whole numbers in their range, checked before CLI11's conversion, which named
      // no expectation ("Could not convert"); and no more threads than start.
      {{"run", "--dry-run", kBaseCase, "--threads", "1.5"}, "--threads: expected a whole number from 0 to 4096, found 1.5"},
      {{"sweep", kBaseCase, "--concurrent", "100000"}, "--concurrent: expected a whole number from 1 to 1024, found 100000"},
      // A long drum past a scene's particle limit allocated 6.7 GB and more before failing.
      {{"bench", "--sizes", "5e7", "--skip-base"}, "--sizes: expected a whole number from 1 to 40000000, found 5e7"},
      {{"bench", "--repeats", "2.5"}, "--repeats: expected a whole number from 1 to 1000000, found 2.5"},
      // An empty path was "not given": the default directory, over an earlier run there.
      {{"run", kBaseCase, "--out", ""}, "--out: expected a path, found an empty value"},
      {{"sweep", kBaseCase, "--cache", ""}, "--cache: expected a path, found an empty value"},
      {{"run", "--dry-run", kBaseCase, "--backend", "abacus"}, "abacus"},
      {{"validate", "--frobnicate"}, "--frobnicate"},
      {{"bench", "--steps", "0"}, "--steps"},
      // report simulates nothing: the options it does not take, in the order given.
      {{"report", kBaseCase, "--backend", "cpu"}, "'tumbler report' does not take these arguments: --backend cpu"},
      // nan and inf settled forever; a negative time is no settling either.
      {{"bench", "--settle-time", "nan"}, "--settle-time: expected a finite number >= 0, found nan"},
      {{"bench", "--settle-time", "-1"}, "--settle-time: expected a finite number >= 0, found -1"},
      {{"bench", "--flow-time", "inf"}, "--flow-time: expected a finite number >= 0, found inf"},
      {{"bench", "--flow-time", "-0.5"}, "--flow-time: expected a finite number >= 0, found -0.5"},
      // Refused before the base case is settled, not answered with an empty table.
      {{"bench", "--skip-base"}, "--skip-base: expected something else to time with it: --sizes, --concurrent"},
      {{"bench", "--variants", "--backend", "cpu"}, "--variants: expected the CUDA backend"},
      {{"bench", "--phases", "--backend", "cpu"}, "--phases: expected the CUDA backend"},
      {{"bench", "--fidelity", "ultra"}, "command line: --fidelity: expected one of the fidelity levels"},
      {{"bench", "--pooled", "--backend", "cpu"}, "--pooled: expected the CUDA backend"},
      {{"bench", "--no-pooled", "--backend", "cpu"}, "--no-pooled: expected the CUDA backend"},
      {{"bench", "--lanes", "4", "--backend", "cpu"}, "--lanes: expected the CUDA backend"},
      {{"bench", "--blocks-per-sm", "6", "--backend", "cpu"}, "--blocks-per-sm: expected the CUDA backend"},
      {{"bench", "--path", "graph", "--backend", "cpu"}, "--path: expected the CUDA backend"},
      {{"bench", "--cell-order", "axial", "--backend", "cpu"}, "--cell-order: expected the CUDA backend"},
      {{"confirm", kBaseCase, "--shard", "0/2"}, "'tumbler confirm' does not take these arguments: --shard 0/2"},
      // An optimisation is one search per N_b: no shards, and none in its --help.
      {{"optimise", kBaseCase, "--shard", "0/2"}, "'tumbler optimise' does not take these arguments: --shard 0/2"},
      // Quoted where a word holds a space, so the words can be told apart.
      {{"run", kBaseCase, "x y"}, "'tumbler run' does not take this argument: 'x y'"},
  };
  for (const auto& [args, names] : bad) {
    const Outcome o = tumbler(args, cwd.path());
    EXPECT_EQ(o.code, 2) << o;
    EXPECT_TRUE(contains(o.err, "tumbler: error: command line: ")) << o;
    EXPECT_TRUE(contains(o.err, names)) << "expected \"" << names << "\" in: " << o;
  }
  EXPECT_TRUE(dir_is_empty(cwd.path()));
}

// Each command's help names its own defaults: confirm's report directory is
// results/<study>_confirm (not the drivers' results/<study>), and it has no shards.
TEST(CliCommandLine, ConfirmHelpSaysItsOwnDefaults) {
  TempDir cwd;
  const Outcome confirm = tumbler({"confirm", "--help"}, cwd.path());
  EXPECT_EQ(confirm.code, 0) << confirm;
  EXPECT_TRUE(contains(confirm.out, "results/<study name>_confirm")) << confirm;
  EXPECT_FALSE(contains(confirm.out, "--shard")) << confirm;
  const Outcome sweep = tumbler({"sweep", "--help"}, cwd.path());
  EXPECT_TRUE(contains(sweep.out, "--shard")) << sweep;
  EXPECT_FALSE(contains(sweep.out, "_confirm")) << sweep;
  EXPECT_TRUE(contains(tumbler({"sample", "--help"}, cwd.path()).out, "--shard"));
  const Outcome optimise = tumbler({"optimise", "--help"}, cwd.path());
  EXPECT_EQ(optimise.code, 0) << optimise;
  EXPECT_FALSE(contains(optimise.out, "--shard")) << optimise;
}

// Output options are checked before anything runs: a file where the directory should be
// (or on its path) and a negative or NaN snapshot interval are bad input naming the
// option, exit 2, and nothing is written.
TEST(CliCommandLine, RunOutputOptionsAreChecked) {
  TempDir cwd;
  const fs::path scene = cwd / "tiny.json";
  write_text(scene, tiny_scene().dump(2));
  write_text(cwd / "a_file", "x");
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"--out", (cwd / "a_file").string()}, "command line: --out: expected an output directory"},
      {{"--out", (cwd / "a_file" / "sub").string()}, "command line: --out: expected an output directory"},
      {{"--snapshot-interval", "-1"}, "--snapshot-interval: expected a finite number >= 0, found -1"},
      {{"--snapshot-interval", "nan"}, "--snapshot-interval: expected a finite number >= 0, found nan"},
      // Off the step grid (dt = 1e-5 s): dt and the interval in full, not rounded to 1e-6.
      {{"--snapshot-interval", "0.000125"},
       "--snapshot-interval: expected a whole number of time steps (dt = 1e-05 s), found 0.000125 s = 12.5 steps"},
  };
  // The dry run checks them too, so that it shows what the run would meet.
  for (const bool dry : {false, true}) {
    for (const auto& [extra, message] : bad) {
      std::vector<std::string> args = {"run", scene.string(), "--quiet"};
      if (dry) args.push_back("--dry-run");
      args.insert(args.end(), extra.begin(), extra.end());
      const Outcome o = tumbler(args, cwd.path());
      EXPECT_EQ(o.code, 2) << o;
      EXPECT_TRUE(contains(o.err, message)) << o;
      EXPECT_EQ(sorted_listing(cwd.path()), (std::vector<std::string>{"a_file", "tiny.json"})) << o;
    }
  }
  // On the step grid (5,000 steps of 1e-5 s), or 0 (no snapshots): taken, as the dry run's
  // dump of the resolved scene shows.
  for (const double interval : {0.05, 0.0}) {
    std::ostringstream value;
    value << interval;
    const Outcome taken = tumbler({"run", scene.string(), "--dry-run", "--snapshot-interval", value.str()}, cwd.path());
    ASSERT_EQ(taken.code, 0) << taken;
    EXPECT_EQ(json::parse(taken.out)["output"]["snapshot_interval"].get<double>(), interval) << taken;
  }
  // A directory where the run would put one of its files: refused before the run, not
  // found after it (when the new result could no longer replace the old one whole).
  fs::create_directories(cwd / "o" / "summary.json");
  const Outcome blocked = tumbler({"run", scene.string(), "--quiet", "--out", (cwd / "o").string()}, cwd.path());
  EXPECT_EQ(blocked.code, 2) << blocked;
  EXPECT_TRUE(contains(blocked.err, "command line: --out: '" + (cwd / "o" / "summary.json").string() + "' is in the way"))
      << blocked;
  EXPECT_EQ(sorted_listing(cwd / "o"), (std::vector<std::string>{"summary.json"})) << blocked;
}

// The progress and the result say how settling ended (SPEC §3: at rest, or at a settle time): the tiny
// bed cut off at 10 ms is still falling (a fall of a few mm takes tens of ms); given 2 s
// it comes to rest.
TEST(CliCommandLine, RunSaysWhetherTheBedSettledAtRest) {
  TempDir cwd;
  for (const bool cut_off : {true, false}) {
    json s = tiny_scene();
    s["settling"]["min_time"] = 0.01;
    s["settling"]["max_time"] = cut_off ? 0.01 : 2.0;
    s["time"]["t_max"] = 0.05;
    s["output"]["snapshot_interval"] = 0.0;
    const fs::path scene = cwd / "tiny.json";
    write_text(scene, s.dump(2));
    const Outcome o = tumbler({"run", scene.string(), "--out", (cwd / "out").string(), "--threads", "1"}, cwd.path());
    ASSERT_EQ(o.code, 0) << o;
    EXPECT_EQ(contains(o.err, "stopped at settling.max_time before the bed was at rest"), cut_off) << o;
    EXPECT_EQ(contains(o.err, ", at rest"), !cut_off) << o;
    // ... and the result records it (summary.json from result.h5's /timings).
    const json summary = json::parse(slurp(cwd / "out" / "summary.json"));
    EXPECT_EQ(summary.at("settled_at_rest"), !cut_off) << summary.dump(2);
  }
}

TEST(CliCommandLine, MissingSceneFileExitsTwo) {
  TempDir cwd;
  const std::string missing = (cwd / "no_such_scene.json").string();
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{{"run", missing}, {"run", "--dry-run", missing}}) {
    const Outcome o = tumbler(args, cwd.path());
    EXPECT_EQ(o.code, 2) << o;
    EXPECT_TRUE(contains(o.err, "no_such_scene.json")) << o;
  }
  EXPECT_TRUE(dir_is_empty(cwd.path()));
}

// A scene's fidelity label must name a level (a typo would label every result wrongly):
// exit 2 naming the file and /fidelity, nothing written, wherever a scene file is read
// (run, a dry run, bench's and validate's scenes), before anything is simulated.
TEST(CliCommandLine, UnknownFidelityLabelExitsTwo) {
  TempDir cwd;
  json s = tiny_scene();
  s["fidelity"] = "screenign";
  const fs::path scene = cwd / "labelled.json";
  write_text(scene, s.dump(2));
  for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
           {"run", scene.string(), "--out", (cwd / "o").string()},
           {"run", "--dry-run", scene.string()},
           {"bench", "--base-case", scene.string(), "--steps", "10", "--repeats", "1"},
           {"validate", "--repose", scene.string()},
           {"validate", "--base-case", scene.string()}}) {
    const Outcome o = tumbler(args, cwd.path());
    EXPECT_EQ(o.code, 2) << o;
    EXPECT_TRUE(contains(o.err, "labelled.json")) << o;
    EXPECT_TRUE(contains(o.err, "/fidelity")) << o;
    EXPECT_TRUE(contains(o.err, "found \"screenign\"")) << o;
  }
  EXPECT_FALSE(fs::exists(cwd / "o"));
}

// ---------------------------------------------------------------------------------------
// 8. tumbler bench: on studies/demo_small.json as the base case (1,535 grains; the real
// base case settles 14,030, tens of seconds on two cores): both cases, with the particle
// counts the scene reader gives the scene and the scene at half its radius and length.

TEST(CliBench, ShortJsonBenchmark) {
  TempDir cwd;
  const std::string scene = std::string(TUMBLER_SOURCE_DIR) + "/studies/demo_small.json";
  json half = json::parse(slurp(scene));
  half["drum"]["radius"] = 0.5 * half["drum"]["radius"].get<double>();
  half["drum"]["length"] = 0.5 * half["drum"]["length"].get<double>();
  // The baffles are given as ratios of the drum, so they follow it as in the benchmark.
  const fs::path half_file = cwd / "half.json";
  write_text(half_file, half.dump(2));
  const long long full_count = dry_run(scene, cwd.path()).at("particles").at("count").get<long long>();
  const long long half_count = dry_run(half_file, cwd.path()).at("particles").at("count").get<long long>();
  fs::remove(half_file);
  // With a long drum of two copies of the bed too, which is timed with at most 3 repeats
  // and never more steps than --steps asks for (a floor of 50 once ran it 50 for --steps
  // 20): each case says what it timed.
  const Outcome o = tumbler({"bench", "--base-case", scene, "--steps", "20", "--repeats", "4", "--json",
                             "--settle-time", "0.001", "--threads", "2", "--sizes", std::to_string(2 * full_count)},
                            cwd.path());
  ASSERT_EQ(o.code, 0) << o;
  json j;
  ASSERT_NO_THROW(j = json::parse(o.out)) << o;
  EXPECT_EQ(j.at("steps_per_repeat").get<long long>(), 20);
  EXPECT_EQ(j.at("repeats").get<int>(), 4);
  EXPECT_EQ(j.at("threads").get<int>(), 2);
  ASSERT_TRUE(j.at("cases").is_array());
  ASSERT_EQ(j["cases"].size(), 3u);
  EXPECT_EQ(j["cases"][0].at("particles").get<long long>(), full_count);
  EXPECT_EQ(j["cases"][1].at("particles").get<long long>(), half_count);
  EXPECT_EQ(j["cases"][2].at("particles").get<long long>(), 2 * full_count);
  EXPECT_LT(half_count, full_count / 4);  // an eighth of the volume at the same fill
  for (int k = 0; k < 3; ++k) {
    const json& c = j["cases"][k];
    EXPECT_EQ(c.at("steps_per_repeat").get<long long>(), 20) << k;
    EXPECT_EQ(c.at("repeats").get<int>(), k < 2 ? 4 : 3) << k;
    EXPECT_GT(c.at("us_per_step_median").get<double>(), 0.0);
    EXPECT_GE(c.at("us_per_step_median").get<double>(), c.at("us_per_step_min").get<double>());
    EXPECT_LE(c.at("us_per_step_median").get<double>(), c.at("us_per_step_max").get<double>());
    EXPECT_GT(c.at("particle_steps_per_second").get<double>(), 0.0);
  }
  EXPECT_TRUE(dir_is_empty(cwd.path()));
  // --out: the same figures as --json, in DIR/bench.json, the table printed as usual.
  const Outcome out = tumbler({"bench", "--base-case", scene, "--steps", "5", "--repeats", "1", "--settle-time",
                               "0.001", "--threads", "2", "--out", "b"},
                              cwd.path());
  ASSERT_EQ(out.code, 0) << out;
  EXPECT_TRUE(contains(out.out, "backend cpu, 5 steps x 1 repeats")) << out;
  const json b = json::parse(slurp(cwd / "b" / "bench.json"));
  EXPECT_EQ(b.at("steps_per_repeat").get<long long>(), 5);
  ASSERT_EQ(b.at("cases").size(), 2u);  // the base case and its 1/8-size case
  EXPECT_EQ(b["cases"][0].at("particles").get<long long>(), full_count);
}

// A base case too small for the 1/8-size case: exit 2 naming the base-case file, the
// field and the way out (--skip-base), where the derived scene has no file of its own;
// before anything is timed (no figure printed).
TEST(CliBench, BaseCaseTooSmallForItsEighthNamesTheFile) {
  TempDir cwd;
  const std::string scene = std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/sanitizer_tiny.json";
  const Outcome o = tumbler({"bench", "--base-case", scene, "--steps", "20", "--repeats", "1",
                             "--settle-time", "0.001", "--threads", "1"},
                            cwd.path());
  EXPECT_EQ(o.code, 2) << o;
  EXPECT_FALSE(contains(o.err, "us/step")) << o;
  EXPECT_TRUE(contains(o.err, scene + ": /particles: the benchmark's 1/8-size case")) << o;
  EXPECT_TRUE(contains(o.err, "--skip-base")) << o;
  EXPECT_TRUE(dir_is_empty(cwd.path()));
}

// bench --flow-time times the bed after the drum has turned for that long, and the cases
// say so. That the flow is simulated shows in the contacts: 0.005 s after the loose lattice
// is let go no grain has landed yet, while 0.2 s more, the drum turning, lay the grains in
// a bed (a flow time ignored would leave the first figure). The timed scene must have its
// baffles turned by the drum's angle (0.63 rad after 0.2 s at 30 rpm): timed in the scene
// as written, the plates jump into the bed and the run stops at its 4th step with an
// overlap of half a diameter (exit 3; tried on 2026-12-17 by passing the unturned scene).
// EngineInvariants.TurnedBafflesContinueARunFromDrumAngleZero holds the turn to the
// uninterrupted run.
TEST(CliBench, FlowTimeTimesTheBedTheTurningDrumLeaves) {
  TempDir cwd;
  const std::string scene = std::string(TUMBLER_SOURCE_DIR) + "/studies/demo_small.json";
  auto bench = [&](const std::string& flow) {
    const Outcome o = tumbler({"bench", "--base-case", scene, "--backend", "cpu", "--threads", "2", "--steps", "20",
                               "--repeats", "1", "--json", "--settle-time", "0.005", "--flow-time", flow,
                               "--skip-base", "--concurrent", "1"},
                              cwd.path());
    EXPECT_EQ(o.code, 0) << o;
    json j;
    EXPECT_NO_THROW(j = json::parse(o.out)) << o;
    return j.at("cases").at(0);
  };
  const json still = bench("0");
  const json flowing = bench("0.2");
  EXPECT_EQ(still.at("name").get<std::string>(), "base case");
  EXPECT_EQ(flowing.at("name").get<std::string>(), "base case, flowing 0.2 s");
  EXPECT_EQ(still.at("particles").get<long long>(), flowing.at("particles").get<long long>());
  EXPECT_LT(still.at("contacts_per_particle").get<double>(), 0.1) << still;
  EXPECT_GT(flowing.at("contacts_per_particle").get<double>(), 0.5) << flowing;
  EXPECT_TRUE(dir_is_empty(cwd.path()));
}

// bench --shuffled times the same beds with their particles in a random order: the states
// move together, so everything that does not depend on the order is unchanged (the
// particle counts, the longest neighbour row, the contacts per particle up to a contact
// that the permuted sums' last bits could flip in 20 steps) and the cases say so.
TEST(CliBench, ShuffledBedsKeepEveryOrderFreeFigure) {
  TempDir cwd;
  const std::string scene = std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/sanitizer_tiny.json";
  std::vector<json> runs;
  for (const bool shuffled : {false, true}) {
    std::vector<std::string> args = {"bench", "--base-case", scene, "--backend", "cpu", "--threads", "1",
                                     "--steps", "20", "--repeats", "1", "--json", "--settle-time", "0.1",
                                     "--skip-base", "--concurrent", "1", "2"};
    if (shuffled) args.push_back("--shuffled");
    const Outcome o = tumbler(args, cwd.path());
    ASSERT_EQ(o.code, 0) << o;
    json j;
    ASSERT_NO_THROW(j = json::parse(o.out)) << o;
    ASSERT_EQ(j.at("cases").size(), 2u) << o;  // one scene, then two at once
    runs.push_back(j);
  }
  for (std::size_t c = 0; c < 2; ++c) {
    const json& a = runs[0]["cases"][c];
    const json& b = runs[1]["cases"][c];
    EXPECT_FALSE(contains(a.at("name").get<std::string>(), "shuffled"));
    EXPECT_TRUE(contains(b.at("name").get<std::string>(), "shuffled")) << b;
    const long long n = a.at("particles").get<long long>();
    EXPECT_EQ(n, b.at("particles").get<long long>());
    EXPECT_EQ(a.at("max_neighbours").get<int>(), b.at("max_neighbours").get<int>());
    EXPECT_GT(a.at("contacts_per_particle").get<double>(), 0.0) << "the bed should have settled into contact";
    EXPECT_NEAR(a.at("contacts_per_particle").get<double>(), b.at("contacts_per_particle").get<double>(),
                1.5 / static_cast<double>(n));
  }
  EXPECT_TRUE(dir_is_empty(cwd.path()));
}

}  // namespace
