#include "engine/physics_setup.hpp"

#include <stdexcept>
#include <string>

namespace engine {

ContactParams contact_params(const ContactSpec& c) {
  return make_contact_params(c.youngs_modulus, c.poisson_ratio, c.friction, c.rolling_friction,
                             c.damping);
}

ContactParams wall_contact_params(const ContactSpec& particle, const ContactSpec& wall) {
  ContactParams p = make_contact_params(particle.youngs_modulus, particle.poisson_ratio,
                                        wall.friction, wall.rolling_friction, wall.damping);
  const double np = particle.poisson_ratio, nw = wall.poisson_ratio;
  p.e_modulus = 2.0 / ((1.0 - np * np) / particle.youngs_modulus +
                       (1.0 - nw * nw) / wall.youngs_modulus);
  return p;
}

WallSet make_wall_set(const Scene& s) {
  WallSet w;
  w.drum_radius = s.drum.radius;
  w.drum_length = s.drum.length;
  w.plate_thickness = s.baffles.thickness;
  if (s.baffles.plates.size() > static_cast<std::size_t>(kMaxPlates)) {
    throw std::invalid_argument("at most " + std::to_string(kMaxPlates) + " baffle plates");
  }
  w.plate_count = static_cast<int>(s.baffles.plates.size());
  for (int k = 0; k < w.plate_count; ++k) {
    const Plate& p = s.baffles.plates[k];
    w.plates[k] = WallPlate{p.phi, p.r_inner, p.r_outer, p.z_begin, p.z_end};
  }
  return w;
}

double sphere_mass(double density, double radius) {
  constexpr double kPi = 3.141592653589793238462643383279502884;
  return density * 4.0 / 3.0 * kPi * radius * radius * radius;
}

}  // namespace engine
