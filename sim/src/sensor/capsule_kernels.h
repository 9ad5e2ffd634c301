#pragma once
// The ray-capsule kernels of the Embree callbacks: branch-free lane loops over the rays of a
// packet (camera rays: the entry into a capsule; shadow rays: whether the segment to the
// projector meets it), inlined into the per-instruction-set callbacks of isa_dispatch.cpp.
// Built without FMA contraction (sim/CMakeLists.txt), so every width gives the same bits.
#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "sensor/capsules.h"
#include "sensor/packets.h"

namespace tangle::sensor_internal {

// Which ray each lane of a callback holds. tangle casts 16-wide packets whose ray i has id i;
// Embree hands them over whole (CPUs with 16-wide packets) or in order, N rays at a time
// (8 or 4: lanes hold rays first .. first + N - 1). Then the rays' data is read with plain
// vector loads from `first`; otherwise through ids (any order; inactive lanes: any ray).
struct LaneRays {
  unsigned ids[kLanes];
  std::size_t first = 0;  // not unsigned: first + i must not wrap, or loops do not vectorize
  bool contiguous = false;

  LaneRays(RTCRayN* ray, const int* valid, unsigned n) {
    const unsigned id0 = RTCRayN_id(ray, n, 0);
    unsigned moved = 0;
    for (unsigned i = 0; i < n; ++i) {
      const unsigned id = RTCRayN_id(ray, n, i);  // read in every lane, so the loop vectorizes
      ids[i] = valid[i] == -1 ? id : id0 + i;
      moved |= ids[i] ^ (id0 + i);  // not a bool: bool reductions do not vectorize
    }
    first = id0;
    contiguous = moved == 0 && id0 <= kLanes - n;
    if (!contiguous) {
      for (unsigned i = 0; i < n; ++i) ids[i] = valid[i] == -1 ? ids[i] : 0;
    }
  }
};

// Per-ray terms of o + t d against the infinite cylinder around the capsule's axis:
// |perp(o + t d)|^2 - r^2 = A t^2 + 2 B t + C. disc = B^2 - A C < 0: the ray misses the
// capsule (its balls lie inside that cylinder).
struct CylinderTerms {
  alignas(64) double dx[kLanes], dy[kLanes], dz[kLanes];
  alignas(64) double dw[kLanes], a[kLanes], b[kLanes], disc[kLanes];

  __attribute__((always_inline)) void Compute(const TubeContext& context, const LaneRays& rays,
                                              unsigned n, const Capsule& c,
                                              const CapsuleOriginTerms& ot) {
    if (rays.contiguous) {
      const std::size_t first = rays.first;
      for (unsigned i = 0; i < n; ++i) {
        dx[i] = context.dir_x[first + i];
        dy[i] = context.dir_y[first + i];
        dz[i] = context.dir_z[first + i];
      }
    } else {
      for (unsigned i = 0; i < n; ++i) {
        dx[i] = context.dir_x[rays.ids[i]];
        dy[i] = context.dir_y[rays.ids[i]];
        dz[i] = context.dir_z[rays.ids[i]];
      }
    }
    FromDirections(n, c, ot);
  }

  // The terms of the n directions (x[i], y[i], z[i]), lane i from index i.
  __attribute__((always_inline)) void Compute(const double* x, const double* y, const double* z,
                                              unsigned n, const Capsule& c,
                                              const CapsuleOriginTerms& ot) {
    for (unsigned i = 0; i < n; ++i) {
      dx[i] = x[i];
      dy[i] = y[i];
      dz[i] = z[i];
    }
    FromDirections(n, c, ot);
  }

