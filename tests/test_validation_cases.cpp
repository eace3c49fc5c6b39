// Physics validation through the engine (CPU backend): each case against a closed form or
// an independent integration. The same cases make up `tumbler validate`.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/validation/validation_cases.hpp"
#include "expect_case_within_tolerance.hpp"

using namespace engine;
using namespace engine::validation;

namespace {
constexpr double kPi = 3.141592653589793;
constexpr double kR = 0.0015, kM = 2500.0 * 4.0 / 3.0 * kPi * kR * kR * kR;
constexpr double kG = 9.81;
const ContactSpec kSpec{};  // the base-case material (SPEC §5)
}  // namespace

// judge(), which `tumbler validate` and the device tests report, on cases whose verdict is
// known: inside and outside a relative and an absolute tolerance, and a measurement that
// is not finite.
TEST(Validation, JudgePassesWithinTheToleranceOnly) {
  auto verdict = [](double expected, double measured, double tolerance, bool relative) {
    CaseResult c;
    c.expected = expected;
    c.measured = measured;
    c.tolerance = tolerance;
    c.relative = relative;
    c.pass = !judge(c).pass;  // judge must overwrite whatever came in
    return judge(c).pass;
  };
  EXPECT_TRUE(verdict(2.0, 2.019, 0.01, true));   // 0.95 % off, 1 % allowed
  EXPECT_FALSE(verdict(2.0, 2.021, 0.01, true));  // 1.05 % off
  EXPECT_FALSE(verdict(-2.0, -1.97, 0.01, true));  // relative to |expected|
  EXPECT_TRUE(verdict(0.0, 4e-10, 1e-9, false));  // absolute
  EXPECT_FALSE(verdict(0.0, 2e-9, 1e-9, false));
  EXPECT_FALSE(verdict(0.0, 1e-300, 0.5, true));   // relative to an expected 0: exact only
  EXPECT_FALSE(verdict(1.0, std::nan(""), 1e9, false));
  EXPECT_FALSE(verdict(1.0, INFINITY, INFINITY, false));
}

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
    // SPEC §5's own figure, independent of both integrations: gamma_n = 1e-5 s gives a
    // restitution of about 0.85 at 0.2 m/s (a separate RK4 of SPEC's law, written for the
    // review of session 32: 0.844 between two grains, 0.862 against a wall).
    if (v == 0.2) {
      EXPECT_NEAR(pp, 0.85, 0.02);
      EXPECT_NEAR(pw, 0.85, 0.02);
    }
    EXPECT_LT(pp, last_pp);  // viscoelastic Hertz: e falls with impact speed
    EXPECT_LT(pw, last_pw);
    last_pp = pp;
    last_pw = pw;
  }
}

