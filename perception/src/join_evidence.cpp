#include "tangle/perception/join_evidence.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "tangle/scenes/checks.h"

namespace tangle {

double AxisSkew(const Vec3& a, const Vec3& a_out, const Vec3& b, const Vec3& b_out) {
  const Vec3 ab = b - a;
  const Vec3 n = a_out.cross(b_out);
  const double sine = n.norm();
  // Below about 0.5° the common perpendicular is ill-defined; the lines are parallel and
  // their distance is b's from a's line.
  constexpr double kParallelSine = 0.01;
  if (sine > kParallelSine) return std::abs(ab.dot(n)) / sine;
  const Vec3 u = a_out.normalized();
  return (ab - ab.dot(u) * u).norm();
}

void JoinEvidenceParams::Validate() const {
  const detail::Checks c("/joining");
  c.NonNegative("max_skew_m", max_skew_m);
  c.NonNegative("max_skew_per_gap", max_skew_per_gap);
  c.NonNegative("skew_min_gap_m", min_gap_m);
  c.NonNegative("max_skew_cap_m", max_skew_cap_m);
}

JoinTest MakeJoinTest(const JoinEvidenceParams& params) {
  params.Validate();
  if (params.max_skew_m <= 0) return {};
  return [params](const Vec3& a, const Vec3& a_out, const Vec3& b, const Vec3& b_out,
                  double /*radius_m*/) {
    const double gap = (b - a).norm();
    if (gap < params.min_gap_m) return 0.0;
    const double grown = params.max_skew_cap_m > 0
                             ? std::min(params.max_skew_cap_m, params.max_skew_per_gap * gap)
                             : params.max_skew_per_gap * gap;
    const double limit = std::max(params.max_skew_m, grown);
    return AxisSkew(a, a_out, b, b_out) > limit ? std::numeric_limits<double>::infinity() : 0.0;
  };
}

}  // namespace tangle
