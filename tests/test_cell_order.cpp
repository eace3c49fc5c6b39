// The CUDA backend's sort by cell (engine/cuda/cell_order.hpp), on the CPU: the functions
// its kernels run, element by element, against an independent sort of (cell, id) and a
// direct permutation of every column.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "engine/cuda/cell_order.hpp"

using namespace engine;
using namespace engine::cuda;

namespace {

// A counting sort's output for cells `cell` (of n particles): cell_start and `sorted`, with
// the particles of a cell in a random order (as the device's atomics leave them).
struct CountingSort {
  std::vector<int> start;
  std::vector<unsigned> sorted;
};
CountingSort counting_sort(const std::vector<int>& cell, int cells, std::mt19937& rng) {
  CountingSort c;
  c.start.assign(cells + 1, 0);
  for (int k : cell) ++c.start[k + 1];
  std::partial_sum(c.start.begin(), c.start.end(), c.start.begin());
  std::vector<std::vector<unsigned>> members(cells);
  for (std::size_t i = 0; i < cell.size(); ++i) members[cell[i]].push_back(static_cast<unsigned>(i));
  for (auto& m : members) {
    std::shuffle(m.begin(), m.end(), rng);
    c.sorted.insert(c.sorted.end(), m.begin(), m.end());
  }
  return c;
}

}  // namespace

// Each particle's new place is its rank in the order by (cell, id), whatever order the
// counting sort left inside a cell.
TEST(CellOrder, PlacesAreTheOrderByCellThenId) {
  std::mt19937 rng(7);
  const int n = 500, cells = 37;
  std::vector<int> cell(n);
  std::vector<unsigned> id(n);
  std::iota(id.begin(), id.end(), 0u);
  std::shuffle(id.begin(), id.end(), rng);  // the arrays already sorted once: ids in any order
  std::uniform_int_distribution<int> any_cell(0, cells - 1);
  for (int& c : cell) c = any_cell(rng);
  std::vector<std::tuple<int, unsigned, int>> expected;  // (cell, id, index)
  for (int i = 0; i < n; ++i) expected.emplace_back(cell[i], id[i], i);
  std::sort(expected.begin(), expected.end());
  for (int trial = 0; trial < 3; ++trial) {  // another order inside the cells each time
    const CountingSort cs = counting_sort(cell, cells, rng);
    std::vector<int> place(n);
    for (int i = 0; i < n; ++i) {
      place[i] = place_in_cell(id.data(), cs.sorted.data(), cs.start[cell[i]], cs.start[cell[i] + 1], id[i]);
    }
    for (int p = 0; p < n; ++p) EXPECT_EQ(place[std::get<2>(expected[p])], p) << "place " << p;
  }
}

