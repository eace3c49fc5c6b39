// Space-filling designs (study/sampling.hpp): the stratification and net properties that
// make them worth using, the known start of the Sobol sequence, and seeded reproducibility.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "study/sampling.hpp"

namespace {

using Design = std::vector<std::vector<double>>;

// True when floor(x_j * n) over the points is a permutation of 0..n-1 (one point per
// stratum of dimension j) and every coordinate lies in [0,1).
bool one_per_stratum(const Design& pts, std::size_t j) {
  const std::size_t n = pts.size();
  std::vector<int> count(n, 0);
  for (const auto& p : pts) {
    if (!(p[j] >= 0.0 && p[j] < 1.0)) return false;
    const auto s = static_cast<std::size_t>(std::floor(p[j] * static_cast<double>(n)));
    if (s >= n || ++count[s] != 1) return false;
  }
  return true;
}

// (0,m,2)-net in dimensions j, k: for every shape 2^-a x 2^-(m-a) each of the 2^m
// elementary boxes holds exactly one of the 2^m points. The coordinates are dyadic, so the
// box index is exact.
bool is_0m2_net(const Design& pts, int m, std::size_t j, std::size_t k) {
  const std::size_t n = std::size_t{1} << m;
  if (pts.size() != n) return false;
  for (int a = 0; a <= m; ++a) {
    std::vector<int> count(n, 0);
    for (const auto& p : pts) {
      const auto bx = static_cast<std::size_t>(std::ldexp(p[j], a));
      const auto by = static_cast<std::size_t>(std::ldexp(p[k], m - a));
      if (++count[(bx << (m - a)) | by] != 1) return false;
    }
  }
  return true;
}

// Centred L2 discrepancy squared, closed form (Hickernell 1998, Math. Comp. 67).
double centred_l2_discrepancy_sq(const Design& pts) {
  const std::size_t n = pts.size();
  const std::size_t d = pts.front().size();
  double sum1 = 0.0, sum2 = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    double prod = 1.0;
    for (std::size_t k = 0; k < d; ++k) {
      const double z = std::abs(pts[i][k] - 0.5);
      prod *= 1.0 + 0.5 * z - 0.5 * z * z;
    }
    sum1 += prod;
    for (std::size_t l = 0; l < n; ++l) {
      double q = 1.0;
      for (std::size_t k = 0; k < d; ++k)
        q *= 1.0 + 0.5 * std::abs(pts[i][k] - 0.5) + 0.5 * std::abs(pts[l][k] - 0.5) -
             0.5 * std::abs(pts[i][k] - pts[l][k]);
      sum2 += q;
    }
  }
  const double dn = static_cast<double>(n);
  return std::pow(13.0 / 12.0, static_cast<double>(d)) - 2.0 / dn * sum1 + sum2 / (dn * dn);
}

TEST(NetChecker, RejectsAStratifiedNonNet) {
  // The diagonal (i/16, i/16) has one point per 1-D stratum but piles up in square boxes.
  Design diag;
  for (int i = 0; i < 16; ++i) diag.push_back({i / 16.0, i / 16.0});
  EXPECT_TRUE(one_per_stratum(diag, 0));
  EXPECT_FALSE(is_0m2_net(diag, 4, 0, 1));
  EXPECT_FALSE(one_per_stratum({{0.5}, {0.6}}, 0));
}

// ---- random source ---------------------------------------------------------------------

TEST(SamplingRng, UniformHelpersStayInRange) {
  std::mt19937_64 rng(5);
  for (int i = 0; i < 10000; ++i) {
    const double u = study::uniform01(rng);
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    ASSERT_LT(study::uniform_index(rng, 7), 7u);
    ASSERT_EQ(study::uniform_index(rng, 1), 0u);
  }
  EXPECT_THROW(study::uniform_index(rng, 0), std::invalid_argument);
  // A bound just above 2^63 rejects almost half the outputs: still in range.
  const std::uint64_t big = (std::uint64_t{1} << 63) + 12345;
  for (int i = 0; i < 100; ++i) ASSERT_LT(study::uniform_index(rng, big), big);
}

TEST(SamplingRng, UniformIndexHitsEveryValueEvenly) {
  std::mt19937_64 rng(11);
  std::vector<int> count(10, 0);
  for (int i = 0; i < 100000; ++i) ++count[study::uniform_index(rng, 10)];
  for (int c : count) EXPECT_NEAR(c, 10000, 500);  // ~5 sigma
}

// ---- Latin hypercube -------------------------------------------------------------------

