#pragma once
// Analytic walls of the drum (SPEC §2), shared by both backends: the cylinder, the two end
// caps and the flat baffle plates. All in the lab frame: the drum turns about z by theta,
// so a plate at drum-frame angle phi lies at lab angle phi + theta; the caller passes
// cos/sin of that angle. Each function returns the closest wall point and the unit normal
// from the wall towards the particle centre; the contact law does the rest with R_j -> inf.
#include "engine/core/hd.hpp"
#include "engine/core/vec3.hpp"

namespace engine {

struct WallContact {
  bool touching = false;
  double overlap = 0.0;  // > 0 when touching; when not, 0 or the negative gap (unused)
  Vec3 n;                // unit, wall -> particle
  Vec3 point;            // contact point on the wall surface (its velocity is omega x point)
};

// Relative margin of the squared-distance early-outs below: far enough from the contact
// boundary that the exact test (with its square root) could not decide otherwise, so the
// early-out changes no result, only skips the root and the division for the many grains
// nowhere near a wall (each is tens of instructions on the GPU).
constexpr double kFarMargin = 1e-9;

// Inner surface of the cylinder r = R.
TUMBLER_HD WallContact cylinder_contact(Vec3 x, double radius, double drum_radius) {
  WallContact c;
  const double r2 = x.x * x.x + x.y * x.y;
  const double inner = drum_radius - radius;
  if (inner > 0.0 && r2 < inner * inner * (1.0 - kFarMargin)) return c;
  const double r = sqrt(r2);
  c.overlap = r + radius - drum_radius;
  if (c.overlap <= 0.0 || r <= 0.0) return c;
  c.touching = true;
  const double inv_r = 1.0 / r;
  c.n = Vec3{-x.x * inv_r, -x.y * inv_r, 0.0};
  c.point = Vec3{drum_radius * x.x * inv_r, drum_radius * x.y * inv_r, x.z};
  return c;
}

// End cap z = z_cap, facing +z (left, z_cap = 0) or -z (right, z_cap = L).
TUMBLER_HD WallContact cap_contact(Vec3 x, double radius, double z_cap, bool faces_plus_z) {
  WallContact c;
  const double gap = faces_plus_z ? x.z - z_cap : z_cap - x.z;
  c.overlap = radius - gap;
  if (c.overlap <= 0.0) return c;
  c.touching = true;
  c.n = Vec3{0.0, 0.0, faces_plus_z ? 1.0 : -1.0};
  c.point = Vec3{x.x, x.y, z_cap};
  return c;
}

// A rectangular plate in the plane through the z axis at lab angle (cos_a, sin_a),
// radially [r_inner, r_outer], axially [z_begin, z_end], thickness t (0: two-sided thin
// plate). The closest point of the rectangle is found by clamping, so faces, edges and
// corners are all handled; with t > 0 the plate is the rectangle inflated by t/2.
TUMBLER_HD WallContact plate_contact(Vec3 x, double radius, double cos_a, double sin_a,
                                     double r_inner, double r_outer, double z_begin,
                                     double z_end, double thickness) {
  WallContact c;
  const double s = x.x * cos_a + x.y * sin_a;     // along the plate, radially
  const double h = -x.x * sin_a + x.y * cos_a;    // off the plate's plane
  const double s_c = s < r_inner ? r_inner : (s > r_outer ? r_outer : s);
  const double z_c = x.z < z_begin ? z_begin : (x.z > z_end ? z_end : x.z);
  const Vec3 q{s_c * cos_a, s_c * sin_a, z_c};
  const Vec3 d = x - q;
  const double half = 0.5 * thickness;
  const double reach = radius + half;
  const double dist2 = norm2(d);
  if (dist2 > reach * reach * (1.0 + kFarMargin)) return c;
  const double dist = sqrt(dist2);
  c.overlap = radius + half - dist;
  if (c.overlap <= 0.0) return c;
  c.touching = true;
  if (dist > 0.0) {
    c.n = (1.0 / dist) * d;
  } else {  // centre exactly on the mid-plane: push out along the side it came from
    const double side = h < 0.0 ? -1.0 : 1.0;
    c.n = Vec3{-sin_a * side, cos_a * side, 0.0};
  }
  c.point = q + half * c.n;
  return c;
}

// Velocity of a point of the drum (rigid rotation omega about z).
TUMBLER_HD Vec3 drum_velocity(Vec3 point, double omega) {
  return Vec3{-omega * point.y, omega * point.x, 0.0};
}

}  // namespace engine
