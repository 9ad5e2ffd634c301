// Grasp candidates and ranking (grasping.h). The clearance test uses a height map: the
// measured points binned into square cells of the plane normal to `up`, each cell keeping its
// second-highest point so that one outlier (Zivid: 2e-4 of the pixels, +-5 cm) does not
// block a grasp; a cell at 0.85 m holds ~70 pixels.
#include "tangle/perception/grasping.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <stdexcept>

#include "tangle/scenes/checks.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/random.h"
#include "tangle/scenes/segment_closest.h"

namespace tangle {
namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();
/// Height maps are capped at this many cells; a larger extent gets bigger cells (a cloud with
/// far outliers, not a bin).
constexpr double kMaxCells = 16.0e6;
/// A tube point belongs to the nearest cylinder when within this of its surface [m].
constexpr double kPointToCylinder_m = 0.005;
/// Half-width of the strip over a tube's axis probed for a surface above it, as a fraction
/// of the radius (the middle of the tube's top, away from its flanks' slope).
constexpr double kCoverStripFraction = 0.5;
/// [m] a cover whose samples centre within this of the tube's centre has no side to grasp
/// away from (a tube crossing the middle): slide_out grasps such a tube at its centre.
constexpr double kCoverOffCentreMin_m = 0.02;
/// [m] measured points closer than this to the bin's inside walls (or beyond them) belong to the
/// wall, not to a tube: 10 sigma of the Zivid's depth noise at 0.85 m (0.15 mm) plus a height-map
/// cell (2.5 mm), so the wall's face and rim are left out whatever cell they fall in.
constexpr double kWallBand_m = 0.004;

class HeightMap {
 public:
  /// The cloud's points, those with keep[i] == 0 left out when `keep` is given.
  HeightMap(const Cloud& cloud, const Vec3& up, double cell,
            const std::vector<char>* keep = nullptr)
      : up_(up.normalized()) {
    e1_ = up_.unitOrthogonal();
    e2_ = up_.cross(e1_);
    auto skip = [&](std::size_t i) {
      return !cloud.points[i].allFinite() || (keep != nullptr && (*keep)[i] == 0);
    };
    double min1 = std::numeric_limits<double>::infinity(), max1 = -min1, min2 = min1, max2 = -min1;
    for (std::size_t i = 0; i < cloud.points.size(); ++i) {
      if (skip(i)) continue;
      const Vec3f& pf = cloud.points[i];
      const Vec3 p = pf.cast<double>();
      min1 = std::min(min1, e1_.dot(p));
      max1 = std::max(max1, e1_.dot(p));
      min2 = std::min(min2, e2_.dot(p));
      max2 = std::max(max2, e2_.dot(p));
    }
    if (!(max1 >= min1)) {
      min1 = max1 = min2 = max2 = 0.0;
    }
    cell_ = cell;
    const double area = (max1 - min1 + cell) * (max2 - min2 + cell);
    if (area / (cell_ * cell_) > kMaxCells) cell_ = std::sqrt(area / kMaxCells);
    o1_ = min1;
    o2_ = min2;
    n1_ = static_cast<int>((max1 - min1) / cell_) + 1;
    n2_ = static_cast<int>((max2 - min2) / cell_) + 1;
    top1_.assign(static_cast<std::size_t>(n1_) * n2_, kNegInf);
    top2_.assign(top1_.size(), kNegInf);
    for (std::size_t i = 0; i < cloud.points.size(); ++i) {
      if (skip(i)) continue;
      const Vec3 p = cloud.points[i].cast<double>();
      const std::size_t k = Index(p);
      const double h = up_.dot(p);
      if (h > top1_[k]) {
        top2_[k] = top1_[k];
        top1_[k] = h;
      } else if (h > top2_[k]) {
        top2_[k] = h;
      }
    }
  }

  const Vec3& up() const { return up_; }

