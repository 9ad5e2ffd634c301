// Tests of the Embree structured-light sensor: analytic geometry, projector shadows,
// re-projection, determinism, bad input, visibility (noise statistics: sensor_noise_test.cpp).
#include "tangle/sim/sensor.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "sensor_test_util.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/geometry.h"

namespace tangle {
namespace {

using namespace sensor_test;

TEST(SensorAnalytic, PlaneRendersToItsDistanceEverywhere) {
  for (double height : {0.85, 1.2}) {
    GroundTruth truth;
    truth.bin = HugeFlatBin();
    const SensorSpec sensor = IdealSensor(height);
    const Capture c = RenderScene(truth, sensor, 1);
    ASSERT_EQ(c.width, 1920);
    ASSERT_EQ(c.height, 1200);
    double max_error = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
      ASSERT_EQ(c.labels[i], kLabelBin) << "pixel " << i;
      ASSERT_TRUE(c.Measured(i)) << "pixel " << i;
      max_error = std::max(max_error, std::abs(c.depth_exact_m[i] - height));
      max_error = std::max(max_error, std::abs(c.depth_m[i] - height));
      max_error = std::max(max_error, std::abs(c.points[i].z() - height));
    }
    EXPECT_LE(max_error, kPlaneDepthTol_m) << "camera height " << height;
  }
}

TEST(SensorAnalytic, TubesMatchTheirCapsulesAnalytically) {
  GroundTruth truth;
  truth.bin = HugeFlatBin();
  const double r = 0.0125;
  // A straight horizontal tube, a bent chain placed by a rotated pose, and a tree (a node of
  // degree three) so joints and end caps are all exercised.
  truth.tubes.push_back(StraightTube(0, Vec3(-0.15, -0.08, 0.03), Vec3(0.1, -0.1, 0.03)));
  Pose T = Pose::Identity();
  T.linear() = Eigen::AngleAxisd(0.4, Vec3(0.3, 0.2, 1).normalized()).toRotationMatrix();
  T.translation() = Vec3(0.02, 0.05, 0.06);
  truth.tubes.push_back(MakeTube(1, r,
                                 {Vec3(-0.12, 0, 0), Vec3(-0.05, 0.02, 0.01), Vec3(0.0, 0.0, 0.03),
                                  Vec3(0.06, 0.03, 0.02), Vec3(0.1, 0.08, 0.0)},
                                 {{0, 1}, {1, 2}, {2, 3}, {3, 4}}, T));
  truth.tubes.push_back(MakeTube(
      2, 0.01,
      {Vec3(0.12, -0.05, 0.1), Vec3(0.16, 0.0, 0.1), Vec3(0.2, 0.04, 0.09), Vec3(0.12, 0.06, 0.12)},
      {{0, 1}, {1, 2}, {1, 3}}));
  // Segments much shorter than the radius (0.5 mm: rendered as end spheres; 2 mm: a curve),
  // as a finely discretised bend produces.
  truth.tubes.push_back(MakeTube(3, r,
                                 {Vec3(-0.1, 0.12, 0.05), Vec3(-0.0995, 0.12, 0.05),
                                  Vec3(-0.0975, 0.1205, 0.0502), Vec3(0.0, 0.13, 0.06)},
                                 {{0, 1}, {1, 2}, {2, 3}}));
  // Physics leaves up to 1 mm of interpenetration (DESIGN §5): a tube sunk 1 mm into the
  // floor, and one sunk 2 mm into tube 0 where it crosses it.
  truth.tubes.push_back(StraightTube(4, Vec3(0.05, 0.15, r - 0.001), Vec3(0.25, 0.1, r - 0.001)));
  truth.tubes.push_back(StraightTube(5, Vec3(-0.05, -0.16, 0.03 + 2 * r - 0.002),
                                     Vec3(-0.02, -0.02, 0.03 + 2 * r - 0.002)));
  const double floor_depth = 0.85;  // the floor z = 0 seen straight down from 0.85 m
  const SensorSpec sensor = IdealSensor(floor_depth);
  const Capture c = RenderScene(truth, sensor, 1);

  struct Cap {
    Vec3 a, b;
    double r;
    int tube;
  };
  std::vector<Cap> capsules;
  for (const TubeTruth& t : truth.tubes) {
    const std::vector<Vec3> nodes = t.NodesWorld();
    for (const auto& s : t.geometry.segments) {
      capsules.push_back({nodes[s[0]], nodes[s[1]], t.geometry.radius_m, t.id});
    }
  }
  double max_error = 0;
  int compared = 0, silhouette_flips = 0;
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * c.width + u;
      const WorldRay ray = RayOf(sensor, u, v);
      double t_best = std::numeric_limits<double>::infinity();
      int tube = -1;
      double nearest_surface = std::numeric_limits<double>::infinity();
      for (const Cap& cap : capsules) {
        const double t = RayCapsule(ray.origin, ray.dir, cap.a, cap.b, cap.r);
        if (t < t_best) {
          t_best = t;
          tube = cap.tube;
        }
        const double gap =
            SegmentSegmentDistance(ray.origin, ray.origin + 2.0 * ray.dir, cap.a, cap.b) - cap.r;
        nearest_surface = std::min(nearest_surface, std::abs(gap));
      }
      // Where a tube dips into the floor, the floor hides it; along that curve the depths tie.
      nearest_surface = std::min(nearest_surface, std::abs(t_best - floor_depth));
      if (t_best > floor_depth) tube = -1;
      const bool rendered_tube = c.labels[i] >= kLabelFirstTube;
      if ((tube >= 0) != rendered_tube || (tube >= 0 && c.labels[i] != kLabelFirstTube + tube)) {
        // Only rays that graze a surface, or hit two tubes at the same depth, may disagree.
        ++silhouette_flips;
        EXPECT_LT(nearest_surface, kSilhouetteBand_m) << "pixel (" << u << ", " << v << ")";
        continue;
      }
      // Right at the silhouette depth is ill-conditioned (dz/dx -> inf): float rounding of the
      // ray direction alone moves it by more than the tolerance. Compare the rest.
      if (tube < 0 || nearest_surface < kSilhouetteBand_m) continue;
      ++compared;
      max_error = std::max(max_error, std::abs(c.depth_exact_m[i] - t_best));
    }
  }
  EXPECT_GT(compared, 50000);  // the tubes cover tens of thousands of pixels
  EXPECT_LE(max_error, kCapsuleDepthTol_m);
  char error_text[32];
  std::snprintf(error_text, sizeof error_text, "%.3e", max_error);
  RecordProperty("max_capsule_depth_error_m", error_text);
  RecordProperty("silhouette_flips", silhouette_flips);
}

