// Stages 1 and 2 of the `organized` pipeline: the sub-sampled grid with window normals, and
// the bin floor.
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>
#include <tbb/parallel_for.h>

#include "tangle/perception/organized_stages.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/random.h"

namespace tangle {

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
// A fitted grid camera with a larger rms residual [grid px] is not a pinhole image.
constexpr double kMaxPinholeRms_px = 0.5;

// Least squares u = fx x/z + cx, v = fy y/z + cy on the finite cells (as FitPinhole, but on
// the grid: 16x fewer points).
PinholeProjection FitGridProjection(const OrganizedGrid& g) {
  double sxx = 0, sx = 0, sxu = 0, su = 0, suu = 0;
  double syy = 0, sy = 0, syv = 0, sv = 0, svv = 0, n = 0;
  for (int r = 0; r < g.height; ++r) {
    for (int c = 0; c < g.width; ++c) {
      const Vec3f& p = g.points[static_cast<std::size_t>(r) * g.width + c];
      if (!(p.z() > 0)) continue;
      const double x = p.x() / double(p.z()), y = p.y() / double(p.z());
      sxx += x * x; sx += x; sxu += x * c; su += c; suu += double(c) * c;
      syy += y * y; sy += y; syv += y * r; sv += r; svv += double(r) * r;
      n += 1;
    }
  }
  PinholeProjection proj;
  proj.width = g.width;
  proj.height = g.height;
  const double det_x = sxx * n - sx * sx, det_y = syy * n - sy * sy;
  if (n < 100 || !(std::abs(det_x) > 0) || !(std::abs(det_y) > 0)) return proj;
  proj.fx = (sxu * n - sx * su) / det_x;
  proj.cx = (sxx * su - sx * sxu) / det_x;
  proj.fy = (syv * n - sy * sv) / det_y;
  proj.cy = (syy * sv - sy * syv) / det_y;
  const double rss_u = suu - 2 * proj.fx * sxu - 2 * proj.cx * su + proj.fx * proj.fx * sxx +
                       2 * proj.fx * proj.cx * sx + proj.cx * proj.cx * n;
  const double rss_v = svv - 2 * proj.fy * syv - 2 * proj.cy * sv + proj.fy * proj.fy * syy +
                       2 * proj.fy * proj.cy * sy + proj.cy * proj.cy * n;
  const double rms = std::sqrt(std::max(0.0, (rss_u + rss_v) / (2 * n)));
  proj.fitted = proj.fx > 0 && proj.fy > 0 && rms <= kMaxPinholeRms_px;
  return proj;
}

}  // namespace

namespace {

// Stride for stride_px = 0: the focal length and the median depth of a coarse grid give the
// pixel spacing at the depth where most of the scene is.
int AutoStride(const Cloud& cloud, const OrganizedGridParams& params) {
  constexpr int kProbeStride = 8;
  OrganizedGridParams probe = params;
  probe.stride_px = kProbeStride;
  const OrganizedGrid coarse = BuildGrid(cloud, probe);
  if (!coarse.projection.fitted) return 1;  // not a pinhole image: the caller falls back
  std::vector<float> z;
  z.reserve(coarse.finite_cells);
  for (const Vec3f& p : coarse.points) {
    if (p.allFinite()) z.push_back(p.z());
  }
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  const double focal_px = coarse.projection.fx * kProbeStride;  // full-image pixels
  const double stride = params.target_spacing_m * focal_px / z[z.size() / 2];
  return std::clamp(static_cast<int>(std::lround(stride)), 1, 64);
}

}  // namespace

