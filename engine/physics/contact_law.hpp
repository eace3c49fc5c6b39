#pragma once
// The study's contact law (SPEC §4; simplified Hertz / Mindlin-Deresiewicz with the
// rolling friction of Zhou et al.), shared verbatim by the CPU and CUDA backends.
//
// Gather formulation: particle i evaluates each of its contacts on its own and keeps its
// own copy of the tangential history. Every expression below is written so that the
// evaluation from j's side (n -> -n, v_rel -> -v_rel, w_rel -> -w_rel, delta_s -> -delta_s)
// produces exactly the negated force in floating point, so the two copies never drift
// apart (tests/test_contact_law.cpp checks it bit for bit).
#include "engine/core/hd.hpp"
#include "engine/core/vec3.hpp"

namespace engine {

// Parameters of one contact type, precomputed from a ContactSpec (see contact_params()).
struct ContactParams {
  double e_modulus = 0.0;    // E = Y / (1 - nu^2)
  double damping = 0.0;      // gamma_n [s]
  double friction = 0.0;     // mu_s
  double rolling = 0.0;      // mu_r [m]
  double slip_factor = 0.0;  // (2 - nu) / (2 (1 - nu)): delta_s_max = mu_s delta_n slip_factor
};

TUMBLER_HD ContactParams make_contact_params(double youngs, double poisson, double friction,
                                             double rolling, double damping) {
  ContactParams p;
  p.e_modulus = youngs / (1.0 - poisson * poisson);
  p.damping = damping;
  p.friction = friction;
  p.rolling = rolling;
  p.slip_factor = (2.0 - poisson) / (2.0 * (1.0 - poisson));
  return p;
}

// The geometry and kinematics of one contact as seen from particle i.
struct ContactKinematics {
  Vec3 n;                  // unit normal from the partner j towards i
  double overlap = 0.0;    // delta_n > 0
  double rbar = 0.0;       // R_i R_j / (R_i + R_j); R_i for a wall
  double arm = 0.0;        // R_i: centre of i to the contact point
  Vec3 v_rel;              // velocity of i's contact point minus j's (or the wall's)
  Vec3 w_rel;              // omega_i - omega_j (omega_j = the wall's rigid rotation)
  // c_i/I_i + c_j/I_j (c_i/I_i for a wall), c = the particle's contacts at the previous
  // step (at least 1): the rolling torques of all c_i contacts together may at most stop
  // particle i's relative rotation within a step.
  double inv_inertia_sum = 0.0;
};

struct ContactForce {
  Vec3 force;           // on i
  Vec3 torque;          // on i, about its centre: tangential + rolling
  double normal = 0.0;  // |F_n| after clipping
};

// Normal force magnitude (2/3) E sqrt(Rbar) delta^1.5 - gamma_n E sqrt(Rbar) sqrt(delta) vn,
// clipped at zero so a separating contact never attracts.
TUMBLER_HD double normal_force(const ContactParams& p, double overlap, double rbar, double vn) {
  const double stiff = p.e_modulus * sqrt(rbar) * sqrt(overlap);
  const double fn = stiff * ((2.0 / 3.0) * overlap - p.damping * vn);
  return fn > 0.0 ? fn : 0.0;
}

// Rotates the stored tangential displacement onto the current tangent plane, keeping its
// length (the contact frame turned with the particles), then adds this step's slip.
TUMBLER_HD Vec3 advance_tangential_history(Vec3 delta_s, Vec3 n, Vec3 v_tangential, double dt) {
  const double len_old = norm(delta_s);
  Vec3 projected = delta_s - dot(delta_s, n) * n;
  const double len_proj = norm(projected);
  projected = len_proj > 0.0 ? (len_old / len_proj) * projected : Vec3{};
  return projected + dt * v_tangential;
}

// Evaluates one contact. delta_s is i's copy of the tangential history: read, rotated,
// advanced by this step's tangential slip, capped at delta_s_max (sliding), written back.
TUMBLER_HD ContactForce contact_force(const ContactParams& p, const ContactKinematics& c,
                                      double dt, Vec3& delta_s) {
  ContactForce out;
  const double vn = dot(c.v_rel, c.n);
  const double fn = normal_force(p, c.overlap, c.rbar, vn);
  out.normal = fn;
  out.force = fn * c.n;

  // Tangential: Mindlin-Deresiewicz, F_s = -mu_s |F_n| [1 - (1 - s/s_max)^1.5] delta_s/s.
  const Vec3 v_t = c.v_rel - vn * c.n;
  Vec3 ds = advance_tangential_history(delta_s, c.n, v_t, dt);
  const double s_max = p.friction * c.overlap * p.slip_factor;
  double s = norm(ds);
  if (s > s_max) {  // sliding: the history stays on the Coulomb limit
    ds = (s_max / s) * ds;
    s = s_max;
  }
  delta_s = ds;
  Vec3 f_s{};
  if (s > 0.0 && s_max > 0.0) {
    const double slack = 1.0 - s / s_max;
    const double ft = p.friction * fn * (1.0 - slack * sqrt(slack));
    f_s = (-ft / s) * ds;
  }
  out.force += f_s;
  out.torque = cross((-c.arm) * c.n, f_s);

  // Rolling friction M = -mu_r |F_n| w_rel/|w_rel|. Its magnitude is capped so that it can
  // at most stop the relative rotation within the step, never reverse it: each of the c_i
  // contacts of i takes a 1/c_i share, |M| dt (c_i/I_i + c_j/I_j) <= |w_rel|, so that k
  // contacts acting on the same spin cannot add up to a reversal. The cap is symmetric in
  // i and j.
  const double w = norm(c.w_rel);
  if (w > 0.0) {
    double m = p.rolling * fn;
    const double stop = w / (dt * c.inv_inertia_sum);
    m = m < stop ? m : stop;
    out.torque += (-m / w) * c.w_rel;
  }
  return out;
}

}  // namespace engine