TEST(SensorAnalytic, SphereHasTheRightSilhouetteAndDepthProfile) {
  // A capsule with a 10 µm axis is a sphere to within 10 µm.
  const double r = 0.02, z_centre = 0.1, height = 0.85;
  GroundTruth truth;
  truth.bin = HugeFlatBin();
  truth.tubes.push_back(StraightTube(0, Vec3(0, -5e-6, z_centre), Vec3(0, 5e-6, z_centre), r));
  const SensorSpec sensor = IdealSensor(height);
  const Capture c = RenderScene(truth, sensor, 1);
  const double D = height - z_centre;
  // Silhouette of a sphere on the optical axis: a circle of radius f r / sqrt(D² - r²).
  const double radius_px = sensor.intrinsics.fx * r / std::sqrt(D * D - r * r);
  int pixels = 0;
  double max_error = 0;
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * c.width + u;
      if (c.labels[i] != kLabelFirstTube) continue;
      ++pixels;
      // Depth along this pixel's ray of the rendered capsule (a sphere but for its 10 µm axis,
      // which still matters right at the silhouette where depth changes steeply).
      const WorldRay ray = RayOf(sensor, u, v);
      const double t =
          RayCapsule(ray.origin, ray.dir, Vec3(0, -5e-6, z_centre), Vec3(0, 5e-6, z_centre), r);
      if (std::isfinite(t)) max_error = std::max(max_error, std::abs(c.depth_exact_m[i] - t));
    }
  }
  // Pixel count of a digitised disc: area ± about one pixel per unit of circumference.
  const double area = kPi * radius_px * radius_px;
  EXPECT_NEAR(pixels, area, 2 * kPi * radius_px * 0.1) << "radius " << radius_px << " px";
  EXPECT_LE(max_error, kCapsuleDepthTol_m);
  const std::size_t centre = 600 * 1920 + 960;  // 0.5 px beside the axis
  EXPECT_NEAR(c.depth_exact_m[centre], D - r, 1e-5);
}

