// Tests of the `organized` pipeline and its stages on analytic clouds (tubes ray-cast exactly
// over a floor 0.85 m below the sensor, 0.3 mm Gaussian depth noise), at half the Zivid's
// resolution with half the grid stride, so the grid spacing is the full-size one (1.24 mm).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "support/analytic_cloud.h"
#include "support/half_zivid.h"
#include "tangle/perception/organized_pipeline.h"
#include "tangle/perception/pipeline.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/random.h"

namespace tangle {
namespace {

using test::HalfParams;
using test::HalfZividScene;

constexpr double kPi = 3.14159265358979323846;
constexpr double kTubeRadius_m = 0.0125;     // paper §3.1
constexpr double kLengthTolerance_m = 0.02;  // as the paper pipeline's tests
constexpr double kAxisTolerance_rad = 2.0 * kPi / 180.0;
// Gauss-Newton on exact points converges to rounding: 1e-6 m is far above float rounding
// (1e-7 m at 1 m) and far below any modelling error.
constexpr double kRefineTolerance_m = 1e-6;

AnalyticTube TubeOnFloor(const AnalyticScene& s, double x0, double y0, double x1, double y1) {
  AnalyticTube t;
  t.radius_m = kTubeRadius_m;
  t.nodes = {s.AboveFloor(x0, y0, kTubeRadius_m), s.AboveFloor(x1, y1, kTubeRadius_m)};
  return t;
}

double AxisAngle(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), std::abs(a.dot(b)));
}

std::string Describe(const PerceptionResult& r, const OrganizedDetails& d) {
  std::ostringstream o;
  o << "regions " << d.regions.size() << ", cylinders " << d.cylinders.size() << ", tubes "
    << r.tubes.size() << "; joins " << d.joining.joins << " (rejected: length "
    << d.joining.rejected_length << ", visibility " << d.joining.rejected_visibility << ")\n";
  for (const auto& c : d.cylinders) {
    o << "  cyl region " << c.segment << " len " << c.cylinder.length_m << " inl "
      << c.cylinder.inlier_count << " end0 " << c.cylinder.end0.transpose() << " end1 "
      << c.cylinder.end1.transpose() << "\n";
  }
  for (const auto& t : r.tubes)
    o << "  tube: " << t.cylinders.size() << " cyl, " << t.length_m << " m\n";
  return o.str();
}

TEST(OrganizedParams, DefaultsAreValidAndRoundTrip) {
  const OrganizedParams p;
  EXPECT_NO_THROW(p.Validate());
  const std::string text = OrganizedParamsToJsonText(p);
  const OrganizedParams q = OrganizedParamsFromJsonText(text, "round trip");
  EXPECT_EQ(OrganizedParamsToJsonText(q), text);
}

TEST(OrganizedParams, ShippedFileHoldsTheDefaults) {
  const OrganizedParams shipped =
      LoadOrganizedParams(std::string(TANGLE_SOURCE_DIR) + "/perception/params/organized.json");
  EXPECT_EQ(OrganizedParamsToJsonText(shipped), OrganizedParamsToJsonText(OrganizedParams{}));
}

