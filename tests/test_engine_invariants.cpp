// Invariants of the CPU engine that follow from the physics and the gather formulation:
// exact action = reaction and agreeing history copies, momentum and angular momentum (with
// the one defect the law's contact arm makes), results
// independent of rebuild frequency, particle order and thread count, seeded determinism,
// and run-time instability detection.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "engine/backends.hpp"
#include "engine/cpu/cpu_simulation.hpp"
#include "engine/errors.hpp"
#include "engine/scene_file.hpp"

using namespace engine;

namespace {
constexpr double kR = 0.0015;

Scene free_space(int count) {
  Scene s;
  s.drum.radius = 0.5;
  s.drum.length = 0.5;
  s.drum.omega = 0.0;
  s.baffles.arrangement = Arrangement::None;
  s.baffles.plates.clear();
  s.particles.count = count;
  s.gravity[1] = 0.0;
  s.neighbours.reorder_every = 0;
  return s;
}

// A small baffled drum (about 600 particles) with softened grains (Y = 5e6 Pa, dt_H =
// 2.5e-5 s) and a coarse step.
Scene small_drum() {
  nlohmann::json j = {
      {"name", "invariants"},
      {"drum", {{"radius", 0.02}, {"length", 0.03}, {"rpm", 60}}},
      {"baffles", {{"arrangement", "alternate"}, {"count", 4}, {"length_ratio", 0.75},
                   {"width_ratio", 0.5}}},
      {"particles", {{"diameter", 0.003}, {"fill", 0.35}, {"youngs_modulus", 5e6}}},
      {"time", {{"dt", 1e-5}}},
  };
  return scene_from_json(j, "small_drum");
}

std::map<std::uint32_t, Vec3> positions_by_id(const Simulation& sim) {
  const Snapshot s = sim.snapshot(false);
  std::map<std::uint32_t, Vec3> out;
  for (std::size_t i = 0; i < s.id.size(); ++i) out[s.id[i]] = s.position[i];
  return out;
}

// A 6 x 6 x 6 block of spheres in the middle of a big empty drum (far from every wall),
// thrown together with random velocities and spins drawn from `seed`.
void throw_block(CpuSimulation& sim, std::uint64_t seed) {
  std::vector<Vec3> x, v, w;
  std::uint64_t state = seed;
  auto next = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) * 0x1.0p-53 - 0.5;
  };
  for (int i = 0; i < 6; ++i) {
    for (int j = 0; j < 6; ++j) {
      for (int k = 0; k < 6; ++k) {
        x.push_back(Vec3{(i - 2.5) * 2.05 * kR, (j - 2.5) * 2.05 * kR, 0.25 + (k - 2.5) * 2.05 * kR});
        v.push_back(Vec3{0.2 * next(), 0.2 * next(), 0.2 * next()});
        w.push_back(Vec3{100 * next(), 100 * next(), 100 * next()});
      }
    }
  }
  sim.set_state(x, v, w, std::vector<double>(x.size(), kR));
}

void run_protocol(Simulation& sim) {
  sim.advance(2000);  // the lattice falls and collides
  sim.start_mixing();
  sim.advance(2000);  // the drum turns and the baffles lift
}

void expect_identical(const std::map<std::uint32_t, Vec3>& a, const std::map<std::uint32_t, Vec3>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [id, x] : a) {
    const Vec3 y = b.at(id);
    ASSERT_EQ(x.x, y.x) << "particle " << id;
    ASSERT_EQ(x.y, y.y) << "particle " << id;
    ASSERT_EQ(x.z, y.z) << "particle " << id;
  }
}
}  // namespace

// Through a long oblique, spinning contact: F_01 = -F_10 and the two history copies are
// exact negatives at every step.
TEST(EngineInvariants, ActionEqualsReactionAndHistoryCopiesAgree) {
  CpuSimulation sim(free_space(2));
  const double z = 0.25, gap = 0.02 * kR;
  sim.set_state({{-kR - gap, 0, z}, {kR + gap, 0.3 * kR, z}},
                {{0.005, 0.04, 0.0}, {-0.005, -0.04, 0.01}}, {{0, 0, 30.0}, {10.0, -5.0, 0}},
                {kR, kR});
  int steps_in_contact = 0;
  for (int step = 0; step < 20000; ++step) {
    sim.advance(1);
    const auto& f = sim.last_force();
    const NeighbourList& nl = sim.neighbours();
    if (f[0].x == 0.0 && f[0].y == 0.0 && f[0].z == 0.0) continue;
    ++steps_in_contact;
    ASSERT_EQ(f[0].x, -f[1].x);
    ASSERT_EQ(f[0].y, -f[1].y);
    ASSERT_EQ(f[0].z, -f[1].z);
    ASSERT_EQ(nl.count(0), 1);
    ASSERT_EQ(nl.count(1), 1);
    const Vec3 h0 = nl.history_row(0)[0], h1 = nl.history_row(1)[0];
    ASSERT_EQ(h0.x, -h1.x);
    ASSERT_EQ(h0.y, -h1.y);
    ASSERT_EQ(h0.z, -h1.z);
  }
  EXPECT_GT(steps_in_contact, 100);  // it really was a long contact
}