  /// Highest robust surface over the rectangle centred at c with unit directions u, v (both
  /// normal to up, or projected onto the plane) and half-sizes hu, hv [m]. -inf if empty.
  double MaxOverRect(const Vec3& c, const Vec3& u, const Vec3& v, double hu, double hv) const {
    const Eigen::Vector2d c2(e1_.dot(c), e2_.dot(c));
    Eigen::Vector2d u2(e1_.dot(u), e2_.dot(u)), v2(e1_.dot(v), e2_.dot(v));
    const double lu = u2.norm(), lv = v2.norm();
    if (lu < 1e-9 || lv < 1e-9) return kNegInf;
    hu *= lu;
    hv *= lv;
    u2 /= lu;
    v2 /= lv;
    const double r = std::abs(hu * u2.x()) + std::abs(hv * v2.x());
    const double s = std::abs(hu * u2.y()) + std::abs(hv * v2.y());
    double best = kNegInf;
    ForCells(c2, r, s, [&](const Eigen::Vector2d& q, std::size_t k) {
      const Eigen::Vector2d d = q - c2;
      if (std::abs(d.dot(u2)) <= hu && std::abs(d.dot(v2)) <= hv) best = std::max(best, top2_[k]);
    });
    return best;
  }

  /// Highest robust surface over the disc of radius rho around c. -inf if empty.
  double MaxOverDisc(const Vec3& c, double rho) const {
    const Eigen::Vector2d c2(e1_.dot(c), e2_.dot(c));
    double best = kNegInf;
    ForCells(c2, rho, rho, [&](const Eigen::Vector2d& q, std::size_t k) {
      if ((q - c2).squaredNorm() <= rho * rho) best = std::max(best, top2_[k]);
    });
    return best;
  }

 private:
  std::size_t Index(const Vec3& p) const {
    const int i = std::clamp(static_cast<int>((e1_.dot(p) - o1_) / cell_), 0, n1_ - 1);
    const int j = std::clamp(static_cast<int>((e2_.dot(p) - o2_) / cell_), 0, n2_ - 1);
    return static_cast<std::size_t>(j) * n1_ + i;
  }

  /// Calls f(cell centre, index) for every cell whose centre lies in the box c +- (r, s);
  /// a footprint smaller than a cell gets the cell it lies in.
  template <class F>
  void ForCells(const Eigen::Vector2d& c, double r, double s, F f) const {
    const int i0 = std::max(0, static_cast<int>(std::floor((c.x() - r - o1_) / cell_ - 0.5)));
    const int i1 = std::min(n1_ - 1, static_cast<int>(std::ceil((c.x() + r - o1_) / cell_ - 0.5)));
    const int j0 = std::max(0, static_cast<int>(std::floor((c.y() - s - o2_) / cell_ - 0.5)));
    const int j1 = std::min(n2_ - 1, static_cast<int>(std::ceil((c.y() + s - o2_) / cell_ - 0.5)));
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const Eigen::Vector2d q(o1_ + (i + 0.5) * cell_, o2_ + (j + 0.5) * cell_);
        f(q, static_cast<std::size_t>(j) * n1_ + i);
      }
    }
  }

  Vec3 up_, e1_, e2_;
  double cell_ = 0.0, o1_ = 0.0, o2_ = 0.0;
  int n1_ = 1, n2_ = 1;
  std::vector<double> top1_, top2_;
};

/// Unit direction normal to `axis`, as close to `up` as possible; zero for a vertical axis.
Vec3 TopNormal(const Vec3& axis, const Vec3& up) {
  const Vec3 n = up - up.dot(axis) * axis;
  return n.norm() < 1e-9 ? Vec3::Zero() : Vec3(n.normalized());
}

/// Per cloud point: 1 when it lies inside the bin's walls by more than kWallBand_m.
std::vector<char> InsideWalls(const Cloud& cloud, const BinModel& bin) {
  const Eigen::Isometry3d T_bin_camera = Eigen::Isometry3d(bin.T_camera_bin).inverse();
  const double hx = 0.5 * bin.length_m - kWallBand_m, hy = 0.5 * bin.width_m - kWallBand_m;
  std::vector<char> keep(cloud.points.size(), 0);
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    const Vec3 p = T_bin_camera * cloud.points[i].cast<double>();
    keep[i] = std::abs(p.x()) < hx && std::abs(p.y()) < hy;
  }
  return keep;
}

/// True when something measured lies above the tube's top over a strip of `half_length` [m]
/// along the axis at axis point q.
bool Covered(const HeightMap& map, const Vec3& q, const Vec3& axis, double radius,
             double half_length, double tolerance) {
  const Vec3 n = TopNormal(axis, map.up());
  if (n.isZero()) return false;
  const Vec3 s = axis.cross(n);
  const double top = map.up().dot(q) + radius * n.dot(map.up());
  return map.MaxOverRect(q + radius * n, s, axis, kCoverStripFraction * radius, half_length) >
         top + tolerance;
}

