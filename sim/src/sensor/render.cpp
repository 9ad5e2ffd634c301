#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <vector>

#include "sensor/capsules.h"
#include "sensor/flying_pixels.h"
#include "sensor/frame.h"
#include "sensor/huge_pages.h"
#include "sensor/impl.h"
#include "sensor/noise.h"
#include "sensor/noise_kernels.h"
#include "sensor/packets.h"
#include "sensor/shading.h"
#include "tangle/sim/sensor.h"

namespace tangle {

using namespace sensor_internal;

namespace {

// Camera rays of block (bx, by) against the whole scene (tubes, then the bin as geometry
// bin_geometry), then the projector occlusion rays of their hits.
void CastBlock(RTCScene scene, unsigned bin_geometry, const std::vector<const TubeCapsules*>& tubes,
               const FrameSetup& f, int bx, int by, CameraPacket* camera_packet,
               ShadowPacket* shadow_packet, BlockResult* out) {
  CameraPacket& camera = *camera_packet;
  ShadowPacket& shadow = *shadow_packet;
  camera.Aim(f, bx, by, out);
  rtcIntersect16(camera.valid, scene, &camera.context.base, &camera.rh);
  ShadedLanes s;
  bool hit[kLanes];
  for (int lane = 0; lane < kLanes; ++lane) {
    const unsigned g = camera.context.best_geometry[lane];
    hit[lane] = camera.valid[lane] && g != RTC_INVALID_GEOMETRY_ID;
    const Vec3& d = camera.dir_world[lane];
    if (!hit[lane]) {  // shaded below like the others, the result unused
      s.Set(lane, d, 1.0, Vec3::UnitZ());
      continue;
    }
    const double t = camera.context.best_t[lane];
    Vec3 n = Vec3::Zero();
    if (g == bin_geometry) {
      const int face = camera.context.best_face[lane];
      n[std::abs(face) - 1] = face > 0 ? 1.0 : -1.0;
      out->label[lane] = kLabelBin;
    } else {
      n = CapsuleNormal(tubes[g]->segments[camera.context.best_primitive[lane]],
                        f.camera_world + t * d);
      out->label[lane] = static_cast<std::uint16_t>(kLabelFirstTube + g);
    }
    s.Set(lane, d, t, n);
  }
  s.Shade(f, kLanes);
  alignas(64) std::int32_t lit[kLanes];  // lit until the projector ray says not
  alignas(64) unsigned start_geometry[kLanes], start_segment[kLanes];
  for (int lane = 0; lane < kLanes; ++lane) {
    lit[lane] = 0;
    start_geometry[lane] = start_segment[lane] = RTC_INVALID_GEOMETRY_ID;
    if (!hit[lane]) continue;
    out->depth[lane] = static_cast<float>(s.t[lane]);  // the camera-frame ray has z = 1
    out->cos_camera[lane] = static_cast<float>(s.cos_camera[lane]);
    out->cos_projector[lane] = static_cast<float>(s.cos_projector[lane]);
    // Without projector shadowing the projector is treated as co-located with the camera.
    out->light_distance[lane] = static_cast<float>(
        f.projector_shadowing ? s.distance[lane] : s.t[lane] * camera.dir_world[lane].norm());
    out->state[lane] = static_cast<std::uint8_t>(s.state[lane]);  // exact: a small integer
    lit[lane] = s.state[lane] == kLit;
    const unsigned g = camera.context.best_geometry[lane];
    if (g != bin_geometry) {
      start_geometry[lane] = g;
      start_segment[lane] = camera.context.best_primitive[lane];
    }
  }
  if (f.projector_shadowing) shadow.SetAll(f, s, lit, start_geometry, start_segment);
  out->shadow_rays += shadow.count;
  bool occluded[kLanes];
  shadow.Cast(scene, occluded);
  for (int lane = 0; lane < kLanes; ++lane) {
    if (occluded[lane]) out->state[lane] = kShadowed;
  }
}

// Pass 1's pixels of one cast block: every pixel of the block written into `capture` and
// `state`, with the noise parts that need only the pixel itself (NoiseLanes, all lit pixels of
// the block at once). With flying pixels on, a lit pixel's depth_m holds its additive noise
// offset until pass 2.
void StoreBlock(const BlockResult& block, const NoiseParams& noise, const NoiseSetup& ns,
                NoiseFunction noise_kernel, Capture* out, std::uint8_t* state,
                FrameCounts* counts) {
  Capture& capture = *out;
  FrameCounts& c = *counts;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Vec3f missing(nan, nan, nan);
  NoiseLanes lanes;
  std::int64_t lit = 0;
  for (int lane = 0; lane < kLanes; ++lane) {
    const int pixel = block.pixel[lane];
    const bool on = pixel >= 0 && block.label[lane] != kLabelNothing && block.state[lane] == kLit;
    lanes.lit[lane] = on ? 1 : 0;
    lit += lanes.lit[lane];
    lanes.pixel[lane] = static_cast<std::uint64_t>(pixel >= 0 ? pixel : 0);
    lanes.z_exact[lane] = block.depth[lane];
    lanes.cos_camera[lane] = block.cos_camera[lane];
    lanes.cos_projector[lane] = block.cos_projector[lane];
    lanes.light_distance[lane] = block.light_distance[lane];
    lanes.albedo[lane] = block.label[lane] == kLabelBin ? kAlbedoBin : kAlbedoTube;
  }
  if (lit != 0) noise_kernel(&lanes, noise, ns);
  for (int lane = 0; lane < kLanes; ++lane) {
    const int pixel = block.pixel[lane];
    if (pixel < 0) continue;
    const auto i = static_cast<std::size_t>(pixel);
    capture.points[i] = missing;
    capture.depth_m[i] = 0.0f;
    capture.gray[i] = 0;
    std::uint8_t st = block.state[lane];
    if (block.label[lane] == kLabelNothing) {
      capture.depth_exact_m[i] = 0.0f;
      capture.labels[i] = kLabelNothing;
      state[i] = kMiss;
      continue;
    }
    ++c.hits;
    const float z_exact = block.depth[lane];
    capture.depth_exact_m[i] = z_exact;
    capture.labels[i] = block.label[lane];
    if (st == kShadowed) ++c.shadowed;
    if (st == kOutOfRange) ++c.out_of_range;
    if (st == kLit) {
      const double offset = lanes.offset[lane];
      if (lanes.dropped[lane]) {
        st = kDropped;
        ++c.dropped;
      } else if (ns.flying) {
        c.outliers += lanes.outlier[lane];
        capture.depth_m[i] = static_cast<float>(offset);
      } else {
        c.outliers += lanes.outlier[lane];
        double z = z_exact + offset;
        if (ns.quantize) {
          z = std::round(z / noise.quantization_m) * noise.quantization_m;
        }
        WriteMeasured(&capture, i, z, block.ray[lane], &c);
      }
      // Lit and in range, measured or dropped: the camera sees the light.
      capture.gray[i] = static_cast<std::uint8_t>(lanes.gray[lane]);
    }
    state[i] = st;
  }
}

}  // namespace

Capture SensorSimulator::Render(const SensorSpec& sensor, std::uint64_t noise_seed,
                                RenderStats* stats) const {
  Capture capture;
  Render(sensor, noise_seed, &capture, stats);
  return capture;
}

void SensorSimulator::Render(const SensorSpec& sensor, std::uint64_t noise_seed, Capture* out,
                             RenderStats* stats) const {
  const Impl& im = *impl_;
  if (!im.committed) throw std::logic_error("SensorSimulator::Render called before Commit()");
  if (!out) throw std::invalid_argument("SensorSimulator::Render: capture is null");
  sensor.Validate("sensor");
  ValidateSensorPose(sensor, im.bin, "sensor");
  const FrameSetup f = MakeFrameSetup(sensor, im.kernel_isa);
  const NoiseSetup ns = MakeNoiseSetup(sensor, noise_seed);
  const NoiseFunction noise_kernel = NoiseKernel(im.kernel_isa);
  const NoiseParams& noise = sensor.noise;
  const int width = sensor.intrinsics.width;
  const int height = sensor.intrinsics.height;
  const std::size_t n = static_cast<std::size_t>(width) * height;

  // Every pixel is written below, so buffers are only sized (and reused when they fit).
  Capture& capture = *out;
  capture.width = width;
  capture.height = height;
  ResizeOnHugePages(&capture.points, n);
  ResizeOnHugePages(&capture.depth_m, n);
  ResizeOnHugePages(&capture.depth_exact_m, n);
  ResizeOnHugePages(&capture.labels, n);
  ResizeOnHugePages(&capture.gray, n);
  // Per-pixel PixelState, every entry written in pass 1. Kept per calling thread so that a
  // run of frames does not allocate and zero 2.3 MB each time.
  thread_local std::vector<std::uint8_t> state_buffer;
  if (state_buffer.size() < n) ResizeOnHugePages(&state_buffer, n);
  std::uint8_t* const state = state_buffer.data();

  const auto camera_terms = MakeOriginTable(f.camera_world, im.tube_of_geometry);
  const auto projector_terms = MakeOriginTable(f.projector_world, im.tube_of_geometry);

  // Pass 1: rays, and every noise part that needs only the pixel itself. Without flying
  // pixels this is the whole frame; with them, depth_m holds the additive noise offset until
  // pass 2.
  std::mutex counts_mutex;
  FrameCounts total;
  tbb::parallel_for(
      tbb::blocked_range2d<int>(0, f.blocks_y, kTileBlocksY, 0, f.blocks_x, kTileBlocksX),
      [&](const tbb::blocked_range2d<int>& r) {
        BlockResult block;
        CameraPacket camera(f, camera_terms);
        ShadowPacket shadow(f, projector_terms);
        FrameCounts c;
        for (int by = r.rows().begin(); by != r.rows().end(); ++by) {
          for (int bx = r.cols().begin(); bx != r.cols().end(); ++bx) {
            block.primary_rays = block.shadow_rays = 0;
            CastBlock(im.scene, im.bin_geometry, im.tube_of_geometry, f, bx, by, &camera, &shadow,
                      &block);
            c.primary += block.primary_rays;
            c.shadow += block.shadow_rays;
            StoreBlock(block, noise, ns, noise_kernel, &capture, state, &c);
          }
        }
        std::lock_guard<std::mutex> lock(counts_mutex);
        total.Add(c);
      });

  // Pass 2, flying pixels: needs the neighbours' exact depths, so it runs after pass 1.
  if (ns.flying) total.Add(MixFlyingPixels(f, noise, ns, state, &capture));

  if (stats) {
    stats->pixels = static_cast<std::int64_t>(n);
    stats->primary_rays = total.primary;
    stats->shadow_rays = total.shadow;
    stats->hits = total.hits;
    stats->shadowed = total.shadowed;
    stats->out_of_range = total.out_of_range;
    stats->dropped_grazing = total.dropped;
    stats->flying = total.flying;
    stats->outliers = total.outliers;
    stats->measured = total.measured;
  }
}

}  // namespace tangle
