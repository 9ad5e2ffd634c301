#pragma once
// The stages of the `organized` pipeline, each usable and testable on its own. They work on
// the pixel grid of an organized cloud (row-major, NaN for missing pixels, camera frame,
// metres) instead of k-d trees:
//   1. BuildGrid        every stride-th pixel, and the grid's camera
//   2. RemoveFloor      the bin floor: RANSAC plane on a few thousand cells, removed once
//   3. EstimateNormals  normals and outlier test from a pixel window, on what is left
//   4. GrowRegions      region growing on the grid's 4-neighbours (normal angle, 3D step)
//   5. FitAllCylinders  RANSAC cylinders of known radius from two cells with normals, then
//                       Gauss-Newton least squares on the inliers
//   6. joining          the paper's greedy joining (tube_joining.h) on a grid range image,
//                       then BridgeGap: short gaps of a joint filled along a smooth curve
//   7. AssignPoints     every input pixel explained by a cylinder, for the point metrics
#include <cstdint>
#include <vector>

#include "tangle/perception/bin_model.h"
#include "tangle/perception/organized_params.h"
#include "tangle/perception/tube_joining.h"
#include "tangle/perception/tubes.h"
#include "tangle/scenes/cloud.h"

namespace tangle {

enum class CellState : std::uint8_t {
  kEmpty = 0,    ///< no finite point, or outside the depth range
  kPending = 1,  ///< a point, normal not estimated yet
  kOutlier = 2,  ///< too few window neighbours, or no stable normal
  kFloor = 3,    ///< on the bin floor (stage 2)
  kValid = 4,    ///< a point with a normal
};

/// Output of stages 1-3: a (width x height) grid of cells; cell (c, r) is input pixel
/// (c * stride + offset, r * stride + offset).
struct OrganizedGrid {
  int width = 0, height = 0;  ///< [cells]
  int stride_px = 1;
  int offset_px = 0;
  int image_width = 0, image_height = 0;  ///< [px] of the input cloud
  std::vector<Vec3f> points;              ///< per cell [m]; NaN when kEmpty
  std::vector<Vec3f> normals;             ///< unit, towards the sensor; NaN unless estimated
  std::vector<float> curvature;           ///< λ0 / Σλ of the window
  std::vector<CellState> state;
  /// The camera of the grid (pixel units of the grid, not of the input), fitted by least
  /// squares on the cells; `fitted` false when the cloud is not a pinhole image.
  PinholeProjection projection;
  int finite_cells = 0, valid_cells = 0;