/// How much of a tube's chain has a surface above it, and where.
struct Occlusion {
  double fraction = 0.0;       ///< covered samples / all samples
  Vec3 centre = Vec3::Zero();  ///< [m] mean of the covered samples (zero when none)
};

/// The samples along the tube's chain: its cylinders, the gaps between them, and end_probe_m
/// beyond each end, every bin_length_m.
Occlusion TubeOcclusion(const HeightMap& map, const PerceivedTube& tube, const GraspParams& p) {
  int covered = 0, total = 0;
  Vec3 sum = Vec3::Zero();
  auto walk = [&](const Vec3& a, const Vec3& b, double radius) {
    const double len = (b - a).norm();
    if (len < 1e-9) return;
    const Vec3 axis = (b - a) / len;
    const int steps = std::max(1, static_cast<int>(std::ceil(len / p.bin_length_m)));
    for (int k = 0; k < steps; ++k) {
      const Vec3 q = a + axis * (len * (k + 0.5) / steps);
      if (Covered(map, q, axis, radius, 0.5 * len / steps, p.clearance_tolerance_m)) {
        ++covered;
        sum += q;
      }
      ++total;
    }
  };
  const auto& cyl = tube.cylinders;
  for (std::size_t k = 0; k < cyl.size(); ++k) {
    walk(cyl[k].end0, cyl[k].end1, cyl[k].radius_m);
    if (k + 1 < cyl.size()) walk(cyl[k].end1, cyl[k + 1].end0, cyl[k].radius_m);
  }
  if (!cyl.empty()) {
    walk(cyl.front().end0 - cyl.front().axis * p.end_probe_m, cyl.front().end0,
         cyl.front().radius_m);
    walk(cyl.back().end1, cyl.back().end1 + cyl.back().axis * p.end_probe_m, cyl.back().radius_m);
  }
  Occlusion o;
  if (total > 0) o.fraction = static_cast<double>(covered) / total;
  if (covered > 0) o.centre = sum / covered;
  return o;
}

/// Per perceived tube: the length-weighted mean of its cylinder centres.
std::vector<Vec3> TubeCentres(const PerceptionResult& perceived) {
  std::vector<Vec3> centres;
  for (const PerceivedTube& tube : perceived.tubes) {
    Vec3 sum = Vec3::Zero();
    double length = 0.0;
    for (const Cylinder& c : tube.cylinders) {
      sum += c.length_m * c.centre;
      length += c.length_m;
    }
    if (length > 0.0) {
      centres.push_back(sum / length);
    } else {
      centres.push_back(tube.cylinders.empty() ? Vec3::Zero() : tube.cylinders.front().centre);
    }
  }
  return centres;
}

/// Whether cylinder `a` lies over cylinder `b` (TubesOver): seen along unit `up` their axes
/// pass within the sum of the radii, and there a's axis is higher by more than b's radius.
bool CrossesOver(const Cylinder& a, const Cylinder& b, const Vec3& up) {
  auto flat = [&](const Vec3& p) { return Vec3(p - up.dot(p) * up); };
  double s = 0.0, t = 0.0;
  SegmentClosestParams(flat(a.end0), flat(a.end1), flat(b.end0), flat(b.end1), &s, &t);
  const Vec3 pa = a.end0 + s * (a.end1 - a.end0), pb = b.end0 + t * (b.end1 - b.end0);
  return (flat(pa) - flat(pb)).norm() < a.radius_m + b.radius_m && up.dot(pa - pb) > b.radius_m;
}

void CheckCandidateTubes(const std::vector<GraspCandidate>& candidates, std::size_t tubes,
                         const char* where) {
  for (const GraspCandidate& g : candidates) {
    if (g.tube < 0 || static_cast<std::size_t>(g.tube) >= tubes) {
      throw std::invalid_argument(std::string(where) + ": candidate of tube " +
                                  std::to_string(g.tube) + " not in the perceived tubes");
    }
  }
}

}  // namespace

