#pragma once
// Mixing time from a Lacey curve (SPEC §6): the raw first crossing of the target and the
// fit M(t) = 1 - (1 - M0) exp(-k (t - t0)), t90_fit = t0 + ln((1 - M0) / (1 - target)) / k.
#include <vector>

namespace objectives {

struct MixingCurve {
  double cell_size = 0.0;     // Lacey cell edge the values were measured with [m]
  int axial_slices = 0;
  std::vector<double> time;   // mixing clock [s]
  std::vector<double> index;  // M over 3D cells
  std::vector<double> axial_index;  // M over axial slices
};

struct MixingTime {
  double target = 0.9;
  double t_raw = 0.0;        // first sample time with M >= target [s]; NaN if never
  bool reached = false;      // the raw crossing happened within the run
  double t_fit = 0.0;        // fitted mixing time [s] (NaN if the fit failed)
  double k = 0.0;            // fitted rate [1/s]
  double m0 = 0.0;           // fitted M at t0
  double t0 = 0.0;           // start of the fit (time of the first sample) [s]
  double fit_rms = 0.0;      // RMS residual of the fit in M
  bool fit_ok = false;
  bool censored = false;     // the run ended below target: t_fit is an extrapolation
  double t_raw_revolutions = 0.0;  // t_raw * omega / (2 pi)
  double t_fit_revolutions = 0.0;
};

// omega [rad/s] converts seconds into revolutions (0 leaves revolutions at 0).
MixingTime mixing_time(const MixingCurve& curve, double target, double omega);

}  // namespace objectives
