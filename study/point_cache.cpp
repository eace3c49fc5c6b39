#include "study/point_cache.hpp"

#include <fcntl.h>  // AT_FDCWD
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdio>  // renameat2, RENAME_NOREPLACE
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <system_error>
#include <utility>

#include "engine/errors.hpp"
#include "engine/scene_file.hpp"
#include "engine/version.hpp"
#include "study/hdf5_file.hpp"
#include "study/result_record.hpp"

namespace study {
namespace {

namespace fs = std::filesystem;

// Whether a point's key carries the stability check's count (point_cache.hpp): its dt is
// more than kStabilityCountDtFactor x min(dt_R, dt_H) of its scene.
bool keyed_by_stability_count(const engine::Scene& s) {
  return s.time.dt > kStabilityCountDtFactor * engine::time_step_criteria(s).limit();
}

std::string key_from(const std::string& canonical, bool stability_count) {
  std::string hashed = "tumbler-physics-" + std::to_string(engine::kPhysicsVersion) + "\n" + canonical;
  if (stability_count) hashed += kStabilityCountSuffix;
  return hex16(fnv1a_64(hashed));
}

// The key of `scene`, whose canonical JSON the caller has made already.
std::string key_of_scene(const engine::Scene& scene, const std::string& canonical) {
  return key_from(canonical, keyed_by_stability_count(scene));
}

// The key of a stored record, from its canonical scene JSON alone (all()): the JSON is a
// resolved scene's, so it reads back; one that does not (a foreign file's) cannot match
// its name anyway.
std::string key_of_canonical(const std::string& canonical) {
  bool stability_count = false;
  try {
    stability_count =
        keyed_by_stability_count(engine::scene_from_json(nlohmann::json::parse(canonical), "cache key"));
  } catch (const std::exception&) {
  }
  return key_from(canonical, stability_count);
}

bool is_key_file_name(const std::string& name) {
  if (name.size() != 16 + 3 || name.compare(16, 3, ".h5") != 0) return false;
  return std::all_of(name.begin(), name.begin() + 16,
                     [](char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); });
}

// Why a readable result may not be used for the scene whose canonical JSON is given;
// empty if it may.
std::string mismatch(const RunResult& r, const std::string& canonical) {
  if (r.provenance.physics_version != engine::kPhysicsVersion)
    return "physics_version " + std::to_string(r.provenance.physics_version) + ", expected " +
           std::to_string(engine::kPhysicsVersion);
  if (r.scene_json != canonical)
    return "it holds a different scene under this key (hash collision or misplaced file)";
  return {};
}

// Identity of the file a name points at, to notice a writer renaming a new file over it.
struct FileId {
  dev_t dev = 0;
  ino_t ino = 0;
  off_t size = 0;
  long long mtime_ns = 0;
  bool operator==(const FileId& o) const {
    return dev == o.dev && ino == o.ino && size == o.size && mtime_ns == o.mtime_ns;
  }
};

std::optional<FileId> identify(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return std::nullopt;
  return FileId{st.st_dev, st.st_ino, st.st_size,
                static_cast<long long>(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec};
}

// 20250101T120000.123456Z: sortable, and fine enough that one process rarely repeats it.
std::string utc_stamp() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t secs = std::chrono::system_clock::to_time_t(now);
  const auto micros =
      std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count() %
      1000000;
  std::tm tm{};
  ::gmtime_r(&secs, &tm);
  char buf[80];  // ample for any int fields, so the format can never truncate
  std::snprintf(buf, sizeof buf, "%04d%02d%02dT%02d%02d%02d.%06lldZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<long long>(micros));
  return buf;
}

// Best effort: if the rename is lost in a crash the bad file is simply back under its key
// and gets quarantined again, so a failed fsync must not turn a done move into an error.
void sync_dirs(const std::string& moved_to, const std::string& moved_from) {
  try {
    fsync_parent_dir(moved_to);
    fsync_parent_dir(moved_from);
  } catch (const std::system_error&) {
  }
}

// Renames `path` into dir/<subdir> (quarantine, failed) without ever replacing an earlier
// file there (RENAME_NOREPLACE; on EEXIST the clock has moved on by the next try). rename, not
// copy + unlink: it moves exactly the inode at `path`, so a valid file a writer renames
// into place meanwhile is either moved aside whole or left alone, never destroyed.
std::string move_aside(const std::string& dir, const std::string& subdir, const std::string& key,
                       const std::string& path) {
  const fs::path qdir = fs::path(dir) / subdir;
  fs::create_directories(qdir);
  for (int attempt = 0; attempt < 1000; ++attempt) {
    const std::string dest =
        (qdir / (key + "." + utc_stamp() + "." + std::to_string(::getpid()) + ".h5")).string();
    if (::renameat2(AT_FDCWD, path.c_str(), AT_FDCWD, dest.c_str(), RENAME_NOREPLACE) == 0) {
      sync_dirs(dest, path);
      return dest;
    }
    const int err = errno;
    if (err == EEXIST) continue;
    if (err == EINVAL || err == ENOSYS) {
      // A file system without RENAME_NOREPLACE: the pid in the name keeps other processes
      // out, and a clash within this one needs the same microsecond, so checking suffices.
      std::error_code ec;
      if (fs::exists(dest, ec)) continue;
      rename_file(path, dest);
      sync_dirs(dest, path);
      return dest;
    }
    throw std::system_error(err, std::generic_category(),
                            "cannot move '" + path + "' to '" + dest + "'");
  }
  throw std::runtime_error("cannot find a free name in '" + qdir.string() + "' for '" + path + "'");
}

// True if `stored` is some JSON dump of the scene whose canonical JSON is `canonical`
// (run_scene's scene_to_json(scene).dump() carries "derived").
bool describes_scene(const std::string& stored, const std::string& canonical) {
  nlohmann::json j = nlohmann::json::parse(stored, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) return false;
  j.erase("derived");
  j.erase("name");
  j.erase("fidelity");
  return j.dump() == canonical;
}

}  // namespace

std::string quarantine_file(const std::string& dir, const std::string& key, const std::string& path) {
  return move_aside(dir, "quarantine", key, path);
}

// The scene's name and fidelity level are labels, not physics: leaving them out lets the
// same design point, reached from two studies whose base scenes are named differently (or
// that reach the same dt/Y/precision by a level or by hand), share one entry.
std::string canonical_scene_json(const engine::Scene& scene) {
  nlohmann::json j = engine::scene_to_json(scene);
  j.erase("derived");
  j.erase("name");
  j.erase("fidelity");
  return j.dump();
}

std::string cache_key(const engine::Scene& scene) {
  return key_of_scene(scene, canonical_scene_json(scene));
}

// The directory is made by the first store, not here: a command that only reads the
// cache (report, confirm's look at the screening) leaves no empty directory behind.
PointCache::PointCache(std::string dir) : dir_(std::move(dir)) {}

std::string PointCache::path_for(const engine::Scene& scene) const {
  return (fs::path(dir_) / (cache_key(scene) + ".h5")).string();
}

namespace {
// `why` (a CorruptResult's text or a mismatch, which name the file) for a message that
// names the file itself: "result file 'P': file 'P' is damaged: ..." -> "the file is
// damaged: ...".
std::string reason_without_path(std::string why, const std::string& path) {
  for (const std::string& prefix : {"result file '" + path + "': ", "cache file '" + path + "': "}) {
    if (why.rfind(prefix, 0) == 0) why.erase(0, prefix.size());
  }
  const std::string named = "file '" + path + "'";
  for (std::size_t at = why.find(named); at != std::string::npos; at = why.find(named, at)) {
    why.replace(at, named.size(), "the file");
  }
  return why;
}
}  // namespace

CacheLookup PointCache::lookup(const engine::Scene& scene, bool read_only, bool stop_on_corrupt) const {
  const std::string canonical = canonical_scene_json(scene);
  const std::string key = key_of_scene(scene, canonical);
  const std::string path = (fs::path(dir_) / (key + ".h5")).string();

  // A bad file may be replaced by a writer (or quarantined by another reader) while we
  // read it. Only the file we actually judged is moved aside: if the name now points
  // elsewhere, judge again. The retry bound only guards against a pathological writer.
  for (int attempt = 0;; ++attempt) {
    const std::optional<FileId> before = identify(path);
    if (!before) {
      std::error_code ec;
      if (!fs::exists(fs::symlink_status(path, ec))) return {CacheLookup::Kind::Miss, {}, {}};
    }
    std::string why;
    try {
      RunResult r = read_result(path);
      why = mismatch(r, canonical);
      if (why.empty()) return {CacheLookup::Kind::Hit, std::move(r), {}};
      why = "cache file '" + path + "': " + why;
    } catch (const CorruptResult& e) {
      why = e.what();
    }
    const std::optional<FileId> after = identify(path);
    if (attempt < 3 && (!before || !after || !(*before == *after))) continue;

    CacheLookup out{CacheLookup::Kind::Corrupt, {}, {}};
    // A record without a seal is most likely a good one from before the seal (2026-12-18):
    // quarantined under --quarantine-corrupt, a whole old cache would be moved aside and
    // evaluated again (a review, session 36). It always stops the command instead.
    if (h5::is_unsealed_hdf5(path)) {
      throw engine::InputError(path, "",
                               "expected a sealed cache record, found an HDF5 file without a seal (a record "
                               "written before records were sealed, or another program's file). It was left "
                               "in place and nothing was evaluated, --quarantine-corrupt or not: if it is "
                               "an old record known to be good, seal the cache with "
                               "scripts/seal_legacy_records.py; otherwise move it out of the cache");
    }
    if (stop_on_corrupt) {
      // The error names the file already: its reason without the path again.
      const std::string reason = reason_without_path(why, path);
      if (read_only) {
        throw engine::InputError(path, "",
                                 "expected a valid cache record: " + reason +
                                     ". It was left in place and nothing was written: move it out "
                                     "of the cache (or delete it) and run again; `report "
                                     "--quarantine-corrupt` lists its point as missing, and the "
                                     "study's own command (optimise, sweep or sample) with "
                                     "--quarantine-corrupt moves such files to '" +
                                     (fs::path(dir_) / "quarantine").string() +
                                     "' and evaluates their points again, as confirm needs before "
                                     "it can choose the best designs");
      }
      throw engine::InputError(path, "",
                               "expected a valid cache record: " + reason +
                                   ". It was left in place and its point was not evaluated (nor any "
                                   "point not started yet): move it out of the cache (or delete "
                                   "it) and run again, or run with "
                                   "--quarantine-corrupt, which moves such files to '" +
                                   (fs::path(dir_) / "quarantine").string() +
                                   "' and evaluates their points again");
    }
    if (read_only) {
      out.message = why + "; left in place (this look at the cache only reads it; the next study "
                          "that evaluates the point moves it to the quarantine)";
      return out;
    }
    try {
      const std::string dest = move_aside(dir_, "quarantine", key, path);
      out.message = why + "; moved to '" + dest + "'";
    } catch (const std::exception& e) {
      // Evaluating now would store over the file: stop instead, leaving it as it is.
      throw engine::InputError(path, "",
                               why + "; it could not be moved to the quarantine (" + e.what() +
                                   "), so it was left in place and nothing was evaluated: "
                                   "move it out of the cache by hand");
    }
    return out;
  }
}

std::optional<std::string> PointCache::set_aside_failed(const engine::Scene& scene) const {
  const std::string key = cache_key(scene);
  const std::string path = (fs::path(dir_) / (key + ".h5")).string();
  // Only a record that still reads as this scene's failure is moved: a writer may have
  // renamed a fresh result over it since the caller looked.
  try {
    const RunResult r = read_result(path);
    if (r.status != RunStatus::Failed || !mismatch(r, canonical_scene_json(scene)).empty())
      return std::nullopt;
  } catch (const CorruptResult&) {
    return std::nullopt;  // gone or replaced meanwhile: the next lookup judges it
  }
  try {
    return move_aside(dir_, "failed", key, path);
  } catch (const std::system_error& e) {
    if (e.code() == std::errc::no_such_file_or_directory) return std::nullopt;  // another shard
    throw;
  }
}

bool PointCache::store(const engine::Scene& scene, RunResult r) const {
  const std::string canonical = canonical_scene_json(scene);
  if (!r.scene_json.empty() && r.scene_json != canonical &&
      !describes_scene(r.scene_json, canonical))
    throw std::invalid_argument(
        "PointCache::store: the result's scene_json describes another scene");
  r.scene_json = canonical;
  // A result of other physics stored under this key would be rejected by every lookup.
  if (r.provenance.physics_version == 0) r.provenance.physics_version = engine::kPhysicsVersion;
  if (r.provenance.physics_version != engine::kPhysicsVersion)
    throw std::invalid_argument("PointCache::store: the result has physics_version " +
                                std::to_string(r.provenance.physics_version) + ", expected " +
                                std::to_string(engine::kPhysicsVersion));
  fs::create_directories(dir_);
  return write_result((fs::path(dir_) / (key_of_scene(scene, canonical) + ".h5")).string(), r,
                      r.status != RunStatus::Failed);
}

std::vector<std::string> PointCache::remove_stale_temporaries(double max_age_seconds) const {
  std::vector<std::string> removed;
  const auto now = fs::file_time_type::clock::now();
  for (const fs::path& d : {fs::path(dir_), fs::path(dir_) / "checkpoints"}) {
    std::error_code ec;
    fs::directory_iterator it(d, ec);
    if (ec) continue;  // not made yet
    for (const fs::directory_entry& e : it) {
      const std::string name = e.path().filename().string();
      if (name.find(".h5.tmp.") == std::string::npos) continue;
      std::error_code fe;
      if (!e.is_regular_file(fe)) continue;
      const auto written = fs::last_write_time(e.path(), fe);
      if (fe) continue;
      const double age = std::chrono::duration<double>(now - written).count();
      if (age > max_age_seconds && fs::remove(e.path(), fe)) removed.push_back(e.path().string());
    }
  }
  return removed;
}

std::vector<RunResult> PointCache::all(
    std::function<void(const std::string& path, const std::string& why)> on_corrupt) const {
  auto report = [&](const std::string& path, const std::string& why) {
    if (on_corrupt) on_corrupt(path, why);
  };
  // Temporaries end in ".tmp.<pid>.<hex>" and the quarantine is a directory, so only
  // regular *.h5 files are entries.
  std::vector<fs::path> files;
  std::error_code missing;
  if (!fs::exists(dir_, missing)) return {};  // nothing stored yet
  for (const auto& e : fs::directory_iterator(dir_)) {
    std::error_code ec;
    if (e.path().extension() == ".h5" && !e.is_directory(ec)) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());

  std::vector<RunResult> out;
  for (const fs::path& p : files) {
    const std::string path = p.string();
    const std::string name = p.filename().string();
    if (!is_key_file_name(name)) {
      report(path, "not a cache entry name (expected 16 hex digits + .h5)");
      continue;
    }
    try {
      RunResult r = read_result(path);
      if (r.provenance.physics_version != engine::kPhysicsVersion) {
        report(path, "physics_version " + std::to_string(r.provenance.physics_version) +
                         ", expected " + std::to_string(engine::kPhysicsVersion));
        continue;
      }
      // The stored scene_json is canonical, so its key follows without parsing it.
      if (key_of_canonical(r.scene_json) + ".h5" != name) {
        report(path, "its scene does not hash to its file name (misplaced file)");
        continue;
      }
      out.push_back(std::move(r));
    } catch (const CorruptResult& e) {
      report(path, e.what());
    }
  }
  return out;
}

}  // namespace study
