// Lacey index: the two limits (segregated -> 0, random -> 1 within its sampling error), a
// hand-computed case, the n_min cut, the axial variant and the edge-case conventions.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "objectives/lacey.hpp"

using engine::Vec3;
using objectives::lacey_from_counts;
using objectives::lacey_index_axial;
using objectives::lacey_index_cells;

namespace {

constexpr double R = 0.05, L = 0.10, C = 0.01;  // L/2 = 5 C: no cell straddles the split

// `per_cell` uniformly random particles in every grid cell of the box [-R,R]^2 x [0,L].
std::vector<Vec3> filled_box(int per_cell, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<Vec3> pos;
  const int nx = 10, nz = 10;
  for (int iz = 0; iz < nz; ++iz)
    for (int iy = 0; iy < nx; ++iy)
      for (int ix = 0; ix < nx; ++ix)
        for (int k = 0; k < per_cell; ++k)
          pos.push_back({-R + (ix + u(rng)) * C, -R + (iy + u(rng)) * C, (iz + u(rng)) * C});
  return pos;
}

}  // namespace

TEST(Lacey, SegregatedBedIsZero) {
  std::mt19937_64 rng(1);
  const auto pos = filled_box(20, rng);
  std::vector<std::uint8_t> sp(pos.size());
  for (std::size_t i = 0; i < pos.size(); ++i) sp[i] = pos[i].z < L / 2 ? 0 : 1;
  const auto r = lacey_index_cells(pos, sp, R, L, C, 10);
  EXPECT_EQ(r.counted_cells, 1000);
  EXPECT_NEAR(r.p, 0.5, 1e-12);
  EXPECT_LT(std::abs(r.index), 1e-12);  // every cell pure: s^2 = s0^2 exactly, M = 0
}

TEST(Lacey, RandomLabelsGiveOneWithinSamplingError) {
  std::mt19937_64 rng(7);
  const auto pos = filled_box(20, rng);
  std::bernoulli_distribution coin(0.5);
  std::vector<std::uint8_t> sp(pos.size());
  for (auto& s : sp) s = coin(rng) ? 0 : 1;
  const auto r = lacey_index_cells(pos, sp, R, L, C, 10);
  ASSERT_EQ(r.counted_cells, 1000);
  // For independent labels each cell gives n_c (x_c - p)^2 ~ p(1-p) chi^2_1 (mean p(1-p),
  // variance 2 [p(1-p)]^2), so s^2 = sum_c n_c (x_c - p)^2 / N has mean sr^2 = p(1-p)/n and
  // standard deviation sr^2 sqrt(2/C_cells). Since M - 1 = (sr^2 - s^2) / (s0^2 - sr^2),
  // sd(M) = sqrt(2/C_cells) / (n - 1). Using the sample p instead of the true one lowers
  // E[s^2] by about sr^2 / C_cells, a bias of 1 / (C_cells (n - 1)) in M. Allow 4 sd + bias.
  const double cells = r.counted_cells, n = r.mean_per_cell;
  const double tol = 4.0 * std::sqrt(2.0 / cells) / (n - 1.0) + 1.0 / (cells * (n - 1.0));
  EXPECT_NEAR(r.index, 1.0, tol);
  EXPECT_LT(tol, 0.02);  // the test must stay discriminating
}

TEST(Lacey, HandComputedExample) {
  // Cells (A of total): 10/10, 10/20, 0/10; p = 20/40 = 1/2 -> x = 1, 1/2, 0.
  // s^2 = (10 * 1/4 + 20 * 0 + 10 * 1/4) / 40 = 1/8; s0^2 = 1/4; n = 40/3;
  // sr^2 = (1/4) / (40/3) = 3/160; M = (1/4 - 1/8) / (1/4 - 3/160) = (1/8) / (37/160) = 20/37.
  const auto r = lacey_from_counts({10, 10, 0}, {10, 20, 10}, 0.5, 1);
  EXPECT_EQ(r.counted_cells, 3);
  EXPECT_NEAR(r.s2, 1.0 / 8.0, 1e-15);
  EXPECT_NEAR(r.sr_2, 3.0 / 160.0, 1e-15);
  EXPECT_NEAR(r.mean_per_cell, 40.0 / 3.0, 1e-12);
  EXPECT_NEAR(r.index, 20.0 / 37.0, 1e-12);
}

TEST(Lacey, NMinExcludesSparseCells) {
  const double p = 0.4;
  const auto with_sparse = lacey_from_counts({10, 10, 0, 4}, {10, 20, 10, 4}, p, 5);
  const auto without = lacey_from_counts({10, 10, 0}, {10, 20, 10}, p, 5);
  EXPECT_EQ(with_sparse.counted_cells, 3);
  EXPECT_DOUBLE_EQ(with_sparse.index, without.index);
  EXPECT_DOUBLE_EQ(with_sparse.mean_per_cell, without.mean_per_cell);
  EXPECT_EQ(lacey_from_counts({10, 10, 0, 4}, {10, 20, 10, 4}, p, 4).counted_cells, 4);
}

