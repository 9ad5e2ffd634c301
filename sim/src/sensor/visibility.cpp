// Each tube alone: the pixels it would be measured at alone in the scene (the denominator of
// TubeTruth::visible_fraction), its amodal depth (BOP masks); and the visible pixels and
// sections of a frame.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "sensor/alone_kernels.h"
#include "sensor/capsules.h"
#include "sensor/frame.h"
#include "sensor/huge_pages.h"
#include "sensor/impl.h"
#include "sensor/packets.h"
#include "sensor/shading.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/visible_sections.h"
#include "tangle/sim/sensor.h"

namespace tangle {

using namespace sensor_internal;

namespace {

// Visibility pass for block (bx, by) and tube k: adds to *count the pixels, other than those
// marked `known` (counted already; not cast), at which tube k alone would be measured —
// CastBlock's decisions with only tube k in the scene. `tube_scene`
// holds tube k alone (its geometry id 0), and the packets' origin tables point at tube k's
// terms, so the camera rays find the first entry into tube k (the nearest, ties to the lower
// segment, as in the frame), shaded by the same kernel, and only tube k may block the
// projector ray.
void CountTubeBlock(RTCScene tube_scene, const TubeCapsules& tube, const FrameSetup& f, int bx,
                    int by, const bool* known, CameraPacket* camera_packet,
                    ShadowPacket* shadow_packet, int* count) {
  CameraPacket& camera = *camera_packet;
  ShadowPacket& shadow = *shadow_packet;
  camera.Aim(f, bx, by, nullptr);
  for (int lane = 0; lane < kLanes; ++lane) {
    if (known[lane]) camera.Skip(lane);
  }
  rtcIntersect16(camera.valid, tube_scene, &camera.context.base, &camera.rh);
  ShadedLanes s;
  bool hit[kLanes];
  bool any = false;
  for (int lane = 0; lane < kLanes; ++lane) {
    hit[lane] = camera.valid[lane] && camera.context.best_geometry[lane] == 0;
    any |= hit[lane];
    const Vec3& d = camera.dir_world[lane];
    if (!hit[lane]) {  // shaded below like the others, the result unused
      s.Set(lane, d, 1.0, Vec3::UnitZ());
      continue;
    }
    const double t = camera.context.best_t[lane];
    s.Set(
        lane, d, t,
        CapsuleNormal(tube.segments[camera.context.best_primitive[lane]], f.camera_world + t * d));
  }
  if (!any) return;
  s.Shade(f, kLanes);
  alignas(64) std::int32_t lit[kLanes];
  alignas(64) unsigned start_geometry[kLanes], start_segment[kLanes];
  for (int lane = 0; lane < kLanes; ++lane) {
    lit[lane] = hit[lane] && s.state[lane] == kLit;
    start_geometry[lane] = hit[lane] ? 0u : RTC_INVALID_GEOMETRY_ID;
    start_segment[lane] = hit[lane] ? camera.context.best_primitive[lane] : RTC_INVALID_GEOMETRY_ID;
  }
  bool occluded[kLanes] = {};
  if (f.projector_shadowing) {
    shadow.SetAll(f, s, lit, start_geometry, start_segment);
    shadow.Cast(tube_scene, occluded);
  }
  for (int lane = 0; lane < kLanes; ++lane) *count += lit[lane] && !occluded[lane] ? 1 : 0;
}

// Padding of a capsule's box before it is projected, and of the projected pixel range: both
// far above the rounding of the projection (~1e-12 m, ~1e-9 px) and of an orthonormal camera
// rotation (1e-6 of ~1 m, see ValidateSensorPose), so no ray that meets a capsule is culled.
constexpr double kScreenBoundsPadding_m = 1e-3;
constexpr double kScreenBoundsPadding_px = 2.0;

// A capsule lies in its padded axis-aligned box, and a box whose corners are all in front of
// the camera projects inside the bounding rectangle of its projected corners (a point of the
// box is a convex combination of the corners, and its projection a convex combination of
// theirs), so a ray outside that rectangle meets no capsule in the box. A long capsule is the
// union of the capsules along pieces of its axis: boxed piece by piece (pieces of at most
// kPieceRadii radii), a long diagonal run covers its own pixels rather than its whole
// bounding rectangle.
constexpr double kPieceRadii = 4.0;

// A piece of a capsule's axis, world frame, and the segment it is part of.
struct Piece {
  Vec3 a, b;
  int segment;
};

// In segment order.
std::vector<Piece> Pieces(const TubeCapsules& tube) {
  std::vector<Piece> pieces;
  for (std::size_t s = 0; s < tube.segments.size(); ++s) {
    const Capsule& c = tube.segments[s];
    const int n =
        std::clamp(static_cast<int>(std::ceil(c.length / (kPieceRadii * tube.radius_m))), 1, 1000);
    for (int i = 0; i < n; ++i) {
      pieces.push_back({c.a + (c.length * i / n) * c.w, c.a + (c.length * (i + 1) / n) * c.w,
                        static_cast<int>(s)});
    }
  }
  return pieces;
}

// The box of a piece's capsule, padded, as lower and upper corners.
std::array<Vec3, 2> PaddedBox(const Piece& p, double radius_m) {
  const double pad = radius_m + kScreenBoundsPadding_m;
  return {Vec3(p.a.cwiseMin(p.b).array() - pad), Vec3(p.a.cwiseMax(p.b).array() + pad)};
}

// The padded pixel rectangle {u0, u1, v0, v1} (image pixel coordinates, not clamped to the
// image) of the rays that may meet box [lo, hi]; false when a corner is not in front of the
// camera. Only without distortion (the rays a grid in the image plane).
bool ScreenBox(const FrameSetup& f, const Mat3& R_camera_world, const std::array<Vec3, 2>& box,
               std::array<double, 4>* rect) {
  const Vec3& lo = box[0];
  const Vec3& hi = box[1];
  double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min;
  double y_min = x_min, y_max = -x_min;
  for (int corner = 0; corner < 8; ++corner) {
    const Vec3 p_world((corner & 1) ? hi.x() : lo.x(), (corner & 2) ? hi.y() : lo.y(),
                       (corner & 4) ? hi.z() : lo.z());
    const Vec3 p = R_camera_world * (p_world - f.camera_world);
    if (!(p.z() > kScreenBoundsPadding_m)) return false;
    x_min = std::min(x_min, p.x() / p.z());
    x_max = std::max(x_max, p.x() / p.z());
    y_min = std::min(y_min, p.y() / p.z());
    y_max = std::max(y_max, p.y() / p.z());
  }
  // Pixel u's ray has x = (u - cx) / fx (MakeFrameSetup), and fx, fy > 0.
  const CameraIntrinsics& in = f.intrinsics;
  *rect = {std::floor(in.cx + in.fx * x_min - kScreenBoundsPadding_px),
           std::ceil(in.cx + in.fx * x_max + kScreenBoundsPadding_px),
           std::floor(in.cy + in.fy * y_min - kScreenBoundsPadding_px),
           std::ceil(in.cy + in.fy * y_max + kScreenBoundsPadding_px)};
  return true;
}

// Whether some camera ray of a block may meet the capsule of radius r around a piece of its
// axis. A lane's ray makes an angle of at most beta with the ray through the block's centre
// (the pixel centres lie within 1.5 px of it on both axes, and an angle seen from the camera
// is at most the distance it spans on the image plane z = 1); a hit point x of that ray,
// |x - camera| <= rho (the farthest point of the capsule), lies within rho beta of the centre
// ray and within r of the axis, so the centre ray passes within reach = r + rho beta of the
// axis, plus kScreenBoundsPadding_m for rounding (~1e-12 m) and a camera rotation that is
// orthonormal only to 1e-6 (the test runs in the camera frame).
// The squared distance between the centre ray's line {t d}, d = (x, y, 1), and the piece
// [A, A + E] (camera frame, from the camera centre) is, times |d|^2, the smallest over the
// piece's ends and the clamped minimiser s of the quadratic
// |d|^2 |A + s E|^2 - (d . (A + s E))^2: no division but the minimiser's.
struct PieceTest {
  Vec3 A, E;
  double AA, BB, EA, EE, reach2;