// Unequal spheres (R = 1.5 and 1.0 mm), undamped, head on at 0.2 m/s in free space:
// the collision Hertz's theory gives for the reduced radius R* = R1 R2 / (R1 + R2) and
// mass m* = m1 m2 / (m1 + m2) (Johnson, Contact Mechanics, eqs. 11.23-11.24, with his
// E* = E / 2 for F = (2/3) E sqrt(R*) delta^1.5, two grains of one material): the largest
// overlap delta* = (15 m* V^2 / (16 E* sqrt(R*)))^(2/5) and the contact time 2.94 delta* / V
// (2.9432 to more places), and the elastic exchange of velocities with momentum kept.
TEST(EngineInvariants, UnequalSpheresCollideAsHertzSays) {
  Scene s = free_space(2);
  s.particle_particle.damping = 0.0;
  s.particle_wall.damping = 0.0;
  s.time.dt = 1e-7;
  CpuSimulation sim(s);
  const double r1 = 1.5e-3, r2 = 1.0e-3, v = 0.1, pi = 3.141592653589793;
  const double m1 = s.particles.density * 4.0 / 3.0 * pi * r1 * r1 * r1;
  const double m2 = s.particles.density * 4.0 / 3.0 * pi * r2 * r2 * r2;
  const double gap = 1e-6;
  sim.set_state({{-r1 - 0.5 * gap, 0.0, 0.25}, {r2 + 0.5 * gap, 0.0, 0.25}}, {{v, 0.0, 0.0}, {-v, 0.0, 0.0}}, {{}, {}},
                {r1, r2});
  const double m_star = m1 * m2 / (m1 + m2), r_star = r1 * r2 / (r1 + r2), rel = 2.0 * v;
  const double nu = s.particle_particle.poisson_ratio;
  const double e_star = 0.5 * s.particle_particle.youngs_modulus / (1.0 - nu * nu);
  const double delta_star = std::pow(15.0 * m_star * rel * rel / (16.0 * e_star * std::sqrt(r_star)), 0.4);
  const double t_contact = 2.9432 * delta_star / rel;
  double largest = 0.0;
  long long touching = 0;
  for (int k = 0; k < 2 * std::lround(t_contact / s.time.dt) + 100; ++k) {
    sim.advance(1);
    const Snapshot sn = sim.snapshot(false);
    const double overlap = r1 + r2 - (sn.position[1].x - sn.position[0].x);
    largest = std::max(largest, overlap);
    if (overlap > 0.0) ++touching;
  }
  EXPECT_NEAR(largest, delta_star, 0.005 * delta_star);
  EXPECT_NEAR(touching * s.time.dt, t_contact, 0.01 * t_contact);
  const Snapshot after = sim.snapshot(true);
  const double u1 = after.velocity[0].x, u2 = after.velocity[1].x;
  EXPECT_NEAR(m1 * u1 + m2 * u2, m1 * v - m2 * v, 1e-12 * m1 * v);  // momentum
  EXPECT_NEAR(u1, ((m1 - m2) * v - 2.0 * m2 * v) / (m1 + m2), 1e-4 * v);  // elastic exchange
  EXPECT_NEAR(u2, (2.0 * m1 * v - (m2 - m1) * v) / (m1 + m2), 1e-4 * v);
}

