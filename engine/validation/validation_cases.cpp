#include "engine/validation/validation_cases.hpp"

#include <cmath>
#include <algorithm>
#include <limits>
#include <stdexcept>

#include "engine/backends.hpp"
#include "engine/scene_file.hpp"
#include "objectives/angle_of_repose.hpp"

namespace engine::validation {

namespace {

constexpr double kPi = 3.141592653589793238462643383279502884;
constexpr double kG = 9.81;

// Material of every case: the base case's particles (SPEC §5).
constexpr double kRadius = 0.0015;
constexpr double kDensity = 2500.0;

double particle_mass() { return kDensity * 4.0 / 3.0 * kPi * kRadius * kRadius * kRadius; }

// A big empty drum with no baffles and no gravity: free space for impacts, with a cap
// at z = 0 to hit.
Scene free_scene(double dt, int count) {
  Scene s;
  s.name = "validation";
  s.drum.radius = 0.5;
  s.drum.length = 0.5;
  s.drum.omega = 0.0;
  s.baffles.arrangement = Arrangement::None;
  s.baffles.plates.clear();
  s.particles.diameter = 2.0 * kRadius;
  s.particles.density = kDensity;
  s.particles.count = count;
  s.gravity[0] = s.gravity[1] = s.gravity[2] = 0.0;
  s.time.dt = dt;
  s.time.allow_unstable_dt = true;
  s.neighbours.skin = 0.2 * 2.0 * kRadius;
  return s;
}

// A horizontal plate (the plane y = 0, phi = 0) to roll on, inside the big drum.
Scene plate_scene(double dt) {
  Scene s = free_scene(dt, 1);
  s.baffles.arrangement = Arrangement::Custom;
  Plate p;
  p.phi = 0.0;
  p.r_inner = 0.01;
  p.r_outer = s.drum.radius;
  p.z_begin = 0.0;
  p.z_end = s.drum.length;
  s.baffles.plates = {p};
  s.baffles.count = 1;
  return s;
}

// Static Hertz overlap under a normal load, with R_j -> infinity.
double static_overlap(const ContactSpec& c, double load) {
  const double e = c.youngs_modulus / (1.0 - c.poisson_ratio * c.poisson_ratio);
  return std::pow(load / ((2.0 / 3.0) * e * std::sqrt(kRadius)), 2.0 / 3.0);
}

// Least-squares slope of y(x).
double slope(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

// Runs until the particles move apart after the impact; returns their relative speed.
// `separation(s)` is the gap (> 0 when apart), `speed(s)` the speed that counts.
template <class Gap, class Speed>
double bounce(Simulation& sim, Gap gap, Speed speed, double max_time) {
  bool touched = false;
  const long long max_steps = std::llround(max_time / sim.scene().time.dt);
  for (long long s = 0; s < max_steps; ++s) {
    sim.advance(1);
    const Snapshot snap = sim.snapshot(true);
    const double g = gap(snap);
    if (g < 0.0) touched = true;
    if (touched && g > 0.0) return speed(snap);
  }
  throw std::runtime_error("validation impact did not finish");
}

}  // namespace

CaseResult judge(CaseResult c) {
  const double err = std::abs(c.measured - c.expected);
  const double allowed = c.relative ? c.tolerance * std::abs(c.expected) : c.tolerance;
  c.pass = std::isfinite(c.measured) && err <= allowed;
  return c;
}

double restitution_reference(double youngs, double poisson, double damping, double rbar,
                             double m_eff, double speed, double h) {
  // m_eff u' = -F(delta, u), delta' = u, from delta = 0, u = speed; F as in SPEC §4 with
  // u = -v.n the approach rate. Classical RK4 at a step far below the contact time.
  const double e = youngs / (1.0 - poisson * poisson);
  const double k = e * std::sqrt(rbar);
  auto accel = [&](double delta, double u) {
    if (delta <= 0.0) return 0.0;
    const double f = k * std::sqrt(delta) * ((2.0 / 3.0) * delta + damping * u);
    return f > 0.0 ? -f / m_eff : 0.0;
  };
  double delta = 0.0, u = speed;
  for (long long n = 0; n < 400000000LL; ++n) {
    const double k1d = u, k1u = accel(delta, u);
    const double k2d = u + 0.5 * h * k1u, k2u = accel(delta + 0.5 * h * k1d, u + 0.5 * h * k1u);
    const double k3d = u + 0.5 * h * k2u, k3u = accel(delta + 0.5 * h * k2d, u + 0.5 * h * k2u);
    const double k4d = u + h * k3u, k4u = accel(delta + h * k3d, u + h * k3u);
    const double nd = delta + h / 6.0 * (k1d + 2 * k2d + 2 * k3d + k4d);
    const double nu = u + h / 6.0 * (k1u + 2 * k2u + 2 * k3u + k4u);
    if (n > 0 && nd <= 0.0) return -nu / speed;  // the force vanishes at delta = 0
    delta = nd;
    u = nu;
  }
  throw std::runtime_error("reference impact did not finish");
}

double restitution_particle_particle(Backend b, double speed, double damping, double dt,
                                     ForcePrecision precision) {
  Scene s = free_scene(dt, 2);
  s.numerics.force_precision = precision;
  s.particle_particle.damping = damping;
  s.particle_wall.damping = damping;
  auto sim = make_simulation(s, b);
  const double z = 0.5 * s.drum.length;
  const double gap = 0.05 * kRadius;
  sim->set_state({{-kRadius - gap, 0, z}, {kRadius + gap, 0, z}},
                 {{0.5 * speed, 0, 0}, {-0.5 * speed, 0, 0}}, {{}, {}}, {kRadius, kRadius});
  return bounce(
      *sim,
      [](const Snapshot& sn) {
        return norm(sn.position[1] - sn.position[0]) - sn.radius[0] - sn.radius[1];
      },
      [&](const Snapshot& sn) { return norm(sn.velocity[1] - sn.velocity[0]) / speed; }, 0.1);
}

double restitution_particle_wall(Backend b, double speed, double dt, ForcePrecision precision) {
  Scene s = free_scene(dt, 1);
  s.numerics.force_precision = precision;
  auto sim = make_simulation(s, b);
  sim->set_state({{0, 0, kRadius * 1.05}}, {{0, 0, -speed}}, {{}}, {kRadius});
  return bounce(
      *sim, [](const Snapshot& sn) { return sn.position[0].z - sn.radius[0]; },
      [&](const Snapshot& sn) { return sn.velocity[0].z / speed; }, 0.1);
}

double undamped_energy_error(Backend b, double speed, double dt) {
  const double e = restitution_particle_particle(b, speed, 0.0, dt);
  return e * e - 1.0;  // KE_after / KE_before - 1 for equal masses head on
}

double rolling_deceleration(Backend b, ForcePrecision precision) {
  Scene s = plate_scene(1e-6);
  s.numerics.force_precision = precision;
  s.gravity[1] = -kG;
  auto sim = make_simulation(s, b);
  const double v0 = 0.1;
  const double y = kRadius - static_overlap(s.particle_wall, particle_mass() * kG);
  sim->set_state({{0.25, y, 0.1}}, {{0, 0, v0}}, {{v0 / kRadius, 0, 0}}, {kRadius});
  // Fit v(t) while the sphere still rolls (after a 20 ms start, down to 30 % of v0).
  std::vector<double> t, v;
  sim->advance(20000);
  for (int k = 0; k < 2000; ++k) {
    const Snapshot sn = sim->snapshot(true);
    if (sn.velocity[0].z < 0.3 * v0) break;
    t.push_back(sn.time);
    v.push_back(sn.velocity[0].z);
    sim->advance(1000);
  }
  return -slope(t, v);
}

double incline_acceleration(Backend b, double degrees, long long steps, double* travel,
                            ForcePrecision precision) {
  Scene s = plate_scene(1e-6);
  s.numerics.force_precision = precision;
  const double th = degrees * kPi / 180.0;
  s.gravity[1] = -kG * std::cos(th);
  s.gravity[2] = -kG * std::sin(th);
  auto sim = make_simulation(s, b);
  const double y = kRadius - static_overlap(s.particle_wall, particle_mass() * kG * std::cos(th));
  const double z0 = 0.3;
  sim->set_state({{0.25, y, z0}}, {{}}, {{}}, {kRadius});
  std::vector<double> t, v;
  const long long chunk = 1000;
  for (long long done = 0; done < steps; done += chunk) {
    sim->advance(chunk);
    const Snapshot sn = sim->snapshot(true);
    if (done >= steps / 5) {  // skip the start, while the tangential spring loads up
      t.push_back(sn.time);
      v.push_back(-sn.velocity[0].z);
    }
  }
  if (travel) *travel = z0 - sim->snapshot(false).position[0].z;
  return slope(t, v);
}

RestingSphere resting_sphere(Backend b, long long steps, ForcePrecision precision) {
  Scene s = free_scene(1e-6, 1);
  s.numerics.force_precision = precision;
  s.drum.radius = 0.05;
  s.drum.length = 0.10;
  s.gravity[1] = -kG;
  auto sim = make_simulation(s, b);
  RestingSphere r;
  r.expected_overlap = static_overlap(s.particle_wall, particle_mass() * kG);
  const Vec3 start{0.0, -s.drum.radius + kRadius - r.expected_overlap + 1e-6, 0.05};
  sim->set_state({start}, {{}}, {{}}, {kRadius});
  sim->advance(steps);
  const Vec3 x = sim->snapshot(false).position[0];
  r.drift = std::sqrt((x.x - start.x) * (x.x - start.x) + (x.z - start.z) * (x.z - start.z));
  r.overlap = kRadius - (s.drum.radius - std::sqrt(x.x * x.x + x.y * x.y));
  return r;
}

SlideToRoll slide_to_roll(Backend b, bool spinning) {
  Scene s = plate_scene(1e-6);
  s.gravity[1] = -kG;
  s.particle_wall.rolling_friction = 0.0;  // the closed forms are for Coulomb friction alone
  auto sim = make_simulation(s, b);
  const double m = particle_mass();
  const double inertia = 0.4 * m * kRadius * kRadius;
  const double mu = s.particle_wall.friction;
  const double dt = s.time.dt;
  // Set down at the static Hertz overlap, so the normal force is m g from the first step.
  const double y = kRadius - static_overlap(s.particle_wall, m * kG);
  const double v0 = 0.2, omega0 = 100.0;  // [m/s], [rad/s]: a contact point slipping at 0.2 or 0.15 m/s
  // On the plane y = 0 the contact point is at -R y^ from the centre, so rolling along +z
  // is omega_x = v_z / R and the friction's torque about x is -R F_z.
  if (spinning) {
    sim->set_state({{0.25, y, 0.1}}, {{}}, {{omega0, 0, 0}}, {kRadius});
  } else {
    sim->set_state({{0.25, y, 0.1}}, {{0, 0, v0}}, {{}}, {kRadius});
  }
  auto invariant = [&](const Snapshot& sn) {
    return m * sn.velocity[0].z + inertia / kRadius * sn.angular_velocity[0].x;
  };
  const double c0 = invariant(sim->snapshot(true));
  const double slip0 = spinning ? kRadius * omega0 : v0;
  const double t_slide = 2.0 * slip0 / (7.0 * mu * kG);
  SlideToRoll r;
  r.expected_halfway_speed = spinning ? kRadius * omega0 / 7.0 : 6.0 / 7.0 * v0;
  r.expected_rolling_speed = spinning ? 2.0 / 7.0 * kRadius * omega0 : 5.0 / 7.0 * v0;
  const long long half = std::llround(0.5 * t_slide / dt);
  sim->advance(half);
  r.halfway_speed = sim->snapshot(true).velocity[0].z;
  sim->advance(std::llround(2.0 * t_slide / dt) - half);
  // Once stuck, the tangential spring (undamped in SPEC's law) rings at about 1 kHz with a
  // few tenths of a percent of the speed: the mean over 20 ms (the distance covered over
  // the time) averages that out to about 0.02 %.
  const long long window = 20000;
  const double z_start = sim->snapshot(false).position[0].z;
  sim->advance(window);
  const Snapshot end = sim->snapshot(true);
  r.rolling_speed = (end.position[0].z - z_start) / (static_cast<double>(window) * dt);
  r.invariant_change = std::abs(invariant(end) / c0 - 1.0);
  return r;
}

double corotating_lag(Backend b) {
  Scene s = free_scene(1e-6, 1);
  s.drum.radius = 0.05;
  s.drum.length = 0.10;
  s.drum.omega = kPi;  // the base case's 30 rpm
  auto sim = make_simulation(s, b);
  const double omega = s.drum.omega;
  const double m = particle_mass();
  // The radius where the cylinder's Hertz force m omega^2 r holds the grain on its circle
  // (the overlap is 1e-5 of r, so one correction of the load settles it).
  const double touch = s.drum.radius - kRadius;
  double delta = static_overlap(s.particle_wall, m * omega * omega * touch);
  delta = static_overlap(s.particle_wall, m * omega * omega * (touch + delta));
  const double r0 = touch + delta;
  sim->set_state({{r0, 0, 0.5 * s.drum.length}}, {{0, omega * r0, 0}}, {{0, 0, omega}}, {kRadius});
  sim->start_mixing();
  const double theta0 = sim->drum_angle();
  sim->advance(std::llround(0.5 * kPi / omega / s.time.dt));
  const Snapshot sn = sim->snapshot(false);
  const double angle = std::atan2(sn.position[0].y, sn.position[0].x);
  return std::abs(std::remainder(angle - (sim->drum_angle() - theta0), 2.0 * kPi));
}

std::vector<CaseResult> base_case_checks(const std::string& base_case_path) {
  const Scene s = read_scene_file(base_case_path);
  const TimeStepCriteria c = time_step_criteria(s);
  // SPEC §5 quotes the criteria to three digits: they can agree only to half a unit of the
  // last one (0.5e-7 s), which the tolerances are.
  return {
      judge({"base case particle count", "N", 14030, static_cast<double>(s.particles.count), 0.0,
             false, false, "SPEC §5"}),
      judge({"base case Rayleigh step", "dt_R [s]", 9.18e-5, c.rayleigh, 0.5e-7 / 9.18e-5, true, false,
             "SPEC §5 (9.18e-5 s)"}),
      judge({"base case Hertz step", "dt_H [s]", 1.27e-5, c.hertz, 0.5e-7 / 1.27e-5, true, false,
             "SPEC §5 (1.27e-5 s)"}),
  };
}

std::vector<CaseResult> run_all(Backend b, const std::string& base_case_path) {
  std::vector<CaseResult> out = base_case_checks(base_case_path);
  const Scene s = free_scene(1e-6, 1);
  const ContactSpec& pp = s.particle_particle;
  const double m = particle_mass();
  for (double v : {0.05, 0.2, 1.0}) {
    const double ref = restitution_reference(pp.youngs_modulus, pp.poisson_ratio, pp.damping,
                                             0.5 * kRadius, 0.5 * m, v);
    const std::string at = " at " + std::to_string(v).substr(0, 4) + " m/s";
    out.push_back(judge({"restitution particle-particle" + at, "e", ref,
                         restitution_particle_particle(b, v, pp.damping, 1e-6), 0.005, true,
                         false, "RK4 of the same contact ODE, h = 1 ns"}));
    const double ref_w = restitution_reference(pp.youngs_modulus, pp.poisson_ratio, pp.damping,
                                               kRadius, m, v);
    out.push_back(judge({"restitution particle-wall" + at, "e", ref_w,
                         restitution_particle_wall(b, v, 1e-6), 0.005, true, false,
                         "RK4 of the same contact ODE, h = 1 ns"}));
  }
  const double dt_h = time_step_criteria(s).hertz;
  out.push_back(judge({"undamped collision energy", "KE_after/KE_before - 1", 0.0,
                       undamped_energy_error(b, 0.2, dt_h / 50.0), 1e-6, false, false,
                       "energy conservation, dt = dt_H/50"}));
  const double mu_r = s.particle_wall.rolling_friction;
  out.push_back(judge({"rolling on a plate", "deceleration [m/s^2]", 5.0 / 7.0 * mu_r / kRadius * kG,
                       rolling_deceleration(b), 0.02, true, false, "(5/7)(mu_r/R) g"}));
  {
    const double th = 3.0 * kPi / 180.0;
    const double expected = 5.0 / 7.0 * kG * (std::sin(th) - mu_r / kRadius * std::cos(th));
    out.push_back(judge({"rolling down a 3 deg incline", "acceleration [m/s^2]", expected,
                         incline_acceleration(b, 3.0, 100000, nullptr), 0.02, true, false,
                         "(5/7) g (sin th - (mu_r/R) cos th)"}));
    double travel = 0.0;
    incline_acceleration(b, 1.0, 100000, &travel);
    // Below the critical angle atan(mu_r/R) = 1.9 deg rolling friction holds the sphere;
    // free rolling would cover (5/14) g sin(th) t^2 = 6.1e-4 m in these 0.1 s. The capped
    // rolling torque leaves a residual rotation of T dt / I per step, i.e. a creep of
    // 2.5 g sin(th) dt per unit time (4.3e-8 m here) that vanishes with dt; 1e-6 m allows
    // it and the start-up while the tangential spring loads, and nothing like rolling.
    out.push_back(judge({"held on a 1 deg incline", "travel in 1e5 steps [m]", 0.0, travel,
                         1e-6, false, false, "rolling friction holds below 1.9 deg"}));
  }
  for (bool spinning : {false, true}) {
    const SlideToRoll r = slide_to_roll(b, spinning);
    const std::string what = spinning ? "spinning sphere" : "sliding sphere";
    // Halfway the friction has acted at mu_s m g for 1e4 steps; the tangential spring
    // reaches its cap within two steps of the start (delta_s_max / slip speed), 2e-4 of it.
    out.push_back(judge({what + ": speed at t_slide / 2", "v [m/s]", r.expected_halfway_speed,
                         r.halfway_speed, 0.001, true, false,
                         spinning ? "mu_s g t_slide / 2 = (1/7) R omega0" : "v0 - mu_s g t_slide / 2 = (6/7) v0"}));
    out.push_back(judge({what + ": rolling speed", "v [m/s]", r.expected_rolling_speed, r.rolling_speed,
                         0.001, true, false, spinning ? "(2/7) R omega0" : "(5/7) v0"}));
    // The same impulse on m v and (I/R) omega each step: only rounding changes C.
    out.push_back(judge({what + ": m v + (I/R) omega", "|C/C0 - 1|", 0.0, r.invariant_change, 1e-9,
                         false, false, "conserved about the contact line"}));
  }
  out.push_back(judge({"grain turning with the drum", "lag after 1/4 revolution [rad]", 0.0,
                       corotating_lag(b), 1e-4, false, false,
                       "rigid rotation: the wall moves with its contact point"}));
  {
    const RestingSphere r = resting_sphere(b, 100000);
    out.push_back(judge({"sphere resting in the drum: drift", "drift in 1e5 steps [m]", 0.0,
                         r.drift, 1e-9, false, false, "no creep"}));
    out.push_back(judge({"sphere resting in the drum: overlap", "overlap [m]", r.expected_overlap,
                         r.overlap, 0.01, true, false, "Hertz static overlap"}));
  }
  return out;
}

ReposeMeasurement revolution_angle_of_repose(const Scene& scene, Backend b) {
  auto sim = make_simulation(scene, b);
  sim->settle();
  sim->start_mixing();
  const long long steps = std::llround(2.0 * 3.141592653589793 / scene.drum.omega / scene.time.dt);
  sim->advance(steps / 2);
  ReposeMeasurement m;
  m.device = sim->device_name();
  m.min_columns = std::numeric_limits<int>::max();
  for (int k = 0; k < 5; ++k) {
    sim->advance(steps / 10);
    const Snapshot snap = sim->snapshot(false);
    const objectives::ReposeResult r =
        objectives::dynamic_angle_of_repose(snap.position, snap.radius, scene.drum.radius);
    m.samples.push_back(r.angle_degrees);
    m.min_columns = std::min(m.min_columns, r.columns_used);
    m.angle_degrees += r.angle_degrees / 5.0;
  }
  return m;
}

}  // namespace engine::validation
