#include "engine/packing.hpp"

#include <cmath>
#include <string>

#include "engine/errors.hpp"
#include "engine/physics/wall_geometry.hpp"

namespace engine {

namespace {
// Lattice spacing and jitter in units of the largest diameter: loose enough that no two
// particles overlap at the start, random enough that the bed settles without a crystal.
constexpr double kSpacing = 1.06;
constexpr double kJitter = 0.02;
constexpr double kWallMargin = 0.03;

// Sites of the cubic lattice that keep a particle of the largest size clear of the
// cylinder, the caps and every plate (plates at their drum-frame angles, theta = 0), at
// most n of them.
struct Site {
  double y, x, z;
};

std::vector<Site> lattice_sites(const Scene& scene, std::size_t n) {
  const double d = scene.particles.diameter;
  const double spread = scene.particles.diameter_spread;
  const double d_max = d * (1.0 + spread);
  const double a_max = 0.5 * d_max;
  const double R = scene.drum.radius;
  const double L = scene.drum.length;
  const double h = kSpacing * d_max;
  const double margin = kWallMargin * d_max;

  std::vector<Site> sites;
  const int nxy = static_cast<int>(std::floor(2.0 * R / h)) + 1;
  const int nz = static_cast<int>(std::floor((L - 2.0 * (a_max + margin)) / h)) + 1;
  // Bottom up: lowest layers first, then x, then z, so the bed starts as compact as the
  // lattice allows; layers above the last one needed are never generated.
  for (int iy = 0; iy < nxy && sites.size() < n; ++iy) {
    for (int ix = 0; ix < nxy; ++ix) {
      for (int iz = 0; iz < nz; ++iz) {
        const Vec3 p{-R + a_max + margin + ix * h, -R + a_max + margin + iy * h,
                     a_max + margin + iz * h};
        if (std::sqrt(p.x * p.x + p.y * p.y) > R - a_max - margin) continue;
        if (p.z > L - a_max - margin) continue;
        bool clear = true;
        for (const Plate& pl : scene.baffles.plates) {
          const WallContact c = plate_contact(p, a_max + margin + 0.5 * kJitter * d_max,
                                              std::cos(pl.phi), std::sin(pl.phi), pl.r_inner,
                                              pl.r_outer, pl.z_begin, pl.z_end,
                                              scene.baffles.thickness);
          if (c.touching) clear = false;
        }
        if (clear) sites.push_back({p.y, p.x, p.z});
      }
    }
  }
  return sites;
}

}  // namespace

std::size_t lattice_capacity(const Scene& scene, std::size_t needed) {
  return lattice_sites(scene, needed).size();
}

std::string lattice_shortfall(const Scene& scene) {
  const auto n = static_cast<std::size_t>(scene.particles.count);
  const std::size_t held = lattice_capacity(scene, n);
  if (held >= n) return {};
  return "the drum holds only " + std::to_string(held) +
         " particles in the loose starting lattice, but " + std::to_string(n) +
         " were asked for (lower the fill or the count)";
}

InitialPacking initial_packing(const Scene& scene) {
  const auto n = static_cast<std::size_t>(scene.particles.count);
  const double d = scene.particles.diameter;
  const double spread = scene.particles.diameter_spread;
  const double d_max = d * (1.0 + spread);
  const std::vector<Site> sites = lattice_sites(scene, n);
  if (sites.size() < n) throw InputError("", "/particles", lattice_shortfall(scene));

  SeededUniform rng(scene.seed);
  InitialPacking out;
  out.position.reserve(n);
  out.radius.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Site& s = sites[i];
    const double jx = (rng.next() - 0.5) * kJitter * d_max;
    const double jy = (rng.next() - 0.5) * kJitter * d_max;
    const double jz = (rng.next() - 0.5) * kJitter * d_max;
    out.position.push_back(Vec3{s.x + jx, s.y + jy, s.z + jz});
    const double di = spread > 0.0 ? d * (1.0 + spread * (2.0 * rng.next() - 1.0)) : d;
    out.radius.push_back(0.5 * di);
  }
  return out;
}

}  // namespace engine
