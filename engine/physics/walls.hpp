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
  TUMBLER_HD int count() const { return kFixedWalls + plate_count; }
};

// Contact of a sphere (centre x, radius a) with wall w when the drum has turned by theta.
TUMBLER_HD WallContact wall_contact(const WallSet& walls, int w, Vec3 x, double a,
                                    double theta) {
  if (w == 0) return cylinder_contact(x, a, walls.drum_radius);
  if (w == 1) return cap_contact(x, a, 0.0, true);
  if (w == 2) return cap_contact(x, a, walls.drum_length, false);
  const WallPlate& p = walls.plates[w - kFixedWalls];
  const double angle = p.phi + theta;
  return plate_contact(x, a, cos(angle), sin(angle), p.r_inner, p.r_outer, p.z_begin, p.z_end,
                       walls.plate_thickness);
}

}  // namespace engine
