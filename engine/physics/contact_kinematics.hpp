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

// Whether spheres (xi, ri) and (xj, rj) overlap: the one touching test of both backends
// (the CUDA step sorts out the touching pairs with it before evaluating them).
TUMBLER_HD bool spheres_touch(Vec3 xi, double ri, Vec3 xj, double rj) {
  const double dist2 = norm2(xi - xj);
  const double reach = ri + rj;
  return !(dist2 >= reach * reach || dist2 <= 0.0);
}

// Returns false when i and j do not touch. Written so that swapping i and j negates n,
// v_rel and w_rel exactly (see contact_law.hpp).
TUMBLER_HD bool pair_kinematics(const ParticleState& i, const ParticleState& j,
                                ContactKinematics& k) {
  if (!spheres_touch(i.x, i.radius, j.x, j.radius)) return false;
  const Vec3 d = i.x - j.x;
  const double dist2 = norm2(d);
  const double reach = i.radius + j.radius;
  const double dist = sqrt(dist2);
  k.n = (1.0 / dist) * d;
  k.overlap = reach - dist;
  k.rbar = i.radius * j.radius / reach;
  k.arm = i.radius;
  // Contact point of i is x_i - R_i n, of j is x_j + R_j n.
  const Vec3 ci = i.v + cross(i.w, (-i.radius) * k.n);
  const Vec3 cj = j.v + cross(j.w, j.radius * k.n);
  k.v_rel = ci - cj;
  k.w_rel = i.w - j.w;
  k.inv_inertia_sum = rolling_share(i) + rolling_share(j);
  return true;
}

// The wall is a rigid body turning with omega about z: its contact point moves with
// omega x point, and its angular velocity (0, 0, omega) enters the rolling friction.
TUMBLER_HD ContactKinematics wall_kinematics(const ParticleState& i, const WallContact& wc,
                                             double omega) {
  ContactKinematics k;
  k.n = wc.n;
  k.overlap = wc.overlap;
  k.rbar = i.radius;
  k.arm = i.radius;
  const Vec3 ci = i.v + cross(i.w, (-i.radius) * wc.n);
  k.v_rel = ci - drum_velocity(wc.point, omega);
  k.w_rel = i.w - Vec3{0.0, 0.0, omega};
  k.inv_inertia_sum = rolling_share(i);
  return k;
}

}  // namespace engine