  PieceTest(const Vec3& a_camera, const Vec3& b_camera, double reach)
      : A(a_camera),
        E(b_camera - a_camera),
        AA(a_camera.squaredNorm()),
        BB(b_camera.squaredNorm()),
        EA(E.dot(a_camera)),
        EE(E.squaredNorm()),
        reach2(reach * reach) {}

  bool MayMeet(double x, double y) const {
    const double dd = x * x + y * y + 1.0;
    const double dA = A.x() * x + A.y() * y + A.z(), dE = E.x() * x + E.y() * y + E.z();
    const double dB = dA + dE;
    double best = std::min(AA * dd - dA * dA, BB * dd - dB * dB);
    const double den = EE * dd - dE * dE;  // >= 0: the quadratic's curvature
    if (den > 0.0) {
      const double s = std::clamp((dE * dA - EA * dd) / den, 0.0, 1.0);
      const double q = dA + s * dE;
      best = std::min(best, dd * (AA + s * (2.0 * EA + s * EE)) - q * q);
    }
    return best <= reach2 * dd;
  }
};

// The 4 x 4 pixel blocks whose camera rays may meet a tube, and for each the segments whose
// capsules they may meet.
struct TubeBlockList {
  bool every = false;       // every block, the segments not known (lens distortion, or a piece
                            // reaching behind the camera): cast through the tube's Embree scene
  std::vector<int> blocks;  // row-major indices over f.blocks_y x f.blocks_x, increasing
  // Block blocks[i] may meet segments[first[i] .. first[i + 1]), in increasing order.
  std::vector<int> first, segments;
};

// The blocks of `tube`: within the screen box of each piece, the blocks PieceTest keeps, each with
// the segments of the pieces that kept it.
TubeBlockList TubeBlocks(const FrameSetup& f, const TubeCapsules& tube) {
  const std::size_t blocks = static_cast<std::size_t>(f.blocks_x) * f.blocks_y;
  TubeBlockList out;
  // Per block the last link of its list of segments (-1: none); links[l] = {segment, the
  // previous link}. Pieces come in segment order, so a block's links run from its highest
  // segment down, and a segment already listed for a block is its last link's.
  thread_local std::vector<int> last;
  thread_local std::vector<std::array<int, 2>> links;
  if (last.size() != blocks) last.assign(blocks, -1);  // and left so below
  links.clear();
  out.every = f.x_of_u.empty();
  if (out.every) return out;
  const CameraIntrinsics& in = f.intrinsics;
  const Mat3 R_camera_world = f.R_world_camera.transpose();
  const double reach_base = tube.radius_m + kScreenBoundsPadding_m;
  const double beta = std::hypot(0.5 * (kBlock - 1) / in.fx, 0.5 * (kBlock - 1) / in.fy);
  int by_lo = f.blocks_y, by_hi = -1;
  for (const Piece& piece : Pieces(tube)) {
    std::array<double, 4> rect;
    if (!ScreenBox(f, R_camera_world, PaddedBox(piece, tube.radius_m), &rect)) {
      last.assign(blocks, -1);
      out.every = true;
      return out;
    }
    const auto [u0, u1, v0, v1] = rect;
    if (!(u1 >= 0.0 && v1 >= 0.0 && u0 < in.width && v0 < in.height)) continue;
    const int bx0 = static_cast<int>(std::max(u0, 0.0)) / kBlock;
    const int by0 = static_cast<int>(std::max(v0, 0.0)) / kBlock;
    const int bx1 =
        std::min(static_cast<int>(std::min(u1, double(in.width))) / kBlock, f.blocks_x - 1);
    const int by1 =
        std::min(static_cast<int>(std::min(v1, double(in.height))) / kBlock, f.blocks_y - 1);
    const Vec3 a = R_camera_world * (piece.a - f.camera_world);
    const Vec3 b = R_camera_world * (piece.b - f.camera_world);
    const PieceTest test(a, b, reach_base + (std::max(a.norm(), b.norm()) + tube.radius_m) * beta);
    for (int by = by0; by <= by1; ++by) {
      int* row = last.data() + static_cast<std::size_t>(by) * f.blocks_x;
      const double y = (by * kBlock + 0.5 * (kBlock - 1) - in.cy) / in.fy;
      auto listed = [&](int bx) {
        return row[bx] >= 0 && links[static_cast<std::size_t>(row[bx])][0] == piece.segment;
      };
      auto kept = [&](int bx) {
        return listed(bx) || test.MayMeet((bx * kBlock + 0.5 * (kBlock - 1) - in.cx) / in.fx, y);
      };
      // The kept blocks of a row are an interval: the centre rays within reach of the piece
      // are the central projection of a convex set. Only its ends are searched for; a block
      // between them is kept untested (if rounding made the set not quite an interval, that
      // only keeps a block more).
      int lo = bx0;
      while (lo <= bx1 && !kept(lo)) ++lo;
      int hi = bx1;
      while (hi > lo && !kept(hi)) --hi;
      for (int bx = lo; bx <= hi; ++bx) {
        if (listed(bx)) continue;
        links.push_back({piece.segment, row[bx]});
        row[bx] = static_cast<int>(links.size()) - 1;
      }
    }
    by_lo = std::min(by_lo, by0);
    by_hi = std::max(by_hi, by1);
  }
  for (int by = by_lo; by <= by_hi; ++by) {
    for (int bx = 0; bx < f.blocks_x; ++bx) {
      const int b = by * f.blocks_x + bx;
      int link = std::exchange(last[static_cast<std::size_t>(b)], -1);
      if (link < 0) continue;
      out.blocks.push_back(b);
      out.first.push_back(static_cast<int>(out.segments.size()));
      for (; link >= 0; link = links[static_cast<std::size_t>(link)][1]) {
        out.segments.push_back(links[static_cast<std::size_t>(link)][0]);
      }
      std::reverse(out.segments.begin() + out.first.back(), out.segments.end());
    }
  }
  out.first.push_back(static_cast<int>(out.segments.size()));
  return out;
}

// Margins of OccluderLists: far above the rounding of a hit point (~1e-12 m) and of an angle
// from atan2 (~1e-16 rad), and the shadow ray's start kShadowOffset_m off the surface.
constexpr double kOccluderPadding_m = 1e-3;
constexpr double kOccluderPadding_rad = 1e-6;

// For every segment s of `tube`, the other segments whose capsules may meet a projector ray
// (from q, the projector centre) that starts on capsule s. Ball B_s around the segment's
// midpoint m_s with radius R_s = length / 2 + r + padding holds the capsule and the rays'
// start points; seen from q (at distance D_s > R_s), every point of a segment from B_s to q
// lies within the angle asin(R_s / D_s) of m_s - q and within D_s + R_s of q. So capsule j,
// inside B_j, may meet it only if the two cones' angles overlap and B_j begins within
// D_s + R_s (or q lies inside either ball). A straight tube's segments far apart along it
// see no occluder: only bends and neighbouring capsules are tested.
void OccluderLists(const TubeCapsules& tube, const Vec3& q, AloneTube* alone) {
  const std::size_t n = tube.segments.size();
  std::vector<Vec3> to(n);  // m_s - q
  std::vector<double> distance(n), ball(n), half_angle(n);
  for (std::size_t s = 0; s < n; ++s) {
    const Capsule& c = tube.segments[s];
    to[s] = 0.5 * (c.a + c.b) - q;
    distance[s] = to[s].norm();
    ball[s] = 0.5 * c.length + tube.radius_m + kOccluderPadding_m;
    half_angle[s] = distance[s] > ball[s] ? std::asin(ball[s] / distance[s]) : 0.0;
  }
  alone->occluder_first.assign(1, 0);
  alone->occluders.clear();
  for (std::size_t s = 0; s < n; ++s) {
    for (std::size_t j = 0; j < n; ++j) {
      if (j == s) continue;
      const bool inside = distance[s] <= ball[s] || distance[j] <= ball[j];
      const double angle = std::atan2(to[s].cross(to[j]).norm(), to[s].dot(to[j]));
      const bool may = inside || (angle <= half_angle[s] + half_angle[j] + kOccluderPadding_rad &&
                                  distance[j] - ball[j] <= distance[s] + ball[s]);
      if (may) alone->occluders.push_back(static_cast<int>(j));
    }
    alone->occluder_first.push_back(static_cast<int>(alone->occluders.size()));
  }
}

// The part of window [u_begin, u_end) x [v_begin, v_end) whose rays may meet `tube`, as
// {u0, v0, u1, v1} (u1, v1 exclusive; empty when u1 <= u0 or v1 <= v0): the union of its
// pieces' screen boxes, or the whole window with distortion or a piece behind the camera.
std::array<int, 4> TubeWindow(const FrameSetup& f, const TubeCapsules& tube, int u_begin,
                              int v_begin, int u_end, int v_end) {
  const std::array<int, 4> whole = {u_begin, v_begin, u_end, v_end};
  if (f.x_of_u.empty()) return whole;
  const Mat3 R_camera_world = f.R_world_camera.transpose();
  double u0 = std::numeric_limits<double>::infinity(), v0 = u0, u1 = -u0, v1 = -u0;
  for (const Piece& piece : Pieces(tube)) {
    std::array<double, 4> rect;
    if (!ScreenBox(f, R_camera_world, PaddedBox(piece, tube.radius_m), &rect)) return whole;
    u0 = std::min(u0, rect[0]), u1 = std::max(u1, rect[1]);
    v0 = std::min(v0, rect[2]), v1 = std::max(v1, rect[3]);
  }
  auto clamp = [](double x, int lo, int hi) {
    return static_cast<int>(std::clamp(x, static_cast<double>(lo), static_cast<double>(hi)));
  };
  return {clamp(u0, u_begin, u_end), clamp(v0, v_begin, v_end), clamp(u1 + 1.0, u_begin, u_end),
          clamp(v1 + 1.0, v_begin, v_end)};
}

// visible_pixels and visible_sections of every tube of `truth` from the measured pixels.
void SetVisibleSections(const Capture& capture, GroundTruth* truth) {
  const int tubes = static_cast<int>(truth->tubes.size());
  // The tube measured at each pixel, or -1. Filled in parallel (no sums).
  std::vector<int> tube;
  ResizeOnHugePages(&tube, capture.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, capture.size(), 1 << 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t i = r.begin(); i != r.end(); ++i) {
                        const int label = capture.labels[i];
                        tube[i] = capture.Measured(i) && label >= kLabelFirstTube &&
                                          label < kLabelFirstTube + tubes
                                      ? label - kLabelFirstTube
                                      : -1;
                      }
                    });
  const std::vector<std::vector<VisibleSection>> sections =
      ConnectedSections(std::move(tube), capture.width, capture.height, tubes);
  for (int k = 0; k < tubes; ++k) {
    TubeTruth& t = truth->tubes[static_cast<std::size_t>(k)];
    t.visible_pixels = 0;
    t.visible_sections.clear();
    for (const VisibleSection& section : sections[static_cast<std::size_t>(k)]) {
      t.visible_pixels += section.pixel_count;
      if (section.pixel_count >= GroundTruth::kMinSectionPixels) {
        t.visible_sections.push_back(section);
      }
    }
  }
}