TEST(OrganizedParams, UnknownKeysAndBadValuesNameTheField) {
  try {
    OrganizedParamsFromJsonText(R"({"grid": {"stride": 4}})", "p.json");
    FAIL() << "unknown key accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/grid/stride"), std::string::npos) << e.what();
  }
  try {
    OrganizedParamsFromJsonText(R"({"fitting": {"distance_m": -1}})", "p.json");
    FAIL() << "negative distance accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "p.json: /fitting/distance_m: expected a finite value > 0, got -1"),
              std::string::npos)
        << e.what();
  }
  try {
    OrganizedParamsFromJsonText(R"({"fitting": {"normal_angle_deg": 95}})", "p.json");
    FAIL() << "normal angle of 95 degrees accepted";
  } catch (const InputError& e) {
    // The value is reported as the file wrote it, in degrees.
    EXPECT_NE(std::string(e.what()).find(
                  "/fitting/normal_angle_deg: expected an angle in (0°, 90°), got 95"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(OrganizedParamsFromJsonText(R"({"fallback": {"nonsense": 1}})", "p.json"),
               InputError);
  // Angles are typed in degrees.
  const OrganizedParams p =
      OrganizedParamsFromJsonText(R"({"growing": {"smoothness_deg": 10}})", "p.json");
  EXPECT_NEAR(p.growing.smoothness_rad, 10 * kPi / 180, 1e-12);
}

TEST(OrganizedGrid, FloorOnlyGivesFlatNormalsAndIsRemoved) {
  AnalyticScene scene = HalfZividScene(201);
  const Cloud cloud = RenderAnalyticCloud(scene);
  OrganizedGrid grid = BuildGrid(cloud, HalfParams().grid);
  EstimateNormals(grid, HalfParams().grid);
  EXPECT_EQ(grid.width, 480);
  EXPECT_EQ(grid.height, 300);
  ASSERT_TRUE(grid.projection.fitted);
  EXPECT_NEAR(grid.projection.fx, 1365.0 / 2, 0.5);
  // Every cell is a floor pixel; the window normals face the sensor.
  int valid = 0, flat = 0;
  for (int i = 0; i < static_cast<int>(grid.size()); ++i) {
    EXPECT_EQ(grid.InputIndex(i) % cloud.width % 2, 1);  // centre of the 2 x 2 block
    if (!grid.Valid(i)) continue;
    ++valid;
    // 0.3 mm noise on 25 cells over +-2.5 mm tilts a normal by ~2° rms (measured: 96 % within
    // 5°); 8° is 4 sigma.
    flat += grid.normals[i].z() < -std::cos(8 * kPi / 180) ? 1 : 0;
  }
  EXPECT_GT(valid, 0.99 * grid.size());
  EXPECT_GT(flat, 0.99 * valid);
  const FloorResult floor = RemoveFloor(grid, OrganizedFloorParams{}, 7);
  ASSERT_TRUE(floor.found);
  EXPECT_NEAR(std::abs(floor.plane.w()), scene.floor_depth_m, 0.001);
  EXPECT_EQ(grid.valid_cells, 0);
  EXPECT_EQ(floor.removed_cells, grid.finite_cells);
}

TEST(OrganizedGrid, BlockMeanDividesTheDepthNoise) {
  // Stride 4: each cell is the mean of its 3 x 3 pixel block, so the depth noise of a floor
  // falls by sqrt(9) = 3 (independent pixel noise). 1 mm noise, 36,000 cells: the std
  // estimates are good to 0.5 %; 5 % is ten times that.
  constexpr double kRatioTolerance = 0.05;
  AnalyticScene scene = HalfZividScene(208);
  scene.noise_sigma_m = 0.001;
  const Cloud cloud = RenderAnalyticCloud(scene);
  auto depth_std = [&](bool block_average) {
    OrganizedGridParams p = HalfParams().grid;
    p.stride_px = 4;
    p.block_average = block_average;
    const OrganizedGrid grid = BuildGrid(cloud, p);
    double sum = 0, sq = 0;
    int n = 0;
    for (const Vec3f& q : grid.points) {
      if (!q.allFinite()) continue;
      const double d = q.z() - scene.floor_depth_m;
      sum += d;
      sq += d * d;
      ++n;
    }
    EXPECT_GT(n, 30000);
    return std::sqrt(sq / n - (sum / n) * (sum / n));
  };
  const double single = depth_std(false), mean = depth_std(true);
  EXPECT_NEAR(single, 0.001, 0.001 * kRatioTolerance);
  EXPECT_NEAR(mean / single, 1.0 / 3.0, kRatioTolerance / 3.0);
}

TEST(OrganizedGrid, AutomaticStrideKeepsTheCellSpacing) {
  // Half the Zivid's focal length at 0.85 m: 0.62 mm per pixel, so 2 px per 1.25 mm cell;
  // the same camera 2 m above the floor: 1.47 mm per pixel, so every pixel.
  AnalyticScene near = HalfZividScene(209);
  AnalyticScene far = near;
  far.floor_depth_m = 2.0;
  OrganizedGridParams automatic;
  ASSERT_EQ(automatic.stride_px, 0);
  EXPECT_EQ(BuildGrid(RenderAnalyticCloud(near), automatic).stride_px, 2);
  EXPECT_EQ(BuildGrid(RenderAnalyticCloud(far), automatic).stride_px, 1);
  OrganizedGridParams fixed;
  fixed.stride_px = 3;
  EXPECT_EQ(BuildGrid(RenderAnalyticCloud(near), fixed).stride_px, 3);
}

TEST(OrganizedGrid, UnorganizedCloudIsRejectedByTheGrid) {
  Cloud cloud;
  cloud.points = {Vec3f(0, 0, 0.8), Vec3f(0.01f, 0, 0.8)};
  cloud.width = 2;
  cloud.height = 1;
  EXPECT_THROW(BuildGrid(cloud, OrganizedGridParams{}), InputError);
}

TEST(OrganizedGrid, IsolatedOutliersAreRejected) {
  AnalyticScene scene = HalfZividScene(202);
  Cloud cloud = RenderAnalyticCloud(scene);
  // Scatter outliers 2-5 cm in front of the floor at every 97th grid pixel.
  int planted = 0;
  for (int r = 1; r < cloud.height; r += 2) {
    for (int c = 1; c < cloud.width; c += 2) {
      if ((r * 31 + c * 17) % 97 != 0) continue;
      cloud.points[r * cloud.width + c].z() -= 0.02f + 0.0001f * static_cast<float>((r + c) % 300);
      ++planted;
    }
  }
  OrganizedGrid grid = BuildGrid(cloud, HalfParams().grid);
  EstimateNormals(grid, HalfParams().grid);
  int survivors = 0;
  for (int i = 0; i < static_cast<int>(grid.size()); ++i) {
    if (grid.Valid(i) && grid.points[i].z() < scene.floor_depth_m - 0.01) ++survivors;
  }
  ASSERT_GT(planted, 1000);
  EXPECT_EQ(survivors, 0);
}

TEST(OrganizedGrowing, CrossingTubesGiveRegionsOfOneTubeEach) {
  AnalyticScene scene = HalfZividScene(203);
  const double h = kTubeRadius_m;
  scene.tubes.push_back(TubeOnFloor(scene, -0.25, 0.0, 0.25, 0.0));
  const Vec3 dir(std::cos(0.7), std::sin(0.7), 0.0);
  AnalyticTube over;
  over.radius_m = kTubeRadius_m;
  over.nodes = {scene.AboveFloor(-0.25 * dir.x(), -0.25 * dir.y(), h),
                scene.AboveFloor(0.25 * dir.x(), 0.25 * dir.y(), 5.0 * h)};
  scene.tubes.push_back(over);
  const Cloud cloud = RenderAnalyticCloud(scene);
  const OrganizedParams p = HalfParams();
  OrganizedGrid grid = BuildGrid(cloud, p.grid);
  RemoveFloor(grid, p.floor, 3);
  EstimateNormals(grid, p.grid);
  const auto regions = GrowRegions(grid, p.growing);
  // The lower tube is cut in two by the upper one: at least 3 regions, each of one tube.
  EXPECT_GE(regions.size(), 3u);
  for (const auto& region : regions) {
    int counts[4] = {0, 0, 0, 0};
    for (const int cell : region) ++counts[std::min<int>(cloud.labels[grid.InputIndex(cell)], 3)];
    const int tube_cells = counts[2] + counts[3];
    EXPECT_GT(std::max(counts[2], counts[3]), 0.98 * region.size())
        << "region of " << region.size() << " cells mixes labels: floor " << counts[1] << ", tube0 "
        << counts[2] << ", tube1 " << counts[3] << " (" << tube_cells << ")";
  }
}

TEST(OrganizedCylinders, RefineRecoversAKnownCylinder) {
  // Exact points on a cylinder of radius 12.5 mm, axis through (0.01, -0.02, 0.8) along
  // (1, 2, 0.5); the visible half only (as a camera sees it); start 2 mm and 3° off.
  const Vec3 axis = Vec3(1, 2, 0.5).normalized();
  const Vec3 c0(0.01, -0.02, 0.8);
  Vec3 u = axis.cross(Vec3::UnitZ()).normalized(), v = axis.cross(u);
  std::vector<Vec3f> pts;
  Rng rng(5);
  for (int i = 0; i < 400; ++i) {
    const double t = rng.Uniform(-0.05, 0.05), a = rng.Uniform(-1.4, 1.4);
    const Vec3 radial = std::cos(a) * v + std::sin(a) * u;
    pts.push_back((c0 + t * axis + kTubeRadius_m * radial).cast<float>());
  }
  Vec3 c = c0 + 0.002 * u;
  Vec3 d = (axis + 0.05 * v).normalized();
  double r = kTubeRadius_m;
  ASSERT_TRUE(RefineCylinder(pts, 10, false, 0.007, 0.015, &c, &d, &r));
  EXPECT_LT(AxisAngle(d, axis), 1e-4);
  EXPECT_LT(((c - c0) - (c - c0).dot(axis) * axis).norm(), 1e-5);
  // With the radius free, starting 1.5 mm off, the radius is recovered too.
  c = c0 + 0.001 * u;
  d = (axis + 0.02 * v).normalized();
  r = 0.011;
  ASSERT_TRUE(RefineCylinder(pts, 20, true, 0.007, 0.015, &c, &d, &r));
  EXPECT_NEAR(r, kTubeRadius_m, kRefineTolerance_m * 10);
  EXPECT_LT(((c - c0) - (c - c0).dot(axis) * axis).norm(), kRefineTolerance_m * 10);
}

// [m] distance from p to the centreline polyline of `tube`, which runs on through the tube's
// rounded end caps (capsules: the surface, and so a cylinder fitted to it, reaches one radius
// beyond each end node).
double CentrelineDistance(const AnalyticTube& tube, const Vec3& p) {
  double best = std::numeric_limits<double>::infinity();
  const std::size_t segments = tube.nodes.size() - 1;
  for (std::size_t k = 0; k < segments; ++k) {
    const Vec3 a = tube.nodes[k], ab = tube.nodes[k + 1] - a;
    const double cap = tube.radius_m / ab.norm();  // the cap's share of this segment
    const double lo = k == 0 ? -cap : 0.0, hi = k + 1 == segments ? 1.0 + cap : 1.0;
    const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), lo, hi);
    best = std::min(best, (a + t * ab - p).norm());
  }
  return best;
}

