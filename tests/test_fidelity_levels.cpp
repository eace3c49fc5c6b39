// Fidelity levels (issue 5): the table in study/fidelity_levels.cpp is the one definition,
// docs/speed_accuracy.md documents it with the measured error and speed-up of each level;
// the two must agree, and a level must resolve a scene to the settings its rule implies,
// computed here from the closed-form Hertz criterion (SPEC §4), not by the code under test.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "engine/errors.hpp"
#include "engine/json_file.hpp"
#include "engine/scene_file.hpp"
#include "study/fidelity_levels.hpp"
#include "study/study_file.hpp"

namespace {

using nlohmann::json;
const std::string kSource = TUMBLER_SOURCE_DIR;

std::vector<std::string> cells(const std::string& row) {
  std::vector<std::string> out;
  std::stringstream ss(row);
  std::string cell;
  std::getline(ss, cell, '|');  // before the first bar
  while (std::getline(ss, cell, '|')) {
    const auto a = cell.find_first_not_of(' '), b = cell.find_last_not_of(' ');
    out.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
  }
  return out;
}

// The rows between <!-- fidelity-levels: begin --> and <!-- fidelity-levels: end -->,
// without the header and the separator.
std::vector<std::vector<std::string>> documented_levels() {
  std::ifstream f(kSource + "/docs/speed_accuracy.md");
  std::vector<std::vector<std::string>> rows;
  bool inside = false;
  int line_in_table = 0;
  for (std::string line; std::getline(f, line);) {
    if (line.find("<!-- fidelity-levels: begin -->") != std::string::npos) inside = true;
    else if (line.find("<!-- fidelity-levels: end -->") != std::string::npos) inside = false;
    else if (inside && line.rfind("|", 0) == 0 && ++line_in_table > 2) rows.push_back(cells(line));
  }
  return rows;
}

// Hertz criterion of SPEC §4 for the smallest grain.
double hertz_dt(double youngs, double poisson, double density, double diameter) {
  const double r = 0.5 * diameter, pi = 3.141592653589793;
  const double m = density * 4.0 / 3.0 * pi * r * r * r;
  return 0.1 * std::sqrt(m / ((2.0 / 3.0) * youngs / (1.0 - poisson * poisson) * 0.1 * r));
}

}  // namespace

TEST(FidelityLevels, DocumentedTableIsTheCodeTable) {
  const auto rows = documented_levels();
  const auto& levels = study::fidelity_levels();
  ASSERT_EQ(rows.size(), levels.size()) << "docs/speed_accuracy.md lists another set of levels";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    SCOPED_TRACE(levels[i].name);
    ASSERT_GE(rows[i].size(), 6u);
    EXPECT_EQ(rows[i][0], levels[i].name);
    EXPECT_EQ(std::stod(rows[i][1]), levels[i].youngs_scale);
    EXPECT_EQ(std::stod(rows[i][2]), levels[i].dt_over_dt_hertz);
    EXPECT_EQ(rows[i][3], engine::to_string(levels[i].force_precision));
    // Measured error and speed-up are filled in, not placeholders.
    for (std::size_t c = 4; c < rows[i].size(); ++c) {
      EXPECT_FALSE(rows[i][c].empty()) << "column " << c;
      EXPECT_EQ(rows[i][c].find("TODO"), std::string::npos) << rows[i][c];
      EXPECT_EQ(rows[i][c].find("TBD"), std::string::npos) << rows[i][c];
    }
  }
}

// On the base case (Y = 2e7 Pa, nu = 0.3, d = 3 mm, rho = 2500, sample interval 0.05 s):
// production is the reference (dt = 1e-6 s, double), screening the same grains at
// dt = 2e-5 s and fine at 1e-5 s, each the largest 1-2-5 step at or below its multiple of
// dt_H (1.27e-5 s).
TEST(FidelityLevels, LevelsResolveTheBaseCaseToTheDocumentedSettings) {
  const json base = engine::read_json_file(kSource + "/studies/base_case.json", "scene file");
  const double expected_dt[] = {2e-5, 1e-5, 1e-6};  // screening, fine, production (table order)
  const engine::ForcePrecision expected_precision[] = {
      engine::ForcePrecision::Double, engine::ForcePrecision::Float, engine::ForcePrecision::Double};
  const auto& levels = study::fidelity_levels();
  ASSERT_EQ(levels.size(), 3u);
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const study::FidelityLevel& level = levels[i];
    SCOPED_TRACE(level.name);
    const engine::Scene s =
        engine::scene_from_json(study::apply_fidelity(level, base, "base"), "base");
    const double y = 2e7 * level.youngs_scale;
    EXPECT_EQ(s.particle_particle.youngs_modulus, y);
    EXPECT_EQ(s.particle_wall.youngs_modulus, y);
    const double target = level.dt_over_dt_hertz * hertz_dt(y, 0.3, 2500.0, 0.003);
    EXPECT_LE(s.time.dt, target);
    EXPECT_EQ(s.time.dt, expected_dt[i]);
    EXPECT_EQ(s.numerics.force_precision, level.force_precision);
    EXPECT_EQ(s.numerics.force_precision, expected_precision[i]);
    EXPECT_EQ(s.fidelity, level.name);
    const double steps = s.mixing.sample_interval / s.time.dt;
    EXPECT_NEAR(steps, std::round(steps), 1e-6 * steps);
  }
}

