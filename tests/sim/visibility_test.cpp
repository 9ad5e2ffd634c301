// The visibility pass: SensorSimulator::UnoccludedPixelCounts casts each tube alone
// over only the pixel blocks its capsules' screen-space boxes cover. Its counts must be
// exactly the measured pixels of each tube rendered on its own, whatever the culling skips:
// checked here against a full frame of a simulator holding that one tube, for a tangled pile
// with tubes reaching out of the image and rising steeply towards the camera, with and
// without projector shadows, with lens distortion (no culling) and an image that ends inside
// a 4 x 4 block; for tubes that shade themselves; and at every SIMD width of the kernels.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "tangle/scenes/capsule.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/random.h"
#include "tangle/sim/sensor.h"

namespace tangle {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadius_m = 0.0125;  // paper §3.1: 25 mm conduit

Pose LookingDown(double height_m) {
  Pose T = Pose::Identity();
  T.linear().col(0) = Vec3(1, 0, 0);
  T.linear().col(1) = Vec3(0, -1, 0);
  T.linear().col(2) = Vec3(0, 0, -1);
  T.translation() = Vec3(0, 0, height_m);
  return T;
}

// A floor so wide and low that nothing but the tubes can block a camera or projector ray
// towards a tube: a tube rendered alone in it is measured exactly where it would be with no
// bin at all.
Bin FloorOnly() {
  Bin bin;
  bin.length_m = 40.0;
  bin.width_m = 40.0;
  bin.height_m = 0.001;
  return bin;
}

TubeTruth Chain(int id, const std::vector<Vec3>& nodes) {
  TubeTruth t;
  t.id = id;
  t.geometry.radius_m = kRadius_m;
  t.geometry.nodes = nodes;
  for (int s = 0; s + 1 < static_cast<int>(nodes.size()); ++s) {
    t.geometry.segments.push_back({s, s + 1});
  }
  return t;
}

// Eight gently bent 50 cm chains of 2 cm segments crossing each other in layers, one tube
// rising from the floor to 0.3 m (towards the camera), one running out of the image.
GroundTruth Pile() {
  GroundTruth truth;
  truth.bin = FloorOnly();
  for (int k = 0; k < 8; ++k) {
    Rng rng(SubSeed(21, kSeedTubes, static_cast<std::uint64_t>(k)));
    Vec3 p(rng.Uniform(-0.12, 0.12), rng.Uniform(-0.08, 0.08), kRadius_m + (k % 4) * 0.02);
    double heading = rng.Uniform(0.0, 2.0 * kPi);
    std::vector<Vec3> nodes = {p};
    for (int s = 0; s < 25; ++s) {
      heading += rng.Uniform(-0.25, 0.25);
      p += 0.02 * Vec3(std::cos(heading), std::sin(heading), 0.0);
      p.z() = std::max(kRadius_m, p.z() + rng.Uniform(-0.004, 0.004));
      nodes.push_back(p);
    }
    truth.tubes.push_back(Chain(k, nodes));
  }
  truth.tubes.push_back(
      Chain(8, {Vec3(0.05, 0.02, kRadius_m), Vec3(0.1, 0.05, 0.15), Vec3(0.12, 0.06, 0.3)}));
  truth.tubes.push_back(
      Chain(9, {Vec3(0.1, -0.05, 0.03), Vec3(0.35, -0.1, 0.03), Vec3(0.6, -0.12, 0.03)}));
  return truth;
}

// Measured pixels of tube k rendered alone (noise off, so nothing random removes a pixel).
int AloneByFullFrame(const GroundTruth& pile, int k, const SensorSpec& sensor) {
  GroundTruth one;
  one.bin = pile.bin;
  one.tubes.push_back(pile.tubes[static_cast<std::size_t>(k)]);
  one.tubes[0].id = 0;
  SensorSimulator sim(one);
  sim.Commit();
  const Capture c = sim.Render(sensor, 1);
  int count = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    count += c.labels[i] == kLabelFirstTube && c.Measured(i) ? 1 : 0;
  }
  return count;
}

