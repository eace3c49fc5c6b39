// Every file in tests/bad_scenes/ holds one defect; the reader must reject it with an
// InputError that names the file and the JSON pointer of the defect, and says what was
// expected. The table and the directory must list the same files, so a new bad scene
// cannot be added without saying what it must produce.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <set>

#include "engine/errors.hpp"
#include "engine/scene_file.hpp"

namespace {

struct Expected {
  std::string pointer;  // "" is the document root
  std::string word;     // must appear in the message
};

const std::map<std::string, Expected>& table() {
  static const std::map<std::string, Expected> t = {
      {"target_above_stop_level.json", {"/mixing/target", "target <= stop_level"}},
      {"sample_interval_above_t_max.json", {"/mixing/sample_interval", "sample_interval <= time.t_max"}},
      {"t_max_below_sample_interval.json", {"/time/t_max", "sample_interval <= time.t_max"}},
      {"name_too_long.json", {"/name", "at most 200 bytes"}},
      {"n_min_beyond_int.json", {"/mixing/n_min", "an integer in [1, 2147483647], found 4294967298"}},
      {"name_control_character.json", {"/name", "\"a\\u0001b\""}},
      {"nested_too_deep.json", {"/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0/0", "nested deeper than 64 levels"}},
      {"alternate_zero_count.json", {"/baffles/count", ">= 1"}},
      {"baffle_count_billion.json", {"/baffles/count", "at most 16 baffle plates"}},
      {"block_not_object.json", {"/drum", "object"}},
      {"bool_as_string.json", {"/time/allow_unstable_dt", "true or false"}},
      {"axial_slices_above_particles.json", {"/mixing/axial_slices", "at most 500 axial slices (as many as particles"}},
      {"cell_size_below_grain.json", {"/mixing/cell_size_d", "at least one grain diameter"}},
      {"cell_size_twice.json", {"/mixing/cell_size_d", "not both"}},
      {"sample_cells_too_many.json", {"/mixing/cell_size_d", "at most 100000000 sample cells"}},
      {"check_interval_zero.json", {"/diagnostics/check_interval", ">= 1"}},
      {"count_beyond_particle_limit.json", {"/particles/count", "in [1, 40000000]"}},
      {"custom_plate_inverted.json", {"/baffles/plates/0/z_end", "z_begin = 0.06"}},
      {"custom_plate_missing_key.json", {"/baffles/plates/0/z_end", "missing"}},
      {"custom_plate_outside.json", {"/baffles/plates/1/r_outer", "inside the drum"}},
      {"custom_plates_overlapping.json", {"/baffles/plates/2", "overlaps plate 0 on the same half-plane"}},
      {"custom_without_plates.json", {"/baffles/plates", "custom"}},
      {"custom_with_empty_plates.json", {"/baffles/plates", "unbaffled drum is arrangement \"none\""}},
      {"diameter_above_radius.json", {"/particles/diameter", "radius"}},
      {"drum_beyond_particle_limit.json", {"/particles/fill", "at most 40000000 can be simulated"}},
      {"dt_above_criteria.json", {"/time/dt", "allow_unstable_dt"}},
      {"duplicate_key.json", {"/time/dt", "duplicate"}},
      {"empty_file.json", {"", "line 1, column 1"}},
      {"fill_above_one.json", {"/particles/fill", "in (0, 1)"}},
      {"fill_and_count_inconsistent.json", {"/particles/count", "either"}},
      {"fill_zero.json", {"/particles/fill", "in (0, 1)"}},
      {"force_precision_unknown.json", {"/numerics/force_precision", "\"double\", \"float\""}},
      {"gravity_two_components.json", {"/gravity", "3 numbers"}},
      {"integer_as_float.json", {"/baffles/count", "integer"}},
      {"lattice_too_small.json", {"/particles", "holds only"}},
      {"length_ratio_above_one.json", {"/baffles/length_ratio", "(0, 1]"}},
      {"length_ratio_zero.json", {"/baffles/length_ratio", "(0, 1]"}},
      {"n_min_zero.json", {"/mixing/n_min", ">= 1"}},
      {"name_dot_dot.json", {"/name", "directory name"}},
      {"name_empty.json", {"/name", "directory name"}},
      {"name_with_slash.json", {"/name", "directory name"}},
      {"negative_dt.json", {"/time/dt", "> 0"}},
      {"negative_radius.json", {"/drum/radius", "> 0"}},
      {"negative_seed.json", {"/seed", "non-negative integer"}},
      {"numerics_unknown_key.json", {"/numerics/precision", "allowed keys: force_precision"}},
      {"packing_too_dense.json", {"/particles/packing_fraction", "0.74048"}},
      {"plates_with_alternate.json", {"/baffles/plates", "custom"}},
      {"poisson_half.json", {"/particles/poisson_ratio", "(-1, 0.5)"}},
      {"root_array.json", {"", "object"}},
      {"rpm_and_omega.json", {"/drum/omega", "not both"}},
      {"sample_interval_not_whole.json", {"/mixing/sample_interval", "whole number"}},
      {"settling_min_above_max.json", {"/settling/max_time", "min_time"}},
      {"stability_number_zero.json", {"/diagnostics/max_stability_number", "> 0"}},
      {"stop_level_one.json", {"/mixing/stop_level", "in (0, 1)"}},
      {"string_for_number.json", {"/drum/radius", "string"}},
      {"syntax_error.json", {"", "line 2"}},
      {"too_many_particles.json", {"/particles/count", "too many"}},
      {"too_many_plates.json", {"/baffles/count", "at most 16 baffle plates"}},
      {"traditional_length_ratio.json", {"/baffles/length_ratio", "traditional"}},
      {"unknown_arrangement.json", {"/baffles/arrangement", "\"alternate\""}},
      {"unknown_deep_key.json", {"/contact/particle_wall/restitution", "allowed keys"}},
      {"unknown_nested_key.json", {"/drum/diameter", "allowed keys"}},
      {"unknown_top_key.json", {"/colour", "allowed keys"}},
      {"width_ratio_one.json", {"/baffles/width_ratio", "in (0, 1)"}},
      {"zero_dt.json", {"/time/dt", "> 0"}},
  };
  return t;
}

const std::filesystem::path kDir = TUMBLER_SOURCE_DIR "/tests/bad_scenes";

TEST(BadScenes, TableAndDirectoryAgree) {
  std::set<std::string> on_disk;
  for (const auto& entry : std::filesystem::directory_iterator(kDir))
    on_disk.insert(entry.path().filename().string());
  for (const auto& name : on_disk)
    EXPECT_TRUE(table().count(name)) << name << " is not in the table";
  for (const auto& [name, _] : table()) EXPECT_TRUE(on_disk.count(name)) << name << " is missing";
  EXPECT_GE(on_disk.size(), 18u);
}

TEST(BadScenes, EachIsRejectedAtItsPointer) {
  for (const auto& [name, expected] : table()) {
    const std::string path = (kDir / name).string();
    SCOPED_TRACE(name);
    try {
      engine::read_scene_file(path);
      ADD_FAILURE() << "accepted";
    } catch (const engine::InputError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_EQ(e.json_path(), expected.pointer) << e.what();
      EXPECT_NE(e.message().find(expected.word), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).rfind(path + ": ", 0), 0u) << e.what();
    }
  }
}

}  // namespace