// In both contact precisions: the float forces of the "fine" fidelity level are exactly
// antisymmetric too (test_contact_law), so they conserve momentum as tightly.
TEST(EngineInvariants, CollisionsInFreeSpaceConserveMomentum) {
  for (const ForcePrecision precision : {ForcePrecision::Double, ForcePrecision::Float}) {
    SCOPED_TRACE(engine::to_string(precision));
    Scene scene = free_space(216);
    scene.numerics.force_precision = precision;
    CpuSimulation sim(scene);
    throw_block(sim, 12345);
    auto momentum = [&] {
      const Snapshot sn = sim.snapshot(true);
      Vec3 p{};
      for (const Vec3& vi : sn.velocity) p += vi;  // equal masses
      return p;
    };
    const Vec3 p0 = momentum();
    sim.advance(5000);
    const Vec3 p1 = momentum();
    const Diagnostics d = sim.diagnostics();
    EXPECT_GT(d.rebuilds, 1);
    EXPECT_GT(d.contacts, 5);  // the block is still colliding
    EXPECT_NEAR(p1.x, p0.x, 1e-12);
    EXPECT_NEAR(p1.y, p0.y, 1e-12);
    EXPECT_NEAR(p1.z, p0.z, 1e-12);
  }
}

TEST(EngineInvariants, ResultsIndependentOfRebuildFrequencyAndParticleOrder) {
  Scene on_demand = small_drum();
  on_demand.neighbours.rebuild_every = 0;
  on_demand.neighbours.reorder_every = 0;
  Scene every_step = on_demand;
  every_step.neighbours.rebuild_every = 1;
  every_step.neighbours.reorder_every = 1;  // and re-sorted in memory at every rebuild
  CpuSimulation a(on_demand), b(every_step);
  run_protocol(a);
  run_protocol(b);
  EXPECT_GT(b.diagnostics().rebuilds, 3900);
  EXPECT_LT(a.diagnostics().rebuilds, 400);
  expect_identical(positions_by_id(a), positions_by_id(b));
}

// A run continued from its saved state (Simulation::state / restore, the engine's half of
// a checkpoint) is the run that was never interrupted, bit for bit: positions, velocities
// and spins by id, the clock and the drum angle. The saved run reorders its particles at
// every rebuild and rebuilds on displacement, so the continuation (index = id, a fresh list
// at the restore) shares neither its array order nor its rebuild steps; that only the
// contact history, the previous step's contact counts and the clock carry the state is
// what this checks. A state of another size is refused.
TEST(EngineInvariants, ContinuingFromASavedStateIsTheUninterruptedRun) {
  Scene s = small_drum();
  s.neighbours.reorder_every = 1;
  s.neighbours.skin = s.particles.diameter / 20.0;  // rebuilds every few dozen steps
  CpuSimulation straight(s), first(s);
  for (CpuSimulation* sim : {&straight, &first}) {
    sim->advance(2000);
    sim->start_mixing();
    sim->advance(1500);
  }
  const EngineState saved = first.state();
  EXPECT_FALSE(saved.pairs.empty());  // the bed is in contact: histories travel
  EXPECT_FALSE(saved.walls.empty());
  EXPECT_EQ(saved.contacts.size(), saved.position.size());
  straight.advance(2500);
  CpuSimulation resumed(s);
  resumed.restore(saved);
  resumed.advance(2500);
  EXPECT_GT(straight.diagnostics().rebuilds - saved.rebuilds, 5);
  const Snapshot a = straight.snapshot(true), b = resumed.snapshot(true);
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.time, b.time);
  EXPECT_EQ(a.drum_angle, b.drum_angle);
  const EngineState sa = straight.state(), sb = resumed.state();
  ASSERT_EQ(sa.position.size(), sb.position.size());
  for (std::size_t i = 0; i < sa.position.size(); ++i) {
    ASSERT_EQ(sa.position[i].x, sb.position[i].x) << "particle " << i;
    ASSERT_EQ(sa.position[i].y, sb.position[i].y) << "particle " << i;
    ASSERT_EQ(sa.position[i].z, sb.position[i].z) << "particle " << i;
    ASSERT_EQ(sa.velocity[i].x, sb.velocity[i].x) << "particle " << i;
    ASSERT_EQ(sa.velocity[i].y, sb.velocity[i].y) << "particle " << i;
    ASSERT_EQ(sa.velocity[i].z, sb.velocity[i].z) << "particle " << i;
    ASSERT_EQ(sa.angular_velocity[i].x, sb.angular_velocity[i].x) << "particle " << i;
    ASSERT_EQ(sa.angular_velocity[i].y, sb.angular_velocity[i].y) << "particle " << i;
    ASSERT_EQ(sa.angular_velocity[i].z, sb.angular_velocity[i].z) << "particle " << i;
    ASSERT_EQ(sa.species[i], sb.species[i]) << "particle " << i;
  }

  // Without the history the continuation is another run: the test can tell.
  EngineState forgetful = saved;
  forgetful.pairs.clear();
  forgetful.walls.clear();
  CpuSimulation amnesic(s);
  amnesic.restore(forgetful);
  amnesic.advance(2500);
  const EngineState sc = amnesic.state();
  bool differs = false;
  for (std::size_t i = 0; i < sa.position.size() && !differs; ++i) differs = sa.position[i].x != sc.position[i].x;
  EXPECT_TRUE(differs);

  EngineState wrong = saved;
  wrong.position.pop_back();
  EXPECT_THROW(resumed.restore(wrong), std::invalid_argument);
}