void ExpectCountsOfFullFrames(const SensorSpec& sensor, const char* what) {
  const GroundTruth pile = Pile();
  SensorSimulator sim(pile);
  sim.Commit();
  const std::vector<int> counts = sim.UnoccludedPixelCounts(sensor);
  ASSERT_EQ(counts.size(), pile.tubes.size());
  for (int k = 0; k < static_cast<int>(pile.tubes.size()); ++k) {
    EXPECT_GT(counts[static_cast<std::size_t>(k)], 1000) << what << ", tube " << k;
    EXPECT_EQ(counts[static_cast<std::size_t>(k)], AloneByFullFrame(pile, k, sensor))
        << what << ", tube " << k;
  }
}

SensorSpec Zivid() {
  SensorSpec s;  // the zivid-one-plus-l geometry: 1920 x 1200, f = 2730 px
  s.T_world_camera = LookingDown(0.85);
  s.T_camera_projector.translation() = Vec3(0.14, 0, 0);
  s.noise_enabled = false;
  return s;
}

TEST(SensorVisibility, AloneCountsEqualEachTubeRenderedAloneWithProjectorShadows) {
  ExpectCountsOfFullFrames(Zivid(), "zivid geometry, shadows");
}

TEST(SensorVisibility, AloneCountsEqualEachTubeRenderedAloneWithoutShadows) {
  SensorSpec s = Zivid();
  s.projector_shadowing = false;
  ExpectCountsOfFullFrames(s, "no shadows");
}

TEST(SensorVisibility, AloneCountsEqualEachTubeRenderedAloneWithDistortionAndOddSize) {
  SensorSpec s = Zivid();
  s.intrinsics.width = 1918;  // ends inside a 4 x 4 block on both axes
  s.intrinsics.height = 1198;
  ExpectCountsOfFullFrames(s, "1918 x 1198");
  // Barrel distortion: rays are no grid, every block is cast. A quarter-size image (the same
  // field of view) keeps the ten whole-image passes short.
  s.intrinsics.width = 480;
  s.intrinsics.height = 300;
  s.intrinsics.fx = s.intrinsics.fy = Zivid().intrinsics.fx / 4.0;
  s.intrinsics.cx = 239.5;
  s.intrinsics.cy = 149.5;
  s.intrinsics.k1 = -0.08;
  s.intrinsics.p1 = 0.002;
  ExpectCountsOfFullFrames(s, "distorted");
}

TEST(SensorVisibility, CountsFromTheFrameEqualTheCastCounts) {
  // UnoccludedPixelCounts(sensor, frame) takes blocks measured wholly on one tube from the
  // frame: with every noise part on (dropouts, flying pixels, outliers), without projector
  // shadows, and on an image ending inside a block, the counts are the cast ones.
  const GroundTruth pile = Pile();
  SensorSimulator sim(pile);
  sim.Commit();
  SensorSpec noisy = Zivid();
  noisy.noise_enabled = true;
  SensorSpec unshadowed = Zivid();
  unshadowed.projector_shadowing = false;
  SensorSpec odd = noisy;
  odd.intrinsics.width = 1918;
  odd.intrinsics.height = 1198;
  for (const SensorSpec& sensor : {noisy, unshadowed, odd}) {
    const Capture frame = sim.Render(sensor, 5);
    EXPECT_EQ(sim.UnoccludedPixelCounts(sensor, frame), sim.UnoccludedPixelCounts(sensor));
  }
  Capture wrong = sim.Render(noisy, 5);
  wrong.width = 10;
  EXPECT_THROW(sim.UnoccludedPixelCounts(noisy, wrong), InputError);
}

