// The scene reader and canonical writer: the base case of SPEC §5, the fill -> N rule of
// SPEC §3, the plate layouts of SPEC §2, and the round trip the cache key relies on.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "engine/errors.hpp"
#include "engine/json_file.hpp"
#include "engine/packing.hpp"
#include "engine/scene_file.hpp"
#include "temp_dir.hpp"

namespace {

using engine::Arrangement;
using engine::Scene;
using nlohmann::json;

constexpr double kPi = 3.141592653589793238462643383279502884;
const std::string kBaseCase = TUMBLER_SOURCE_DIR "/studies/base_case.json";

Scene from(const std::string& text) { return engine::scene_from_json(json::parse(text), "test"); }

void expect_same_contact(const engine::ContactSpec& a, const engine::ContactSpec& b) {
  EXPECT_EQ(a.youngs_modulus, b.youngs_modulus);
  EXPECT_EQ(a.poisson_ratio, b.poisson_ratio);
  EXPECT_EQ(a.friction, b.friction);
  EXPECT_EQ(a.rolling_friction, b.rolling_friction);
  EXPECT_EQ(a.damping, b.damping);
}

// Field by field, not through scene_to_json: a field the writer forgot must fail here.
void expect_same_scene(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.drum.radius, b.drum.radius);
  EXPECT_EQ(a.drum.length, b.drum.length);
  EXPECT_EQ(a.drum.omega, b.drum.omega);
  EXPECT_EQ(a.baffles.arrangement, b.baffles.arrangement);
  EXPECT_EQ(a.baffles.count, b.baffles.count);
  EXPECT_EQ(a.baffles.length_ratio, b.baffles.length_ratio);
  EXPECT_EQ(a.baffles.width_ratio, b.baffles.width_ratio);
  EXPECT_EQ(a.baffles.thickness, b.baffles.thickness);
  EXPECT_EQ(a.baffles.phase, b.baffles.phase);
  ASSERT_EQ(a.baffles.plates.size(), b.baffles.plates.size());
  for (std::size_t i = 0; i < a.baffles.plates.size(); ++i) {
    const auto &p = a.baffles.plates[i], &q = b.baffles.plates[i];
    EXPECT_EQ(p.phi, q.phi);
    EXPECT_EQ(p.r_inner, q.r_inner);
    EXPECT_EQ(p.r_outer, q.r_outer);
    EXPECT_EQ(p.z_begin, q.z_begin);
    EXPECT_EQ(p.z_end, q.z_end);
  }
  EXPECT_EQ(a.particles.diameter, b.particles.diameter);
  EXPECT_EQ(a.particles.diameter_spread, b.particles.diameter_spread);
  EXPECT_EQ(a.particles.density, b.particles.density);
  EXPECT_EQ(a.particles.fill, b.particles.fill);
  EXPECT_EQ(a.particles.packing_fraction, b.particles.packing_fraction);
  EXPECT_EQ(a.particles.count, b.particles.count);
  expect_same_contact(a.particle_particle, b.particle_particle);
  expect_same_contact(a.particle_wall, b.particle_wall);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(a.gravity[i], b.gravity[i]);
  EXPECT_EQ(a.time.dt, b.time.dt);
  EXPECT_EQ(a.time.allow_unstable_dt, b.time.allow_unstable_dt);
  EXPECT_EQ(a.time.t_max, b.time.t_max);
  EXPECT_EQ(a.settling.min_time, b.settling.min_time);
  EXPECT_EQ(a.settling.max_time, b.settling.max_time);
  EXPECT_EQ(a.settling.velocity, b.settling.velocity);
  EXPECT_EQ(a.mixing.split, b.mixing.split);
  EXPECT_EQ(a.mixing.cell_size, b.mixing.cell_size);
  EXPECT_EQ(a.mixing.n_min, b.mixing.n_min);
  EXPECT_EQ(a.mixing.axial_slices, b.mixing.axial_slices);
  EXPECT_EQ(a.mixing.sample_interval, b.mixing.sample_interval);
  EXPECT_EQ(a.mixing.target, b.mixing.target);
  EXPECT_EQ(a.mixing.stop_level, b.mixing.stop_level);
  EXPECT_EQ(a.neighbours.skin, b.neighbours.skin);
  EXPECT_EQ(a.neighbours.rebuild_every, b.neighbours.rebuild_every);
  EXPECT_EQ(a.neighbours.reorder_every, b.neighbours.reorder_every);
  EXPECT_EQ(a.diagnostics.check_interval, b.diagnostics.check_interval);
  EXPECT_EQ(a.diagnostics.max_overlap_ratio, b.diagnostics.max_overlap_ratio);
  EXPECT_EQ(a.diagnostics.max_stability_number, b.diagnostics.max_stability_number);
  EXPECT_EQ(a.output.snapshot_interval, b.output.snapshot_interval);
  EXPECT_EQ(a.numerics.force_precision, b.numerics.force_precision);
  EXPECT_EQ(a.fidelity, b.fidelity);
}