TEST(EngineInvariants, ResultsIndependentOfThreadCount) {
  const Scene s = small_drum();
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  CpuSimulation a(s);
  run_protocol(a);
  omp_set_num_threads(std::max(2, threads));
  CpuSimulation b(s);
  run_protocol(b);
  omp_set_num_threads(threads);
  expect_identical(positions_by_id(a), positions_by_id(b));
}

TEST(EngineInvariants, SameSeedSameRunOtherSeedOtherRun) {
  Scene s = small_drum();
  CpuSimulation a(s), b(s);
  a.advance(500);
  b.advance(500);
  expect_identical(positions_by_id(a), positions_by_id(b));
  s.seed = 2;
  CpuSimulation c(s);
  c.advance(500);
  EXPECT_NE(positions_by_id(a).at(0).x, positions_by_id(c).at(0).x);
}

TEST(EngineInvariants, SettledBedIsAtRestInsideTheDrumAndSplitsAxially) {
  Scene s = small_drum();
  s.settling.velocity = 0.02;  // a few rattlers on the curved wall take long to stop
  s.settling.max_time = 0.5;
  CpuSimulation sim(s);
  const SettleReport r = sim.settle();
  EXPECT_TRUE(r.reached_rest);
  // At rest by the particles' own velocities, not the engine's figure (which is the
  // settle loop's own stop condition): translational kinetic energy per particle from the
  // snapshot, every grain of mass rho (4/3) pi R^3.
  const double m = 2500.0 * 4.0 / 3.0 * 3.141592653589793 * kR * kR * kR;
  const Snapshot rest = sim.snapshot(true);
  ASSERT_EQ(rest.velocity.size(), rest.position.size());
  double ke = 0.0;
  for (const Vec3& v : rest.velocity) ke += 0.5 * m * (v.x * v.x + v.y * v.y + v.z * v.z);
  EXPECT_LT(ke / static_cast<double>(rest.velocity.size()), 0.5 * m * s.settling.velocity * s.settling.velocity);
  // Inside the drum by the positions themselves (axis along z through x = y = 0, caps at
  // z = 0 and L), with 5 % of a diameter for the contacts' overlap, not the engine's own
  // escape counter.
  const double slack = 0.05 * 2.0 * kR;
  for (const Vec3& x : rest.position) {
    EXPECT_LE(std::hypot(x.x, x.y), s.drum.radius - kR + slack);
    EXPECT_GE(x.z, kR - slack);
    EXPECT_LE(x.z, s.drum.length - kR + slack);
  }
  sim.start_mixing();
  const Snapshot snap = sim.snapshot(false);
  for (std::size_t i = 0; i < snap.species.size(); ++i) {
    ASSERT_EQ(snap.species[i], snap.position[i].z < 0.5 * s.drum.length ? 0 : 1);
  }
  EXPECT_EQ(sim.time(), 0.0);
  EXPECT_EQ(sim.omega(), s.drum.omega);
}

