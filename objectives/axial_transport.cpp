#include "objectives/axial_transport.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

namespace objectives {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Side of the plane: a particle exactly on it counts as above, so that every change of side
// is exactly one of "up" or "down".
bool above(double z, double half) { return z >= half; }
}  // namespace

AxialTracker::AxialTracker(double drum_length) {
  if (!(drum_length > 0.0) || !std::isfinite(drum_length))
    throw std::invalid_argument("axial transport: drum length must be positive and finite, got " +
                                std::to_string(drum_length));
  s_.drum_length = drum_length;
}

void AxialTracker::restore(const State& st) {
  const std::size_t n = st.ids.size();
  if (st.species.size() != n || st.interior.size() != n || st.z0.size() != n || st.z_prev.size() != n)
    throw std::invalid_argument("axial transport: a tracker state with per-particle arrays of different lengths");
  if (st.series.drum_length != s_.drum_length)
    throw std::invalid_argument("axial transport: a tracker state of another drum length");
  s_ = st.series;
  ids_ = st.ids;
  species_ = st.species;
  interior_ = st.interior;
  z0_ = st.z0;
  z_prev_ = st.z_prev;
}

void AxialTracker::add_sample(double time, const std::vector<double>& z,
                              const std::vector<std::uint8_t>& species,
                              const std::vector<std::uint32_t>& id) {
  const std::size_t n = z.size();
  if (species.size() != n || id.size() != n)
    throw std::invalid_argument("axial transport: per-particle arrays differ in length: z " +
                                std::to_string(n) + ", species " + std::to_string(species.size()) +
                                ", id " + std::to_string(id.size()));
  if (!std::isfinite(time) || (!s_.time.empty() && !(time > s_.time.back())))
    throw std::invalid_argument("axial transport: sample time " + std::to_string(time) +
                                " does not follow the previous sample");
  for (std::size_t i = 0; i < n; ++i) {
    if (species[i] > 1)
      throw std::invalid_argument("axial transport: species " + std::to_string(species[i]) +
                                  " of particle id " + std::to_string(id[i]) + " is not 0 or 1");
    if (!std::isfinite(z[i]))
      throw std::invalid_argument("axial transport: non-finite z of particle id " +
                                  std::to_string(id[i]));
  }
  // Order by id: the snapshot order of a backend may change between samples.
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return id[a] < id[b]; });
  for (std::size_t k = 1; k < n; ++k)
    if (id[order[k]] == id[order[k - 1]])
      throw std::invalid_argument("axial transport: particle id " + std::to_string(id[order[k]]) +
                                  " appears twice in one sample");

  const double L = s_.drum_length, half = 0.5 * L;
  const bool first = s_.time.empty();
  if (first) {
    ids_.resize(n);
    species_.resize(n);
    z0_.resize(n);
    interior_.resize(n);
    const double margin = kDispersionInteriorSigmas * kDispersionSigmaFraction * L;
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t i = order[k];
      ids_[k] = id[i];
      species_[k] = species[i];
      z0_[k] = z[i];
      interior_[k] = z[i] >= margin && z[i] <= L - margin;
      ++s_.count[species[i]];
      if (interior_[k]) ++s_.interior[species[i]];
    }
    z_prev_ = z0_;
  } else if (n != ids_.size()) {
    throw std::invalid_argument("axial transport: sample at t = " + std::to_string(time) + " has " +
                                std::to_string(n) + " particles, the first had " +
                                std::to_string(ids_.size()));
  }

  std::array<std::int64_t, 2> up{{0, 0}}, down{{0, 0}};
  // Sums for the mean and variance: positions about the plane and displacements, both small
  // against L, so that sum(x^2)/n - mean^2 does not cancel badly.
  std::array<double, 2> sz{{0, 0}}, szz{{0, 0}}, sd{{0, 0}}, sdd{{0, 0}};
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = order[k];
    if (id[i] != ids_[k])
      throw std::invalid_argument("axial transport: sample at t = " + std::to_string(time) +
                                  " has particle id " + std::to_string(id[i]) +
                                  " that the first sample did not have");
    const int sp = species_[k];
    if (species[i] != sp)
      throw std::invalid_argument("axial transport: particle id " + std::to_string(id[i]) +
                                  " changed species");
    const bool was = above(z_prev_[k], half), is = above(z[i], half);
    if (!was && is) ++up[sp];
    if (was && !is) ++down[sp];
    const double u = z[i] - half;
    sz[sp] += u;
    szz[sp] += u * u;
    if (interior_[k]) {
      const double d = z[i] - z0_[k];
      sd[sp] += d;
      sdd[sp] += d * d;
    }
    z_prev_[k] = z[i];
  }

  s_.time.push_back(time);
  for (int sp = 0; sp < 2; ++sp) {
    s_.up[sp].push_back(up[sp]);
    s_.down[sp].push_back(down[sp]);
    const double c = static_cast<double>(s_.count[sp]);
    const double m = c > 0 ? sz[sp] / c : kNaN;
    s_.mean_z[sp].push_back(m + half);
    s_.var_z[sp].push_back(c > 0 ? std::max(0.0, szz[sp] / c - m * m) : kNaN);
    const double ci = static_cast<double>(s_.interior[sp]);
    const double md = ci > 0 ? sd[sp] / ci : kNaN;
    // Population variance about the species' own mean displacement (bulk drift removed).
    s_.disp_var[sp].push_back(ci >= 2 ? std::max(0.0, sdd[sp] / ci - md * md) : kNaN);
  }
}