// What the counts of one pass share.
struct AlonePass {
  const FrameSetup& f;
  const char* kernel_isa;
  const std::vector<RTCScene>& tube_scenes;  // tube k alone, as geometry 0
  const std::vector<const TubeCapsules*>& tubes;
  std::vector<std::vector<CapsuleOriginTerms>> camera_terms, projector_terms;
  std::vector<TubeBlockList> blocks_of;
  std::vector<AloneTube> alone;
};

// Which lanes of block (bx, by) the frame measured on each label: label[lane] (kLabelNothing
// where not measured or outside the image), and how many lanes lie inside the image.
int FrameLabels(const Capture& frame, int bx, int by, std::uint16_t* label) {
  int pixels = 0;
  for (int lane = 0; lane < kLanes; ++lane) {
    const int u = bx * kBlock + lane % kBlock, v = by * kBlock + lane / kBlock;
    label[lane] = kLabelNothing;
    if (u >= frame.width || v >= frame.height) continue;
    const std::size_t i = static_cast<std::size_t>(v) * frame.width + u;
    ++pixels;
    if (frame.Measured(i)) label[lane] = frame.labels[i];
  }
  return pixels;
}

// The world directions of a block's camera rays, as CameraPacket::Aim computes them (the same
// expressions, so the same bits), without the packet's Embree fields.
struct BlockRays {
  alignas(64) double dx[kLanes], dy[kLanes], dz[kLanes];
  alignas(64) int inside[kLanes];  // -1: the pixel is in the image, else 0

