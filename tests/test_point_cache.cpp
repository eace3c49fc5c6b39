// The point cache (study/point_cache.hpp): keys follow the resolved scene, not its
// spelling; a bad file is never trusted and never lost; concurrent writers need no lock.
#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "engine/errors.hpp"
#include "engine/scene_file.hpp"
#include "engine/version.hpp"
#include "study/hdf5_file.hpp"
#include "study/point_cache.hpp"
#include "study/result_record.hpp"
#include "temp_dir.hpp"

namespace {

namespace fs = std::filesystem;
using study::CacheLookup;
using study::PointCache;
using study::RunResult;
using Kind = CacheLookup::Kind;

engine::Scene scene(std::uint64_t seed = 1, double dt = 1e-6) {
  nlohmann::json j = nlohmann::json::parse(
      R"({"name":"t","drum":{"radius":0.02,"length":0.03},"particles":{"fill":0.3}})");
  j["seed"] = seed;
  j["time"] = {{"dt", dt}};
  return engine::scene_from_json(j, "inline");
}

// A synthetic result: the cache only stores it, so no simulation is needed.
RunResult result(double scale = 1.0) {
  RunResult r;
  r.particle_count = 321;
  r.status = study::RunStatus::Ok;
  r.curve.cell_size = 0.006;
  r.curve.axial_slices = 4;
  for (int i = 0; i < 5; ++i) {
    r.curve.time.push_back(0.05 * i);
    r.curve.index.push_back(scale * (1.0 - std::exp(-0.7 * i)));
    r.curve.axial_index.push_back(scale * 0.2 * i);
  }
  r.mixing.target = 0.9;
  r.mixing.t_raw = 0.2;
  r.mixing.reached = true;
  r.mixing.t_fit = 0.19 * scale;
  r.mixing.fit_ok = true;
  r.mixing95.target = 0.95;
  r.mixing95.t_raw = std::nan("");
  r.neighbour_rebuilds = 17;
  r.final_kinetic_energy = 1.5e-6;
  r.timings.mixing_steps = 200000;
  r.timings.total_wall = 3.25;
  r.provenance.backend = "cpu";
  r.provenance.host = "test";
  return r;
}

void expect_same(const RunResult& a, const RunResult& b) {
  EXPECT_EQ(a.scene_json, b.scene_json);
  EXPECT_EQ(a.particle_count, b.particle_count);
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.message, b.message);
  EXPECT_EQ(a.curve.cell_size, b.curve.cell_size);
  EXPECT_EQ(a.curve.axial_slices, b.curve.axial_slices);
  EXPECT_EQ(a.curve.time, b.curve.time);
  EXPECT_EQ(a.curve.index, b.curve.index);
  EXPECT_EQ(a.curve.axial_index, b.curve.axial_index);
  EXPECT_EQ(a.mixing.t_fit, b.mixing.t_fit);
  EXPECT_EQ(a.mixing.reached, b.mixing.reached);
  EXPECT_TRUE(std::isnan(b.mixing95.t_raw));
  EXPECT_EQ(a.neighbour_rebuilds, b.neighbour_rebuilds);
  EXPECT_EQ(a.final_kinetic_energy, b.final_kinetic_energy);
  EXPECT_EQ(a.timings.mixing_steps, b.timings.mixing_steps);
  EXPECT_EQ(a.timings.total_wall, b.timings.total_wall);
  EXPECT_EQ(a.provenance.backend, b.provenance.backend);
  EXPECT_EQ(a.provenance.physics_version, b.provenance.physics_version);
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

void spit(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

std::vector<fs::path> quarantined(const PointCache& c) {
  std::vector<fs::path> out;
  const fs::path q = fs::path(c.dir()) / "quarantine";
  if (fs::exists(q))
    for (const auto& e : fs::directory_iterator(q)) out.push_back(e.path());
  return out;
}

TEST(PointCache, Fnv1aMatchesPublishedVectors) {
  EXPECT_EQ(study::fnv1a_64(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(study::fnv1a_64("a"), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(study::fnv1a_64("foobar"), 0x85944171f73967e8ULL);
}

TEST(PointCache, KeyIsTheDocumentedHashOfTheCanonicalScene) {
  const engine::Scene s = scene();
  const std::string canonical = study::canonical_scene_json(s);
  EXPECT_EQ(canonical.find("derived"), std::string::npos);
  EXPECT_EQ(canonical.find('\n'), std::string::npos);
  char hex[17];
  std::snprintf(
      hex, sizeof hex, "%016llx",
      static_cast<unsigned long long>(study::fnv1a_64(
          "tumbler-physics-" + std::to_string(engine::kPhysicsVersion) + "\n" + canonical)));
  EXPECT_EQ(study::cache_key(s), hex);

  // Above 2 x min(dt_R, dt_H) the key also names the stability check's count (2026-12-16:
  // pairs counted twice), so that no record made with the old count is served there; at
  // 1.6 x (the screening level's step) it does not.
  // The scene read back from its canonical JSON (how all() checks a file's name) gives the
  // same key, so such a record is listed, not reported as misplaced.
  for (const double factor : {1.6, 2.5}) {
    engine::Scene near = s;
    near.time.allow_unstable_dt = true;
    const double steps_per_sample = std::round(near.mixing.sample_interval /
                                               (factor * engine::time_step_criteria(near).limit()));
    near.time.dt = near.mixing.sample_interval / steps_per_sample;  // on the sampling grid
    const std::string c = study::canonical_scene_json(near);
    std::string hashed = "tumbler-physics-" + std::to_string(engine::kPhysicsVersion) + "\n" + c;
    if (factor > 2.0) hashed += "\nstability-count-pairs-twice";
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(study::fnv1a_64(hashed)));
    EXPECT_EQ(study::cache_key(near), hex) << factor;
    TempDir tmp;
    const PointCache cache(tmp.file("cache"));
    cache.store(near, result());
    EXPECT_EQ(cache.lookup(near).kind, Kind::Hit) << factor;
    int reported = 0;
    EXPECT_EQ(cache.all([&](const std::string&, const std::string&) { ++reported; }).size(), 1u) << factor;
    EXPECT_EQ(reported, 0) << factor;
  }
}

TEST(PointCache, MissThenStoreThenHit) {
  TempDir tmp;
  const PointCache cache(tmp.file("cache/nested"));  // made by the first store, not here
  EXPECT_FALSE(fs::exists(cache.dir()));
  const engine::Scene s = scene();
  EXPECT_EQ(cache.lookup(s).kind, Kind::Miss);
  EXPECT_TRUE(cache.all().empty());
  EXPECT_FALSE(fs::exists(cache.dir()));  // reading creates nothing

  RunResult r = result();
  cache.store(s, r);
  EXPECT_EQ(cache.path_for(s), tmp.file("cache/nested/" + study::cache_key(s) + ".h5"));
  ASSERT_TRUE(fs::is_regular_file(cache.path_for(s)));

  const CacheLookup hit = cache.lookup(s);
  ASSERT_EQ(hit.kind, Kind::Hit) << hit.message;
  ASSERT_TRUE(hit.result);
  r.scene_json = study::canonical_scene_json(s);
  r.provenance.physics_version = engine::kPhysicsVersion;
  expect_same(r, *hit.result);
}

// Two processes evaluated the same point: one stored a result, the other's run failed. The
// failure must not replace the result (a later evaluation would set it aside and simulate
// again, and the result would be gone); a result does replace a stored failure.
TEST(PointCache, AFailureNeverReplacesAStoredRecord) {
  TempDir tmp;
  const PointCache cache(tmp.path.string());
  const engine::Scene s = scene();
  RunResult ok = result();
  RunResult failed = result();
  failed.status = study::RunStatus::Failed;
  failed.message = "out of memory on the other shard";
  ASSERT_TRUE(cache.store(s, ok));
  EXPECT_FALSE(cache.store(s, failed));
  const CacheLookup kept = cache.lookup(s);
  ASSERT_EQ(kept.kind, Kind::Hit) << kept.message;
  EXPECT_EQ(kept.result->status, ok.status);
  EXPECT_EQ(kept.result->mixing.t_fit, ok.mixing.t_fit);
  std::size_t files = 0;  // and no temporary left behind
  for (const auto& e : fs::directory_iterator(tmp.path)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 1u);

  const engine::Scene other = scene(2);
  ASSERT_TRUE(cache.store(other, failed));  // an empty slot takes a failure
  ASSERT_TRUE(cache.store(other, ok));      // and a result replaces it
  EXPECT_EQ(cache.lookup(other).result->status, ok.status);
}

TEST(PointCache, StoreAcceptsRunSceneJsonAndRejectsAnotherScene) {
  TempDir tmp;
  const PointCache cache(tmp.path.string());
  const engine::Scene s = scene();
  RunResult r = result();
  r.scene_json = engine::scene_to_json(s).dump(2);  // with "derived", as run_scene writes it
  cache.store(s, r);
  const CacheLookup hit = cache.lookup(s);
  ASSERT_EQ(hit.kind, Kind::Hit) << hit.message;
  EXPECT_EQ(hit.result->scene_json, study::canonical_scene_json(s));

  r.scene_json = study::canonical_scene_json(scene(2));
  EXPECT_THROW(cache.store(s, r), std::invalid_argument);
  r.scene_json.clear();
  r.provenance.physics_version = engine::kPhysicsVersion + 1;
  EXPECT_THROW(cache.store(s, r), std::invalid_argument);
}

TEST(PointCache, KeyIgnoresTheSpellingOfTheSceneFile) {
  TempDir tmp;
  spit(tmp.file("a.json"), R"({"name":"t","seed":7,"drum":{"radius":0.02,"length":0.03,"rpm":30},)"
                           R"("particles":{"fill":0.3},"time":{"dt":1e-6}})");
  spit(tmp.file("b.json"), R"({
    "time" : { "dt" : 0.000001 },
    "particles": {"fill": 3.0e-1},
    "drum": {"rpm": 30.0, "length": 3e-2, "radius": 0.020},
    "seed": 7,
    "name": "t"
  })");
  const engine::Scene a = engine::read_scene_file(tmp.file("a.json"));
  const engine::Scene b = engine::read_scene_file(tmp.file("b.json"));
  EXPECT_EQ(study::cache_key(a), study::cache_key(b));

  const PointCache cache(tmp.file("cache"));
  EXPECT_EQ(cache.path_for(a), cache.path_for(b));
  cache.store(a, result());
  EXPECT_EQ(cache.lookup(a).kind, Kind::Hit);
  EXPECT_EQ(cache.lookup(b).kind, Kind::Hit);
}

TEST(PointCache, SeedAndDtChangeTheKey) {
  const std::string base = study::cache_key(scene(1, 1e-6));
  EXPECT_EQ(base.size(), 16u);
  EXPECT_NE(base, study::cache_key(scene(2, 1e-6)));
  EXPECT_NE(base, study::cache_key(scene(1, 5e-7)));
}

// Each way a file can be bad: lookup says Corrupt, moves it aside unchanged, and the
// point can be stored and found again.
class CorruptFile : public ::testing::TestWithParam<std::string> {};

TEST_P(CorruptFile, IsQuarantinedNotTrusted) {
  TempDir tmp;
  const PointCache cache(tmp.path.string());
  const engine::Scene s = scene();
  const std::string path = cache.path_for(s);
  const std::string kind = GetParam();
  if (kind == "truncated") {
    cache.store(s, result());
    const std::string bytes = slurp(path);
    spit(path, bytes.substr(0, bytes.size() / 2));
  } else if (kind == "random") {
    std::mt19937 rng(42);
    std::string bytes(4096, '\0');
    for (char& c : bytes) c = static_cast<char>(rng());
    spit(path, bytes);
  } else if (kind == "foreign_hdf5") {
    // Another program's HDF5 file behind a seal (unsealed, it stops the lookup instead:
    // PointCache.AnUnsealedRecordStopsTheLookupEvenWhenQuarantining).
    study::h5::File f = study::h5::File::create(path);
    f.write_string_attribute("creator", "someone else");
    f.write_doubles("data", {1.0, 2.0});
    f.close();
    const std::string raw = slurp(path);
    std::vector<unsigned char> image(raw.begin(), raw.end());
    study::h5::seal_image(image);
    spit(path, std::string(image.begin(), image.end()));
  } else if (kind == "other_physics") {
    RunResult r = result();
    r.scene_json = study::canonical_scene_json(s);
    r.provenance.physics_version = engine::kPhysicsVersion + 1;
    study::write_result(path, r);
  } else if (kind == "other_scene") {
    // A valid result of scene A at scene B's path: what a hash collision looks like.
    const engine::Scene a = scene(99);
    cache.store(a, result(0.5));
    fs::copy_file(cache.path_for(a), path);
  }
  const std::string original = slurp(path);
  ASSERT_FALSE(original.empty());

  const CacheLookup l = cache.lookup(s);
  EXPECT_EQ(l.kind, Kind::Corrupt);
  EXPECT_FALSE(l.result);
  EXPECT_NE(l.message.find(path), std::string::npos) << l.message;
  EXPECT_FALSE(fs::exists(path));

  const std::vector<fs::path> q = quarantined(cache);
  ASSERT_EQ(q.size(), 1u);
  const std::string name = q[0].filename().string();
  EXPECT_EQ(name.rfind(study::cache_key(s) + ".", 0), 0u) << name;
  EXPECT_NE(name.find("." + std::to_string(::getpid()) + ".h5"), std::string::npos) << name;
  EXPECT_NE(l.message.find(q[0].string()), std::string::npos) << l.message;
  EXPECT_EQ(slurp(q[0].string()), original);

  EXPECT_EQ(cache.lookup(s).kind, Kind::Miss);
  cache.store(s, result());
  EXPECT_EQ(cache.lookup(s).kind, Kind::Hit);
  EXPECT_EQ(quarantined(cache).size(), 1u);
}

INSTANTIATE_TEST_SUITE_P(Kinds, CorruptFile,
                         ::testing::Values("truncated", "random", "foreign_hdf5", "other_physics",
                                           "other_scene"));

// An HDF5 file without a seal (a record from before records were sealed, or another
// program's) is never quarantined: the lookup stops naming it and the seal script, and the
// file stays byte for byte where it is.
TEST(PointCache, AnUnsealedRecordStopsTheLookupEvenWhenQuarantining) {
  TempDir tmp;
  const PointCache cache(tmp.path.string());
  const engine::Scene s = scene();
  cache.store(s, result());
  const std::string sealed = slurp(cache.path_for(s));
  const std::string unsealed = sealed.substr(study::h5::kSealBytes);
  spit(cache.path_for(s), unsealed);
  for (const bool stop_on_corrupt : {true, false}) {
    try {
      cache.lookup(s, false, stop_on_corrupt);
      ADD_FAILURE() << "an unsealed record was taken";
    } catch (const engine::InputError& e) {
      EXPECT_EQ(e.file(), cache.path_for(s));
      EXPECT_NE(std::string(e.what()).find("seal_legacy_records.py"), std::string::npos) << e.what();
    }
    EXPECT_EQ(slurp(cache.path_for(s)), unsealed);
    EXPECT_FALSE(fs::exists(tmp.path / "quarantine"));
  }
  spit(cache.path_for(s), sealed);  // sealed again (as the script does), it is a hit
  EXPECT_EQ(cache.lookup(s).kind, Kind::Hit);
}

// A corrupt file that cannot be moved aside (here a plain file is where the quarantine
// folder must go) stops the lookup with an error naming it, and stays byte for byte: the
// evaluation that would follow a Corrupt lookup would store over it.
TEST(PointCache, CorruptFileThatCannotBeMovedAsideStopsTheLookup) {
  TempDir tmp;
  const PointCache cache(tmp.path.string());
  const engine::Scene s = scene();
  spit((tmp.path / "quarantine").string(), "not a folder");
  spit(cache.path_for(s), "garbage");
  try {
    cache.lookup(s);
    FAIL() << "a corrupt file that could not be quarantined was not reported";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.file(), cache.path_for(s));
    EXPECT_NE(std::string(e.what()).find("left in place"), std::string::npos) << e.what();
  }
  EXPECT_EQ(slurp(cache.path_for(s)), "garbage");
}

// A valid record that this process may not open (another user's file in a shared cache)
// is not corrupt: every lookup, the quarantining one too, stops with an error that says
// why the file could not be read, and the file stays where it is, untouched. The lookup
// runs in a child process without the permission: as root (which reads any file) the
// child becomes the unprivileged user 65534 first; otherwise the record is made mode 000.
TEST(PointCache, AValidRecordThisUserCannotReadIsNotCorrupt) {
  TempDir tmp;
  fs::permissions(tmp.path, fs::perms::all);  // the unprivileged child must reach it
  const PointCache cache(tmp.path.string());
  const engine::Scene s = scene();
  cache.store(s, result());
  const std::string path = cache.path_for(s);
  const std::string original = slurp(path);
  const bool root = ::geteuid() == 0;
  fs::permissions(path, root ? fs::perms::owner_read | fs::perms::owner_write : fs::perms::none);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    if (root && (::setgid(65534) != 0 || ::setuid(65534) != 0)) ::_exit(77);
    if (::access(path.c_str(), R_OK) == 0) ::_exit(77);  // the permission did not hold
    int code = 0;
    for (const bool read_only : {false, true}) {
      try {
        cache.lookup(s, read_only, /*stop_on_corrupt=*/false);
        code |= 1;  // no error at all
      } catch (const engine::InputError& e) {
        const std::string what = e.what();
        if (e.file() != path || what.find("Permission denied") == std::string::npos ||
            what.find("not judged corrupt") == std::string::npos)
          code |= 2;
      } catch (...) {
        code |= 4;
      }
    }
    ::_exit(code);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  if (WEXITSTATUS(status) == 77) GTEST_SKIP() << "could not take the read permission away";
  EXPECT_EQ(WEXITSTATUS(status), 0) << "1: no error, 2: the wrong error or message, 4: another exception";
  fs::permissions(path, fs::perms::owner_read | fs::perms::owner_write);
  EXPECT_FALSE(fs::exists(tmp.path / "quarantine"));
  EXPECT_EQ(slurp(path), original);
  EXPECT_EQ(cache.lookup(s).kind, Kind::Hit);
}

// A reader that stores nothing (report) is told the file is corrupt but leaves it where
// it is, byte for byte, and makes no quarantine: a read-only or shared cache can be
// reported. The next lookup that may move it (an evaluation) does.
TEST(PointCache, ReadOnlyLookupLeavesACorruptFileInPlace) {
  TempDir tmp;
  const PointCache cache(tmp.path.string());
  const engine::Scene s = scene();
  spit(cache.path_for(s), "garbage");
  const CacheLookup l = cache.lookup(s, /*read_only=*/true);
  EXPECT_EQ(l.kind, Kind::Corrupt);
  EXPECT_FALSE(l.result);
  EXPECT_NE(l.message.find(cache.path_for(s)), std::string::npos) << l.message;
  EXPECT_NE(l.message.find("left in place"), std::string::npos) << l.message;
  EXPECT_EQ(slurp(cache.path_for(s)), "garbage");
  EXPECT_FALSE(fs::exists(tmp.path / "quarantine"));
  EXPECT_EQ(cache.lookup(s).kind, Kind::Corrupt);
  EXPECT_FALSE(fs::exists(cache.path_for(s)));
  EXPECT_EQ(quarantined(cache).size(), 1u);
}

TEST(PointCache, RepeatedQuarantineKeepsEveryFile) {
  TempDir tmp;
  const PointCache cache(tmp.path.string());
  const engine::Scene s = scene();
  for (int i = 0; i < 5; ++i) {
    spit(cache.path_for(s), "garbage " + std::to_string(i));
    EXPECT_EQ(cache.lookup(s).kind, Kind::Corrupt);
  }
  EXPECT_EQ(quarantined(cache).size(), 5u);
}

TEST(PointCache, AllListsValidResultsAndReportsCorruptOnes) {
  TempDir tmp;
  const PointCache cache(tmp.path.string());
  for (std::uint64_t seed = 1; seed <= 3; ++seed) cache.store(scene(seed), result());
  spit(cache.path_for(scene(4)), "not hdf5");                          // corrupt
  fs::copy_file(cache.path_for(scene(1)), cache.path_for(scene(5)));   // misplaced
  spit(cache.path_for(scene(6)) + ".tmp.123.abcdef", "half-written");  // a temporary
  spit(cache.path_for(scene(7)), "x");
  ASSERT_EQ(cache.lookup(scene(7)).kind, Kind::Corrupt);  // now in the quarantine

  std::map<std::string, std::string> reported;
  const std::vector<RunResult> all =
      cache.all([&](const std::string& path, const std::string& why) { reported[path] = why; });
  ASSERT_EQ(all.size(), 3u);
  std::vector<std::string> scenes;
  for (const RunResult& r : all) scenes.push_back(r.scene_json);
  for (std::uint64_t seed = 1; seed <= 3; ++seed)
    EXPECT_NE(std::find(scenes.begin(), scenes.end(), study::canonical_scene_json(scene(seed))),
              scenes.end());
  EXPECT_EQ(reported.size(), 2u);
  EXPECT_EQ(reported.count(cache.path_for(scene(4))), 1u);
  EXPECT_EQ(reported.count(cache.path_for(scene(5))), 1u);
  // Reporting leaves the files where they are.
  EXPECT_TRUE(fs::exists(cache.path_for(scene(4))));
  EXPECT_TRUE(fs::exists(cache.path_for(scene(5))));
  EXPECT_EQ(cache.all().size(), 3u);  // no callback is fine too
}

// Two writer processes and a reader with no lock between them: the reader's lookups,
// made while both writers are still writing (they stop only when the reader says so),
// only ever see no file or a complete one.
TEST(PointCache, ConcurrentWritersNeedNoLock) {
  TempDir tmp;
  const PointCache cache(tmp.file("cache"));
  constexpr int kPerChild = 20;
  // Built before forking: scene resolution does not touch HDF5.
  const engine::Scene shared = scene(1);
  std::vector<engine::Scene> own[2];
  for (int c = 0; c < 2; ++c)
    for (int i = 0; i < kPerChild; ++i) own[c].push_back(scene(1000 + 100 * c + i));

  // go: the parent releases the writers once it has looked up the empty cache; stop: the
  // writers keep rewriting the shared point until the parent has raced them long enough.
  // Each side keeps only its own ends, so a parent that leaves early (a failed assertion)
  // closes the write ends and the children see end-of-file and exit; the guard reaps them.
  struct Writers {
    int go[2] = {-1, -1}, stop[2] = {-1, -1};
    pid_t pids[2] = {-1, -1};
    void close_fd(int& fd) {
      if (fd >= 0) ::close(fd);
      fd = -1;
    }
    ~Writers() {
      close_fd(go[1]);
      close_fd(stop[1]);
      for (pid_t& pid : pids) {
        int status = 0;
        if (pid > 0) ::waitpid(pid, &status, 0);
        pid = -1;
      }
      for (int* fd : {&go[0], &stop[0]}) close_fd(*fd);
    }
  } w;
  ASSERT_EQ(::pipe(w.go), 0);
  ASSERT_EQ(::pipe(w.stop), 0);
  std::cout.flush();
  for (int c = 0; c < 2; ++c) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      // The child must not return into GoogleTest nor run its exit handlers.
      ::close(w.go[1]);
      ::close(w.stop[1]);
      int rc = 0;
      try {
        char byte = 0;
        if (::read(w.go[0], &byte, 1) != 1) ::_exit(1);  // end-of-file: the parent gave up
        ::fcntl(w.stop[0], F_SETFL, O_NONBLOCK);
        for (int i = 0; i < kPerChild; ++i) {
          cache.store(own[c][static_cast<std::size_t>(i)], result());
          cache.store(shared, result(0.25 + c));
        }
        // Until the stop byte, or end-of-file (read returns 0), or a bound of stores.
        for (long k = 0; ::read(w.stop[0], &byte, 1) < 0 && k < 100000; ++k) cache.store(shared, result(0.25 + c));
      } catch (...) {
        rc = 1;
      }
      ::_exit(rc);
    }
    w.pids[c] = pid;
  }
  w.close_fd(w.go[0]);
  w.close_fd(w.stop[0]);
  // Before the release every lookup misses.
  for (const auto& list : own)
    for (const engine::Scene& s : list) ASSERT_EQ(cache.lookup(s).kind, Kind::Miss);
  ASSERT_EQ(::write(w.go[1], "gg", 2), 2);