TEST(LatinHypercube, OnePointPerStratumPerDimension) {
  struct Case { int n, d; std::uint64_t seed; };
  for (const Case c : {Case{1, 1, 0}, Case{2, 3, 1}, Case{10, 4, 42}, Case{49, 2, 3},
                       Case{97, 5, 7}, Case{1000, 3, 123}}) {
    const Design pts = study::latin_hypercube(c.n, c.d, c.seed);
    ASSERT_EQ(pts.size(), static_cast<std::size_t>(c.n));
    for (std::size_t j = 0; j < static_cast<std::size_t>(c.d); ++j) {
      ASSERT_EQ(pts[0].size(), static_cast<std::size_t>(c.d));
      EXPECT_TRUE(one_per_stratum(pts, j)) << "n=" << c.n << " d=" << c.d << " dim " << j;
    }
  }
}

TEST(LatinHypercube, SeededReproducible) {
  EXPECT_EQ(study::latin_hypercube(50, 4, 9), study::latin_hypercube(50, 4, 9));
  EXPECT_NE(study::latin_hypercube(50, 4, 9), study::latin_hypercube(50, 4, 10));
}

// Guards the documented draw order: a change here changes every stored design.
TEST(LatinHypercube, FollowsDocumentedDrawOrder) {
  const Design pts = study::latin_hypercube(4, 2, 2024);
  const Design again = study::latin_hypercube(4, 2, 2024);
  EXPECT_EQ(pts, again);
  // Recompute by hand from the documented recipe with the raw generator.
  std::mt19937_64 rng(2024);
  Design expect(4, std::vector<double>(2));
  for (std::size_t j = 0; j < 2; ++j) {
    std::vector<int> perm{0, 1, 2, 3};
    for (int i = 3; i > 0; --i) {
      const std::uint64_t bound = static_cast<std::uint64_t>(i) + 1;
      const std::uint64_t threshold = (0 - bound) % bound;
      std::uint64_t r;
      do r = rng(); while (r < threshold);
      std::swap(perm[static_cast<std::size_t>(i)], perm[r % bound]);
    }
    for (std::size_t i = 0; i < 4; ++i)
      expect[i][j] = (perm[i] + static_cast<double>(rng() >> 11) * 0x1p-53) / 4.0;
  }
  EXPECT_EQ(pts, expect);
}

TEST(LatinHypercube, EdgeCasesAndErrors) {
  EXPECT_TRUE(study::latin_hypercube(0, 3, 1).empty());
  EXPECT_THROW(study::latin_hypercube(-1, 3, 1), std::invalid_argument);
  EXPECT_THROW(study::latin_hypercube(3, -1, 1), std::invalid_argument);
}

// ---- Sobol -----------------------------------------------------------------------------

TEST(Sobol, FirstPointsMatchKnownValues) {
  const Design pts = study::sobol(8, 3);
  const std::vector<double> dim1{0, 0.5, 0.75, 0.25, 0.375, 0.875, 0.625, 0.125};
  const std::vector<double> dim2{0, 0.5, 0.25, 0.75, 0.375, 0.875, 0.125, 0.625};
  // Dimension 3 by hand. Joe-Kuo line "3 2 1 1 3": s = 2, a = 1 (a_1 = 1), m_1 = 1, m_2 = 3.
  // m_k = 2 a_1 m_{k-1} ^ 4 m_{k-2} ^ m_{k-2}:  m_3 = 6 ^ 4 ^ 1 = 3.
  // V_k = m_k / 2^k:  V_1 = 1/2 = 4/8, V_2 = 3/4 = 6/8, V_3 = 3/8.
  // Point i is the XOR of V_k over the bits of gray(i) = i ^ (i >> 1), in eighths:
  //   i=1 g=1: 4 -> .5       i=2 g=3: 4^6 = 2 -> .25    i=3 g=2: 6 -> .75
  //   i=4 g=6: 6^3 = 5 -> .625  i=5 g=7: 4^6^3 = 1 -> .125  i=6 g=5: 4^3 = 7 -> .875
  //   i=7 g=4: 3 -> .375
  const std::vector<double> dim3{0, 0.5, 0.25, 0.75, 0.625, 0.125, 0.875, 0.375};
  for (std::size_t i = 0; i < 8; ++i) {
    EXPECT_EQ(pts[i][0], dim1[i]) << "point " << i;
    EXPECT_EQ(pts[i][1], dim2[i]) << "point " << i;
    EXPECT_EQ(pts[i][2], dim3[i]) << "point " << i;
  }
  // Point 8 (g = 12) brings in V_4: m_4 = 2*3 ^ 4*3 ^ 3 = 9, V_4 = 9/16, and
  // x_8 = V_3 ^ V_4 = 6/16 ^ 9/16 = 15/16.
  EXPECT_EQ(study::sobol(9, 3)[8][2], 0.9375);
}