std::vector<std::int64_t> cumulative(const std::vector<std::int64_t>& v) {
  std::vector<std::int64_t> out(v.size());
  std::partial_sum(v.begin(), v.end(), out.begin());
  return out;
}

DispersionFit fit_dispersion(const std::vector<double>& time, const std::vector<double>& disp_var,
                             double drum_length, double sigma_fraction) {
  if (time.size() != disp_var.size())
    throw std::invalid_argument("fit_dispersion: time and disp_var differ in length");
  if (!(drum_length > 0.0) || !(sigma_fraction > 0.0))
    throw std::invalid_argument("fit_dispersion: drum length and sigma fraction must be positive");
  DispersionFit f;
  f.D = f.D_se = f.sigma0_2 = kNaN;
  const double limit = std::pow(sigma_fraction * drum_length, 2);
  std::size_t n = 0;
  while (n < time.size() && std::isfinite(disp_var[n]) && disp_var[n] <= limit) ++n;
  f.points = static_cast<int>(n);
  if (n < 3) {
    f.note = time.size() < 3 ? "fewer than 3 samples"
                             : "fewer than 3 samples before the spread reached (L/" +
                                   std::to_string(static_cast<int>(std::lround(1.0 / sigma_fraction))) +
                                   ")^2: sample more often";
    return f;
  }
  f.t_end = time[n - 1];
  // Ordinary least squares y = a + b x with x = t - t0 (closed form; two unknowns).
  const double t0 = time[0];
  double mx = 0, my = 0;
  for (std::size_t k = 0; k < n; ++k) {
    mx += time[k] - t0;
    my += disp_var[k];
  }
  mx /= n;
  my /= n;
  double sxx = 0, sxy = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double dx = time[k] - t0 - mx;
    sxx += dx * dx;
    sxy += dx * (disp_var[k] - my);
  }
  const double b = sxy / sxx, a = my - b * mx;
  double rss = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double r = disp_var[k] - (a + b * (time[k] - t0));
    rss += r * r;
  }
  f.D = 0.5 * b;
  f.D_se = 0.5 * std::sqrt(rss / static_cast<double>(n - 2) / sxx);
  f.sigma0_2 = a;
  f.ok = true;
  return f;
}

double convective_share(const AxialSeries& s, double t_end) {
  double net = 0, gross = 0;
  for (int sp = 0; sp < 2; ++sp) {
    std::int64_t up = 0, down = 0;
    for (std::size_t k = 1; k < s.time.size() && s.time[k] <= t_end; ++k) {
      up += s.up[sp][k];
      down += s.down[sp][k];
    }
    net += std::abs(static_cast<double>(up - down));
    gross += static_cast<double>(up + down);
  }
  return gross > 0 ? net / gross : kNaN;
}

}  // namespace objectives