// Every column is moved exactly once, through scratch that no other column of its pass
// shares, aligned to its element size for an odd n, and comes back permuted: element i at
// place[i], a translated index v as place[v].
TEST(CellOrder, PassesMoveEveryColumnToItsNewOrder) {
  const std::size_t n = 7;
  std::mt19937 rng(3);
  std::vector<int> place(n);
  std::iota(place.begin(), place.end(), 0);
  std::shuffle(place.begin(), place.end(), rng);
  // Columns as the backend has them: 4 + 20 + 9 of Vec3, 5 of double, 1 of 64-bit masks,
  // 20 translated indices and 5 of 4 bytes.
  std::vector<std::vector<Vec3>> vec(33, std::vector<Vec3>(n));
  std::vector<std::vector<double>> dbl(6, std::vector<double>(n));
  std::vector<std::vector<unsigned>> u4(25, std::vector<unsigned>(n));
  std::vector<PermuteColumn> columns;
  for (std::size_t c = 0; c < vec.size(); ++c) {
    for (std::size_t i = 0; i < n; ++i) vec[c][i] = Vec3{double(c), double(i), -double(i)};
    columns.push_back({vec[c].data(), nullptr, 24, 0});
  }
  for (std::size_t c = 0; c < dbl.size(); ++c) {
    for (std::size_t i = 0; i < n; ++i) dbl[c][i] = 100.0 * c + i;
    columns.push_back({dbl[c].data(), nullptr, 8, 0});
  }
  for (std::size_t c = 0; c < u4.size(); ++c) {
    for (std::size_t i = 0; i < n; ++i) u4[c][i] = static_cast<unsigned>((i * 3 + c) % n);
    columns.push_back({u4[c].data(), nullptr, 4, c < 20 ? 1 : 0});
  }
  const auto vec0 = vec;
  const auto dbl0 = dbl;
  const auto u40 = u4;
  std::vector<std::vector<unsigned char>> arrays(kScratchArrays, std::vector<unsigned char>(n * kScratchBytes + 8));
  void* scratch[kScratchArrays];
  for (int a = 0; a < kScratchArrays; ++a) {
    // 8-byte aligned, as cudaMalloc's (far more) is.
    auto p = reinterpret_cast<std::uintptr_t>(arrays[a].data());
    scratch[a] = arrays[a].data() + ((8 - p % 8) % 8);
  }
  const std::vector<PermutePass> passes = permute_passes(columns, scratch, n);
  std::set<void*> seen;
  for (const PermutePass& pass : passes) {
    ASSERT_GT(pass.count, 0);
    ASSERT_LE(pass.count, kPassColumns);
    for (int c = 0; c < pass.count; ++c) {
      const PermuteColumn& col = pass.column[c];
      EXPECT_TRUE(seen.insert(col.data).second) << "a column moved twice";
      EXPECT_EQ(reinterpret_cast<std::uintptr_t>(col.scratch) % (col.bytes == 4 ? 4 : 8), 0u);
      const auto* lo = static_cast<const char*>(col.scratch);
      bool inside = false;
      for (void* s : scratch) {
        const auto* base = static_cast<const char*>(s);
        inside = inside || (lo >= base && lo + n * col.bytes <= base + n * kScratchBytes);
      }
      EXPECT_TRUE(inside) << "scratch past its array";
      for (int o = 0; o < c; ++o) {  // no two columns of a pass share scratch
        const auto* other = static_cast<const char*>(pass.column[o].scratch);
        EXPECT_TRUE(lo + n * col.bytes <= other || other + n * pass.column[o].bytes <= lo);
      }
    }
    for (int c = 0; c < pass.count; ++c) {
      for (int i = 0; i < static_cast<int>(n); ++i) move_to_scratch(pass.column[c], place.data(), int(n), i);
    }
    for (int c = 0; c < pass.count; ++c) {
      for (int i = 0; i < static_cast<int>(n); ++i) copy_from_scratch_element(pass.column[c], i);
    }
  }
  EXPECT_EQ(seen.size(), columns.size());
  // 11 passes of 3 Vec3 columns; then 2 arrays of 3 eight-byte columns and 5 of (up to)
  // 6 four-byte ones, 3 arrays a pass: 3 more.
  EXPECT_EQ(passes.size(), 14u);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t c = 0; c < vec.size(); ++c) {
      EXPECT_EQ(vec[c][place[i]].x, vec0[c][i].x);
      EXPECT_EQ(vec[c][place[i]].y, vec0[c][i].y);
      EXPECT_EQ(vec[c][place[i]].z, vec0[c][i].z);
    }
    for (std::size_t c = 0; c < dbl.size(); ++c) EXPECT_EQ(dbl[c][place[i]], dbl0[c][i]);
    for (std::size_t c = 0; c < u4.size(); ++c) {
      const unsigned want = c < 20 ? static_cast<unsigned>(place[u40[c][i]]) : u40[c][i];
      EXPECT_EQ(u4[c][place[i]], want) << "column " << c;
    }
  }
}

TEST(CellOrder, AColumnOfAnotherSizeIsRefused) {
  double x[2];
  void* scratch[kScratchArrays] = {x, x, x};
  EXPECT_THROW(permute_passes({{x, nullptr, 16, 0}}, scratch, 1), std::invalid_argument);
}
