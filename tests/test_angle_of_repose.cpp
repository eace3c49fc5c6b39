// Dynamic angle of repose on synthetic beds whose free surface is a known tilted plane.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "objectives/angle_of_repose.hpp"

using engine::Vec3;
using objectives::dynamic_angle_of_repose;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double R = 0.1, r = 0.002, d = 2 * r;

// Square lattice (spacing d in x and y, 5 layers in z, each layer shifted by a fraction of
// a spacing so the end view is not a single lattice) of particles wholly below the plane
// y = tan(theta) x + c and wholly inside the drum.
std::vector<Vec3> tilted_bed(double theta_deg, double c) {
  const double slope = std::tan(theta_deg * kPi / 180.0);
  std::vector<Vec3> pos;
  for (int layer = 0; layer < 5; ++layer) {
    const double shift = 0.2 * d * layer;
    for (double x = -R + shift; x <= R; x += d)
      for (double y = -R + shift; y <= R; y += d)
        if (y + r <= slope * x + c && std::hypot(x, y) <= R - r)
          pos.push_back({x, y, (layer + 0.5) * d});
  }
  return pos;
}

double angle_of(const std::vector<Vec3>& pos) {
  const auto res = dynamic_angle_of_repose(pos, std::vector<double>(pos.size(), r), R);
  EXPECT_GE(res.columns_used, 5);
  return res.angle_degrees;
}

}  // namespace

TEST(AngleOfRepose, RecoversTiltedPlanes) {
  for (double theta : {25.0, 35.0})
    for (double c : {0.0, -0.02, 0.02}) {
      SCOPED_TRACE(testing::Message() << "theta " << theta << " c " << c);
      EXPECT_NEAR(angle_of(tilted_bed(theta, c)), theta, 1.5);
    }
}

TEST(AngleOfRepose, SignFollowsRisingSide) {
  // Mirrored bed (rises towards -x, as a clockwise drum would make it) gives a negative angle.
  EXPECT_NEAR(angle_of(tilted_bed(-30.0, 0.0)), -30.0, 1.5);
  EXPECT_NEAR(angle_of(tilted_bed(0.0, -0.03)), 0.0, 1.5);
}

TEST(AngleOfRepose, IgnoresSaltatingParticle) {
  auto pos = tilted_bed(30.0, 0.0);
  const double slope = std::tan(30.0 * kPi / 180.0);
  // Airborne, 5 d above the surface, far enough from the bed's middle to lever the line: the
  // plain column maximum would tilt the fit by about 2.4 degrees here.
  pos.push_back({0.05, slope * 0.05 + 5 * d, 0.5 * d});
  EXPECT_NEAR(angle_of(pos), 30.0, 1.5);
}

TEST(AngleOfRepose, EmptyBedIsNaN) {
  const auto res = dynamic_angle_of_repose({}, {}, R);
  EXPECT_EQ(res.columns_used, 0);
  EXPECT_TRUE(std::isnan(res.angle_degrees));
}