// [m] largest centreline distance over samples every 2.5 mm of the cylinder's axis.
double AxisDeviation(const AnalyticTube& tube, const Cylinder& c) {
  const int n = std::max(2, static_cast<int>(std::ceil(c.length_m / 0.0025)) + 1);
  double worst = 0;
  for (int i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / (n - 1);
    worst = std::max(worst, CentrelineDistance(tube, c.end0 + t * (c.end1 - c.end0)));
  }
  return worst;
}

// A tube on the floor with one 90° bend of the generator's 6 cm bend radius
// (BentTubeParams::bend_radius_m): legs of ~22 cm.
AnalyticTube RightAngleTube(const AnalyticScene& s) {
  return BentTube(
      {s.AboveFloor(-0.20, -0.10, kTubeRadius_m), s.AboveFloor(0.08, -0.10, kTubeRadius_m),
       s.AboveFloor(0.08, 0.18, kTubeRadius_m)},
      0.06, kTubeRadius_m);
}

TEST(AnalyticCloud, BentTubeArcIsTangentToBothLegs) {
  const AnalyticScene scene = HalfZividScene(210);
  const AnalyticTube tube = RightAngleTube(scene);
  // Tangent continuity: no turn between consecutive pieces above the arc's step (0.1 rad),
  // 90° in all, and every arc node 6 cm from the arc's centre (corner - R (1, -1)).
  double total = 0;
  for (std::size_t k = 1; k + 1 < tube.nodes.size(); ++k) {
    const Vec3 in = (tube.nodes[k] - tube.nodes[k - 1]).normalized();
    const Vec3 out = (tube.nodes[k + 1] - tube.nodes[k]).normalized();
    const double turn = std::atan2(in.cross(out).norm(), in.dot(out));
    EXPECT_LE(turn, 0.1 + 1e-9);
    total += turn;
    const Vec3 centre = scene.AboveFloor(0.08 - 0.06, -0.10 + 0.06, kTubeRadius_m);
    EXPECT_NEAR((tube.nodes[k] - centre).norm(), 0.06, 1e-12);
  }
  EXPECT_NEAR(total, kPi / 2, 1e-9);
}

