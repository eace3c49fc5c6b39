#pragma once
// When a mixing run may stop (SPEC §6): once the Lacey index M has stayed at or above the
// stop level for one whole revolution. A sample below the level starts the wait again, so
// a curve that touches the level, falls back and rises again stops one revolution after
// its last rise, not after its first touch. The rule sees only the samples (M is known at
// sample times): "stayed" means every sample since the first of the current run above
// the level. A drum that does not turn (revolution 0) never stops by this rule, only at
// t_max. Kept apart from the run loop (study/scene_run.cpp) so that it can be tested on
// a made-up curve.
#include <cmath>
#include <limits>

namespace study {

class MixingStopRule {
 public:
  // dt: the time step; times accumulated step by step may fall short of a revolution by
  // rounding, so the revolution counts as done half a step early.
  MixingStopRule(double stop_level, double revolution, double dt,
                 double above_since = std::numeric_limits<double>::quiet_NaN())
      : level_(stop_level), revolution_(revolution), dt_(dt), above_since_(above_since) {}

  // A sample of M at time t (samples in time order).
  void observe(double t, double m) {
    if (m >= level_) {
      if (std::isnan(above_since_)) above_since_ = t;
    } else {
      above_since_ = std::numeric_limits<double>::quiet_NaN();
    }
  }

  // Whether the run may stop at time t (the time of the latest sample).
  bool done(double t) const {
    return !std::isnan(above_since_) && revolution_ > 0.0 && t - above_since_ >= revolution_ - 0.5 * dt_;
  }

  // The time of the first sample of the current run at or above the level (NaN: none);
  // a checkpoint carries it, so a continued run waits exactly as the uninterrupted one.
  double above_since() const { return above_since_; }

 private:
  double level_, revolution_, dt_, above_since_;
};

}  // namespace study
