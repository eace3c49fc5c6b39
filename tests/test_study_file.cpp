// The study file reader (study/study_file.hpp): the shipped studies read, parameters map
// to the scene fields they name, a design point becomes the scene a user would have
// written by hand, and every defect in tests/bad_studies/ is reported at its pointer.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "engine/errors.hpp"
#include "engine/scene_file.hpp"
#include "study/study_file.hpp"

namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.141592653589793;
const std::string kSource = TUMBLER_SOURCE_DIR;
const std::string kTiny = kSource + "/tests/scenes/tiny_baffled.json";

// A directory of its own per test: ctest runs the tests side by side.
fs::path temp_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir = fs::temp_directory_path() /
                       ("tumbler_study_" + std::to_string(getpid()) + "_" + info->name());
  fs::create_directories(dir);
  return dir;
}

std::string write(const fs::path& dir, const std::string& name, const std::string& text) {
  const std::string path = (dir / name).string();
  std::ofstream(path) << text;
  return path;
}

// A sweep over the tiny scene with the given parameter list (JSON text).
study::Study tiny_sweep(const std::string& parameters, const std::string& extra = "") {
  return study::read_study_file(write(temp_dir(), "study.json",
                                      R"({"base_scene": ")" + kTiny + R"(", "driver": "sweep", )" +
                                          extra + R"("parameters": )" + parameters + "}"));
}

// Removes the test's temporary directory, whatever the test wrote there.
class StudyFile : public ::testing::Test {
 protected:
  void TearDown() override { fs::remove_all(temp_dir()); }
};

TEST_F(StudyFile, DemoOptimiseReads) {
  const study::Study s = study::read_study_file(kSource + "/studies/demo_optimise.json");
  EXPECT_EQ(s.name, "demo_optimise");
  EXPECT_EQ(s.driver, study::Driver::Optimise);
  EXPECT_EQ(s.objective, "t90_fit");
  EXPECT_EQ(s.replicates, 1);
  ASSERT_EQ(s.parameters.size(), 3u);
  EXPECT_EQ(s.parameters[0].pointer, "/baffles/length_ratio");
  EXPECT_EQ(s.parameters[1].pointer, "/baffles/width_ratio");
  EXPECT_EQ(s.parameters[2].pointer, "/baffles/count");
  EXPECT_FALSE(s.parameters[0].integer);
  EXPECT_TRUE(s.parameters[2].integer);
  EXPECT_EQ(s.parameters[2].values, (std::vector<double>{2, 4}));
  EXPECT_EQ(s.optimise.algorithm, "LN_COBYLA");
  EXPECT_EQ(s.optimise.maxeval, 4);
  ASSERT_EQ(s.optimise.start.size(), 2u);  // the midpoint, resolved by the reader
  EXPECT_DOUBLE_EQ(s.optimise.start[0], 0.7);
  EXPECT_DOUBLE_EQ(s.optimise.start[1], 0.6);
  // The overrides landed on base_case.json.
  const engine::Scene scene = study::scene_for_point(s, {0.7, 0.6, 4}, 1);
  EXPECT_EQ(scene.drum.radius, 0.025);
  EXPECT_EQ(scene.drum.length, 0.04);
  EXPECT_DOUBLE_EQ(scene.drum.omega, kPi);  // base_case's 30 rpm
  EXPECT_EQ(scene.particles.fill, 0.35);
  EXPECT_EQ(scene.time.dt, 1.25e-5);
  EXPECT_EQ(scene.settling.max_time, 0.4);
  EXPECT_DOUBLE_EQ(scene.mixing.cell_size, 0.009);
  EXPECT_EQ(scene.baffles.arrangement, engine::Arrangement::Alternate);
}

TEST_F(StudyFile, SmokeSweepReads) {
  const study::Study s = study::read_study_file(kSource + "/studies/smoke_sweep.json");
  EXPECT_EQ(s.driver, study::Driver::Sweep);
  ASSERT_EQ(s.parameters.size(), 2u);
  EXPECT_EQ(s.parameters[0].name, "L_b/L");
  EXPECT_EQ(s.parameters[0].values, (std::vector<double>{0.5, 1.0}));
  EXPECT_EQ(s.parameters[1].values, (std::vector<double>{2, 4}));
  EXPECT_EQ(s.base_scene.at("name"), "tiny_baffled");
}

