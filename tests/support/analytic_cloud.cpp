#include "support/analytic_cloud.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "tangle/scenes/error.h"
#include "tangle/scenes/random.h"

namespace tangle {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Nearest positive ray parameter t (point = t * d, ray from the origin) on the lateral
// surface of the finite cylinder [a, b] of radius r, or +inf.
double HitCylinder(const Vec3& d, const Vec3& a, const Vec3& b, double r) {
  const Vec3 w = (b - a).normalized();
  const double len = (b - a).norm();
  const Vec3 m = -a;
  const Vec3 dp = d - d.dot(w) * w;
  const Vec3 mp = m - m.dot(w) * w;
  const double qa = dp.squaredNorm();
  if (qa < 1e-18) return kInf;
  const double qb = 2 * mp.dot(dp);
  const double qc = mp.squaredNorm() - r * r;
  const double disc = qb * qb - 4 * qa * qc;
  if (disc < 0) return kInf;
  const double sq = std::sqrt(disc);
  for (const double t : {(-qb - sq) / (2 * qa), (-qb + sq) / (2 * qa)}) {
    if (t <= 0) continue;
    const double s = (m + t * d).dot(w);
    if (s >= 0 && s <= len) return t;
  }
  return kInf;
}

double HitSphere(const Vec3& d, const Vec3& c, double r) {
  const double qa = d.squaredNorm();
  const double qb = -2 * d.dot(c);
  const double qc = c.squaredNorm() - r * r;
  const double disc = qb * qb - 4 * qa * qc;
  if (disc < 0) return kInf;
  const double t = (-qb - std::sqrt(disc)) / (2 * qa);
  return t > 0 ? t : kInf;
}

double HitDisc(const Vec3& d, const Vec3& c, const Vec3& n, double r) {
  const double dn = d.dot(n);
  if (std::abs(dn) < 1e-12) return kInf;
  const double t = c.dot(n) / dn;
  if (t <= 0 || (t * d - c).norm() > r) return kInf;
  return t;
}

struct Primitive {
  enum Kind { kCylinder, kSphere, kDisc } kind;
  Vec3 a, b;  // cylinder ends; sphere/disc centre in a; disc normal in b
  double r;
  int label;
};

}  // namespace