// Softening, which no level of the table uses now (every youngs_scale is 1, so the test
// above cannot tell a rule that ignores the scale): a made-up level at Y x 0.25 and
// 2 dt_H on the base case scales both moduli to 5e6 Pa, and its dt follows the softened
// grains' criterion, dt_H(5e6) = 2 dt_H(2e7) = 2.54e-5 s (dt_H ~ Y^-1/2): 2 x that is
// 5.07e-5, whose 1-2-5 step is 5e-5 s, where the unsoftened grains' would be 2e-5.
TEST(FidelityLevels, ALevelThatSoftensScalesBothModuliAndTheStepWithThem) {
  const json base = engine::read_json_file(kSource + "/studies/base_case.json", "scene file");
  const study::FidelityLevel soft{"soft", 0.25, 2.0, engine::ForcePrecision::Double, ""};
  const engine::Scene s = engine::scene_from_json(study::apply_fidelity(soft, base, "base"), "base");
  EXPECT_EQ(s.particle_particle.youngs_modulus, 5e6);
  EXPECT_EQ(s.particle_wall.youngs_modulus, 5e6);
  const double dt_h = hertz_dt(5e6, 0.3, 2500.0, 0.003);
  EXPECT_NEAR(dt_h, 2.0 * hertz_dt(2e7, 0.3, 2500.0, 0.003), 1e-15);
  EXPECT_NEAR(engine::time_step_criteria(s).hertz, dt_h, 1e-12 * dt_h);
  EXPECT_EQ(s.time.dt, 5e-5);
  EXPECT_TRUE(s.time.allow_unstable_dt);  // 5e-5 > dt_H: the level's margin is the reason
}

TEST(FidelityLevels, StudyNamesALevelAndUnknownLevelsAreRefused) {
  const std::string dir = ::testing::TempDir();
  auto write = [&](const std::string& name, const std::string& text) {
    const std::string path = dir + "/" + name;
    std::ofstream(path) << text;
    return path;
  };
  const std::string base = kSource + "/tests/scenes/tiny_baffled.json";
  const std::string good = write("fidelity_good.json", R"({"base_scene": ")" + base + R"(",
      "fidelity": "screening", "parameters": [{"name": "N_b", "values": [2, 4]}],
      "driver": "sweep"})");
  const study::Study s = study::read_study_file(good);
  EXPECT_EQ(s.fidelity, "screening");
  const engine::Scene point = study::scene_for_point(s, {2.0}, 1);
  EXPECT_EQ(point.fidelity, "screening");
  const study::FidelityLevel& level = study::fidelity_level("screening", "test", "/fidelity");
  EXPECT_EQ(point.particle_particle.youngs_modulus, 5e6 * level.youngs_scale);  // tiny_baffled: Y = 5e6
  const engine::TimeStepCriteria c = engine::time_step_criteria(point);
  EXPECT_LE(point.time.dt, level.dt_over_dt_hertz * c.hertz);
  EXPECT_GT(point.time.dt, 0.4 * level.dt_over_dt_hertz * c.hertz);  // the 1-2-5 step below
  EXPECT_EQ(point.baffles.count, 2);

  const std::string unknown = write("fidelity_unknown.json", R"({"base_scene": ")" + base + R"(",
      "fidelity": "draft", "parameters": [{"name": "N_b", "values": [2, 4]}], "driver": "sweep"})");
  try {
    study::read_study_file(unknown);
    FAIL() << "an unknown level was accepted";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.file(), unknown);
    EXPECT_EQ(e.json_path(), "/fidelity");
    EXPECT_NE(e.message().find("\"screening\", \"fine\", \"production\""), std::string::npos) << e.what();
  }
  const std::string clash = write("fidelity_clash.json", R"({"base_scene": ")" + base + R"(",
      "fidelity": "production", "parameters": [{"path": "/time/dt", "values": [1e-6, 2e-6]}],
      "driver": "sweep"})");
  try {
    study::read_study_file(clash);
    FAIL() << "a study varying a field its level sets was accepted";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.json_path(), "/parameters/0/path");
    EXPECT_NE(e.message().find("fidelity level"), std::string::npos) << e.what();
  }
}

// A scene resolved at a level carries its label; a level applied to it again would soften
// its grains a second time (a level that softens would scale Y twice), so it is refused naming /fidelity, and a
// label that names no level is refused wherever a scene is read.
TEST(FidelityLevels, AResolvedSceneIsNotResolvedAgain) {
  const json base = engine::read_json_file(kSource + "/studies/base_case.json", "scene file");
  const study::FidelityLevel& screening = study::fidelity_level("screening", "test", "/fidelity");
  const json once = study::apply_fidelity(screening, base, "base");
  EXPECT_EQ(once.at("particles").at("youngs_modulus"), 2e7 * screening.youngs_scale);
  try {
    study::apply_fidelity(screening, once, "resolved.json");
    FAIL() << "a resolved scene was resolved again";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.file(), "resolved.json");
    EXPECT_EQ(e.json_path(), "/fidelity");
    EXPECT_NE(e.message().find("already resolved at fidelity level \"screening\""), std::string::npos) << e.what();
  }
  json unlabelled = base;
  unlabelled["fidelity"] = "";  // an empty label is no label
  EXPECT_NO_THROW(study::apply_fidelity(screening, unlabelled, "empty.json"));
  EXPECT_NO_THROW(study::check_fidelity_label("", "f.json", "/fidelity"));
  EXPECT_NO_THROW(study::check_fidelity_label("production", "f.json", "/fidelity"));
  try {
    study::check_fidelity_label("draft", "f.json", "/fidelity");
    FAIL() << "an unknown label was accepted";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.file(), "f.json");
    EXPECT_EQ(e.json_path(), "/fidelity");
    EXPECT_NE(e.message().find("found \"draft\""), std::string::npos) << e.what();
  }
}