TEST_F(StudyFile, PointSetsValuesAndSeed) {
  const study::Study s = tiny_sweep(
      R"([{"name": "L_b/L", "values": [0.5]}, {"name": "W_b/R", "values": [0.4]},
          {"name": "N_b", "values": [3]}, {"path": "/particles/fill", "values": [0.3]}])");
  const engine::Scene scene = study::scene_for_point(s, {0.5, 0.4, 3, 0.3}, 42);
  EXPECT_EQ(scene.baffles.length_ratio, 0.5);
  EXPECT_EQ(scene.baffles.width_ratio, 0.4);
  EXPECT_EQ(scene.baffles.count, 3);
  EXPECT_EQ(scene.particles.fill, 0.3);
  EXPECT_EQ(scene.particles.count, engine::particle_count_from_fill(
                                       0.3, 0.015, 0.02, scene.particles.packing_fraction, 0.003));
  EXPECT_EQ(scene.seed, 42u);
  // The plates are re-derived from the new count, length and width.
  ASSERT_FALSE(scene.baffles.plates.empty());
  for (const auto& p : scene.baffles.plates) {
    EXPECT_NEAR(p.r_outer - p.r_inner, 0.4 * 0.015, 1e-15);
    EXPECT_NEAR(p.z_end - p.z_begin, 0.5 * 0.02, 1e-15);
  }
}

TEST_F(StudyFile, RpmAndOmegaReplaceEachOther) {
  // tiny_baffled gives rpm 30; a study varying omega must drop it, and back again.
  const study::Study by_omega = tiny_sweep(R"([{"path": "/drum/omega", "values": [2.5]}])");
  EXPECT_EQ(study::scene_for_point(by_omega, {2.5}, 1).drum.omega, 2.5);
  EXPECT_FALSE(by_omega.base_scene.at("drum").contains("omega"));

  const study::Study by_rpm = study::read_study_file(write(temp_dir(), "rpm.json", R"({
      "base_scene": {"drum": {"radius": 0.015, "length": 0.02, "omega": 1.0},
                     "particles": {"fill": 0.35, "youngs_modulus": 5e6}, "time": {"dt": 1e-5}},
      "parameters": [{"path": "/drum/rpm", "values": [10, 20]}], "driver": "sweep"})"));
  EXPECT_FALSE(by_rpm.parameters[0].integer);  // rpm is a real number, whatever its spelling
  EXPECT_DOUBLE_EQ(study::scene_for_point(by_rpm, {20}, 1).drum.omega, 20 * kPi / 30);
}

TEST_F(StudyFile, PointOutsideValidRangeThrows) {
  const study::Study s = study::read_study_file(kSource + "/studies/demo_optimise.json");
  try {
    study::scene_for_point(s, {1.5, 0.6, 2}, 1);
    ADD_FAILURE() << "accepted L_b/L = 1.5";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.file(), s.file + " point");
    EXPECT_EQ(e.json_path(), "/baffles/length_ratio");
  }
  EXPECT_THROW(study::scene_for_point(s, {0.7, 0.6, 2.5}, 1), engine::InputError);  // N_b
  EXPECT_THROW(study::scene_for_point(s, {0.7, 0.6}, 1), std::invalid_argument);
}

TEST_F(StudyFile, IntegerRangeExpands) {
  const study::Study s = tiny_sweep(
      R"([{"name": "N_b", "min": 1, "max": 4}, {"path": "/mixing/n_min", "min": 2, "max": 3}])");
  EXPECT_EQ(s.parameters[0].values, (std::vector<double>{1, 2, 3, 4}));
  EXPECT_TRUE(s.parameters[1].integer);  // an integer because the scene's n_min is
  EXPECT_EQ(s.parameters[1].values, (std::vector<double>{2, 3}));
  EXPECT_EQ(study::scene_for_point(s, {4, 3}, 1).mixing.n_min, 3);
}