  void Aim(const FrameSetup& f, int bx, int by) {
    const CameraIntrinsics& in = f.intrinsics;
    for (int lane = 0; lane < kLanes; ++lane) {
      const int u = bx * kBlock + lane % kBlock, v = by * kBlock + lane / kBlock;
      inside[lane] = u < in.width && v < in.height ? -1 : 0;
      const Vec3 d = f.R_world_camera * f.Ray(u, v);
      dx[lane] = d.x(), dy[lane] = d.y(), dz[lane] = d.z();
    }
  }
};

// The counts of the tubes whose blocks come with their segments, block by block: a block's
// rays are aimed once for all its tubes, and its frame labels read once. A pixel the frame
// measured on tube k counts for k without a ray; a block of only such pixels is not cast.
std::vector<int> CountByLists(const AlonePass& pass, const Capture* frame) {
  const FrameSetup& f = pass.f;
  const std::size_t tubes = pass.blocks_of.size();
  // The (tube, list index) entries of every block, block by block (a counting sort).
  const auto blocks = static_cast<std::size_t>(f.blocks_x) * f.blocks_y;
  std::vector<int> first(blocks + 1, 0);
  for (const TubeBlockList& list : pass.blocks_of) {
    for (const int b : list.blocks) ++first[static_cast<std::size_t>(b) + 1];
  }
  std::vector<int> cast_blocks;
  for (std::size_t b = 0; b < blocks; ++b) {
    if (first[b + 1] > 0) cast_blocks.push_back(static_cast<int>(b));
    first[b + 1] += first[b];
  }
  std::vector<std::array<int, 2>> entries(static_cast<std::size_t>(first[blocks]));
  {
    std::vector<int> next(first.begin(), first.end() - 1);
    for (std::size_t k = 0; k < tubes; ++k) {
      const std::vector<int>& list = pass.blocks_of[k].blocks;
      for (std::size_t i = 0; i < list.size(); ++i) {
        entries[static_cast<std::size_t>(next[static_cast<std::size_t>(list[i])]++)] = {
            static_cast<int>(k), static_cast<int>(i)};
      }
    }
  }
  const AloneBlockFunction count_block = AloneBlockKernel(pass.kernel_isa);
  const auto lanes = static_cast<unsigned>(kLanes);
  std::vector<int> counts(tubes, 0);
  std::mutex counts_mutex;
  constexpr std::size_t kTaskBlocks = kTileBlocksX * kTileBlocksY;
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, cast_blocks.size(), kTaskBlocks),
      [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<int> local(tubes, 0);
        BlockRays block_rays;
        alignas(64) int active[kLanes];
        for (std::size_t w = r.begin(); w != r.end(); ++w) {
          const auto b = static_cast<std::size_t>(cast_blocks[w]);
          const int bx = static_cast<int>(b) % f.blocks_x, by = static_cast<int>(b) / f.blocks_x;
          std::uint16_t label[kLanes];
          const int pixels = frame ? FrameLabels(*frame, bx, by, label) : 0;
          bool aimed = false;
          for (int e = first[b]; e < first[b + 1]; ++e) {
            const auto [k, i] = entries[static_cast<std::size_t>(e)];
            int measured = 0;
            bool known[kLanes] = {};
            if (frame) {
              const auto own = static_cast<std::uint16_t>(kLabelFirstTube + k);
              for (int lane = 0; lane < kLanes; ++lane) {
                known[lane] = label[lane] == own;
                measured += known[lane] ? 1 : 0;
              }
              local[static_cast<std::size_t>(k)] += measured;
              if (measured == pixels) continue;
            }
            if (!aimed) block_rays.Aim(f, bx, by), aimed = true;
            for (int lane = 0; lane < kLanes; ++lane)
              active[lane] = known[lane] ? 0 : block_rays.inside[lane];
            const TubeBlockList& list = pass.blocks_of[static_cast<std::size_t>(k)];
            const auto at = static_cast<std::size_t>(i);
            const AloneRays rays{block_rays.dx, block_rays.dy, block_rays.dz, active, lanes};
            local[static_cast<std::size_t>(k)] += count_block(
                pass.alone[static_cast<std::size_t>(k)], f, rays,
                list.segments.data() + list.first[at], list.first[at + 1] - list.first[at]);
          }
        }
        std::lock_guard<std::mutex> lock(counts_mutex);
        for (std::size_t k = 0; k < tubes; ++k) counts[k] += local[k];
      });
  return counts;
}