void expect_round_trip(const Scene& s) {
  const json j = engine::scene_to_json(s);
  const Scene back = engine::scene_from_json(j, "round trip");
  expect_same_scene(s, back);
  EXPECT_EQ(engine::scene_to_json(back).dump(), j.dump());
  // Through text as well: the doubles must survive dump() and parse().
  expect_same_scene(s, engine::scene_from_json(json::parse(j.dump(2)), "text"));
}

// Every field off its default, so a field the reader drops back to the default shows.
const char* kEverything = R"({
  "name": "everything", "seed": 18446744073709551615,
  "drum": {"radius": 0.07, "length": 0.21, "omega": -2.5},
  "baffles": {"arrangement": "alternate", "count": 3, "length_ratio": 0.6,
              "width_ratio": 0.3, "thickness": 0.001, "phase": 0.1},
  "particles": {"diameter": 0.004, "diameter_spread": 0.1, "density": 1200,
                "youngs_modulus": 5e7, "poisson_ratio": 0.25, "count": 20000,
                "packing_fraction": 0.6},
  "walls": {"youngs_modulus": 1e8, "poisson_ratio": 0.2},
  "contact": {"damping": 2e-5,
              "particle_particle": {"friction": 0.5, "rolling_friction": 1e-4},
              "particle_wall": {"friction": 0.4, "rolling_friction": 2e-4, "damping": 3e-5}},
  "gravity": [0.1, -9.7, 0.2],
  "time": {"dt": 2e-6, "allow_unstable_dt": true, "t_max": 12.5},
  "settling": {"min_time": 0.2, "max_time": 0.8, "velocity": 0.01},
  "mixing": {"split": "radial", "cell_size_d": 4, "n_min": 7, "axial_slices": 12,
             "sample_interval": 0.02, "target": 0.85, "stop_level": 0.97},
  "neighbours": {"skin_d": 0.3, "rebuild_every": 20, "reorder_every": 0},
  "diagnostics": {"check_interval": 50, "max_overlap_ratio": 0.03, "max_stability_number": 0.8},
  "output": {"snapshot_interval": 0.1},
  "numerics": {"force_precision": "float"},
  "fidelity": "screening"
})";

TEST(SceneFile, BaseCaseIsSpecSection5) {
  const Scene s = engine::read_scene_file(kBaseCase);
  EXPECT_EQ(s.name, "base_case");
  EXPECT_EQ(s.particles.count, 14030);
  EXPECT_EQ(s.particles.fill, 0.40);
  EXPECT_EQ(s.drum.radius, 0.05);
  EXPECT_EQ(s.drum.length, 0.10);
  EXPECT_EQ(s.drum.omega, kPi);  // 30 rpm
  EXPECT_EQ(s.baffles.arrangement, Arrangement::Alternate);
  EXPECT_EQ(s.baffles.count, 4);
  EXPECT_EQ(s.baffles.length_ratio, 0.75);
  EXPECT_EQ(s.baffles.width_ratio, 5.0 / 6.0);
  EXPECT_EQ(s.baffles.thickness, 0.0);
  EXPECT_EQ(s.baffles.plates.size(), 4u);
  EXPECT_EQ(s.particles.diameter, 0.003);
  EXPECT_EQ(s.particles.density, 2500.0);
  for (const auto* c : {&s.particle_particle, &s.particle_wall}) {
    EXPECT_EQ(c->youngs_modulus, 2e7);
    EXPECT_EQ(c->poisson_ratio, 0.3);
    EXPECT_EQ(c->friction, 0.3);
    EXPECT_EQ(c->rolling_friction, 5e-5);
    EXPECT_EQ(c->damping, 1e-5);
  }
  EXPECT_EQ(s.gravity[1], -9.81);
  EXPECT_EQ(s.time.dt, 1e-6);

  // SPEC §5 quotes the criteria to 3 significant figures.
  const auto c = engine::time_step_criteria(s);
  EXPECT_NEAR(c.rayleigh, 9.18e-5, 0.005e-5);
  EXPECT_NEAR(c.hertz, 1.27e-5, 0.005e-5);
  const json derived = engine::scene_to_json(s).at("derived");
  EXPECT_EQ(derived.at("particle_count").get<std::int64_t>(), 14030);
  EXPECT_EQ(derived.at("dt_rayleigh").get<double>(), c.rayleigh);
  EXPECT_EQ(derived.at("dt_hertz").get<double>(), c.hertz);
  EXPECT_EQ(derived.at("dt_limit").get<double>(), c.hertz);
}