TEST_F(StudyFile, CanonicalDumpServesAsBase) {
  // A canonical dump carries derived plates and both fill and count; varying the fill
  // or the count must not clash with those stale copies.
  const fs::path dir = temp_dir();
  write(dir, "canonical.json", engine::scene_to_json(engine::read_scene_file(kTiny)).dump(2));
  const study::Study s = study::read_study_file(write(dir, "study.json", R"({
      "base_scene": "canonical.json", "driver": "sweep",
      "parameters": [{"name": "N_b", "values": [2]}, {"path": "/particles/fill", "values": [0.3]},
                     {"path": "/gravity/1", "values": [-5]}]})"));
  const engine::Scene scene = study::scene_for_point(s, {2, 0.3, -5}, 1);
  EXPECT_EQ(scene.baffles.count, 2);
  EXPECT_EQ(scene.particles.fill, 0.3);
  EXPECT_EQ(scene.gravity[1], -5.0);
}

TEST_F(StudyFile, GravityMagnitudeBecomesVector) {
  const study::Study s = study::read_study_file(write(temp_dir(), "g.json", R"({
      "base_scene": {"drum": {"radius": 0.015, "length": 0.02}, "gravity": 9.81,
                     "particles": {"fill": 0.35, "youngs_modulus": 5e6}, "time": {"dt": 1e-5}},
      "parameters": [{"path": "/gravity/0", "values": [1.0]}], "driver": "sweep"})"));
  const engine::Scene scene = study::scene_for_point(s, {1.0}, 1);
  EXPECT_EQ(scene.gravity[0], 1.0);
  EXPECT_EQ(scene.gravity[1], -9.81);
}

TEST_F(StudyFile, OverridesReplaceAlternativeKeys) {
  const study::Study s =
      tiny_sweep(R"([{"name": "N_b", "values": [2]}])",
                 R"("scene_overrides": {"drum": {"omega": 2.0}, "mixing": {"cell_size": 0.004},
                                        "settling": null}, )");
  const engine::Scene scene = study::scene_for_point(s, {2}, 1);
  EXPECT_EQ(scene.drum.omega, 2.0);
  EXPECT_EQ(scene.mixing.cell_size, 0.004);
  EXPECT_EQ(scene.settling.max_time, engine::SettlingSpec{}.max_time);  // null deletes
}

TEST_F(StudyFile, KeyOrderDoesNotChangeThePoint) {
  const fs::path dir = temp_dir();
  const std::string a = write(dir, "a.json",
                              R"({
      "name": "order", "driver": "optimise", "base_scene": ")" +
                                  kTiny + R"(",
      "scene_overrides": {"drum": {"rpm": 20}, "time": {"t_max": 0.2}},
      "parameters": [{"name": "L_b/L", "min": 0.4, "max": 1.0}, {"name": "N_b", "values": [2, 4]}],
      "optimise": {"maxeval": 3, "algorithm": "LN_SBPLX"}})");
  const std::string b = write(dir, "b.json", R"({
      "optimise": {"algorithm": "LN_SBPLX", "maxeval": 3},
      "parameters": [{"max": 1.0, "min": 0.4, "name": "L_b/L"}, {"values": [2, 4], "name": "N_b"}],
      "scene_overrides": {"time": {"t_max": 0.2}, "drum": {"rpm": 20}},
      "base_scene": ")" + kTiny + R"(", "driver": "optimise", "name": "order"})");
  const auto dump = [](const std::string& path) {
    return engine::scene_to_json(study::scene_for_point(study::read_study_file(path), {0.6, 4}, 3))
        .dump();
  };
  EXPECT_EQ(dump(a), dump(b));
}

// ---- tests/bad_studies: one defect per file --------------------------------------------

struct Expected {
  std::string pointer;    // "" is the document root
  std::string word;       // must appear in the message
  std::string file = "";  // the file the error names, when not the study file itself
};

