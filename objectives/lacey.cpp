// Lacey mixing index (SPEC §6). See lacey.hpp for the definitions.
//
// Edge cases (chosen so that no NaN ever leaves these functions; an optimiser or a CSV
// writer downstream should never have to special-case them):
//  - No cell holds n_min particles (counted_cells == 0): index = 0, s2 = 0, n = 0. There is
//    no evidence of mixing, and 0 is what a segregated bed would report.
//  - A single species (p == 0 or p == 1, so s0^2 == 0): index = 1. There is nothing to mix;
//    every cell already has the bulk composition.
//  - Denominator s0^2 - sr^2 <= 0 (only when every counted cell holds one particle, n == 1):
//    segregated and random states are indistinguishable at that scale; index = 0.
#include "objectives/lacey.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>

namespace objectives {

LaceyResult lacey_from_counts(const std::vector<int>& count_a, const std::vector<int>& count_total,
                              double p, int n_min) {
  if (count_a.size() != count_total.size())
    throw std::invalid_argument("lacey_from_counts: count_a and count_total differ in size");
  LaceyResult r;
  r.p = p;
  r.s0_2 = p * (1.0 - p);

  // An empty cell says nothing about composition, so at least one particle is required even
  // when the caller passes n_min <= 0.
  const int threshold = std::max(n_min, 1);
  double weighted_sq = 0.0;  // sum_c n_c (x_c - p)^2
  long long particles = 0;   // sum_c n_c over counted cells
  for (std::size_t c = 0; c < count_total.size(); ++c) {
    const int n_c = count_total[c];
    if (n_c < threshold) continue;
    const double x_c = static_cast<double>(count_a[c]) / n_c;
    weighted_sq += n_c * (x_c - p) * (x_c - p);
    particles += n_c;
    ++r.counted_cells;
  }
  if (r.counted_cells == 0) return r;  // index 0, see the header comment of this file

  r.s2 = weighted_sq / static_cast<double>(particles);
  r.mean_per_cell = static_cast<double>(particles) / r.counted_cells;
  r.sr_2 = r.s0_2 / r.mean_per_cell;
  if (r.s0_2 <= 0.0) {
    r.index = 1.0;
    return r;
  }
  const double denom = r.s0_2 - r.sr_2;
  r.index = denom > 0.0 ? (r.s0_2 - r.s2) / denom : 0.0;
  return r;
}

namespace {

// Overall A fraction over all particles given (cells that do not count still enter p).
double fraction_a(const std::vector<std::uint8_t>& species) {
  if (species.empty()) return 0.0;
  std::size_t a = 0;
  for (std::uint8_t s : species) a += (s == 0);
  return static_cast<double>(a) / species.size();
}

// Index of the cell holding coordinate v in [lo, lo + n*h), clamped into [0, n-1] so that
// particles just outside the box (overlapping a wall, round-off) land in the border cell
// instead of being dropped.
int cell_of(double v, double lo, double h, int n) {
  const double f = std::floor((v - lo) / h);
  if (!(f >= 0.0)) return 0;  // also catches NaN
  if (f >= n - 1) return n - 1;
  return static_cast<int>(f);
}

void check_sizes(const std::vector<engine::Vec3>& position,
                 const std::vector<std::uint8_t>& species) {
  if (position.size() != species.size())
    throw std::invalid_argument("lacey: position and species differ in size");
}

}  // namespace

LaceyResult lacey_index_cells(const std::vector<engine::Vec3>& position,
                              const std::vector<std::uint8_t>& species, double drum_radius,
                              double drum_length, double cell_size, int n_min) {
  check_sizes(position, species);
  if (!(cell_size > 0.0) || !(drum_radius > 0.0) || !(drum_length > 0.0))
    throw std::invalid_argument("lacey_index_cells: radius, length and cell size must be > 0");
  // The grid is laid out symmetrically: cell faces lie on the planes x = 0, y = 0 and on
  // the species split plane z = L/2, so no cell straddles the initial interface and the
  // segregated start gives M = 0 whatever the cell size. It covers the drum box (the outer
  // cells may stick out past it, which only matters for which particles share a cell).
  const int hx = std::max(1, static_cast<int>(std::ceil(drum_radius / cell_size)));
  const int hz = std::max(1, static_cast<int>(std::ceil(0.5 * drum_length / cell_size)));
  const int nx = 2 * hx, nz = 2 * hz;
  const double x0 = -hx * cell_size, z0 = 0.5 * drum_length - hz * cell_size;
  const std::size_t ncells = static_cast<std::size_t>(nx) * nx * nz;
  std::vector<int> count_a(ncells, 0), count_total(ncells, 0);
  for (std::size_t i = 0; i < position.size(); ++i) {
    const int ix = cell_of(position[i].x, x0, cell_size, nx);
    const int iy = cell_of(position[i].y, x0, cell_size, nx);
    const int iz = cell_of(position[i].z, z0, cell_size, nz);
    const std::size_t c = (static_cast<std::size_t>(iz) * nx + iy) * nx + ix;
    ++count_total[c];
    count_a[c] += (species[i] == 0);
  }
  return lacey_from_counts(count_a, count_total, fraction_a(species), n_min);
}

LaceyResult lacey_index_axial(const std::vector<engine::Vec3>& position,
                              const std::vector<std::uint8_t>& species, double drum_length,
                              int n_slices, int n_min) {
  check_sizes(position, species);
  if (n_slices < 1 || !(drum_length > 0.0))
    throw std::invalid_argument("lacey_index_axial: need n_slices >= 1 and length > 0");
  const double h = drum_length / n_slices;
  std::vector<int> count_a(n_slices, 0), count_total(n_slices, 0);
  for (std::size_t i = 0; i < position.size(); ++i) {
    const int s = cell_of(position[i].z, 0.0, h, n_slices);
    ++count_total[s];
    count_a[s] += (species[i] == 0);
  }
  return lacey_from_counts(count_a, count_total, fraction_a(species), n_min);
}

}  // namespace objectives