TEST(SceneFile, FillToCountMatchesHandComputation) {
  // N = f pi R^2 L phi / (pi d^3 / 6) = 6 f R^2 L phi / d^3.
  // Base case: 6 * 0.4 * 0.0025 * 0.1 * 0.63135 / 2.7e-8 = 14030.0
  EXPECT_EQ(engine::particle_count_from_fill(0.40, 0.05, 0.10, 0.63135, 0.003), 14030);
  // 6 * 0.25 * 0.01 * 0.2 * 0.6 / 1.25e-7 = 14400
  const Scene s = from(R"({"drum": {"radius": 0.1, "length": 0.2},
      "particles": {"diameter": 0.005, "fill": 0.25, "packing_fraction": 0.6}})");
  EXPECT_EQ(s.particles.count, 14400);
  EXPECT_EQ(s.particles.fill, 0.25);
  // Given a count, fill is back-computed: 7200 is half of 14400.
  const Scene c = from(R"({"drum": {"radius": 0.1, "length": 0.2},
      "particles": {"diameter": 0.005, "count": 7200, "packing_fraction": 0.6}})");
  EXPECT_EQ(c.particles.count, 7200);
  EXPECT_NEAR(c.particles.fill, 0.125, 1e-15);
  // Both may be given when they agree (as in the canonical form).
  const Scene both = from(R"({"particles": {"fill": 0.4, "count": 14030}})");
  EXPECT_EQ(both.particles.count, 14030);
}

TEST(SceneFile, RoundTripIsExact) {
  expect_round_trip(engine::read_scene_file(kBaseCase));
  expect_round_trip(from(kEverything));
  expect_round_trip(from(R"({"baffles": {"arrangement": "traditional", "count": 6}})"));
  expect_round_trip(from(R"({"baffles": {"arrangement": "none"}, "gravity": 0})"));
  expect_round_trip(from(R"({"baffles": {"arrangement": "custom", "plates": [
      {"phi": 1.0, "r_inner": 0.01, "r_outer": 0.05, "z_begin": 0.02, "z_end": 0.07}]}})"));
}

TEST(SceneFile, EveryFieldIsRead) {
  const Scene s = from(kEverything);
  EXPECT_EQ(s.seed, 18446744073709551615ull);
  EXPECT_EQ(s.drum.omega, -2.5);
  EXPECT_EQ(s.particles.count, 20000);
  EXPECT_EQ(s.particle_wall.youngs_modulus, 1e8);
  EXPECT_EQ(s.particle_particle.damping, 2e-5);
  EXPECT_EQ(s.particle_wall.damping, 3e-5);  // per-type override
  EXPECT_EQ(s.gravity[0], 0.1);
  EXPECT_EQ(s.mixing.split, engine::SpeciesSplit::Radial);
  EXPECT_EQ(s.mixing.cell_size, 4 * 0.004);
  EXPECT_EQ(s.neighbours.skin, 0.3 * 0.004);
  EXPECT_TRUE(s.time.allow_unstable_dt);
  EXPECT_EQ(s.diagnostics.max_stability_number, 0.8);
  EXPECT_EQ(s.numerics.force_precision, engine::ForcePrecision::Float);
  EXPECT_EQ(s.fidelity, "screening");
}