// A step far past the leap-frog limit of the stiffest contacts (25 dt_H: the Hertz
// criterion keeps a safety factor of about 10 below that limit, so 3 dt_H still runs for
// small loads) is caught by the run-time checks within a bounded number of steps (by the
// first check after the lattice has landed: a fall of at most the drum's diameter takes
// sqrt(2 * 2R / g)), with a message that names the cause and a step to try; dt_H / 10
// runs clean.
TEST(EngineInvariants, UnstableTimeStepIsDetectedStableOneIsNot) {
  Scene s = small_drum();
  const double dt_h = time_step_criteria(s).hertz;
  s.time.allow_unstable_dt = true;
  s.time.dt = 25.0 * dt_h;
  double suggested = 0.0;
  {
    CpuSimulation sim(s);
    try {
      sim.advance(20000);
      FAIL() << "dt = 25 dt_H was not detected";
    } catch (const InstabilityError& e) {
      const double landing = std::sqrt(2.0 * 2.0 * s.drum.radius / 9.81);
      EXPECT_LE(e.step(), std::llround(landing / s.time.dt) + s.diagnostics.check_interval);
      EXPECT_NE(std::string(e.what()).find("try dt <="), std::string::npos);
      suggested = e.suggested_dt();
    }
  }
  // The step the message suggests is one that runs: through the landing that the 25 dt_H
  // run did not survive, with a fifth of its time to spare (about 8,500 steps of dt_H / 2).
  ASSERT_GT(suggested, 0.0);
  s.time.dt = suggested;
  {
    CpuSimulation sim(s);
    const double landing = std::sqrt(2.0 * 2.0 * s.drum.radius / 9.81);
    EXPECT_NO_THROW(sim.advance(std::llround(1.2 * landing / suggested))) << "the suggested dt = " << suggested;
  }
  s.time.dt = dt_h / 10.0;
  CpuSimulation sim(s);
  EXPECT_NO_THROW(sim.advance(20000));
}

// SPEC §4: the rolling torque must never reverse the relative rotation in one step, also
// when several contacts act on the same spin (each takes a share of the cap). Rolling
// friction alone (mu_s = 0): the spin may only shrink and never change sign. It must also
// shrink: a law without rolling torque would keep the spin and pass the first two checks.
namespace {
void expect_spin_decays_without_reversal(CpuSimulation& sim, std::size_t index, Vec3 w0) {
  double last = norm(w0);
  for (int step = 0; step < 30; ++step) {
    sim.advance(1);
    const Vec3 w = sim.snapshot(true).angular_velocity[index];
    ASSERT_GE(dot(w, w0), 0.0) << "reversed at step " << step;
    ASSERT_LE(norm(w), last * (1 + 1e-12)) << "grew at step " << step;
    last = norm(w);
  }
  EXPECT_LT(last, 0.5 * norm(w0)) << "the rolling torque did not slow the spin";
}
}  // namespace

TEST(EngineInvariants, RollingFrictionNeverReversesSpinWithThreeWallContacts) {
  Scene s = free_space(1);
  s.drum.radius = 0.05;
  s.drum.length = 0.1;
  s.particle_wall.friction = 0.0;
  const double delta = 1e-6;
  const Vec3 x{0.0, -s.drum.radius + kR - delta, kR - delta};  // on the cylinder and the cap
  Plate p;  // a plate whose face the sphere also touches
  p.phi = -std::acos((kR - delta) / std::abs(x.y));
  p.r_inner = s.drum.radius - 0.02;
  p.r_outer = s.drum.radius;
  p.z_begin = 0.0;
  p.z_end = s.drum.length;
  s.baffles.arrangement = Arrangement::Custom;
  s.baffles.plates = {p};
  CpuSimulation sim(s);
  const Vec3 w0{0.3e-3, 0.5e-3, 1e-3};
  sim.set_state({x}, {{}}, {w0}, {kR});
  sim.advance(1);
  ASSERT_EQ(sim.diagnostics().contacts, 3);
  sim.set_state({x}, {{}}, {w0}, {kR});
  expect_spin_decays_without_reversal(sim, 0, w0);
}

TEST(EngineInvariants, RollingFrictionNeverReversesSpinWithSixNeighbours) {
  Scene s = free_space(7);
  s.particle_particle.friction = 0.0;
  const double c = 2.0 * kR - 1e-6;
  const Vec3 o{0.0, 0.0, 0.25};
  std::vector<Vec3> x = {o,
                         o + Vec3{c, 0, 0}, o + Vec3{-c, 0, 0}, o + Vec3{0, c, 0},
                         o + Vec3{0, -c, 0}, o + Vec3{0, 0, c}, o + Vec3{0, 0, -c}};
  const Vec3 w0{0.2e-3, -0.4e-3, 1e-3};
  std::vector<Vec3> w(7);
  w[0] = w0;
  CpuSimulation sim(s);
  sim.set_state(x, std::vector<Vec3>(7), w, std::vector<double>(7, kR));
  sim.advance(1);
  ASSERT_EQ(sim.diagnostics().contacts, 6);  // the six pairs (counted once each)
  sim.set_state(x, std::vector<Vec3>(7), w, std::vector<double>(7, kR));
  expect_spin_decays_without_reversal(sim, 0, w0);
}

