#include "app/bench_scenes.hpp"

#include <algorithm>
#include <numeric>
#include <random>

namespace app {

engine::Scene eighth_scene(const engine::Scene& base) {
  engine::Scene s = base;
  s.name = "base_case_eighth";
  s.drum.radius *= 0.5;
  s.drum.length *= 0.5;
  s.particles.count = engine::particle_count_from_fill(s.particles.fill, s.drum.radius,
                                                       s.drum.length, s.particles.packing_fraction,
                                                       s.particles.diameter);
  s.baffles.plates = engine::resolve_plates(s.baffles, s.drum);
  return s;
}

engine::Scene long_drum_scene(const engine::Scene& base, int copies, std::int64_t bed_particles) {
  engine::Scene s = base;
  s.name = "base_case_long_x" + std::to_string(copies);
  s.drum.length *= copies;
  s.baffles.arrangement = engine::Arrangement::None;
  s.baffles.plates.clear();
  s.particles.count = bed_particles * copies;
  return s;
}

BedState tile_along_axis(const engine::Snapshot& bed, int copies, double length) {
  BedState out;
  const std::size_t n = bed.position.size();
  out.position.reserve(n * copies);
  for (int c = 0; c < copies; ++c) {
    for (std::size_t i = 0; i < n; ++i) {
      const engine::Vec3 x = bed.position[i];
      out.position.push_back(engine::Vec3{x.x, x.y, x.z + c * length});
      out.velocity.push_back(bed.velocity.empty() ? engine::Vec3{} : bed.velocity[i]);
      out.angular_velocity.push_back(bed.angular_velocity.empty() ? engine::Vec3{}
                                                                  : bed.angular_velocity[i]);
      out.radius.push_back(bed.radius[i]);
    }
  }
  return out;
}

void shuffle_particles(BedState& bed, unsigned seed) {
  std::vector<std::size_t> order(bed.position.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::mt19937 rng(seed);
  std::shuffle(order.begin(), order.end(), rng);
  BedState out;
  for (const std::size_t k : order) {
    out.position.push_back(bed.position[k]);
    out.velocity.push_back(bed.velocity[k]);
    out.angular_velocity.push_back(bed.angular_velocity[k]);
    out.radius.push_back(bed.radius[k]);
  }
  bed = std::move(out);
}

}  // namespace app
