#pragma once
// The JSON scene file: the only way a user describes a simulation. The reader validates
// every field and resolves every default, so an engine::Scene never holds a value the
// user did not mean; the writer produces the canonical form the study layer hashes.
//
// Schema decisions (documented in the README; see also the comments in scene_file.cpp):
// - Unknown keys anywhere, and duplicate keys within one object, are errors.
// - "drum": "rpm" or "omega" [rad/s], not both. The canonical form writes "omega".
// - "particles": give "fill" or "count". Both may be given (the canonical form carries
//   both) only if count == particle_count_from_fill(fill); a given count back-computes
//   fill, which must then lie in (0, 1) (too many particles for the drum).
// - "baffles": "plates" is required for "custom" (count, if given, must equal the number
//   of plates). For the other arrangements the plates are derived; a "plates" list is
//   accepted only if it matches the derived one (the canonical form carries it).
//   "traditional" forces length_ratio = 1; any other given length_ratio is an error.
// - "contact": "damping" is shared by both contact types; "particle_particle"/
//   "particle_wall" may override it with their own "damping" (the canonical form
//   writes it per contact type, so scenes with different dampings round-trip).
// - "mixing": "cell_size" [m] or "cell_size_d" [multiples of d]; "neighbours": "skin" or
//   "skin_d". The canonical form writes the metres.
// - "gravity": a magnitude g >= 0 (along -y) or [gx, gy, gz]; canonical: the array.
// - "derived" (written by scene_to_json) is output only: on input its keys are checked
//   but its values are ignored and recomputed, so hand-editing a canonical file never
//   fails over a stale derived value.
// - "numerics": "force_precision" "double" (default) or "float": the precision of each
//   contact's kinematics and force law (positions, velocities, time and history stay
//   double). The CUDA backend runs it on the graph and plain step paths at the default
//   register budget, and refuses it with --pooled, on the persistent path and at 6 or 8
//   blocks per SM (engine/cuda/cuda_simulation.cu).
// - "diagnostics": "max_stability_number" (default 1) is the run-time limit on a grain's
//   leap-frog stability number (engine/physics/stability.hpp).
// - "fidelity": the name of the study fidelity level the scene was resolved at (a label
//   written by the study layer; like "name" it is not part of the cache key).
// - Integers must be JSON integers (4, not 4.0); -0.0 is read as 0.0 so that equal
//   scenes dump equally.
#include <nlohmann/json.hpp>
#include <string>

#include "engine/scene.hpp"

namespace engine {

// Validates j and resolves it into a Scene. Throws InputError(source_name, JSON pointer,
// message) on the first defect found.
Scene scene_from_json(const nlohmann::json& j, const std::string& source_name);

// Scene and study names are their default output directories (results/<name>): one plain
// path component, so that a file cannot make a command write outside results/ or into it
// directly.
// At most kMaxNameBytes: a directory name may hold 255 bytes (NAME_MAX), and the commands
// add suffixes to it ("_confirm"); found only once every point had run, a name too long
// was an exit 1 after the study's whole work (a review, session 34).
inline constexpr std::size_t kMaxNameBytes = 200;
inline constexpr const char* kDirectoryNameRule =
    "expected a name usable as a directory name (not empty, \".\" or \"..\", at most 200 bytes, "
    "without '/', '\\' or control characters)";
bool usable_as_directory_name(const std::string& name);

// Intervals sampled on the step grid must land on it (SPEC §6): "" when interval is a
// whole number (>= 1) of steps dt, else what was expected and found, dt and the interval in
// full precision (the scene reader's and `run --snapshot-interval`'s message).
std::string whole_steps_problem(double interval, double dt);

// Reads, parses and resolves a scene file. Unreadable files and JSON syntax errors are
// InputErrors too (path "", the message carries the parse error's line and column).
Scene read_scene_file(const std::string& path);

// Canonical resolved form of a resolved scene: every field, keys sorted, plus the
// informational "derived" block. scene_from_json(scene_to_json(s), _) gives s back.
nlohmann::json scene_to_json(const Scene& s);

}  // namespace engine
