#pragma once
// Dynamic angle of repose of a rotating bed: the slope of its free surface in the x-y
// (end-view) plane, from the top-most particles of narrow columns across the middle of
// the bed, fitted by a straight line.
#include <vector>

#include "engine/core/vec3.hpp"

namespace objectives {

struct ReposeResult {
  // Inclination of the surface to the horizontal [deg], positive when it rises towards +x
  // (a drum turning counter-clockwise seen from +z lifts its bed on the +x side).
  double angle_degrees = 0.0;
  int columns_used = 0;
  double fit_rms = 0.0;        // RMS residual of the surface points about the line [m]
};

ReposeResult dynamic_angle_of_repose(const std::vector<engine::Vec3>& position,
                                     const std::vector<double>& radius, double drum_radius);

}  // namespace objectives