// Tubes that shade themselves from the projector: a hairpin whose upper arm (0.1 m up) lies
// where its shadow falls on the lower arm (the projector sits 0.14 m along +x: a point 0.1 m
// up casts its shadow ~19 mm towards -x), and a tree whose branch arches over its trunk.
GroundTruth SelfShading() {
  GroundTruth truth;
  truth.bin = FloorOnly();
  std::vector<Vec3> hairpin;
  for (int i = 0; i <= 10; ++i) hairpin.emplace_back(-0.019, -0.1 + 0.02 * i, kRadius_m);
  for (int i = 1; i <= 4; ++i) {  // the bend, up and over
    const double a = kPi * i / 4.0;
    hairpin.emplace_back(-0.019 + 0.019 * (1.0 - std::cos(a)) / 2.0, 0.1 + 0.03 * std::sin(a),
                         kRadius_m + 0.1 * (1.0 - std::cos(a)) / 2.0);
  }
  for (int i = 1; i <= 10; ++i) hairpin.emplace_back(0.0, 0.1 - 0.02 * i, kRadius_m + 0.1);
  truth.tubes.push_back(Chain(0, hairpin));
  TubeTruth tree = Chain(
      1, {Vec3(0.15, -0.1, kRadius_m), Vec3(0.15, -0.05, kRadius_m), Vec3(0.15, 0.0, kRadius_m),
          Vec3(0.15, 0.05, kRadius_m), Vec3(0.15, 0.1, kRadius_m)});
  // The branch leaves the trunk's middle node, rises and runs back over the trunk.
  const int middle = 2;
  const std::vector<Vec3> branch = {Vec3(0.15, -0.01, 0.05), Vec3(0.15, -0.04, 0.09),
                                    Vec3(0.15, -0.09, 0.09)};
  int previous = middle;
  for (const Vec3& p : branch) {
    tree.geometry.nodes.push_back(p);
    const int id = static_cast<int>(tree.geometry.nodes.size()) - 1;
    tree.geometry.segments.push_back({previous, id});
    previous = id;
  }
  truth.tubes.push_back(tree);
  return truth;
}

TEST(SensorVisibility, AloneCountsEqualFullFramesWhereATubeShadesItself) {
  const GroundTruth truth = SelfShading();
  SensorSimulator sim(truth);
  sim.Commit();
  SensorSpec lit = Zivid();
  lit.projector_shadowing = false;
  const std::vector<int> shaded = sim.UnoccludedPixelCounts(Zivid());
  const std::vector<int> unshaded = sim.UnoccludedPixelCounts(lit);
  for (int k = 0; k < 2; ++k) {
    const auto i = static_cast<std::size_t>(k);
    EXPECT_EQ(shaded[i], AloneByFullFrame(truth, k, Zivid())) << "tube " << k;
    EXPECT_EQ(unshaded[i], AloneByFullFrame(truth, k, lit)) << "tube " << k;
    // The shadow of the tube's own capsules is there to be counted: more pixels are lost to
    // the projector than a lone cylinder loses facing away from it (~10 % of its width at
    // this 9 degree baseline). Measured 2026-12-22: 0.64 (hairpin) and 0.81 (tree).
    EXPECT_LT(shaded[i], 0.85 * unshaded[i])
        << "tube " << k << ": " << shaded[i] << " / " << unshaded[i];
  }
}

TEST(SensorVisibility, CountsDoNotDependOnTheCpuKernels) {
  // The block kernel runs at the capsule kernels' width (AVX-512, AVX2 or the x86-64
  // baseline); pinned to the narrower ones it gives the same counts, shadows on and off.
  __builtin_cpu_init();
  std::vector<std::array<const char*, 2>> pins = {{"isa=sse4.2", "baseline"}};
  if (__builtin_cpu_supports("avx2")) pins.push_back({"isa=avx2", "avx2"});
  SensorSpec unshadowed = Zivid();
  unshadowed.projector_shadowing = false;
  for (const GroundTruth& truth : {Pile(), SelfShading()}) {
    SensorSimulator native(truth);
    native.Commit();
    for (const auto& pin : pins) {
      SensorSimulator pinned(truth, pin[0]);
      pinned.Commit();
      EXPECT_STREQ(pinned.KernelIsa(), pin[1]);
      for (const SensorSpec& sensor : {Zivid(), unshadowed}) {
        EXPECT_EQ(pinned.UnoccludedPixelCounts(sensor), native.UnoccludedPixelCounts(sensor))
            << pin[0] << " against " << native.KernelIsa();
      }
    }
  }
}