// numerics.force_precision: double by default and in the canonical form; "float" is read
// and written back; anything else is refused naming the field and the choices.
TEST(SceneFile, ForcePrecisionOption) {
  const Scene d = from("{}");
  EXPECT_EQ(d.numerics.force_precision, engine::ForcePrecision::Double);
  EXPECT_EQ(engine::scene_to_json(d).at("numerics").at("force_precision"), "double");
  EXPECT_FALSE(engine::scene_to_json(d).contains("fidelity"));  // written only when set
  const Scene f = from(R"({"numerics": {"force_precision": "float"}})");
  EXPECT_EQ(f.numerics.force_precision, engine::ForcePrecision::Float);
  EXPECT_EQ(engine::scene_to_json(f).at("numerics").at("force_precision"), "float");
  expect_round_trip(f);
  for (const char* bad : {R"({"numerics": {"force_precision": "half"}})",
                          R"({"numerics": {"force_precision": 32}})"}) {
    try {
      from(bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const engine::InputError& e) {
      EXPECT_EQ(e.json_path(), "/numerics/force_precision") << bad;
      EXPECT_NE(e.message().find("\"double\", \"float\""), std::string::npos) << e.what();
    }
  }
}

TEST(SceneFile, CanonicalDumpIgnoresKeyOrderAndFormatting) {
  const std::string a = R"({"name":"x","drum":{"radius":0.05,"length":0.1,"rpm":30},
      "particles":{"fill":0.4,"diameter":0.003},"time":{"dt":1e-6},"gravity":9.81})";
  const std::string b = R"({
    "gravity" : 9.810,
    "time" : { "dt" : 0.000001 },
    "particles" : { "diameter" : 3e-3, "fill" : 4.0e-1 },
    "drum" : { "rpm" : 30.0, "length" : 0.10, "radius" : 5E-2 },
    "name" : "x"
  })";
  EXPECT_EQ(engine::scene_to_json(from(a)).dump(), engine::scene_to_json(from(b)).dump());
  // The canonical form read back and rewritten is a fixed point.
  const json once = engine::scene_to_json(from(a));
  EXPECT_EQ(engine::scene_to_json(engine::scene_from_json(once, "x")).dump(), once.dump());
}

TEST(SceneFile, DefaultsAreFilled) {
  const Scene s = from("{}");
  const Scene d;  // engine defaults
  EXPECT_EQ(s.particles.count, 14030);
  EXPECT_EQ(s.drum.omega, d.drum.omega);
  EXPECT_EQ(s.baffles.plates.size(), 4u);
  EXPECT_EQ(s.gravity[1], -9.81);
  EXPECT_DOUBLE_EQ(s.mixing.cell_size, 5 * 0.003);
  EXPECT_DOUBLE_EQ(s.neighbours.skin, 0.2 * 0.003);
  const json j = engine::scene_to_json(s);
  for (const char* key :
       {"name", "seed", "drum", "baffles", "particles", "walls", "contact", "gravity", "time",
        "settling", "mixing", "neighbours", "diagnostics", "output", "numerics", "derived"})
    EXPECT_TRUE(j.contains(key)) << key;

  // Length defaults scale with d; walls default to the particle material.
  const Scene t = from(R"({"particles": {"diameter": 0.004, "youngs_modulus": 3e7,
                                         "poisson_ratio": 0.2}, "time": {"dt": 1e-7}})");
  EXPECT_DOUBLE_EQ(t.mixing.cell_size, 0.02);
  EXPECT_DOUBLE_EQ(t.neighbours.skin, 0.0008);
  EXPECT_EQ(t.particle_wall.youngs_modulus, 3e7);
  EXPECT_EQ(t.particle_wall.poisson_ratio, 0.2);
}