// The evaluation calls a cylinder "lying on" a tube when its axis stays within half a radius
// of the centreline (DESIGN §9); fitted ends must do better than that to leave room for the
// bridges between them.
constexpr double kLiesOnTolerance_m = 0.5 * kTubeRadius_m;

TEST(OrganizedCylinders, EndsAreTrimmedWhereTheTubeBendsAway) {
  AnalyticScene scene = HalfZividScene(211);
  scene.tubes.push_back(RightAngleTube(scene));
  const Cloud cloud = RenderAnalyticCloud(scene);
  OrganizedParams untrimmed = HalfParams();
  untrimmed.fitting.end_offset_m = 0;
  OrganizedDetails with, without;
  OrganizedPipeline(HalfParams()).Run(cloud, &with);
  OrganizedPipeline(untrimmed).Run(cloud, &without);
  ASSERT_FALSE(with.cylinders.empty());
  double worst_with = 0, worst_without = 0;
  for (const auto& c : with.cylinders)
    worst_with = std::max(worst_with, AxisDeviation(scene.tubes[0], c.cylinder));
  for (const auto& c : without.cylinders) {
    worst_without = std::max(worst_without, AxisDeviation(scene.tubes[0], c.cylinder));
  }
  // Trimmed: within the trimming threshold plus one bin's drift; untrimmed the legs run
  // beyond half a radius into the bend (the reason for the stage).
  EXPECT_LT(worst_with, HalfParams().fitting.end_offset_m + 0.002);
  EXPECT_GT(worst_without, kLiesOnTolerance_m);
}

