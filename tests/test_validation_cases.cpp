// Physics validation through the engine (CPU backend): each case against a closed form or
// an independent integration. The same cases make up `tumbler validate`.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/validation/validation_cases.hpp"

using namespace engine;
using namespace engine::validation;

namespace {
constexpr double kPi = 3.141592653589793;
constexpr double kR = 0.0015, kM = 2500.0 * 4.0 / 3.0 * kPi * kR * kR * kR;
constexpr double kG = 9.81;
const ContactSpec kSpec{};  // the base-case material (SPEC §5)
}  // namespace

TEST(Validation, RestitutionMatchesIndependentIntegrationAndFallsWithSpeed) {
  double last_pp = 1.0, last_pw = 1.0;
  for (double v : {0.05, 0.2, 1.0}) {
    const double ref_pp = restitution_reference(kSpec.youngs_modulus, kSpec.poisson_ratio,
                                                kSpec.damping, 0.5 * kR, 0.5 * kM, v);
    const double ref_pw =
        restitution_reference(kSpec.youngs_modulus, kSpec.poisson_ratio, kSpec.damping, kR, kM, v);
    const double pp = restitution_particle_particle(Backend::Cpu, v, kSpec.damping, 1e-6);
    const double pw = restitution_particle_wall(Backend::Cpu, v, 1e-6);
    EXPECT_NEAR(pp, ref_pp, 0.005 * ref_pp) << v;
    EXPECT_NEAR(pw, ref_pw, 0.005 * ref_pw) << v;
    EXPECT_LT(pp, last_pp);  // viscoelastic Hertz: e falls with impact speed
    EXPECT_LT(pw, last_pw);
    last_pp = pp;
    last_pw = pw;
  }
}

TEST(Validation, RestitutionReferenceIsConverged) {
  // Without damping the reference must return e = 1 (its own accuracy check).
  EXPECT_NEAR(restitution_reference(2e7, 0.3, 0.0, 0.5 * kR, 0.5 * kM, 0.2), 1.0, 1e-6);
}

TEST(Validation, UndampedCollisionConservesEnergy) {
  const double dt_h = 0.1 * std::sqrt(kM / ((2.0 / 3.0) * 2e7 / 0.91 * 0.1 * kR));
  EXPECT_LT(std::abs(undamped_energy_error(Backend::Cpu, 0.2, dt_h / 50.0)), 1e-6);
}

TEST(Validation, SphereRollingOnPlateDeceleratesAtRollingFrictionRate) {
  const double expected = 5.0 / 7.0 * (kSpec.rolling_friction / kR) * kG;
  EXPECT_NEAR(rolling_deceleration(Backend::Cpu), expected, 0.02 * expected);
}

TEST(Validation, InclineAboveCriticalAngleRollsBelowItHolds) {
  const double th = 3.0 * kPi / 180.0;
  const double expected =
      5.0 / 7.0 * kG * (std::sin(th) - kSpec.rolling_friction / kR * std::cos(th));
  EXPECT_NEAR(incline_acceleration(Backend::Cpu, 3.0, 100000, nullptr), expected, 0.02 * expected);
  double travel = 1.0;
  incline_acceleration(Backend::Cpu, 1.0, 100000, &travel);
  EXPECT_LT(std::abs(travel), 1e-6);  // free rolling would cover 6.1e-4 m
}

TEST(Validation, SphereRestingInDrumDoesNotCreepAndSitsAtHertzOverlap) {
  const RestingSphere r = resting_sphere(Backend::Cpu, 100000);
  EXPECT_LT(r.drift, 1e-9);
  EXPECT_NEAR(r.overlap, r.expected_overlap, 0.01 * r.expected_overlap);
}

TEST(Validation, BaseCaseCountAndTimeStepCriteria) {
  for (const CaseResult& c : base_case_checks(std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json")) {
    EXPECT_TRUE(c.pass) << c.name << ": expected " << c.expected << ", measured " << c.measured;
  }
}
