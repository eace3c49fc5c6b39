// The stop rule of a mixing run (study/mixing_stop_rule.hpp, SPEC §6: M has stayed >= the
// stop level for one revolution) on made-up curves of samples, whose stopping times are
// read off by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "study/mixing_stop_rule.hpp"

using study::MixingStopRule;

namespace {

// The first sample time at which the rule allows a stop (NaN: none), samples every
// `interval` from t = 0.
double first_stop(MixingStopRule rule, const std::vector<double>& m, double interval) {
  for (std::size_t k = 0; k < m.size(); ++k) {
    const double t = static_cast<double>(k) * interval;
    rule.observe(t, m[k]);
    if (rule.done(t)) return t;
  }
  return std::nan("");
}

}  // namespace

// A revolution of 0.2 s, samples every 0.05 s. M reaches the level at 0, falls below it at
// 0.1 and stays above it from 0.15: the wait starts again at 0.15 and ends at 0.35. A rule
// that kept the first crossing would stop at 0.2; one that stopped at the level's first
// touch, at 0.
TEST(MixingStopRule, ADipBelowTheLevelStartsTheRevolutionAgain) {
  const MixingStopRule rule(0.95, 0.2, 1e-3);
  const std::vector<double> m = {0.96, 0.96, 0.5, 0.96, 0.96, 0.96, 0.96, 0.96, 0.96};
  EXPECT_NEAR(first_stop(rule, m, 0.05), 0.35, 1e-12);
  // Never below after the first touch: one revolution after it.
  EXPECT_NEAR(first_stop(rule, {0.5, 0.96, 0.96, 0.96, 0.96, 0.96, 0.96}, 0.05), 0.25, 1e-12);
  // The level itself counts as reached (M >= level).
  EXPECT_NEAR(first_stop(rule, {0.95, 0.95, 0.95, 0.95, 0.95}, 0.05), 0.2, 1e-12);
  // Below the level at the revolution's end: no stop then.
  EXPECT_TRUE(std::isnan(first_stop(rule, {0.96, 0.96, 0.96, 0.96, 0.9, 0.96}, 0.05)));
}

// Times accumulated step by step fall short of the exact revolution by rounding: the
// revolution counts as done half a step early, and not a whole step early.
TEST(MixingStopRule, TheRevolutionEndsWithinHalfAStep) {
  const double dt = 1e-3, rev = 0.2;
  MixingStopRule rule(0.9, rev, dt);
  rule.observe(0.0, 1.0);
  double t = 0.0;
  for (int k = 0; k < 200; ++k) t += dt;  // 0.2 by rounding, not exactly
  EXPECT_TRUE(rule.done(t));
  EXPECT_TRUE(rule.done(rev - 0.49 * dt));
  EXPECT_FALSE(rule.done(rev - 0.51 * dt));
  EXPECT_FALSE(rule.done(rev - dt));
}

// A drum at rest (revolution 0) never stops by this rule, however long M stays above.
TEST(MixingStopRule, ADrumThatDoesNotTurnNeverStopsByIt) {
  const MixingStopRule rule(0.95, 0.0, 1e-3);
  EXPECT_TRUE(std::isnan(first_stop(rule, std::vector<double>(100, 1.0), 0.05)));
}

// A continued run (the checkpoint's above_since) waits for the rest of the same
// revolution, as the uninterrupted run does; a NaN M (a sample of a blown-up state never
// gets here, but the comparison is what decides) is not above the level.
TEST(MixingStopRule, AContinuedRunKeepsItsWait) {
  MixingStopRule rule(0.95, 0.2, 1e-3, /*above_since=*/0.1);
  EXPECT_DOUBLE_EQ(rule.above_since(), 0.1);
  rule.observe(0.25, 0.97);  // still above: the wait goes on from 0.1
  EXPECT_FALSE(rule.done(0.25));
  rule.observe(0.3, 0.97);
  EXPECT_TRUE(rule.done(0.3));
  rule.observe(0.35, std::nan(""));
  EXPECT_TRUE(std::isnan(rule.above_since()));
  EXPECT_FALSE(rule.done(0.35));
}
