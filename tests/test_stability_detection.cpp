// Run-time stability detection (issue 5). The per-grain leap-frog stability number
// (engine/physics/stability.hpp) against the closed-form bound of a linearised contact
// and against what the integration actually does; an unstable step caught within a
// bounded number of steps with exit-code-3 semantics (InstabilityError); steps of dt_H/10
// and 3 dt_H run clean, and why 3 dt_H does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "engine/cpu/cpu_simulation.hpp"
#include "engine/errors.hpp"
#include "engine/scene_file.hpp"
#include "study/scene_run.hpp"

using namespace engine;

namespace {
constexpr double kPi = 3.141592653589793;
constexpr double kR = 0.0015, kG = 9.81;

// The closed forms the fixtures below share. A still, unbaffled drum (R = 5 cm, L = 10 cm)
// large enough that the grains placed in it meet only what each case says.
Scene still_drum(std::int64_t grains) {
  Scene s;
  s.drum.radius = 0.05;
  s.drum.length = 0.10;
  s.drum.omega = 0.0;
  s.baffles.arrangement = Arrangement::None;
  s.baffles.plates.clear();
  s.particles.count = grains;
  return s;
}
double grain_mass(const Scene& s) { return s.particles.density * 4.0 / 3.0 * kPi * kR * kR * kR; }
// E = Y / (1 - nu^2) of the Hertz law F = (2/3) E sqrt(Rbar) delta^1.5.
double hertz_modulus(const ContactSpec& c) { return c.youngs_modulus / (1.0 - c.poisson_ratio * c.poisson_ratio); }
// The overlap at which that law carries `force`.
double hertz_static_overlap(double force, double e, double rbar) {
  return std::pow(force / ((2.0 / 3.0) * e * std::sqrt(rbar)), 2.0 / 3.0);
}
// Leap-frog with the lagging damping force c = gamma k resolves a mode k / m = lambda iff
// dt (dt + 2 gamma) lambda < 4: the positive root of dt^2 + 2 gamma dt - 4 / lambda = 0.
double leapfrog_critical_dt(double lambda, double gamma) {
  return -gamma + std::sqrt(gamma * gamma + 4.0 / lambda);
}

// One grain resting on the bottom of a still drum under gravity: a single Hertz contact
// with the cylinder, linearised about its static overlap delta_0.
struct RestingGrain {
  Scene scene;
  double mass, e_modulus, delta0, stiffness, critical_dt;
};

RestingGrain resting_grain() {
  RestingGrain g;
  g.scene = still_drum(1);
  Scene& s = g.scene;
  s.time.allow_unstable_dt = true;
  const ContactSpec& c = s.particle_particle;  // walls of the same material (base case)
  g.mass = grain_mass(s);
  g.e_modulus = hertz_modulus(c);
  // (2/3) E sqrt(R) delta0^1.5 = m g, and k = dF/d delta = E sqrt(R delta0).
  g.delta0 = hertz_static_overlap(g.mass * kG, g.e_modulus, kR);
  g.stiffness = g.e_modulus * std::sqrt(kR * g.delta0);
  g.critical_dt = leapfrog_critical_dt(g.stiffness / g.mass, c.damping);
  return g;
}

// Overlap with the cylinder of a grain centred at x.
double wall_overlap(const Scene& s, Vec3 x) {
  return kR - (s.drum.radius - std::sqrt(x.x * x.x + x.y * x.y));
}

// Places the grain at 1.01 delta_0 (a 1 % push into the wall) and runs `steps` steps,
// returning the largest |delta - delta_0| / delta_0 seen after the start.
double perturbation_growth(CpuSimulation& sim, const RestingGrain& g, int steps) {
  const double y = -g.scene.drum.radius + kR - 1.01 * g.delta0;
  sim.set_state({{0.0, y, 0.05}}, {{}}, {{}}, {kR});
  double largest = 0.0;
  for (int k = 0; k < steps; ++k) {
    sim.advance(1);
    const double d = wall_overlap(g.scene, sim.snapshot(false).position[0]);
    largest = std::max(largest, std::abs(d - g.delta0) / g.delta0);
  }
  return largest;
}
}  // namespace