TEST(SceneFile, RpmAndOmegaAreEquivalent) {
  EXPECT_EQ(from(R"({"drum": {"rpm": 30}})").drum.omega, kPi);
  const std::string by_omega =
      engine::scene_to_json(from(R"({"drum": {"omega": 3.141592653589793}})")).dump();
  EXPECT_EQ(engine::scene_to_json(from(R"({"drum": {"rpm": 30}})")).dump(), by_omega);
  EXPECT_NEAR(from(R"({"drum": {"rpm": 45}})").drum.omega, 1.5 * kPi, 1e-15);
  EXPECT_NEAR(from(R"({"drum": {"rpm": -10}})").drum.omega, -kPi / 3, 1e-15);
}

TEST(SceneFile, AlternatePlates) {
  const Scene s = from(R"({"drum": {"radius": 0.06, "length": 0.2},
      "baffles": {"arrangement": "alternate", "count": 5, "length_ratio": 0.6,
                  "width_ratio": 0.4, "phase": 0.3}})");
  const double r = 0.06, l = 0.2, lb = 0.6 * l, wb = 0.4 * r;
  ASSERT_EQ(s.baffles.plates.size(), 5u);  // odd counts are allowed
  for (int k = 0; k < 5; ++k) {
    const auto& p = s.baffles.plates[k];
    EXPECT_NEAR(p.phi, 0.3 + 2 * kPi * k / 5, 1e-15) << k;
    EXPECT_NEAR(p.r_inner, r - wb, 1e-15) << k;
    EXPECT_EQ(p.r_outer, r) << k;
    if (k % 2 == 0) {  // left cap
      EXPECT_EQ(p.z_begin, 0.0) << k;
      EXPECT_NEAR(p.z_end, lb, 1e-15) << k;
    } else {  // right cap
      EXPECT_NEAR(p.z_begin, l - lb, 1e-15) << k;
      EXPECT_EQ(p.z_end, l) << k;
    }
  }
}

TEST(SceneFile, TraditionalPlatesRunFullLength) {
  const Scene s =
      from(R"({"baffles": {"arrangement": "traditional", "count": 3, "width_ratio": 0.2}})");
  EXPECT_EQ(s.baffles.length_ratio, 1.0);
  ASSERT_EQ(s.baffles.plates.size(), 3u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(s.baffles.plates[k].z_begin, 0.0);
    EXPECT_EQ(s.baffles.plates[k].z_end, 0.10);
    EXPECT_NEAR(s.baffles.plates[k].r_inner, 0.04, 1e-15);
    EXPECT_NEAR(s.baffles.plates[k].phi, 2 * kPi * k / 3, 1e-15);
  }
  // An explicit length ratio of 1 is fine.
  EXPECT_EQ(from(R"({"baffles": {"arrangement": "traditional", "length_ratio": 1}})")
                .baffles.plates.size(),
            4u);
}

TEST(SceneFile, CustomAndNonePlates) {
  const Scene s = from(R"({"baffles": {"arrangement": "custom", "plates": [
      {"phi": 0.5, "r_inner": 0.03, "r_outer": 0.05, "z_begin": 0.0, "z_end": 0.04},
      {"phi": 2.0, "r_inner": 0.0, "r_outer": 0.02, "z_begin": 0.05, "z_end": 0.1}]}})");
  EXPECT_EQ(s.baffles.count, 2);
  ASSERT_EQ(s.baffles.plates.size(), 2u);
  EXPECT_EQ(s.baffles.plates[1].phi, 2.0);
  EXPECT_EQ(s.baffles.plates[1].r_inner, 0.0);
  EXPECT_EQ(s.baffles.plates[1].r_outer, 0.02);
  EXPECT_EQ(s.baffles.plates[1].z_begin, 0.05);
  EXPECT_EQ(s.baffles.plates[0].z_end, 0.04);
  EXPECT_TRUE(from(R"({"baffles": {"arrangement": "none"}})").baffles.plates.empty());
}

TEST(SceneFile, DerivedBlockIsIgnoredOnInput) {
  json j = engine::scene_to_json(engine::read_scene_file(kBaseCase));
  j["derived"]["particle_count"] = 1;  // stale: recomputed, not trusted
  j["derived"]["dt_limit"] = 1.0;
  const Scene s = engine::scene_from_json(j, "x");
  EXPECT_EQ(s.particles.count, 14030);
  EXPECT_NE(engine::scene_to_json(s).at("derived").at("dt_limit").get<double>(), 1.0);
}