// A bed taken at drum angle theta continues in the scene with its baffles turned by theta
// (baffles_turned_by), from angle 0: the plates stand where they stood, so the run goes
// on as the uninterrupted one, to the rounding of phi + theta summed in another order.
// In the scene as written the plates would jump back by theta (here about 0.09 rad, 1.9
// mm at the drum's wall, more than half a grain): another run, or a blow-up.
TEST(EngineInvariants, TurnedBafflesContinueARunFromDrumAngleZero) {
  const Scene s = small_drum();
  const double two_pi = 2.0 * 3.141592653589793238462643383279502884;
  CpuSimulation straight(s);
  straight.advance(2000);
  straight.start_mixing();
  straight.advance(1500);
  EngineState saved = straight.state();
  ASSERT_GT(std::abs(saved.drum_angle), 0.05);
  EXPECT_FALSE(saved.walls.empty());
  straight.advance(2000);
  const std::map<std::uint32_t, Vec3> reference = positions_by_id(straight);

  // The turned plates are the written ones at phi + theta (the generated arrangement's
  // plates through resolve_plates, an independent path from the phase they come from).
  Scene turned = s;
  turned.baffles = baffles_turned_by(s.baffles, saved.drum_angle);
  const std::vector<Plate> before = resolve_plates(s.baffles, s.drum);
  const std::vector<Plate> after = resolve_plates(turned.baffles, turned.drum);
  ASSERT_EQ(before.size(), after.size());
  for (std::size_t k = 0; k < before.size(); ++k) {
    EXPECT_NEAR(std::remainder(after[k].phi - before[k].phi - saved.drum_angle, two_pi), 0.0, 1e-15);
    EXPECT_EQ(after[k].z_begin, before[k].z_begin);
    EXPECT_EQ(after[k].r_inner, before[k].r_inner);
  }
  // A custom list turns plate by plate; a whole turn more changes nothing.
  BaffleSpec custom;
  custom.arrangement = Arrangement::Custom;
  custom.plates = before;
  const BaffleSpec custom_turned = baffles_turned_by(custom, saved.drum_angle + two_pi);
  for (std::size_t k = 0; k < before.size(); ++k) {
    EXPECT_NEAR(custom_turned.plates[k].phi, after[k].phi, 1e-15);
  }

  auto continued = [&](const Scene& scene) {
    EngineState from_zero = saved;
    from_zero.drum_angle = 0.0;
    CpuSimulation sim(scene);
    sim.restore(from_zero);
    sim.advance(2000);
    return positions_by_id(sim);
  };
  const std::map<std::uint32_t, Vec3> good = continued(turned);
  double worst = 0.0;
  for (const auto& [id, x] : reference) worst = std::max(worst, norm(good.at(id) - x));
  EXPECT_LT(worst, 1e-9 * s.particles.diameter) << "the turned scene should continue the run";

  double jumped = 0.0;
  try {
    const std::map<std::uint32_t, Vec3> bad = continued(s);
    for (const auto& [id, x] : reference) jumped = std::max(jumped, norm(bad.at(id) - x));
  } catch (const InstabilityError&) {
    jumped = s.particles.diameter;  // the plates' jump blew the bed up: as different as can be
  }
  EXPECT_GT(jumped, 1e-3 * s.particles.diameter) << "without the turn the plates jump: the test can tell";
}

namespace {
// Total angular momentum about c, sum m (x - c) x v + I w, from the stored state (x at the
// whole step, v and w at the half step before it), and the scale of the terms it cancels,
// sum m |x - c| |v| + I |w|. For leap-frog this discrete sum changes in a step by exactly
// dt sum_i ((x_i(n) - c) x F_i(n) + T_i(n)): the drift moves x along v, which adds nothing
// to x x v. Masses and inertias are the closed forms of a sphere.
struct AngularMomentum {
  Vec3 total{};
  double scale = 0.0;
};
AngularMomentum angular_momentum(const Snapshot& s, double density, Vec3 c) {
  const double pi = 3.141592653589793;
  AngularMomentum l;
  for (std::size_t i = 0; i < s.position.size(); ++i) {
    const double r = s.radius[i], m = density * 4.0 / 3.0 * pi * r * r * r, inertia = 0.4 * m * r * r;
    l.total += m * cross(s.position[i] - c, s.velocity[i]) + inertia * s.angular_velocity[i];
    l.scale += m * norm(s.position[i] - c) * norm(s.velocity[i]) + inertia * norm(s.angular_velocity[i]);
  }
  return l;
}
}  // namespace

