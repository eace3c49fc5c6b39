#pragma once
// study::PointCache: one result file per evaluated design point (SPEC §7 "Cache", DESIGN
// "Study layer"), DIR/<key>.h5, so a second request for the same point costs nothing and an
// interrupted study resumes from whatever was stored.
//
// Key: the 64-bit FNV-1a hash (fnv1a_64 below) of
//     "tumbler-physics-" + std::to_string(engine::kPhysicsVersion) + "\n" + canonical_scene_json
// (+ kStabilityCountSuffix for a point whose dt is more than kStabilityCountDtFactor x its
// scene's min(dt_R, dt_H), below) written as 16 lowercase hex digits. The canonical JSON is that of the *resolved* scene, so
// two scene files that differ only in key order, whitespace, number spelling (30 vs 30.0)
// or defaults given explicitly share one key. The physics version is in the hashed text so
// that bumping it invalidates every old point without touching the files.
//
// A 64-bit hash can collide, and a file can be copied or renamed by hand, so the key only
// says where to look: a file is a hit only if its stored scene_json equals the requested
// scene's canonical JSON and its physics_version is the current one. Anything else at that
// path is Corrupt.
//
// Corrupt files are never trusted and never deleted. The study commands stop on one (bad
// input, exit 2, the file untouched: lookup's stop_on_corrupt); with --quarantine-corrupt,
// lookup() renames it to
//     DIR/quarantine/<key>.<UTC timestamp, microseconds>.<pid>.h5
// (e.g. quarantine/0123456789abcdef.20250101T120000.123456Z.4711.h5), so nothing that was
// ever cached is lost and a person can inspect it, and the caller evaluates the point again.
//
// Concurrency without locks: several processes (shards of a study) may evaluate and store
// the same point at once. write_result writes a complete file under a unique temporary name
// in DIR, fsyncs it and rename()s it over DIR/<key>.h5. rename is atomic, so a reader always
// opens either no file, the previous complete file or a new complete file; when two writers
// race, the last rename wins and both files were valid results for that scene, so either
// outcome is correct. A Failed record is never renamed over a file (store): a shard's
// failure cannot replace another shard's result. Readers keep the file they opened even if it is renamed over. HDF5
// itself is serialised within one process by result_record's lock.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "engine/scene.hpp"
#include "study/fnv1a.hpp"
#include "study/run_result.hpp"

namespace study {

// The key's hash is fnv1a_64 (study/fnv1a.hpp).

// The run-time stability check's count changed on 2026-12-16 (each pair contact counted
// twice, engine/physics/stability.hpp). That changes no trajectory, only which runs the
// check stops, and only near the stability boundary, so it did not bump the physics
// version (which would have dropped every cached point, the GPU campaigns' among them).
// Instead the points where the old count could have let a run through that the new one
// stops get keys of their own: on the stability-map scene the old count was at most 0.2
// at 3 dt_H and grows as dt^2, so at dt <= 2 dt_limit it was below 0.09 and the new one
// (at most twice that) below 0.2, far from the limit of 1; above 2 dt_limit a record made
// with the old count is never served. Bump kPhysicsVersion for the next change that alters
// results, and these two can go.
inline constexpr double kStabilityCountDtFactor = 2.0;
inline constexpr const char* kStabilityCountSuffix = "\nstability-count-pairs-twice";

// engine::scene_to_json(scene) without its informational "derived" block (recomputed from
// the rest, so it adds nothing but would tie keys to the formulas) and without its "name"
// (a label, not physics), dumped compactly with sorted keys. This is the scene_json every
// cached RunResult carries.
std::string canonical_scene_json(const engine::Scene& scene);

// 16 lowercase hex digits; see the file comment.
std::string cache_key(const engine::Scene& scene);

// Moves the file at `path` to dir/quarantine/<key>.<UTC timestamp>.<pid>.h5 (never over an
// earlier one) and returns the new path: how a file that cannot be trusted is set aside,
// never deleted (the cache's corrupt entries, study/checkpoint's checkpoints).
std::string quarantine_file(const std::string& dir, const std::string& key, const std::string& path);

struct CacheLookup {
  enum class Kind { Hit, Miss, Corrupt } kind = Kind::Miss;
  std::optional<RunResult> result;  // set on Hit only
  std::string message;              // on Corrupt: what was wrong and where the file went
};

class PointCache {
 public:
  // The directory (and its parents) is made by the first store(); until then lookups miss
  // and all() is empty.
  explicit PointCache(std::string dir);

