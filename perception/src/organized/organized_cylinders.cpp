// Stage 4 of the `organized` pipeline: cylinders of known radius. Two cells with normals fix
// the axis line (4 unknowns) instead of PCL's 7-parameter model, so a hypothesis is cheap and
// good hypotheses are frequent; a Gauss-Newton least-squares step then refines it on all its
// inliers.
#include <algorithm>
#include <cmath>
#include <limits>

#include <tbb/parallel_for.h>
#include <Eigen/Dense>

#include "tangle/perception/organized_stages.h"
#include "tangle/scenes/random.h"

namespace tangle {

namespace {

// Normals closer than this are too parallel to give the axis by their cross product; the
// axis is then the line through the two axis points (which must be far enough apart).
constexpr double kMinCrossSine = 0.17;  // 10°
// Two samples closer than this fraction of the radius carry almost no axis information.
constexpr double kMinPairRadii = 0.3;

// Unit vectors u, v completing the unit `d` to an orthonormal basis.
void Basis(const Vec3& d, Vec3* u, Vec3* v) {
  const Vec3 a = std::abs(d.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
  *u = d.cross(a).normalized();
  *v = d.cross(*u);
}

struct Line {
  Vec3 c;  // a point on the axis
  Vec3 d;  // unit direction
};

}  // namespace

bool RefineCylinder(const std::vector<Vec3f>& points, int iterations, bool refine_radius,
                    double radius_min_m, double radius_max_m, Vec3* centre, Vec3* axis,
                    double* radius_m) {
  const int n = static_cast<int>(points.size());
  if (n < 5) return false;
  Vec3 c = *centre, d = axis->normalized();
  double r = *radius_m;
  // Rotations of the axis are taken about the points' centroid (projected on the axis), which
  // decouples them from its translations.
  Vec3 mean = Vec3::Zero();
  for (const Vec3f& p : points) mean += p.cast<double>();
  mean /= n;
  c += (mean - c).dot(d) * d;
  const int dof = refine_radius ? 5 : 4;
  for (int it = 0; it < iterations; ++it) {
    Vec3 u, v;
    Basis(d, &u, &v);
    Eigen::Matrix<double, 5, 5> jtj = Eigen::Matrix<double, 5, 5>::Zero();
    Eigen::Matrix<double, 5, 1> jtf = Eigen::Matrix<double, 5, 1>::Zero();
    for (const Vec3f& pf : points) {
      const Vec3 w = pf.cast<double>() - c;
      const double t = w.dot(d);
      const Vec3 q = w - t * d;
      const double rho = q.norm();
      if (!(rho > 1e-9)) continue;
      const Vec3 e = q / rho;
      const double eu = e.dot(u), ev = e.dot(v);
      Eigen::Matrix<double, 5, 1> j;
      j << -eu, -ev, -t * eu, -t * ev, -1.0;
      const double f = rho - r;
      jtj += j * j.transpose();
      jtf += j * f;
    }
    const Eigen::MatrixXd a = jtj.topLeftCorner(dof, dof);
    const Eigen::VectorXd b = -jtf.head(dof);
    Eigen::LDLT<Eigen::MatrixXd> ldlt(a + 1e-12 * a.trace() * Eigen::MatrixXd::Identity(dof, dof));
    if (ldlt.info() != Eigen::Success) return false;
    const Eigen::VectorXd step = ldlt.solve(b);
    if (!step.allFinite()) return false;
    c += step(0) * u + step(1) * v;
    d = (d + step(2) * u + step(3) * v).normalized();
    if (refine_radius) r = std::clamp(r + step(4), radius_min_m, radius_max_m);
    if (step.head(2).norm() < 1e-7 && step.segment(2, 2).norm() < 1e-7) break;
  }
  if (!c.allFinite() || !d.allFinite()) return false;
  *centre = c;
  *axis = d;
  *radius_m = r;
  return true;
}

namespace {

// One region's cells and the inlier test of the fits in it.
struct RegionCells {
  std::vector<Vec3f> pts, nrm;
  const OrganizedFitParams& params;
  float cos_normal;