Cloud RenderAnalyticCloud(const AnalyticScene& scene) {
  const CameraIntrinsics& K = scene.intrinsics;
  if (K.width <= 0 || K.height <= 0 || !(K.fx > 0) || !(K.fy > 0)) {
    throw InputError("RenderAnalyticCloud: bad intrinsics " + std::to_string(K.width) + " x " +
                     std::to_string(K.height));
  }
  std::vector<Primitive> prims;
  for (std::size_t k = 0; k < scene.tubes.size(); ++k) {
    const AnalyticTube& tube = scene.tubes[k];
    if (tube.nodes.size() < 2 || !(tube.radius_m > 0)) {
      throw InputError("RenderAnalyticCloud: tube " + std::to_string(k) +
                       " needs >= 2 nodes and a radius > 0");
    }
    const int label = 2 + static_cast<int>(k);
    const double r = tube.radius_m;
    for (std::size_t i = 0; i + 1 < tube.nodes.size(); ++i) {
      prims.push_back({Primitive::kCylinder, tube.nodes[i], tube.nodes[i + 1], r, label});
      if (i > 0) prims.push_back({Primitive::kSphere, tube.nodes[i], Vec3::Zero(), r, label});
    }
    const Vec3& n0 = tube.nodes[0];
    const Vec3& n1 = tube.nodes[1];
    const Vec3& m0 = tube.nodes[tube.nodes.size() - 2];
    const Vec3& m1 = tube.nodes.back();
    prims.push_back({Primitive::kDisc, n0, (n1 - n0).normalized(), r, label});
    prims.push_back({Primitive::kDisc, m1, (m1 - m0).normalized(), r, label});
  }

  const std::size_t n_px = static_cast<std::size_t>(K.width) * K.height;
  std::vector<double> t_best(n_px, kInf);
  std::vector<std::uint16_t> label(n_px, 0);
  auto ray = [&](int u, int v) { return Vec3((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0); };
  if (scene.floor) {
    // Ray direction has z = 1, so the floor z = D is hit at t = D.
    std::fill(t_best.begin(), t_best.end(), scene.floor_depth_m);
    std::fill(label.begin(), label.end(), 1);
  }
  for (const Primitive& p : prims) {
    // Pixel box of the primitive's bounding box (all corners in front of the camera).
    Vec3 lo = p.a.cwiseMin(p.kind == Primitive::kCylinder ? p.b : p.a).array() - p.r;
    Vec3 hi = p.a.cwiseMax(p.kind == Primitive::kCylinder ? p.b : p.a).array() + p.r;
    if (lo.z() <= 1e-6) continue;
    double u_lo = kInf, u_hi = -kInf, v_lo = kInf, v_hi = -kInf;
    for (int c = 0; c < 8; ++c) {
      const Vec3 q((c & 1) ? hi.x() : lo.x(), (c & 2) ? hi.y() : lo.y(), (c & 4) ? hi.z() : lo.z());
      const double u = K.fx * q.x() / q.z() + K.cx;
      const double v = K.fy * q.y() / q.z() + K.cy;
      u_lo = std::min(u_lo, u); u_hi = std::max(u_hi, u);
      v_lo = std::min(v_lo, v); v_hi = std::max(v_hi, v);
    }
    const int u0 = std::max(0, static_cast<int>(std::floor(u_lo)) - 1);
    const int u1 = std::min(K.width - 1, static_cast<int>(std::ceil(u_hi)) + 1);
    const int v0 = std::max(0, static_cast<int>(std::floor(v_lo)) - 1);
    const int v1 = std::min(K.height - 1, static_cast<int>(std::ceil(v_hi)) + 1);
    for (int v = v0; v <= v1; ++v) {
      for (int u = u0; u <= u1; ++u) {
        const Vec3 d = ray(u, v);
        double t = kInf;
        switch (p.kind) {
          case Primitive::kCylinder: t = HitCylinder(d, p.a, p.b, p.r); break;
          case Primitive::kSphere: t = HitSphere(d, p.a, p.r); break;
          case Primitive::kDisc: t = HitDisc(d, p.a, p.b, p.r); break;
        }
        const std::size_t i = static_cast<std::size_t>(v) * K.width + u;
        if (t < t_best[i]) {
          t_best[i] = t;
          label[i] = static_cast<std::uint16_t>(p.label);
        }
      }
    }
  }

  Cloud cloud;
  cloud.width = K.width;
  cloud.height = K.height;
  cloud.points.resize(n_px);
  cloud.labels = std::move(label);
  Rng rng(scene.seed);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int v = 0; v < K.height; ++v) {
    for (int u = 0; u < K.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * K.width + u;
      if (!std::isfinite(t_best[i])) {
        cloud.points[i] = Vec3f(nan, nan, nan);
        continue;
      }
      // Axial noise: the depth moves along the pixel's ray (the pixel stays the same).
      const double z = t_best[i] + (scene.noise_sigma_m > 0 ? rng.Normal(0.0, scene.noise_sigma_m) : 0.0);
      cloud.points[i] = (ray(u, v) * z).cast<float>();
    }
  }
  return cloud;
}

AnalyticTube BentTube(const std::vector<Vec3>& corners, double bend_radius_m, double radius_m,
                      double step_rad) {
  if (corners.size() < 2) throw InputError("BentTube: needs >= 2 corners");
  AnalyticTube tube;
  tube.radius_m = radius_m;
  tube.nodes.push_back(corners.front());
  for (std::size_t i = 1; i + 1 < corners.size(); ++i) {
    const Vec3 in = (corners[i] - corners[i - 1]).normalized();
    const Vec3 out = (corners[i + 1] - corners[i]).normalized();
    const double turn = std::acos(std::clamp(in.dot(out), -1.0, 1.0));
    if (turn < 1e-9 || bend_radius_m <= 0) {
      tube.nodes.push_back(corners[i]);
      continue;
    }
    // Arc tangent to both legs: it starts bend_radius * tan(turn / 2) before the corner.
    const double back = bend_radius_m * std::tan(turn / 2);
    const Vec3 start = corners[i] - back * in;
    // Towards the arc's centre: perpendicular to the incoming leg, in the plane of the turn.
    const Vec3 normal_dir = (out - out.dot(in) * in).normalized();
    const Vec3 centre = start + bend_radius_m * normal_dir;
    const int steps = std::max(1, static_cast<int>(std::ceil(turn / step_rad)));
    const Vec3 r0 = start - centre;
    const Vec3 axis = in.cross(out).normalized();
    for (int s = 0; s <= steps; ++s) {
      const double a = turn * s / steps;
      tube.nodes.push_back(centre + Eigen::AngleAxisd(a, axis) * r0);
    }
  }
  tube.nodes.push_back(corners.back());
  return tube;
}

}  // namespace tangle