// The bound is not the code's own number: it is the Jury condition of the leap-frog map
// of a linear spring-dashpot, evaluated with the Hertz closed forms. Below it the 1 %
// push stays bounded; above it (detector off) it grows until the contact opens; the engine's
// stability number equals the closed-form value; the detector stops the run above it at
// the first check. For this grain the bound is 34 dt_H (critical_dt = 4.3e-4 s): the
// Hertz criterion keeps that margin, which is why a few dt_H survive.
TEST(StabilityDetection, RestingGrainFollowsTheLeapfrogBound) {
  RestingGrain g = resting_grain();
  const double dt_h = time_step_criteria(g.scene).hertz;
  EXPECT_GT(g.critical_dt, 30.0 * dt_h);
  const double gamma = g.scene.particle_particle.damping;

  {  // 0.8 of the bound: stable, and the engine's number is the closed form's
    Scene s = g.scene;
    s.time.dt = 0.8 * g.critical_dt;
    CpuSimulation sim(s);
    // The closed form at 0.8 of the bound: dt (dt + 2 gamma) k / 4m, about 0.65 here.
    const double expected = s.time.dt * (s.time.dt + 2.0 * gamma) * g.stiffness / (4.0 * g.mass);
    // Bounded: leap-frog near its limit swings the position by up to 1/sqrt(1 - S) of the
    // push (1.45 % measured), but never grows; the unstable case below reaches 100 %.
    EXPECT_LT(perturbation_growth(sim, g, 150), 0.01 / std::sqrt(1.0 - expected));
    sim.advance(99 - sim.step_count() % 100);  // the record of the steps since the last check
    EXPECT_NEAR(sim.diagnostics().stability_number, expected, 0.01 * expected);
  }
  {  // 1.2 of the bound, detector off: the push grows until the grain leaves the wall
    Scene s = g.scene;
    s.time.dt = 1.2 * g.critical_dt;
    s.diagnostics.max_stability_number = 1e9;
    s.diagnostics.max_overlap_ratio = 1.0;
    CpuSimulation sim(s);
    EXPECT_GT(perturbation_growth(sim, g, 60), 1.0);  // |delta - delta0| > delta0
  }
  {  // 1.2 of the bound, detector on: stopped at the first check, naming the cause
    Scene s = g.scene;
    s.time.dt = 1.2 * g.critical_dt;
    CpuSimulation sim(s);
    sim.set_state({{0.0, -s.drum.radius + kR - g.delta0, 0.05}}, {{}}, {{}}, {kR});
    try {
      sim.advance(1000);
      FAIL() << "1.2 x the leap-frog bound was not detected";
    } catch (const InstabilityError& e) {
      EXPECT_EQ(e.cause(), "stiffness");
      EXPECT_LE(e.step(), s.diagnostics.check_interval);
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("unstable: stiffness at step ", 0), 0u) << what;
      EXPECT_NE(what.find("stability number"), std::string::npos) << what;
      EXPECT_NE(what.find("try dt <="), std::string::npos) << what;
    }
  }
}

