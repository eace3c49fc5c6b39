#pragma once
// Axial transport diagnostics (issue 7): how the two species travel along the drum axis.
// Pure computation on sampled particle data (axial position z, species and persistent id
// of every particle at each sample time); no engine dependency.
//
// 1. Mid-plane crossings. Between consecutive samples a particle whose side of the plane
//    z = L/2 changed has crossed it: upwards (+z) if it went from z < L/2 to z >= L/2,
//    downwards otherwise. Gross exchange = up + down, net = up - down, per species.
//    Sampling caveat: only the side at the sample times is seen, so a particle that crosses
//    an even number of times between two samples is missed and an odd number counts once.
//    The counts are therefore a lower bound on the true crossings; they are exact for the
//    particles whose axial excursion within one interval, |dz| <= v_z,max * dt_sample, is
//    smaller than their distance to the plane. A finer sample interval raises the gross
//    count of a dispersive (random-walk) motion roughly as 1/sqrt(dt_sample), while the
//    net count of each species does not depend on it: gross numbers are comparable only
//    between runs with the same sample interval.
//
// 2. Axial dispersion coefficient D of each species, from the spreading of the particles'
//    axial displacements dz_i(t) = z_i(t) - z_i(t0) (t0 = first sample): for a dispersive
//    motion Var_i(dz_i) = 2 D (t - t0). The variance is taken about the species' mean
//    displacement, so a bulk drift of the species (convection) does not enter D.
//    Why displacements and not the variance of the species' positions: each species starts
//    as a block against an end cap (A in [0, L/2], B in [L/2, L]); the cap reflects the
//    spreading from t0 on and, for a block against a reflecting wall, the position
//    variance grows at rate D, not 2 D (d<z^2>/dt = 2 D and d<z>/dt = 2 D / L give
//    d Var/dt = 2 D - 2 (L/4)(2 D / L) = D); a fit of sigma^2 = sigma0^2 + 2 D t to the
//    position variance would halve D. The position mean and variance are still recorded.
//    Walls: only the particles that start at least 3 sigma_max from both end caps enter
//    Var(dz) (the "interior" particles), and the fit window ends at the first sample where
//    Var(dz) exceeds sigma_max^2, sigma_max = kDispersionSigmaFraction * L = L / 20
//    (Var(dz) <= L^2/400 = 3 % of the uniform variance L^2/12): within the window an
//    interior particle meets a cap only with a displacement beyond 3 sigma (0.13 % of a
//    Gaussian spread), so the caps do not bias D. Least squares of
//    Var(dz)(t) = sigma0^2 + 2 D (t - t0) over the window (at least 3 samples) gives D and
//    its standard error. The error is the ordinary least-squares one: successive samples
//    of a cumulative displacement are correlated, so it understates the true uncertainty
//    (replicate seeds give the honest spread).
//
// 3. Convective share (see convective_share below for why this definition):
//      share = (|net_A| + |net_B|) / (gross_A + gross_B)
//    with the crossing counts summed over the mixing period [t0, t_end] (t_end = the time
//    the Lacey index first reached the target, or the end of the run).
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace objectives {

inline constexpr double kDispersionSigmaFraction = 0.05;  // sigma_max = L / 20
inline constexpr double kDispersionInteriorSigmas = 3.0;  // interior: >= 3 sigma_max from a cap

// Time series of one run, one entry per sample (species 0 = A, 1 = B).
struct AxialSeries {
  double drum_length = 0.0;  // L [m]; the plane is z = L/2
  std::vector<double> time;  // sample times [s]
  // Crossings of the plane in the interval (time[k-1], time[k]]; entry 0 is 0 (no interval).
  std::array<std::vector<std::int64_t>, 2> up;    // towards +z
  std::array<std::vector<std::int64_t>, 2> down;  // towards -z
  std::array<std::vector<double>, 2> mean_z;      // mean axial position of the species [m]
  std::array<std::vector<double>, 2> var_z;       // variance of the species' positions [m^2]
  // Variance of the displacement z_i(t) - z_i(time[0]) over the species' interior
  // particles (NaN when it has fewer than 2) [m^2]; entry 0 is 0.
  std::array<std::vector<double>, 2> disp_var;
  std::array<std::int64_t, 2> count{{0, 0}};     // particles of each species
  std::array<std::int64_t, 2> interior{{0, 0}};  // of which interior (enter disp_var)
};

// Builds an AxialSeries sample by sample, keeping only the previous and the first axial
// position of every particle (a whole trajectory is never held in memory).
class AxialTracker {
 public:
  // drum_length must be positive and finite (std::invalid_argument otherwise).
  explicit AxialTracker(double drum_length);

  // One sample. z, species (0 or 1) and id are per particle, in any order; the ids must be
  // unique, the same set at every sample, and keep their species; times must increase.
  // Violations throw std::invalid_argument naming the problem.
  void add_sample(double time, const std::vector<double>& z,
                  const std::vector<std::uint8_t>& species, const std::vector<std::uint32_t>& id);

  const AxialSeries& series() const { return s_; }

  // Everything the tracker holds, to continue a run from a checkpoint (study/checkpoint):
  // a tracker given the state of another continues exactly as that one would.
  struct State {
    AxialSeries series;
    std::vector<std::uint32_t> ids;
    std::vector<std::uint8_t> species, interior;
    std::vector<double> z0, z_prev;
  };
  State state() const { return {s_, ids_, species_, interior_, z0_, z_prev_}; }
  // Throws std::invalid_argument for per-particle arrays of different lengths or another
  // drum length.
  void restore(const State& st);

 private:
  AxialSeries s_;
  std::vector<std::uint32_t> ids_;     // sorted ids of the first sample
  std::vector<std::uint8_t> species_;  // by sorted id
  std::vector<double> z0_, z_prev_;    // by sorted id
  std::vector<std::uint8_t> interior_; // by sorted id
};

// Running sums: out[k] = v[0] + ... + v[k].
std::vector<std::int64_t> cumulative(const std::vector<std::int64_t>& v);

struct DispersionFit {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  double D = kNaN;         // [m^2/s]; NaN when !ok
  double D_se = kNaN;      // standard error of D [m^2/s]; NaN when !ok
  double sigma0_2 = kNaN;  // fitted intercept [m^2]
  int points = 0;         // samples in the window
  double t_end = 0.0;     // last sample time in the window [s]
  bool ok = false;
  std::string note;       // why not ok
};

// Fit of disp_var(t) = sigma0^2 + 2 D (t - time[0]) over the early window (see the file
// comment): samples from the first while disp_var <= (sigma_fraction * L)^2.
DispersionFit fit_dispersion(const std::vector<double>& time, const std::vector<double>& disp_var,
                             double drum_length, double sigma_fraction = kDispersionSigmaFraction);

// The convective share of the axial exchange over the intervals that end at or before
// t_end: (|sum net_A| + |sum net_B|) / (sum gross_A + sum gross_B); NaN without crossings.
//
// Why this definition. A convective (bulk) motion carries each species across the plane
// one way: while the bed is still segregated, every crossing of A is upwards and every
// crossing of B downwards, so |net| = gross and the share is 1. A dispersive motion is a
// random walk: each particle near the plane is as likely to cross one way as the other, so
// crossings come in up/down pairs and only the concentration difference across the plane
// leaves a net count. Over a whole mixing period a dispersive motion must still move N/4
// particles of each species net (the species end up spread evenly), but it needs many
// more crossings for it: for a random walk with step s = sqrt(2 D dt_sample) per sample
// the share is of order s / L (about 1.2 s / L for random walks from the split, unit test),
// small whenever a step is much shorter than the drum. So the share is near 1 for convection, near 0 (of order
// s / L) for dispersion. It ends at t_end (the mixing time) because after mixing both
// mechanisms keep exchanging particles both ways with no net transport, which would dilute
// the share with time spent mixed. Like the gross counts it depends on the sample
// interval: compare shares of runs sampled alike.
double convective_share(const AxialSeries& s, double t_end);

}  // namespace objectives
