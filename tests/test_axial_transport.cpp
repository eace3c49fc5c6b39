// Axial transport diagnostics on synthetic trajectories with known answers: crossing counts
// of hand-made paths, the dispersion coefficient of a Gaussian random walk of known D, the
// position-variance slope D (not 2 D) of a block against a reflecting cap (why D is fitted
// from displacements), a plug swap of the species (net = gross = n v dt / spacing per
// interval, convective share 1) and pure random walks (share near 0).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <vector>

#include "objectives/axial_transport.hpp"

using objectives::AxialSeries;
using objectives::AxialTracker;
using objectives::convective_share;
using objectives::cumulative;
using objectives::fit_dispersion;

namespace {

// Particles of both species doing independent Gaussian random walks with reflecting caps.
struct Walk {
  double L;
  std::vector<double> z;
  std::vector<std::uint8_t> species;
  std::vector<std::uint32_t> id;
  void step(double sigma, std::mt19937_64& rng) {
    std::normal_distribution<double> g(0.0, sigma);
    for (double& x : z) {
      x += g(rng);
      // Reflect (a step is much shorter than L, so one reflection suffices).
      if (x < 0.0) x = -x;
      if (x > L) x = 2.0 * L - x;
    }
  }
};

// Species A uniform in [0, L/2], B uniform in [L/2, L] (the split of a run), n of each.
Walk segregated(double L, int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 0.5 * L);
  Walk w{L, {}, {}, {}};
  for (int i = 0; i < 2 * n; ++i) {
    const bool b = i % 2 == 1;
    w.z.push_back(u(rng) + (b ? 0.5 * L : 0.0));
    w.species.push_back(b ? 1 : 0);
    w.id.push_back(static_cast<std::uint32_t>(i));
  }
  return w;
}

// Least-squares slope of y against t over the samples with y - y[0] <= rise from the first.
double early_slope(const std::vector<double>& t, const std::vector<double>& y, double rise) {
  std::vector<double> dy(y.size());
  for (std::size_t k = 0; k < y.size(); ++k) dy[k] = y[k] - y[0];
  const auto f = fit_dispersion(t, dy, std::sqrt(rise), 1.0);
  return 2.0 * f.D;
}

}  // namespace

TEST(AxialTransport, CrossingsOfHandMadeTrajectories) {
  const double L = 1.0;  // plane at 0.5
  AxialTracker tr(L);
  // Ids given out of order (a backend may reorder particles between samples).
  // id 7 (A): 0.4 -> 0.6 -> 0.7 -> 0.3        up, -, down
  // id 3 (B): 0.9 -> 0.5 -> 0.49 -> 0.51      up? no: 0.5 counts as above: -, down, up
  // id 5 (A): 0.1 -> 0.2 -> 0.3 -> 0.4        never
  tr.add_sample(0.0, {0.4, 0.9, 0.1}, {0, 1, 0}, {7, 3, 5});
  tr.add_sample(0.1, {0.2, 0.5, 0.6}, {0, 1, 0}, {5, 3, 7});
  tr.add_sample(0.2, {0.49, 0.7, 0.3}, {1, 0, 0}, {3, 7, 5});
  tr.add_sample(0.3, {0.4, 0.3, 0.51}, {0, 0, 1}, {5, 7, 3});
  const AxialSeries& s = tr.series();
  ASSERT_EQ(s.time.size(), 4u);
  EXPECT_EQ(s.up[0], (std::vector<std::int64_t>{0, 1, 0, 0}));
  EXPECT_EQ(s.down[0], (std::vector<std::int64_t>{0, 0, 0, 1}));
  EXPECT_EQ(s.up[1], (std::vector<std::int64_t>{0, 0, 0, 1}));
  EXPECT_EQ(s.down[1], (std::vector<std::int64_t>{0, 0, 1, 0}));
  EXPECT_EQ(cumulative(s.up[0]), (std::vector<std::int64_t>{0, 1, 1, 1}));
  EXPECT_EQ(s.count[0], 2);
  EXPECT_EQ(s.count[1], 1);
  // Means and variances by hand: A at t = 0 is {0.4, 0.1}.
  EXPECT_NEAR(s.mean_z[0][0], 0.25, 1e-12);
  EXPECT_NEAR(s.var_z[0][0], 0.0225, 1e-12);
  EXPECT_NEAR(s.mean_z[1][3], 0.51, 1e-12);
  EXPECT_NEAR(s.var_z[1][3], 0.0, 1e-12);
  // Share over everything: A net 0 of gross 2, B net 0 of gross 2.
  EXPECT_DOUBLE_EQ(convective_share(s, 1.0), 0.0);
  // Up to t = 0.1: only A's one upward crossing: share 1.
  EXPECT_DOUBLE_EQ(convective_share(s, 0.1), 1.0);
  // Before any interval ended: no crossings, no share.
  EXPECT_TRUE(std::isnan(convective_share(s, 0.05)));
}