TEST(Sobol, SkipContinuesTheSequence) {
  const Design all = study::sobol(40, 6);
  const Design tail = study::sobol(25, 6, 15);
  for (std::size_t i = 0; i < tail.size(); ++i) EXPECT_EQ(tail[i], all[i + 15]);
  for (double x : all[0]) EXPECT_EQ(x, 0.0);
}

TEST(Sobol, FirstPowerOfTwoPointsFormNets) {
  for (int m = 0; m <= 12; ++m) {
    const Design pts = study::sobol(1 << m, study::kSobolMaxDimension);
    EXPECT_TRUE(is_0m2_net(pts, m, 0, 1)) << "m=" << m;
    for (std::size_t j = 0; j < static_cast<std::size_t>(study::kSobolMaxDimension); ++j)
      EXPECT_TRUE(one_per_stratum(pts, j)) << "m=" << m << " dim " << j;
  }
}

TEST(Sobol, RejectsUnsupportedRequests) {
  EXPECT_THROW(study::sobol(4, study::kSobolMaxDimension + 1), std::invalid_argument);
  EXPECT_THROW(study::sobol(-1, 2), std::invalid_argument);
  EXPECT_THROW(study::sobol(2, 2, (std::uint64_t{1} << 52) - 1), std::invalid_argument);
  EXPECT_NO_THROW(study::sobol(1, 2, (std::uint64_t{1} << 52) - 1));
}

// ---- scrambled Sobol -------------------------------------------------------------------

TEST(ScrambledSobol, KeepsNetProperties) {
  const auto d = static_cast<std::size_t>(study::kSobolMaxDimension);
  for (std::uint64_t seed : {0ULL, 1ULL, 77ULL, 0xDEADBEEFULL}) {
    for (int m = 0; m <= 12; ++m) {
      const Design pts = study::scrambled_sobol(1 << m, static_cast<int>(d), seed);
      EXPECT_TRUE(is_0m2_net(pts, m, 0, 1)) << "seed " << seed << " m=" << m;
      for (std::size_t j = 0; j < d; ++j)
        EXPECT_TRUE(one_per_stratum(pts, j)) << "seed " << seed << " m=" << m << " dim " << j;
    }
  }
}

// Guards the documented draw order. Dimension 1 has V_k = 2^-k, the digit at bit 52 - k,
// so M V_k is column 52 - k of M and point i is the XOR of those columns over the bits
// of gray(i), XOR the shift.
TEST(ScrambledSobol, FollowsDocumentedDrawOrder) {
  std::mt19937_64 rng(31);
  std::vector<std::uint64_t> col(52);
  for (int p = 51; p > 0; --p)
    col[static_cast<std::size_t>(p)] =
        (std::uint64_t{1} << p) | (rng() & ((std::uint64_t{1} << p) - 1));
  col[0] = 1;
  const std::uint64_t shift = rng() >> 12;
  const Design pts = study::scrambled_sobol(16, 1, 31);
  for (std::uint64_t i = 0; i < 16; ++i) {
    std::uint64_t x = shift;
    const std::uint64_t g = i ^ (i >> 1);
    for (int k = 1; k <= 4; ++k)
      if ((g >> (k - 1)) & 1u) x ^= col[static_cast<std::size_t>(52 - k)];
    EXPECT_EQ(pts[i][0], static_cast<double>(x) * 0x1p-52) << "point " << i;
  }
}

TEST(ScrambledSobol, DiffersFromPlainAndIsSeeded) {
  const Design plain = study::sobol(256, 5);
  const Design a = study::scrambled_sobol(256, 5, 3);
  EXPECT_EQ(a, study::scrambled_sobol(256, 5, 3));
  EXPECT_NE(a, study::scrambled_sobol(256, 5, 4));
  // Every coordinate moves, not just a few: the shift alone changes all of them.
  std::size_t same = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < 5; ++j) same += a[i][j] == plain[i][j];
  EXPECT_LT(same, 5u);
}

TEST(ScrambledSobol, CoordinateMeansNearOneHalf) {
  for (std::uint64_t seed : {1ULL, 2ULL, 3ULL}) {
    const Design pts = study::scrambled_sobol(1024, study::kSobolMaxDimension, seed);
    for (std::size_t j = 0; j < pts[0].size(); ++j) {
      double mean = 0.0;
      for (const auto& p : pts) mean += p[j];
      EXPECT_NEAR(mean / 1024.0, 0.5, 0.01) << "seed " << seed << " dim " << j;
    }
  }
}