namespace {
// Two equal grains in a still drum without gravity, far from every wall, meeting head-on
// at relative speed v with no damping: a single Hertz contact between two free bodies.
// Their relative motion has the reduced mass m/2, and energy conservation,
// (1/2)(m/2) v^2 = (4/15) E sqrt(Rbar) delta^2.5 with Rbar = R/2, gives the deepest
// overlap and with it the stiffest the contact gets, k = E sqrt(Rbar delta_max).
struct HeadOnPair {
  Scene scene;
  double mass, speed, stiffness_max;
};

HeadOnPair head_on_pair() {
  HeadOnPair g;
  g.scene = still_drum(2);
  Scene& s = g.scene;
  s.gravity[1] = 0.0;
  s.particle_particle.damping = 0.0;
  s.time.dt = 1e-6;
  s.diagnostics.check_interval = 1 << 30;  // one record of the whole collision
  g.mass = grain_mass(s);
  g.speed = 0.5;  // m/s
  const double e = hertz_modulus(s.particle_particle), rbar = 0.5 * kR;
  const double delta_max =
      std::pow(15.0 * (0.5 * g.mass) * g.speed * g.speed / (8.0 * e * std::sqrt(rbar)), 0.4);
  g.stiffness_max = e * std::sqrt(rbar * delta_max);
  return g;
}
}  // namespace

// The two-body mode is the pair's relative motion, whose mass is m/2: leap-frog resolves
// it only for dt^2 k / (m/2) < 4, so the number of either grain must be
// dt^2 k_max / (4 (m/2)) at the collision's deepest point (twice what a grain with its
// partner held still would give). Closed form above; the engine's record over the whole
// collision at a well-resolved step (the sampled deepest overlap is the true one to
// 1e-4 at 100 steps per collision).
TEST(StabilityDetection, ACollidingPairCountsItsReducedMass) {
  const HeadOnPair g = head_on_pair();
  CpuSimulation sim(g.scene);
  const double z = 0.05, gap = 1e-5;
  sim.set_state({{-kR - 0.5 * gap, 0.0, z}, {kR + 0.5 * gap, 0.0, z}},
                {{0.5 * g.speed, 0.0, 0.0}, {-0.5 * g.speed, 0.0, 0.0}}, {{}, {}}, {kR, kR});
  double largest = 0.0;
  bool touched = false, parted = false;
  for (int k = 0; k < 2000 && !parted; ++k) {
    sim.advance(1);
    const Snapshot snap = sim.snapshot(false);
    const bool touching = snap.position[1].x - snap.position[0].x < 2.0 * kR;
    touched = touched || touching;
    parted = touched && !touching;
    largest = std::max(largest, sim.diagnostics().stability_number);
  }
  ASSERT_TRUE(parted) << "the grains did not collide and part within 2000 steps";
  const double dt = g.scene.time.dt;
  const double expected = dt * dt * g.stiffness_max / (4.0 * 0.5 * g.mass);
  EXPECT_NEAR(largest, expected, 0.01 * expected);
}

namespace {
// A grain resting on a grain that rests on the bottom of a still drum (one vertical
// column, gravity along it): two Hertz contacts, the wall's carrying both weights
// ((2/3) E sqrt(R) d_w^1.5 = 2 m g) and the pair's one ((2/3) E sqrt(R/2) d_p^1.5 = m g),
// with tangent stiffnesses k_w = E sqrt(R d_w) and k_p = E sqrt(R/2 d_p). Linearised, the
// column is M x'' = -K x with M^-1 K = [[k_w + k_p, -k_p], [-k_p, k_p]] / m, whose largest
// eigenvalue is lambda = (k_w + 2 k_p + sqrt(k_w^2 + 4 k_p^2)) / 2m, 1.2x the lower
// grain's own sum (k_w + k_p) / m. Both contact types get the same damping time gamma, so
// the modes decouple and leap-frog is stable iff dt (dt + 2 gamma) lambda < 4.
struct Column {
  Scene scene;
  double mass, delta_wall, delta_pair, k_wall, k_pair, lambda, critical_dt;
};

Column column_of_two() {
  Column g;
  g.scene = still_drum(2);
  Scene& s = g.scene;
  s.time.allow_unstable_dt = true;
  s.particle_wall = s.particle_particle;  // one material, one damping time
  const ContactSpec& c = s.particle_particle;
  g.mass = grain_mass(s);
  const double e = hertz_modulus(c);
  g.delta_wall = hertz_static_overlap(2.0 * g.mass * kG, e, kR);
  g.delta_pair = hertz_static_overlap(g.mass * kG, e, 0.5 * kR);
  g.k_wall = e * std::sqrt(kR * g.delta_wall);
  g.k_pair = e * std::sqrt(0.5 * kR * g.delta_pair);
  g.lambda = (g.k_wall + 2.0 * g.k_pair + std::hypot(g.k_wall, 2.0 * g.k_pair)) / (2.0 * g.mass);
  g.critical_dt = leapfrog_critical_dt(g.lambda, c.damping);
  return g;
}

// Places the column at rest in its static overlaps with the upper grain pushed `push` x
// d_p further down, runs `steps` steps and returns the largest |d_p - d_p0| / d_p0.
double column_growth(CpuSimulation& sim, const Column& g, int steps, double push = 0.01) {
  const double y_low = -g.scene.drum.radius + kR - g.delta_wall;
  const double y_high = y_low + 2.0 * kR - (1.0 + push) * g.delta_pair;
  sim.set_state({{0.0, y_low, 0.05}, {0.0, y_high, 0.05}}, {{}, {}}, {{}, {}}, {kR, kR});
  double largest = 0.0;
  for (int k = 0; k < steps; ++k) {
    sim.advance(1);
    const Snapshot snap = sim.snapshot(false);
    const double d = 2.0 * kR - (snap.position[1].y - snap.position[0].y);
    largest = std::max(largest, std::abs(d - g.delta_pair) / g.delta_pair);
  }
  return largest;
}
}  // namespace