OrganizedGrid BuildGrid(const Cloud& cloud, const OrganizedGridParams& params) {
  params.Validate();
  if (!cloud.IsOrganized()) {
    throw InputError("BuildGrid: the cloud is not organized (" + std::to_string(cloud.width) +
                     " x " + std::to_string(cloud.height) + " for " +
                     std::to_string(cloud.size()) + " points)");
  }
  const int stride = params.stride_px > 0 ? params.stride_px : AutoStride(cloud, params);
  OrganizedGrid g;
  g.stride_px = stride;
  // The cell's pixel is the centre of its stride x stride block.
  g.offset_px = stride / 2;
  g.image_width = cloud.width;
  g.image_height = cloud.height;
  g.width = (cloud.width - g.offset_px + stride - 1) / stride;
  g.height = (cloud.height - g.offset_px + stride - 1) / stride;
  const std::size_t n = static_cast<std::size_t>(g.width) * g.height;
  g.points.assign(n, Vec3f::Constant(kNaN));
  g.normals.assign(n, Vec3f::Constant(kNaN));
  g.curvature.assign(n, kNaN);
  g.state.assign(n, CellState::kEmpty);
  const float zmin = static_cast<float>(params.min_depth_m);
  const float zmax = static_cast<float>(params.max_depth_m);
  for (int cell = 0; cell < static_cast<int>(n); ++cell) {
    const Vec3f& p = cloud.points[g.InputIndex(cell)];
    if (p.allFinite() && p.z() >= zmin && p.z() <= zmax) {
      g.points[cell] = p;
      g.state[cell] = CellState::kPending;
      ++g.finite_cells;
    }
  }
  if (g.finite_cells == 0) {
    throw InputError("BuildGrid: no finite point with depth in [" + std::to_string(zmin) + ", " +
                     std::to_string(zmax) + "] m on the " + std::to_string(g.width) + " x " +
                     std::to_string(g.height) + " grid (grid.min_depth_m, grid.max_depth_m)");
  }
  g.projection = FitGridProjection(g);
  return g;
}

void EstimateNormals(OrganizedGrid& g, const OrganizedGridParams& params) {
  params.Validate();
  // Window normals: covariance of the neighbours (3D distance gate) in a (2h+1)^2 window.
  const int h = params.normal_half_window;
  const float gate2 = static_cast<float>(params.neighbor_distance_m * params.neighbor_distance_m);
  tbb::parallel_for(0, g.height, [&](int r) {
    for (int c = 0; c < g.width; ++c) {
      const int cell = r * g.width + c;
      if (g.state[cell] != CellState::kPending) continue;
      g.state[cell] = CellState::kOutlier;  // until it has a normal
      const Vec3f p0 = g.points[cell];
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      Eigen::Matrix3d sq = Eigen::Matrix3d::Zero();
      int count = 0;
      for (int dr = -h; dr <= h; ++dr) {
        const int rr = r + dr;
        if (rr < 0 || rr >= g.height) continue;
        for (int dc = -h; dc <= h; ++dc) {
          const int cc = c + dc;
          if (cc < 0 || cc >= g.width) continue;
          const Vec3f& q = g.points[rr * g.width + cc];
          if (!((q - p0).squaredNorm() <= gate2)) continue;  // also false for NaN
          // Relative to p0: the covariance stays accurate in single-digit metres.
          const Eigen::Vector3d d = (q - p0).cast<double>();
          sum += d;
          sq += d * d.transpose();
          ++count;
        }
      }
      if (count - 1 < params.min_neighbors || count < 3) continue;
      const Eigen::Vector3d mean = sum / count;
      const Eigen::Matrix3d cov = sq / count - mean * mean.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
      es.computeDirect(cov);
      const Eigen::Vector3d ev = es.eigenvalues();
      const double total = ev.sum();
      if (!(total > 0)) continue;
      Eigen::Vector3d nrm = es.eigenvectors().col(0);
      if (!nrm.allFinite()) continue;
      // Towards the sensor at the origin.
      if (nrm.dot(p0.cast<double>()) > 0) nrm = -nrm;
      g.normals[cell] = nrm.normalized().cast<float>();
      g.curvature[cell] = static_cast<float>(std::max(0.0, ev(0)) / total);
      g.state[cell] = CellState::kValid;
    }
  });
  g.valid_cells = 0;
  for (const CellState s : g.state) g.valid_cells += s == CellState::kValid;
}

