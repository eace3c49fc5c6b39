// The CUDA backend's cell grid (engine/cuda/cell_grid.hpp), on the CPU: the numbering of
// the cells in either order and the 9 runs a neighbour row gathers from, against a direct
// enumeration of the 27 cells around a cell.
#include <gtest/gtest.h>

#include <random>
#include <set>

#include "engine/cuda/cell_grid.hpp"
#include "engine/cuda_execution.hpp"

using namespace engine;
using namespace engine::cuda;

namespace {

GridSpec grid(engine::CellOrder order) {
  GridSpec g{};
  g.origin[0] = -0.1, g.origin[1] = -0.2, g.origin[2] = 0.0;
  g.cell = 0.01;
  g.dims[0] = 5, g.dims[1] = 4, g.dims[2] = 7;  // unequal, so a swapped axis shows
  set_cell_order(g, order);  // the engine's numbering of either order
  return g;
}

}  // namespace

// x fastest, then y, then z: the numbering the backend used before the order was a choice.
TEST(CellGrid, TheDefaultNumbersXFastestThenYThenZ) {
  const GridSpec g = grid(engine::CellOrder::Xyz);
  for (int z = 0; z < g.dims[2]; ++z)
    for (int y = 0; y < g.dims[1]; ++y)
      for (int x = 0; x < g.dims[0]; ++x) {
        const int c[3] = {x, y, z};
        EXPECT_EQ(cell_index(g, c), (z * g.dims[1] + y) * g.dims[0] + x);
      }
  // A point's cell: floor((v - origin) / cell) per axis, clamped to the grid.
  EXPECT_EQ(cell_of(g, Vec3{-0.1 + 0.025, -0.2 + 0.015, 0.035}), (3 * 4 + 1) * 5 + 2);
  EXPECT_EQ(cell_of(g, Vec3{-5.0, 9.0, 0.5}), (6 * 4 + 3) * 5 + 0);
}

// Axial: consecutive cells step along z (the drum's axis), then x, then y.
TEST(CellGrid, TheAxialOrderNumbersZFastestThenXThenY) {
  const GridSpec g = grid(engine::CellOrder::Axial);
  for (int y = 0; y < g.dims[1]; ++y)
    for (int x = 0; x < g.dims[0]; ++x)
      for (int z = 0; z < g.dims[2]; ++z) {
        const int c[3] = {x, y, z};
        EXPECT_EQ(cell_index(g, c), (y * g.dims[0] + x) * g.dims[2] + z);
      }
}

// In either order: every cell has its own number in [0, cells), and the 9 runs around any
// cell are consecutive numbers that together are exactly the cells within one step on
// every axis that lie inside the grid, each once.
TEST(CellGrid, TheNineRunsAreTheTwentySevenNeighbourCells) {
  for (const engine::CellOrder order : {engine::CellOrder::Xyz, engine::CellOrder::Axial}) {
    const GridSpec g = grid(order);
    std::set<int> numbers;
    for (int x = 0; x < g.dims[0]; ++x)
      for (int y = 0; y < g.dims[1]; ++y)
        for (int z = 0; z < g.dims[2]; ++z) {
          const int c[3] = {x, y, z};
          const int k = cell_index(g, c);
          EXPECT_GE(k, 0);
          EXPECT_LT(k, g.cells());
          numbers.insert(k);

          std::set<int> expected;
          for (int dx = -1; dx <= 1; ++dx)
            for (int dy = -1; dy <= 1; ++dy)
              for (int dz = -1; dz <= 1; ++dz) {
                const int n[3] = {x + dx, y + dy, z + dz};
                bool inside = true;
                for (int a = 0; a < 3; ++a) inside = inside && n[a] >= 0 && n[a] < g.dims[a];
                if (inside) expected.insert(cell_index(g, n));
              }
          std::multiset<int> got;
          for (int q = 0; q < 9; ++q) {
            int first = 0, last = -1;
            if (!cell_run(g, c, q, first, last)) continue;
            EXPECT_LE(first, last);
            EXPECT_LE(last - first, 2);  // at most 3 cells along the fastest axis
            for (int v = first; v <= last; ++v) got.insert(v);
          }
          EXPECT_EQ(std::set<int>(got.begin(), got.end()), expected) << x << " " << y << " " << z;
          EXPECT_EQ(got.size(), expected.size()) << "a cell counted twice";
        }
    EXPECT_EQ(static_cast<int>(numbers.size()), g.cells());
  }
}
