#include "engine/scene.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace engine {

namespace {
constexpr double kPi = 3.141592653589793238462643383279502884;
}

TimeStepCriteria time_step_criteria(const Scene& scene) {
  // The smallest particle sets both limits.
  const ContactSpec& c = scene.particle_particle;
  const double radius = 0.5 * scene.particles.diameter * (1.0 - scene.particles.diameter_spread);
  const double rho = scene.particles.density;
  const double nu = c.poisson_ratio;
  const double shear_modulus = c.youngs_modulus / (2.0 * (1.0 + nu));
  const double e = c.youngs_modulus / (1.0 - nu * nu);
  const double mass = rho * 4.0 / 3.0 * kPi * radius * radius * radius;
  TimeStepCriteria out;
  out.rayleigh = kPi * radius / (0.8766 + 0.163 * nu) * std::sqrt(rho / shear_modulus);
  // The Hertz step of the stiffer contact type: a wall stiffer than the grains makes the
  // particle-wall contact the binding one (composite modulus, see physics_setup.hpp).
  const ContactSpec& w = scene.particle_wall;
  const double e_wall = 2.0 / ((1.0 - nu * nu) / c.youngs_modulus +
                               (1.0 - w.poisson_ratio * w.poisson_ratio) / w.youngs_modulus);
  out.hertz = 0.1 * std::sqrt(mass / ((2.0 / 3.0) * std::max(e, e_wall) * (0.1 * radius)));
  return out;
}

std::int64_t particle_count_from_fill(double fill, double radius, double length,
                                      double packing_fraction, double diameter) {
  const double bed_solid = fill * kPi * radius * radius * length * packing_fraction;
  const double sphere = kPi * diameter * diameter * diameter / 6.0;
  const double n = bed_solid / sphere;
  // Saturates rather than overflowing llround (an absurd drum): callers compare against
  // kMaxParticleCount.
  if (!(n < 9e18)) return std::numeric_limits<std::int64_t>::max();
  return static_cast<std::int64_t>(std::llround(n));
}

std::vector<Plate> resolve_plates(const BaffleSpec& b, const DrumSpec& drum) {
  std::vector<Plate> plates;
  if (b.arrangement == Arrangement::None) return plates;
  if (b.arrangement == Arrangement::Custom) return b.plates;
  const double width = b.width_ratio * drum.radius;
  const double lb = (b.arrangement == Arrangement::Traditional ? 1.0 : b.length_ratio) * drum.length;
  for (int k = 0; k < b.count; ++k) {
    Plate p;
    p.phi = b.phase + 2.0 * kPi * k / b.count;
    p.r_inner = drum.radius - width;
    p.r_outer = drum.radius;
    // Alternate: even plates hang from the left cap, odd ones from the right cap.
    const bool left = b.arrangement == Arrangement::Traditional || k % 2 == 0;
    p.z_begin = left ? 0.0 : drum.length - lb;
    p.z_end = left ? lb : drum.length;
    plates.push_back(p);
  }
  return plates;
}

BaffleSpec baffles_turned_by(const BaffleSpec& baffles, double angle) {
  const double turn = std::remainder(angle, 2.0 * kPi);
  BaffleSpec out = baffles;
  out.phase += turn;
  for (Plate& p : out.plates) p.phi += turn;
  return out;
}

const char* to_string(Arrangement a) {
  switch (a) {
    case Arrangement::None: return "none";
    case Arrangement::Alternate: return "alternate";
    case Arrangement::Traditional: return "traditional";
    case Arrangement::Custom: return "custom";
  }
  return "?";
}

const char* to_string(SpeciesSplit s) { return s == SpeciesSplit::Axial ? "axial" : "radial"; }

const char* to_string(ForcePrecision p) { return p == ForcePrecision::Double ? "double" : "float"; }

}  // namespace engine