TEST(SensorAmodal, DepthIsTheFramesDepthWhereverTheTubeIsSeen) {
  // RenderAmodal casts the frame's rays with the frame's kernels at one tube alone: where the
  // frame sees tube k first, the amodal depth is the frame's exact depth to the bit; the
  // amodal silhouette holds every such pixel and more (the parts other tubes hide).
  const GroundTruth pile = Pile();
  SensorSimulator sim(pile);
  sim.Commit();
  const SensorSpec sensor = Zivid();
  const Capture frame = sim.Render(sensor, 1);
  const int w = frame.width, h = frame.height;
  for (int k = 0; k < sim.TubeCount(); ++k) {
    const AmodalDepth alone = sim.RenderAmodal(sensor, k, 0, 0, w, h);
    int seen = 0, amodal = 0;
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * w + u;
        amodal += alone.At(u, v) > 0.0f ? 1 : 0;
        if (frame.labels[i] != kLabelFirstTube + k) continue;
        ++seen;
        ASSERT_EQ(alone.At(u, v), frame.depth_exact_m[i])
            << "tube " << k << " at " << u << ", " << v;
      }
    }
    EXPECT_GT(seen, 1000) << "tube " << k;
    EXPECT_GE(amodal, seen) << "tube " << k;
  }
  EXPECT_THROW(sim.RenderAmodal(sensor, sim.TubeCount(), 0, 0, w, h), std::out_of_range);
}

// Over window [u_begin, u_end) x [v_begin, v_end), tube k's amodal depth is the nearest
// RayCapsuleEntry of each pixel's camera ray into the tube's capsules (the same functions, so
// the same bits) and 0 where there is none. Returns {hits, hits at u >= the image width}.
std::array<int, 2> ExpectScalarEntries(const GroundTruth& pile, int k, const SensorSpec& sensor,
                                       int u_begin, int v_begin, int u_end, int v_end) {
  SensorSimulator sim(pile);
  sim.Commit();
  const CameraIntrinsics& in = sensor.intrinsics;
  const TubeTruth& tube = pile.tubes[static_cast<std::size_t>(k)];
  const std::vector<Vec3> nodes = tube.NodesWorld();
  const AmodalDepth alone = sim.RenderAmodal(sensor, k, u_begin, v_begin, u_end, v_end);
  const Vec3 eye = sensor.T_world_camera.translation();
  const Mat3 R = sensor.T_world_camera.linear();
  std::array<int, 2> hits = {0, 0};
  for (int v = v_begin; v < v_end; ++v) {
    for (int u = u_begin; u < u_end; ++u) {
      const Vec3 ray = in.HasDistortion() ? PixelRay(in, u, v)
                                          : Vec3((u - in.cx) / in.fx, (v - in.cy) / in.fy, 1.0);
      const Vec3 d = R * ray;
      double t = std::numeric_limits<double>::infinity();
      for (const auto& s : tube.geometry.segments) {
        const Capsule c = CapsuleBetween(nodes[s[0]], nodes[s[1]]);
        t = std::min(t, RayCapsuleEntry(eye, d, c, tube.geometry.radius_m));
      }
      const float expected = std::isfinite(t) ? static_cast<float>(t) : 0.0f;
      EXPECT_EQ(alone.At(u, v), expected) << u << ", " << v;
      if (alone.At(u, v) != expected) return hits;
      hits[0] += expected > 0.0f ? 1 : 0;
      hits[1] += expected > 0.0f && u >= in.width ? 1 : 0;
    }
  }
  return hits;
}

TEST(SensorAmodal, BeyondTheImageItIsTheScalarCapsuleEntry) {
  // Tube 9 runs out of the image at +u: a window reaching 1000 px beyond the image's edge.
  const std::array<int, 2> hits =
      ExpectScalarEntries(Pile(), 9, Zivid(), 1200, 700, Zivid().intrinsics.width + 1000, 1100);
  EXPECT_GT(hits[0], 10000);
  EXPECT_GT(hits[1], 5000);
}

TEST(SensorAmodal, WithDistortionItIsTheScalarCapsuleEntryOfThePixelRays) {
  // Barrel distortion: no screen-box culling, every pixel of the window is cast through
  // PixelRay, as the frame's rays are.
  SensorSpec s = Zivid();
  s.intrinsics.k1 = -0.08;
  s.intrinsics.p1 = 0.002;
  const std::array<int, 2> hits = ExpectScalarEntries(Pile(), 9, s, 1200, 700, 2400, 1000);
  EXPECT_GT(hits[0], 10000);
}

}  // namespace
}  // namespace tangle
