// Analytic walls: closest points and normals against hand geometry (SPEC §2).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "engine/physics/contact_kinematics.hpp"
#include "engine/physics/walls.hpp"

using namespace engine;

namespace {
constexpr double kPi = 3.141592653589793;
constexpr double a = 0.0015;

void expect_vec(Vec3 v, Vec3 e, double tol = 1e-15) {
  EXPECT_NEAR(v.x, e.x, tol);
  EXPECT_NEAR(v.y, e.y, tol);
  EXPECT_NEAR(v.z, e.z, tol);
}
}  // namespace

TEST(WallGeometry, CylinderOverlapAndInwardNormal) {
  const double R = 0.05, delta = 1e-5, ang = 0.7;
  const double r = R - a + delta;
  const WallContact c = cylinder_contact({r * std::cos(ang), r * std::sin(ang), 0.03}, a, R);
  ASSERT_TRUE(c.touching);
  EXPECT_NEAR(c.overlap, delta, 1e-15);
  expect_vec(c.n, {-std::cos(ang), -std::sin(ang), 0});
  expect_vec(c.point, {R * std::cos(ang), R * std::sin(ang), 0.03});
  EXPECT_FALSE(cylinder_contact({R - a - 1e-6, 0, 0.03}, a, R).touching);
}

TEST(WallGeometry, CapsFaceIntoTheDrum) {
  const WallContact left = cap_contact({0.01, 0.02, a - 2e-6}, a, 0.0, true);
  ASSERT_TRUE(left.touching);
  EXPECT_NEAR(left.overlap, 2e-6, 1e-15);
  expect_vec(left.n, {0, 0, 1});
  const WallContact right = cap_contact({0.01, 0.02, 0.1 - a + 3e-6}, a, 0.1, false);
  ASSERT_TRUE(right.touching);
  EXPECT_NEAR(right.overlap, 3e-6, 1e-15);
  expect_vec(right.n, {0, 0, -1});
  expect_vec(right.point, {0.01, 0.02, 0.1});
}

// Plate at lab angle 0: the half-plane y = 0, x in [0.01, 0.05], z in [0, 0.075].
TEST(WallGeometry, PlateFaceBothSides) {
  for (double side : {1.0, -1.0}) {
    const WallContact c =
        plate_contact({0.03, side * (a - 4e-6), 0.02}, a, 1.0, 0.0, 0.01, 0.05, 0.0, 0.075, 0.0);
    ASSERT_TRUE(c.touching);
    EXPECT_NEAR(c.overlap, 4e-6, 1e-15);
    expect_vec(c.n, {0, side, 0});
    expect_vec(c.point, {0.03, 0, 0.02});
  }
}

TEST(WallGeometry, PlateEdgeAndCorner) {
  // Beyond the free (inner) edge r = 0.01, level with the plate: the edge is closest.
  const WallContact edge =
      plate_contact({0.01 - a + 1e-6, 0.0, 0.02}, a, 1.0, 0.0, 0.01, 0.05, 0.0, 0.075, 0.0);
  ASSERT_TRUE(edge.touching);
  EXPECT_NEAR(edge.overlap, 1e-6, 1e-15);
  expect_vec(edge.n, {-1, 0, 0});
  // Diagonally off the corner (r = 0.01, z = 0.075): the normal points from the corner.
  const double d = a - 1e-6;
  const Vec3 x{0.01 - d / std::sqrt(3.0), d / std::sqrt(3.0), 0.075 + d / std::sqrt(3.0)};
  const WallContact corner = plate_contact(x, a, 1.0, 0.0, 0.01, 0.05, 0.0, 0.075, 0.0);
  ASSERT_TRUE(corner.touching);
  EXPECT_NEAR(corner.overlap, 1e-6, 1e-12);
  const double k = 1.0 / std::sqrt(3.0);
  expect_vec(corner.n, {-k, k, k}, 1e-12);
  expect_vec(corner.point, {0.01, 0, 0.075}, 1e-15);
  // Past the plate's axial end by more than a radius: no contact.
  EXPECT_FALSE(plate_contact({0.03, 0, 0.075 + a + 1e-7}, a, 1.0, 0.0, 0.01, 0.05, 0.0, 0.075, 0.0)
                   .touching);
}

TEST(WallGeometry, ThickPlateIsInflatedByHalfItsThickness) {
  const WallContact c =
      plate_contact({0.03, 0.001 + a - 2e-6, 0.02}, a, 1.0, 0.0, 0.01, 0.05, 0.0, 0.075, 0.002);
  ASSERT_TRUE(c.touching);
  EXPECT_NEAR(c.overlap, 2e-6, 1e-14);
  expect_vec(c.point, {0.03, 0.001, 0.02}, 1e-15);
}