  std::size_t size() const { return points.size(); }
  /// Index in the input cloud of the pixel of `cell`.
  int InputIndex(int cell) const {
    const int r = cell / width, c = cell % width;
    return (r * stride_px + offset_px) * image_width + c * stride_px + offset_px;
  }
  bool Valid(int cell) const { return state[cell] == CellState::kValid; }
  /// [m] distance between neighbouring cells at depth z (grid spacing).
  double SpacingAt(double z_m) const { return projection.fx > 0 ? z_m / projection.fx : 0.0; }
};

/// Stage 1: cells kPending (a point) or kEmpty, and the camera. With params.stride_px = 0 the
/// stride is round(target_spacing_m * f / median depth) from a coarse grid, in [1, 64]. Throws
/// InputError when `cloud` is not organized or has no finite point in the depth range.
OrganizedGrid BuildGrid(const Cloud& cloud, const OrganizedGridParams& params);

/// Stage 3: kPending cells become kValid (window normal and curvature) or kOutlier (fewer
/// than min_neighbors window neighbours). Every cell with a point, floor included, serves as
/// a neighbour. Parallel over rows on the current TBB arena; the result does not depend on it.
void EstimateNormals(OrganizedGrid& grid, const OrganizedGridParams& params);

/// Stage 2: plane n·p + d = 0 (n unit, towards the sensor) of the floor. RANSAC on
/// `params.sample_count` cells with a point (any state but kEmpty and kFloor) drawn with
/// `seed`; only locally flat cells (a disk of flat_radius_m within flat_tolerance_m of a
/// plane) seed and score hypotheses, and a plane with more than max_behind_fraction of the
/// sample behind it is refused; refined by least squares on the flat inliers. Cells less than
/// remove_distance_m above it (or behind it) become kFloor. Returns found = false (and
/// changes nothing) when no plane holds min_inlier_fraction of the sample as flat inliers:
/// no floor in view (a full bin) removes nothing.
struct FloorResult {
  bool found = false;
  bool from_bin_model = false;  ///< RemoveBin: the plane is the model's
  Eigen::Vector4d plane = Eigen::Vector4d::Zero();
  int removed_cells = 0;      ///< cells that became kFloor
  int wall_cells = 0;         ///< of those, outside the bin's inner footprint (RemoveBin)
  int flat_sample_cells = 0;  ///< RemoveFloor: sample cells with a flat disk
};
FloorResult RemoveFloor(OrganizedGrid& grid, const OrganizedFloorParams& params,
                        std::uint64_t seed);

/// Stage 2 with the bin known: the model's floor as the plane (cells within
/// remove_distance_m above it or behind it), and the cells outside its inner footprint
/// shrunk by remove_distance_m (walls, rim, anything beside the bin) become kFloor.
FloorResult RemoveBin(OrganizedGrid& grid, const BinModel& bin, const OrganizedFloorParams& params);

/// Stage 4: connected regions of valid cells; two 4-neighbours are connected when both have
/// curvature below the threshold, their normals differ by less than smoothness_rad and their
/// distance is below max_step_factor grid spacings. Edge cells (high curvature) join the
/// region of the first connected low-curvature neighbour (up, left, right, down) but do not
/// grow it. Regions smaller than min_cells are dropped. Each region lists cell indices in
/// increasing order; regions are ordered by their smallest cell.
std::vector<std::vector<int>> GrowRegions(const OrganizedGrid& grid,
                                          const OrganizedGrowingParams& params);

struct OrganizedCylinder {
  Cylinder cylinder;
  int segment = -1;          ///< region it was fitted in
  std::vector<int> inliers;  ///< grid cells, increasing
  /// A short piece whose cells' axis points collapse to a point: a sphere, a tube's
  /// hemispherical end cap (marked with OrganizedFitParams::reject_end_caps).
  bool end_cap = false;
};

/// Stage 5 on one region (cells of `grid`): repeated RANSAC cylinders of radius
/// params.radius_m (hypothesis = the axis through p1 - r n1 and p2 - r n2, direction n1 x n2
/// or along the two axis points), adaptive early exit, Gauss-Newton refinement on the inliers
/// (4 unknowns, 5 with refine_radius), the largest piece without gaps > max_gap_m kept, and
/// rejected unless its normals span min_arc_rad around the axis. Stops at the first failed
/// fit or when fewer than min_points cells remain. Empty result = no cylinder (not an error).
std::vector<OrganizedCylinder> FitRegionCylinders(const OrganizedGrid& grid,
                                                  const std::vector<int>& region,
                                                  const OrganizedFitParams& params,
                                                  std::uint64_t seed);

/// All regions in parallel; region k uses SubSeed(seed, kSeedPerception, 2000 + k), so the
/// result (concatenated in region order) does not depend on the thread count.
std::vector<OrganizedCylinder> FitAllCylinders(const OrganizedGrid& grid,
                                               const std::vector<std::vector<int>>& regions,
                                               const OrganizedFitParams& params,
                                               std::uint64_t seed);

/// Least-squares refinement of a cylinder (axis point `centre`, unit `axis`, radius) on
/// points: minimises sum (|p - axis line| - r)^2 by Gauss-Newton over the line's 4 degrees
/// of freedom (and r when `refine_radius`, clamped to [radius_min, radius_max]). Returns
/// false (inputs unchanged) when there are fewer than 5 points or the system is singular.
bool RefineCylinder(const std::vector<Vec3f>& points, int iterations, bool refine_radius,
                    double radius_min_m, double radius_max_m, Vec3* centre, Vec3* axis,
                    double* radius_m);

/// Stage 6a: the range image of the joining's visibility test, on the grid's camera: every
/// measured cell (floor included) and, with `missing_pixels_cover`, a point 1 cm in front of
/// the sensor on the ray of every cell without a measurement and of every cell of a 5 cm
/// margin (at the nearest measured depth) around the image (nothing seen there cannot show a
/// gap empty). With the margin the image's projection is the grid's shifted by it.
RangeImage JoiningRangeImage(const Cloud& cloud, const OrganizedGrid& grid,
                             bool missing_pixels_cover);

/// Stage 6b: the gap of one joint of a tube, bridged. `from` ends at the joint (its end1) and
/// `to` starts there (its end0). When the gap |to.end0 - from.end1| is at least
/// params.bridge_min_gap_m and at most params.bridge_max_gap_m (or, when each end lies within
/// params.bridge_straight_offset_m of the other cylinder's axis line, at most
/// params.bridge_straight_max_gap_m), and both axes point into it, the gap is filled by the cubic
/// Hermite curve tangent to both axes (tangent length = the gap), cut into the fewest straight
/// pieces no longer than params.bridge_piece_m. Pieces are cylinders of the two radii's mean with
/// inlier_count 0 (inferred, not fitted). Otherwise (or with bridge_max_gap_m = 0) empty.
std::vector<Cylinder> BridgeGap(const Cylinder& from, const Cylinder& to,
                                const OrganizedJoiningParams& params);

/// Stage 7: for every finite input pixel, the cylinder (index into `cylinders`) whose surface
/// is nearest, if within params.distance_m and inside its extent (+ extension_m); -1
/// otherwise. Candidates come from the cylinders' image footprints (`projection` of the
/// INPUT image, pixel units), so each pixel tests only the few cylinders that project near it.
std::vector<int> AssignPoints(const Cloud& cloud, const PinholeProjection& projection,
                              const std::vector<Cylinder>& cylinders,
                              const OrganizedPointParams& params);

}  // namespace tangle
