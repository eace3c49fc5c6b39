// A small drum without baffles, about 2,000 particles, one revolution on the CPU: its bed
// surface must stand at a dynamic angle of repose between 15 and 45 degrees (the rolling
// regime of glass beads at Froude ~ 0.05; literature values for such beads lie in 20-35).
#include <gtest/gtest.h>

#include <cmath>

#include "engine/scene_file.hpp"
#include "engine/backends.hpp"
#include "objectives/angle_of_repose.hpp"

using namespace engine;

TEST(DrumRepose, OneRevolutionGivesDynamicAngleOfReposeInRollingRange) {
  // tests/scenes/repose_drum.json (also the CUDA backend's repose comparison).
  // Softened grains (Y = 5e6 Pa, dt_H = 2.5e-5 s) so that dt = 1.25e-5 s is allowed: the
  // angle of repose is set by friction and rolling resistance, not by stiffness. Softer
  // still (2e6 Pa) and the impacts of the avalanching grains (0.5 m/s) reach the 5 %
  // overlap limit of the instability check.
  const Scene s =
      read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/repose_drum.json");
  ASSERT_GT(s.particles.count, 1800);
  ASSERT_LT(s.particles.count, 2300);
  auto sim = make_simulation(s, Backend::Cpu);
  sim->settle();
  sim->start_mixing();
  const double revolution = 2.0 * 3.141592653589793 / s.drum.omega;
  const long long steps = std::llround(revolution / s.time.dt);
  sim->advance(steps / 2);  // the bed reaches its steady rolling shape
  double sum = 0.0;
  const int samples = 5;
  for (int k = 0; k < samples; ++k) {
    sim->advance(steps / 10);
    const Snapshot snap = sim->snapshot(false);
    const objectives::ReposeResult r =
        objectives::dynamic_angle_of_repose(snap.position, snap.radius, s.drum.radius);
    ASSERT_GE(r.columns_used, 4);
    sum += r.angle_degrees;
  }
  const double angle = sum / samples;
  RecordProperty("angle_degrees", std::to_string(angle));
  std::printf("dynamic angle of repose: %.1f deg\n", angle);
  EXPECT_GT(angle, 15.0);
  EXPECT_LT(angle, 45.0);
}