TEST(Validation, RestitutionReferenceIsConverged) {
  // Without damping the reference must return e = 1 (its own accuracy check).
  EXPECT_NEAR(restitution_reference(2e7, 0.3, 0.0, 0.5 * kR, 0.5 * kM, 0.2), 1.0, 1e-6);
  // With the study's damping (gamma_n = 1e-5 s) it must not move when its step is halved
  // or doubled: RK4 converges as h^4 and the end of the contact is found to one step, so
  // the three agree far inside the validation's 2 % bound.
  const double e = restitution_reference(2e7, 0.3, 1e-5, 0.5 * kR, 0.5 * kM, 0.2);
  EXPECT_GT(e, 0.5);
  EXPECT_LT(e, 0.99);
  EXPECT_NEAR(restitution_reference(2e7, 0.3, 1e-5, 0.5 * kR, 0.5 * kM, 0.2, 0.5e-9), e, 1e-6);
  EXPECT_NEAR(restitution_reference(2e7, 0.3, 1e-5, 0.5 * kR, 0.5 * kM, 0.2, 2e-9), e, 1e-6);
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

// Coulomb sliding to rolling on a plate, without rolling friction (the closed forms in
// validation_cases.hpp): friction mu_s m g while the contact point slips, then rolling at
// (5/7) v0 or (2/7) R omega0, with m v + (I/R) omega unchanged throughout.
TEST(Validation, SlidingAndSpinningSpheresEndRollingAtTheClosedFormSpeed) {
  const double v0 = 0.2, omega0 = 100.0, mu = kSpec.friction;
  const SlideToRoll slide = slide_to_roll(Backend::Cpu, false);
  EXPECT_DOUBLE_EQ(slide.expected_rolling_speed, 5.0 / 7.0 * v0);
  EXPECT_NEAR(slide.halfway_speed, v0 - mu * kG * (v0 / (7.0 * mu * kG)), 1e-3 * v0);
  EXPECT_NEAR(slide.rolling_speed, 5.0 / 7.0 * v0, 1e-3 * v0);
  EXPECT_LT(slide.invariant_change, 1e-9);
  const SlideToRoll spin = slide_to_roll(Backend::Cpu, true);
  EXPECT_DOUBLE_EQ(spin.expected_rolling_speed, 2.0 / 7.0 * kR * omega0);
  EXPECT_NEAR(spin.halfway_speed, kR * omega0 / 7.0, 1e-3 * kR * omega0 / 7.0);
  EXPECT_NEAR(spin.rolling_speed, 2.0 / 7.0 * kR * omega0, 1e-3 * 2.0 / 7.0 * kR * omega0);
  EXPECT_LT(spin.invariant_change, 1e-9);
}

// The cylinder's surface moves with the drum: a grain started in rigid rotation with it
// keeps its angle (a wall velocity of zero leaves it 0.28 rad behind after a quarter
// revolution; tried in session 35).
TEST(Validation, GrainInRigidRotationWithTheDrumKeepsItsAngle) {
  EXPECT_LT(corotating_lag(Backend::Cpu), 1e-4);
}

TEST(Validation, BaseCaseCountAndTimeStepCriteria) {
  const std::vector<CaseResult> cases = base_case_checks(std::string(TUMBLER_SOURCE_DIR) + "/studies/base_case.json");
  ASSERT_EQ(cases.size(), 3u);  // N, dt_R, dt_H: a loop over none would pass
  for (const CaseResult& c : cases) {
    expect_case_within_tolerance(c.name, c.expected, c.measured, c.tolerance, c.relative, c.pass);
  }
}

// numerics.force_precision = "float": the contact kinematics and law in float, the state
// double. Float must meet the same closed forms and independent integrations as double,
// and agree with double to what float rounding allows. The binding rounding is a pair's
// overlap reach - |x_i - x_j| in float: half an ulp of 2R = 3 mm is 1.2e-10 m, which is
// 2e-5 of the peak overlap at the slowest impact here (5.5e-6 m at 0.05 m/s; the peak
// grows as v^0.8). F ~ delta^1.5 turns that into 3e-5 of the force near the peak, and the
// rebound speed integrates it over the contact: |e_float / e_double - 1| <= 1e-4 is three
// times that bound (measured: 1.7e-6 at 0.05 m/s). Wall contacts keep their geometry in
// double, so only the law's own rounding (float epsilon 6e-8, a few dozen operations)
// enters: 1e-6 there (measured: 2e-9). A float path with a wrong constant or a dropped
// term fails the closed forms (0.5 %, 2 %) long before these bounds.
TEST(Validation, FloatForcesMeetTheSameClosedFormsAsDouble) {
  for (double v : {0.05, 0.2, 1.0}) {
    SCOPED_TRACE(v);
    const double ref_pp = restitution_reference(kSpec.youngs_modulus, kSpec.poisson_ratio,
                                                kSpec.damping, 0.5 * kR, 0.5 * kM, v);
    const double ref_pw =
        restitution_reference(kSpec.youngs_modulus, kSpec.poisson_ratio, kSpec.damping, kR, kM, v);
    const double pp_d = restitution_particle_particle(Backend::Cpu, v, kSpec.damping, 1e-6);
    const double pp_f = restitution_particle_particle(Backend::Cpu, v, kSpec.damping, 1e-6,
                                                      ForcePrecision::Float);
    const double pw_d = restitution_particle_wall(Backend::Cpu, v, 1e-6);
    const double pw_f = restitution_particle_wall(Backend::Cpu, v, 1e-6, ForcePrecision::Float);
    EXPECT_NEAR(pp_f, ref_pp, 0.005 * ref_pp);
    EXPECT_NEAR(pw_f, ref_pw, 0.005 * ref_pw);
    EXPECT_NEAR(pp_f / pp_d, 1.0, 1e-4);
    EXPECT_NEAR(pw_f / pw_d, 1.0, 1e-6);
  }
  // The option really changes the arithmetic: the slowest pair impact, where the overlap
  // rounding is largest, does not come out bit-identical.
  EXPECT_NE(restitution_particle_particle(Backend::Cpu, 0.05, kSpec.damping, 1e-6),
            restitution_particle_particle(Backend::Cpu, 0.05, kSpec.damping, 1e-6,
                                          ForcePrecision::Float));

  const double rolling = 5.0 / 7.0 * (kSpec.rolling_friction / kR) * kG;
  EXPECT_NEAR(rolling_deceleration(Backend::Cpu, ForcePrecision::Float), rolling, 0.02 * rolling);
  const double th = 3.0 * kPi / 180.0;
  const double incline =
      5.0 / 7.0 * kG * (std::sin(th) - kSpec.rolling_friction / kR * std::cos(th));
  EXPECT_NEAR(incline_acceleration(Backend::Cpu, 3.0, 100000, nullptr, ForcePrecision::Float),
              incline, 0.02 * incline);
  double travel = 1.0;
  incline_acceleration(Backend::Cpu, 1.0, 100000, &travel, ForcePrecision::Float);
  EXPECT_LT(std::abs(travel), 1e-6);  // holds below the critical angle in float too
  const RestingSphere r = resting_sphere(Backend::Cpu, 100000, ForcePrecision::Float);
  EXPECT_LT(r.drift, 1e-9);
  EXPECT_NEAR(r.overlap, r.expected_overlap, 0.01 * r.expected_overlap);
}