TEST(SceneFile, GravityForms) {
  const Scene m = from(R"({"gravity": 9.81})");
  const Scene v = from(R"({"gravity": [0, -9.81, 0]})");
  EXPECT_EQ(engine::scene_to_json(m).dump(), engine::scene_to_json(v).dump());
  // Zero gravity must not become -0.0, which would dump (and hash) differently.
  EXPECT_EQ(engine::scene_to_json(from(R"({"gravity": 0})")).at("gravity").dump(), "[0.0,0.0,0.0]");
}

TEST(SceneFile, UnstableDtNeedsExplicitConsent) {
  EXPECT_THROW(from(R"({"time": {"dt": 2e-5}})"), engine::InputError);
  EXPECT_EQ(
      from(
          R"({"time": {"dt": 2e-5, "allow_unstable_dt": true}, "mixing": {"sample_interval": 0.04}})")
          .time.dt,
      2e-5);
}

TEST(SceneFile, UnreadableFileNamesTheFile) {
  try {
    engine::read_scene_file("/nonexistent/scene.json");
    FAIL() << "no error";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.file(), "/nonexistent/scene.json");
    EXPECT_NE(std::string(e.what()).find("/nonexistent/scene.json"), std::string::npos);
  }
}

// A directory opens as a stream on Linux and fails only at the first read, with the
// standard library's wording ("basic_filebuf::underflow"): the reader says what it is.
TEST(SceneFile, DirectoryGivenAsTheFileIsNamedAsSuch) {
  const TempDir dir;
  try {
    engine::read_scene_file(dir.path.string());
    FAIL() << "no error";
  } catch (const engine::InputError& e) {
    EXPECT_EQ(e.file(), dir.path.string());
    EXPECT_NE(e.message().find("found a directory"), std::string::npos) << e.what();
  }
}

// studies/bench/: each scene is the base case with one setting changed, so that timing it
// against the base case times that setting alone (studies/bench/README.md). Compared in
// the canonical resolved form, so formatting and defaults do not count; the name may differ.
TEST(BenchScenes, EachIsTheBaseCaseWithOneSettingChangedAndIsListed) {
  namespace fs = std::filesystem;
  const fs::path dir = TUMBLER_SOURCE_DIR "/studies/bench";
  std::ifstream readme_file(dir / "README.md");
  std::stringstream readme;
  readme << readme_file.rdbuf();
  json base = engine::scene_to_json(engine::read_scene_file(kBaseCase));
  base.erase("name");
  base.erase("derived");
  int scenes = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".json") continue;
    ++scenes;
    const std::string file = entry.path().filename().string();
    SCOPED_TRACE(file);
    json scene = engine::scene_to_json(engine::read_scene_file(entry.path().string()));
    scene.erase("name");
    scene.erase("derived");
    const json changes = json::diff(base, scene);
    EXPECT_EQ(changes.size(), 1u) << changes.dump();
    EXPECT_NE(readme.str().find("`" + file + "`"), std::string::npos) << "not listed in the README";
  }
  EXPECT_GE(scenes, 2);
}

}  // namespace

// A study file where a scene belongs (bench --base-case, validate --repose) is said to be
// one, naming the file, rather than reported as a scene with an unknown first key.
TEST(SceneFile, AStudyGivenAsASceneIsNamedAsSuch) {
  for (const char* study : {R"({"base_scene": "scene.json", "parameters": [], "driver": "sweep"})",
                            R"({"name": "s", "driver": "sweep"})"}) {
    try {
      engine::scene_from_json(nlohmann::json::parse(study), "study.json");
      FAIL() << study << " was read as a scene";
    } catch (const engine::InputError& e) {
      EXPECT_EQ(e.file(), "study.json");
      EXPECT_NE(std::string(e.what()).find("expected a scene file, found a study file"), std::string::npos)
          << e.what();
    }
  }
}

