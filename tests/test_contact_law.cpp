// The contact law against its closed forms (SPEC §4), and the exact antisymmetry that
// lets both sides of a pair keep their own history.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "engine/physics/contact_kinematics.hpp"
#include "engine/physics/contact_law.hpp"
#include "engine/physics_setup.hpp"

using namespace engine;

namespace {
const ContactParams kBase = make_contact_params(2e7, 0.3, 0.3, 5e-5, 1e-5);
constexpr double kR = 0.0015;
}  // namespace

TEST(ContactLaw, HertzNormalForceFollowsThreeHalvesPower) {
  const double e = 2e7 / (1.0 - 0.09);
  const double rbar = 0.5 * kR;
  for (double delta : {1e-8, 1e-7, 1e-6, 1e-5, 4e-5}) {
    const double expected = 2.0 / 3.0 * e * std::sqrt(rbar) * std::pow(delta, 1.5);
    EXPECT_NEAR(normal_force(kBase, delta, rbar, 0.0), expected, 1e-12 * expected) << delta;
  }
  // Doubling the overlap multiplies the elastic force by 2^1.5.
  EXPECT_NEAR(normal_force(kBase, 2e-6, rbar, 0.0) / normal_force(kBase, 1e-6, rbar, 0.0),
              std::pow(2.0, 1.5), 1e-12);
}

// A grain on a wall of another material: Hertz's force for two elastic bodies,
// F = (4/3) E* sqrt(R) delta^1.5 with 1/E* = (1 - nu_1^2)/Y_1 + (1 - nu_2^2)/Y_2 (Johnson,
// Contact Mechanics, eq. 4.22; R_wall -> infinity), from the wall's parameters as the
// scene builds them (engine::wall_contact_params), at rest so that no damping enters. A
// particle-particle-only test cannot see the wall's modulus, which the law's E = Y/(1-nu^2)
// hides when both materials are the same.
TEST(ContactLaw, WallOfAnotherMaterialGivesHertzForTwoBodies) {
  ContactSpec grain, wall;
  grain.youngs_modulus = 5e6;
  grain.poisson_ratio = 0.25;
  wall.youngs_modulus = 2e9;
  wall.poisson_ratio = 0.4;
  wall.friction = 0.5;
  const ContactParams p = wall_contact_params(grain, wall);
  const double r = 1.5e-3, delta = 2e-6;
  ContactKinematics k;
  k.n = Vec3{0.0, 0.0, 1.0};
  k.overlap = delta;
  k.rbar = r;
  k.arm = r;
  k.inv_inertia_sum = 1.0;
  Vec3 history{};
  const ContactForce f = contact_force(p, k, 1e-6, history);
  const double e_star = 1.0 / ((1.0 - 0.25 * 0.25) / 5e6 + (1.0 - 0.4 * 0.4) / 2e9);
  const double hertz = 4.0 / 3.0 * e_star * std::sqrt(r) * std::pow(delta, 1.5);
  EXPECT_NEAR(f.force.z, hertz, 1e-12 * hertz);
  EXPECT_EQ(p.friction, 0.5);  // the wall's friction, not the grain's 0.3
  // Walls of the grains' own material: E* = Y / (2 (1 - nu^2)), so the law's (2/3) E form
  // takes E = 2 E* = Y / (1 - nu^2), the particle-particle modulus.
  const ContactParams same = wall_contact_params(grain, grain);
  EXPECT_NEAR(same.e_modulus, 5e6 / (1.0 - 0.0625), 1e-9 * same.e_modulus);
}

TEST(ContactLaw, DampingResistsApproachAndSeparation) {
  const double rbar = 0.5 * kR, delta = 1e-6;
  const double elastic = normal_force(kBase, delta, rbar, 0.0);
  // v.n < 0: approaching (n points from j to i); the damping adds to the repulsion.
  const double approaching = normal_force(kBase, delta, rbar, -0.01);
  const double separating = normal_force(kBase, delta, rbar, +0.01);
  const double e = 2e7 / 0.91;
  const double damping = 1e-5 * e * std::sqrt(rbar) * std::sqrt(delta) * 0.01;
  ASSERT_LT(damping, elastic);  // so that the separating force is not clipped
  EXPECT_NEAR(approaching - elastic, damping, 1e-9 * damping);
  EXPECT_NEAR(elastic - separating, damping, 1e-9 * damping);
}

