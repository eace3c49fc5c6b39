// Mixing time: the fit recovers known parameters (exact and noisy curves), the raw crossing
// is the first sample at or above target, censored runs extrapolate, seconds -> revolutions.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "objectives/mixing_time.hpp"

using objectives::mixing_time;
using objectives::MixingCurve;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Samples every 0.05 s from t0 to t_end of M = 1 - (1 - m0) exp(-k (t - t0)) (+ noise).
MixingCurve model_curve(double t0, double t_end, double m0, double k, double sigma = 0.0,
                        unsigned seed = 0) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma > 0 ? sigma : 1.0);
  MixingCurve c;
  c.cell_size = 0.01;
  for (int i = 0; t0 + 0.05 * i <= t_end + 1e-12; ++i) {
    const double t = t0 + 0.05 * i;
    c.time.push_back(t);
    c.index.push_back(1.0 - (1.0 - m0) * std::exp(-k * (t - t0)) + (sigma > 0 ? noise(rng) : 0));
  }
  return c;
}

}  // namespace

TEST(MixingTime, ExactCurveRecoversParameters) {
  const double t0 = 0.5, m0 = 0.1, k = 0.4;
  const auto r = mixing_time(model_curve(t0, 15.0, m0, k), 0.9, 0.0);
  ASSERT_TRUE(r.fit_ok);
  EXPECT_EQ(r.t0, t0);
  EXPECT_NEAR(r.k, k, 1e-6 * k);
  EXPECT_NEAR(r.m0, m0, 1e-6 * m0);
  EXPECT_LT(r.fit_rms, 1e-9);
  const double t90 = t0 + std::log((1.0 - m0) / 0.1) / k;
  EXPECT_NEAR(r.t_fit, t90, 1e-6 * t90);
  EXPECT_TRUE(r.reached);
  EXPECT_FALSE(r.censored);
}

TEST(MixingTime, NoisyCurveRecoversRate) {
  const double m0 = 0.05, k = 0.5;
  const auto r = mixing_time(model_curve(0.0, 12.0, m0, k, 0.01, 42), 0.9, 0.0);
  ASSERT_TRUE(r.fit_ok);
  EXPECT_NEAR(r.k, k, 0.05 * k);
  EXPECT_NEAR(r.m0, m0, 0.03);
  EXPECT_NEAR(r.fit_rms, 0.01, 0.002);  // residuals are the noise
}

TEST(MixingTime, RawIsFirstSampleAtOrAboveTarget) {
  MixingCurve c;
  c.time = {0.0, 0.1, 0.2, 0.3, 0.4, 0.5};
  c.index = {0.0, 0.5, 0.89, 0.9, 0.95, 0.85};
  auto r = mixing_time(c, 0.9, 0.0);
  EXPECT_TRUE(r.reached);
  EXPECT_EQ(r.t_raw, 0.3);  // equality counts as reached
  // Not monotone: an early spike above target is the first crossing.
  c.index = {0.2, 0.91, 0.8, 0.85, 0.95, 0.97};
  EXPECT_EQ(mixing_time(c, 0.9, 0.0).t_raw, 0.1);
}

TEST(MixingTime, CensoredRunExtrapolates) {
  const double t0 = 0.0, m0 = 0.0, k = 0.3;
  const auto c = model_curve(t0, 3.0, m0, k);  // M(3) = 1 - e^-0.9 = 0.59 < 0.9
  const auto r = mixing_time(c, 0.9, 0.0);
  EXPECT_FALSE(r.reached);
  EXPECT_TRUE(r.censored);
  EXPECT_TRUE(std::isnan(r.t_raw));
  ASSERT_TRUE(r.fit_ok);
  const double t90 = t0 + std::log((1.0 - m0) / 0.1) / k;  // ln(10)/0.3 = 7.675 s
  EXPECT_GT(t90, c.time.back());
  EXPECT_NEAR(r.t_fit, t90, 1e-6 * t90);
}

TEST(MixingTime, Revolutions) {
  const double omega = 2.0 * kPi * 0.5;  // 0.5 rev/s
  const auto r = mixing_time(model_curve(0.0, 10.0, 0.1, 0.6), 0.9, omega);
  EXPECT_NEAR(r.t_raw_revolutions, 0.5 * r.t_raw, 1e-12);
  EXPECT_NEAR(r.t_fit_revolutions, 0.5 * r.t_fit, 1e-12);
  const auto zero = mixing_time(model_curve(0.0, 10.0, 0.1, 0.6), 0.9, 0.0);
  EXPECT_EQ(zero.t_fit_revolutions, 0.0);
}

TEST(MixingTime, FitFailuresAreFlagged) {
  MixingCurve two;
  two.time = {0.0, 0.1};
  two.index = {0.1, 0.2};
  auto r = mixing_time(two, 0.9, 1.0);
  EXPECT_FALSE(r.fit_ok);
  EXPECT_TRUE(std::isnan(r.t_fit));
  EXPECT_TRUE(r.censored);

  // A demixing (falling) curve has no positive rate towards 1.
  MixingCurve down;
  for (int i = 0; i < 50; ++i) {
    down.time.push_back(0.05 * i);
    down.index.push_back(0.6 - 0.005 * i);
  }
  r = mixing_time(down, 0.9, 1.0);
  EXPECT_FALSE(r.fit_ok);
  EXPECT_TRUE(std::isnan(r.t_fit));
}

// The fit is the least-squares optimum in M (SPEC §6; mixing_time.cpp), whatever its start:
// on a curve off the model (a deterministic +-0.02 ripple, and a long tail above 0.95 that
// the log-linear start point leaves out), the start is not the optimum, and the returned
// (M0, k) must make both partial derivatives of SSE(M0, k) = sum (M_i - model_i)^2 vanish
// (central differences, evaluated here from the definition, not from the fit's code).
TEST(MixingTime, FitIsTheLeastSquaresOptimumInM) {
  MixingCurve c = model_curve(0.0, 15.0, 0.1, 0.6);
  for (std::size_t i = 0; i < c.index.size(); ++i) c.index[i] += (i % 2 ? 0.02 : -0.02) * (i % 3 ? 1.0 : 0.5);
  const auto r = mixing_time(c, 0.9, 0.0);
  ASSERT_TRUE(r.fit_ok);
  auto sse = [&](double m0, double k) {
    double e = 0.0;
    for (std::size_t i = 0; i < c.time.size(); ++i) {
      const double d = c.index[i] - (1.0 - (1.0 - m0) * std::exp(-k * (c.time[i] - c.time[0])));
      e += d * d;
    }
    return e;
  };
  const double e0 = sse(r.m0, r.k);
  const double hm = 1e-5, hk = 1e-5 * r.k;
  const double g_m0 = (sse(r.m0 + hm, r.k) - sse(r.m0 - hm, r.k)) / (2 * hm);
  const double g_k = (sse(r.m0, r.k + hk) - sse(r.m0, r.k - hk)) / (2 * hk);
  // Scale: the derivative one would see 1 % away from the optimum in either parameter.
  const double scale_m0 = std::abs(sse(r.m0 + 0.01, r.k) - e0) / 0.01;
  const double scale_k = std::abs(sse(r.m0, 1.01 * r.k) - e0) / (0.01 * r.k);
  EXPECT_LT(std::abs(g_m0), 1e-3 * scale_m0);
  EXPECT_LT(std::abs(g_k), 1e-3 * scale_k);
  EXPECT_NEAR(r.fit_rms, std::sqrt(e0 / c.time.size()), 1e-12);
}
