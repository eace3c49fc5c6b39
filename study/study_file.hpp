#pragma once
// The JSON study file: which scene parameters a design study varies, over what ranges,
// and which driver (optimise, sweep, sample) explores them (SPEC §7). Like the scene
// reader, it validates everything up front and resolves every default, so a driver never
// starts a long study only to fail at its hundredth point over a typo.
//
// Schema decisions (see also the comments in study_file.cpp):
// - Unknown keys anywhere and duplicate keys are errors; "driver" and "parameters" are
//   required; "name" defaults to the study file's stem.
// - "base_scene": a path (relative to the study file's directory) or an inline scene.
//   Errors in a base scene file are reported against that file; errors in an inline one
//   against the study file at /base_scene/... "scene_overrides" is an RFC 7386 merge
//   patch; giving one of the alternative keys rpm|omega, fill|count, cell_size|
//   cell_size_d, skin|skin_d there replaces the other in the base.
// - The base is kept in user form (what a user would edit). A canonical dump is accepted:
//   its "derived" block, its derived "plates" (non-custom arrangements) and its "count"
//   next to "fill" are dropped, so varying a field never clashes with a stale copy.
// - A parameter has "name" (L_b/L, W_b/R, N_b) or "path" (a JSON pointer), not both. A
//   path must name a number of the resolved scene (or one of the user-form aliases
//   /drum/rpm, /mixing/cell_size_d, /neighbours/skin_d); /seed (set by the replicates),
//   /derived/... (output only) and derived plates are refused. A parameter is an integer
//   when its resolved base value is a JSON integer (N_b, /particles/count, ...).
// - A parameter gives "min"/"max" (min < max), "values" (non-empty) or, for continuous
//   ones, both (the values must then lie within the bounds). An integer's min..max range
//   is expanded into its values, so it may not also give "values".
// - Each bound and each given value is tried on the base scene (that parameter alone)
//   and must give a valid scene: a range the engine would reject fails at read time.
//   Then the points together, at the study's fidelity: a sweep's whole table, and for
//   optimise and sample the integer values crossed with the continuous bounds' corners
//   (the first 2000 combinations; study_file.cpp, check_points_together).
// - The blocks "optimise", "sweep", "sample" are optional, but only the block of the
//   chosen driver may appear. optimise needs at least one continuous parameter; its
//   "start" defaults to the midpoint of the bounds; an empty "initial_step" gives a
//   quarter of each bound's range (study/drivers.cpp; not NLopt's own guess, which depends
//   on how far the start lies from the bounds; GN_DIRECT_L takes no step). maxeval counts the evaluations of one continuous search (there is one
//   search per combination of the integer parameters).
// - A parameter may also name a string field ("path": "/numerics/force_precision") with
//   "values" a list of its allowed strings: a categorical parameter (see Parameter).
// - "sweep": {"points": [[v0, v1, ...], ...]} lists the points to evaluate (one value per
//   parameter, in order; a label for a categorical one), each of which must be among that
//   parameter's values; absent, the sweep is the full factorial. A point may instead be
//   {"values": [v0, v1, ...], "replicates": k} to run k seeds of it (a reference whose
//   seed-to-seed spread is the yardstick) while the others keep the study's count.
// - "fidelity": the name of a fidelity level (study/fidelity_levels.hpp) applied to every
//   point; a study with a fidelity may not vary a field the level sets.
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "engine/scene.hpp"

namespace study {

struct Parameter {
  std::string name;     // "L_b/L", or the path itself for a "path" parameter
  std::string pointer;  // into the user-form scene, e.g. "/baffles/length_ratio"
  bool integer = false;
  // A categorical parameter (a string field such as /numerics/force_precision): its
  // "values" are these labels, and a point's value is the label's index 0, 1, ... (so it
  // is an integer parameter: an outer loop of the optimiser, a column of the sweep).
  std::vector<std::string> labels;
  bool has_bounds = false;
  double min = 0.0, max = 0.0;
  std::vector<double> values;  // given, or an integer's min..max range; may be empty
};

struct OptimiseSpec {
  std::string algorithm = "LN_BOBYQA";
  int maxeval = 20;
  std::vector<double> initial_step;  // one per continuous parameter, or empty
  double ftol_abs = 0.0, xtol_abs = 0.0;
  std::vector<double> start;  // one per continuous parameter (resolved)
  bool start_given = false;   // the file gave "start" (else the bounds' midpoints)
};

struct SampleSpec {
  std::string method = "lhs";  // "lhs" or "sobol"
  int points = 16;
  std::uint64_t seed = 7;
};

struct SweepSpec {
  // Explicit points (one value per parameter each, a categorical one as its index)
  // instead of the full factorial; empty = the full factorial.
  std::vector<std::vector<double>> points;
  std::vector<int> replicates;  // per point (the study's "replicates" unless the point says)
};

enum class Driver { Optimise, Sweep, Sample };

struct Study {
  std::string name, file, objective = "t90_fit", backend = "cpu", cache_dir = "results/cache";
  nlohmann::json base_scene;  // user-form scene JSON (after overrides), NOT resolved
  std::vector<Parameter> parameters;
  int replicates = 1;
  std::uint64_t base_seed = 1;
  Driver driver = Driver::Optimise;
  OptimiseSpec optimise;
  SweepSpec sweep;
  SampleSpec sample;
  // The fidelity level every point is resolved at ("" = none; study/fidelity_levels.hpp).
  std::string fidelity;
};

// A point's value of parameter p as the text a table shows: the label of a categorical
// parameter, the number otherwise.
std::string value_text(const Parameter& p, double value);

// Reads and validates a study file. Throws engine::InputError(file, JSON pointer,
// message) on the first defect (file is the base scene's path for defects in it).
Study read_study_file(const std::string& path);

// The scene of one design point: the base with each parameter's pointer set to its value
// (the alternative key of the same field removed), the seed set, then resolved by
// engine::scene_from_json under the source name study.file + " point", so a point
// outside the valid range throws InputError. values holds one entry per parameter, in
// order; an integer parameter's value must be integral.
engine::Scene scene_for_point(const Study& s, const std::vector<double>& values,
                              std::uint64_t seed);

// The study's base scene as one point (`tumbler run STUDY.json`): its scene_overrides
// applied, seed base_seed, at the study's fidelity level, none of its parameters set.
engine::Scene base_scene_of(const Study& s);

// Whether a parsed input file is a study (it has a driver or a base scene) rather than a
// scene.
bool is_study_json(const nlohmann::json& j);

const char* to_string(Driver d);

}  // namespace study
