#include "app/bench_scenes.hpp"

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

}  // namespace app