const std::map<std::string, Expected>& table() {
  static const std::map<std::string, Expected> t = {
      {"base_scene_bad_field.json",
       {"/drum/radius", "> 0", "tests/bad_scenes/negative_radius.json"}},
      {"base_scene_missing.json", {"/base_scene", "cannot open"}},
      {"fidelity_unknown.json", {"/fidelity", "\"screening\", \"fine\", \"production\""}},
      {"base_scene_fidelity_unknown.json", {"/base_scene/fidelity", "\"screening\", \"fine\", \"production\""}},
      // A base scene resolved at a level (a dry run's dump) under a study at a level: the
      // grains would be softened twice.
      {"base_scene_already_at_fidelity.json", {"/base_scene/fidelity", "already resolved at fidelity level \"screening\""}},
      {"override_fidelity_unknown.json", {"/scene_overrides/fidelity", "found \"bogus\""}},
      {"sweep_point_not_a_value.json", {"/sweep/points/1/1", "values of /numerics/force_precision"}},
      {"sweep_point_invalid_together.json", {"/sweep/points/1", "full drum length"}},
      // Each value is valid on the base (d = 3 mm, dt = 1e-5 s); 2 mm grains with 2e-5 s
      // are past dt_H = 1.69e-5 s: found at read time, not when the sweep reaches them.
      {"sweep_invalid_together.json", {"/parameters", "/particles/diameter = 0.002, /time/dt = 2e-05"}},
      {"base_scene_not_scene.json", {"/base_scene", "path"}},
      {"bound_invalid_for_scene.json", {"/parameters/0/max", "/baffles/width_ratio"}},
      {"duplicate_field.json", {"/parameters/1", "second parameter"}},
      {"fill_and_count.json", {"/parameters/1/path", "second parameter for the particle count"}},
      {"value_listed_twice.json", {"/parameters/0/values/2", "0.5 is listed twice (also at values/0)"}},
      {"sweep_point_integer_as_float.json", {"/sweep/points/1/1", "(its \"values\" list, integers), found 4.0"}},
      {"duplicate_key.json", {"/replicates", "duplicate"}},
      {"empty_values.json", {"/parameters/0/values", "non-empty"}},
      {"initial_step_wrong_length.json", {"/optimise/initial_step", "array of 2"}},
      {"initial_step_zero.json", {"/optimise/initial_step/1", "> 0"}},
      {"inline_base_bad_field.json", {"/base_scene/time/dt", "> 0"}},
      {"integer_bound_not_integer.json", {"/parameters/0/min", "integer"}},
      {"integer_values_and_range.json", {"/parameters/0/values", "not both"}},
      {"max_without_min.json", {"/parameters/0/min", "both"}},
      {"maxeval_zero.json", {"/optimise/maxeval", "an integer from 1 to 1000000000"}},
      {"min_not_below_max.json", {"/parameters/0/max", "min < max"}},
      {"missing_driver.json", {"/driver", "missing"}},
      {"name_and_path.json", {"/parameters/0/path", "not both"}},
      {"negative_base_seed.json", {"/base_seed", "non-negative"}},
      {"too_many_evaluations.json", {"/parameters", "at most 1000000 evaluations (points x replicates)"}},
      {"point_replicates_billion.json", {"/sweep/points", "at most 1000000 evaluations"}},
      {"base_seed_wraps.json", {"/base_seed", "base_seed + replicates - 1 <= 18446744073709551615"}},
      {"base_scene_empty.json", {"/base_scene", "expected the path of a scene file"}},
      {"no_parameters.json", {"/parameters", "non-empty"}},
      {"non_integer_count_value.json", {"/parameters/0/values/1", "integer"}},
      {"optimise_only_integers.json", {"/parameters", "continuous"}},
      {"optimise_without_bounds.json", {"/parameters/0", "\"min\" and \"max\""}},
      {"override_bad_field.json", {"/scene_overrides/mixing/n_min", ">= 1"}},
      {"override_breaks_base.json", {"/scene_overrides", "/particles/diameter"}},
      {"pointer_as_name.json", {"/parameters/0/name", "\"path\": \"/drum/rpm\""}},
      {"path_derived_plate.json", {"/parameters/0/path", "derived"}},
      {"path_is_seed.json", {"/parameters/0/path", "replicates"}},
      {"path_is_name.json", {"/parameters/0/path", "label of the scene"}},
      {"path_not_in_scene.json", {"/parameters/0/path", "not a field"}},
      {"path_not_number.json", {"/parameters/0/path", "numeric or string"}},
      {"string_field_number_value.json", {"/parameters/0/values/0", "expected a string"}},
      {"replicates_zero.json", {"/replicates", "an integer from 1 to 1000000000"}},
      {"sample_points_zero.json", {"/sample/points", "an integer from 1 to 1000000000"}},
      {"sample_without_bounds.json", {"/parameters/0", "\"min\" and \"max\""}},
      {"start_outside_bounds.json", {"/optimise/start/1", "bounds"}},
      {"sweep_without_values.json", {"/parameters/1", "values"}},
      {"syntax_error.json", {"", "line 4"}},
      {"scene_given_as_study.json", {"", "found a scene file"}},  // a scene where a study belongs
      {"unknown_algorithm.json", {"/optimise/algorithm", "LN_BOBYQA"}},
      {"unknown_backend.json", {"/backend", "\"auto\""}},
      {"unknown_derived_name.json", {"/parameters/0/name", "\"W_b/R\""}},
      {"unknown_objective.json", {"/objective", "\"t90_fit\""}},
      {"unknown_parameter_key.json", {"/parameters/0/step", "allowed keys"}},
      {"unknown_sample_method.json", {"/sample/method", "\"sobol\""}},
      {"unknown_top_key.json", {"/colour", "allowed keys"}},
      {"value_outside_bounds.json", {"/parameters/0/values/0", "bounds"}},
      {"wrong_driver_block.json", {"/optimise", "driver"}},
  };
  return t;
}