TEST(OrganizedPipeline, BentTubeIsOneTubeFollowingItsBend) {
  AnalyticScene scene = HalfZividScene(212);
  scene.tubes.push_back(RightAngleTube(scene));
  const Cloud cloud = RenderAnalyticCloud(scene);
  OrganizedDetails details;
  const PerceptionResult result = OrganizedPipeline(HalfParams()).Run(cloud, &details);
  ASSERT_EQ(result.tubes.size(), 1u) << Describe(result, details);
  EXPECT_GT(details.bridge_pieces, 0) << Describe(result, details);
  const AnalyticTube& truth = scene.tubes[0];
  // Every cylinder, bridges included, lies on the tube.
  for (const Cylinder& c : result.tubes[0].cylinders) {
    EXPECT_LT(AxisDeviation(truth, c), kLiesOnTolerance_m) << Describe(result, details);
  }
  // The chain covers the centreline: samples every 5 mm within half a radius of some axis.
  // The last 5 mm of each end are the caps' share (fitted cylinders end at the last inlier).
  int samples = 0, covered = 0;
  for (std::size_t k = 0; k + 1 < truth.nodes.size(); ++k) {
    const Vec3 a = truth.nodes[k], b = truth.nodes[k + 1];
    const int n = std::max(1, static_cast<int>((b - a).norm() / 0.005));
    for (int i = 0; i < n; ++i) {
      const Vec3 q = a + (b - a) * ((i + 0.5) / n);
      if ((q - truth.nodes.front()).norm() < 0.01 || (q - truth.nodes.back()).norm() < 0.01)
        continue;
      ++samples;
      for (const Cylinder& c : result.tubes[0].cylinders) {
        const Vec3 ab = c.end1 - c.end0;
        const double t = std::clamp((q - c.end0).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
        if ((c.end0 + t * ab - q).norm() < kLiesOnTolerance_m) {
          ++covered;
          break;
        }
      }
    }
  }
  EXPECT_GT(covered, 0.97 * samples) << covered << " of " << samples << "\n"
                                     << Describe(result, details);
}

TEST(OrganizedBridges, GapsAreFilledAlongTheBendAndOnlyThere) {
  OrganizedJoiningParams params;
  params.bridge_straight_max_gap_m = 0;  // the bend bridges alone; long straight gaps below
  auto cyl = [](const Vec3& a, const Vec3& b) {
    Cylinder c;
    c.end0 = a;
    c.end1 = b;
    c.length_m = (b - a).norm();
    c.axis = (b - a) / c.length_m;
    c.centre = 0.5 * (a + b);
    c.radius_m = kTubeRadius_m;
    c.inlier_count = 100;
    return c;
  };
  // Collinear pieces 3 cm apart: a straight bridge of the gap's length.
  const auto straight =
      BridgeGap(cyl({0, 0, 0}, {0.1, 0, 0}), cyl({0.13, 0, 0}, {0.3, 0, 0}), params);
  ASSERT_FALSE(straight.empty());
  double length = 0;
  for (const Cylinder& c : straight) {
    length += c.length_m;
    EXPECT_EQ(c.inlier_count, 0);
    EXPECT_LT(std::abs(c.end0.y()) + std::abs(c.end1.y()), 1e-12);
  }
  EXPECT_NEAR(length, 0.03, 1e-9);
  EXPECT_EQ(straight.front().end0, Vec3(0.1, 0, 0));
  EXPECT_EQ(straight.back().end1, Vec3(0.13, 0, 0));
  // A 90° arc of 6 cm radius (centre at the origin) whose straight legs end 20° either side
  // of its middle: the bridge follows the arc within 1 mm (the chord would be 3.6 mm off).
  const double R = 0.06, a0 = 25.0 * kPi / 180.0, a1 = 65.0 * kPi / 180.0;
  const Vec3 p0(R * std::cos(a0), R * std::sin(a0), 0), t0(std::sin(a0), -std::cos(a0), 0);
  const Vec3 p1(R * std::cos(a1), R * std::sin(a1), 0), t1(std::sin(a1), -std::cos(a1), 0);
  const auto bend = BridgeGap(cyl(p1 - 0.1 * t1, p1), cyl(p0, p0 + 0.1 * t0), params);
  ASSERT_FALSE(bend.empty());
  for (const Cylinder& c : bend) {
    for (const double t : {0.0, 0.25, 0.5, 0.75, 1.0}) {
      const Vec3 q = c.end0 + t * (c.end1 - c.end0);
      EXPECT_LT(std::abs(q.head<2>().norm() - R), 0.001);
      EXPECT_LE(c.length_m, params.bridge_piece_m + 1e-12);
    }
  }
  // No bridge: a gap longer than bridge_max_gap_m, ends that overlap, bridges disabled.
  EXPECT_TRUE(
      BridgeGap(cyl({0, 0, 0}, {0.1, 0, 0}), cyl({0.16, 0, 0}, {0.3, 0, 0}), params).empty());
  EXPECT_TRUE(
      BridgeGap(cyl({0, 0, 0}, {0.1, 0, 0}), cyl({0.08, 0.01, 0}, {0.3, 0, 0}), params).empty());
  OrganizedJoiningParams off = params;
  off.bridge_max_gap_m = 0;
  EXPECT_TRUE(BridgeGap(cyl({0, 0, 0}, {0.1, 0, 0}), cyl({0.13, 0, 0}, {0.3, 0, 0}), off).empty());
  // Long gaps (here 12 cm) only with bridge_straight_max_gap_m, and only where each end lies
  // within bridge_straight_offset_m of the other piece's axis line: collinear axes (0 mm) are
  // bridged, axes turned 10° towards each other (ends 22 sin 10° = 3.8 cm off) are not, nor
  // axes 1 cm apart side by side.
  OrganizedJoiningParams straight_long = params;
  straight_long.bridge_straight_max_gap_m = 0.2;
  const Cylinder left = cyl({0, 0, 0}, {0.1, 0, 0});
  EXPECT_TRUE(BridgeGap(left, cyl({0.22, 0, 0}, {0.4, 0, 0}), params).empty());
  const auto long_bridge = BridgeGap(left, cyl({0.22, 0, 0}, {0.4, 0, 0}), straight_long);
  ASSERT_FALSE(long_bridge.empty());
  double long_length = 0;
  for (const Cylinder& c : long_bridge) long_length += c.length_m;
  EXPECT_NEAR(long_length, 0.12, 1e-9);
  const double tilt = 10.0 * kPi / 180.0;
  const Vec3 up(std::cos(tilt), std::sin(tilt), 0), down(std::cos(tilt), -std::sin(tilt), 0);
  const Vec3 far_start(0.22, 0, 0);
  EXPECT_TRUE(
      BridgeGap(cyl(-0.1 * up, Vec3::Zero()), cyl(far_start, far_start + 0.1 * down), straight_long)
          .empty());
  EXPECT_TRUE(BridgeGap(left, cyl({0.22, 0.01, 0}, {0.4, 0.01, 0}), straight_long).empty());
  EXPECT_TRUE(
      BridgeGap(left, cyl({0.35, 0, 0}, {0.5, 0, 0}), straight_long).empty());  // beyond 20 cm
}

TEST(OrganizedPipeline, StraightTubeBecomesOneTubeWithAllItsPoints) {
  AnalyticScene scene = HalfZividScene(204);
  const double c = 0.25 * std::cos(0.3), s = 0.25 * std::sin(0.3);
  scene.tubes.push_back(TubeOnFloor(scene, -c, -s, c, s));
  const Cloud cloud = RenderAnalyticCloud(scene);
  OrganizedDetails details;
  const PerceptionResult result = OrganizedPipeline(HalfParams()).Run(cloud, &details);
  ASSERT_FALSE(details.fell_back);
  ASSERT_EQ(result.tubes.size(), 1u) << Describe(result, details);
  const PerceivedTube& tube = result.tubes[0];
  EXPECT_NEAR(tube.length_m, 0.50, kLengthTolerance_m) << Describe(result, details);
  const Vec3 true_axis = (scene.tubes[0].nodes[1] - scene.tubes[0].nodes[0]).normalized();
  for (const Cylinder& cyl : tube.cylinders) {
    EXPECT_LT(AxisAngle(cyl.axis, true_axis), kAxisTolerance_rad);
  }
  // Point indices are input pixels: nearly every tube pixel, almost no floor pixel.
  int tube_pixels = 0, tube_hits = 0, floor_hits = 0;
  for (const std::uint16_t l : cloud.labels) tube_pixels += l == 2;
  for (const int i : tube.point_indices) (cloud.labels[i] == 2 ? tube_hits : floor_hits)++;
  EXPECT_GT(tube_hits, 0.95 * tube_pixels);
  EXPECT_LT(floor_hits, 0.01 * tube_hits);
}

TEST(OrganizedPipeline, TwoCrossingTubesStayTwoTubes) {
  AnalyticScene scene = HalfZividScene(206);
  const double h = kTubeRadius_m;
  scene.tubes.push_back(TubeOnFloor(scene, -0.25, 0.0, 0.25, 0.0));
  const Vec3 dir(std::cos(0.7), std::sin(0.7), 0.0);
  AnalyticTube over;
  over.radius_m = kTubeRadius_m;
  over.nodes = {scene.AboveFloor(-0.25 * dir.x(), -0.25 * dir.y(), h),
                scene.AboveFloor(0.25 * dir.x(), 0.25 * dir.y(), 5.0 * h)};
  scene.tubes.push_back(over);
  const Cloud cloud = RenderAnalyticCloud(scene);
  OrganizedDetails details;
  const PerceptionResult result = OrganizedPipeline(HalfParams()).Run(cloud, &details);
  ASSERT_EQ(result.tubes.size(), 2u) << Describe(result, details);
  for (const auto& t : result.tubes) {
    EXPECT_NEAR(t.length_m, 0.50, 0.05) << Describe(result, details);
  }
}

TEST(OrganizedPipeline, ResultDoesNotDependOnTheThreadCount) {
  AnalyticScene scene = HalfZividScene(207);
  scene.tubes.push_back(TubeOnFloor(scene, -0.2, -0.05, 0.2, 0.05));
  scene.tubes.push_back(TubeOnFloor(scene, -0.1, 0.12, 0.15, -0.1));
  const Cloud cloud = RenderAnalyticCloud(scene);
  OrganizedParams one = HalfParams(), two = HalfParams();
  one.threads = 1;
  two.threads = 2;
  const PerceptionResult a = OrganizedPipeline(one).Run(cloud);
  const PerceptionResult b = OrganizedPipeline(two).Run(cloud);
  ASSERT_EQ(a.tubes.size(), b.tubes.size());
  for (std::size_t t = 0; t < a.tubes.size(); ++t) {
    EXPECT_EQ(a.tubes[t].point_indices, b.tubes[t].point_indices);
    ASSERT_EQ(a.tubes[t].cylinders.size(), b.tubes[t].cylinders.size());
    for (std::size_t k = 0; k < a.tubes[t].cylinders.size(); ++k) {
      EXPECT_EQ(a.tubes[t].cylinders[k].end0, b.tubes[t].cylinders[k].end0);
      EXPECT_EQ(a.tubes[t].cylinders[k].end1, b.tubes[t].cylinders[k].end1);
    }
  }
}

TEST(OrganizedPipeline, UnorganizedCloudFallsBackToThePaperPipeline) {
  AnalyticScene scene = HalfZividScene(208);
  scene.tubes.push_back(TubeOnFloor(scene, -0.2, -0.05, 0.2, 0.05));
  const Cloud organized = RenderAnalyticCloud(scene);
  Cloud flat;
  for (const Vec3f& p : organized.points) {
    if (p.allFinite()) flat.points.push_back(p);
  }
  flat.width = static_cast<int>(flat.points.size());
  flat.height = 1;
  OrganizedDetails details;
  const PerceptionResult result = OrganizedPipeline(HalfParams()).Run(flat, &details);
  EXPECT_TRUE(details.fell_back);
  EXPECT_EQ(result.tubes.size(), 1u);
  EXPECT_NE(result.summary.pipeline.find("fallback"), std::string::npos);
}

TEST(OrganizedPipeline, IsRegisteredByName) {
  const auto p = MakePipeline("organized");
  EXPECT_EQ(p->Name(), "organized");
  const auto names = PipelineNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "organized"), names.end());
}

}  // namespace
}  // namespace tangle