// 2D triangulation in the plane y = 0 for a tube along world y resting on the floor: the
// floor hidden from the projector is between the floor crossings of the two tangents from the
// projector to the tube's circle; the camera sees that interval minus what the tube hides
// from the camera (the same construction from the camera centre).
void TangentFloorInterval(double px, double pz, double cx, double cz, double r, double* lo,
                          double* hi) {
  const double dx = cx - px, dz = cz - pz;
  const double d = std::hypot(dx, dz);
  const double base = std::atan2(dz, dx);
  const double half = std::asin(r / d);
  double xs[2];
  for (int k = 0; k < 2; ++k) {
    const double a = base + (k ? half : -half);
    xs[k] = px + std::cos(a) * (-pz / std::sin(a));  // where the tangent meets z = 0
  }
  *lo = std::min(xs[0], xs[1]);
  *hi = std::max(xs[0], xs[1]);
}

TEST(SensorAnalytic, TubeOnTheFloorCastsTheTriangulatedProjectorShadow) {
  const double height = 0.85, baseline = 0.14;
  for (double r : {0.0125, 0.04})
    for (double x_tube : {-0.1, 0.0, 0.12}) {
      GroundTruth truth;
      truth.bin = HugeFlatBin();
      truth.tubes.push_back(StraightTube(0, Vec3(x_tube, -0.3, r), Vec3(x_tube, 0.3, r), r));
      SensorSpec sensor = ZividSensor(height);
      sensor.noise_enabled = false;
      const Capture c = RenderScene(truth, sensor, 1);
      double shadow_lo, shadow_hi, hidden_lo, hidden_hi;
      TangentFloorInterval(baseline, height, x_tube, r, r, &shadow_lo, &shadow_hi);
      TangentFloorInterval(0.0, height, x_tube, r, r, &hidden_lo, &hidden_hi);
      const double overlap =
          std::max(0.0, std::min(shadow_hi, hidden_hi) - std::max(shadow_lo, hidden_lo));
      const double visible_shadow_m = (shadow_hi - shadow_lo) - overlap;
      const double expected_px = visible_shadow_m * sensor.intrinsics.fx / height;
      for (int v : {300, 599, 900}) {
        int shadow_px = 0;
        for (int u = 0; u < c.width; ++u) {
          const std::size_t i = static_cast<std::size_t>(v) * c.width + u;
          if (c.labels[i] == kLabelBin && !c.Measured(i)) ++shadow_px;
        }
        // Each end of the hole is digitised to the nearest pixel centre: ±1 px in all.
        EXPECT_NEAR(shadow_px, expected_px, 1.0)
            << "tube of radius " << r << " at x = " << x_tube << ", row " << v;
        EXPECT_GT(shadow_px, 5);
      }
    }
}

TEST(SensorAnalytic, OrganizedCloudReprojectsToItsOwnPixels) {
  GroundTruth truth;
  truth.bin = Bin();  // the paper's bin
  truth.tubes.push_back(StraightTube(0, Vec3(-0.2, -0.1, 0.0125), Vec3(0.2, 0.1, 0.0125)));
  truth.tubes.push_back(StraightTube(1, Vec3(-0.1, 0.12, 0.04), Vec3(0.15, -0.12, 0.03)));
  SensorSpec sensor = ZividSensor(0.85);  // every noise part on
  sensor.noise.quantization_m = 1e-4;
  sensor.intrinsics.k1 = -0.12;
  sensor.intrinsics.k2 = 0.05;
  sensor.intrinsics.p1 = 8e-4;
  sensor.intrinsics.p2 = -5e-4;
  sensor.intrinsics.k3 = 0.01;
  const CameraIntrinsics& in = sensor.intrinsics;
  const Capture c = RenderScene(truth, sensor, 7);
  int measured = 0;
  double worst = 0;
  for (int v = 0; v < c.height; ++v) {
    for (int u = 0; u < c.width; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * c.width + u;
      if (!c.Measured(i)) continue;
      ++measured;
      // Forward Brown-Conrady projection, written out here independently of the library.
      const double x = c.points[i].x() / c.points[i].z(), y = c.points[i].y() / c.points[i].z();
      const double r2 = x * x + y * y;
      const double radial = 1 + in.k1 * r2 + in.k2 * r2 * r2 + in.k3 * r2 * r2 * r2;
      const double xd = x * radial + 2 * in.p1 * x * y + in.p2 * (r2 + 2 * x * x);
      const double yd = y * radial + in.p1 * (r2 + 2 * y * y) + 2 * in.p2 * x * y;
      worst = std::max(worst, std::abs(in.cx + in.fx * xd - u));
      worst = std::max(worst, std::abs(in.cy + in.fy * yd - v));
      ASSERT_FLOAT_EQ(c.points[i].z(), c.depth_m[i]);
    }
  }
  EXPECT_GT(measured, c.width * c.height / 2);
  EXPECT_LE(worst, kReprojectionTol_px);
}

