// Stage 6b of the `organized` pipeline: the gap of a joint filled along a smooth curve. The
// paper's joining links cylinders end to end but leaves the gap between them empty; at a
// bend that gap is where the tube turns, and a tube model with a hole at every bend misses
// the part a gripper may need. The curve is the cubic Hermite spline between the two end
// points, tangent to both axes, which follows a circular bend closely for turns up to ~100°.
#include <algorithm>
#include <cmath>

#include "tangle/perception/organized_stages.h"
#include "tangle/perception/tube_joining.h"

namespace tangle {

std::vector<Cylinder> BridgeGap(const Cylinder& from, const Cylinder& to,
                                const OrganizedJoiningParams& params) {
  std::vector<Cylinder> pieces;
  const Vec3 a = from.end1, b = to.end0;
  const Vec3 gap = b - a;
  const double length = gap.norm();
  if (params.bridge_max_gap_m <= 0 || length < params.bridge_min_gap_m) return pieces;
  const bool long_gap = length > params.bridge_max_gap_m;
  if (long_gap && !(length <= params.bridge_straight_max_gap_m)) return pieces;
  // Both axes must point into the gap: overlapping or back-to-back ends are no bend.
  if (!(from.axis.dot(gap) > 0) || !(to.axis.dot(gap) > 0)) return pieces;
  // A long gap only when it is straight: each end on the other piece's axis line.
  auto off_axis = [](const Vec3& p, const Cylinder& c) {
    const Vec3 d = p - c.centre;
    return (d - d.dot(c.axis) * c.axis).norm();
  };
  if (long_gap && !(off_axis(b, from) <= params.bridge_straight_offset_m &&
                    off_axis(a, to) <= params.bridge_straight_offset_m)) {
    return pieces;
  }
  // Hermite basis with tangents m0 = m1 = |gap| * axis.
  const Vec3 m0 = length * from.axis, m1 = length * to.axis;
  auto curve = [&](double t) { return HermitePoint(a, m0, b, m1, t); };
  // Arc length from a fine polyline, then the fewest pieces no longer than bridge_piece_m.
  constexpr int kSamples = 32;
  double arc = 0;
  Vec3 prev = a;
  for (int k = 1; k <= kSamples; ++k) {
    const Vec3 p = curve(static_cast<double>(k) / kSamples);
    arc += (p - prev).norm();
    prev = p;
  }
  const int n = std::max(1, static_cast<int>(std::ceil(arc / params.bridge_piece_m)));
  const double radius = 0.5 * (from.radius_m + to.radius_m);
  pieces.reserve(n);
  for (int i = 0; i < n; ++i) {
    Cylinder c;
    c.end0 = curve(static_cast<double>(i) / n);
    c.end1 = curve(static_cast<double>(i + 1) / n);
    c.length_m = (c.end1 - c.end0).norm();
    if (!(c.length_m > 0)) continue;
    c.axis = (c.end1 - c.end0) / c.length_m;
    c.centre = 0.5 * (c.end0 + c.end1);
    c.radius_m = radius;
    c.inlier_count = 0;
    pieces.push_back(c);
  }
  return pieces;
}

}  // namespace tangle