// SPEC §4's criteria are of the smallest grain, d (1 - spread) / 2 for a size distribution,
// and the Hertz one of the stiffer contact type: a wall stiffer than the grains binds
// through the composite modulus 2 / ((1 - nu^2) / Y + (1 - nu_w^2) / Y_w), which is E for
// a wall of the grains' material. Hand-computed from SPEC §4's formulas.
TEST(SceneFile, TimeStepCriteriaAreOfTheSmallestGrainAndTheStifferContact) {
  json j = engine::read_json_file(TUMBLER_SOURCE_DIR "/tests/scenes/tiny_baffled.json", "scene file");
  j["particles"]["diameter_spread"] = 0.2;
  j["particles"]["fill"] = 0.2;  // the loose lattice of the largest grain holds 144 here
  const double y = 5e6, nu = 0.3, rho = 2500.0;  // tiny_baffled's grains (rho, nu: defaults)
  const double r_min = 0.5 * 0.003 * 0.8;
  const double m_min = rho * 4.0 / 3.0 * kPi * r_min * r_min * r_min;
  const double g = y / (2.0 * (1.0 + nu)), e = y / (1.0 - nu * nu);
  auto hertz = [&](double modulus) { return 0.1 * std::sqrt(m_min / ((2.0 / 3.0) * modulus * 0.1 * r_min)); };
  const double rayleigh = kPi * r_min / (0.8766 + 0.163 * nu) * std::sqrt(rho / g);

  const Scene same = engine::scene_from_json(j, "spread");
  ASSERT_EQ(same.particles.density, rho);
  ASSERT_EQ(same.particle_particle.poisson_ratio, nu);
  ASSERT_EQ(same.particle_wall.youngs_modulus, y);  // the walls default to the grains' material
  const auto c = engine::time_step_criteria(same);
  EXPECT_NEAR(c.rayleigh, rayleigh, 1e-12 * rayleigh);
  EXPECT_NEAR(c.hertz, hertz(e), 1e-12 * c.hertz);
  // dt_H ~ sqrt(m / R) ~ R: the smallest grain's step is 0.8 of the monodisperse one's.
  j["particles"]["diameter_spread"] = 0.0;
  EXPECT_NEAR(c.hertz / engine::time_step_criteria(engine::scene_from_json(j, "mono")).hertz, 0.8, 1e-12);

  j["particles"]["diameter_spread"] = 0.2;
  j["walls"]["youngs_modulus"] = 10.0 * y;
  j["walls"]["poisson_ratio"] = 0.25;
  const double e_wall = 2.0 / ((1.0 - nu * nu) / y + (1.0 - 0.25 * 0.25) / (10.0 * y));
  ASSERT_GT(e_wall, e);
  const auto stiff = engine::time_step_criteria(engine::scene_from_json(j, "stiff walls"));
  EXPECT_NEAR(stiff.hertz, hertz(e_wall), 1e-12 * stiff.hertz);
  EXPECT_NEAR(stiff.rayleigh, rayleigh, 1e-12 * rayleigh);  // the grains' alone
  // A softer wall leaves the grains' contact binding.
  j["walls"]["youngs_modulus"] = 0.1 * y;
  EXPECT_NEAR(engine::time_step_criteria(engine::scene_from_json(j, "soft walls")).hertz, hertz(e), 1e-12 * c.hertz);
}

// The initial packing of a size distribution (SPEC §3): every diameter within
// d (1 -+ spread), spread over that range (not all at one end), and no two grains
// overlapping at the start, so nothing is launched by a spurious first-step force.
TEST(SceneFile, APolydispersePackingKeepsItsSizesAndOverlapsNothing) {
  json j = engine::read_json_file(TUMBLER_SOURCE_DIR "/tests/scenes/tiny_baffled.json", "scene file");
  j["particles"]["diameter_spread"] = 0.2;
  j["particles"]["fill"] = 0.2;  // the loose lattice of the largest grain holds 144 here
  const Scene s = engine::scene_from_json(j, "spread");
  const engine::InitialPacking p = engine::initial_packing(s);
  ASSERT_EQ(static_cast<std::int64_t>(p.radius.size()), s.particles.count);
  ASSERT_GT(p.radius.size(), 100u);
  const double r = 0.5 * 0.003;
  double lo = 1e9, hi = 0.0, sum = 0.0;
  for (const double ri : p.radius) {
    EXPECT_GE(ri, 0.8 * r);
    EXPECT_LE(ri, 1.2 * r);
    lo = std::min(lo, ri), hi = std::max(hi, ri), sum += ri;
  }
  EXPECT_LT(lo, 0.85 * r);  // a uniform draw over 100-odd grains comes near both ends
  EXPECT_GT(hi, 1.15 * r);
  EXPECT_NEAR(sum / p.radius.size(), r, 0.05 * r);
  for (std::size_t a = 0; a < p.position.size(); ++a) {
    for (std::size_t b = a + 1; b < p.position.size(); ++b) {
      const engine::Vec3 d = p.position[a] - p.position[b];
      EXPECT_GE(std::sqrt(engine::norm2(d)), p.radius[a] + p.radius[b]) << a << ", " << b;
    }
  }
}