TEST(Lacey, PComesFromAllParticles) {
  // 20 A + 20 B in the corner cell, 5 A alone in the far corner's cell, and 5 A outside
  // the box that are clamped into the corner cell: p = 30/50 over all 50 grains, though
  // only the corner cell (45 grains, n_min 11) is counted.
  std::vector<Vec3> pos;
  std::vector<std::uint8_t> sp;
  for (int i = 0; i < 40; ++i) {
    pos.push_back({-R + 0.001 + 1e-4 * (i % 10), -R + 0.002, 0.003});
    sp.push_back(i < 20 ? 0 : 1);
  }
  for (int i = 0; i < 5; ++i) {
    pos.push_back({R - 0.002, R - 0.002, L - 0.002});
    sp.push_back(0);
  }
  // Outside the box, below the corner cell: clamped into it.
  for (int i = 0; i < 5; ++i) {
    pos.push_back({-R - 0.01, -R - 0.01, -0.01});
    sp.push_back(0);
  }
  const auto r = lacey_index_cells(pos, sp, R, L, C, 11);
  EXPECT_NEAR(r.p, 30.0 / 50.0, 1e-15);
  EXPECT_EQ(r.counted_cells, 1);  // 45 in the corner cell (clamped ones included), 5 far
  EXPECT_NEAR(r.mean_per_cell, 45.0, 1e-12);
}

TEST(Lacey, AxialSlicesKnownLayout) {
  // Two slices of 40: 30 A + 10 B in [0, L/2), 10 A + 30 B in [L/2, L]. p = 1/2, x = 3/4, 1/4,
  // s^2 = 1/16, n = 40, sr^2 = 1/160, M = (1/4 - 1/16) / (1/4 - 1/160) = 10/13.
  std::vector<Vec3> pos;
  std::vector<std::uint8_t> sp;
  for (int i = 0; i < 80; ++i) {
    const bool left = i < 40;
    pos.push_back({0.0, 0.0, (left ? 0.1 : 0.6) * L + 0.003 * L * (i % 40)});
    sp.push_back(left ? (i % 40 < 30 ? 0 : 1) : (i % 40 < 10 ? 0 : 1));
  }
  const auto r = lacey_index_axial(pos, sp, L, 2, 10);
  EXPECT_EQ(r.counted_cells, 2);
  EXPECT_NEAR(r.index, 10.0 / 13.0, 1e-12);

  // Perfectly even slices: s^2 = 0 so M = s0^2 / (s0^2 - s0^2/n) = n / (n - 1) = 40/39.
  for (int i = 0; i < 80; ++i) sp[i] = (i % 2) ? 0 : 1;
  EXPECT_NEAR(lacey_index_axial(pos, sp, L, 2, 10).index, 40.0 / 39.0, 1e-12);
}

TEST(Lacey, EdgeCasesAreDefined) {
  // One species: nothing to mix -> 1.
  const auto one = lacey_from_counts({10, 20}, {10, 20}, 1.0, 1);
  EXPECT_EQ(one.index, 1.0);
  // No cell reaches n_min -> 0 with no counted cells (never NaN).
  const auto none = lacey_from_counts({1, 2}, {3, 4}, 0.5, 10);
  EXPECT_EQ(none.counted_cells, 0);
  EXPECT_EQ(none.index, 0.0);
  const auto empty = lacey_index_cells({}, {}, R, L, C, 10);
  EXPECT_EQ(empty.counted_cells, 0);
  EXPECT_EQ(empty.index, 0.0);
}

// The grid puts a cell face on the split plane z = L/2 for any cell size, so the axially
// segregated start reads M ~ 0 (before, a 15 mm cell straddling L/2 in the base drum read
// M_0 = 0.15).
TEST(LaceyCellsAlignment, SegregatedStartReadsZeroForAnyCellSize) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0), uz(0.0, 1.0);
  const double R = 0.05, L = 0.10;
  std::vector<engine::Vec3> pos;
  std::vector<std::uint8_t> species;
  while (pos.size() < 14030) {
    const double x = R * u(rng), y = R * u(rng), z = L * uz(rng);
    if (x * x + y * y > R * R || y > 0.0) continue;  // a bed in the lower half of the drum
    pos.push_back({x, y, z});
    species.push_back(z < 0.5 * L ? 0 : 1);
  }
  for (double c : {0.007, 0.011, 0.015, 0.021}) {
    const auto r = objectives::lacey_index_cells(pos, species, R, L, c, 10);
    EXPECT_NEAR(r.index, 0.0, 0.02) << "cell " << c;
  }
}