TEST(ContactLaw, NormalForceIsClippedAtZero) {
  // Separating fast at a small overlap: the damped force would pull; it is zero instead.
  EXPECT_EQ(normal_force(kBase, 1e-9, 0.5 * kR, 10.0), 0.0);
  ContactKinematics k;
  k.n = {0, 0, 1};
  k.overlap = 1e-9;
  k.rbar = 0.5 * kR;
  k.arm = kR;
  k.v_rel = {0, 0, 10.0};
  k.inv_inertia_sum = 1.0;
  Vec3 hist{};
  const ContactForce f = contact_force(kBase, k, 1e-6, hist);
  EXPECT_EQ(f.force.z, 0.0);
  EXPECT_EQ(f.normal, 0.0);
}

TEST(ContactLaw, TangentialForceRisesPerFormulaAndSaturates) {
  const double delta = 2e-6, rbar = 0.5 * kR, dt = 1e-6, vt = 1e-2;
  ContactKinematics k;
  k.n = {0, 0, 1};
  k.overlap = delta;
  k.rbar = rbar;
  k.arm = kR;
  k.v_rel = {vt, 0, 0};
  k.inv_inertia_sum = 1.0;
  const double fn = normal_force(kBase, delta, rbar, 0.0);
  const double s_max = 0.3 * delta * (2.0 - 0.3) / (2.0 * (1.0 - 0.3));
  Vec3 hist{};
  bool saturated = false;
  for (int step = 1; step <= 400; ++step) {
    const ContactForce f = contact_force(kBase, k, dt, hist);
    const double s = std::min(step * vt * dt, s_max);
    const double expected = 0.3 * fn * (1.0 - std::pow(1.0 - s / s_max, 1.5));
    // The force opposes the slip (along -x) and follows the Mindlin-Deresiewicz curve.
    ASSERT_NEAR(-f.force.x, expected, 1e-9 * fn) << step;
    // Its torque about i's centre, r x F with r = -R_i n (the contact point below i):
    // (0, 0, -R) x (-expected, 0, 0) = (0, R expected, 0); no rolling torque (w_rel = 0).
    ASSERT_NEAR(f.torque.y, kR * expected, 1e-9 * kR * fn) << step;
    ASSERT_EQ(f.torque.x, 0.0) << step;
    ASSERT_EQ(f.torque.z, 0.0) << step;
    ASSERT_NEAR(hist.x, s, 1e-18) << step;
    if (step * vt * dt >= s_max) saturated = true;
  }
  ASSERT_TRUE(saturated);
  Vec3 h2 = hist;
  const ContactForce f = contact_force(kBase, k, dt, h2);
  EXPECT_NEAR(-f.force.x, 0.3 * fn, 1e-12 * fn);  // sliding: exactly mu_s |F_n|
  EXPECT_NEAR(norm(h2), s_max, 1e-18);            // history capped at delta_s_max
}

TEST(ContactLaw, HistoryTurnsOntoTheNewTangentPlaneKeepingItsLength) {
  const Vec3 hist{1e-6, 0, 0};
  const double a = 0.1;  // the normal tilts by 0.1 rad towards +x
  const Vec3 n{std::sin(a), 0, std::cos(a)};
  const Vec3 out = advance_tangential_history(hist, n, Vec3{}, 1e-6);
  EXPECT_NEAR(dot(out, n), 0.0, 1e-20);
  EXPECT_NEAR(norm(out), 1e-6, 1e-18);
  EXPECT_GT(out.x, 0.0);
}

TEST(ContactLaw, RollingTorqueOpposesRelativeRotationWithoutReversingIt) {
  ContactKinematics k;
  k.n = {0, 1, 0};
  k.overlap = 1e-6;
  k.rbar = kR;
  k.arm = kR;
  k.inv_inertia_sum = 1.0 / (0.4 * 3.5e-5 * kR * kR);
  const double fn = normal_force(kBase, k.overlap, k.rbar, 0.0);
  const double dt = 1e-6;
  // Fast relative rotation: full mu_r |F_n|, opposite to w_rel.
  k.w_rel = {10.0, 0, 0};
  Vec3 hist{};
  ContactForce f = contact_force(kBase, k, dt, hist);
  EXPECT_NEAR(f.torque.x, -5e-5 * fn, 1e-12 * fn);
  // Slow relative rotation: capped so that one step at most stops it.
  k.w_rel = {1e-9, 0, 0};
  hist = Vec3{};
  f = contact_force(kBase, k, dt, hist);
  const double dw = f.torque.x * dt * k.inv_inertia_sum;
  EXPECT_LT(f.torque.x, 0.0);
  EXPECT_LE(-dw, 1e-9 * (1 + 1e-12));
  EXPECT_NEAR(-dw, 1e-9, 1e-21);
}