// The coupled column against its own eigenvalue bound (closed form above, not the code's
// number): below it (0.8) the push stays bounded and the run is not stopped; above it
// (1.2) the push grows until the contacts open (detector off) and the detector stops the
// run at the first check as "stiffness". The engine's number of the lower grain is the
// Gershgorin row (k_w + 2 k_p) / m, which bounds lambda from above (by 17 % here).
TEST(StabilityDetection, AColumnOfTwoGrainsFollowsItsEigenvalueBound) {
  const Column g = column_of_two();
  const double gamma = g.scene.particle_particle.damping;
  EXPECT_GT(g.lambda, 1.15 * (g.k_wall + g.k_pair) / g.mass);  // the coupling matters
  {  // 0.8 of the bound: bounded, not stopped, and the number is the Gershgorin row's
    Scene s = g.scene;
    s.time.dt = 0.8 * g.critical_dt;
    CpuSimulation sim(s);
    EXPECT_LT(column_growth(sim, g, 150), 0.1);
    sim.advance(99 - sim.step_count() % 100);  // the record of the steps since the last check
    const double row = s.time.dt * (s.time.dt + 2.0 * gamma) * (g.k_wall + 2.0 * g.k_pair) / (4.0 * g.mass);
    EXPECT_NEAR(sim.diagnostics().stability_number, row, 0.02 * row);
    EXPECT_LT(sim.diagnostics().stability_number, 1.0);
    EXPECT_NO_THROW(sim.advance(300));
  }
  {  // 1.2 of the bound, detector off: the push grows until the column comes apart, or
     // until the kinetic energy passes what the column can hold (the energy check)
    Scene s = g.scene;
    s.time.dt = 1.2 * g.critical_dt;
    s.diagnostics.max_stability_number = 1e9;
    s.diagnostics.max_overlap_ratio = 1.0;
    CpuSimulation sim(s);
    try {
      EXPECT_GT(column_growth(sim, g, 100), 1.0);
    } catch (const InstabilityError& e) {
      EXPECT_EQ(e.cause(), "energy growth") << e.what();
    }
  }
  {  // 1.05 of the bound, detector on, no push: stopped as "stiffness" at the first check,
     // a check every 10 steps, before the mode has grown from rounding (1.9x a step: to
     // 1e-13 of the overlap by step 10), from the static contacts' number alone (S = 1.29
     // here; counting the pair once, as before 2026-12-16, gave 0.93: the column ran on
     // until its blow-up stiffened the contacts)
    Scene s = g.scene;
    s.time.dt = 1.05 * g.critical_dt;
    s.diagnostics.check_interval = 10;
    CpuSimulation sim(s);
    try {
      column_growth(sim, g, 1000, 0.0);
      FAIL() << "1.05 x the column's leap-frog bound was not detected";
    } catch (const InstabilityError& e) {
      EXPECT_EQ(e.cause(), "stiffness") << e.what();
      EXPECT_LE(e.step(), 10);
    }
  }
  {  // 1.2 of the bound, detector on, no push (the mode grows from rounding, 3.5x a
     // step): stopped at the first check, naming the cause
    Scene s = g.scene;
    s.time.dt = 1.2 * g.critical_dt;
    CpuSimulation sim(s);
    try {
      column_growth(sim, g, 1000, 0.0);
      FAIL() << "1.2 x the column's leap-frog bound was not detected";
    } catch (const InstabilityError& e) {
      EXPECT_EQ(e.cause(), "stiffness");
      EXPECT_LE(e.step(), s.diagnostics.check_interval);
    }
  }
}

