#pragma once
// The scenes `tumbler bench` times, derived from the base case.
#include "engine/scene.hpp"
#include "engine/simulation.hpp"

#include <vector>

namespace app {

// The base drum halved in radius and length, same fill and grains (1,754 particles).
engine::Scene eighth_scene(const engine::Scene& base);

// The base drum `copies` times as long, without baffles, holding `copies` copies of a
// settled base-case bed end to end. Same fill, grains and bed depth as the base case, so
// the work per particle-step stays that of the base case (less the plates) while the
// particle count grows: 7 copies ~ 1e5 particles, 71 ~ 1e6, 713 ~ 1e7.
engine::Scene long_drum_scene(const engine::Scene& base, int copies, std::int64_t bed_particles);

// The bed state for long_drum_scene: copy c shifted by c L along the axis. The flat faces
// the end caps gave the bed (settled, or flowing with bench --flow-time) meet without
// overlaps.
struct BedState {
  std::vector<engine::Vec3> position, velocity, angular_velocity;
  std::vector<double> radius;
};
BedState tile_along_axis(const engine::Snapshot& bed, int copies, double length);

// The bed's particles in a random order (seeded; each particle's state moves as one): the
// memory layout of a bed that has mixed for a while, where a particle's neighbours sit
// anywhere in the arrays, instead of the settled lattice's nearly spatial order (bench
// --shuffled), as a long mixing run leaves it without sorts (scripts/particle_order.py).
// The CPU backend sorts its particles by cell at its first rebuild and every
// neighbours.reorder_every after, and the CUDA backend before its first step and then at
// the same cadence, so the shuffle lasts only until then; `--reorder-every 0`
// keeps it.
void shuffle_particles(BedState& bed, unsigned seed);

}  // namespace app