FloorResult RemoveFloor(OrganizedGrid& grid, const OrganizedFloorParams& params,
                        std::uint64_t seed) {
  params.Validate();
  FloorResult out;
  auto candidate = [&](int i) {
    return grid.state[i] != CellState::kEmpty && grid.state[i] != CellState::kFloor;
  };
  std::vector<int> valid;
  valid.reserve(grid.finite_cells);
  for (int i = 0; i < static_cast<int>(grid.size()); ++i) {
    if (candidate(i)) valid.push_back(i);
  }
  if (valid.size() < 3) return out;
  Rng rng(seed);
  std::vector<Eigen::Vector3d> sample;
  const int m = std::min<int>(params.sample_count, static_cast<int>(valid.size()));
  sample.reserve(m);
  for (int i = 0; i < m; ++i) {
    const int pick = static_cast<int>(valid.size()) > params.sample_count
                         ? valid[rng.UniformInt(0, static_cast<int>(valid.size()) - 1)]
                         : valid[i];
    sample.push_back(grid.points[pick].cast<double>());
  }
  auto count_inliers = [&](const Eigen::Vector4d& pl, double thr, std::vector<int>* which) {
    int count = 0;
    for (int i = 0; i < m; ++i) {
      if (std::abs(pl.head<3>().dot(sample[i]) + pl(3)) < thr) {
        ++count;
        if (which) which->push_back(i);
      }
    }
    return count;
  };
  Eigen::Vector4d best = Eigen::Vector4d::Zero();
  int best_count = 0;
  double needed = params.max_iterations;
  for (int it = 0; it < params.max_iterations && it < needed; ++it) {
    const int a = rng.UniformInt(0, m - 1), b = rng.UniformInt(0, m - 1),
              c = rng.UniformInt(0, m - 1);
    if (a == b || b == c || a == c) continue;
    Eigen::Vector3d nrm = (sample[b] - sample[a]).cross(sample[c] - sample[a]);
    if (!(nrm.norm() > 1e-12)) continue;
    nrm.normalize();
    const Eigen::Vector4d pl(nrm.x(), nrm.y(), nrm.z(), -nrm.dot(sample[a]));
    const int count = count_inliers(pl, params.ransac_distance_m, nullptr);
    if (count > best_count) {
      best_count = count;
      best = pl;
      const double w = static_cast<double>(count) / m;
      const double miss = 1.0 - w * w * w;
      needed = miss <= 0 ? 0 : std::log(1 - params.probability) / std::log(miss);
    }
  }
  if (best_count < params.min_inlier_fraction * m) return out;
  // Least squares (smallest principal axis) on the inliers, twice: the second pass reselects
  // with the refined plane.
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<int> in;
    count_inliers(best, params.ransac_distance_m, &in);
    if (in.size() < 3) break;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const int i : in) mean += sample[i];
    mean /= static_cast<double>(in.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const int i : in) cov += (sample[i] - mean) * (sample[i] - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    const Eigen::Vector3d nrm = es.eigenvectors().col(0).normalized();
    if (!nrm.allFinite()) break;
    best = Eigen::Vector4d(nrm.x(), nrm.y(), nrm.z(), -nrm.dot(mean));
  }
  if (best(3) < 0) best = -best;  // n·p + d > 0 at the sensor (origin): n points towards it
  out.found = true;
  out.plane = best;
  for (int i = 0; i < static_cast<int>(grid.size()); ++i) {
    if (!candidate(i)) continue;
    const double dist = best.head<3>().dot(grid.points[i].cast<double>()) + best(3);
    // Everything behind the floor goes too: no tube lies under the bin.
    if (dist < params.remove_distance_m) {
      if (grid.state[i] == CellState::kValid) --grid.valid_cells;
      ++out.removed_cells;
      grid.state[i] = CellState::kFloor;
    }
  }
  return out;
}

}  // namespace tangle