// The counts of the tubes whose segments per block are not known (TubeBlockList::every): every
// block of the image through the tube's own Embree scene.
std::vector<int> CountThroughEmbree(const AlonePass& pass, const Capture* frame) {
  const FrameSetup& f = pass.f;
  const std::size_t tubes = pass.blocks_of.size();
  std::vector<int> counts(tubes, 0);
  std::vector<int> every;
  for (std::size_t k = 0; k < tubes; ++k) {
    if (pass.blocks_of[k].every) every.push_back(static_cast<int>(k));
  }
  if (every.empty()) return counts;
  const std::size_t blocks = static_cast<std::size_t>(f.blocks_x) * f.blocks_y;
  std::mutex counts_mutex;
  constexpr std::size_t kTaskBlocks = kTileBlocksX * kTileBlocksY;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, every.size() * blocks, kTaskBlocks),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      std::vector<int> local(tubes, 0);
                      CameraPacket camera(f, pass.camera_terms);
                      ShadowPacket shadow(f, pass.projector_terms);
                      for (std::size_t w = r.begin(); w != r.end(); ++w) {
                        const auto k = static_cast<std::size_t>(every[w / blocks]);
                        const int b = static_cast<int>(w % blocks);
                        const int bx = b % f.blocks_x, by = b / f.blocks_x;
                        bool known[kLanes] = {};
                        if (frame) {
                          std::uint16_t label[kLanes];
                          const int pixels = FrameLabels(*frame, bx, by, label);
                          int measured = 0;
                          for (int lane = 0; lane < kLanes; ++lane) {
                            known[lane] = label[lane] == kLabelFirstTube + k;
                            measured += known[lane] ? 1 : 0;
                          }
                          local[k] += measured;
                          if (measured == pixels) continue;
                        }
                        // Tube k is geometry 0 of its scene: its origin terms are the table's row
                        // k.
                        camera.context.origin_terms = pass.camera_terms.data() + k;
                        shadow.context.origin_terms = pass.projector_terms.data() + k;
                        CountTubeBlock(pass.tube_scenes[k], *pass.tubes[k], f, bx, by, known,
                                       &camera, &shadow, &local[k]);
                      }
                      std::lock_guard<std::mutex> lock(counts_mutex);
                      for (std::size_t k = 0; k < tubes; ++k) counts[k] += local[k];
                    });
  return counts;
}

}  // namespace