 private:
  // The terms of the directions already in dx, dy, dz.
  __attribute__((always_inline)) void FromDirections(unsigned n, const Capsule& c,
                                                     const CapsuleOriginTerms& ot) {
    const double wx = c.w.x(), wy = c.w.y(), wz = c.w.z();
    const double px = ot.o_perp.x(), py = ot.o_perp.y(), pz = ot.o_perp.z();
    const double cc = ot.c_cylinder;
    for (unsigned i = 0; i < n; ++i) {
      const CylinderRay ray = CylinderRayTerms(dx[i], dy[i], dz[i], wx, wy, wz, px, py, pz, cc);
      dw[i] = ray.dw;
      a[i] = ray.a;
      b[i] = ray.b;
      disc[i] = ray.disc;
    }
  }
};

// The entry t >= 0 of each lane's ray o + t d into capsule c (o outside it), +inf if none,
// into t[0..n): OffAxisEntry of tangle/scenes/capsule.h in every lane, without branches, so
// that the compiler keeps the lanes in SIMD registers at two roots per lane; a ray along the
// axis (A = 0, which may enter either ball) is redone on its own afterwards.
inline __attribute__((always_inline)) void CapsuleEntries(const CylinderTerms& ct, unsigned n,
                                                          const Capsule& c,
                                                          const CapsuleOriginTerms& ot, double* t) {
  const double cc = ot.c_cylinder, ow = ot.ow, length = c.length;
  const CapsuleBall ball0 = CapsuleEndBall(ot, 0), ball1 = CapsuleEndBall(ot, 1);
  std::int64_t along_axis = 0;  // a count, as wide as a double lane, so the loop vectorizes
  for (unsigned i = 0; i < n; ++i) {
    const CylinderRay ray{ct.dw[i], ct.a[i], ct.b[i], ct.disc[i]};
    t[i] = OffAxisEntry(ray, ct.dx[i], ct.dy[i], ct.dz[i], cc, ow, length, ball0, ball1);
    along_axis += !(ray.a > 0.0) & (ray.disc >= 0.0) ? 1 : 0;
  }
  if (along_axis == 0) return;
  for (unsigned i = 0; i < n; ++i) {
    if (ct.a[i] > 0.0 || ct.disc[i] < 0.0) continue;
    t[i] = AlongAxisEntry(ct.dx[i], ct.dy[i], ct.dz[i], ball0, ball1);
  }
}

// Whether the segment o + t d, t in [0, 1], of each lane meets capsule c (touching counts),
// into meets[0..n) (0 or 1): the part inside both the infinite cylinder and the slab between
// the nodes, else either ball. Branch-free like CapsuleEntries (bools combined with & and |:
// the short-circuit forms are branches the vectorizer gives up on).
inline __attribute__((always_inline)) void SegmentsMeetCapsule(const CylinderTerms& ct, unsigned n,
                                                               const Capsule& c,
                                                               const CapsuleOriginTerms& ot,
                                                               std::int64_t* meets) {
  const double cc = ot.c_cylinder, ow = ot.ow, length = c.length;
  // A segment parallel to the axis (A = 0) or across it (d . w = 0) lies wholly inside or
  // wholly outside the cylinder or the slab: then the part is [0, 1] or empty (hi < 0).
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const double hi_parallel_cylinder = ot.c_cylinder > 0.0 ? -1.0 : kInf;
  const double hi_parallel_slab = ot.ow < 0.0 || ot.ow > c.length ? -1.0 : kInf;
  const double e0x = ot.oc[0].x(), e0y = ot.oc[0].y(), e0z = ot.oc[0].z(), c0 = ot.c_ball[0];
  const double e1x = ot.oc[1].x(), e1y = ot.oc[1].y(), e1z = ot.oc[1].z(), c1 = ot.c_ball[1];
  for (unsigned i = 0; i < n; ++i) {
    const double A = ct.a[i], B = ct.b[i], dw = ct.dw[i], disc = ct.disc[i];
    const double sq = std::sqrt(std::max(disc, 0.0));
    const double q = B < 0.0 ? sq - B : -B - sq;  // roots C / q and q / A
    const double ta = cc / q, tb = q / A;
    const double t_in = ta > tb ? tb : ta, t_out = ta > tb ? ta : tb;
    const bool cylinder = A > 0.0;
    double lo = cylinder ? std::max(0.0, t_in) : 0.0;
    double hi = cylinder ? std::min(1.0, t_out) : std::min(1.0, hi_parallel_cylinder);
    const double sa = -ow / dw, sb = (length - ow) / dw;
    const double s_in = sa > sb ? sb : sa, s_out = sa > sb ? sa : sb;
    const bool slab = dw != 0.0;
    lo = slab ? std::max(lo, s_in) : lo;
    hi = slab ? std::min(hi, s_out) : std::min(hi, hi_parallel_slab);
    const double dx = ct.dx[i], dy = ct.dy[i], dz = ct.dz[i];
    const double dd = dx * dx + dy * dy + dz * dz;
    const double b0 = e0x * dx + e0y * dy + e0z * dz;
    const double b1 = e1x * dx + e1y * dy + e1z * dz;
    const double d0 = b0 * b0 - dd * c0, d1 = b1 * b1 - dd * c1;
    const double q0 = std::sqrt(std::max(d0, 0.0)), q1 = std::sqrt(std::max(d1, 0.0));
    // The ball's chord [t0, t1] meets [0, 1].
    const bool ball0 = (d0 >= 0.0) & ((-b0 - q0) <= dd) & ((-b0 + q0) >= 0.0);
    const bool ball1 = (d1 >= 0.0) & ((-b1 - q1) <= dd) & ((-b1 + q1) >= 0.0);
    meets[i] = (disc >= 0.0) & ((lo <= hi) | ball0 | ball1);
  }
}

// Whether the ray o + t d of any lane with active(i) may meet capsule c of radius r at some
// t in [0, t_max(i)]: a cheap necessary condition for the exact tests, without divisions or
// square roots, so that the many callbacks for capsules a packet passes by return early. The
// capsule lies inside its infinite cylinder and within r of the slab between its nodes, so a
// ray that meets it at t has there a point inside the cylinder (the quadratic
// A t^2 + 2 B t + C is <= 0 somewhere in [0, t_max]: at an end, or at its vertex -B / A with
// B^2 >= A C) and a point with axial coordinate s = ow + t dw in [-r, length + r]. Both are
// tested for a capsule grown by kMayMeetPadding_m, far above rounding (~1e-12 m), so that no
// lane that the exact test finds meeting is ever rejected: the answer is the same, only
// sooner. Shadow segments use t_max = 1; camera rays the nearest hit so far.
constexpr double kMayMeetPadding_m = 1e-6;
template <typename Active, typename TMax>
inline __attribute__((always_inline)) bool MayMeetCapsule(const CylinderTerms& ct, unsigned n,
                                                          const Capsule& c,
                                                          const CapsuleOriginTerms& ot, double r,
                                                          Active active, TMax t_max) {
  constexpr double pad = kMayMeetPadding_m;
  const double C = ot.c_cylinder - pad * (2.0 * r + pad);  // |o_perp|^2 - (r + pad)^2
  const double s_low = -r - pad, s_high = c.length + r + pad, ow = ot.ow;
  std::int64_t may = 0;  // as wide as a double lane, so the loop vectorizes
  for (unsigned i = 0; i < n; ++i) {
    const double A = ct.a[i], B = ct.b[i], dw = ct.dw[i], t = t_max(i);
    const bool vertex_inside = (B <= 0.0) & (-B <= A * t) & (B * B - A * C >= 0.0);
    const bool cylinder = (C <= 0.0) | ((A * t + 2.0 * B) * t + C <= 0.0) | vertex_inside;
    const double s0 = ow, s1 = ow + t * dw;
    const bool slab = ((s0 >= s_low) | (s1 >= s_low)) & ((s0 <= s_high) | (s1 <= s_high));
    may += active(i) & cylinder & slab ? 1 : 0;
  }
  return may != 0;
}

// CommitNearest for the n lanes of a contiguous callback, without branches: lanes whose entry
// t[i] is nearer than their best so far take it; ties with the best so far (rare: a joint
// entered through its shared ball) go through CommitNearest afterwards. The ray's tfar only
// culls boxes, so it is set to t rounded up to float by a relative margin (kTfarMargin >
// float's 2^-24 rounding) rather than to the next float up: any upper bound gives the same
// hit, as the nearest entry is kept in double whatever the order of visits.
constexpr double kTfarMargin = 1.0 + 0x1.0p-22;
inline __attribute__((always_inline)) void CommitNearerLanes(
    const RTCIntersectFunctionNArguments* args, RTCRayN* ray, unsigned n, std::size_t first,
    const double* t) {
  auto* context = reinterpret_cast<TubeContext*>(args->context);
  float* tfar = &RTCRayN_tfar(ray, n, 0);
  double* best_t = context->best_t + first;
  unsigned* best_geometry = context->best_geometry + first;
  unsigned* best_primitive = context->best_primitive + first;
  const int* valid = args->valid;
  const unsigned geometry = args->geomID, primitive = args->primID;
  std::int64_t ties = 0;  // as wide as a double lane, so the loop vectorizes
  for (unsigned i = 0; i < n; ++i) {
    const double best = best_t[i];
    const bool active = valid[i] == -1;
    const bool take = active & (t[i] < best);
    ties += active & (t[i] == best) & (t[i] < std::numeric_limits<double>::infinity()) ? 1 : 0;
    best_t[i] = take ? t[i] : best;
    best_geometry[i] = take ? geometry : best_geometry[i];
    best_primitive[i] = take ? primitive : best_primitive[i];
    tfar[i] = take ? static_cast<float>(t[i] * kTfarMargin) : tfar[i];
  }
  if (ties == 0) return;
  for (unsigned i = 0; i < n; ++i) {
    if (valid[i] == -1 && t[i] == best_t[i] && t[i] < std::numeric_limits<double>::infinity()) {
      CommitNearest(args, i, static_cast<unsigned>(first + i), t[i]);
    }
  }
}

inline __attribute__((always_inline)) void CapsuleIntersectBody(
    const RTCIntersectFunctionNArguments* args) {
  const auto* tube = static_cast<const TubeCapsules*>(args->geometryUserPtr);
  auto* context = reinterpret_cast<TubeContext*>(args->context);
  const Capsule& c = tube->segments[args->primID];
  const unsigned n = args->N;
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, n);
  const LaneRays rays(ray, args->valid, n);
  const CapsuleOriginTerms& ot = context->origin_terms[args->geomID][args->primID];
  CylinderTerms ct;
  ct.Compute(*context, rays, n, c, ot);
  alignas(64) double gathered[kLanes];
  const double* best = context->best_t + rays.first;
  if (!rays.contiguous) {
    for (unsigned i = 0; i < n; ++i) gathered[i] = context->best_t[rays.ids[i]];
    best = gathered;
  }
  constexpr double kFar = 1e30;  // stands for +inf, so that no lane computes inf * 0
  const int* valid = args->valid;
  if (!MayMeetCapsule(
          ct, n, c, ot, tube->radius_m, [valid](unsigned i) { return valid[i] == -1; },
          [best](unsigned i) { return best[i] < kFar ? best[i] * (1.0 + 1e-9) : kFar; })) {
    return;
  }
  alignas(64) double t[kLanes];
  CapsuleEntries(ct, n, c, ot, t);
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // Only the ids are kept: depth and normal come from the capsule itself (CastBlock).
  if (rays.contiguous) {
    CommitNearerLanes(args, ray, n, rays.first, t);
    return;
  }
  for (unsigned i = 0; i < n; ++i) {
    const unsigned id = rays.ids[i];
    if (args->valid[i] == -1 && t[i] < kInf && t[i] <= context->best_t[id]) {
      CommitNearest(args, i, id, t[i]);
    }
  }
}

