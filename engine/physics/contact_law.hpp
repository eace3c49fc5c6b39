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

// The law is written once as a template on the real type of its arithmetic: double (the
// reference) or float (scene option numerics.force_precision = "float"; positions,
// velocities and the history stay double, the caller converts at the boundary). For
// double every expression is the one the CUDA backend and the earlier CPU code evaluate:
// Real(c) of a double constant c is c itself.

// Parameters of one contact type, precomputed from a ContactSpec (see contact_params()).
template <class Real>
struct ContactParamsT {
  Real e_modulus = 0;    // E = Y / (1 - nu^2)
  Real damping = 0;      // gamma_n [s]
  Real friction = 0;     // mu_s
  Real rolling = 0;      // mu_r [m]
  Real slip_factor = 0;  // (2 - nu) / (2 (1 - nu)): delta_s_max = mu_s delta_n slip_factor
};
// Copied field by field (contact_params_cast, select_contact_params): a new field must be
// added there too.
static_assert(sizeof(ContactParamsT<double>) == 5 * sizeof(double), "update the field-wise copies");
using ContactParams = ContactParamsT<double>;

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

// The parameters rounded to another precision (the identity for double).
template <class To>
TUMBLER_HD ContactParamsT<To> contact_params_cast(const ContactParams& p) {
  ContactParamsT<To> q;
  q.e_modulus = static_cast<To>(p.e_modulus);
  q.damping = static_cast<To>(p.damping);
  q.friction = static_cast<To>(p.friction);
  q.rolling = static_cast<To>(p.rolling);
  q.slip_factor = static_cast<To>(p.slip_factor);
  return q;
}

// a when `first`, else b, field by field (the CUDA step picks a pair's or a wall's
// parameters per contact; a select of the whole structs would go through the stack).
template <class Real>
TUMBLER_HD ContactParamsT<Real> select_contact_params(bool first, const ContactParamsT<Real>& a,
                                                      const ContactParamsT<Real>& b) {
  ContactParamsT<Real> q;
  q.e_modulus = first ? a.e_modulus : b.e_modulus;
  q.damping = first ? a.damping : b.damping;
  q.friction = first ? a.friction : b.friction;
  q.rolling = first ? a.rolling : b.rolling;
  q.slip_factor = first ? a.slip_factor : b.slip_factor;
  return q;
}

// The geometry and kinematics of one contact as seen from particle i.
template <class Real>
struct ContactKinematicsT {
  Vec3T<Real> n;           // unit normal from the partner j towards i
  Real overlap = 0;        // delta_n > 0
  Real rbar = 0;           // R_i R_j / (R_i + R_j); R_i for a wall
  Real arm = 0;            // R_i: centre of i to the contact point
  Vec3T<Real> v_rel;       // velocity of i's contact point minus j's (or the wall's)
  Vec3T<Real> w_rel;       // omega_i - omega_j (omega_j = the wall's rigid rotation)
  // c_i/I_i + c_j/I_j (c_i/I_i for a wall), c = the particle's contacts at the previous
  // step (at least 1): the rolling torques of all c_i contacts together may at most stop
  // particle i's relative rotation within a step.
  Real inv_inertia_sum = 0;
};
using ContactKinematics = ContactKinematicsT<double>;

template <class Real>
struct ContactForceT {
  Vec3T<Real> force;    // on i
  Vec3T<Real> torque;   // on i, about its centre: tangential + rolling
  Real normal = 0;      // |F_n| after clipping
  // dF_n/d delta_n = E sqrt(Rbar delta_n), the contact's tangent normal stiffness [N/m]
  // (the run-time stability check sums it per grain, engine/physics/stability.hpp).
  Real stiffness = 0;
};
using ContactForce = ContactForceT<double>;

// A contact's result in another precision (the identity for double): the float law's
// output, added to double sums.
template <class To, class From>
TUMBLER_HD ContactForceT<To> contact_force_cast(const ContactForceT<From>& c) {
  ContactForceT<To> out;
  out.force = vec3_cast<To>(c.force);
  out.torque = vec3_cast<To>(c.torque);
  out.normal = static_cast<To>(c.normal);
  out.stiffness = static_cast<To>(c.stiffness);
  return out;
}

// E sqrt(Rbar delta): the tangent stiffness of the Hertz law, and the factor that both of
// its terms share (one square root of the product, not two).
template <class Real>
TUMBLER_HD Real hertz_stiffness(const ContactParamsT<Real>& p, NonDeducedT<Real> overlap,
                                NonDeducedT<Real> rbar) {
  return p.e_modulus * real_sqrt(rbar * overlap);
}

// Normal force magnitude (2/3) E sqrt(Rbar) delta^1.5 - gamma_n E sqrt(Rbar) sqrt(delta) vn
// = stiffness ((2/3) delta - gamma_n vn), clipped at zero so a separating contact never
// attracts.
template <class Real>
TUMBLER_HD Real normal_force_from_stiffness(const ContactParamsT<Real>& p,
                                            NonDeducedT<Real> stiffness,
                                            NonDeducedT<Real> overlap, NonDeducedT<Real> vn) {
  const Real fn = stiffness * (Real(2.0 / 3.0) * overlap - p.damping * vn);
  return fn > Real(0) ? fn : Real(0);
}

