#pragma once
// The CUDA backend's uniform grid of cubic cells over the drum's box, host and device, so
// that the CPU tests check the functions the kernels run (tests/test_cell_grid.cpp).
//
// Cells are numbered with one axis fastest (GridSpec::order): the counting sort of the
// rebuild lists the particles in that order, and the sort by cell (reorder_kernels.cuh)
// lays the arrays out in it, so it decides which grains share a warp. The default, x
// fastest, then y, then z, makes a warp a row across the drum. CellOrder::Axial (z, the
// drum's axis, fastest, then x, then y) makes a warp a row along the axis, the order of the
// initial lattice (engine/packing.cpp): at 996,130 particles the settled lattice's order
// stepped 6 % faster than the same bed sorted x fastest (bench/RESULTS.md, session 28),
// and a row along the axis keeps a warp's grains at one distance from the shell. Timed in
// session 29 (H100, `tumbler bench --cell-order axial`, bench/RESULTS.md): 3-4 % faster on
// shuffled base-case beds, 1-4 % slower after 0.5 s of flow and at 1e6 particles, so x
// fastest stays the default. The order changes no result, since the neighbour rows are
// sorted by partner id whatever the arrays' order.
#include <cmath>

#include "engine/core/hd.hpp"
#include "engine/core/vec3.hpp"
#include "engine/cuda_execution.hpp"

namespace engine::cuda {

struct GridSpec {
  double origin[3];
  double cell;
  int dims[3];
  // order[0] the fastest axis (0 x, 1 y, 2 z), order[2] the slowest.
  int order[3] = {0, 1, 2};
  TUMBLER_HD int cells() const { return dims[0] * dims[1] * dims[2]; }
};

// Numbers g's cells in the order `o` names: x, y, z (x fastest) or z, x, y (axial).
inline void set_cell_order(GridSpec& g, CellOrder o) {
  const int xyz[3] = {0, 1, 2}, axial[3] = {2, 0, 1};
  const int* order = o == CellOrder::Axial ? axial : xyz;
  for (int a = 0; a < 3; ++a) g.order[a] = order[a];
}

// The cell coordinate of v along `axis`, clamped to the grid (a grain outside the box,
// which the instability check stops, still lands in a cell).
TUMBLER_HD int cell_coord(const GridSpec& g, double v, int axis) {
  const double c = std::floor((v - g.origin[axis]) / g.cell);
  if (!(c >= 0.0)) return 0;
  if (c >= g.dims[axis] - 1) return g.dims[axis] - 1;
  return static_cast<int>(c);
}

// The linear index of the cell with coordinates c[axis].
TUMBLER_HD int cell_index(const GridSpec& g, const int c[3]) {
  const int f = g.order[0], m = g.order[1], s = g.order[2];
  return (c[s] * g.dims[m] + c[m]) * g.dims[f] + c[f];
}

TUMBLER_HD int cell_of(const GridSpec& g, Vec3 x) {
  const int c[3] = {cell_coord(g, x.x, 0), cell_coord(g, x.y, 1), cell_coord(g, x.z, 2)};
  return cell_index(g, c);
}

// Run q (0..8) of the 27 cells around the cell with coordinates c: the cells that differ
// in the two slower axes by (q / 3 - 1, q % 3 - 1) and in the fastest by -1..+1, clamped
// to the grid. They are consecutive cells, so their particles are one range of the
// counting sort: cell_start[first] .. cell_start[last + 1]. False (no cells) where the run
// lies outside the grid.
TUMBLER_HD bool cell_run(const GridSpec& g, const int c[3], int q, int& first, int& last) {
  const int f = g.order[0], m = g.order[1], s = g.order[2];
  int at[3];
  at[s] = c[s] - 1 + q / 3;
  at[m] = c[m] - 1 + q % 3;
  if (at[s] < 0 || at[s] >= g.dims[s] || at[m] < 0 || at[m] >= g.dims[m]) return false;
  at[f] = c[f] > 0 ? c[f] - 1 : 0;
  first = cell_index(g, at);
  at[f] = c[f] + 1 < g.dims[f] ? c[f] + 1 : g.dims[f] - 1;
  last = cell_index(g, at);
  return true;
}

}  // namespace engine::cuda
