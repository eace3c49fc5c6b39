#pragma once
// Per-particle quantities both backends need besides the contact law: a solid sphere's
// moment of inertia, its kinetic energy, and the escape test of the stability check
// (engine/simulation.cpp). One definition, so the CPU and CUDA diagnostics cannot drift.
#include <cmath>

#include "engine/core/hd.hpp"
#include "engine/core/vec3.hpp"

namespace engine {

// I = (2/5) m r^2 of a homogeneous sphere.
TUMBLER_HD double sphere_inertia(double mass, double radius) {
  return 0.4 * mass * radius * radius;
}

// Translational plus rotational kinetic energy from the inverse mass and inertia the
// backends store.
TUMBLER_HD double kinetic_energy(Vec3 v, Vec3 w, double inv_mass, double inv_inertia) {
  return 0.5 * norm2(v) / inv_mass + 0.5 * norm2(w) / inv_inertia;
}

// A particle is counted as escaped once its centre is more than one diameter outside the
// cylinder or a cap: contacts can push a grain a fraction of a diameter into a wall, never
// a whole one. Written so that a NaN position counts as escaped.
TUMBLER_HD bool escaped_drum(Vec3 x, double radius, double drum_radius, double drum_length) {
  const double dia = 2.0 * radius;
  const double r = sqrt(x.x * x.x + x.y * x.y);
  return !(r <= drum_radius + dia && x.z >= -dia && x.z <= drum_length + dia);
}

}  // namespace engine
