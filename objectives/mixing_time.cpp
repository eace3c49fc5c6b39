// Mixing time from a Lacey curve (SPEC §6).
//
// Fit method: M(t) = 1 - (1 - M0) exp(-k (t - t0)), t0 = time of the first sample, fitted in
// (M0, k) by Levenberg-Marquardt on the residuals in M itself (not in ln(1 - M): the log
// transform blows up the noise as M -> 1 and would weight the late, noisiest samples most).
// The start point comes from a log-linear least-squares fit of ln(1 - M) against t - t0 over
// samples with M < 0.95 (where 1 - M is still well above the noise).
//
// Failure rules: fewer than 3 usable (finite) samples, a fitted k <= 0 (the curve does not
// approach 1) or a fitted M0 >= 1 leave fit_ok = false and t_fit = NaN. censored = !reached;
// for a censored run t_fit is the extrapolation of the fitted curve beyond the run's end.
#include "objectives/mixing_time.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace objectives {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

struct Samples {
  std::vector<double> t, m;
};

double sse(const Samples& s, double t0, double m0, double k) {
  double e = 0.0;
  for (std::size_t i = 0; i < s.t.size(); ++i) {
    const double r = s.m[i] - (1.0 - (1.0 - m0) * std::exp(-k * (s.t[i] - t0)));
    e += r * r;
  }
  return e;
}

// Start point: ln(1 - M) = ln(1 - M0) - k (t - t0), least squares over M < 0.95. If that
// leaves fewer than two distinct times, fall back to M0 = first sample and k = 1 / span.
void initial_guess(const Samples& s, double t0, double& m0, double& k) {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < s.t.size(); ++i) {
    if (!(s.m[i] < 0.95)) continue;
    const double x = s.t[i] - t0, y = std::log(1.0 - s.m[i]);
    n += 1;
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double det = n * sxx - sx * sx;
  if (n >= 2 && det > 1e-300) {
    const double slope = (n * sxy - sx * sy) / det;
    const double intercept = (sy - slope * sx) / n;
    m0 = 1.0 - std::exp(intercept);
    k = -slope;
  } else {
    m0 = std::min(s.m.front(), 0.95);
    k = 0.0;
  }
  // A non-positive start would sit on the flat side of the model; any positive rate of the
  // order of the run length lets LM find its way.
  if (!(k > 0.0)) k = 1.0 / std::max(s.t.back() - t0, 1e-12);
}

// Levenberg-Marquardt with Marquardt's diagonal scaling; two parameters, so the normal
// equations are solved directly.
void fit_lm(const Samples& s, double t0, double& m0, double& k) {
  double lambda = 1e-3;
  double e = sse(s, t0, m0, k);
  for (int iter = 0; iter < 200; ++iter) {
    Eigen::Matrix2d jtj = Eigen::Matrix2d::Zero();
    Eigen::Vector2d jtr = Eigen::Vector2d::Zero();
    for (std::size_t i = 0; i < s.t.size(); ++i) {
      const double tau = s.t[i] - t0, ex = std::exp(-k * tau);
      const double r = s.m[i] - (1.0 - (1.0 - m0) * ex);
      const Eigen::Vector2d j(ex, (1.0 - m0) * tau * ex);  // d model / d(M0, k)
      jtj += j * j.transpose();
      jtr += j * r;
    }
    bool improved = false;
    while (lambda < 1e12) {
      Eigen::Matrix2d a = jtj;
      a.diagonal() *= (1.0 + lambda);
      const Eigen::Vector2d step = a.ldlt().solve(jtr);
      const double m0n = m0 + step(0), kn = k + step(1);
      const double en = sse(s, t0, m0n, kn);
      if (std::isfinite(en) && en <= e) {
        const bool tiny = std::abs(step(0)) < 1e-15 * (1.0 + std::abs(m0)) &&
                          std::abs(step(1)) < 1e-15 * (1.0 + std::abs(k));
        m0 = m0n;
        k = kn;
        const double drop = e - en;
        e = en;
        lambda = std::max(lambda * 0.3, 1e-12);
        improved = !tiny && drop > 1e-30 * (1.0 + e);
        break;
      }
      lambda *= 10.0;
    }
    if (!improved) break;
  }
}

}  // namespace

MixingTime mixing_time(const MixingCurve& curve, double target, double omega) {
  MixingTime out;
  out.target = target;
  out.t_raw = kNaN;
  out.t_fit = kNaN;

  // Usable samples: both time and M finite (a failed measurement must not poison the fit).
  Samples s;
  const std::size_t n = std::min(curve.time.size(), curve.index.size());
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(curve.time[i]) || !std::isfinite(curve.index[i])) continue;
    s.t.push_back(curve.time[i]);
    s.m.push_back(curve.index[i]);
  }

  for (std::size_t i = 0; i < s.t.size(); ++i) {
    if (s.m[i] >= target) {
      out.t_raw = s.t[i];
      out.reached = true;
      break;
    }
  }
  out.censored = !out.reached;

  if (s.t.size() >= 3) {
    out.t0 = s.t.front();
    double m0 = 0.0, k = 0.0;
    initial_guess(s, out.t0, m0, k);
    fit_lm(s, out.t0, m0, k);
    out.m0 = m0;
    out.k = k;
    out.fit_rms = std::sqrt(sse(s, out.t0, m0, k) / s.t.size());
    out.fit_ok = k > 0.0 && m0 < 1.0 && std::isfinite(k) && std::isfinite(m0);
    if (out.fit_ok) out.t_fit = out.t0 + std::log((1.0 - m0) / (1.0 - target)) / k;
  } else if (!s.t.empty()) {
    out.t0 = s.t.front();
  }

  if (omega != 0.0) {
    const double rev_per_s = std::abs(omega) / (2.0 * kPi);  // either sense of rotation
    out.t_raw_revolutions = out.t_raw * rev_per_s;  // NaN stays NaN when never reached
    out.t_fit_revolutions = out.t_fit * rev_per_s;
  }
  return out;
}

}  // namespace objectives
