// The evaluation protocol of one scene (study/scene_run.hpp, SPEC §3 and §6): the radial
// species split and the stop rule "M has stayed >= stop_level for one revolution".
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "engine/backends.hpp"
#include "engine/scene_file.hpp"
#include "study/scene_run.hpp"

namespace {

engine::Scene tiny() {
  return engine::read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/tiny_baffled.json");
}

}  // namespace

// SPEC §3's radial split: species A below the horizontal plane through the bed's median
// height, B above, as equal in number as the bed allows (every A lower than every B).
TEST(SceneRun, RadialSplitPutsTheLowerHalfInSpeciesA) {
  engine::Scene s = tiny();
  s.mixing.split = engine::SpeciesSplit::Radial;
  auto sim = engine::make_simulation(s, engine::Backend::Cpu);
  sim->settle();
  sim->start_mixing();
  const engine::Snapshot sn = sim->snapshot(false);
  ASSERT_EQ(sn.species.size(), sn.position.size());
  std::size_t a = 0;
  double highest_a = -INFINITY, lowest_b = INFINITY;
  for (std::size_t i = 0; i < sn.position.size(); ++i) {
    if (sn.species[i] == 0) {
      ++a;
      highest_a = std::max(highest_a, sn.position[i].y);
    } else {
      lowest_b = std::min(lowest_b, sn.position[i].y);
    }
  }
  const std::size_t n = sn.position.size();
  EXPECT_EQ(a, n / 2) << n << " grains";  // distinct heights: the median splits them evenly
  EXPECT_LT(highest_a, lowest_b);
}

// SPEC §6: the run stops once M has stayed >= stop_level for one revolution. At 300 rpm a
// revolution is 0.2 s (4 samples of 0.05 s); a level every sample meets (M >= 0 always:
// Lacey's S^2 never exceeds the segregated S0^2) stops the run one revolution after the
// first sample, at t = 0.2 s, long before t_max; a level no sample meets runs it to t_max.
TEST(SceneRun, StopsOneRevolutionAfterMStaysAboveTheStopLevel) {
  engine::Scene s = tiny();
  s.drum.omega = 300.0 * 2.0 * 3.141592653589793 / 60.0;
  s.time.t_max = 1.0;
  s.mixing.stop_level = -1.0;
  const study::RunResult met = study::run_scene(s, {});
  // (Censored: M has not reached the 0.9 target in that time; the status is the target's.)
  ASSERT_TRUE(met.status == study::RunStatus::Ok || met.status == study::RunStatus::Censored) << met.message;
  EXPECT_NEAR(met.timings.mixing_simulated, 0.2, 0.5 * s.time.dt);
  EXPECT_NEAR(met.curve.time.back(), 0.2, 0.5 * s.time.dt);
  s.mixing.stop_level = 2.0;
  s.time.t_max = 0.35;
  const study::RunResult never = study::run_scene(s, {});
  EXPECT_NEAR(never.timings.mixing_simulated, 0.35, 0.5 * s.time.dt) << never.message;
}