template <class Real>
TUMBLER_HD Real normal_force(const ContactParamsT<Real>& p, NonDeducedT<Real> overlap,
                             NonDeducedT<Real> rbar, NonDeducedT<Real> vn) {
  return normal_force_from_stiffness(p, hertz_stiffness(p, overlap, rbar), overlap, vn);
}

// Rotates the stored tangential displacement onto the current tangent plane, keeping its
// length (the contact frame turned with the particles), then adds this step's slip. The
// ratio of the lengths, not the root of the ratio of their squares: that could overflow
// for a history almost along n (float), where this cannot.
template <class Real>
TUMBLER_HD Vec3T<Real> advance_tangential_history(Vec3T<Real> delta_s, Vec3T<Real> n,
                                                  Vec3T<Real> v_tangential,
                                                  NonDeducedT<Real> dt) {
  const Real len_old = norm(delta_s);
  Vec3T<Real> projected = delta_s - dot(delta_s, n) * n;
  const Real len_proj = norm(projected);
  projected = len_proj > Real(0) ? (len_old / len_proj) * projected : Vec3T<Real>{};
  return projected + dt * v_tangential;
}

// Evaluates one contact. delta_s is i's copy of the tangential history: read, rotated,
// advanced by this step's tangential slip, capped at delta_s_max (sliding), written back.
template <class Real>
TUMBLER_HD ContactForceT<Real> contact_force(const ContactParamsT<Real>& p,
                                             const ContactKinematicsT<Real>& c,
                                             NonDeducedT<Real> dt, Vec3T<Real>& delta_s) {
  ContactForceT<Real> out;
  const Real vn = dot(c.v_rel, c.n);
  out.stiffness = hertz_stiffness(p, c.overlap, c.rbar);
  const Real fn = normal_force_from_stiffness(p, out.stiffness, c.overlap, vn);
  out.normal = fn;
  out.force = fn * c.n;

  // Tangential: Mindlin-Deresiewicz, F_s = -mu_s |F_n| [1 - (1 - s/s_max)^1.5] delta_s/s.
  // 1/s_max depends on the overlap alone, so its division runs beside the history's chain
  // instead of after it; s/s_max and ft/s are then products. The force's direction is
  // that of the history before the cap (the same direction; 1/s is finite whenever s > 0,
  // where 1/s_max of a vanishing s_max may not be).
  const Vec3T<Real> v_t = c.v_rel - vn * c.n;
  Vec3T<Real> ds = advance_tangential_history(delta_s, c.n, v_t, dt);
  const Real s_max = p.friction * c.overlap * p.slip_factor;
  const Real inv_s_max = s_max > Real(0) ? Real(1) / s_max : Real(0);
  const Real s = norm(ds);
  const Real inv_s = s > Real(0) ? Real(1) / s : Real(0);
  const bool sliding = s > s_max;
  Vec3T<Real> f_s{};
  if (s > Real(0) && s_max > Real(0)) {
    // Sliding: exactly the Coulomb limit; sticking: 0 <= slack <= 1 (the product can round
    // just past 1 when s is at s_max, and is inf for an s_max whose inverse overflows).
    Real slack = sliding ? Real(0) : Real(1) - s * inv_s_max;
    slack = slack > Real(0) ? slack : Real(0);
    const Real ft = p.friction * fn * (Real(1) - slack * real_sqrt(slack));
    f_s = (-ft * inv_s) * ds;
  }
  if (sliding) ds = (s_max * inv_s) * ds;  // the history stays on the Coulomb limit
  delta_s = ds;
  out.force += f_s;
  out.torque = cross((-c.arm) * c.n, f_s);

  // Rolling friction M = -mu_r |F_n| w_rel/|w_rel|. Its magnitude is capped so that it can
  // at most stop the relative rotation within the step, never reverse it: each of the c_i
  // contacts of i takes a 1/c_i share, |M| dt (c_i/I_i + c_j/I_j) <= |w_rel|, so that k
  // contacts acting on the same spin cannot add up to a reversal (c is counted at the
  // previous step: a grain that gains contacts within the step can overshoot, only while
  // the cap binds, |w_rel| below about mu_r |F_n| c dt / I). The cap is symmetric in
  // i and j. As a factor of w_rel: M = -min(mu_r |F_n| / |w_rel|, 1 / (dt (c_i/I_i +
  // c_j/I_j))) w_rel, whose second term does not wait for |w_rel|.
  const Real w = norm(c.w_rel);
  if (w > Real(0)) {
    const Real free_spin = p.rolling * fn / w;
    const Real stop = Real(1) / (dt * c.inv_inertia_sum);
    out.torque += (-(free_spin < stop ? free_spin : stop)) * c.w_rel;
  }
  return out;
}

}  // namespace engine