void GraspParams::Validate(const std::string& where) const {
  const detail::Checks check(where + ": ");
  const detail::Checks g = check.Child("gripper");
  g.Positive("opening_m", gripper.opening_m);
  g.Positive("finger_thickness_m", gripper.finger_thickness_m);
  g.Positive("finger_width_m", gripper.finger_width_m);
  g.Positive("suction_diameter_m", gripper.suction_diameter_m);
  check.Positive("sample_step_m", sample_step_m);
  check.Positive("height_cell_m", height_cell_m);
  check.Positive("bin_length_m", bin_length_m);
  g.Finite("finger_below_axis_m", gripper.finger_below_axis_m);
  g.In("approach_cone_rad", gripper.approach_cone_rad, 0.0, 1.5707963267948966, "[0, pi/2]");
  check.NonNegative("clearance_tolerance_m", clearance_tolerance_m);
  check.NonNegative("end_probe_m", end_probe_m);
  check.NonNegative("slide_out_shift_m", slide_out_shift_m);
  check.NonNegative("min_points_per_bin", min_points_per_bin);
}

namespace {

// Per cylinder of the tube, its points counted into axial bins of bin_length_m (each point to
// its nearest cylinder, if within kPointToCylinder_m of its surface).
std::vector<std::vector<int>> AxialBins(const Cloud& cloud, const PerceivedTube& tube,
                                        const GraspParams& p) {
  const auto& cyl = tube.cylinders;
  std::vector<std::vector<int>> bins(cyl.size());
  for (std::size_t k = 0; k < cyl.size(); ++k) {
    bins[k].assign(static_cast<std::size_t>(std::ceil(cyl[k].length_m / p.bin_length_m)) + 1, 0);
  }
  for (int idx : tube.point_indices) {
    if (idx < 0 || static_cast<std::size_t>(idx) >= cloud.points.size()) continue;
    const Vec3f& pf = cloud.points[static_cast<std::size_t>(idx)];
    if (!pf.allFinite()) continue;
    const Vec3 q = pf.cast<double>();
    int best = -1;
    double best_d = std::numeric_limits<double>::infinity(), best_t = 0.0;
    for (std::size_t k = 0; k < cyl.size(); ++k) {
      const double t = std::clamp((q - cyl[k].end0).dot(cyl[k].axis), 0.0, cyl[k].length_m);
      const double d = (q - (cyl[k].end0 + t * cyl[k].axis)).norm() - cyl[k].radius_m;
      if (d < best_d) {
        best_d = d;
        best = static_cast<int>(k);
        best_t = t;
      }
    }
    if (best < 0 || std::abs(best_d) > kPointToCylinder_m) continue;
    auto& b = bins[static_cast<std::size_t>(best)];
    ++b[std::min(b.size() - 1, static_cast<std::size_t>(best_t / p.bin_length_m))];
  }
  return bins;
}

// Whether the gripper closes at axis point `a` (top point `top`, approach -n) without
// touching a measured point; counts the reason in `sum` when not.
bool GripperFits(const HeightMap& map, const Cylinder& c, const Vec3& a, const Vec3& top,
                 const Vec3& axis, const Vec3& n, const Vec3& up, const GraspParams& p,
                 GraspSummary* sum) {
  const GripperParams& g = p.gripper;
  if (g.kind == GraspKind::kSuction) {
    if (g.suction_diameter_m > 2.0 * c.radius_m) {
      ++sum->too_narrow;
      return false;
    }
    if (map.MaxOverDisc(top, 0.5 * g.suction_diameter_m) > up.dot(top) + p.clearance_tolerance_m) {
      ++sum->collision;
      return false;
    }
    return true;
  }
  if (g.opening_m < 2.0 * c.radius_m + 2.0 * p.height_cell_m) {
    ++sum->too_narrow;
    return false;
  }
  const Vec3 side = axis.cross(n);
  const double offset = 0.5 * (g.opening_m + g.finger_thickness_m);
  const double tip = up.dot(a) - g.finger_below_axis_m + p.clearance_tolerance_m;
  bool hit = false;
  for (double sign : {-1.0, 1.0}) {
    hit = hit || map.MaxOverRect(a + sign * offset * side, side, axis, 0.5 * g.finger_thickness_m,
                                 0.5 * g.finger_width_m) > tip;
  }
  if (hit) {
    ++sum->collision;
    return false;
  }
  return true;
}

// The candidates along cylinder k of tube ti, sampled every sample_step_m; `bins` are the
// cylinder's axial point counts.
void CylinderCandidates(const HeightMap& map, const HeightMap& cover, const Cylinder& c, int ti,
                        int k, const std::vector<int>& bins, const Occlusion& occlusion,
                        const Vec3& up, const GraspParams& p, GraspSummary* sum,
                        std::vector<GraspCandidate>* out) {
  const GripperParams& g = p.gripper;
  const bool suction = g.kind == GraspKind::kSuction;
  const double half_span = suction ? 0.5 * g.suction_diameter_m : 0.5 * g.finger_width_m;
  const double cos_cone = std::cos(g.approach_cone_rad);
  const Vec3 axis = c.axis.normalized();
  const Vec3 n = TopNormal(axis, up);
  // Free bins: visible and nothing measured above the tube's top.
  const int nb = static_cast<int>(bins.size());
  std::vector<char> free(static_cast<std::size_t>(nb), 0);
  for (int b = 0; b < nb; ++b) {
    const double t = std::min(c.length_m, (b + 0.5) * p.bin_length_m);
    free[b] =
        bins[b] >= p.min_points_per_bin && !Covered(cover, c.end0 + t * axis, axis, c.radius_m,
                                                    0.5 * p.bin_length_m, p.clearance_tolerance_m);
  }
  if (c.length_m < 2.0 * half_span) return;
  const int samples =
      static_cast<int>(std::floor((c.length_m - 2.0 * half_span) / p.sample_step_m)) + 1;
  const double start = 0.5 * (c.length_m - (samples - 1) * p.sample_step_m);
  for (int s = 0; s < samples; ++s) {
    ++sum->samples;
    const double t = start + s * p.sample_step_m;
    if (n.isZero() || n.dot(up) < cos_cone) {
      ++sum->outside_cone;
      continue;
    }
    const int b0 = std::max(0, static_cast<int>((t - half_span) / p.bin_length_m));
    const int b1 = std::min(nb - 1, static_cast<int>((t + half_span) / p.bin_length_m));
    bool visible = true;
    for (int b = b0; b <= b1 && visible; ++b) visible = bins[b] >= p.min_points_per_bin;
    if (!visible) {
      ++sum->not_visible;
      continue;
    }
    const Vec3 a = c.end0 + t * axis;
    const Vec3 top = a + c.radius_m * n;
    if (!GripperFits(map, c, a, top, axis, n, up, p, sum)) continue;
    GraspCandidate cand;
    cand.tube = ti;
    cand.cylinder = k;
    cand.point = top;
    cand.approach = -n;
    cand.axis = axis;
    cand.height_m = up.dot(top);
    cand.tube_occlusion = occlusion.fraction;
    cand.cover_centre = occlusion.centre;
    const int bc = std::min(nb - 1, static_cast<int>(t / p.bin_length_m));
    if (free[bc]) {
      int lo = bc, hi = bc;
      while (lo > 0 && free[lo - 1]) --lo;
      while (hi + 1 < nb && free[hi + 1]) ++hi;
      cand.free_stretch_m = std::min(c.length_m, (hi - lo + 1) * p.bin_length_m);
    }
    out->push_back(cand);
  }
}

}  // namespace

