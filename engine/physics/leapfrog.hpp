#pragma once
// Leap-frog update (SPEC §4): velocities live at half steps, positions at whole steps.
//   v(n+1/2) = v(n-1/2) + dt (F(n)/m + g),  x(n+1) = x(n) + dt v(n+1/2),
//   w(n+1/2) = w(n-1/2) + dt T(n)/I.
// Forces at step n use the velocities v(n-1/2) (the usual DEM choice: the damping and
// slip lag by half a step, an O(dt) effect measured by the restitution validation).
#include "engine/core/hd.hpp"
#include "engine/core/vec3.hpp"

namespace engine {

TUMBLER_HD void leapfrog_update(Vec3& x, Vec3& v, Vec3& w, Vec3 force, Vec3 torque,
                                double inv_mass, double inv_inertia, Vec3 gravity, double dt) {
  v += dt * (inv_mass * force + gravity);
  w += (dt * inv_inertia) * torque;
  x += dt * v;
}

}  // namespace engine