  RegionCells(const OrganizedGrid& grid, const std::vector<int>& region,
              const OrganizedFitParams& p)
      : pts(region.size()),
        nrm(region.size()),
        params(p),
        cos_normal(static_cast<float>(std::cos(p.normal_angle_rad))) {
    for (std::size_t i = 0; i < region.size(); ++i) {
      pts[i] = grid.points[region[i]];
      nrm[i] = grid.normals[region[i]];
    }
  }
  // Inlier test of cell k against an axis line and radius.
  bool Test(int k, const Eigen::Vector3f& c, const Eigen::Vector3f& d, float r) const {
    const Eigen::Vector3f w = pts[k] - c;
    const Eigen::Vector3f q = w - w.dot(d) * d;
    const float rho = q.norm();
    return std::abs(rho - r) < static_cast<float>(params.distance_m) &&
           nrm[k].dot(q) >= cos_normal * rho;
  }
  std::vector<int> Select(const std::vector<int>& from, const Line& line, double r) const {
    const Eigen::Vector3f c = line.c.cast<float>(), d = line.d.cast<float>();
    std::vector<int> in;
    for (const int k : from) {
      if (Test(k, c, d, static_cast<float>(r))) in.push_back(k);
    }
    return in;
  }
};

// RANSAC over pairs of cells of `remaining`: each pair's normals fix an axis of radius
// radius_m. Returns the inlier count of the best axis (written to *best).
int BestAxis(const RegionCells& cells, const std::vector<int>& remaining, Rng& rng, Line* best) {
  const OrganizedFitParams& params = cells.params;
  const double sin_normal = std::sin(params.normal_angle_rad);
  const double r0 = params.radius_m;
  const int m = static_cast<int>(remaining.size());
  int best_count = 0;
  double needed = params.max_iterations;
  for (int it = 0; it < params.max_iterations && it < needed; ++it) {
    const int i = remaining[rng.UniformInt(0, m - 1)];
    const int j = remaining[rng.UniformInt(0, m - 1)];
    if (i == j) continue;
    const Vec3 pi = cells.pts[i].cast<double>(), pj = cells.pts[j].cast<double>();
    const Vec3 ni = cells.nrm[i].cast<double>(), nj = cells.nrm[j].cast<double>();
    if ((pj - pi).norm() < kMinPairRadii * r0) continue;
    const Vec3 ci = pi - r0 * ni, cj = pj - r0 * nj;
    const Vec3 dc = cj - ci;
    const Vec3 cross = ni.cross(nj);
    Vec3 d;
    if (cross.norm() > kMinCrossSine) {
      d = cross.normalized();
    } else if (dc.norm() > r0) {
      d = dc.normalized();
    } else {
      continue;
    }
    // Both axis points on one line, and both normals perpendicular to it.
    if ((dc - dc.dot(d) * d).norm() > 2 * params.distance_m) continue;
    if (std::abs(ni.dot(d)) > sin_normal || std::abs(nj.dot(d)) > sin_normal) continue;
    const Eigen::Vector3f c = (0.5 * (ci + cj)).cast<float>(), df = d.cast<float>();
    int count = 0;
    for (const int k : remaining) count += cells.Test(k, c, df, static_cast<float>(r0));
    if (count > best_count) {
      best_count = count;
      *best = {0.5 * (ci + cj), d};
      const double w = static_cast<double>(count) / m;
      const double miss = 1.0 - w * w;
      needed = miss <= 0 ? 0 : std::log(1 - params.probability) / std::log(miss);
    }
  }
  return best_count;
}

// Up to two least-squares refinements of the axis (and radius) on its inliers, each kept only
// while it keeps at least 90 % of them.
void RefineAxis(const RegionCells& cells, const std::vector<int>& remaining, Line* best, double* r,
                std::vector<int>* inliers) {
  const OrganizedFitParams& params = cells.params;
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<Vec3f> in_pts;
    in_pts.reserve(inliers->size());
    for (const int k : *inliers) in_pts.push_back(cells.pts[k]);
    Line refined = *best;
    double rr = *r;
    if (!RefineCylinder(in_pts, params.refine_iterations, params.refine_radius, params.radius_min_m,
                        params.radius_max_m, &refined.c, &refined.d, &rr)) {
      break;
    }
    std::vector<int> again = cells.Select(remaining, refined, rr);
    if (again.size() < inliers->size() * 0.9) break;  // refinement made it worse: keep
    *best = refined;
    *r = rr;
    *inliers = std::move(again);
  }
}

// The inliers sorted by their position along the axis, and the range [begin, end) of them
// that forms the fitted piece.
struct Piece {
  std::vector<std::pair<double, int>> along;
  std::size_t begin = 0, end = 0;
};

// The largest contiguous piece along the axis: a hypothesis can collect collinear cells of
// another part of the region (the far arm of a U, a tube seen on both sides of a gap).
Piece LargestPiece(const RegionCells& cells, const std::vector<int>& inliers, const Line& best) {
  Piece piece;
  std::vector<std::pair<double, int>>& along = piece.along;
  along.reserve(inliers.size());
  for (const int k : inliers) {
    along.emplace_back((cells.pts[k].cast<double>() - best.c).dot(best.d), k);
  }
  std::sort(along.begin(), along.end());
  std::size_t piece_begin = 0;
  for (std::size_t k = 1; k <= along.size(); ++k) {
    if (k == along.size() || along[k].first - along[k - 1].first > cells.params.max_gap_m) {
      if (k - piece_begin > piece.end - piece.begin) {
        piece.begin = piece_begin;
        piece.end = k;
      }
      piece_begin = k;
    }
  }
  return piece;
}

// Ends that run off the tube into a bend: seen from the sensor, the top of a bent tube
// stays within distance_m of a straight cylinder for ~7 mm of sideways drift, so the
// inliers reach further than the axis is right. Each cell's own axis point p - r n lies on
// the true centreline; bins of end_bin_m at either end whose median axis point is off the
// fitted axis by more than end_offset_m are trimmed (their cells stay for later fits).
void TrimBentEnds(const RegionCells& cells, const Line& best, double r, Piece* piece) {
  const OrganizedFitParams& params = cells.params;
  const auto& along = piece->along;
  std::size_t& best_begin = piece->begin;
  std::size_t& best_end = piece->end;
  auto offset = [&](std::size_t idx) {
    const int k = along[idx].second;
    const Vec3 w = cells.pts[k].cast<double>() - r * cells.nrm[k].cast<double>() - best.c;
    return (w - w.dot(best.d) * best.d).norm();
  };
  auto bin_median = [&](std::size_t from, std::size_t to) {
    std::vector<double> o;
    o.reserve(to - from);
    for (std::size_t idx = from; idx < to; ++idx) o.push_back(offset(idx));
    std::nth_element(o.begin(), o.begin() + o.size() / 2, o.end());
    return o[o.size() / 2];
  };
  while (best_end > best_begin) {  // from the start
    std::size_t to = best_begin;
    while (to < best_end && along[to].first < along[best_begin].first + params.end_bin_m) ++to;
    if (bin_median(best_begin, to) <= params.end_offset_m) break;
    best_begin = to;
  }
  while (best_end > best_begin) {  // from the end
    std::size_t from = best_end;
    while (from > best_begin &&
           along[from - 1].first > along[best_end - 1].first - params.end_bin_m) {
      --from;
    }
    if (bin_median(from, best_end) <= params.end_offset_m) break;
    best_end = from;
  }
}

// Arc spanned by the piece's normals around the axis (5 % to 95 % quantile of their angle
// about the mean radial direction): a tube shows up to 180°, a plane (a bin wall a
// cylinder can touch along a 14 mm band) only its noise. Normals, not positions: the
// band's positions span ±34° around the axis even on a plane.
double NormalArc(const RegionCells& cells, const std::vector<int>& piece, const Vec3& axis) {
  Vec3 mean_normal = Vec3::Zero();
  for (const int k : piece) mean_normal += cells.nrm[k].cast<double>();
  mean_normal -= mean_normal.dot(axis) * axis;
  if (piece.size() < 2 || !(mean_normal.norm() > 1e-9)) return 0.0;
  const Vec3 e1 = mean_normal.normalized(), e2 = axis.cross(e1);
  std::vector<double> angle;
  angle.reserve(piece.size());
  for (const int k : piece) {
    const Vec3 nk = cells.nrm[k].cast<double>();
    angle.push_back(std::atan2(nk.dot(e2), nk.dot(e1)));
  }
  std::sort(angle.begin(), angle.end());
  const std::size_t lo_q = angle.size() / 20, hi_q = angle.size() - 1 - angle.size() / 20;
  return angle[hi_q] - angle[lo_q];
}

// Whether a short piece is a tube's hemispherical end cap rather than a cylinder: a sphere of
// the tube's radius stays within distance_m of a cylinder of that radius through its centre
// over a band 2 sqrt(2 r d - d^2) long (13.6 mm for 12.5 mm and 2 mm), in any direction, so
// the cap of a tube standing up in the pile yields such pieces. On a cylinder each cell's
// axis point p - r n lies on the axis beside the cell, spanning the piece; on a sphere every
// axis point is the centre. A piece within that band whose axis points span less than half
// of what its cells span along the axis is a cap (10-90 % quantiles of both).
bool IsEndCap(const RegionCells& cells, const std::vector<int>& piece, const Line& best, double r) {
  const double d = cells.params.distance_m;
  const double band = 2.0 * std::sqrt(std::max(0.0, 2.0 * r * d - d * d));
  if (piece.size() < 10) return false;
  std::vector<double> at, axis_at;
  at.reserve(piece.size());
  axis_at.reserve(piece.size());
  for (const int k : piece) {
    const Vec3 p = cells.pts[k].cast<double>();
    at.push_back((p - best.c).dot(best.d));
    axis_at.push_back((p - r * cells.nrm[k].cast<double>() - best.c).dot(best.d));
  }
  auto span = [](std::vector<double>& v) {
    std::sort(v.begin(), v.end());
    return v[v.size() - 1 - v.size() / 10] - v[v.size() / 10];
  };
  const double cell_span = span(at);
  if (!(cell_span <= band)) return false;
  constexpr double kCapSpanRatio = 0.5;
  return span(axis_at) < kCapSpanRatio * cell_span;
}

// The cells for the next round: outside this fit's piece and, when it was accepted, outside
// its enlarged cylinder (paper §3.2), so that cylinders of one region do not overlap.
std::vector<int> CellsLeft(const RegionCells& cells, const std::vector<int>& remaining,
                           const std::vector<int>& piece, bool accepted, const Line& best,
                           double t_min, double t_max) {
  const OrganizedFitParams& params = cells.params;
  std::vector<char> drop(cells.pts.size(), 0);
  for (const int k : piece) drop[k] = 1;
  const double lo = t_min - params.clear_extension_m, hi = t_max + params.clear_extension_m;
  const double r2 = params.clear_radius_m * params.clear_radius_m;
  std::vector<int> next;
  next.reserve(remaining.size());
  for (const int k : remaining) {
    if (drop[k]) continue;
    if (accepted) {
      const Vec3 w = cells.pts[k].cast<double>() - best.c;
      const double t = w.dot(best.d);
      if (t >= lo && t <= hi && (w - t * best.d).squaredNorm() <= r2) continue;
    }
    next.push_back(k);
  }
  return next;
}

}  // namespace

std::vector<OrganizedCylinder> FitRegionCylinders(const OrganizedGrid& grid,
                                                  const std::vector<int>& region,
                                                  const OrganizedFitParams& params,
                                                  std::uint64_t seed) {
  std::vector<OrganizedCylinder> found;
  const RegionCells cells(grid, region, params);
  const int n = static_cast<int>(region.size());
  std::vector<int> remaining(n);
  for (int i = 0; i < n; ++i) remaining[i] = i;
  for (std::uint64_t round = 0; static_cast<int>(remaining.size()) >= params.min_points; ++round) {
    Rng rng(SubSeed(seed, round));
    Line best{Vec3::Zero(), Vec3::UnitZ()};
    if (BestAxis(cells, remaining, rng, &best) < params.min_inliers) break;
    double r = params.radius_m;
    std::vector<int> inliers = cells.Select(remaining, best, r);
    RefineAxis(cells, remaining, &best, &r, &inliers);

    Piece cut = LargestPiece(cells, inliers, best);
    if (params.end_offset_m > 0 && cut.end > cut.begin) TrimBentEnds(cells, best, r, &cut);
    std::vector<int> piece;
    piece.reserve(cut.end - cut.begin);
    for (std::size_t k = cut.begin; k < cut.end; ++k) piece.push_back(cut.along[k].second);
    const double t_min = cut.end > cut.begin ? cut.along[cut.begin].first : 0.0;
    const double t_max = cut.end > cut.begin ? cut.along[cut.end - 1].first : 0.0;
    const double min_arc = t_max - t_min <= params.sliver_length_m
                               ? std::min(params.sliver_arc_rad, params.min_arc_rad)
                               : params.min_arc_rad;
    const bool accepted = static_cast<int>(piece.size()) >= params.min_inliers &&
                          NormalArc(cells, piece, best.d) >= min_arc;

    if (accepted) {
      OrganizedCylinder oc;
      Cylinder& cyl = oc.cylinder;
      cyl.axis = best.d;
      cyl.radius_m = r;
      cyl.end0 = best.c + t_min * best.d;
      cyl.end1 = best.c + t_max * best.d;
      cyl.centre = 0.5 * (cyl.end0 + cyl.end1);
      cyl.length_m = t_max - t_min;
      cyl.inlier_count = static_cast<int>(piece.size());
      oc.inliers.reserve(piece.size());
      for (const int k : piece) oc.inliers.push_back(region[k]);
      std::sort(oc.inliers.begin(), oc.inliers.end());
      oc.end_cap = params.reject_end_caps && IsEndCap(cells, piece, best, r);
      found.push_back(std::move(oc));
    }
    // A rejected fit clears its piece too.
    std::vector<int> next = CellsLeft(cells, remaining, piece, accepted, best, t_min, t_max);
    if (next.size() == remaining.size()) break;  // no progress (empty piece)
    remaining = std::move(next);
  }
  return found;
}

std::vector<OrganizedCylinder> FitAllCylinders(const OrganizedGrid& grid,
                                               const std::vector<std::vector<int>>& regions,
                                               const OrganizedFitParams& params,
                                               std::uint64_t seed) {
  params.Validate();
  std::vector<std::vector<OrganizedCylinder>> per_region(regions.size());
  tbb::parallel_for(std::size_t{0}, regions.size(), [&](std::size_t k) {
    per_region[k] =
        FitRegionCylinders(grid, regions[k], params, SubSeed(seed, kSeedPerception, 2000 + k));
    for (auto& c : per_region[k]) c.segment = static_cast<int>(k);
  });
  std::vector<OrganizedCylinder> all;
  for (auto& v : per_region) {
    for (auto& c : v) all.push_back(std::move(c));
  }
  return all;
}

}  // namespace tangle