namespace {
// The stability-map scene (tests/scenes/tiny_baffled.json: 221 grains of 3 mm, 4
// alternate baffles) at Y = 2e6 Pa and dt = factor x dt_H; the lattice falls from rest.
Scene tiny_baffled(double factor) {
  Scene s = read_scene_file(std::string(TUMBLER_SOURCE_DIR) + "/tests/scenes/tiny_baffled.json");
  s.particle_particle.youngs_modulus = s.particle_wall.youngs_modulus = 2e6;
  s.time.allow_unstable_dt = true;
  s.time.dt = factor * time_step_criteria(s).hertz;
  return s;
}

struct Outcome {
  bool caught = false;
  long long step = 0;
  std::string cause;
  double largest_stability_number = 0.0;  // over the checks survived
};

// Settles `seconds` with the drum at rest (the lattice's fall and landing is the stiffest
// moment), then turns the drum for as long again.
Outcome run_for(const Scene& s, double seconds) {
  CpuSimulation sim(s);
  Outcome o;
  const long long half = std::llround(seconds / s.time.dt);
  const int every = s.diagnostics.check_interval;
  try {
    for (long long k = 0; k < 2 * half; k += every) {
      if (k >= half && sim.omega() == 0.0) sim.start_mixing();
      sim.advance(every - 1);
      o.largest_stability_number = std::max(o.largest_stability_number, sim.diagnostics().stability_number);
      sim.advance(1);
    }
  } catch (const InstabilityError& e) {
    o.caught = true;
    o.step = e.step();
    o.cause = e.cause();
  }
  return o;
}
}  // namespace

// Measured on this scene (docs/speed_accuracy.md): up to 4 dt_H it survives (stability
// number <= 0.79), from 5 dt_H it is caught. 12 dt_H is past that boundary with margin:
// caught within the landing of the lattice, i.e. before 60 ms of simulated time (the
// fall from the top of the lattice takes about 50 ms), and no later than the overlap
// check alone would have caught the blow-up.
TEST(StabilityDetection, TwelveHertzStepsAreCaughtWithinTheLanding) {
  const Scene s = tiny_baffled(12.0);
  const Outcome with = run_for(s, 0.1);
  ASSERT_TRUE(with.caught);
  const long long bound = std::llround(0.06 / s.time.dt);  // 60 ms: 125 steps here
  EXPECT_LE(with.step, bound);
  EXPECT_TRUE(with.cause == "stiffness" || with.cause == "overlap") << with.cause;
  Scene blind = s;
  blind.diagnostics.max_stability_number = 1e9;  // only NaN / overlap / energy / escape
  const Outcome without = run_for(blind, 0.1);
  ASSERT_TRUE(without.caught);
  EXPECT_LE(with.step, without.step);
}