// Without sliding friction every force between grains is central and the rolling torques
// of a contact are equal and opposite (its cap is symmetric in i and j), so the block of
// colliding, spinning grains keeps its total angular momentum to rounding.
TEST(EngineInvariants, FrictionlessCollisionsConserveAngularMomentum) {
  Scene s = free_space(216);
  s.particle_particle.friction = 0.0;  // rolling friction stays on
  CpuSimulation sim(s);
  throw_block(sim, 777);
  const Vec3 c{0.0, 0.0, 0.25};
  const Snapshot s0 = sim.snapshot(true);
  const AngularMomentum before = angular_momentum(s0, s.particles.density, c);
  const Vec3 l0 = before.total;
  const double scale = before.scale;
  sim.advance(5000);
  const Snapshot s1 = sim.snapshot(true);
  const Vec3 l1 = angular_momentum(s1, s.particles.density, c).total;
  EXPECT_GT(sim.diagnostics().contacts, 5);  // still colliding
  // The rolling torques did work: the spins changed by far more than the tolerance.
  double spin_change = 0.0;
  for (std::size_t i = 0; i < s0.angular_velocity.size(); ++i) spin_change += norm(s1.angular_velocity[i] - s0.angular_velocity[i]);
  EXPECT_GT(spin_change, 1.0);
  EXPECT_LT(norm(l1 - l0), 1e-11 * scale) << "scale " << scale;  // 1e-13 measured
}

// With sliding friction the law applies the tangential force at the arm R_i on both sides
// (SPEC §3), so a contact's torques about the centres, -R_i n x f_s and -R_j n x f_s, add
// up to -(R_i + R_j) n x f_s against the force pair's orbital d n x f_s at the distance
// d = R_i + R_j - delta: each step changes the total angular momentum by exactly
// -dt delta n x f_s. The test sums that defect from the positions and the force of each
// step and finds the change of the total, over a long oblique, spinning contact.
TEST(EngineInvariants, FrictionChangesAngularMomentumByTheOverlapTimesTheTangentialForce) {
  Scene s = free_space(2);
  s.time.dt = 1e-7;
  CpuSimulation sim(s);
  // 1 micron apart along a line of centres 20 degrees off the approach (x).
  const double r0 = 1.5e-3, r1 = 1.0e-3, z = 0.25, sep = r0 + r1 + 1e-6, angle = 0.349;
  sim.set_state({{0, 0, z}, {sep * std::cos(angle), sep * std::sin(angle), z}},
                {{0.05, 0.02, 0.0}, {-0.05, -0.02, 0.01}}, {{0, 0, 60.0}, {20.0, -10.0, 0}}, {r0, r1});
  const Vec3 c{0.001, 0.0, z};
  const AngularMomentum first = angular_momentum(sim.snapshot(true), s.particles.density, c);
  const Vec3 l0 = first.total;
  const double scale = first.scale;
  Vec3 defect{};
  int touching = 0;
  for (int step = 0; step < 100000 && !(touching > 0 && sim.diagnostics().contacts == 0); ++step) {
    const Snapshot before = sim.snapshot(false);  // x(n), at which the forces are taken
    sim.advance(1);
    const Vec3 f = sim.last_force()[0];
    if (f.x == 0.0 && f.y == 0.0 && f.z == 0.0) continue;
    ++touching;
    const Vec3 d = before.position[0] - before.position[1];
    const Vec3 n = (1.0 / norm(d)) * d;
    const double delta = r0 + r1 - norm(d);
    const Vec3 f_s = f - dot(f, n) * n;
    defect += (-s.time.dt * delta) * cross(n, f_s);
  }
  const Vec3 l1 = angular_momentum(sim.snapshot(true), s.particles.density, c).total;
  ASSERT_GT(touching, 100) << touching;  // a long contact, and it ended
  ASSERT_EQ(sim.diagnostics().contacts, 0) << touching;
  // The defect is measurable: far above the rounding of the sums (about 1e-16 of scale).
  EXPECT_GT(norm(defect), 1e-8 * scale) << "scale " << scale;
  EXPECT_LT(norm((l1 - l0) - defect), 1e-6 * norm(defect) + 1e-13 * scale)  // 6e-10 measured
      << "change " << norm(l1 - l0) << ", predicted " << norm(defect);
}