std::vector<GraspCandidate> GraspCandidates(const Cloud& cloud, const PerceptionResult& perceived,
                                            const Vec3& up_in, const GraspParams& p,
                                            GraspSummary* summary, const BinModel* bin) {
  p.Validate();
  if (!up_in.allFinite() || up_in.norm() < 1e-9) {
    throw InputError("GraspCandidates: the up direction must be finite and non-zero");
  }
  const Vec3 up = up_in.normalized();
  GraspSummary sum;
  std::vector<GraspCandidate> out;
  const HeightMap map(cloud, up, p.height_cell_m);
  // What can cover a tube: the cloud without the bin's walls when the bin is known, else all of
  // it (the clearance map).
  std::optional<HeightMap> walls_out;
  if (bin != nullptr) {
    bin->Validate("GraspCandidates: bin");
    const std::vector<char> inside = InsideWalls(cloud, *bin);
    walls_out.emplace(cloud, up, p.height_cell_m, &inside);
  }
  const HeightMap& cover = walls_out ? *walls_out : map;
  const std::vector<int> tubes_over = TubesOver(perceived, up);
  for (std::size_t ti = 0; ti < perceived.tubes.size(); ++ti) {
    const PerceivedTube& tube = perceived.tubes[ti];
    if (tube.cylinders.empty()) continue;
    const std::vector<std::vector<int>> bins = AxialBins(cloud, tube, p);
    const Occlusion occlusion = TubeOcclusion(cover, tube, p);
    for (std::size_t k = 0; k < tube.cylinders.size(); ++k) {
      CylinderCandidates(map, cover, tube.cylinders[k], static_cast<int>(ti), static_cast<int>(k),
                         bins[k], occlusion, up, p, &sum, &out);
    }
  }
  for (GraspCandidate& g : out) g.tubes_over = tubes_over[static_cast<std::size_t>(g.tube)];
  if (summary) *summary = sum;
  return out;
}