// dt_H / 10 and 3 dt_H run clean through the landing and a turn of the drum; 3 dt_H
// survives because its stability number stays below the criterion's 1 (it measured 0.45
// over 0.4 s, docs/speed_accuracy.md; dt_H is a Hertz estimate with a safety factor of 0.1,
// the grains' actual contacts are softer than its 0.1 R overlap). The number is
// dt (dt + 2 gamma_n) sum k / 4m (engine/scene.hpp): here dt_H is about 4e-5 s and gamma_n
// 1e-5 s, so at a tenth of dt_H the factor dt (dt + 2 gamma_n) is 1/175 of that at 3 dt_H,
// and with contacts of about the same stiffness the number stays below 1/175 of what 3 dt_H
// may reach without being caught (0.01 leaves room for the stiffer contacts of another
// trajectory).
TEST(StabilityDetection, TenthAndThreeHertzStepsRunClean) {
  const Outcome tenth = run_for(tiny_baffled(0.1), 0.1);
  EXPECT_FALSE(tenth.caught) << tenth.cause << " at step " << tenth.step;
  EXPECT_LT(tenth.largest_stability_number, 0.01);
  const Outcome three = run_for(tiny_baffled(3.0), 0.1);
  // Not caught is the number below the criterion's 1 at every check (its largest sample is
  // that record, so a separate "< 1" would follow from this line and could not fail).
  EXPECT_FALSE(three.caught) << three.cause << " at step " << three.step;
  EXPECT_GT(three.largest_stability_number, 0.0);  // contacts were there to measure
  // The two runs' numbers scale as dt (dt + 2 gamma_n) for contacts of about the same
  // stiffness: 1/175 from 3 dt_H to dt_H / 10; a factor 5 either way for other contacts.
  EXPECT_LT(tenth.largest_stability_number, three.largest_stability_number / 35.0);
}

// A run never samples (nor reports Ok or Censored) from a state that failed a check
// since the engine last looked. Here neither the periodic check (check_interval longer
// than the run) nor the CPU backend's check before a neighbour-list rebuild (a skin of
// 10 m: no rebuild is ever due) comes, and the criterion is made to fail on a sound state
// (a stability-number limit of 1e-9, which any contact exceeds): the run must still end
// Unstable, at the first sample after the lattice has landed, with no Lacey value. (A real
// blow-up on the CPU always moves some grain past half the skin first; on the device no
// rebuild checks, so the sample check is what stops a blow-up between two periodic checks.)
TEST(StabilityDetection, ARunNeverSamplesAnUncheckedState) {
  Scene s = tiny_baffled(1.0);
  s.diagnostics.check_interval = 1 << 30;
  s.diagnostics.max_stability_number = 1e-9;
  s.neighbours.skin = 10.0;  // m
  s.settling.min_time = 0.05;
  s.settling.max_time = 0.1;
  s.time.t_max = 0.2;
  const study::RunResult r = study::run_scene(s, {});
  EXPECT_EQ(r.status, study::RunStatus::Unstable) << r.message;
  EXPECT_EQ(r.message.rfind("unstable: stiffness", 0), 0u) << r.message;
  EXPECT_TRUE(r.curve.index.empty());  // caught at the first sample, before it was taken
}

// Not a test: the measurement behind docs/speed_accuracy.md's "Measured boundary" table
// (the stability-map scene at three moduli and steps around the boundary: the largest
// stability number over the checks survived in 0.2 s of landing and 0.2 s of turning, and
// what stopped the run, with and without the stiffness check). Run it with
//   physics_tests --gtest_also_run_disabled_tests --gtest_filter='*MeasureTheBoundary'
TEST(StabilityDetection, DISABLED_MeasureTheBoundary) {
  for (const double y : {2e7, 5e6, 2e6}) {
    for (const double factor : {3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 8.5, 9.0, 10.0}) {
      Scene s = tiny_baffled(1.0);
      s.particle_particle.youngs_modulus = s.particle_wall.youngs_modulus = y;
      s.time.dt = factor * time_step_criteria(s).hertz;
      const Outcome with = run_for(s, 0.2);
      Scene blind = s;
      blind.diagnostics.max_stability_number = 1e9;
      const Outcome without = run_for(blind, 0.2);
      std::printf("Y %.0e  %4.1f dt_H: largest S %.3f, %s; without the stiffness check: %s (largest S %.3f)\n", y,
                  factor, with.largest_stability_number,
                  with.caught ? (with.cause + " at step " + std::to_string(with.step)).c_str() : "survives",
                  without.caught ? (without.cause + " at step " + std::to_string(without.step)).c_str()
                                 : "survives",
                  without.largest_stability_number);
    }
  }
}