// Evaluating a contact from either side gives exactly opposite forces and histories,
// step after step, for random states (bit for bit, so the copies never drift apart).
// In the precision Real of the contact arithmetic (numerics.force_precision): float too,
// where the "fine" fidelity level runs studies, since the kinematics round the same double
// differences on both sides (contact_kinematics.hpp).
template <class Real>
void expect_exact_antisymmetry() {
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const double inv_i = 1.0 / (0.4 * 3.5e-5 * kR * kR);
  const engine::ContactParamsT<Real> params = engine::contact_params_cast<Real>(kBase);
  const Real dt = static_cast<Real>(1e-6);
  int evaluated = 0;
  for (int trial = 0; trial < 200; ++trial) {
    ParticleState a{{0, 0, 0}, {u(rng) * 0.1, u(rng) * 0.1, u(rng) * 0.1},
                    {u(rng) * 50, u(rng) * 50, u(rng) * 50}, kR * (1 + 0.2 * u(rng)), inv_i, 1};
    const Vec3 dir{u(rng), u(rng), u(rng)};
    ParticleState b{(a.radius + kR * 0.98) * (1.0 / norm(dir)) * dir,
                    {u(rng) * 0.1, u(rng) * 0.1, u(rng) * 0.1},
                    {u(rng) * 50, u(rng) * 50, u(rng) * 50}, kR, 1.3 * inv_i, 2};
    engine::Vec3T<Real> hist_ab{}, hist_ba{};
    for (int step = 0; step < 50; ++step) {
      engine::ContactKinematicsT<Real> kab, kba;
      ASSERT_TRUE(pair_kinematics(a, b, kab));
      ASSERT_TRUE(pair_kinematics(b, a, kba));
      const auto fab = contact_force(params, kab, dt, hist_ab);
      const auto fba = contact_force(params, kba, dt, hist_ba);
      ASSERT_NE(fab.force.x, Real(0));  // a real contact, not two zeros
      ASSERT_EQ(fab.force.x, -fba.force.x);
      ASSERT_EQ(fab.force.y, -fba.force.y);
      ASSERT_EQ(fab.force.z, -fba.force.z);
      ASSERT_EQ(hist_ab.x, -hist_ba.x);
      ASSERT_EQ(hist_ab.y, -hist_ba.y);
      ASSERT_EQ(hist_ab.z, -hist_ba.z);
      ++evaluated;
      // Move the pair a little so the contact frame turns.
      a.x += 1e-6 * a.v;
      b.x += 1e-6 * b.v;
    }
  }
  EXPECT_EQ(evaluated, 200 * 50);
}

TEST(ContactLaw, PairEvaluationIsExactlyAntisymmetric) { expect_exact_antisymmetry<double>(); }
TEST(ContactLaw, PairEvaluationIsExactlyAntisymmetricInFloat) { expect_exact_antisymmetry<float>(); }

// SPEC §4 scales the tangential force by |F_n| including its damping term: on a contact
// that is closing (v.n < 0) and sliding, |F_s| = mu_s |F_n| with |F_n| = E sqrt(Rbar delta)
// ((2/3) delta - gamma_n v.n), not mu_s times the elastic part alone. The other tangential
// tests have v.n = 0, where the two are the same number.
TEST(ContactLaw, TangentialForceScalesWithTheDampedNormalForce) {
  const double delta = 2e-6, rbar = 0.5 * kR, dt = 1e-6;
  const double e = 2e7 / (1.0 - 0.09);
  const double vn = -0.05;  // approaching
  const double fn = e * std::sqrt(rbar * delta) * (2.0 / 3.0 * delta - 1e-5 * vn);
  const double elastic = 2.0 / 3.0 * e * std::sqrt(rbar) * std::pow(delta, 1.5);
  ASSERT_GT(fn, 1.3 * elastic);  // the damping is a third of the force here
  const double s_max = 0.3 * delta * (2.0 - 0.3) / (2.0 * (1.0 - 0.3));
  ContactKinematics k;
  k.n = {0, 0, 1};
  k.overlap = delta;
  k.rbar = rbar;
  k.arm = kR;
  k.inv_inertia_sum = 1.0;
  // Sliding from the first step: slip dt * v_t = 2 s_max.
  k.v_rel = {2.0 * s_max / dt, 0, vn};
  Vec3 hist{};
  ContactForce f = contact_force(kBase, k, dt, hist);
  EXPECT_NEAR(f.normal, fn, 1e-12 * fn);
  EXPECT_NEAR(-f.force.x, 0.3 * fn, 1e-12 * fn);
  // Sticking at s = s_max / 2: mu_s |F_n| (1 - (1/2)^1.5).
  k.v_rel = {0.5 * s_max / dt, 0, vn};
  hist = Vec3{};
  f = contact_force(kBase, k, dt, hist);
  EXPECT_NEAR(-f.force.x, 0.3 * fn * (1.0 - std::pow(0.5, 1.5)), 1e-9 * fn);
}
