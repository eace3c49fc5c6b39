// The Verlet list against a brute-force search, and history that follows partner ids.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "engine/cpu/neighbour_list.hpp"

using namespace engine;

namespace {
struct Cloud {
  std::vector<Vec3> x;
  std::vector<double> r;
  std::vector<std::uint32_t> id;
};

Cloud random_cloud(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 0.02);
  Cloud c;
  for (int i = 0; i < n; ++i) {
    c.x.push_back({u(rng), u(rng), u(rng)});
    c.r.push_back(0.0015 * (0.8 + 0.4 * u(rng) / 0.02));
    c.id.push_back(static_cast<std::uint32_t>(i));
  }
  return c;
}
}  // namespace

TEST(NeighbourList, FindsExactlyThePairsWithinTheCutOffSortedById) {
  const Cloud c = random_cloud(600, 3);
  const double skin = 0.0006;
  NeighbourList nl;
  nl.build(c.x, c.r, c.id, skin);
  for (std::size_t i = 0; i < c.x.size(); ++i) {
    std::vector<std::uint32_t> expected;
    for (std::size_t j = 0; j < c.x.size(); ++j) {
      const double reach = c.r[i] + c.r[j] + skin;
      if (j != i && norm2(c.x[i] - c.x[j]) < reach * reach) expected.push_back(c.id[j]);
    }
    std::vector<std::uint32_t> got(nl.partner_row(i), nl.partner_row(i) + nl.count(i));
    ASSERT_EQ(got, expected) << "particle " << i;
  }
}

TEST(NeighbourList, HistoryFollowsPartnerIdsAcrossReorderAndRebuild) {
  Cloud c = random_cloud(300, 5);
  const double skin = 0.0006;
  NeighbourList nl;
  nl.build(c.x, c.r, c.id, skin);
  // Tag every entry's history with its (owner id, partner id).
  for (std::size_t i = 0; i < c.x.size(); ++i) {
    for (int k = 0; k < nl.count(i); ++k) {
      nl.history_row(i)[k] = Vec3{double(c.id[i]), double(nl.partner_row(i)[k]), 1.0};
    }
  }
  // Shuffle the particles (as a spatial reorder would) and rebuild.
  std::vector<std::uint32_t> perm(c.x.size());
  std::iota(perm.begin(), perm.end(), 0u);
  std::shuffle(perm.begin(), perm.end(), std::mt19937(9));
  Cloud s = c;
  for (std::size_t p = 0; p < perm.size(); ++p) {
    s.x[p] = c.x[perm[p]];
    s.r[p] = c.r[perm[p]];
    s.id[p] = c.id[perm[p]];
  }
  nl.permute_rows(perm);
  nl.build(s.x, s.r, s.id, skin);
  std::size_t carried = 0;
  for (std::size_t p = 0; p < s.x.size(); ++p) {
    for (int k = 0; k < nl.count(p); ++k) {
      const Vec3 h = nl.history_row(p)[k];
      ASSERT_EQ(h.x, double(s.id[p]));
      ASSERT_EQ(h.y, double(nl.partner_row(p)[k]));
      ++carried;
    }
  }
  EXPECT_GT(carried, 300u);
}