GraspPolicy ParseGraspPolicy(const std::string& name, const std::string& where) {
  if (name == "highest") return GraspPolicy::kHighest;
  if (name == "least_occluded") return GraspPolicy::kLeastOccluded;
  if (name == "longest_free_stretch") return GraspPolicy::kLongestFreeStretch;
  if (name == "random") return GraspPolicy::kRandom;
  if (name == "oracle") return GraspPolicy::kOracle;
  if (name == "centred") return GraspPolicy::kCentred;
  if (name == "slide_out") return GraspPolicy::kSlideOut;
  std::string known;
  for (const auto& n : GraspPolicyNames()) known += (known.empty() ? "" : ", ") + n;
  throw InputError(where + ": unknown policy \"" + name + "\" (known: " + known + ")");
}

const char* GraspPolicyName(GraspPolicy policy) {
  switch (policy) {
    case GraspPolicy::kHighest:
      return "highest";
    case GraspPolicy::kLeastOccluded:
      return "least_occluded";
    case GraspPolicy::kLongestFreeStretch:
      return "longest_free_stretch";
    case GraspPolicy::kRandom:
      return "random";
    case GraspPolicy::kOracle:
      return "oracle";
    case GraspPolicy::kCentred:
      return "centred";
    case GraspPolicy::kSlideOut:
      return "slide_out";
  }
  return "highest";
}

std::vector<std::string> GraspPolicyNames() {
  return {"highest", "least_occluded", "longest_free_stretch", "random", "oracle",
          "centred", "slide_out"};
}

std::vector<std::vector<char>> TubesLyingOver(const PerceptionResult& perceived,
                                              const Vec3& up_in) {
  if (!up_in.allFinite() || up_in.norm() < 1e-9) {
    throw InputError("TubesOver: the up direction must be finite and non-zero");
  }
  const Vec3 up = up_in.normalized();
  const std::size_t n = perceived.tubes.size();
  std::vector<std::vector<char>> over(n, std::vector<char>(n, 0));
  for (std::size_t a = 0; a < n; ++a) {
    for (std::size_t b = 0; b < n; ++b) {
      if (a == b) continue;
      for (const Cylinder& ca : perceived.tubes[a].cylinders) {
        for (const Cylinder& cb : perceived.tubes[b].cylinders) {
          if (!over[a][b] && CrossesOver(ca, cb, up)) over[a][b] = 1;
        }
      }
    }
  }
  return over;
}

std::vector<int> TubesOver(const PerceptionResult& perceived, const Vec3& up) {
  const std::vector<std::vector<char>> over = TubesLyingOver(perceived, up);
  const std::size_t n = over.size();
  std::vector<int> count(n, 0);
  for (std::size_t a = 0; a < n; ++a) {
    for (std::size_t b = 0; b < n; ++b) count[b] += over[a][b];
  }
  return count;
}

std::vector<double> GraspCentreOffsets(const PerceptionResult& perceived,
                                       const std::vector<GraspCandidate>& candidates) {
  CheckCandidateTubes(candidates, perceived.tubes.size(), "GraspCentreOffsets");
  const std::vector<Vec3> centres = TubeCentres(perceived);
  std::vector<double> offsets;
  offsets.reserve(candidates.size());
  for (const GraspCandidate& g : candidates) {
    offsets.push_back((g.point - centres[static_cast<std::size_t>(g.tube)]).norm());
  }
  return offsets;
}