std::vector<int> SensorSimulator::UnoccludedPixelCounts(const SensorSpec& sensor) const {
  return AloneCounts(sensor, nullptr);
}

std::vector<int> SensorSimulator::UnoccludedPixelCounts(const SensorSpec& sensor,
                                                        const Capture& frame) const {
  if (frame.width != sensor.intrinsics.width || frame.height != sensor.intrinsics.height ||
      frame.labels.size() != frame.size() || frame.points.size() != frame.size()) {
    throw InputError("UnoccludedPixelCounts: the frame is " + std::to_string(frame.width) + " x " +
                     std::to_string(frame.height) + " but the sensor is " +
                     std::to_string(sensor.intrinsics.width) + " x " +
                     std::to_string(sensor.intrinsics.height));
  }
  return AloneCounts(sensor, &frame);
}

std::vector<int> SensorSimulator::AloneCounts(const SensorSpec& sensor,
                                              const Capture* frame) const {
  const Impl& im = *impl_;
  if (!im.committed) {
    throw std::logic_error("SensorSimulator::UnoccludedPixelCounts called before Commit()");
  }
  sensor.Validate("sensor");
  const FrameSetup f = MakeFrameSetup(sensor, im.kernel_isa);
  std::vector<int> counts(static_cast<std::size_t>(TubeCount()), 0);
  if (counts.empty()) return counts;
  // Each tube alone over the blocks its capsules may cover (TubeBlocks; a block none of whose
  // rays meets the tube adds nothing), with the segments they may meet (AloneBlockKernel), or
  // through its Embree scene (CountTubeBlock) where those are not known: integer sums, so the
  // result does not depend on the tiling, the thread count or the culling.
  AlonePass pass{f,
                 im.kernel_isa,
                 im.tube_scenes,
                 im.tube_of_geometry,
                 MakeOriginTable(f.camera_world, im.tube_of_geometry),
                 MakeOriginTable(f.projector_world, im.tube_of_geometry),
                 {},
                 {}};
  pass.blocks_of.resize(counts.size());
  pass.alone.resize(counts.size());
  tbb::parallel_for(std::size_t{0}, counts.size(), [&](std::size_t k) {
    pass.blocks_of[k] = TubeBlocks(f, *im.tube_of_geometry[k]);
    AloneTube& a = pass.alone[k];
    a.tube = im.tube_of_geometry[k];
    a.camera_terms = pass.camera_terms[k].data();
    a.projector_terms = pass.projector_terms[k].data();
    if (f.projector_shadowing) OccluderLists(*a.tube, f.projector_world, &a);
  });
  const std::vector<int> by_list = CountByLists(pass, frame);
  const std::vector<int> by_embree = CountThroughEmbree(pass, frame);
  for (std::size_t k = 0; k < counts.size(); ++k) counts[k] = by_list[k] + by_embree[k];
  return counts;
}

