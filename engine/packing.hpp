#pragma once
// Initial placement of the particles (SPEC §3): a loose cubic lattice, jittered, in a
// cylinder coaxial with the stationary drum, filled from the bottom up so the bed only
// has to fall a little while settling. Sites that would touch a baffle are skipped.
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "engine/core/vec3.hpp"
#include "engine/scene.hpp"

namespace engine {

struct InitialPacking {
  std::vector<Vec3> position;
  std::vector<double> radius;
};

// Throws InputError (path "/particles") when the drum cannot hold the particles.
InitialPacking initial_packing(const Scene& scene);

// How many of `needed` particles the starting lattice holds (at most `needed`), and why a
// scene's particles do not fit ("" when they do): the scene reader checks this, so a
// scene the packing would refuse is bad input of its file, found before anything runs.
std::size_t lattice_capacity(const Scene& scene, std::size_t needed);
std::string lattice_shortfall(const Scene& scene);

// Portable seeded uniform numbers: std::mt19937_64 is specified bit for bit by the
// standard, its distributions are not, so the mapping to [0, 1) is written here.
class SeededUniform {
 public:
  explicit SeededUniform(std::uint64_t seed) : engine_(seed) {}
  double next() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }  // [0, 1)

 private:
  std::mt19937_64 engine_;
};

}  // namespace engine
