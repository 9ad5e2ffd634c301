#include "tangle/perception/grasping.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "support/analytic_cloud.h"
#include "tangle/scenes/error.h"

namespace tangle {
namespace {

constexpr double kR = 0.0125;

/// Perceived tubes straight from the analytic truth: one exact cylinder per centreline
/// segment and every pixel labelled with the tube as its points, so the tests see the grasp
/// logic alone.
PerceptionResult Perfect(const AnalyticScene& scene, const Cloud& cloud) {
  PerceptionResult r;
  for (std::size_t k = 0; k < scene.tubes.size(); ++k) {
    PerceivedTube t;
    const auto& nodes = scene.tubes[k].nodes;
    for (std::size_t i = 0; i + 1 < nodes.size(); ++i) {
      Cylinder c;
      c.end0 = nodes[i];
      c.end1 = nodes[i + 1];
      c.length_m = (c.end1 - c.end0).norm();
      c.axis = (c.end1 - c.end0) / c.length_m;
      c.centre = 0.5 * (c.end0 + c.end1);
      c.radius_m = scene.tubes[k].radius_m;
      t.cylinders.push_back(c);
    }
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (cloud.labels[i] == 2 + k && cloud.points[i].allFinite())
        t.point_indices.push_back(static_cast<int>(i));
    }
    t.length_m = ChainLength(t.cylinders);
    r.tubes.push_back(t);
  }
  return r;
}

/// Tube 0 lies on the floor along x; tube 1 crosses over it along y at x = `at_x_m` (default
/// its middle), resting on it (axis 3 radii above the floor).
AnalyticScene Crossing(double at_x_m = 0.0) {
  AnalyticScene s;
  s.noise_sigma_m = 0.0003;
  AnalyticTube a, b;
  a.nodes = {s.AboveFloor(-0.2, 0.0, kR), s.AboveFloor(0.2, 0.0, kR)};
  b.nodes = {s.AboveFloor(at_x_m, -0.15, 3 * kR), s.AboveFloor(at_x_m, 0.15, 3 * kR)};
  s.tubes = {a, b};
  return s;
}

const Vec3 kUp(0.0, 0.0, -1.0);  // camera looking straight down

TEST(Grasping, CrossingTubes) {
  const AnalyticScene scene = Crossing();
  const Cloud cloud = RenderAnalyticCloud(scene);
  const PerceptionResult perceived = Perfect(scene, cloud);
  GraspSummary summary;
  const std::vector<GraspCandidate> c =
      GraspCandidates(cloud, perceived, kUp, GraspParams{}, &summary);
  ASSERT_FALSE(c.empty());
  EXPECT_GT(summary.collision, 0);
  const GripperParams g;
  // No two-finger grasp on the lower tube where its fingers would hit the upper one: the
  // finger's outer face reaches 0.5 opening + thickness to the side; the upper tube covers
  // |x| <= r, so candidates with |x| < r + width / 2 are blocked or hidden.
  bool lower_far = false;
  for (const auto& g0 : c) {
    EXPECT_NEAR(g0.approach.dot(-kUp), 1.0, 1e-9);
    if (g0.tube != 0) continue;
    EXPECT_GE(std::abs(g0.point.x()), kR + 0.5 * g.finger_width_m - 1e-9) << g0.point.transpose();
    EXPECT_NEAR(g0.height_m, -(scene.floor_depth_m - 2 * kR), 1e-9);
    EXPECT_GT(g0.tube_occlusion, 0.0);
    EXPECT_LT(g0.free_stretch_m, 0.2);
    lower_far = lower_far || std::abs(g0.point.x()) > 0.1;
  }
  EXPECT_TRUE(lower_far);
  // The upper tube is free along its length except where it rests... nothing is above it.
  int upper = 0;
  for (const auto& g1 : c) {
    if (g1.tube != 1) continue;
    ++upper;
    EXPECT_EQ(g1.tube_occlusion, 0.0);
  }
  EXPECT_GT(upper, 0);
  // Both informed policies pick the upper tube first.
  for (GraspPolicy p : {GraspPolicy::kHighest, GraspPolicy::kLeastOccluded}) {
    EXPECT_EQ(c[RankGrasps(c, p, 1).front()].tube, 1) << GraspPolicyName(p);
  }
  // The oracle follows the truth it is given, whatever the geometry says.
  const std::vector<bool> only_lower_free = {true, false};
  EXPECT_EQ(c[RankGrasps(c, GraspPolicy::kOracle, 1, &only_lower_free).front()].tube, 0);
  EXPECT_THROW(RankGrasps(c, GraspPolicy::kOracle, 1), std::invalid_argument);
}

TEST(Grasping, SideBySideTubesBlockFingersNotSuction) {
  AnalyticScene s;
  AnalyticTube a, b;
  a.nodes = {s.AboveFloor(-0.2, 0.0, kR), s.AboveFloor(0.2, 0.0, kR)};
  b.nodes = {s.AboveFloor(-0.2, 2 * kR + 0.001, kR), s.AboveFloor(0.2, 2 * kR + 0.001, kR)};
  s.tubes = {a, b};
  const Cloud cloud = RenderAnalyticCloud(s);
  const PerceptionResult perceived = Perfect(s, cloud);
  EXPECT_TRUE(GraspCandidates(cloud, perceived, kUp, GraspParams{}).empty());
  GraspParams suction;
  suction.gripper.kind = GraspKind::kSuction;
  EXPECT_FALSE(GraspCandidates(cloud, perceived, kUp, suction).empty());
  // A cup wider than the tube cannot seal on it.
  suction.gripper.suction_diameter_m = 0.03;
  GraspSummary summary;
  EXPECT_TRUE(GraspCandidates(cloud, perceived, kUp, suction, &summary).empty());
  EXPECT_GT(summary.too_narrow, 0);
}

TEST(Grasping, SteepTubeIsOutsideTheCone) {
  AnalyticScene s;
  AnalyticTube a;
  // 60 degrees from horizontal: the top normal is 60 degrees off up, outside the 30 degree cone.
  a.nodes = {s.AboveFloor(-0.05, 0.0, kR), s.AboveFloor(0.05, 0.0, kR + 0.1 * std::sqrt(3.0))};
  s.tubes = {a};
  const Cloud cloud = RenderAnalyticCloud(s);
  GraspSummary summary;
  EXPECT_TRUE(GraspCandidates(cloud, Perfect(s, cloud), kUp, GraspParams{}, &summary).empty());
  EXPECT_EQ(summary.outside_cone, summary.samples);
  EXPECT_GT(summary.samples, 0);
}

TEST(Grasping, RandomPolicyIsASeededPermutation) {
  std::vector<GraspCandidate> c(20);
  for (int i = 0; i < 20; ++i) c[i].height_m = i;
  const std::vector<int> a = RankGrasps(c, GraspPolicy::kRandom, 5);
  EXPECT_EQ(a, RankGrasps(c, GraspPolicy::kRandom, 5));
  EXPECT_NE(a, RankGrasps(c, GraspPolicy::kRandom, 6));
  EXPECT_EQ(std::set<int>(a.begin(), a.end()).size(), 20u);
  EXPECT_EQ(RankGrasps(c, GraspPolicy::kHighest, 0).front(), 19);
  c[3].free_stretch_m = 0.3;
  EXPECT_EQ(RankGrasps(c, GraspPolicy::kLongestFreeStretch, 0).front(), 3);
}

TEST(Grasping, CentredPolicyGraspsTheTubeNearItsCentre) {
  // One straight tube rising 15 degrees along x (inside the 30 degree cone): `highest` takes
  // its upper end, `centred` the sample nearest its middle.
  AnalyticScene s;
  AnalyticTube a;
  const double rise = 0.3 * std::tan(15.0 * 3.14159265358979323846 / 180.0);
  a.nodes = {s.AboveFloor(-0.15, 0.0, kR), s.AboveFloor(0.15, 0.0, kR + rise)};
  s.tubes = {a};
  const Cloud cloud = RenderAnalyticCloud(s);
  const PerceptionResult perceived = Perfect(s, cloud);
  const std::vector<GraspCandidate> c = GraspCandidates(cloud, perceived, kUp, GraspParams{});
  ASSERT_GT(c.size(), 10u);
  const std::vector<double> off = GraspCentreOffsets(perceived, c);
  ASSERT_EQ(off.size(), c.size());
  // The candidate points lie on the top surface, one radius off the axis through the centre.
  const double step = GraspParams{}.sample_step_m;
  const int centred = RankGrasps(c, GraspPolicy::kCentred, 0, nullptr, &off).front();
  EXPECT_LE(off[centred], std::hypot(kR, 0.5 * step) + 1e-9);
  for (double d : off) EXPECT_GE(d, kR - 1e-9);
  const int highest = RankGrasps(c, GraspPolicy::kHighest, 0).front();
  EXPECT_GT(off[highest], 0.1);
  EXPECT_GT(c[highest].height_m, c[centred].height_m);
  EXPECT_THROW(RankGrasps(c, GraspPolicy::kCentred, 0), std::invalid_argument);
  GraspCandidate stray;
  stray.tube = 5;
  EXPECT_THROW(GraspCentreOffsets(perceived, {stray}), std::invalid_argument);
}

TEST(Grasping, SlideOutGraspsACoveredTubeAwayFromItsCover) {
  // Tube 0 lies along x; tube 1 crosses over it 12 cm from its centre, on the +x side. Tube
  // 0's cover is there, so slide_out aims slide_out_shift_m from its centre on the -x side
  // (held there the covered side turns down and slides out); tube 1, uncovered, it aims at
  // its centre, as centred does.
  const AnalyticScene s = Crossing(0.12);
  const Cloud cloud = RenderAnalyticCloud(s);
  const PerceptionResult perceived = Perfect(s, cloud);
  const GraspParams params;
  const std::vector<GraspCandidate> c = GraspCandidates(cloud, perceived, kUp, params);
  const std::vector<double> off = GraspSlideOutOffsets(perceived, c, params.slide_out_shift_m);
  ASSERT_EQ(off.size(), c.size());
  const Vec3 centre0 = perceived.tubes[0].cylinders[0].centre;
  const Vec3 centre1 = perceived.tubes[1].cylinders[0].centre;
  const Vec3 cross = s.AboveFloor(0.12, 0.0, kR);
  int best0 = -1, best1 = -1;
  for (int k = 0; k < static_cast<int>(c.size()); ++k) {
    int& best = c[k].tube == 0 ? best0 : best1;
    if (best < 0 || off[k] < off[best]) best = k;
  }
  ASSERT_GE(best0, 0);
  ASSERT_GE(best1, 0);
  ASSERT_GT(c[best0].tube_occlusion, 0.0);
  // The cover's samples centre on the crossing (within the 2.5 cm strip tube 1 covers).
  EXPECT_LT((c[best0].cover_centre - cross).norm(), 0.02);
  const Vec3 away = (centre0 - cross).normalized();
  const double step = params.sample_step_m;
  EXPECT_NEAR((c[best0].point - centre0).dot(away), params.slide_out_shift_m, step);
  EXPECT_EQ(c[best1].tube_occlusion, 0.0);
  EXPECT_LE((c[best1].point - centre1).norm(), std::hypot(kR, 0.5 * step) + 1e-9);
  EXPECT_THROW(GraspSlideOutOffsets(perceived, c, -0.1), std::invalid_argument);
}

TEST(Grasping, TheBinWallIsNoCoverWhenTheBinIsKnown) {
  // One straight tube along x whose end touches the bin's +x wall (a vertical face of points
  // up to the wall's 20 cm): seen from the cloud alone, the end probe runs into the wall and the
  // tube looks covered; with the bin known, the wall is not a cover. The fingers still see it:
  // the candidates themselves are the same.
  AnalyticScene s;
  AnalyticTube a;
  constexpr double kWallX = 0.225, kBinWidth = 0.37, kWallHeight = 0.20;
  a.nodes = {s.AboveFloor(-0.2, 0.0, kR), s.AboveFloor(kWallX - kR - 0.0005, 0.0, kR)};
  s.tubes = {a};
  Cloud cloud = RenderAnalyticCloud(s);
  for (double y = -0.15; y <= 0.15; y += 0.001) {
    for (double h = 0.0; h <= kWallHeight; h += 0.001) {
      cloud.points.push_back(s.AboveFloor(kWallX, y, h).cast<float>());
      cloud.labels.push_back(1);
    }
  }
  cloud.width = static_cast<int>(cloud.points.size());
  cloud.height = 1;
  const PerceptionResult perceived = Perfect(s, cloud);
  BinModel bin;
  // Bin frame: origin on the floor below the camera, z up; the camera looks down its -z.
  bin.T_camera_bin.block<3, 3>(0, 0) = Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
  bin.T_camera_bin(2, 3) = s.floor_depth_m;
  bin.length_m = 2.0 * kWallX;
  bin.width_m = kBinWidth;
  bin.height_m = kWallHeight;
  const std::vector<GraspCandidate> alone = GraspCandidates(cloud, perceived, kUp, GraspParams{});
  const std::vector<GraspCandidate> known =
      GraspCandidates(cloud, perceived, kUp, GraspParams{}, nullptr, &bin);
  ASSERT_FALSE(alone.empty());
  ASSERT_EQ(alone.size(), known.size());
  EXPECT_GT(alone.front().tube_occlusion, 0.0);
  for (std::size_t k = 0; k < known.size(); ++k) {
    EXPECT_EQ(known[k].tube_occlusion, 0.0);
    EXPECT_EQ(known[k].point, alone[k].point);
  }
  bin.length_m = -1.0;
  EXPECT_THROW(GraspCandidates(cloud, perceived, kUp, GraspParams{}, nullptr, &bin), InputError);
}

TEST(Grasping, TheDepthOrderAtCrossingsRanksTheTubeNothingLiesOn) {
  // Tube 1 crosses over tube 0: one tube lies over tube 0, none over tube 1, whichever order
  // the tubes come in; two tubes side by side at one height lie over neither.
  const AnalyticScene s = Crossing();
  const Cloud cloud = RenderAnalyticCloud(s);
  PerceptionResult perceived = Perfect(s, cloud);
  EXPECT_EQ(TubesOver(perceived, kUp), (std::vector<int>{1, 0}));
  std::swap(perceived.tubes[0], perceived.tubes[1]);
  EXPECT_EQ(TubesOver(perceived, kUp), (std::vector<int>{0, 1}));
  AnalyticScene side;
  AnalyticTube a, b;
  a.nodes = {side.AboveFloor(-0.2, 0.0, kR), side.AboveFloor(0.2, 0.0, kR)};
  b.nodes = {side.AboveFloor(-0.2, 2 * kR + 0.001, kR), side.AboveFloor(0.2, 2 * kR + 0.001, kR)};
  side.tubes = {a, b};
  EXPECT_EQ(TubesOver(Perfect(side, RenderAnalyticCloud(side)), kUp), (std::vector<int>{0, 0}));
  EXPECT_THROW(TubesOver(perceived, Vec3::Zero()), InputError);
  // The ranking takes the tube nothing lies on before a less covered one something lies on.
  std::vector<GraspCandidate> c(2);
  c[0].tube_occlusion = 0.05;
  c[0].tubes_over = 1;
  c[1].tube_occlusion = 0.20;
  c[1].tubes_over = 0;
  EXPECT_EQ(RankGrasps(c, GraspPolicy::kLeastOccluded, 0).front(), 1);
  const std::vector<double> off = {0.0, 0.1};
  EXPECT_EQ(RankGrasps(c, GraspPolicy::kCentred, 0, nullptr, &off).front(), 1);
  // The candidates carry their tube's count.
  for (const GraspCandidate& g : GraspCandidates(cloud, Perfect(s, cloud), kUp, GraspParams{})) {
    EXPECT_EQ(g.tubes_over, g.tube == 0 ? 1 : 0);
  }
}

TEST(Grasping, OracleHoldsAFreeTubeNearestItsCentre) {
  // Two candidates on a free tube, the higher one far from its centre: the oracle takes the
  // one nearest the centre when given the offsets, the higher one without them.
  std::vector<GraspCandidate> c(3);
  c[0].tube = 0;
  c[0].height_m = 0.1;
  c[1].tube = 1;
  c[1].height_m = 0.3;
  c[2].tube = 1;
  c[2].height_m = 0.2;
  const std::vector<bool> free = {false, true};
  const std::vector<double> off = {0.0, 0.2, 0.01};
  EXPECT_EQ(RankGrasps(c, GraspPolicy::kOracle, 0, &free, &off), (std::vector<int>{2, 1, 0}));
  EXPECT_EQ(RankGrasps(c, GraspPolicy::kOracle, 0, &free), (std::vector<int>{1, 2, 0}));
  const std::vector<double> short_off = {0.0};
  EXPECT_THROW(RankGrasps(c, GraspPolicy::kOracle, 0, &free, &short_off), std::invalid_argument);
}

TEST(Grasping, UnknownPolicyNamesItAndBadParamsThrow) {
  try {
    ParseGraspPolicy("greedy");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("\"greedy\""), std::string::npos);
  }
  for (const auto& name : GraspPolicyNames())
    EXPECT_EQ(GraspPolicyName(ParseGraspPolicy(name)), name);
  GraspParams p;
  p.gripper.opening_m = -1.0;
  EXPECT_THROW(p.Validate(), InputError);
  EXPECT_THROW(GraspCandidates(Cloud{}, PerceptionResult{}, Vec3::Zero(), GraspParams{}),
               InputError);
}

}  // namespace
}  // namespace tangle