const fs::path kBadDir = TUMBLER_SOURCE_DIR "/tests/bad_studies";

TEST(BadStudies, TableAndDirectoryAgree) {
  std::set<std::string> on_disk;
  for (const auto& entry : fs::directory_iterator(kBadDir))
    on_disk.insert(entry.path().filename().string());
  for (const auto& name : on_disk)
    EXPECT_TRUE(table().count(name)) << name << " is not in the table";
  for (const auto& [name, _] : table()) EXPECT_TRUE(on_disk.count(name)) << name << " is missing";
  EXPECT_GE(on_disk.size(), 16u);
}

TEST(BadStudies, EachIsRejectedAtItsPointer) {
  for (const auto& [name, expected] : table()) {
    const std::string path = (kBadDir / name).string();
    const std::string file =
        expected.file.empty() ? path : (fs::path(kSource) / expected.file).string();
    SCOPED_TRACE(name);
    try {
      study::read_study_file(path);
      ADD_FAILURE() << "accepted";
    } catch (const engine::InputError& e) {
      EXPECT_EQ(e.file(), file);
      EXPECT_EQ(e.json_path(), expected.pointer) << e.what();
      EXPECT_NE(e.message().find(expected.word), std::string::npos) << e.what();
    }
  }
}

}  // namespace

// Explicit sweep points are checked as whole points: the study's arrangement table pairs
// traditional baffles with length_ratio 1 and alternate ones with 0.75, which are valid
// only together (each value alone on the base scene would not be).
TEST(StudyPoints, ExplicitPointsAreValidTogether) {
  const study::Study s =
      study::read_study_file(TUMBLER_SOURCE_DIR "/studies/paper/arrangements.json");
  ASSERT_EQ(s.sweep.points.size(), 3u);
  for (std::size_t k = 0; k < s.sweep.points.size(); ++k) {
    EXPECT_NO_THROW(study::scene_for_point(s, s.sweep.points[k], 1)) << "point " << k;
  }
}

// JSON's -0 (a signed integer 0 to the parser) as base_seed is seed 0; -1 stays refused.
TEST_F(StudyFile, MinusZeroBaseSeedIsZero) {
  EXPECT_EQ(tiny_sweep(R"([{"name": "N_b", "values": [2]}])", R"("base_seed": -0, )").base_seed, 0u);
  EXPECT_EQ(tiny_sweep(R"([{"name": "N_b", "values": [2]}])", R"("base_seed": 5, )").base_seed, 5u);
  EXPECT_THROW(tiny_sweep(R"([{"name": "N_b", "values": [2]}])", R"("base_seed": -1, )"), engine::InputError);
}
