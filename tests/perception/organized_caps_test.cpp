// Two things a pile shows the organized pipeline that a tube lying on the floor does not: the
// hemispherical end cap of a tube standing up (a short cylinder fits it in any direction, but
// its cells' axis points collapse to the sphere's centre), and a tube along the image's edge,
// whose joints' gaps lie just outside the view (the range image's margin covers them).
#include <gtest/gtest.h>

#include <cmath>

#include "support/half_zivid.h"
#include "tangle/perception/organized_pipeline.h"
#include "tangle/perception/organized_stages.h"
#include "tangle/perception/tube_joining.h"

namespace tangle {
namespace {

constexpr double kRadius_m = 0.0125;  // paper §3.1
constexpr double kDepth_m = 0.85;
constexpr double kSpacing_m = 0.00125;  // the grid's cell spacing at the paper's setup

// A grid of exact cells (points and outward normals) given by `surface(i, j, &p, &n)` on a
// (2 k + 1)^2 lattice, i, j in [-k, k]; cells the surface returns false for are left out.
template <class Surface>
OrganizedGrid LatticeGrid(int k, Surface surface, std::vector<int>* region) {
  OrganizedGrid g;
  g.width = g.height = 2 * k + 1;
  const std::size_t n = static_cast<std::size_t>(g.width) * g.height;
  g.points.assign(n, Vec3f::Zero());
  g.normals.assign(n, Vec3f::UnitZ());
  g.curvature.assign(n, 0.0f);
  g.state.assign(n, CellState::kEmpty);
  region->clear();
  for (int j = -k; j <= k; ++j) {
    for (int i = -k; i <= k; ++i) {
      Vec3 p, normal;
      if (!surface(i, j, &p, &normal)) continue;
      const int cell = (j + k) * g.width + (i + k);
      g.points[cell] = p.cast<float>();
      g.normals[cell] = normal.cast<float>();
      g.state[cell] = CellState::kValid;
      region->push_back(cell);
    }
  }
  g.valid_cells = static_cast<int>(region->size());
  return g;
}

TEST(OrganizedEndCaps, PiecesOnAHemisphereAreCapsAndOnAShortCylinderNot) {
  // The cap seen from above: the sphere of the tube's radius, up to 70° from its pole.
  const Vec3 centre(0, 0, kDepth_m);
  std::vector<int> cap_region;
  const OrganizedGrid cap = LatticeGrid(
      10,
      [&](int i, int j, Vec3* p, Vec3* n) {
        const double x = i * kSpacing_m, y = j * kSpacing_m;
        const double s2 = (x * x + y * y) / (kRadius_m * kRadius_m);
        if (s2 > std::pow(std::sin(70.0 * 3.14159265358979323846 / 180.0), 2)) return false;
        *n = Vec3(x / kRadius_m, y / kRadius_m, -std::sqrt(1.0 - s2));
        *p = centre + kRadius_m * *n;
        return true;
      },
      &cap_region);
  OrganizedFitParams params;
  const auto on_cap = FitRegionCylinders(cap, cap_region, params, 11);
  ASSERT_FALSE(on_cap.empty()) << "a short cylinder fits the cap within distance_m";
  for (const auto& oc : on_cap) {
    EXPECT_TRUE(oc.end_cap) << "length " << oc.cylinder.length_m;
  }
  // A 12.5 mm long piece of a tube along x, its upper 140° facing the sensor: as short as
  // the cap's pieces, but a cylinder.
  std::vector<int> short_region;
  const OrganizedGrid piece = LatticeGrid(
      5,
      [&](int i, int j, Vec3* p, Vec3* n) {
        const double y = j * 0.002;
        if (std::abs(y) > kRadius_m * std::sin(70.0 * 3.14159265358979323846 / 180.0)) {
          return false;
        }
        *n = Vec3(0, y / kRadius_m, -std::sqrt(1.0 - y * y / (kRadius_m * kRadius_m)));
        *p = Vec3(i * kSpacing_m, 0, kDepth_m) + kRadius_m * *n;
        return true;
      },
      &short_region);
  params.min_inliers = 20;
  params.min_points = 20;
  const auto on_piece = FitRegionCylinders(piece, short_region, params, 12);
  ASSERT_EQ(on_piece.size(), 1u);
  EXPECT_FALSE(on_piece[0].end_cap);
  // Off: nothing is marked.
  params = OrganizedFitParams{};
  params.reject_end_caps = false;
  for (const auto& oc : FitRegionCylinders(cap, cap_region, params, 11)) {
    EXPECT_FALSE(oc.end_cap);
  }
}

TEST(OrganizedJoiningRangeImage, AGapJustOutsideTheViewIsCoveredNotSeenEmpty) {
  const AnalyticScene scene = test::HalfZividScene(31);
  const Cloud cloud = RenderAnalyticCloud(scene);  // the floor alone, 0.85 m away
  const OrganizedParams p = test::HalfParams();
  const OrganizedGrid grid = BuildGrid(cloud, p.grid);
  ASSERT_TRUE(grid.projection.fitted);
  // Two axis points 0.84 m away (a tube's centreline over the floor), 5 mm beyond the
  // image's left edge: x / z = (0 - cx) / fx at the edge.
  const double z = 0.84;
  const double x_edge = (0.0 - scene.intrinsics.cx) / scene.intrinsics.fx * z;
  const Vec3 a(x_edge - 0.005, -0.02, z), b(x_edge - 0.005, 0.02, z);
  const double radius = p.joining.paper.visibility_radius_m;
  EXPECT_TRUE(GapIsCovered(JoiningRangeImage(cloud, grid, true), a, b, radius));
  EXPECT_FALSE(GapIsCovered(JoiningRangeImage(cloud, grid, false), a, b, radius));
  // Inside the view the floor behind the gap still shows it empty.
  const Vec3 c(0.0, -0.02, z), d(0.0, 0.02, z);
  EXPECT_FALSE(GapIsCovered(JoiningRangeImage(cloud, grid, true), c, d, radius));
}

}  // namespace
}  // namespace tangle