// ---- stratified ------------------------------------------------------------------------

TEST(Stratified, OneValidDesignPerLevel) {
  for (const char* method : {"lhs", "sobol"}) {
    const int levels = 3, per = 32, d = 4;
    const auto pts = study::stratified(method, levels, per, d, 99);
    ASSERT_EQ(pts.size(), static_cast<std::size_t>(levels * per)) << method;
    std::vector<Design> by_level(levels);
    for (std::size_t i = 0; i < pts.size(); ++i) {
      ASSERT_EQ(pts[i].level, static_cast<int>(i) / per) << method;  // grouped, in order
      ASSERT_EQ(pts[i].x.size(), static_cast<std::size_t>(d));
      by_level[static_cast<std::size_t>(pts[i].level)].push_back(pts[i].x);
    }
    for (int k = 0; k < levels; ++k) {
      const Design& lvl = by_level[static_cast<std::size_t>(k)];
      for (std::size_t j = 0; j < static_cast<std::size_t>(d); ++j)
        EXPECT_TRUE(one_per_stratum(lvl, j)) << method << " level " << k << " dim " << j;
      if (std::string(method) == "sobol") {
        EXPECT_TRUE(is_0m2_net(lvl, 5, 0, 1)) << k;
      }
      for (int l = 0; l < k; ++l)
        EXPECT_NE(lvl, by_level[static_cast<std::size_t>(l)]) << method << " " << k << l;
    }
    // Seeded; and a level's design does not depend on how many levels there are.
    EXPECT_EQ(study::stratified(method, levels, per, d, 99)[40].x, pts[40].x);
    EXPECT_NE(study::stratified(method, levels, per, d, 100)[40].x, pts[40].x);
    const auto two = study::stratified(method, 2, per, d, 99);
    for (std::size_t i = 0; i < two.size(); ++i) EXPECT_EQ(two[i].x, pts[i].x);
  }
}

TEST(Stratified, RejectsBadArguments) {
  EXPECT_THROW(study::stratified("halton", 3, 8, 2, 1), std::invalid_argument);
  EXPECT_THROW(study::stratified("lhs", -1, 8, 2, 1), std::invalid_argument);
  EXPECT_THROW(study::stratified("lhs", 3, -8, 2, 1), std::invalid_argument);
  EXPECT_TRUE(study::stratified("sobol", 0, 8, 2, 1).empty());
}

// ---- scaling ---------------------------------------------------------------------------

TEST(ScaleToBounds, MapsTheUnitCube) {
  const std::vector<double> lo{0.0, -1.0, 2.0}, hi{10.0, 1.0, 2.0};
  EXPECT_EQ(study::scale_to_bounds({0.0, 0.0, 0.3}, lo, hi), (std::vector<double>{0, -1, 2}));
  EXPECT_EQ(study::scale_to_bounds({0.5, 0.75, 0.9}, lo, hi),
            (std::vector<double>{5.0, 0.5, 2.0}));
  EXPECT_THROW(study::scale_to_bounds({0.5}, lo, hi), std::invalid_argument);
  EXPECT_THROW(study::scale_to_bounds({0.5}, {1.0}, {0.0}), std::invalid_argument);
}

// ---- discrepancy -----------------------------------------------------------------------

TEST(Discrepancy, SobolBeatsIidUniform) {
  // Sanity of the formula: a single point at the centre of [0,1] has CD^2 = 13/12 - 2 + 1.
  EXPECT_NEAR(centred_l2_discrepancy_sq({{0.5}}), 13.0 / 12.0 - 1.0, 1e-15);

  const double sobol_cd = centred_l2_discrepancy_sq(study::sobol(64, 2));
  double iid_cd = 0.0, scrambled_cd = 0.0;
  for (std::uint64_t seed = 0; seed < 10; ++seed) {
    std::mt19937_64 rng(seed);
    Design iid(64, std::vector<double>(2));
    for (auto& p : iid)
      for (double& x : p) x = study::uniform01(rng);
    iid_cd += centred_l2_discrepancy_sq(iid) / 10.0;
    scrambled_cd += centred_l2_discrepancy_sq(study::scrambled_sobol(64, 2, seed)) / 10.0;
  }
  EXPECT_LT(sobol_cd, iid_cd);
  EXPECT_LT(scrambled_cd, iid_cd);
  std::printf("CD^2, 64 points in 2-D: sobol %.3g, scrambled sobol %.3g, iid %.3g\n",
              sobol_cd, scrambled_cd, iid_cd);
}

}  // namespace