void ComputeVisibility(const Capture& capture, const SensorSimulator& sim, const SensorSpec& sensor,
                       GroundTruth* truth) {
  if (!truth) throw std::invalid_argument("ComputeVisibility: truth is null");
  if (capture.width != sensor.intrinsics.width || capture.height != sensor.intrinsics.height ||
      capture.labels.size() != capture.size() || capture.points.size() != capture.size()) {
    throw InputError("ComputeVisibility: capture is " + std::to_string(capture.width) + " x " +
                     std::to_string(capture.height) + " but the sensor is " +
                     std::to_string(sensor.intrinsics.width) + " x " +
                     std::to_string(sensor.intrinsics.height));
  }
  const int tubes = static_cast<int>(truth->tubes.size());
  if (tubes != sim.TubeCount()) {
    throw InputError("ComputeVisibility: truth has " + std::to_string(tubes) +
                     " tubes, the simulator " + std::to_string(sim.TubeCount()));
  }
  // The alone counts (TBB tasks) and the sections below (one sequential flood fill) are
  // independent: run side by side, the fill takes one core while the counts use the rest.
  std::vector<int> alone;
  tbb::parallel_invoke([&] { alone = sim.UnoccludedPixelCounts(sensor, capture); },
                       [&] { SetVisibleSections(capture, truth); });
  for (int k = 0; k < tubes; ++k) {
    TubeTruth& t = truth->tubes[static_cast<std::size_t>(k)];
    t.visible_fraction = alone[k] > 0 ? static_cast<double>(t.visible_pixels) / alone[k] : 0.0;
  }
}