  // dir/<cache_key(scene)>.h5
  std::string path_for(const engine::Scene& scene) const;

  // Hit: the stored result. Miss: no file. Corrupt (truncated, foreign, unreadable, another
  // physics version, or another scene under this key): the file has been moved to the
  // quarantine and message says why and where; the caller re-evaluates the point. If it
  // cannot be moved there, throws engine::InputError naming the file (exit 2) and leaves
  // it untouched, since the re-evaluation would store over it.
  // A reader that stores nothing (`report`, confirm's look at the screening: read_only;
  // Evaluator::set_read_only)
  // leaves a corrupt file where it is, so a read-only or shared cache can be reported; the
  // message says so, and the next evaluation of the point moves it.
  // stop_on_corrupt (what the study verbs do unless --quarantine-corrupt): a corrupt file
  // is bad input instead, engine::InputError naming it and what was wrong (exit 2), the
  // file left untouched and nothing evaluated, read-only or not.
  CacheLookup lookup(const engine::Scene& scene, bool read_only = false, bool stop_on_corrupt = false) const;

  // A stored Failed result (an exception in the engine or the machine, not a property of
  // the design point) is kept for the report but retried by the next evaluation: this
  // moves it to dir/failed/<key>.<UTC timestamp>.<pid>.h5 (never over an earlier one, never
  // deleted) and returns the new path; nullopt if the file there is no longer this scene's
  // failure (a result replaced it meanwhile, or another process moved it first).
  std::optional<std::string> set_aside_failed(const engine::Scene& scene) const;

  // Stores atomically under path_for(scene). A result replaces any file there (a fresh
  // result supersedes an older one or a failure); a Failed result is stored only where no
  // file exists, so that a point another process evaluated meanwhile (a shard of the same
  // study) keeps its record: false then, and nothing written. result.scene_json
  // may be empty or describe this scene (canonically, or as scene_to_json(scene).dump()
  // with "derived"); it is stored as canonical_scene_json(scene). A zero
  // provenance.physics_version is set to engine::kPhysicsVersion. Throws
  // std::invalid_argument if the result names another scene or physics version, and
  // whatever write_result throws.
  bool store(const engine::Scene& scene, RunResult result) const;

  // Every valid result file directly in dir, in file-name order. Temporaries and the
  // quarantine are skipped; a *.h5 that does not read, is of another physics version, or
  // whose scene does not hash to its file name is reported through on_corrupt and
  // skipped, but left in place (reporting must not change the cache).
  std::vector<RunResult> all(
      std::function<void(const std::string& path, const std::string& why)> on_corrupt = {}) const;

  // Removes the temporaries a killed writer left in dir and dir/checkpoints (NAME.tmp.*,
  // temp_sibling_path) that are older than max_age_seconds, and returns their names. A
  // writer renames its temporary within seconds of making it (a checkpoint of hundreds of
  // MB in a minute or so), so an hour-old one is an orphan, whichever host of a shared
  // cache made it (the name holds a pid, not a host, so a pid test would not do). A review
  // (session 34) found SIGKILLs during writes leaving them for good: megabytes each for a
  // base-case checkpoint. The study verbs that store call it at their start.
  std::vector<std::string> remove_stale_temporaries(double max_age_seconds = 3600.0) const;

  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
};

}  // namespace study