inline __attribute__((always_inline)) void CapsuleOccludedBody(
    const RTCOccludedFunctionNArguments* args) {
  const auto* tube = static_cast<const TubeCapsules*>(args->geometryUserPtr);
  const auto* context = reinterpret_cast<const TubeContext*>(args->context);
  const Capsule& c = tube->segments[args->primID];
  const unsigned n = args->N;
  const unsigned geometry = args->geomID, primitive = args->primID;
  const LaneRays rays(args->ray, args->valid, n);
  // The lanes this capsule may block: active and not starting on it. All 32-bit, so the loop
  // vectorizes.
  alignas(64) std::int32_t tested[kLanes];
  std::int32_t any = 0;
  for (unsigned i = 0; i < n; ++i) {
    const std::size_t id = rays.contiguous ? rays.first + i : rays.ids[i];  // invariant test
    const bool own =
        (context->start_geometry[id] == geometry) & (context->start_segment[id] == primitive);
    tested[i] = (args->valid[i] == -1) & !own;
    any |= tested[i];
  }
  if (!any) return;
  const CapsuleOriginTerms& ot = context->origin_terms[geometry][primitive];
  CylinderTerms ct;
  ct.Compute(*context, rays, n, c, ot);
  if (!MayMeetCapsule(
          ct, n, c, ot, tube->radius_m, [&tested](unsigned i) { return tested[i] != 0; },
          [](unsigned) { return kShadowRayEnd; })) {
    return;
  }
  alignas(64) std::int64_t meets[kLanes];  // as wide as a double: one SIMD lane each
  SegmentsMeetCapsule(ct, n, c, ot, meets);
  float* tfar = &RTCRayN_tfar(args->ray, n, 0);
  for (unsigned i = 0; i < n; ++i) {
    tfar[i] = tested[i] & (meets[i] != 0) ? -std::numeric_limits<float>::infinity() : tfar[i];
  }
}

}  // namespace tangle::sensor_internal
