// A small drum without baffles, about 2,000 particles, one revolution on the CPU: its bed
// surface must stand at a dynamic angle of repose between 15 and 45 degrees (the rolling
// regime of glass beads at Froude ~ 0.05; literature values for such beads lie in 20-35,
// this scene's softened grains with mu_s = 0.3 and rolling friction measure 38.6). That
// window is a sanity range only: a factor-2 error in either friction law stays inside it
// (mu_s halved: 30.9 degrees, no rolling friction: 35.1; CPU backend on the 2-vCPU
// development VM, 2026-12-16), so the
// test also asks for the angle's response to either friction, which a law that ignored it
// would not give.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/scene_file.hpp"
#include "engine/backends.hpp"
#include "engine/validation/validation_cases.hpp"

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
  const validation::ReposeMeasurement m = validation::revolution_angle_of_repose(s, Backend::Cpu);
  ASSERT_GE(m.min_columns, 4);
  const double angle = m.angle_degrees;
  RecordProperty("angle_degrees", std::to_string(angle));
  std::printf("dynamic angle of repose: %.1f deg\n", angle);
  EXPECT_GT(angle, 15.0);
  EXPECT_LT(angle, 45.0);

  // The margins below come from a seed band, not from this seed's own drop: six seeds
  // (this scene with "seed" 1-6, and each with the two changes below, measured by the same
  // revolution_angle_of_repose as `tumbler validate --repose SCENE --threads 1`; CPU, the
  // 2-core development VM, 2026-12-17 21:23-21:40 UTC) gave 37.69 +- 0.86 degrees (sd), with half
  // the sliding friction a drop of 6.33 +- 1.32 (5.04 to 8.19), without rolling friction
  // 3.84 +- 1.09 (2.67 to 5.44). Each margin is the band's mean less 2.5 sd, so that a
  // legitimate change of the trajectory (a different rounding, another seed) keeps the
  // test passing, while a law that ignored the coefficient gives the same run, a drop of 0.
  //
  // Halving the sliding friction must lower the angle clearly: by at least 3 degrees. That
  // catches a friction coefficient the law ignores or applies with the wrong sign; it does
  // not pin the law's scaling with mu_s (a law using c mu_s for some constant c would pass
  // too), which the contact-law tests do against the Mindlin closed forms.
  Scene slippery = s;
  slippery.particle_particle.friction *= 0.5;
  slippery.particle_wall.friction *= 0.5;
  const double lower = validation::revolution_angle_of_repose(slippery, Backend::Cpu).angle_degrees;
  std::printf("with half the sliding friction: %.1f deg\n", lower);
  EXPECT_LT(lower, angle - 3.0);

  // Without rolling friction the angle must fall too: by at least 1.1 degrees (the band
  // above). A law that dropped the rolling torque, or whose cap kept it from acting, would
  // not lower it.
  Scene free_rolling = s;
  free_rolling.particle_particle.rolling_friction = 0.0;
  free_rolling.particle_wall.rolling_friction = 0.0;
  const double rolling_off = validation::revolution_angle_of_repose(free_rolling, Backend::Cpu).angle_degrees;
  std::printf("without rolling friction: %.1f deg\n", rolling_off);
  EXPECT_LT(rolling_off, angle - 1.1);
}
