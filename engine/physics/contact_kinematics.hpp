#pragma once
// Builds the ContactKinematics of a particle-particle or particle-wall contact from the
// particle states, identically for both backends.
#include "engine/core/hd.hpp"
#include "engine/core/vec3.hpp"
#include "engine/physics/contact_law.hpp"
#include "engine/physics/wall_geometry.hpp"

namespace engine {

struct ParticleState {
  Vec3 x, v, w;
  double radius;
  double inv_inertia;
  int contacts;  // touching contacts (particles + walls) at the previous step
};

// The particle's share of the rolling-friction cap (see contact_law.hpp).
TUMBLER_HD double rolling_share(const ParticleState& p) {
  return (p.contacts > 1 ? p.contacts : 1) * p.inv_inertia;
}

// Whether spheres (xi, ri) and (xj, rj) overlap, in the precision of the contact law: the
// one touching test of both backends (the CUDA step sorts out the touching pairs with it
// before evaluating them).
template <class Real = double>
TUMBLER_HD bool spheres_touch(Vec3 xi, double ri, Vec3 xj, double rj) {
  const Vec3T<Real> d = vec3_cast<Real>(xi - xj);
  const Real dist2 = norm2(d);
  const Real reach = static_cast<Real>(ri) + static_cast<Real>(rj);
  return !(dist2 >= reach * reach || dist2 <= Real(0));
}

// Returns false when i and j do not touch. Written so that swapping i and j negates n,
// v_rel and w_rel exactly (see contact_law.hpp). In float the separation x_i - x_j is
// formed in double (the positions are double) and then rounded, so only the contact's
// own small numbers are float; the rounding of a negated double is the negated rounding,
// so the antisymmetry holds in either precision.
template <class Real>
TUMBLER_HD bool pair_kinematics(const ParticleState& i, const ParticleState& j,
                                ContactKinematicsT<Real>& k) {
  if (!spheres_touch<Real>(i.x, i.radius, j.x, j.radius)) return false;
  const Vec3T<Real> d = vec3_cast<Real>(i.x - j.x);
  const Real dist2 = norm2(d);
  const Real ri = static_cast<Real>(i.radius), rj = static_cast<Real>(j.radius);
  const Real reach = ri + rj;
  const Real dist = real_sqrt(dist2);
  k.n = (Real(1) / dist) * d;
  k.overlap = reach - dist;
  k.rbar = ri * rj / reach;
  k.arm = ri;
  // Contact point of i is x_i - R_i n, of j is x_j + R_j n.
  const Vec3T<Real> ci = vec3_cast<Real>(i.v) + cross(vec3_cast<Real>(i.w), (-ri) * k.n);
  const Vec3T<Real> cj = vec3_cast<Real>(j.v) + cross(vec3_cast<Real>(j.w), rj * k.n);
  k.v_rel = ci - cj;
  k.w_rel = vec3_cast<Real>(i.w) - vec3_cast<Real>(j.w);
  k.inv_inertia_sum = static_cast<Real>(rolling_share(i) + rolling_share(j));
  return true;
}

// The wall is a rigid body turning with omega about z: its contact point moves with
// omega x point, and its angular velocity (0, 0, omega) enters the rolling friction. The
// wall geometry (closest point, normal, overlap) is always double; Real is the precision
// of the contact's kinematics and law.
template <class Real = double>
TUMBLER_HD ContactKinematicsT<Real> wall_kinematics(const ParticleState& i, const WallContact& wc,
                                                    double omega) {
  ContactKinematicsT<Real> k;
  const Real ri = static_cast<Real>(i.radius);
  k.n = vec3_cast<Real>(wc.n);
  k.overlap = static_cast<Real>(wc.overlap);
  k.rbar = ri;
  k.arm = ri;
  const Vec3T<Real> ci = vec3_cast<Real>(i.v) + cross(vec3_cast<Real>(i.w), (-ri) * k.n);
  k.v_rel = ci - vec3_cast<Real>(drum_velocity(wc.point, omega));
  k.w_rel = vec3_cast<Real>(i.w) - vec3_cast<Real>(Vec3{0.0, 0.0, omega});
  k.inv_inertia_sum = static_cast<Real>(rolling_share(i));
  return k;
}

}  // namespace engine