  // Lookups racing the writers must only ever see no file or a complete one. The writers
  // cannot stop before the reader has made 20 rounds after seeing all their own points,
  // so at least 20 lookups of the shared point race its rewriting by both of them.
  int corrupt = 0, rounds_after_all_written = 0;
  bool exited_early = false;
  std::string first_corrupt;
  while (rounds_after_all_written < 20 && !exited_early) {
    bool all_hit = true;
    for (const auto& list : own)
      for (const engine::Scene& s : list) {
        const CacheLookup l = cache.lookup(s);
        if (l.kind == Kind::Corrupt && corrupt++ == 0) first_corrupt = l.message;
        all_hit = all_hit && l.kind == Kind::Hit;
      }
    const CacheLookup l = cache.lookup(shared);
    if (l.kind == Kind::Corrupt && corrupt++ == 0) first_corrupt = l.message;
    if (all_hit) ++rounds_after_all_written;
    for (const pid_t pid : w.pids) {  // looks without reaping: the child stays waitable below
      siginfo_t info{};
      exited_early = exited_early ||
                     (::waitid(P_PID, static_cast<id_t>(pid), &info, WEXITED | WNOHANG | WNOWAIT) == 0 &&
                      info.si_pid != 0);
    }
  }
  EXPECT_FALSE(exited_early) << "a writer stopped before it was told to";
  ASSERT_EQ(::write(w.stop[1], "ss", 2), 2);
  for (pid_t& pid : w.pids) {
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    pid = -1;
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  }
  EXPECT_EQ(corrupt, 0) << first_corrupt;

  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(cache.dir())) {
    ++files;
    const std::string name = e.path().filename().string();
    EXPECT_EQ(name.find(".tmp."), std::string::npos) << "temporary left: " << name;
    EXPECT_NO_THROW(study::read_result(e.path().string())) << name;
  }
  EXPECT_EQ(files, 2u * kPerChild + 1);
  for (const auto& list : own)
    for (const engine::Scene& s : list) EXPECT_EQ(cache.lookup(s).kind, Kind::Hit);
  const CacheLookup l = cache.lookup(shared);
  ASSERT_EQ(l.kind, Kind::Hit);
  // Whichever writer renamed last, the file is one of the two complete results.
  const double v = l.result->curve.index.back();
  const double expect0 = 0.25 * (1.0 - std::exp(-0.7 * 4)),
               expect1 = 1.25 * (1.0 - std::exp(-0.7 * 4));
  EXPECT_TRUE(v == expect0 || v == expect1) << v;
  EXPECT_TRUE(quarantined(cache).empty());
  EXPECT_EQ(cache.all().size(), 2u * kPerChild + 1);
}

}  // namespace