// A plate turned with the drum equals the drum-frame contact rotated back to the lab.
TEST(WallGeometry, RotatedPlateMatchesDrumFrame) {
  WallSet walls;
  walls.drum_radius = 0.05;
  walls.drum_length = 0.1;
  walls.plate_count = 1;
  walls.plates[0] = {0.3, 0.01, 0.05, 0.0, 0.075};
  const double theta = 1.1;
  const Vec3 drum_frame{0.03 * std::cos(0.3) - (a - 5e-6) * std::sin(0.3),
                        0.03 * std::sin(0.3) + (a - 5e-6) * std::cos(0.3), 0.04};
  const double c = std::cos(theta), s = std::sin(theta);
  const Vec3 lab{c * drum_frame.x - s * drum_frame.y, s * drum_frame.x + c * drum_frame.y, 0.04};
  turn_walls(walls, theta);
  const WallContact w = wall_contact(walls, 3, lab, a);
  ASSERT_TRUE(w.touching);
  EXPECT_NEAR(w.overlap, 5e-6, 1e-14);
  const double ang = 0.3 + theta;
  expect_vec(w.n, {-std::sin(ang), std::cos(ang), 0}, 1e-12);
}

// A particle at rest touching a turning plate sees the plate's velocity omega x r.
TEST(WallGeometry, ParticleOnRotatingPlateSeesPlateVelocity) {
  const double omega = kPi;
  const WallContact w = plate_contact({0.03, a - 1e-6, 0.02}, a, 1.0, 0.0, 0.01, 0.05, 0.0,
                                      0.075, 0.0);
  ASSERT_TRUE(w.touching);
  const ParticleState p{{0.03, a - 1e-6, 0.02}, {}, {}, a, 1.0, 1};
  const ContactKinematics k = wall_kinematics(p, w, omega);
  // Plate point (0.03, 0, 0.02) moves with (0, omega * 0.03, 0): the particle, at rest,
  // approaches it at that speed.
  expect_vec(k.v_rel, {0, -omega * 0.03, 0}, 1e-15);
  expect_vec(k.w_rel, {0, 0, -omega});
  EXPECT_LT(dot(k.v_rel, k.n), 0.0);
}

// The squared-distance early-outs (kFarMargin) change no decision: close to the contact
// boundary, on either side by a few ulps up to 1e-7, touching is exactly
// "distance < reach" with the distance as a square root, for the cylinder and a plate.
// The probes step by 1e-13 within +-2e-11 (far inside the 1e-9 margin, so a margin of
// the wrong sign fails here) and by 5e-10 out to +-1e-7.
TEST(WallGeometry, EarlyOutsKeepTheExactBoundary) {
  const double R = 0.05;
  int touching = 0, cases = 0;
  std::vector<double> rels;
  for (int k = -200; k <= 200; ++k) rels.push_back(1e-13 * k);
  for (int k = -200; k <= 200; ++k) rels.push_back(5e-10 * k);
  for (const double rel : rels) {
    for (double ang : {0.1, 1.3, 2.9, 4.4}) {
      // Cylinder: touching iff sqrt(x^2 + y^2) + a - R > 0.
      const double r = (R - a) * (1.0 + rel);
      const Vec3 x{r * std::cos(ang), r * std::sin(ang), 0.02};
      const bool exact = std::sqrt(x.x * x.x + x.y * x.y) + a - R > 0.0;
      EXPECT_EQ(cylinder_contact(x, a, R).touching, exact) << rel << " " << ang;
      // Plate face (y = 0, thickness 0.002): touching iff |y| < a + 0.001.
      const double reach = a + 0.001;
      const Vec3 p{0.03, reach * (1.0 + rel) * (ang > 2.0 ? -1.0 : 1.0), 0.02 + 0.001 * ang};
      const bool exact_plate = reach - std::sqrt(p.y * p.y) > 0.0;
      EXPECT_EQ(plate_contact(p, a, 1.0, 0.0, 0.01, 0.05, 0.0, 0.075, 0.002).touching,
                exact_plate)
          << rel << " " << ang;
      touching += exact + exact_plate;
      cases += 2;
    }
  }
  // Both sides of the boundary were sampled.
  EXPECT_GT(touching, cases / 4);
  EXPECT_LT(touching, 3 * cases / 4);
}
