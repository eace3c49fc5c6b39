#pragma once
// A plain 3-vector usable on host and device. Eigen is used on the host side (fits); the
// hot physics path needs a trivially copyable struct that nvcc handles without Eigen's
// device caveats, so it is written out here once.
//
// It is a template on the real type so that the contact law can be evaluated in float
// (scene option numerics.force_precision) from the same source as in double; Vec3 (double)
// is what positions, velocities and everything else use. The scalar of a product is not
// deduced, so `2 * v` and `0.5 * v` keep working and take the vector's precision.
#include <cmath>

#include "engine/core/hd.hpp"

namespace engine {

template <class Real>
struct Vec3T {
  Real x = 0, y = 0, z = 0;
};
using Vec3 = Vec3T<double>;
using Vec3f = Vec3T<float>;

template <class T>
struct NonDeduced {
  using type = T;
};
template <class T>
using NonDeducedT = typename NonDeduced<T>::type;

TUMBLER_HD double real_sqrt(double x) { return sqrt(x); }
TUMBLER_HD float real_sqrt(float x) { return sqrtf(x); }

// Component-wise conversion (rounds to nearest when narrowing); the identity for To == From.
template <class To, class From>
TUMBLER_HD Vec3T<To> vec3_cast(Vec3T<From> a) {
  return Vec3T<To>{static_cast<To>(a.x), static_cast<To>(a.y), static_cast<To>(a.z)};
}

TUMBLER_HD Vec3 make_vec3(double x, double y, double z) { return Vec3{x, y, z}; }
template <class R>
TUMBLER_HD Vec3T<R> operator+(Vec3T<R> a, Vec3T<R> b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
template <class R>
TUMBLER_HD Vec3T<R> operator-(Vec3T<R> a, Vec3T<R> b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <class R>
TUMBLER_HD Vec3T<R> operator-(Vec3T<R> a) {
  return {-a.x, -a.y, -a.z};
}
template <class R>
TUMBLER_HD Vec3T<R> operator*(NonDeducedT<R> s, Vec3T<R> a) {
  return {s * a.x, s * a.y, s * a.z};
}
template <class R>
TUMBLER_HD Vec3T<R> operator*(Vec3T<R> a, NonDeducedT<R> s) {
  return {s * a.x, s * a.y, s * a.z};
}
template <class R>
TUMBLER_HD Vec3T<R>& operator+=(Vec3T<R>& a, Vec3T<R> b) {
  a.x += b.x;
  a.y += b.y;
  a.z += b.z;
  return a;
}
template <class R>
TUMBLER_HD R dot(Vec3T<R> a, Vec3T<R> b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <class R>
TUMBLER_HD Vec3T<R> cross(Vec3T<R> a, Vec3T<R> b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <class R>
TUMBLER_HD R norm2(Vec3T<R> a) {
  return dot(a, a);
}
template <class R>
TUMBLER_HD R norm(Vec3T<R> a) {
  return real_sqrt(dot(a, a));
}

}  // namespace engine
