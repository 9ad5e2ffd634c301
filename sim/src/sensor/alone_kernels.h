#pragma once
// One tube alone over one 4 x 4 pixel block without Embree: the visibility pass knows which of
// the tube's capsules the block's camera rays may meet (TubeBlocks in visibility.cpp) and
// which capsules may block the projector ray from a point of each capsule (OccluderLists), so
// it computes the first entry and the projector test itself, with the kernels of the Embree
// callbacks (capsule_kernels.h) and the frame's shading. Embree only ever culls capsules that
// no ray meets (padded boxes), so over a superset of the capsules a ray meets the nearest entry
// (ties to the lower segment) and the blocked projector rays are Embree's, bit for bit.
// Instantiated per instruction set in isa_dispatch.cpp.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "sensor/capsule_kernels.h"
#include "sensor/capsules.h"
#include "sensor/frame.h"
#include "sensor/packets.h"
#include "sensor/shading.h"

namespace tangle::sensor_internal {

// A tube alone as the block counts read it, made once per pass.
struct AloneTube {
  const TubeCapsules* tube = nullptr;
  const CapsuleOriginTerms* camera_terms = nullptr;     // per segment, for the camera centre
  const CapsuleOriginTerms* projector_terms = nullptr;  // per segment, for the projector centre
  // The segments whose capsules may block the projector ray from a point on segment s (never s
  // itself): occluders[occluder_first[s] .. occluder_first[s + 1]).
  std::vector<int> occluder_first, occluders;
};

// The camera rays of one block: world directions (CameraPacket's, lane i = ray i) and which
// lanes are counted (-1) or not (0: outside the image, or counted from the frame).
struct AloneRays {
  const double* dx;
  const double* dy;
  const double* dz;
  const int* active;
  // kLanes, passed at run time: with a trip count known when compiled, GCC 12 unrolls the
  // kernels' lane loops into branches instead of vectorizing them.
  unsigned lanes;
};

// The pixels of the block at which the tube alone is measured: the first entry among
// `candidates` (segment indices in increasing order, a superset of the segments any active ray
// meets), shaded, and with projector shadowing its projector ray tested against the occluders
// of the segment it starts on.
using AloneBlockFunction = int (*)(const AloneTube& alone, const FrameSetup& f,
                                   const AloneRays& rays, const int* candidates, int n_candidates);

// The chosen kernel for the capsule kernels' instruction set (CapsuleKernels::isa).
AloneBlockFunction AloneBlockKernel(const char* isa);

// The nearest entry of every active lane among the candidates: best[i] (+inf: none) and its
// segment[i] (-1: none).
inline __attribute__((always_inline)) void NearestEntries(const AloneTube& alone,
                                                          const AloneRays& rays,
                                                          const int* candidates, int n_candidates,
                                                          double* best, std::int64_t* segment) {
  const TubeCapsules& tube = *alone.tube;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  constexpr double kFar = 1e30;  // stands for +inf, as in CapsuleIntersectBody
  for (int i = 0; i < kLanes; ++i) best[i] = kInf, segment[i] = -1;
  const int* active = rays.active;
  const unsigned n = rays.lanes;
  CylinderTerms ct;
  alignas(64) double t[kLanes];
  for (int k = 0; k < n_candidates; ++k) {
    const int s = candidates[k];
    const Capsule& c = tube.segments[static_cast<std::size_t>(s)];
    const CapsuleOriginTerms& ot = alone.camera_terms[s];
    ct.Compute(rays.dx, rays.dy, rays.dz, n, c, ot);
    if (!MayMeetCapsule(
            ct, n, c, ot, tube.radius_m, [active](unsigned i) { return active[i] == -1; },
            [best](unsigned i) { return best[i] < kFar ? best[i] * (1.0 + 1e-9) : kFar; })) {
      continue;
    }
    CapsuleEntries(ct, n, c, ot, t);
    // Candidates come in increasing order, so a tie keeps the lower segment, as CommitNearest.
    for (int i = 0; i < kLanes; ++i) {
      const bool take = (active[i] == -1) & (t[i] < best[i]);
      best[i] = take ? t[i] : best[i];
      segment[i] = take ? s : segment[i];
    }
  }
}

// The squared distance from the origin to segment [a, b].
TANGLE_ALWAYS_INLINE double OriginSegmentDistance2(const Vec3& a, const Vec3& b) {
  const Vec3 e = b - a;
  const double ee = e.squaredNorm();
  const double s = ee > 0.0 ? std::clamp(-a.dot(e) / ee, 0.0, 1.0) : 0.0;
  return (a + s * e).squaredNorm();
}

// Whether the capsule of radius r around [a, b] may lie within `spread` of the segment from
// `start` to the projector centre, u the unit direction of that segment: some point of the
// axis within r + spread of the line through it (the distance from the origin to the axis
// projected across u), and not wholly behind `start` (some axis point at t = (x - start) . u
// >= -(r + spread)). `reach`: r + spread + padding.
TANGLE_ALWAYS_INLINE bool MayBlockNear(const Vec3& start, const Vec3& u, const Vec3& a,
                                       const Vec3& b, double reach) {
  const Vec3 ea = a - start, eb = b - start;
  const double ta = ea.dot(u), tb = eb.dot(u);
  if (std::max(ta, tb) < -reach) return false;
  return OriginSegmentDistance2(ea - ta * u, eb - tb * u) <= reach * reach;
}

// Padding of the block-level occluder test, far above the rounding of the projection
// (~1e-16 m at 1 m).
constexpr double kBlockOccluderPadding_m = 1e-5;

// The projector rays of a block's hits as the capsule kernels test them: the segment from the
// projector centre to start point - projector centre, the start kShadowOffset_m off the hit
// towards the projector. ShadowPacket::SetAll's expressions, so the same bits.
struct ProjectorRays {
  alignas(64) double dx[kLanes], dy[kLanes], dz[kLanes];