// Two grains that start further apart than the Verlet skin are not in each other's list:
// the list must be rebuilt before they can touch (each grain moves at most skin/2 between
// rebuilds, SPEC §4's "history must survive rebuilds" presumes contacts are found at all).
// Closed forms as in UnequalSpheresCollideAsHertzSays: the undamped head-on collision of
// equal spheres reaches Hertz's delta* = (15 m* u^2 / (16 E* sqrt(R*)))^(2/5) and exchanges
// the velocities.
TEST(EngineInvariants, GrainsApproachingFromBeyondTheSkinCollideAsHertzSays) {
  Scene s = free_space(2);
  s.particle_particle.damping = 0.0;
  s.time.dt = 1e-7;
  const double skin = s.neighbours.skin;
  CpuSimulation sim(s);
  const double r = kR, v = 0.1, pi = 3.141592653589793;
  const double m = s.particles.density * 4.0 / 3.0 * pi * r * r * r;
  const double gap = 1.8 * skin;  // outside the first list by 0.8 skin
  sim.set_state({{-r - 0.5 * gap, 0.0, 0.25}, {r + 0.5 * gap, 0.0, 0.25}}, {{v, 0.0, 0.0}, {-v, 0.0, 0.0}},
                {{}, {}}, {r, r});
  const double m_star = 0.5 * m, r_star = 0.5 * r, rel = 2.0 * v;
  const double nu = s.particle_particle.poisson_ratio;
  const double e_star = 0.5 * s.particle_particle.youngs_modulus / (1.0 - nu * nu);
  const double delta_star = std::pow(15.0 * m_star * rel * rel / (16.0 * e_star * std::sqrt(r_star)), 0.4);
  const double t_contact = 2.9432 * delta_star / rel;
  const long long approach = std::llround(gap / rel / s.time.dt);
  double largest = 0.0;
  for (long long k = 0; k < approach + 2 * std::llround(t_contact / s.time.dt) + 100; ++k) {
    sim.advance(1);
    const Snapshot sn = sim.snapshot(false);
    largest = std::max(largest, 2.0 * r - (sn.position[1].x - sn.position[0].x));
  }
  EXPECT_NEAR(largest, delta_star, 0.005 * delta_star);
  const Snapshot after = sim.snapshot(true);
  EXPECT_NEAR(after.velocity[0].x, -v, 1e-4 * v);
  EXPECT_NEAR(after.velocity[1].x, v, 1e-4 * v);
}

// The rolling cap shares by the contacts of the previous step (contact_law.hpp), so the
// count must follow the contacts as they change. A grain resting on the cap (gravity along
// -z, at the static Hertz overlap) spins slowly about the cap's normal, |w0| well below
// mu_r |F_n| dt / I (about 5e-4 rad/s here), so the cap's rolling torque binds: with c
// contacts counted it removes w/c per step. A second grain touches it at the start and
// flies off (its normal force is clipped to 0, so it adds a count but no torque). Step 1:
// count 2, w_z = w0/2. Step 2: the pair is gone, but the count is step 1's (2): w0/4.
// Step 3 on: count 1, the cap's torque stops the spin, w_z = 0 (a count stuck at 2 would
// halve it each step instead).
TEST(EngineInvariants, RollingCapFollowsTheContactCountAsAContactEnds) {
  Scene s = free_space(2);
  s.gravity[2] = -9.81;
  s.particle_wall.friction = 0.0;
  s.particle_particle.friction = 0.0;
  CpuSimulation sim(s);
  const double pi = 3.141592653589793;
  const double m = s.particles.density * 4.0 / 3.0 * pi * kR * kR * kR;
  const double nu = s.particle_wall.poisson_ratio;
  const double e = s.particle_wall.youngs_modulus / (1.0 - nu * nu);
  const double delta = std::pow(m * 9.81 / (2.0 / 3.0 * e * std::sqrt(kR)), 2.0 / 3.0);
  const double z = kR - delta, gap = -1e-9;  // the pair overlaps by 1e-9 m
  const Vec3 w0{0.0, 0.0, 1e-4};
  sim.set_state({{0.0, 0.0, z}, {2.0 * kR + gap, 0.0, z}}, {{}, {0.5, 0.0, 0.0}}, {w0, {}}, {kR, kR});
  const double expected[] = {w0.z / 2.0, w0.z / 4.0, 0.0, 0.0};
  for (int step = 0; step < 4; ++step) {
    sim.advance(1);
    EXPECT_NEAR(sim.snapshot(true).angular_velocity[0].z, expected[step], 1e-9 * w0.z) << "after step " << step + 1;
  }
}