// Fields an arrangement does not use are set to their defaults on reading, so that scenes
// that are one simulation have one canonical form (and so one cache key): "none" with any
// count, ratios, thickness or phase, and "custom" with any ratios. The same fields still
// matter where they are used (an alternate scene's count changes its dump).
TEST(SceneFile, FieldsAnArrangementDoesNotUseDoNotChangeItsCanonicalForm) {
  auto dump = [](const json& j) { return engine::scene_to_json(engine::scene_from_json(j, "test")).dump(); };
  const json none_plain = {{"baffles", {{"arrangement", "none"}}}};
  const json none_busy = {{"baffles",
                           {{"arrangement", "none"}, {"count", 2}, {"length_ratio", 0.3}, {"width_ratio", 0.2},
                            {"thickness", 0.001}, {"phase", 0.7}}}};
  const json none_zero = {{"baffles", {{"arrangement", "none"}, {"count", 0}}}};
  EXPECT_EQ(dump(none_busy), dump(none_plain));
  EXPECT_EQ(dump(none_zero), dump(none_plain));
  const json plate = {{"phi", 0.0}, {"r_inner", 0.02}, {"r_outer", 0.05}, {"z_begin", 0.04}, {"z_end", 0.06}};
  const json custom_plain = {{"baffles", {{"arrangement", "custom"}, {"plates", {plate}}}}};
  const json custom_ratios = {
      {"baffles", {{"arrangement", "custom"}, {"length_ratio", 0.3}, {"width_ratio", 0.2}, {"plates", {plate}}}}};
  EXPECT_EQ(dump(custom_ratios), dump(custom_plain));
  // A canonical dump reads back to itself.
  EXPECT_EQ(dump(json::parse(dump(none_busy))), dump(none_plain));
  // Where they are used, they count.
  EXPECT_NE(dump({{"baffles", {{"arrangement", "alternate"}, {"count", 2}}}}),
            dump({{"baffles", {{"arrangement", "alternate"}, {"count", 4}}}}));
  EXPECT_NE(dump({{"baffles", {{"arrangement", "alternate"}, {"width_ratio", 0.2}}}}),
            dump({{"baffles", {{"arrangement", "alternate"}, {"width_ratio", 0.5}}}}));
}

// JSON's -0 is the integer 0 to the parser, signed: a seed written so is seed 0, and -1
// stays bad input.
TEST(SceneFile, MinusZeroSeedIsZero) {
  EXPECT_EQ(engine::scene_from_json(json::parse(R"({"seed": -0})"), "text").seed, 0u);
  EXPECT_EQ(engine::scene_from_json(json::parse(R"({"seed": 7})"), "text").seed, 7u);
  EXPECT_THROW(engine::scene_from_json(json::parse(R"({"seed": -1})"), "text"), engine::InputError);
}

// A scene of fewer grains than the default 10 axial slices reads (and round-trips, the
// slices then written out); more slices than grains and than 10 are refused.
TEST(SceneFile, FewGrainsKeepTheDefaultAxialSlices) {
  const engine::Scene s = engine::scene_from_json(json::parse(R"({"particles": {"count": 5}})"), "text");
  EXPECT_EQ(s.mixing.axial_slices, 10);
  EXPECT_EQ(engine::scene_from_json(engine::scene_to_json(s), "again").mixing.axial_slices, 10);
  EXPECT_THROW(engine::scene_from_json(json::parse(R"({"particles": {"count": 5}, "mixing": {"axial_slices": 11}})"), "text"),
               engine::InputError);
}