// Each run-time check stops the run naming its own cause (SPEC §8), and none of them
// fires on a state the others should catch: two grains at rest in the still drum's
// centre, pressed together by 6 % of d (the overlap limit is 5 %), by 30 % with the
// overlap check off (the Hertz energy they release, (4/15) E sqrt(Rbar) delta^2.5 = 3.9e-3 J,
// is 5.6 times the blow-up budget of 10 x (m g 2R per grain) = 6.9e-4 J), one grain with
// a NaN velocity, and one flying out through the cylinder at 300 m/s (its kinetic energy,
// part of the budget, is no blow-up; the wall's Hertz energy at a full diameter of
// overlap, (4/15) E sqrt(R) d^2.5 = 3e-2 J, cannot stop its 1.6 J). Every number here is
// well below the stiffness limit: dt (dt + 2 gamma) 2k / 4m < 0.01 for these contacts.
TEST(StabilityDetection, EachCheckNamesItsOwnCause) {
  const Scene base = still_drum(2);
  const double d = 2.0 * kR, zc = 0.5 * base.drum.length;
  auto stops_with = [&](const Scene& s, const std::vector<Vec3>& x, const std::vector<Vec3>& v) {
    CpuSimulation sim(s);
    std::vector<double> radius(x.size(), kR);
    sim.set_state(x, v, std::vector<Vec3>(x.size()), radius);
    try {
      sim.advance(s.diagnostics.check_interval);
    } catch (const InstabilityError& e) {
      // at the first check (the CPU backend checks before a neighbour rebuild too)
      EXPECT_LE(e.step(), s.diagnostics.check_interval);
      return e.cause();
    }
    return std::string("none");
  };
  auto pair_at = [&](double overlap) {
    const double half = 0.5 * (d - overlap);
    return std::vector<Vec3>{{-half, 0.0, zc}, {half, 0.0, zc}};
  };
  const std::vector<Vec3> still(2);
  EXPECT_EQ(stops_with(base, pair_at(0.04 * d), still), "none");  // below every limit
  EXPECT_EQ(stops_with(base, pair_at(0.06 * d), still), "overlap");
  {
    Scene s = base;
    s.diagnostics.max_overlap_ratio = 1.0;
    const double e = hertz_modulus(s.particle_particle), rbar = 0.5 * kR, delta = 0.3 * d;
    const double released = 4.0 / 15.0 * e * std::sqrt(rbar) * std::pow(delta, 2.5);
    const double budget = 10.0 * 2.0 * grain_mass(s) * kG * 2.0 * s.drum.radius;
    ASSERT_GT(released, 5.0 * budget);  // the premise of the case
    EXPECT_EQ(stops_with(s, pair_at(delta), still), "energy growth");
  }
  {
    Scene s = still_drum(1);
    EXPECT_EQ(stops_with(s, {{0.0, 0.0, zc}}, {{std::nan(""), 0.0, 0.0}}), "NaN");
    s.diagnostics.max_overlap_ratio = 1e9;  // it passes through the wall
    EXPECT_EQ(stops_with(s, {{s.drum.radius - 2.0 * d, 0.0, zc}}, {{300.0, 0.0, 0.0}}), "escape");
  }
}