TEST(AxialTransport, DispersionOfARandomWalkMatchesItsD) {
  // D = 1e-4 m^2/s sampled every 0.05 s: a step of sqrt(2 D dt) = 3.2 mm in a 1 m drum;
  // the window (Var <= (L/20)^2) lasts 12.5 s = 250 samples.
  const double L = 1.0, D = 1e-4, dt = 0.05;
  std::mt19937_64 rng(20261214);
  Walk w = segregated(L, 20000, rng);
  AxialTracker tr(L);
  tr.add_sample(0.0, w.z, w.species, w.id);
  for (int k = 1; k <= 400; ++k) {
    w.step(std::sqrt(2.0 * D * dt), rng);
    tr.add_sample(k * dt, w.z, w.species, w.id);
  }
  const AxialSeries& s = tr.series();
  for (int sp = 0; sp < 2; ++sp) {
    // Interior: starts in [0.15, 0.85] L: 70 % of each species.
    EXPECT_NEAR(static_cast<double>(s.interior[sp]) / s.count[sp], 0.7, 0.02);
    const auto f = fit_dispersion(s.time, s.disp_var[sp], L);
    ASSERT_TRUE(f.ok) << f.note;
    EXPECT_NEAR(f.D, D, 0.03 * D) << "species " << sp;
    EXPECT_GT(f.D_se, 0.0);
    EXPECT_LT(f.D_se, 0.03 * D);
    EXPECT_NEAR(f.t_end, 0.0025 / (2 * D), 1.0);  // (L/20)^2 reached after about 12.5 s
    EXPECT_NEAR(f.sigma0_2, 0.0, 0.02 * 0.0025);
    // The position variance of a block against a reflecting cap grows at rate D, not 2 D
    // (axial_transport.hpp), over the same early window.
    const double slope = early_slope(s.time, s.var_z[sp], 0.0025);
    EXPECT_NEAR(slope, D, 0.1 * D) << "species " << sp;
  }
}

TEST(AxialTransport, PlugSwapIsAllConvective) {
  // A on a regular lattice of spacing h below the plane moves up at v, B above moves down
  // at v: every interval moves n = v dt / h particles of each species across, one way.
  const double L = 1.0, h = 0.001, v = 0.04, dt = 0.05;  // v dt / h = 2 per interval
  const int per_species = 400;
  std::vector<double> z;
  std::vector<std::uint8_t> species;
  std::vector<std::uint32_t> id;
  for (int j = 0; j < per_species; ++j) {
    z.push_back(0.5 * L - (j + 0.5) * h);
    species.push_back(0);
    id.push_back(static_cast<std::uint32_t>(2 * j));
    z.push_back(0.5 * L + (j + 0.5) * h);
    species.push_back(1);
    id.push_back(static_cast<std::uint32_t>(2 * j + 1));
  }
  AxialTracker tr(L);
  tr.add_sample(0.0, z, species, id);
  const int intervals = 50;
  for (int k = 1; k <= intervals; ++k) {
    for (std::size_t i = 0; i < z.size(); ++i) z[i] += (species[i] == 0 ? v : -v) * dt;
    tr.add_sample(k * dt, z, species, id);
  }
  const AxialSeries& s = tr.series();
  const std::int64_t per_interval = std::llround(v * dt / h);
  for (int k = 1; k <= intervals; ++k) {
    EXPECT_EQ(s.up[0][k], per_interval) << k;
    EXPECT_EQ(s.down[1][k], per_interval) << k;
    EXPECT_EQ(s.down[0][k] + s.up[1][k], 0) << k;
  }
  EXPECT_EQ(cumulative(s.up[0]).back(), per_interval * intervals);
  EXPECT_DOUBLE_EQ(convective_share(s, 1e9), 1.0);
  // The bulk drift shows in the means: A's mean moves at +v, B's at -v.
  EXPECT_NEAR(s.mean_z[0].back() - s.mean_z[0][0], v * intervals * dt, 1e-12);
  EXPECT_NEAR(s.mean_z[1].back() - s.mean_z[1][0], -v * intervals * dt, 1e-12);
  // A rigid drift spreads nothing: no dispersion.
  const auto f = fit_dispersion(s.time, s.disp_var[0], L);
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.D, 0.0, 1e-15);
}

TEST(AxialTransport, RandomWalkInAMixedBedHasNoConvectiveShare) {
  // Both species spread evenly over the drum: a random walk exchanges them both ways, so
  // the net counts are only the noise of the gross ones (|net| ~ sqrt(gross)).
  const double L = 1.0, sigma = 0.005;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, L);
  Walk w{L, {}, {}, {}};
  for (int i = 0; i < 20000; ++i) {
    w.z.push_back(u(rng));
    w.species.push_back(static_cast<std::uint8_t>(i % 2));
    w.id.push_back(static_cast<std::uint32_t>(i));
  }
  AxialTracker tr(L);
  tr.add_sample(0.0, w.z, w.species, w.id);
  for (int k = 1; k <= 200; ++k) {
    w.step(sigma, rng);
    tr.add_sample(k * 0.05, w.z, w.species, w.id);
  }
  const AxialSeries& s = tr.series();
  double gross = 0;
  for (int sp = 0; sp < 2; ++sp)
    for (std::size_t k = 0; k < s.time.size(); ++k) gross += s.up[sp][k] + s.down[sp][k];
  ASSERT_GT(gross, 10000.0);
  // Each crossing a +-1 step: |net| of one species ~ sqrt(gross/2) sqrt(2/pi); 5 sigma bound.
  EXPECT_LT(convective_share(s, 1e9), 5.0 * std::sqrt(2.0 * gross) / gross);
}