TEST(SensorDeterminism, OneAndTwoThreadsGiveByteIdenticalFrames) {
  const GroundTruth truth = ThreeTubeScene();
  SensorSimulator sim(truth);
  sim.Commit();
  const SensorSpec sensor = ZividSensor(0.85);
  Capture one, two;
  tbb::task_arena arena_one(1), arena_two(2);
  arena_one.execute([&] { one = sim.Render(sensor, 99); });
  arena_two.execute([&] { two = sim.Render(sensor, 99); });
  ASSERT_EQ(one.size(), two.size());
  EXPECT_EQ(std::memcmp(one.points.data(), two.points.data(), one.size() * sizeof(Vec3f)), 0);
  EXPECT_EQ(std::memcmp(one.depth_m.data(), two.depth_m.data(), one.size() * sizeof(float)), 0);
  EXPECT_EQ(
      std::memcmp(one.depth_exact_m.data(), two.depth_exact_m.data(), one.size() * sizeof(float)),
      0);
  EXPECT_EQ(one.labels, two.labels);
  EXPECT_EQ(one.gray, two.gray);
}

TEST(SensorDeterminism, AReusedCaptureGivesTheFrameOfAFreshOne) {
  // Datasets render each scene into the buffers of an earlier one (GenerateScene's recycled
  // capture): every pixel must be written, whatever the buffers held.
  const GroundTruth truth = ThreeTubeScene();
  SensorSimulator sim(truth);
  sim.Commit();
  const SensorSpec sensor = ZividSensor(0.85);
  const Capture fresh = sim.Render(sensor, 5);
  Capture reused = sim.Render(ZividSensor(0.6), 6);  // another frame of the same size
  std::memset(reused.points.data(), 0x7f, reused.size() * sizeof(Vec3f));
  std::memset(reused.depth_m.data(), 0x55, reused.size() * sizeof(float));
  std::memset(reused.depth_exact_m.data(), 0x33, reused.size() * sizeof(float));
  std::fill(reused.labels.begin(), reused.labels.end(), std::uint16_t{0xBEEF});
  std::fill(reused.gray.begin(), reused.gray.end(), std::uint8_t{0xAA});
  const std::uint16_t* labels_before = reused.labels.data();
  sim.Render(sensor, 5, &reused);
  EXPECT_EQ(reused.labels.data(), labels_before);  // the buffers were reused, not replaced
  ASSERT_EQ(fresh.size(), reused.size());
  EXPECT_EQ(std::memcmp(fresh.points.data(), reused.points.data(), fresh.size() * sizeof(Vec3f)),
            0);
  EXPECT_EQ(std::memcmp(fresh.depth_m.data(), reused.depth_m.data(), fresh.size() * sizeof(float)),
            0);
  EXPECT_EQ(std::memcmp(fresh.depth_exact_m.data(), reused.depth_exact_m.data(),
                        fresh.size() * sizeof(float)),
            0);
  EXPECT_EQ(fresh.labels, reused.labels);
  EXPECT_EQ(fresh.gray, reused.gray);
}

