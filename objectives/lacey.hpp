#pragma once
// Lacey mixing index M = (s0^2 - s^2) / (s0^2 - sr^2) over sample cells (SPEC §6).
//   p     = fraction of species A over all particles given,
//   s0^2  = p (1 - p)                    (fully segregated),
//   sr^2  = p (1 - p) / n                (fully random; n = mean particles per counted cell),
//   s^2   = particle-count-weighted variance of the A fraction over counted cells.
// Only cells holding at least n_min particles count. Values from different cell sizes are
// not comparable, so the cell size travels with every M.
#include <cstdint>
#include <vector>

#include "engine/core/vec3.hpp"

namespace objectives {

struct LaceyResult {
  double index = 0.0;          // M
  double p = 0.0;              // fraction of A
  double s2 = 0.0;             // measured weighted variance
  double s0_2 = 0.0;           // segregated variance
  double sr_2 = 0.0;           // random variance
  int counted_cells = 0;
  double mean_per_cell = 0.0;  // n
};

// M from per-cell counts (count_a[c] of count_total[c] particles are species A); p is the
// overall A fraction of all particles (including those in cells that are not counted).
LaceyResult lacey_from_counts(const std::vector<int>& count_a, const std::vector<int>& count_total,
                              double p, int n_min);

// Regular 3D grid of cubes of edge cell_size covering the drum box [-R, R]^2 x [0, L], with
// cell faces on x = 0, y = 0 and z = L/2 (the split plane); a
// particle belongs to the cell holding its centre. species: 0 = A, 1 = B.
LaceyResult lacey_index_cells(const std::vector<engine::Vec3>& position,
                              const std::vector<std::uint8_t>& species, double drum_radius,
                              double drum_length, double cell_size, int n_min);

// The same over n_slices equal axial slices of [0, L].
LaceyResult lacey_index_axial(const std::vector<engine::Vec3>& position,
                              const std::vector<std::uint8_t>& species, double drum_length,
                              int n_slices, int n_min);

}  // namespace objectives
