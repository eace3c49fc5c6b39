#pragma once
// The physics validation cases behind `tumbler validate` and tests/test_validation_cases:
// small scenes whose outcome is known from a closed form or from an independent
// high-accuracy integration of the same contact ODE. Each case returns what it expected,
// what the engine measured and the tolerance it is held to.
#include <string>
#include <vector>

#include "engine/simulation.hpp"

namespace engine::validation {

struct CaseResult {
  std::string name;
  std::string quantity;  // what was measured, with its unit
  double expected = 0.0;
  double measured = 0.0;
  double tolerance = 0.0;
  bool relative = true;  // tolerance relative to |expected|, else absolute
  bool pass = false;
  std::string reference;  // where the expected number comes from
};

CaseResult judge(CaseResult c);  // fills pass from expected/measured/tolerance

// Head-on impact at `speed` [m/s] (relative speed for two particles). `precision` is the
// scene's numerics.force_precision (the contact arithmetic).
double restitution_particle_particle(Backend b, double speed, double damping, double dt,
                                     ForcePrecision precision = ForcePrecision::Double);
double restitution_particle_wall(Backend b, double speed, double dt,
                                 ForcePrecision precision = ForcePrecision::Double);
// The same impact integrated independently: RK4 on the normal-force ODE at a tiny step
// (h = 1e-9 s; the test of its convergence halves and doubles it).
double restitution_reference(double youngs, double poisson, double damping, double rbar,
                             double m_eff, double speed, double h = 1e-9);

// Relative kinetic-energy change of an undamped (gamma_n = 0) collision.
double undamped_energy_error(Backend b, double speed, double dt);

// Deceleration [m/s^2] of a sphere rolling on a horizontal baffle plate.
double rolling_deceleration(Backend b, ForcePrecision precision = ForcePrecision::Double);
// Acceleration [m/s^2] down a plate inclined by `degrees` (gravity tilted), from rest;
// `travel` receives the distance moved after `steps` steps.
double incline_acceleration(Backend b, double degrees, long long steps, double* travel,
                            ForcePrecision precision = ForcePrecision::Double);

struct RestingSphere {
  double drift = 0.0;          // horizontal displacement after settling [m]
  double overlap = 0.0;        // final overlap with the cylinder [m]
  double expected_overlap = 0.0;  // Hertz static overlap (m g / ((2/3) E sqrt(a)))^(2/3)
};
RestingSphere resting_sphere(Backend b, long long steps,
                             ForcePrecision precision = ForcePrecision::Double);

// A sphere set down on a horizontal plate (without rolling friction) either sliding at
// v0 without spin, or spinning at omega0 without moving, slides under Coulomb friction
// mu_s m g until its contact point comes to rest, and rolls from then on. Closed forms
// (I = (2/5) m R^2): the friction changes m v and (I/R) omega by the same impulse with
// opposite signs, so C = m v + (I/R) omega is conserved (exactly, step by step, in the
// leap-frog too) and the rolling speed is C / ((7/5) m): (5/7) v0 or (2/7) R omega0,
// reached after t_slide = 2 v0 / (7 mu_s g) or 2 R omega0 / (7 mu_s g); halfway, the
// speed is (6/7) v0 or (1/7) R omega0.
struct SlideToRoll {
  double halfway_speed = 0.0, expected_halfway_speed = 0.0;  // at t_slide / 2 [m/s]
  double rolling_speed = 0.0, expected_rolling_speed = 0.0;  // mean over a window after 2 t_slide [m/s]
  double invariant_change = 0.0;  // |C_end / C_0 - 1|
};
SlideToRoll slide_to_roll(Backend b, bool spinning);

// A grain in a turning drum (no gravity, no baffles) started in rigid rotation with it:
// at the radius where the cylinder's Hertz force is its centripetal force m Omega^2 r,
// moving at Omega r and spinning at Omega. Its contact point then moves with the wall, no
// friction acts, and it must stay at the drum's angle: the returned lag is
// |angle(grain) - angle(drum)| after a quarter revolution [rad]. A wall whose surface
// velocity were left out (or given the wrong sign) would drag the grain by friction
// mu_s m Omega^2 r at a slip of Omega R and leave it tenths of a radian behind.
double corotating_lag(Backend b);

// Base-case scene quantities (particle count, dt criteria) against SPEC §5.
std::vector<CaseResult> base_case_checks(const std::string& base_case_path);

// Every case, judged; the backend selects the engine under test.
std::vector<CaseResult> run_all(Backend b, const std::string& base_case_path);

// The dynamic angle of repose of one revolution of a drum scene: settle, turn half a
// revolution into the steady rolling regime, then average the angle over five snapshots a
// tenth of a revolution apart. One protocol for the tests and `tumbler validate --repose`.
struct ReposeMeasurement {
  double angle_degrees = 0.0;   // the mean of the samples
  std::vector<double> samples;  // [deg], one per snapshot
  int min_columns = 0;          // fewest bed-surface columns any sample's fit used
  std::string device;           // the backend's device name
};
ReposeMeasurement revolution_angle_of_repose(const Scene& scene, Backend b);

}  // namespace engine::validation