TEST(SensorDeterminism, FramesDoNotDependOnTheCpuKernels) {
  // Embree picks SSE, AVX2 or AVX-512 kernels by CPU, and so do tangle's ray-capsule kernels
  // (8, 4 or 2 rays per instruction); a dataset sharded over a cluster of mixed CPUs must
  // still be the same bytes. Here both are pinned to SSE4.2 (tangle: its x86-64 baseline) and
  // to AVX2 and compared with what this CPU picks. Tubes, bin walls and floor, projector
  // shadows and noise are all in this frame.
  const GroundTruth truth = ThreeTubeScene();
  SensorSimulator native(truth);
  native.Commit();
  std::vector<std::unique_ptr<SensorSimulator>> pins;
  pins.push_back(std::make_unique<SensorSimulator>(truth, "isa=sse4.2"));
  EXPECT_STREQ(pins.back()->KernelIsa(), "baseline");
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx2")) {  // Embree refuses a pin the CPU cannot run
    pins.push_back(std::make_unique<SensorSimulator>(truth, "isa=avx2"));
    EXPECT_STREQ(pins.back()->KernelIsa(), "avx2");
  }
  std::printf("tangle kernels: native %s, compared with %zu pinned\n", native.KernelIsa(),
              pins.size());
  const SensorSpec sensor = ZividSensor(0.85);
  const Capture a = native.Render(sensor, 7);
  for (const auto& pinned : pins) {
    pinned->Commit();
    const Capture b = pinned->Render(sensor, 7);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(std::memcmp(a.points.data(), b.points.data(), a.size() * sizeof(Vec3f)), 0);
    EXPECT_EQ(std::memcmp(a.depth_m.data(), b.depth_m.data(), a.size() * sizeof(float)), 0);
    EXPECT_EQ(std::memcmp(a.depth_exact_m.data(), b.depth_exact_m.data(), a.size() * sizeof(float)),
              0);
    EXPECT_EQ(a.labels, b.labels);
    EXPECT_EQ(a.gray, b.gray);
    EXPECT_EQ(native.UnoccludedPixelCounts(sensor), pinned->UnoccludedPixelCounts(sensor));
  }
}

TEST(SensorInput, RejectsBadIntrinsicsAndPoses) {
  GroundTruth truth;
  truth.bin = Bin();
  SensorSimulator sim(truth);
  EXPECT_THROW(sim.Render(ZividSensor(0.85), 1), std::logic_error);  // before Commit()
  sim.Commit();
  SensorSpec s = ZividSensor(0.85);
  s.intrinsics.fx = 0.0;
  EXPECT_THROW(sim.Render(s, 1), InputError);
  s = ZividSensor(0.85);
  s.intrinsics.width = 0;
  EXPECT_THROW(sim.Render(s, 1), InputError);
  s = ZividSensor(0.85);
  s.intrinsics.height = 16385;
  EXPECT_THROW(sim.Render(s, 1), InputError);
  // Looking up, away from the bin.
  s = ZividSensor(0.85);
  s.T_world_camera.linear() = Mat3::Identity();  // camera z = world +z
  try {
    sim.Render(s, 1);
    FAIL() << "a camera looking away from the bin was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("T_world_camera"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not see the bin"), std::string::npos);
  }
  // Looking down, but 5 m beside the bin.
  s = ZividSensor(0.85);
  s.T_world_camera.translation() = Vec3(5.0, 0.0, 0.85);
  EXPECT_THROW(ValidateSensorPose(s, truth.bin), InputError);
  EXPECT_NO_THROW(ValidateSensorPose(ZividSensor(0.85), truth.bin));
}