TEST(AxialTransport, RandomWalkFromTheSplitHasASmallShare) {
  // Dispersion must still move a quarter of the bed across net, but with many crossings
  // both ways: the share is of order step / L (axial_transport.hpp).
  const double L = 1.0, sigma = 0.02;
  std::mt19937_64 rng(11);
  Walk w = segregated(L, 2000, rng);
  AxialTracker tr(L);
  tr.add_sample(0.0, w.z, w.species, w.id);
  // Mixing to 90 % of the first axial mode takes t = ln(10) L^2 / (pi^2 D), D = sigma^2/2
  // per step: about 1170 steps.
  for (int k = 1; k <= 1170; ++k) {
    w.step(sigma, rng);
    tr.add_sample(k * 1.0, w.z, w.species, w.id);
  }
  const double share = convective_share(tr.series(), 1e9);
  // An estimate from the crossing rate of a sampled walk, 2 (N/L) sigma / sqrt(2 pi) per
  // step, over the mixing time, against the N/4 net of each species, gives about 1.4 s / L.
  EXPECT_GT(share, 0.5 * sigma / L);
  EXPECT_LT(share, 2.5 * sigma / L);
}

TEST(AxialTransport, FitOnExactLineAndItsWindow) {
  const double L = 0.2;  // limit (L/20)^2 = 1e-4
  std::vector<double> t, y;
  for (int k = 0; k < 20; ++k) {
    t.push_back(1.0 + 0.1 * k);
    y.push_back(1e-6 + 2.0 * 2e-5 * (0.1 * k));  // sigma0^2 = 1e-6, D = 2e-5
  }
  const auto f = fit_dispersion(t, y, L);
  ASSERT_TRUE(f.ok);
  EXPECT_NEAR(f.D, 2e-5, 1e-15);
  EXPECT_NEAR(f.sigma0_2, 1e-6, 1e-15);
  EXPECT_NEAR(f.D_se, 0.0, 1e-15);
  // y <= 1e-4 while 0.1 k <= 2.475: every sample of the 20 (k <= 19 gives 7.7e-5).
  EXPECT_EQ(f.points, 20);
  // A tighter window: (0.2 * 0.02)^2 = 1.6e-5 holds k with 4e-5 * 0.1 k <= 1.5e-5: k <= 3.
  const auto g = fit_dispersion(t, y, L, 0.02);
  EXPECT_EQ(g.points, 4);
  EXPECT_DOUBLE_EQ(g.t_end, t[3]);
  // Spread too fast for the sampling: no fit, and the note says so.
  const auto h = fit_dispersion(t, y, L, 0.006);
  EXPECT_FALSE(h.ok);
  EXPECT_TRUE(std::isnan(h.D));
  EXPECT_NE(h.note.find("sample more often"), std::string::npos) << h.note;
}

TEST(AxialTransport, BadInputIsRefused) {
  EXPECT_THROW(AxialTracker(0.0), std::invalid_argument);
  EXPECT_THROW(AxialTracker(NAN), std::invalid_argument);
  AxialTracker tr(1.0);
  EXPECT_THROW(tr.add_sample(0.0, {0.1, 0.2}, {0}, {1, 2}), std::invalid_argument);
  EXPECT_THROW(tr.add_sample(0.0, {0.1, 0.2}, {0, 2}, {1, 2}), std::invalid_argument);
  EXPECT_THROW(tr.add_sample(0.0, {0.1, 0.2}, {0, 1}, {1, 1}), std::invalid_argument);
  EXPECT_THROW(tr.add_sample(0.0, {0.1, NAN}, {0, 1}, {1, 2}), std::invalid_argument);
  tr.add_sample(0.0, {0.1, 0.2}, {0, 1}, {1, 2});
  EXPECT_THROW(tr.add_sample(0.0, {0.1, 0.2}, {0, 1}, {1, 2}), std::invalid_argument);  // time
  EXPECT_THROW(tr.add_sample(1.0, {0.1}, {0}, {1}), std::invalid_argument);              // count
  EXPECT_THROW(tr.add_sample(1.0, {0.1, 0.2}, {0, 1}, {1, 3}), std::invalid_argument);   // id set
  EXPECT_THROW(tr.add_sample(1.0, {0.1, 0.2}, {1, 1}, {1, 2}), std::invalid_argument);   // species
  EXPECT_THROW(fit_dispersion({0.0, 1.0}, {0.0}, 1.0), std::invalid_argument);
}
