// The organized pipeline's join evidence (join_evidence.h) on hand-made geometry: the skew of
// two end axes, the join test refusing a crossing but not a bend, and the short-sliver arc of
// the cylinder fit.
#include <gtest/gtest.h>

#include <cmath>

#include "support/cylinder_pieces.h"
#include "tangle/perception/join_evidence.h"
#include "tangle/perception/organized_stages.h"
#include "tangle/perception/tube_joining.h"

namespace tangle {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadius_m = 0.0125;  // paper §3.1
constexpr double kDepth_m = 1.0;
// AxisSkew is a closed form of doubles: 1e-12 m is rounding.
constexpr double kSkewTolerance_m = 1e-12;

Cylinder MakeCylinder(const Vec3& a, const Vec3& b) { return test::PieceBetween(a, b, kRadius_m); }

TEST(AxisSkew, LinesThatMeetHaveNoneAndCrossingLinesTheirDistance) {
  const Vec3 a(0, 0, kDepth_m);
  // A 90° planar bend: b's axis line meets a's 5 cm ahead of a.
  EXPECT_NEAR(AxisSkew(a, Vec3::UnitX(), Vec3(0.05, 0.05, kDepth_m), -Vec3::UnitY()), 0.0,
              kSkewTolerance_m);
  // a along x, b along y two radii nearer the sensor (one tube over the other).
  const Vec3 b(0.06, 0.04, kDepth_m - 2 * kRadius_m);
  EXPECT_NEAR(AxisSkew(a, Vec3::UnitX(), b, -Vec3::UnitY()), 2 * kRadius_m, kSkewTolerance_m);
  EXPECT_NEAR(AxisSkew(b, -Vec3::UnitY(), a, Vec3::UnitX()), 2 * kRadius_m, kSkewTolerance_m);
  // Parallel axes 3 cm apart: the distance of the lines.
  EXPECT_NEAR(AxisSkew(a, Vec3::UnitX(), Vec3(0.1, 0.03, kDepth_m), -Vec3::UnitX()), 0.03,
              kSkewTolerance_m);
}

TEST(JoinEvidence, RefusesACrossingButJoinsABend) {
  JoiningParams p;
  p.visibility = false;
  p.max_distance_m = 0.2;
  p.max_angle_rad = 120.0 * kPi / 180.0;
  const JoinTest test = MakeJoinTest(JoinEvidenceParams{});
  ASSERT_TRUE(test);
  // A bend: legs along x and y whose axes meet at (0.1, 0, 1) (the piece between missing).
  const std::vector<Cylinder> bend = {MakeCylinder({0, 0, kDepth_m}, {0.07, 0, kDepth_m}),
                                      MakeCylinder({0.1, 0.03, kDepth_m}, {0.1, 0.2, kDepth_m})};
  JoiningStats st;
  EXPECT_EQ(JoinTubes(bend, nullptr, p, &st, test).size(), 1u);
  EXPECT_EQ(st.rejected_evidence, 0);
  // The same turn, but b's axis two radii nearer the sensor: a tube crossing over a's line.
  const double z = kDepth_m - 2 * kRadius_m;
  const std::vector<Cylinder> crossing = {MakeCylinder({0, 0, kDepth_m}, {0.07, 0, kDepth_m}),
                                          MakeCylinder({0.1, 0.03, z}, {0.1, 0.2, z})};
  EXPECT_EQ(JoinTubes(crossing, nullptr, p).size(), 1u) << "joined without the test";
  EXPECT_EQ(JoinTubes(crossing, nullptr, p, &st, test).size(), 2u);
  EXPECT_EQ(st.rejected_evidence, 1);
  // Ends closer than two radii are one tube whatever their axes: two tubes' centrelines are
  // that far apart at least.
  // (Here 2.1 cm apart, axes parallel 1.5 mm more than a radius apart.)
  const double zc = kDepth_m - 0.015;
  const std::vector<Cylinder> close = {MakeCylinder({0, 0, kDepth_m}, {0.07, 0, kDepth_m}),
                                       MakeCylinder({0.085, 0, zc}, {0.25, 0, zc})};
  EXPECT_EQ(JoinTubes(close, nullptr, p, &st, test).size(), 1u);
  JoinEvidenceParams no_exemption;
  no_exemption.min_gap_m = 0;
  EXPECT_EQ(JoinTubes(close, nullptr, p, &st, MakeJoinTest(no_exemption)).size(), 2u);
  // A long gap may hold two bends about different axes: a skew of up to a fifth of the gap
  // passes (7 cm gap, 1.3 cm skew), more does not (1.5 cm); the allowance stops growing at
  // max_skew_cap_m, so at 18 cm 1.7 cm passes and 2 cm (near the two radii of a crossing)
  // does not.
  const JoinEvidenceParams defaults;
  ASSERT_GT(defaults.max_skew_per_gap * 0.07, 0.013);
  ASSERT_LT(defaults.max_skew_per_gap * 0.07, 0.015);
  ASSERT_GT(defaults.max_skew_cap_m, 0.017);
  ASSERT_LT(defaults.max_skew_cap_m, 0.02);
  struct Case {
    double gap_m, skew_m;
    bool joined;
  };
  for (const Case& c : {Case{0.07, 0.013, true}, Case{0.07, 0.015, false}, Case{0.18, 0.017, true},
                        Case{0.18, 0.02, false}}) {
    const double z = kDepth_m - c.skew_m;
    const std::vector<Cylinder> far = {
        MakeCylinder({0, 0, kDepth_m}, {0.07, 0, kDepth_m}),
        MakeCylinder({0.07 + c.gap_m, 0, z}, {0.07 + c.gap_m, 0.2, z})};
    EXPECT_EQ(JoinTubes(far, nullptr, p, &st, test).size(), c.joined ? 1u : 2u)
        << c.gap_m << " m gap, " << c.skew_m << " m skew";
  }
  // Without the cap the fifth of the gap holds at 18 cm too.
  JoinEvidenceParams uncapped;
  uncapped.max_skew_cap_m = 0;
  const std::vector<Cylinder> far = {
      MakeCylinder({0, 0, kDepth_m}, {0.07, 0, kDepth_m}),
      MakeCylinder({0.25, 0, kDepth_m - 0.03}, {0.25, 0.2, kDepth_m - 0.03})};
  EXPECT_EQ(JoinTubes(far, nullptr, p, &st, MakeJoinTest(uncapped)).size(), 1u);
  // Off: no test at all.
  JoinEvidenceParams off;
  off.max_skew_m = 0;
  EXPECT_FALSE(MakeJoinTest(off));
}

// A grid of cells on the top strip of a cylinder (radius 12.5 mm, axis along x at kDepth_m),
// `arc_deg` wide around the direction towards the sensor, `length_m` long; exact points and
// normals, one cell every 1.25 mm along the axis and every degree around it.
OrganizedGrid SliverGrid(double arc_deg, double length_m, std::vector<int>* region) {
  OrganizedGrid g;
  g.width = static_cast<int>(arc_deg) + 1;
  g.height = static_cast<int>(length_m / 0.00125) + 1;
  const std::size_t n = static_cast<std::size_t>(g.width) * g.height;
  g.points.resize(n);
  g.normals.resize(n);
  g.curvature.assign(n, 0.0f);
  g.state.assign(n, CellState::kValid);
  region->clear();
  for (int r = 0; r < g.height; ++r) {
    for (int c = 0; c < g.width; ++c) {
      const double a = (c - 0.5 * arc_deg) * kPi / 180.0;
      const Vec3 normal(0, std::sin(a), -std::cos(a));  // towards the sensor at z = 0
      const Vec3 p = Vec3(r * 0.00125, 0, kDepth_m) + kRadius_m * normal;
      const int cell = r * g.width + c;
      g.points[cell] = p.cast<float>();
      g.normals[cell] = normal.cast<float>();
      region->push_back(cell);
    }
  }
  g.valid_cells = static_cast<int>(n);
  return g;
}

TEST(OrganizedCylinders, AShortSliverIsATubeButALongOneIsNot) {
  const OrganizedFitParams params;
  ASSERT_LT(params.sliver_arc_rad, params.min_arc_rad);
  // 30° of arc: under min_arc (40°), over sliver_arc (25°).
  std::vector<int> region;
  const OrganizedGrid short_sliver = SliverGrid(30, 0.05, &region);
  const auto fitted = FitRegionCylinders(short_sliver, region, params, 7);
  ASSERT_EQ(fitted.size(), 1u);
  EXPECT_NEAR(fitted[0].cylinder.length_m, 0.05, 0.002);  // to a cell or so
  // As long as a bin's edge: the full arc is required.
  const OrganizedGrid long_sliver = SliverGrid(30, 0.30, &region);
  EXPECT_TRUE(FitRegionCylinders(long_sliver, region, params, 7).empty());
  // With sliver_length_m = 0 the short one needs the full arc too.
  OrganizedFitParams strict = params;
  strict.sliver_length_m = 0;
  const OrganizedGrid again = SliverGrid(30, 0.05, &region);
  EXPECT_TRUE(FitRegionCylinders(again, region, strict, 7).empty());
}

}  // namespace
}  // namespace tangle