TEST(SensorVisibility, CrossingTubesGiveFractionsAndSections) {
  // Tube 1 lies across the middle of tube 0: tube 0 is seen in two sections.
  GroundTruth truth;
  truth.bin = Bin();
  truth.tubes.push_back(StraightTube(0, Vec3(-0.2, 0.0, 0.0125), Vec3(0.2, 0.0, 0.0125)));
  truth.tubes.push_back(StraightTube(1, Vec3(0.0, -0.15, 0.0375), Vec3(0.0, 0.15, 0.0375)));
  SensorSimulator sim(truth);
  sim.Commit();
  const SensorSpec ideal = IdealSensor(0.85);
  const Capture c = sim.Render(ideal, 1);
  ComputeVisibility(c, sim, ideal, &truth);
  EXPECT_DOUBLE_EQ(truth.tubes[1].visible_fraction, 1.0);  // on top, exact sensor
  ASSERT_EQ(truth.tubes[1].visible_sections.size(), 1u);
  EXPECT_EQ(truth.tubes[1].visible_sections[0].pixel_count, truth.tubes[1].visible_pixels);
  EXPECT_LT(truth.tubes[0].visible_fraction, 0.95);
  EXPECT_GT(truth.tubes[0].visible_fraction, 0.7);
  ASSERT_EQ(truth.tubes[0].visible_sections.size(), 2u);
  const VisibleSection& left = truth.tubes[0].visible_sections[0];
  const VisibleSection& right = truth.tubes[0].visible_sections[1];
  EXPECT_TRUE(left.max_u < right.min_u || right.max_u < left.min_u);
  // The columns between the two sections are tube 1's silhouette: a cylinder of radius r
  // with its axis d = 0.8125 m from the camera spans 2 f r / sqrt(d^2 - r^2) = 84.0 px.
  // Pixel centres put the count within one column of it either way.
  const int gap_px = std::max(left.min_u, right.min_u) - std::min(left.max_u, right.max_u) - 1;
  const double d = 0.85 - 0.0375, r = 0.0125;
  const double silhouette_px = 2.0 * ideal.intrinsics.fx * r / std::sqrt(d * d - r * r);
  EXPECT_NEAR(gap_px, silhouette_px, 1.0);
  int labelled = 0;
  for (std::size_t i = 0; i < c.size(); ++i) labelled += c.labels[i] == kLabelFirstTube;
  EXPECT_EQ(truth.tubes[0].visible_pixels, labelled);

  // With the Zivid's projector the tubes shadow each other and themselves: less is visible.
  const SensorSpec zivid = ZividSensor(0.85);
  const Capture z = sim.Render(zivid, 3);
  GroundTruth zivid_truth = truth;
  ComputeVisibility(z, sim, zivid, &zivid_truth);
  EXPECT_LT(zivid_truth.tubes[0].visible_pixels, truth.tubes[0].visible_pixels);
  EXPECT_GT(zivid_truth.tubes[1].visible_fraction, 0.9);  // only random dropouts
  EXPECT_LE(zivid_truth.tubes[1].visible_fraction, 1.0);

  Capture wrong = c;
  wrong.width = 10;
  EXPECT_THROW(ComputeVisibility(wrong, sim, ideal, &truth), InputError);
}

TEST(SensorVisibility, ALoneTubeCutByTheImageEdgeIsWhollyVisible) {
  // Packets are 4 x 4 pixel blocks; this image ends inside a block on both axes, and the lone
  // tube runs out of the image across the bottom edge. Lanes beyond the edge must cast
  // nothing, even where Embree ignores the packet's valid mask (CPUs without 16-wide
  // packets): then the tube's measured pixels are exactly its pixels rendered alone.
  GroundTruth truth;
  truth.bin = HugeFlatBin();
  truth.tubes.push_back(StraightTube(0, Vec3(0.15, -0.1, 0.0125), Vec3(0.45, -0.3, 0.0125)));
  SensorSimulator sim(truth);
  sim.Commit();
  SensorSpec ideal = IdealSensor(0.85);
  ideal.intrinsics.width = 1918;
  ideal.intrinsics.height = 1198;
  const Capture c = sim.Render(ideal, 1);
  ComputeVisibility(c, sim, ideal, &truth);
  int bottom_row = 0;
  for (int u = 0; u < c.width; ++u) {
    bottom_row += c.labels[static_cast<std::size_t>(c.height - 1) * c.width + u] == kLabelFirstTube;
  }
  EXPECT_GT(bottom_row, 0) << "the tube should leave the image";
  EXPECT_GT(truth.tubes[0].visible_pixels, 10000);
  EXPECT_DOUBLE_EQ(truth.tubes[0].visible_fraction, 1.0);
}

TEST(SensorCamera, PixelRayInvertsTheDistortion) {
  CameraIntrinsics in;
  in.k1 = -0.2;
  in.k2 = 0.08;
  in.p1 = 1e-3;
  in.p2 = -7e-4;
  in.k3 = -0.01;
  for (double u : {0.0, 100.0, 959.5, 1919.0}) {
    for (double v : {0.0, 599.5, 1199.0}) {
      const Vec3 ray = PixelRay(in, u, v);
      EXPECT_DOUBLE_EQ(ray.z(), 1.0);
      double pu = 0, pv = 0;
      ASSERT_TRUE(ProjectToPixel(in, 0.9 * ray, &pu, &pv));
      EXPECT_NEAR(pu, u, 1e-6);
      EXPECT_NEAR(pv, v, 1e-6);
    }
  }
  EXPECT_FALSE(ProjectToPixel(in, Vec3(0, 0, -1), nullptr, nullptr));
}

}  // namespace
}  // namespace tangle