  __attribute__((always_inline)) void Aim(const FrameSetup& f, const ShadedLanes& lanes) {
    const double qx = f.projector_world.x(), qy = f.projector_world.y();
    const double qz = f.projector_world.z();
    for (int i = 0; i < kLanes; ++i) {
      const double tnear = kShadowOffset_m / lanes.distance[i];
      dx[i] = lanes.px[i] + tnear * lanes.tx[i] - qx;
      dy[i] = lanes.py[i] + tnear * lanes.ty[i] - qy;
      dz[i] = lanes.pz[i] + tnear * lanes.tz[i] - qz;
    }
  }
};

// Which lit lanes' projector rays (starting on segment[i]) meet an occluder of their segment:
// into occluded[i] (0 or 1). q: the projector centre.
inline __attribute__((always_inline)) void BlockedProjectorRays(
    const AloneTube& alone, const ProjectorRays& rays, const Vec3& q, const std::int32_t* lit,
    const std::int64_t* segment, unsigned n, std::int64_t* occluded) {
  const TubeCapsules& tube = *alone.tube;
  bool done[kLanes];
  for (int i = 0; i < kLanes; ++i) occluded[i] = 0, done[i] = lit[i] == 0;
  CylinderTerms ct;
  alignas(64) std::int64_t tested[kLanes], meets[kLanes];
  for (int lane = 0; lane < kLanes; ++lane) {
    if (done[lane]) continue;
    // Every lit lane starting on the same segment at once.
    const std::int64_t s = segment[lane];
    for (int i = 0; i < kLanes; ++i) {
      tested[i] = (lit[i] != 0) & (segment[i] == s);
      done[i] = done[i] || tested[i] != 0;
    }
    // The lanes' rays run from the projector centre q to q + dir[i], so each lies within
    // spread = max |dir[i] - dir[lane]| of the ray to q + dir[lane]: a capsule farther than its
    // radius plus that from it blocks none of them.
    const Vec3 d0(rays.dx[lane], rays.dy[lane], rays.dz[lane]);
    alignas(64) double apart2[kLanes];
    for (int i = 0; i < kLanes; ++i) {
      const double ex = rays.dx[i] - d0.x(), ey = rays.dy[i] - d0.y();
      const double ez = rays.dz[i] - d0.z();
      apart2[i] = tested[i] != 0 ? ex * ex + ey * ey + ez * ez : 0.0;
    }
    double spread2 = 0.0;
    for (int i = 0; i < kLanes; ++i) spread2 = apart2[i] > spread2 ? apart2[i] : spread2;
    const double reach = tube.radius_m + std::sqrt(spread2) + kBlockOccluderPadding_m;
    const Vec3 start = q + d0, u = -d0.normalized();
    const int end = alone.occluder_first[static_cast<std::size_t>(s) + 1];
    for (int k = alone.occluder_first[static_cast<std::size_t>(s)]; k < end; ++k) {
      const int j = alone.occluders[static_cast<std::size_t>(k)];
      const Capsule& c = tube.segments[static_cast<std::size_t>(j)];
      if (!MayBlockNear(start, u, c.a, c.b, reach)) continue;
      const CapsuleOriginTerms& ot = alone.projector_terms[j];
      ct.Compute(rays.dx, rays.dy, rays.dz, n, c, ot);
      if (!MayMeetCapsule(
              ct, n, c, ot, tube.radius_m,
              [&](unsigned i) { return (tested[i] != 0) & (occluded[i] == 0); },
              [](unsigned) { return kShadowRayEnd; })) {
        continue;
      }
      SegmentsMeetCapsule(ct, n, c, ot, meets);
      for (unsigned i = 0; i < n; ++i) occluded[i] |= tested[i] & meets[i];
    }
  }
}

inline __attribute__((always_inline)) int AloneBlockBody(const AloneTube& alone,
                                                         const FrameSetup& f, const AloneRays& rays,
                                                         const int* candidates, int n_candidates) {
  alignas(64) double best[kLanes];
  alignas(64) std::int64_t segment[kLanes];
  NearestEntries(alone, rays, candidates, n_candidates, best, segment);
  bool any = false;
  for (int i = 0; i < kLanes; ++i) any |= segment[i] >= 0;
  if (!any) return 0;
  // Shaded as CountTubeBlock and the frame shade: the normal of the capsule at the hit point.
  ShadedLanes s;
  for (int i = 0; i < kLanes; ++i) {
    const Vec3 d(rays.dx[i], rays.dy[i], rays.dz[i]);
    if (segment[i] < 0) {  // shaded like the others, the result unused
      s.Set(i, d, 1.0, Vec3::UnitZ());
      continue;
    }
    const Capsule& c = alone.tube->segments[static_cast<std::size_t>(segment[i])];
    s.Set(i, d, best[i], CapsuleNormal(c, f.camera_world + best[i] * d));
  }
  s.Shade(f, kLanes);
  alignas(64) std::int32_t lit[kLanes];
  std::int32_t lit_count = 0;
  for (int i = 0; i < kLanes; ++i) {
    const bool hit = segment[i] >= 0;
    lit[i] = hit && s.state[i] == kLit;
    lit_count += lit[i];
  }
  if (!f.projector_shadowing || lit_count == 0) return lit_count;
  ProjectorRays projector;
  projector.Aim(f, s);
  alignas(64) std::int64_t occluded[kLanes];
  BlockedProjectorRays(alone, projector, f.projector_world, lit, segment, rays.lanes, occluded);
  int count = 0;
  for (int i = 0; i < kLanes; ++i) count += lit[i] != 0 && occluded[i] == 0 ? 1 : 0;
  return count;
}

}  // namespace tangle::sensor_internal
