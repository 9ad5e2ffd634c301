#include "tangle/scenes/geometry.h"

#include <algorithm>
#include <cmath>

#include "tangle/scenes/error.h"
#include "tangle/scenes/segment_closest.h"

namespace tangle {

Pose LookAt(const Vec3& eye, const Vec3& target, const Vec3& up_hint) {
  const Vec3 forward = target - eye;
  if (!(forward.norm() > 1e-9)) {
    throw InputError("LookAt: eye and target coincide");
  }
  const Vec3 z = forward.normalized();
  // Image "up" is camera -y, so camera +y points along -up projected off the view axis.
  const Vec3 down = -up_hint;
  Vec3 y = down - down.dot(z) * z;
  if (!(y.norm() > 1e-9)) {
    throw InputError("LookAt: view direction is parallel to up_hint");
  }
  y.normalize();
  const Vec3 x = y.cross(z);
  Pose T = Pose::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = eye;
  return T;
}

double PointSegmentDistance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  double t = len2 > 0.0 ? (p - a).dot(ab) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return (a + t * ab - p).norm();
}

void SegmentClosestParams(const Vec3& a0, const Vec3& a1, const Vec3& b0, const Vec3& b1,
                          double* s_out, double* t_out) {
  // Closest points of two segments (clamped parameters, standard derivation).
  const Vec3 d1 = a1 - a0;
  const Vec3 d2 = b1 - b0;
  const Vec3 r = a0 - b0;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  double s = 0.0;
  double t = 0.0;
  constexpr double kEps = 1e-18;
  if (a <= kEps && e <= kEps) {
  } else if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > kEps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  *s_out = s;
  *t_out = t;
}

double SegmentSegmentDistance(const Vec3& a0, const Vec3& a1, const Vec3& b0, const Vec3& b1) {
  double s = 0.0, t = 0.0;
  SegmentClosestParams(a0, a1, b0, b1, &s, &t);
  return ((a0 + s * (a1 - a0)) - (b0 + t * (b1 - b0))).norm();
}

}  // namespace tangle