std::vector<double> GraspSlideOutOffsets(const PerceptionResult& perceived,
                                         const std::vector<GraspCandidate>& candidates,
                                         double shift_m) {
  if (!std::isfinite(shift_m) || shift_m < 0.0) {
    throw std::invalid_argument("GraspSlideOutOffsets: shift_m must be finite and >= 0");
  }
  CheckCandidateTubes(candidates, perceived.tubes.size(), "GraspSlideOutOffsets");
  const std::vector<Vec3> centres = TubeCentres(perceived);
  std::vector<double> offsets;
  offsets.reserve(candidates.size());
  for (const GraspCandidate& g : candidates) {
    const Vec3& centre = centres[static_cast<std::size_t>(g.tube)];
    Vec3 aim = centre;
    const Vec3 away = centre - g.cover_centre;
    if (g.tube_occlusion > 0.0 && away.norm() > kCoverOffCentreMin_m) {
      aim += shift_m * away.normalized();
    }
    offsets.push_back((g.point - aim).norm());
  }
  return offsets;
}

std::vector<int> RankGrasps(const std::vector<GraspCandidate>& c, GraspPolicy policy,
                            std::uint64_t seed, const std::vector<bool>* oracle_free,
                            const std::vector<double>* centre_offsets) {
  std::vector<int> order(c.size());
  std::iota(order.begin(), order.end(), 0);
  auto by_height = [&c](int a, int b) { return c[a].height_m > c[b].height_m; };
  // Fewer tubes lying over it, then less of it covered.
  auto less_occluded = [&c](int a, int b) {
    if (c[a].tubes_over != c[b].tubes_over) return c[a].tubes_over < c[b].tubes_over;
    return c[a].tube_occlusion < c[b].tube_occlusion;
  };
  switch (policy) {
    case GraspPolicy::kHighest:
      std::stable_sort(order.begin(), order.end(), by_height);
      break;
    case GraspPolicy::kLeastOccluded:
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
        if (less_occluded(a, b) != less_occluded(b, a)) return less_occluded(a, b);
        return by_height(a, b);
      });
      break;
    case GraspPolicy::kLongestFreeStretch:
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
        if (c[a].free_stretch_m != c[b].free_stretch_m)
          return c[a].free_stretch_m > c[b].free_stretch_m;
        return by_height(a, b);
      });
      break;
    case GraspPolicy::kRandom: {
      Rng rng(seed);
      for (int i = static_cast<int>(order.size()) - 1; i > 0; --i) {
        std::swap(order[i], order[rng.UniformInt(0, i)]);
      }
      break;
    }
    case GraspPolicy::kOracle: {
      if (oracle_free == nullptr) throw std::invalid_argument("RankGrasps: oracle needs the truth");
      for (const auto& g : c) {
        if (g.tube < 0 || static_cast<std::size_t>(g.tube) >= oracle_free->size()) {
          throw std::invalid_argument("RankGrasps: oracle truth has no entry for tube " +
                                      std::to_string(g.tube));
        }
      }
      if (centre_offsets != nullptr && centre_offsets->size() != c.size()) {
        throw std::invalid_argument("RankGrasps: oracle needs one offset per candidate or none");
      }
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
        const bool fa = (*oracle_free)[c[a].tube], fb = (*oracle_free)[c[b].tube];
        if (fa != fb) return fa;
        if (centre_offsets != nullptr && less_occluded(a, b) != less_occluded(b, a)) {
          return less_occluded(a, b);
        }
        if (centre_offsets != nullptr && (*centre_offsets)[a] != (*centre_offsets)[b]) {
          return (*centre_offsets)[a] < (*centre_offsets)[b];
        }
        return by_height(a, b);
      });
      break;
    }
    case GraspPolicy::kCentred:
    case GraspPolicy::kSlideOut: {
      if (centre_offsets == nullptr || centre_offsets->size() != c.size()) {
        throw std::invalid_argument(std::string("RankGrasps: ") + GraspPolicyName(policy) +
                                    " needs one offset per candidate");
      }
      const std::vector<double>& off = *centre_offsets;
      std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
        if (less_occluded(a, b) != less_occluded(b, a)) return less_occluded(a, b);
        if (off[a] != off[b]) return off[a] < off[b];
        return by_height(a, b);
      });
      break;
    }
  }
  return order;
}

}  // namespace tangle
