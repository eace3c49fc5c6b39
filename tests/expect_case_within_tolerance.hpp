#pragma once
// A validation case's verdict recomputed by the test itself from its numbers, instead of
// trusting CaseResult::pass: judge() (engine/validation) is code under test, and a judge
// that always passed would otherwise pass every validation test that reads `pass`.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

// |measured - expected| within the tolerance (a fraction of |expected| when relative),
// measured finite, and the code's own verdict the same.
inline void expect_case_within_tolerance(const std::string& name, double expected, double measured,
                                         double tolerance, bool relative, bool pass) {
  const double allowed = relative ? tolerance * std::fabs(expected) : tolerance;
  EXPECT_TRUE(std::isfinite(measured)) << name << ": measured " << measured;
  EXPECT_LE(std::fabs(measured - expected), allowed)
      << name << ": expected " << expected << ", measured " << measured << ", allowed " << allowed;
  EXPECT_TRUE(pass) << name << ": the code's verdict disagrees with the numbers";
}