// The temporaries a killed writer leaves (NAME.h5.tmp.<pid>.<hex>) in the cache and its
// checkpoints/ are removed once older than the age given, and nothing else: not a fresh
// temporary (a writer may be about to rename it), not a record, not other files.
TEST(PointCache, StaleTemporariesOfKilledWritersAreRemovedAndNothingElse) {
  TempDir tmp;
  const fs::path dir = tmp.path / "cache";
  fs::create_directories(dir / "checkpoints");
  auto touch = [](const fs::path& p, double age_s) {
    std::ofstream(p) << "x";
    fs::last_write_time(p, fs::file_time_type::clock::now() -
                               std::chrono::duration_cast<fs::file_time_type::duration>(std::chrono::duration<double>(age_s)));
  };
  touch(dir / "0123456789abcdef.h5.tmp.4242.deadbeef", 7200);               // orphan
  touch(dir / "checkpoints" / "0123456789abcdef.h5.tmp.17.cafe", 7200);     // orphan
  touch(dir / "fedcba9876543210.h5.tmp.4243.beef", 60);                     // in flight
  touch(dir / "0123456789abcdef.h5", 7200);                                 // a record
  touch(dir / "notes.tmp.txt", 7200);                                       // someone's file
  const study::PointCache cache(dir.string());
  std::vector<std::string> removed = cache.remove_stale_temporaries(3600.0);
  std::sort(removed.begin(), removed.end());
  ASSERT_EQ(removed.size(), 2u);
  EXPECT_EQ(removed[0], (dir / "0123456789abcdef.h5.tmp.4242.deadbeef").string());
  EXPECT_EQ(removed[1], (dir / "checkpoints" / "0123456789abcdef.h5.tmp.17.cafe").string());
  EXPECT_TRUE(fs::exists(dir / "fedcba9876543210.h5.tmp.4243.beef"));
  EXPECT_TRUE(fs::exists(dir / "0123456789abcdef.h5"));
  EXPECT_TRUE(fs::exists(dir / "notes.tmp.txt"));
  EXPECT_TRUE(study::PointCache((tmp.path / "none").string()).remove_stale_temporaries().empty());
}
