#pragma once
// The set of analytic walls of one scene, as a trivially copyable struct that a CUDA
// kernel can take by value. Wall w: 0 = cylinder, 1 = left cap (z = 0), 2 = right cap
// (z = L), 3 + k = plate k. Every particle has one history slot per wall (walls are few
// and checked every step, so no wall list needs rebuilding as the plates turn).
#include "engine/core/hd.hpp"
#include "engine/core/vec3.hpp"
#include "engine/physics/wall_geometry.hpp"

namespace engine {

inline constexpr int kMaxPlates = 16;
inline constexpr int kFixedWalls = 3;

struct WallPlate {
  double phi, r_inner, r_outer, z_begin, z_end;
};

struct WallSet {
  double drum_radius = 0.0;
  double drum_length = 0.0;
  double plate_thickness = 0.0;
  int plate_count = 0;
  WallPlate plates[kMaxPlates] = {};
  // Lab-frame direction of each plate at the current drum angle (see turn_walls): the
  // trigonometry is done once per step, not once per particle.
  double cos_a[kMaxPlates] = {};
  double sin_a[kMaxPlates] = {};
  TUMBLER_HD int count() const { return kFixedWalls + plate_count; }
};

// Points every plate of the set at its lab angle phi + theta.
TUMBLER_HD void turn_walls(WallSet& walls, double theta) {
  for (int k = 0; k < walls.plate_count; ++k) {
    const double angle = walls.plates[k].phi + theta;
    walls.cos_a[k] = cos(angle);
    walls.sin_a[k] = sin(angle);
  }
}

// Contact with plate k pointing along (cos_a, sin_a) in the lab frame.
TUMBLER_HD WallContact plate_wall_contact(const WallSet& walls, int k, Vec3 x, double a,
                                          double cos_a, double sin_a) {
  const WallPlate& p = walls.plates[k];
  return plate_contact(x, a, cos_a, sin_a, p.r_inner, p.r_outer, p.z_begin, p.z_end,
                       walls.plate_thickness);
}

// Contact of a sphere (centre x, radius a) with wall w, the plates as last turned.
TUMBLER_HD WallContact wall_contact(const WallSet& walls, int w, Vec3 x, double a) {
  if (w == 0) return cylinder_contact(x, a, walls.drum_radius);
  if (w == 1) return cap_contact(x, a, 0.0, true);
  if (w == 2) return cap_contact(x, a, walls.drum_length, false);
  const int k = w - kFixedWalls;
  return plate_wall_contact(walls, k, x, a, walls.cos_a[k], walls.sin_a[k]);
}

}  // namespace engine
