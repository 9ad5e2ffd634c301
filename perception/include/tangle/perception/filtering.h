#pragma once
// Phase 1 of the paper's pipeline (§3.2 "Filtering"): pass-through on depth, random sampler,
// radius outlier filter, normals on the unfiltered cloud, bin-bottom plane removal (RANSAC on
// points and normals), second random sampler and radius outlier filter, statistical outlier
// filter. Every surviving point keeps the index it had in the input cloud.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "tangle/perception/bin_model.h"
#include "tangle/perception/params.h"
#include "tangle/scenes/cloud.h"

namespace tangle {

struct FilteredCloud {
  std::vector<int> input_indices;  ///< per point: its index in the input cloud (pixel index)
  std::vector<Vec3f> points;       ///< [m] input frame
  std::vector<Vec3f> normals;      ///< unit, oriented towards the sensor (origin)
  std::vector<float> curvature;    ///< [-] λ0 / (λ0 + λ1 + λ2) of the normal's neighbourhood
  /// Points remaining after each step, in order ("input" = finite input points).
  std::vector<std::pair<std::string, int>> counts;
  /// Wall time of each step [s], same names and order as `counts` (without "input").
  std::vector<std::pair<std::string, double>> step_seconds;
  /// [m] The pass-through window used (FilterParams::window_floor_depth_m moves it).
  double min_depth_m = 0, max_depth_m = 0;
  /// Bin-bottom plane n·p + d = 0 (n unit) and its inlier count; zero when not removed.
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();
  int plane_inliers = 0;
  /// Points behind the best plane when it was refused as a layer of tubes over a hidden floor
  /// (filter.plane_max_behind_fraction); 0 otherwise.
  int plane_behind_points = 0;
  /// Inliers whose normals tilt > 10° from the plane's when it was refused as tube crowns
  /// (filter.plane_max_tilted_fraction); 0 otherwise.
  int plane_tilted_inliers = 0;

  std::size_t size() const { return points.size(); }
};

/// Runs the filter chain. `seed` drives the samplers and RANSAC; `threads` (0 = all cores)
/// only changes speed. Throws InputError for an empty or all-NaN cloud, no point in the depth
/// range, and (remove_plane) no plane with at least plane_min_inliers inliers. A best plane
/// with more than plane_max_behind_fraction of the points behind it (tubes over a hidden
/// floor) removes nothing. With `bin` (not null) the plane removal is replaced by the bin's
/// geometry: its floor and walls.
FilteredCloud FilterCloud(const Cloud& cloud, const FilterParams& params, std::uint64_t seed,
                          int threads = 0);
FilteredCloud FilterCloud(const Cloud& cloud, const FilterParams& params, std::uint64_t seed,
                          int threads, const BinModel* bin);

}  // namespace tangle
