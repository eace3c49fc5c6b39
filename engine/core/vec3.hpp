#pragma once
// A plain 3-vector of doubles usable on host and device. Eigen is used on the host side
// (fits); the hot physics path needs a trivially copyable struct that nvcc handles
// without Eigen's device caveats, so it is written out here once.
#include <cmath>

#include "engine/core/hd.hpp"

namespace engine {

struct Vec3 {
  double x = 0.0, y = 0.0, z = 0.0;
};

TUMBLER_HD Vec3 make_vec3(double x, double y, double z) { return Vec3{x, y, z}; }
TUMBLER_HD Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
TUMBLER_HD Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
TUMBLER_HD Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
TUMBLER_HD Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
TUMBLER_HD Vec3 operator*(Vec3 a, double s) { return {s * a.x, s * a.y, s * a.z}; }
TUMBLER_HD Vec3& operator+=(Vec3& a, Vec3 b) {
  a.x += b.x;
  a.y += b.y;
  a.z += b.z;
  return a;
}
TUMBLER_HD double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
TUMBLER_HD Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
TUMBLER_HD double norm2(Vec3 a) { return dot(a, a); }
TUMBLER_HD double norm(Vec3 a) { return sqrt(dot(a, a)); }

}  // namespace engine