AmodalDepth SensorSimulator::RenderAmodal(const SensorSpec& sensor, int tube, int u_begin,
                                          int v_begin, int u_end, int v_end) const {
  const Impl& im = *impl_;
  if (!im.committed) throw std::logic_error("SensorSimulator::RenderAmodal called before Commit()");
  if (tube < 0 || tube >= TubeCount()) {
    throw std::out_of_range("SensorSimulator::RenderAmodal: tube " + std::to_string(tube) + " of " +
                            std::to_string(TubeCount()));
  }
  sensor.Validate("sensor");
  const FrameSetup f = MakeFrameSetup(sensor, im.kernel_isa);
  const auto k = static_cast<std::size_t>(tube);
  const std::array<int, 4> window =
      TubeWindow(f, *im.tube_of_geometry[k], u_begin, v_begin, u_end, v_end);
  const int u0 = window[0], v0 = window[1], u1 = window[2], v1 = window[3];
  AmodalDepth out;
  if (u1 <= u0 || v1 <= v0) return out;
  out.u0 = u0, out.v0 = v0, out.width = u1 - u0, out.height = v1 - v0;
  out.depth_m.assign(static_cast<std::size_t>(out.width) * out.height, 0.0f);
  const auto camera_terms = MakeOriginTable(f.camera_world, im.tube_of_geometry);
  const int rows = (out.height + kBlock - 1) / kBlock, cols = (out.width + kBlock - 1) / kBlock;
  // Every block writes only its own pixels: the image does not depend on the tiling.
  tbb::parallel_for(
      tbb::blocked_range<int>(0, rows, kTileBlocksY), [&](const tbb::blocked_range<int>& r) {
        CameraPacket camera(f, camera_terms);
        // Tube k is geometry 0 of its own scene: its origin terms are the table's row k.
        camera.context.origin_terms = camera_terms.data() + k;
        for (int by = r.begin(); by != r.end(); ++by) {
          for (int bx = 0; bx < cols; ++bx) {
            const int bu = u0 + bx * kBlock, bv = v0 + by * kBlock;
            camera.AimAt(f, bu, bv, u1, v1);
            rtcIntersect16(camera.valid, im.tube_scenes[k], &camera.context.base, &camera.rh);
            for (int lane = 0; lane < kLanes; ++lane) {
              if (!camera.valid[lane] || camera.context.best_geometry[lane] != 0) continue;
              const int u = bu + lane % kBlock, v = bv + lane / kBlock;
              // The camera-frame ray has z = 1, so the ray parameter is the depth.
              out.depth_m[static_cast<std::size_t>(v - v0) * out.width + (u - u0)] =
                  static_cast<float>(camera.context.best_t[lane]);
            }
          }
        }
      });
  return out;
}

}  // namespace tangle
