#include "tangle/sim/sensor.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <string>

#include "tangle/scenes/error.h"
#include "tangle/scenes/limits.h"
#include "tangle/scenes/random.h"

namespace tangle {
namespace {

constexpr int kBlock = 4;                  // a packet is a 4 x 4 pixel block: 16 coherent rays
constexpr int kLanes = kBlock * kBlock;
constexpr int kTileBlocksY = 4;            // a TBB task renders 16 x 32 pixels
constexpr int kTileBlocksX = 8;
// Hit points are computed in float from ~1 m coordinates (error ~1e-7 m); starting the
// projector ray 0.1 mm off the surface avoids re-hitting it, and is far below the 0.3 mm
// pixel footprint at 0.85 m, so no real occluder can hide in the gap.
constexpr float kShadowOffset_m = 1e-4f;
constexpr int kMaxLabels = 65535;
constexpr double kPi = 3.14159265358979323846;

enum PixelState : std::uint8_t {
  kMiss = 0,        // camera ray hits nothing
  kLit = 1,         // hit, lit by the projector, within range: measured before noise
  kShadowed = 2,    // hit, the projector does not see it
  kOutOfRange = 3,  // hit, lit, depth outside [min_range_m, max_range_m]
  kDropped = 4,     // lit and in range, removed by the grazing-incidence dropout
};

// Counter-based random numbers (SplitMix64 finalizer): draw k of pixel i depends only on
// (base, i, k), so the frame is independent of the thread count and of the tiling, and each
// noise part has its own draws (switching one part off leaves the others unchanged).
inline std::uint64_t Mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

class PixelRandom {
 public:
  PixelRandom(std::uint64_t base, std::uint64_t pixel)
      : state_(Mix64(base ^ (pixel * 0x9E3779B97F4A7C15ull))) {}
  std::uint64_t Bits(std::uint64_t draw) const {
    return Mix64(state_ + (draw + 1) * 0x9E3779B97F4A7C15ull);
  }
  /// Uniform in [0, 1).
  double Uniform(std::uint64_t draw) const {
    return static_cast<double>(Bits(draw) >> 11) * 0x1.0p-53;
  }
  /// Standard normal from draw `draw`, by the inverse normal CDF (Acklam's rational
  /// approximation, relative error < 1.2e-9): one draw, and no log or cos for 95 % of the
  /// draws, which matters at 2.3 M pixels per frame.
  double Normal(std::uint64_t draw) const {
    const double p = (static_cast<double>(Bits(draw) >> 11) + 0.5) * 0x1.0p-53;  // (0, 1)
    return InverseNormalCdf(p);
  }

  static double InverseNormalCdf(double p) {
    constexpr double a[6] = {-3.969683028665376e+01, 2.209460984245205e+02,
                             -2.759285104469687e+02, 1.383577518672690e+02,
                             -3.066479806614716e+01, 2.506628277459239e+00};
    constexpr double b[5] = {-5.447609879822406e+01, 1.615858368580409e+02,
                             -1.556989798598866e+02, 6.680131188771972e+01,
                             -1.328068155288572e+01};
    constexpr double c[6] = {-7.784894002430293e-03, -3.223964580411365e-01,
                             -2.400758277161838e+00, -2.549732539343734e+00,
                             4.374664141464968e+00, 2.938163982698783e+00};
    constexpr double d[4] = {7.784695709041462e-03, 3.224671290700398e-01,
                             2.445134137142996e+00, 3.754408661907416e+00};
    constexpr double kLow = 0.02425;
    if (p > kLow && p < 1.0 - kLow) {
      const double q = p - 0.5, r = q * q;
      return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
             (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
    }
    const double tail = p <= kLow ? p : 1.0 - p;
    const double q = std::sqrt(-2.0 * std::log(tail));
    const double x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
                     ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
    return p <= kLow ? x : -x;
  }

 private:
  std::uint64_t state_;
};

// Fixed draw numbers per noise part.
enum Draw : std::uint64_t {
  kDrawDropout = 0,
  kDrawFlying = 1,
  kDrawFlyingWeight = 2,
  kDrawAxial = 3,
  kDrawOutlier = 5,
  kDrawOutlierOffset = 6,
  kDrawGray = 7,
};

// The intensity image (Capture::gray): the projector is the only light (a structured-light
// sensor's camera sees its own pattern; the room is dark to it), every surface Lambertian, so
// the camera receives albedo * cos(projector incidence) / (distance to the projector)^2.
// Exposure: a white surface facing the projector at the noise model's reference distance z_ref
// (1.2 m, the Zivid One Plus L's nominal working distance) gives kGrayAtReference, chosen so
// that in the paper's setup (camera 0.85 m above the floor) a tube at the rim of the 20 cm bin
// reads ~245, just short of saturation; tubes on the floor read ~150, the floor ~65.
// Albedos: light grey PVC conduit, dark grey polypropylene bin.
constexpr double kAlbedoTube = 0.75;
constexpr double kAlbedoBin = 0.35;
constexpr double kGrayAtReference = 96.0;  // [gray level] albedo 1, normal incidence, z_ref
// Read noise of the camera, about one level of 8 bits: one 64-bit hash cut into four 16-bit
// uniforms, whose centred sum times sqrt(3) has unit variance (nearly Gaussian, and far
// cheaper than an inverse CDF at 2.3 M pixels per frame).
constexpr double kGrayNoiseLevels = 1.0;  // [gray level] standard deviation

struct FrameSetup;
struct ShadedLanes;
// ShadedLanes' arithmetic, compiled per instruction set like the capsule callbacks.
using ShadeFunction = void (*)(ShadedLanes* lanes, const FrameSetup& f, int n);
// The shading kernel for the capsule kernels' instruction set (CapsuleKernels::isa).
ShadeFunction ShadeKernel(const char* isa);

struct FrameSetup {
  CameraIntrinsics intrinsics;
  Mat3 R_world_camera;
  Vec3 camera_world;
  Vec3 projector_world;
  bool projector_shadowing = true;
  double min_range_m = 0.0;
  double max_range_m = 0.0;
  int blocks_x = 0;
  int blocks_y = 0;
  // Without distortion the camera ray of pixel (u, v) is (x_of_u[u], y_of_v[v], 1).
  std::vector<double> x_of_u, y_of_v;
  ShadeFunction shade = nullptr;

  Vec3 Ray(int u, int v) const {
    if (x_of_u.empty()) return PixelRay(intrinsics, u, v);
    return {x_of_u[static_cast<std::size_t>(u)], y_of_v[static_cast<std::size_t>(v)], 1.0};
  }
};

// kernel_isa: the simulator's CapsuleKernels::isa, so that shading runs at the same width.
FrameSetup MakeFrameSetup(const SensorSpec& sensor, const char* kernel_isa) {
  FrameSetup f;
  f.shade = ShadeKernel(kernel_isa);
  f.intrinsics = sensor.intrinsics;
  f.R_world_camera = sensor.T_world_camera.linear();
  f.camera_world = sensor.T_world_camera.translation();
  f.projector_world = (sensor.T_world_camera * sensor.T_camera_projector).translation();
  f.projector_shadowing = sensor.projector_shadowing;
  f.min_range_m = sensor.min_range_m;
  f.max_range_m = sensor.max_range_m;
  f.blocks_x = (sensor.intrinsics.width + kBlock - 1) / kBlock;
  f.blocks_y = (sensor.intrinsics.height + kBlock - 1) / kBlock;
  const CameraIntrinsics& in = sensor.intrinsics;
  if (!in.HasDistortion()) {
    // Pad to whole blocks: lanes beyond the image edge read these but cast no ray.
    for (int u = 0; u < f.blocks_x * kBlock; ++u) f.x_of_u.push_back((u - in.cx) / in.fx);
    for (int v = 0; v < f.blocks_y * kBlock; ++v) f.y_of_v.push_back((v - in.cy) / in.fy);
  }
  return f;
}

// Tubes are rendered exactly as the union of capsules of the physics model (DESIGN §4): each
// segment's capsule is one primitive of an Embree user geometry (one geometry per tube), with
// its bounding box for the BVH and a callback that intersects the ray with the capsule itself
// in double precision; the bin's five boxes are one more user geometry (BinBoxes). A camera
// ray keeps, per lane, the nearest hit found so far (best_t); the committed tfar is that hit
// rounded up to float, so traversal visits every box that could still hold a nearer hit and
// ends with the exact first entry into the union of all capsules and the bin. Embree only
// culls boxes (conservatively, see kBoxPadding_m): every number of a frame is computed here.
// Measured here (sensor_bench, 30 tubes, 1920 x 1200, projector pass and noise, 1 thread,
// CPU per frame): 0.33 s, where triangle shells (a 12-sided prism around each capsule whose
// hits an exact-capsule filter checked) took 0.55 s, most of it in the filter calls; Embree's
// round linear curves, exact capsules too, were 6 x slower than the shells.
// Shadow rays run from the surface point (t = 0) to the projector centre (t = 1).
constexpr double kShadowRayEnd = 1.0;
// Box padding: Embree's float box tests must never cull a capsule the double test would hit.
constexpr double kBoxPadding_m = 1e-6;

struct Capsule {
  Vec3 a, b;
  Vec3 w;             // unit axis a -> b
  double length = 0;  // |b - a|
};

struct TubeCapsules {
  double radius_m = 0.0;
  std::vector<Capsule> segments;  // world frame; primitive id = segment index
};

struct OriginTerms;

// The rays of one packet in double precision, for the capsule callbacks (indexed by ray id).
// All rays of a packet share their origin: camera rays start at the camera centre, and a
// shadow ray is tested as the segment from the projector centre to the ray's start point (the
// same segment, so the same answer). So a callback computes the origin's terms once per
// capsule, not once per ray, and the per-ray part is a short branch-free loop.
struct TubeContext {
  RTCIntersectContext base;  // first member: Embree hands the callbacks a pointer to it
  Vec3 origin;
  // Camera rays: direction (z = 1 in the camera frame). Shadow rays: start point - origin.
  alignas(64) double dir_x[kLanes];
  alignas(64) double dir_y[kLanes];
  alignas(64) double dir_z[kLanes];
  // Camera rays: the nearest hit so far (capsule entry or bin face), exact; the ray's tfar is
  // this rounded up to float. Its geometry and primitive (RTC_INVALID_GEOMETRY_ID: none yet),
  // and for a bin face the outward normal, as 1 + axis, negated for the face at the lower side.
  double best_t[kLanes];
  unsigned best_geometry[kLanes];
  unsigned best_primitive[kLanes];
  int best_face[kLanes];
  // Shadow rays: the capsule the ray starts on. A ray leaving a convex capsule towards a
  // projector its surface faces cannot enter it again, so it is not tested.
  unsigned start_geometry[kLanes];
  unsigned start_segment[kLanes];
  // The OriginTerms of every capsule for `origin`: origin_terms[geometry][primitive].
  const std::vector<OriginTerms>* origin_terms = nullptr;
};

// The terms of capsule c that depend only on the shared origin o.
struct OriginTerms {
  Vec3 o_perp;            // o - a without its part along w
  double ow = 0;          // (o - a) . w
  double c_cylinder = 0;  // |o_perp|^2 - r^2: <= 0 inside the infinite cylinder
  Vec3 oc[2];             // o - a, o - b
  double c_ball[2] = {0, 0};
};

OriginTerms MakeOriginTerms(const Vec3& o, const Capsule& c, double r) {
  OriginTerms ot;
  const Vec3 oa = o - c.a;
  ot.ow = oa.dot(c.w);
  ot.o_perp = oa - ot.ow * c.w;
  ot.c_cylinder = ot.o_perp.squaredNorm() - r * r;
  ot.oc[0] = oa;
  ot.oc[1] = o - c.b;
  for (int e = 0; e < 2; ++e) ot.c_ball[e] = ot.oc[e].squaredNorm() - r * r;
  return ot;
}

// The OriginTerms of every capsule of every tube for origin o, made once per frame: every ray
// of a frame starts at the camera centre or (as tested) the projector centre.
std::vector<std::vector<OriginTerms>> MakeOriginTable(
    const Vec3& o, const std::vector<const TubeCapsules*>& tubes) {
  std::vector<std::vector<OriginTerms>> table;
  table.reserve(tubes.size());
  for (const TubeCapsules* tube : tubes) {
    std::vector<OriginTerms>& terms = table.emplace_back();
    terms.reserve(tube->segments.size());
    for (const Capsule& c : tube->segments) {
      terms.push_back(MakeOriginTerms(o, c, tube->radius_m));
    }
  }
  return table;
}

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
                                              const OriginTerms& ot) {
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
    const double wx = c.w.x(), wy = c.w.y(), wz = c.w.z();
    const double px = ot.o_perp.x(), py = ot.o_perp.y(), pz = ot.o_perp.z();
    const double cc = ot.c_cylinder;
    for (unsigned i = 0; i < n; ++i) {
      const double d_w = dx[i] * wx + dy[i] * wy + dz[i] * wz;
      const double qx = dx[i] - d_w * wx, qy = dy[i] - d_w * wy, qz = dz[i] - d_w * wz;
      const double aa = qx * qx + qy * qy + qz * qz;
      const double bb = px * dx[i] + py * dy[i] + pz * dz[i];  // o_perp . d = o_perp . d_perp
      dw[i] = d_w;
      a[i] = aa;
      b[i] = bb;
      disc[i] = bb * bb - aa * cc;
    }
  }
};

// The smaller root of A t^2 + 2 B t + C given sq = sqrt(B^2 - A C), without cancellation:
// C / (sq - B) for B < 0, else (-B - sq) / A. The operands are selected before the one
// division, so that SIMD lanes need no branch.
inline __attribute__((always_inline)) double SmallerRoot(double A, double B, double C,
                                                         double sq) {
  return (B < 0.0 ? C : -B - sq) / (B < 0.0 ? sq - B : A);
}

// The entry t >= 0 of o + t d into the ball with centre e (o - e = oe, b = oe . d) and
// c_ball = |oe|^2 - r^2, +inf if none: the smaller root of dd t^2 + 2 b t + c_ball.
inline __attribute__((always_inline)) double BallEntry(double b, double dd, double c_ball) {
  const double disc = b * b - dd * c_ball;
  const double t = SmallerRoot(dd, b, c_ball, std::sqrt(std::max(disc, 0.0)));
  return (disc >= 0.0) & (t >= 0.0) ? t : std::numeric_limits<double>::infinity();
}

// The entry t >= 0 of each lane's ray o + t d into capsule c (o outside it), +inf if none,
// into t[0..n). The capsule is convex, so a ray enters it once: on the lateral surface when
// the infinite cylinder's entry lies between the nodes, else on the ball at that side (the end
// discs lie inside the balls), or not at all. The lanes run without branches (operands are
// selected, not branched on), so that the compiler keeps them in SIMD registers at two roots
// per lane; a ray along the axis (A = 0, which may enter either ball)
// is redone on its own afterwards.
inline __attribute__((always_inline)) void CapsuleEntries(const CylinderTerms& ct, unsigned n,
                                                          const Capsule& c, const OriginTerms& ot,
                                                          double* t) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const double cc = ot.c_cylinder, ow = ot.ow, length = c.length;
  const double e0x = ot.oc[0].x(), e0y = ot.oc[0].y(), e0z = ot.oc[0].z(), c0 = ot.c_ball[0];
  const double e1x = ot.oc[1].x(), e1y = ot.oc[1].y(), e1z = ot.oc[1].z(), c1 = ot.c_ball[1];
  std::int64_t along_axis = 0;  // a count, as wide as a double lane, so the loop vectorizes
  for (unsigned i = 0; i < n; ++i) {
    const double A = ct.a[i], B = ct.b[i], disc = ct.disc[i];
    // The infinite cylinder's entry.
    const double t_side = SmallerRoot(A, B, cc, std::sqrt(std::max(disc, 0.0)));
    const double s = ow + t_side * ct.dw[i];
    const bool cylinder = A > 0.0;
    const bool side = cylinder & (s >= 0.0) & (s <= length);
    // Else the ball at the side the cylinder's entry lies past.
    const bool low = s < 0.0;
    const double ex = low ? e0x : e1x, ey = low ? e0y : e1y, ez = low ? e0z : e1z;
    const double dx = ct.dx[i], dy = ct.dy[i], dz = ct.dz[i];
    const double dd = dx * dx + dy * dy + dz * dz;
    const double t_ball = BallEntry(ex * dx + ey * dy + ez * dz, dd, low ? c0 : c1);
    const double t_capsule = side ? (t_side >= 0.0 ? t_side : kInf) : t_ball;
    t[i] = disc < 0.0 ? kInf : t_capsule;
    along_axis += !cylinder & (disc >= 0.0) ? 1 : 0;
  }
  if (along_axis == 0) return;
  for (unsigned i = 0; i < n; ++i) {
    if (ct.a[i] > 0.0 || ct.disc[i] < 0.0) continue;
    const double dx = ct.dx[i], dy = ct.dy[i], dz = ct.dz[i];
    const double dd = dx * dx + dy * dy + dz * dz;
    const double t0 = BallEntry(e0x * dx + e0y * dy + e0z * dz, dd, c0);
    const double t1 = BallEntry(e1x * dx + e1y * dy + e1z * dz, dd, c1);
    t[i] = t1 < t0 ? t1 : t0;
  }
}

// Whether the segment o + t d, t in [0, 1], of each lane meets capsule c (touching counts),
// into meets[0..n) (0 or 1): the part inside both the infinite cylinder and the slab between
// the nodes, else either ball. Branch-free like CapsuleEntries (bools combined with & and |:
// the short-circuit forms are branches the vectorizer gives up on).
inline __attribute__((always_inline)) void SegmentsMeetCapsule(const CylinderTerms& ct,
                                                               unsigned n, const Capsule& c,
                                                               const OriginTerms& ot,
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
                                                          const OriginTerms& ot, double r,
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

// The smallest float >= t, for t >= 0 finite (the next float up is the next bit pattern).
inline float FloatAtLeast(double t) {
  float f = static_cast<float>(t);
  if (f < t) {
    std::uint32_t bits;
    std::memcpy(&bits, &f, sizeof(bits));
    ++bits;
    std::memcpy(&f, &bits, sizeof(bits));
  }
  return f;
}

// The float box Embree culls with: [lo, hi] grown by kBoxPadding_m and rounded outwards.
void SetPaddedBounds(const Vec3& lo, const Vec3& hi, RTCBounds* b) {
  const float inf = std::numeric_limits<float>::infinity();
  b->lower_x = std::nextafter(static_cast<float>(lo.x() - kBoxPadding_m), -inf);
  b->lower_y = std::nextafter(static_cast<float>(lo.y() - kBoxPadding_m), -inf);
  b->lower_z = std::nextafter(static_cast<float>(lo.z() - kBoxPadding_m), -inf);
  b->upper_x = std::nextafter(static_cast<float>(hi.x() + kBoxPadding_m), inf);
  b->upper_y = std::nextafter(static_cast<float>(hi.y() + kBoxPadding_m), inf);
  b->upper_z = std::nextafter(static_cast<float>(hi.z() + kBoxPadding_m), inf);
}

void CapsuleBounds(const RTCBoundsFunctionArguments* args) {
  const auto* tube = static_cast<const TubeCapsules*>(args->geometryUserPtr);
  const Capsule& c = tube->segments[args->primID];
  SetPaddedBounds(c.a.cwiseMin(c.b).array() - tube->radius_m,
                  c.a.cwiseMax(c.b).array() + tube->radius_m, args->bounds_o);
}

// Makes t (exact, double) the hit of lane i (ray id `id`) if it is the nearest so far. Ties
// (two capsules of a joint entered through their common ball, a tube resting on the floor)
// go to the lower (geometry, primitive), so the result does not depend on the traversal
// order. Returns whether t was committed.
inline bool CommitNearest(const RTCIntersectFunctionNArguments* args, unsigned i, unsigned id,
                          double t) {
  auto* context = reinterpret_cast<TubeContext*>(args->context);
  double& best = context->best_t[id];
  const unsigned g = context->best_geometry[id];
  if (!(t < best) &&
      !(t == best && g != RTC_INVALID_GEOMETRY_ID &&
        (args->geomID < g ||
         (args->geomID == g && args->primID < context->best_primitive[id])))) {
    return false;
  }
  best = t;
  RTCRayN_tfar(RTCRayHitN_RayN(args->rayhit, args->N), args->N, i) = FloatAtLeast(t);
  context->best_geometry[id] = args->geomID;
  context->best_primitive[id] = args->primID;
  return true;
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
  const OriginTerms& ot = context->origin_terms[args->geomID][args->primID];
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
    const bool own = (context->start_geometry[id] == geometry) &
                     (context->start_segment[id] == primitive);
    tested[i] = (args->valid[i] == -1) & !own;
    any |= tested[i];
  }
  if (!any) return;
  const OriginTerms& ot = context->origin_terms[geometry][primitive];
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

void CapsuleIntersectBaseline(const RTCIntersectFunctionNArguments* args) {
  CapsuleIntersectBody(args);
}
void CapsuleOccludedBaseline(const RTCOccludedFunctionNArguments* args) {
  CapsuleOccludedBody(args);
}

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define TANGLE_X86_KERNELS 1
// The capsule callbacks compiled for three instruction sets: the lane loops above then run 8,
// 4 or 2 rays per instruction. They compute the same bits: every lane is the same sequence of
// IEEE-rounded operations (no FMA contraction, see sim/CMakeLists.txt, and no reassociation),
// whatever the vector width. SensorDeterminism.FramesDoNotDependOnTheCpuKernels compares
// whole frames across the three; it cannot see a difference that every float output rounds
// away (with FMA contraction allowed it still passed), so the guarantee is the build flags.
__attribute__((target("avx512f"))) void CapsuleIntersectAvx512(
    const RTCIntersectFunctionNArguments* args) {
  CapsuleIntersectBody(args);
}
__attribute__((target("avx512f"))) void CapsuleOccludedAvx512(
    const RTCOccludedFunctionNArguments* args) {
  CapsuleOccludedBody(args);
}
__attribute__((target("avx2"))) void CapsuleIntersectAvx2(
    const RTCIntersectFunctionNArguments* args) {
  CapsuleIntersectBody(args);
}
__attribute__((target("avx2"))) void CapsuleOccludedAvx2(
    const RTCOccludedFunctionNArguments* args) {
  CapsuleOccludedBody(args);
}
#endif

struct CapsuleKernels {
  RTCIntersectFunctionN intersect;
  RTCOccludedFunctionN occluded;
  const char* isa;
};

// The widest kernels this CPU runs, capped by an "isa=" pin in the Embree configuration
// (sse2 / sse4.2 / avx: baseline, avx2: AVX2), so that pinning Embree's kernels pins tangle's.
CapsuleKernels ChooseCapsuleKernels(const std::string& embree_config) {
  std::string isa;
  const std::size_t at = embree_config.find("isa=");
  if (at != std::string::npos) {
    const std::size_t begin = at + 4;
    isa = embree_config.substr(begin, embree_config.find_first_of(", ", begin) - begin);
  }
#ifdef TANGLE_X86_KERNELS
  const bool pinned = !isa.empty();
  const bool avx512_allowed = !pinned || isa.find("avx512") != std::string::npos;
  __builtin_cpu_init();
  if (avx512_allowed && __builtin_cpu_supports("avx512f")) {
    return {CapsuleIntersectAvx512, CapsuleOccludedAvx512, "avx512f"};
  }
  if ((avx512_allowed || isa == "avx2") && __builtin_cpu_supports("avx2")) {
    return {CapsuleIntersectAvx2, CapsuleOccludedAvx2, "avx2"};
  }
#endif
  return {CapsuleIntersectBaseline, CapsuleOccludedBaseline, "baseline"};
}

struct BlockResult {
  std::array<int, kLanes> pixel;  // row-major index, -1 outside the image
  std::array<Vec3f, kLanes> ray;  // camera frame, z = 1
  std::array<float, kLanes> depth;
  std::array<std::uint16_t, kLanes> label;  // kLabelNothing on a miss
  std::array<float, kLanes> cos_camera;
  std::array<float, kLanes> cos_projector;
  std::array<float, kLanes> light_distance;  // [m] hit point to the light (projector)
  std::array<std::uint8_t, kLanes> state;
  int primary_rays = 0;
  int shadow_rays = 0;
};

// The camera rays of one pixel block as a packet. Made once per task: Aim sets the rays of
// each block, the fields that are the same for every ray of the frame are set here.
struct CameraPacket {
  alignas(64) int valid[kLanes];
  alignas(64) RTCRayHit16 rh;
  std::array<Vec3, kLanes> dir_world;
  TubeContext context;

  // `camera_terms`: MakeOriginTable for the camera centre.
  CameraPacket(const FrameSetup& f, const std::vector<std::vector<OriginTerms>>& camera_terms) {
    rtcInitIntersectContext(&context.base);
    context.origin_terms = camera_terms.data();
    context.base.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    context.origin = f.camera_world;
    for (int lane = 0; lane < kLanes; ++lane) {
      rh.ray.org_x[lane] = static_cast<float>(f.camera_world.x());
      rh.ray.org_y[lane] = static_cast<float>(f.camera_world.y());
      rh.ray.org_z[lane] = static_cast<float>(f.camera_world.z());
      rh.ray.time[lane] = 0.0f;
      rh.ray.mask[lane] = 0xFFFFFFFFu;
      rh.ray.id[lane] = static_cast<unsigned>(lane);
      rh.ray.flags[lane] = 0;
      rh.hit.geomID[lane] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][lane] = RTC_INVALID_GEOMETRY_ID;
    }
  }

  // The rays of pixel block (bx, by); `out` (may be null) gets their pixels and empty results.
  void Aim(const FrameSetup& f, int bx, int by, BlockResult* out) {
    const CameraIntrinsics& in = f.intrinsics;
    for (int lane = 0; lane < kLanes; ++lane) {
      const int u = bx * kBlock + lane % kBlock;
      const int v = by * kBlock + lane / kBlock;
      const bool inside = u < in.width && v < in.height;
      valid[lane] = inside ? -1 : 0;
      const Vec3 ray = f.Ray(u, v);
      if (out) {
        out->pixel[lane] = inside ? v * in.width + u : -1;
        out->state[lane] = kMiss;
        out->depth[lane] = 0.0f;
        out->label[lane] = kLabelNothing;
        out->ray[lane] = ray.cast<float>();
        if (inside) ++out->primary_rays;
      }
      context.best_t[lane] = std::numeric_limits<double>::infinity();
      context.best_geometry[lane] = RTC_INVALID_GEOMETRY_ID;
      dir_world[lane] = f.R_world_camera * ray;
      context.dir_x[lane] = dir_world[lane].x();
      context.dir_y[lane] = dir_world[lane].y();
      context.dir_z[lane] = dir_world[lane].z();
      rh.ray.dir_x[lane] = static_cast<float>(dir_world[lane].x());
      rh.ray.dir_y[lane] = static_cast<float>(dir_world[lane].y());
      rh.ray.dir_z[lane] = static_cast<float>(dir_world[lane].z());
      // Embree may ignore the valid mask (on CPUs without 16-wide packets it splits the
      // packet as a ray stream, where a ray is inactive when tnear > tfar), so inactive
      // lanes also get an empty segment.
      rh.ray.tnear[lane] = inside ? 0.0f : 1.0f;
      rh.ray.tfar[lane] = inside ? std::numeric_limits<float>::infinity() : 0.0f;
    }
  }
};

// Projector occlusion rays, up to one per lane. Made once per task; SetAll aims a whole
// packet.
struct ShadowPacket {
  alignas(64) int valid[kLanes];
  alignas(64) RTCRay16 ray;
  TubeContext context;
  int count = 0;

  // `projector_terms`: MakeOriginTable for the projector centre.
  ShadowPacket(const FrameSetup& f,
               const std::vector<std::vector<OriginTerms>>& projector_terms) {
    rtcInitIntersectContext(&context.base);
    context.origin_terms = projector_terms.data();
    context.base.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    context.origin = f.projector_world;
    for (int lane = 0; lane < kLanes; ++lane) {
      ray.time[lane] = 0.0f;
      ray.mask[lane] = 0xFFFFFFFFu;
      ray.id[lane] = static_cast<unsigned>(lane);
      ray.flags[lane] = 0;
      Deactivate(lane);
    }
  }
  // Sets every lane at once: a ray from hit i of `lanes` where cast[i] != 0, from the hit
  // point (on capsule start_geometry[i] / start_segment[i], if any) to the projector,
  // starting kShadowOffset_m off the surface; else an inactive lane.
  void SetAll(const FrameSetup& f, const ShadedLanes& lanes, const std::int32_t* cast,
              const unsigned* start_geometry, const unsigned* start_segment);
  // Casts the active rays; occluded[lane] says which were blocked (lanes without a ray:
  // false).
  void Cast(RTCScene scene, bool* occluded) {
    for (int lane = 0; lane < kLanes; ++lane) occluded[lane] = false;
    if (count == 0) return;
    rtcOccluded16(valid, scene, &context.base, &ray);
    for (int lane = 0; lane < kLanes; ++lane) {
      occluded[lane] = valid[lane] && ray.tfar[lane] < 0.0f;
    }
  }

 private:
  // An inactive ray that Embree accepts even when it ignores the valid mask (see
  // CameraPacket): finite data and an empty segment, tnear > tfar.
  void Deactivate(int lane) {
    valid[lane] = 0;
    context.dir_x[lane] = context.dir_y[lane] = context.dir_z[lane] = 0.0;
    context.start_geometry[lane] = context.start_segment[lane] = RTC_INVALID_GEOMETRY_ID;
    ray.org_x[lane] = ray.org_y[lane] = ray.org_z[lane] = 0.0f;
    ray.dir_x[lane] = ray.dir_y[lane] = 0.0f;
    ray.dir_z[lane] = 1.0f;
    ray.tnear[lane] = 1.0f;
    ray.tfar[lane] = 0.0f;
  }
};

// What the camera sees at up to kLanes hits: the cosines of the camera and projector
// incidence, and whether the point is measured before noise (kLit: needs a projector ray when
// shadowing is on), out of range, or faces away from the projector. Lane i is the camera ray
// with world direction d[i] hitting at t[i] a surface with normal n[i] (any length, either
// side). The lanes run in SIMD registers like the capsule kernels. Shared by the frame and the
// visibility pass, so both decide every pixel alike.
struct ShadedLanes {
  alignas(64) double dx[kLanes], dy[kLanes], dz[kLanes];  // inputs: d
  alignas(64) double t[kLanes];                           //         t
  alignas(64) double nx[kLanes], ny[kLanes], nz[kLanes];  //         n
  alignas(64) double cos_camera[kLanes], cos_projector[kLanes];
  alignas(64) double px[kLanes], py[kLanes], pz[kLanes];  // hit point
  alignas(64) double tx[kLanes], ty[kLanes], tz[kLanes];  // hit point -> projector centre
  alignas(64) double distance[kLanes];                    // |hit point -> projector centre|
  alignas(64) double state[kLanes];  // PixelState, as a double: SIMD selects need equal widths

  void Set(int i, const Vec3& d, double t_hit, const Vec3& n) {
    dx[i] = d.x(), dy[i] = d.y(), dz[i] = d.z();
    t[i] = t_hit;
    nx[i] = n.x(), ny[i] = n.y(), nz[i] = n.z();
  }
  Vec3 Point(int i) const { return {px[i], py[i], pz[i]}; }
  Vec3 ToProjector(int i) const { return {tx[i], ty[i], tz[i]}; }

  void Shade(const FrameSetup& f, int n) { f.shade(this, f, n); }
};

// kShadowing: f.projector_shadowing, as a constant so that no flag is tested in the loop.
template <bool kShadowing>
inline __attribute__((always_inline)) void ShadeLanes(ShadedLanes* lanes, const FrameSetup& f,
                                                      int n) {
  ShadedLanes& s = *lanes;
  const double cx = f.camera_world.x(), cy = f.camera_world.y(), cz = f.camera_world.z();
  const double qx = f.projector_world.x(), qy = f.projector_world.y();
  const double qz = f.projector_world.z();
  const double min_range = f.min_range_m, max_range = f.max_range_m;
  for (int i = 0; i < n; ++i) {
    const double dd = s.dx[i] * s.dx[i] + s.dy[i] * s.dy[i] + s.dz[i] * s.dz[i];
    const double inv_d = 1.0 / std::sqrt(dd);
    const double nn = s.nx[i] * s.nx[i] + s.ny[i] * s.ny[i] + s.nz[i] * s.nz[i];
    const double norm = std::sqrt(nn);
    double ux = nn > 0.0 ? s.nx[i] / norm : s.nx[i];
    double uy = nn > 0.0 ? s.ny[i] / norm : s.ny[i];
    double uz = nn > 0.0 ? s.nz[i] / norm : s.nz[i];
    double cos_c = -(ux * s.dx[i] + uy * s.dy[i] + uz * s.dz[i]) * inv_d;
    const bool back = cos_c < 0.0;  // face the camera: a normal may point either way
    ux = back ? -ux : ux;
    uy = back ? -uy : uy;
    uz = back ? -uz : uz;
    cos_c = back ? -cos_c : cos_c;
    s.cos_camera[i] = cos_c < 1.0 ? cos_c : 1.0;
    s.px[i] = cx + s.t[i] * s.dx[i];
    s.py[i] = cy + s.t[i] * s.dy[i];
    s.pz[i] = cz + s.t[i] * s.dz[i];
    s.tx[i] = qx - s.px[i];
    s.ty[i] = qy - s.py[i];
    s.tz[i] = qz - s.pz[i];
    s.distance[i] = std::sqrt(s.tx[i] * s.tx[i] + s.ty[i] * s.ty[i] + s.tz[i] * s.tz[i]);
    const double cos_p = (ux * s.tx[i] + uy * s.ty[i] + uz * s.tz[i]) / s.distance[i];
    // Without projector shadowing the projector is treated as co-located with the camera.
    s.cos_projector[i] = kShadowing ? (cos_p < 1.0 ? cos_p : 1.0) : s.cos_camera[i];
    const bool out_of_range = (s.t[i] < min_range) | (s.t[i] > max_range);
    const bool self_shadow = kShadowing && s.cos_projector[i] <= 0.0;  // faces away from it
    constexpr double kOut = kOutOfRange, kSelf = kShadowed, kOn = kLit;
    s.state[i] = out_of_range ? kOut : (self_shadow ? kSelf : kOn);
  }
}

inline __attribute__((always_inline)) void ShadeBody(ShadedLanes* lanes, const FrameSetup& f,
                                                     int n) {
  if (f.projector_shadowing) {
    ShadeLanes<true>(lanes, f, n);
  } else {
    ShadeLanes<false>(lanes, f, n);
  }
}
void ShadeBaseline(ShadedLanes* lanes, const FrameSetup& f, int n) { ShadeBody(lanes, f, n); }
#ifdef TANGLE_X86_KERNELS
__attribute__((target("avx512f"))) void ShadeAvx512(ShadedLanes* lanes, const FrameSetup& f,
                                                    int n) {
  ShadeBody(lanes, f, n);
}
__attribute__((target("avx2"))) void ShadeAvx2(ShadedLanes* lanes, const FrameSetup& f, int n) {
  ShadeBody(lanes, f, n);
}
#endif

ShadeFunction ShadeKernel(const char* isa) {
#ifdef TANGLE_X86_KERNELS
  if (std::strcmp(isa, "avx512f") == 0) return ShadeAvx512;
  if (std::strcmp(isa, "avx2") == 0) return ShadeAvx2;
#endif
  return ShadeBaseline;
}

// The loop runs in SIMD registers: every lane is written, a ray as Add writes it or an
// inactive lane (start_geometry / start_segment: RTC_INVALID_GEOMETRY_ID for lanes without a
// hit).
void ShadowPacket::SetAll(const FrameSetup& f, const ShadedLanes& lanes,
                          const std::int32_t* cast, const unsigned* start_geometry,
                          const unsigned* start_segment) {
  const double qx = f.projector_world.x(), qy = f.projector_world.y();
  const double qz = f.projector_world.z();
  std::int32_t cast_count = 0;
  for (int i = 0; i < kLanes; ++i) {
    // A lane without a ray keeps its (finite) data and gets an empty segment, as in
    // Deactivate: only three fields are selected, so the loop needs no branches.
    const bool on = cast[i] != 0;
    const double tnear = kShadowOffset_m / lanes.distance[i];
    valid[i] = on ? -1 : 0;
    cast_count += on ? 1 : 0;
    ray.org_x[i] = static_cast<float>(lanes.px[i]);
    ray.org_y[i] = static_cast<float>(lanes.py[i]);
    ray.org_z[i] = static_cast<float>(lanes.pz[i]);
    ray.dir_x[i] = static_cast<float>(lanes.tx[i]);
    ray.dir_y[i] = static_cast<float>(lanes.ty[i]);
    ray.dir_z[i] = static_cast<float>(lanes.tz[i]);
    ray.tnear[i] = on ? static_cast<float>(tnear) : 1.0f;
    ray.tfar[i] = on ? static_cast<float>(kShadowRayEnd) : 0.0f;
    context.dir_x[i] = lanes.px[i] + tnear * lanes.tx[i] - qx;
    context.dir_y[i] = lanes.py[i] + tnear * lanes.ty[i] - qy;
    context.dir_z[i] = lanes.pz[i] + tnear * lanes.tz[i] - qz;
    context.start_geometry[i] = start_geometry[i];
    context.start_segment[i] = start_segment[i];
  }
  count = cast_count;
}

// Normal of capsule c at surface point p (not normalized).
Vec3 CapsuleNormal(const Capsule& c, const Vec3& p) {
  return p - (c.a + std::clamp((p - c.a).dot(c.w), 0.0, c.length) * c.w);
}

// Camera rays of block (bx, by) against the whole scene (tubes, then the bin as geometry
// bin_geometry), then the projector occlusion rays of their hits.
void CastBlock(RTCScene scene, unsigned bin_geometry,
               const std::vector<const TubeCapsules*>& tubes, const FrameSetup& f, int bx,
               int by, CameraPacket* camera_packet, ShadowPacket* shadow_packet,
               BlockResult* out) {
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

// Visibility pass for block (bx, by) and tube k: adds to *count the pixels at which tube k
// alone would be measured — CastBlock's decisions with only tube k in the scene. `tube_scene`
// holds tube k alone (its geometry id 0), and the packets' origin tables point at tube k's
// terms, so the camera rays find the first entry into tube k (the nearest, ties to the lower
// segment, as in the frame), shaded by the same kernel, and only tube k may block the
// projector ray.
void CountTubeBlock(RTCScene tube_scene, const TubeCapsules& tube, const FrameSetup& f, int bx,
                    int by, CameraPacket* camera_packet, ShadowPacket* shadow_packet,
                    int* count) {
  CameraPacket& camera = *camera_packet;
  ShadowPacket& shadow = *shadow_packet;
  camera.Aim(f, bx, by, nullptr);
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
    s.Set(lane, d, t,
          CapsuleNormal(tube.segments[camera.context.best_primitive[lane]],
                        f.camera_world + t * d));
  }
  if (!any) return;
  s.Shade(f, kLanes);
  alignas(64) std::int32_t lit[kLanes];
  alignas(64) unsigned start_geometry[kLanes], start_segment[kLanes];
  for (int lane = 0; lane < kLanes; ++lane) {
    lit[lane] = hit[lane] && s.state[lane] == kLit;
    start_geometry[lane] = hit[lane] ? 0u : RTC_INVALID_GEOMETRY_ID;
    start_segment[lane] =
        hit[lane] ? camera.context.best_primitive[lane] : RTC_INVALID_GEOMETRY_ID;
  }
  bool occluded[kLanes] = {};
  if (f.projector_shadowing) {
    shadow.SetAll(f, s, lit, start_geometry, start_segment);
    shadow.Cast(tube_scene, occluded);
  }
  for (int lane = 0; lane < kLanes; ++lane) *count += lit[lane] && !occluded[lane] ? 1 : 0;
}

// The bin as five axis-aligned boxes (DESIGN §3: inside floor top at z = 0), one Embree user
// geometry whose callbacks intersect the boxes in double precision like the capsules. So no
// depth, normal or shadow of a frame comes from Embree's float kernels, which Embree picks by
// CPU (SSE, AVX2, AVX-512): a frame does not depend on them, as it does not on the thread count.
struct BinBoxes {
  std::array<std::array<Vec3, 2>, 5> boxes;  // lower, upper corner

  explicit BinBoxes(const Bin& bin) {
    const double hl = bin.length_m / 2, hw = bin.width_m / 2, t = bin.wall_thickness_m;
    const double ft = bin.floor_thickness_m, h = bin.height_m;
    boxes = {{
        {Vec3(-hl - t, -hw - t, -ft), Vec3(hl + t, hw + t, 0.0)},  // floor slab
        {Vec3(-hl - t, hw, 0.0), Vec3(hl + t, hw + t, h)},         // wall at +y
        {Vec3(-hl - t, -hw - t, 0.0), Vec3(hl + t, -hw, h)},       // wall at -y
        {Vec3(hl, -hw, 0.0), Vec3(hl + t, hw, h)},                 // wall at +x
        {Vec3(-hl - t, -hw, 0.0), Vec3(-hl, hw, h)},               // wall at -x
    }};
  }
};

// Where o + t d is inside box [lo, hi] (slab test): t in [t_in, t_out], empty when
// t_in > t_out; `axis` is the axis of the face it enters through (lowest axis on ties).
struct SlabSpan {
  double t_in = -std::numeric_limits<double>::infinity();
  double t_out = std::numeric_limits<double>::infinity();
  int axis = -1;
};

SlabSpan Slabs(const Vec3& o, const Vec3& d, const Vec3& lo, const Vec3& hi) {
  SlabSpan span;
  for (int k = 0; k < 3; ++k) {
    if (d[k] == 0.0) {
      if (o[k] < lo[k] || o[k] > hi[k]) span.t_in = std::numeric_limits<double>::infinity();
      continue;
    }
    double t0 = (lo[k] - o[k]) / d[k], t1 = (hi[k] - o[k]) / d[k];
    if (t0 > t1) std::swap(t0, t1);
    if (t0 > span.t_in) {
      span.t_in = t0;
      span.axis = k;
    }
    span.t_out = std::min(span.t_out, t1);
  }
  return span;
}

void BinBounds(const RTCBoundsFunctionArguments* args) {
  const auto* bin = static_cast<const BinBoxes*>(args->geometryUserPtr);
  const auto& box = bin->boxes[args->primID];
  SetPaddedBounds(box[0], box[1], args->bounds_o);
}

// Camera rays: the entry into the box (the camera is outside the bin's walls and floor), with
// the face as best_face.
void BinIntersect(const RTCIntersectFunctionNArguments* args) {
  const auto* bin = static_cast<const BinBoxes*>(args->geometryUserPtr);
  auto* context = reinterpret_cast<TubeContext*>(args->context);
  const auto& box = bin->boxes[args->primID];
  const unsigned n = args->N;
  RTCRayN* ray = RTCRayHitN_RayN(args->rayhit, n);
  for (unsigned i = 0; i < n; ++i) {
    if (args->valid[i] != -1) continue;
    const unsigned id = RTCRayN_id(ray, n, i);
    const Vec3 d(context->dir_x[id], context->dir_y[id], context->dir_z[id]);
    const SlabSpan span = Slabs(context->origin, d, box[0], box[1]);
    if (span.axis < 0 || !(span.t_in <= span.t_out) || span.t_in < 0.0) continue;
    if (!CommitNearest(args, i, id, span.t_in)) continue;
    context->best_face[id] = d[span.axis] > 0.0 ? -(span.axis + 1) : span.axis + 1;
  }
}

// Shadow rays: whether the segment from the projector to the ray's start point meets the box
// (touching counts). The start point is kShadowOffset_m off the surface towards the
// projector, so outside the box it lies on, and a segment between two points outside a box
// may still cross it (a wall between a floor point and the projector).
void BinOccluded(const RTCOccludedFunctionNArguments* args) {
  const auto* bin = static_cast<const BinBoxes*>(args->geometryUserPtr);
  const auto* context = reinterpret_cast<const TubeContext*>(args->context);
  const auto& box = bin->boxes[args->primID];
  const unsigned n = args->N;
  for (unsigned i = 0; i < n; ++i) {
    if (args->valid[i] != -1) continue;
    const unsigned id = RTCRayN_id(args->ray, n, i);
    const Vec3 d(context->dir_x[id], context->dir_y[id], context->dir_z[id]);
    const SlabSpan span = Slabs(context->origin, d, box[0], box[1]);
    if (span.t_in <= span.t_out && span.t_out >= 0.0 && span.t_in <= 1.0) {
      RTCRayN_tfar(args->ray, n, i) = -std::numeric_limits<float>::infinity();
    }
  }
}

// An Embree user geometry of `count` primitives whose callbacks get `data`; returns its id.
unsigned AddUserGeometry(RTCDevice device, RTCScene scene, std::size_t count, const void* data,
                         RTCBoundsFunction bounds, RTCIntersectFunctionN intersect,
                         RTCOccludedFunctionN occluded) {
  RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
  rtcSetGeometryUserPrimitiveCount(geometry, static_cast<unsigned>(count));
  rtcSetGeometryUserData(geometry, const_cast<void*>(data));
  rtcSetGeometryBoundsFunction(geometry, bounds, nullptr);
  rtcSetGeometryIntersectFunction(geometry, intersect);
  rtcSetGeometryOccludedFunction(geometry, occluded);
  rtcCommitGeometry(geometry);
  const unsigned id = rtcAttachGeometry(scene, geometry);
  rtcReleaseGeometry(geometry);
  return id;
}

// `bin` must outlive the scene.
unsigned AddBinGeometry(RTCDevice device, RTCScene scene, const BinBoxes& bin) {
  return AddUserGeometry(device, scene, bin.boxes.size(), &bin, BinBounds, BinIntersect,
                         BinOccluded);
}

// The capsules of a tube as one Embree user geometry; `tube` must outlive the scene.
unsigned AddTubeCapsules(RTCDevice device, RTCScene scene, const TubeCapsules& tube,
                         const CapsuleKernels& kernels) {
  return AddUserGeometry(device, scene, tube.segments.size(), &tube, CapsuleBounds,
                         kernels.intersect, kernels.occluded);
}

std::unique_ptr<TubeCapsules> MakeTubeCapsules(const TubeTruth& tube) {
  auto capsules = std::make_unique<TubeCapsules>();
  capsules->radius_m = tube.geometry.radius_m;
  const std::vector<Vec3> nodes = tube.NodesWorld();
  for (const auto& segment : tube.geometry.segments) {
    Capsule c;
    c.a = nodes[static_cast<std::size_t>(segment[0])];
    c.b = nodes[static_cast<std::size_t>(segment[1])];
    c.length = (c.b - c.a).norm();
    c.w = (c.b - c.a) / c.length;
    capsules->segments.push_back(c);
  }
  return capsules;
}

void EmbreeErrorToException(RTCDevice device, const char* what) {
  const RTCError error = rtcGetDeviceError(device);
  if (error != RTC_ERROR_NONE) {
    throw std::runtime_error(std::string("SensorSimulator: Embree error ") +
                             std::to_string(static_cast<int>(error)) + " in " + what);
  }
}

std::string Vec3Text(const Vec3& v) {
  std::ostringstream s;
  s << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return s.str();
}

}  // namespace

bool ProjectToPixel(const CameraIntrinsics& in, const Vec3& p, double* u, double* v) {
  if (!(p.z() > 0.0)) return false;
  double x = p.x() / p.z();
  double y = p.y() / p.z();
  if (in.HasDistortion()) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (in.k1 + r2 * (in.k2 + r2 * in.k3));
    const double xd = x * radial + 2.0 * in.p1 * x * y + in.p2 * (r2 + 2.0 * x * x);
    const double yd = y * radial + in.p1 * (r2 + 2.0 * y * y) + 2.0 * in.p2 * x * y;
    x = xd;
    y = yd;
  }
  *u = in.cx + in.fx * x;
  *v = in.cy + in.fy * y;
  return true;
}

Vec3 PixelRay(const CameraIntrinsics& in, double u, double v) {
  const double xd = (u - in.cx) / in.fx;
  const double yd = (v - in.cy) / in.fy;
  if (!in.HasDistortion()) return {xd, yd, 1.0};
  // Newton on distort(x, y) = (xd, yd), starting from the distorted point itself.
  double x = xd, y = yd;
  for (int iteration = 0; iteration < 20; ++iteration) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (in.k1 + r2 * (in.k2 + r2 * in.k3));
    const double dradial = in.k1 + r2 * (2.0 * in.k2 + 3.0 * in.k3 * r2);  // d radial / d r2
    const double fx = x * radial + 2.0 * in.p1 * x * y + in.p2 * (r2 + 2.0 * x * x) - xd;
    const double fy = y * radial + in.p1 * (r2 + 2.0 * y * y) + 2.0 * in.p2 * x * y - yd;
    if (std::abs(fx) < 1e-14 && std::abs(fy) < 1e-14) break;
    const double j11 = radial + 2.0 * x * x * dradial + 2.0 * in.p1 * y + 6.0 * in.p2 * x;
    const double j12 = 2.0 * x * y * dradial + 2.0 * in.p1 * x + 2.0 * in.p2 * y;
    const double j21 = 2.0 * x * y * dradial + 2.0 * in.p1 * x + 2.0 * in.p2 * y;
    const double j22 = radial + 2.0 * y * y * dradial + 6.0 * in.p1 * y + 2.0 * in.p2 * x;
    const double det = j11 * j22 - j12 * j21;
    if (!(std::abs(det) > 1e-12)) break;
    x -= (j22 * fx - j12 * fy) / det;
    y -= (j11 * fy - j21 * fx) / det;
  }
  return {x, y, 1.0};
}

void ValidateSensorPose(const SensorSpec& sensor, const Bin& bin, const std::string& where) {
  const Pose& T = sensor.T_world_camera;
  const std::string field = where + ".T_world_camera";
  if (!T.matrix().allFinite()) throw InputError(field + ": not finite");
  const Mat3 R = T.linear();
  if (!((R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-6) ||
      !(R.determinant() > 0.0)) {
    throw InputError(field + ": rotation is not orthonormal and right-handed");
  }
  if (!sensor.T_camera_projector.matrix().allFinite()) {
    throw InputError(where + ".T_camera_projector: not finite");
  }
  const Vec3 eye = T.translation();
  if (eye.cwiseAbs().maxCoeff() > kMaxCoordinate_m) {
    std::ostringstream os;
    os << field << ": the camera at " << Vec3Text(eye) << " m is beyond +-" << kMaxCoordinate_m
       << " m (limits.h)";
    throw InputError(os.str());
  }
  // Embree's rays need finite, moderate origins, and a bin out of range gives no point.
  const Vec3 half(0.5 * bin.length_m, 0.5 * bin.width_m, 0.5 * bin.height_m);
  const Vec3 outside = ((eye - Vec3(0.0, 0.0, half.z())).cwiseAbs() - half).cwiseMax(0.0);
  if (outside.norm() > sensor.max_range_m) {
    throw InputError(field + ": the camera at " + Vec3Text(eye) + " m is " +
                     std::to_string(outside.norm()) + " m from the bin, beyond max_range_m " +
                     std::to_string(sensor.max_range_m) + " m");
  }
  const CameraIntrinsics& in = sensor.intrinsics;
  const Pose T_camera_world = T.inverse();
  constexpr int kSamples = 9;
  auto sees = [&](const Vec3& p_world) {
    double u = 0, v = 0;
    if (!ProjectToPixel(in, T_camera_world * p_world, &u, &v)) return false;
    return u >= -0.5 && u <= in.width - 0.5 && v >= -0.5 && v <= in.height - 0.5;
  };
  for (int i = 0; i < kSamples; ++i) {
    for (int j = 0; j < kSamples; ++j) {
      const double sx = (i / double(kSamples - 1) - 0.5) * bin.length_m;
      const double sy = (j / double(kSamples - 1) - 0.5) * bin.width_m;
      if (sees(Vec3(sx, sy, 0.0)) || sees(Vec3(sx, sy, bin.height_m))) return;
    }
  }
  throw InputError(field + ": the camera at " + Vec3Text(T.translation()) +
                   " m looking along " + Vec3Text(R.col(2)) +
                   " does not see the bin (no point of its floor or rim projects into the " +
                   std::to_string(in.width) + " x " + std::to_string(in.height) + " image)");
}

struct SensorSimulator::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;  // geometry id k = tube k, then the bin
  unsigned bin_geometry = RTC_INVALID_GEOMETRY_ID;
  std::vector<std::unique_ptr<TubeCapsules>> tubes;  // user data of the Embree geometries
  std::vector<const TubeCapsules*> tube_of_geometry;
  std::vector<RTCScene> tube_scenes;  // tube k alone, as geometry 0 (visibility pass)
  Bin bin;
  std::unique_ptr<BinBoxes> bin_boxes;  // user data of the bin geometry
  const char* kernel_isa = "";
  bool committed = false;

  ~Impl() {
    for (RTCScene s : tube_scenes) rtcReleaseScene(s);
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

SensorSimulator::SensorSimulator(const GroundTruth& scene, const std::string& embree_config)
    : impl_(std::make_unique<Impl>()) {
  scene.bin.Validate("bin");
  if (scene.tubes.size() > static_cast<std::size_t>(kMaxLabels - kLabelFirstTube)) {
    throw InputError("tubes: " + std::to_string(scene.tubes.size()) +
                     " tubes exceed the 16-bit label range");
  }
  Impl& im = *impl_;
  im.bin = scene.bin;
  im.device = rtcNewDevice(embree_config.empty() ? nullptr : embree_config.c_str());
  const CapsuleKernels kernels = ChooseCapsuleKernels(embree_config);
  im.kernel_isa = kernels.isa;
  if (!im.device) throw std::runtime_error("SensorSimulator: rtcNewDevice failed");
  im.scene = rtcNewScene(im.device);
  rtcSetSceneFlags(im.scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(im.scene, RTC_BUILD_QUALITY_HIGH);
  for (std::size_t k = 0; k < scene.tubes.size(); ++k) {
    const TubeTruth& tube = scene.tubes[k];
    tube.geometry.Validate("tubes[" + std::to_string(k) + "]");
    im.tubes.push_back(MakeTubeCapsules(tube));
    const TubeCapsules* capsules = im.tubes.back().get();
    const unsigned id = AddTubeCapsules(im.device, im.scene, *capsules, kernels);
    if (id != k) throw std::logic_error("SensorSimulator: unexpected Embree geometry id");
    im.tube_of_geometry.push_back(capsules);
    RTCScene alone = im.tube_scenes.emplace_back(rtcNewScene(im.device));
    rtcSetSceneBuildQuality(alone, RTC_BUILD_QUALITY_HIGH);
    if (AddTubeCapsules(im.device, alone, *capsules, kernels) != 0) {
      throw std::logic_error("SensorSimulator: unexpected Embree geometry id");
    }
  }
  im.bin_boxes = std::make_unique<BinBoxes>(scene.bin);
  im.bin_geometry = AddBinGeometry(im.device, im.scene, *im.bin_boxes);
  EmbreeErrorToException(im.device, "scene construction");
}

SensorSimulator::~SensorSimulator() = default;
SensorSimulator::SensorSimulator(SensorSimulator&&) noexcept = default;
SensorSimulator& SensorSimulator::operator=(SensorSimulator&&) noexcept = default;

void SensorSimulator::Commit() {
  Impl& im = *impl_;
  if (im.committed) return;
  rtcCommitScene(im.scene);
  for (RTCScene s : im.tube_scenes) rtcCommitScene(s);
  EmbreeErrorToException(im.device, "Commit");
  im.committed = true;
}

bool SensorSimulator::Committed() const { return impl_->committed; }
int SensorSimulator::TubeCount() const { return static_cast<int>(impl_->tubes.size()); }
const char* SensorSimulator::KernelIsa() const { return impl_->kernel_isa; }
const Bin& SensorSimulator::bin() const { return impl_->bin; }

namespace {

// Per-frame noise constants.
struct NoiseSetup {
  bool dropout = false, flying = false, axial = false, outliers = false, quantize = false;
  bool gray = false;                // read noise on the intensity image
  double gray_reference_m2 = 1.0;   // [m^2] z_ref^2
  double cos_dropout_start = -1.0;
  double ramp_rad = 0.0;
  std::uint64_t base = 0;
};

NoiseSetup MakeNoiseSetup(const SensorSpec& sensor, std::uint64_t noise_seed) {
  const NoiseParams& n = sensor.noise;
  const bool on = sensor.noise_enabled;
  NoiseSetup s;
  s.dropout = on && n.grazing_dropout;
  s.flying = on && n.flying_pixels && n.flying_probability > 0.0;
  s.axial = on && n.axial && n.sigma_ref_m > 0.0;
  s.outliers = on && n.outliers && n.outlier_rate > 0.0;
  s.quantize = on && n.quantization_m > 0.0;
  s.gray = on;
  s.gray_reference_m2 = n.z_ref_m * n.z_ref_m;
  s.cos_dropout_start = std::cos(n.grazing_start_rad);
  s.ramp_rad = n.grazing_end_rad - n.grazing_start_rad;
  s.base = SubSeed(noise_seed, kSeedNoise);
  return s;
}

struct FrameCounts {
  std::int64_t primary = 0, shadow = 0, hits = 0, shadowed = 0, out_of_range = 0, dropped = 0,
               flying = 0, outliers = 0, measured = 0;
  void Add(const FrameCounts& o) {
    primary += o.primary; shadow += o.shadow; hits += o.hits; shadowed += o.shadowed;
    out_of_range += o.out_of_range; dropped += o.dropped; flying += o.flying;
    outliers += o.outliers; measured += o.measured;
  }
};

// The noise parts that need only the pixel itself: grazing dropout (returns false), and the
// additive depth offset of axial noise and outliers.
bool PixelNoise(const NoiseParams& n, const NoiseSetup& ns, std::size_t i, double z_exact,
                double cos_camera, double cos_projector, double* offset, FrameCounts* c) {
  *offset = 0.0;
  if (!(ns.dropout || ns.axial || ns.outliers)) return true;
  const PixelRandom rng(ns.base, i);
  if (ns.dropout) {
    const double cos_worst = std::min(cos_camera, cos_projector);
    if (cos_worst < ns.cos_dropout_start) {
      const double angle = std::acos(std::clamp(cos_worst, -1.0, 1.0));
      const double p =
          ns.ramp_rad > 0.0 ? std::clamp((angle - n.grazing_start_rad) / ns.ramp_rad, 0.0, 1.0)
                            : 1.0;
      if (rng.Uniform(kDrawDropout) < p) {
        ++c->dropped;
        return false;
      }
    }
  }
  if (ns.axial) {
    const double ratio = z_exact / n.z_ref_m;
    const double sigma =
        std::min(n.sigma_cap_m, n.sigma_ref_m * ratio * ratio / std::max(cos_camera, 1e-6));
    *offset += sigma * rng.Normal(kDrawAxial);
  }
  if (ns.outliers && rng.Uniform(kDrawOutlier) < n.outlier_rate) {
    *offset += n.outlier_range_m * (2.0 * rng.Uniform(kDrawOutlierOffset) - 1.0);
    ++c->outliers;
  }
  return true;
}

// Gray level of a hit the projector lights (see kGrayAtReference).
std::uint8_t GrayLevel(const NoiseSetup& ns, std::size_t i, std::uint16_t label,
                       double cos_projector, double light_distance_m) {
  const double albedo = label == kLabelBin ? kAlbedoBin : kAlbedoTube;
  const double cos_p = cos_projector > 0.0 ? cos_projector : 0.0;
  double level = kGrayAtReference * albedo * cos_p * ns.gray_reference_m2 /
                 (light_distance_m * light_distance_m);
  if (ns.gray) {
    const std::uint64_t bits = PixelRandom(ns.base, i).Bits(kDrawGray);
    double sum = 0.0;
    for (int k = 0; k < 4; ++k) sum += static_cast<double>((bits >> (16 * k)) & 0xFFFFu);
    constexpr double kSqrt3 = 1.7320508075688772;
    level += kGrayNoiseLevels * kSqrt3 * (sum / 65536.0 - 2.0);
  }
  return static_cast<std::uint8_t>(std::clamp(std::round(level), 0.0, 255.0));
}

inline void WriteMeasured(Capture* capture, std::size_t i, double z, const Vec3f& ray,
                          FrameCounts* c) {
  if (!(z > 0.0)) return;  // noise pushed it behind the camera: not measured
  capture->points[i] = static_cast<float>(z) * ray;
  capture->depth_m[i] = static_cast<float>(z);
  ++c->measured;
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
  const NoiseParams& noise = sensor.noise;
  const int width = sensor.intrinsics.width;
  const int height = sensor.intrinsics.height;
  const std::size_t n = static_cast<std::size_t>(width) * height;

  // Every pixel is written below, so buffers are only sized (and reused when they fit).
  Capture& capture = *out;
  capture.width = width;
  capture.height = height;
  capture.points.resize(n);
  capture.depth_m.resize(n);
  capture.depth_exact_m.resize(n);
  capture.labels.resize(n);
  capture.gray.resize(n);
  // Per-pixel PixelState, every entry written in pass 1. Kept per calling thread so that a
  // run of frames does not allocate and zero 2.3 MB each time.
  thread_local std::vector<std::uint8_t> state_buffer;
  if (state_buffer.size() < n) state_buffer.resize(n);
  std::uint8_t* const state = state_buffer.data();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const Vec3f missing(nan, nan, nan);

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
                double offset = 0.0;
                if (!PixelNoise(noise, ns, i, z_exact, block.cos_camera[lane],
                                block.cos_projector[lane], &offset, &c)) {
                  st = kDropped;
                } else if (ns.flying) {
                  capture.depth_m[i] = static_cast<float>(offset);
                } else {
                  double z = z_exact + offset;
                  if (ns.quantize) {
                    z = std::round(z / noise.quantization_m) * noise.quantization_m;
                  }
                  WriteMeasured(&capture, i, z, block.ray[lane], &c);
                }
                // Lit and in range, measured or dropped: the camera sees the light.
                capture.gray[i] = GrayLevel(ns, i, block.label[lane], block.cos_projector[lane],
                                            block.light_distance[lane]);
              }
              state[i] = st;
            }
          }
        }
        std::lock_guard<std::mutex> lock(counts_mutex);
        total.Add(c);
      });

  // Pass 2, flying pixels: needs the neighbours' exact depths, so it runs after pass 1.
  if (ns.flying) {
    tbb::parallel_for(tbb::blocked_range<int>(0, height, 8), [&](const tbb::blocked_range<int>& r) {
      FrameCounts c;
      for (int v = r.begin(); v != r.end(); ++v) {
        for (int u = 0; u < width; ++u) {
          const std::size_t i = static_cast<std::size_t>(v) * width + u;
          if (state[i] != kLit) continue;
          const double offset = capture.depth_m[i];
          capture.depth_m[i] = 0.0f;
          const double z_exact = capture.depth_exact_m[i];
          double z = z_exact;
          double best_jump = 0.0, z_other = 0.0;
          const std::array<std::array<int, 2>, 4> offsets = {{{-1, 0}, {1, 0}, {0, -1}, {0, 1}}};
          for (const auto& o : offsets) {
            const int uu = u + o[0], vv = v + o[1];
            if (uu < 0 || vv < 0 || uu >= width || vv >= height) continue;
            const std::size_t j = static_cast<std::size_t>(vv) * width + uu;
            // A neighbour the projector does not light sends no pattern to mix with; one
            // dropped at grazing incidence still reflects some.
            if (state[j] != kLit && state[j] != kDropped) continue;
            const double jump = std::abs(capture.depth_exact_m[j] - z_exact);
            if (jump > best_jump) {
              best_jump = jump;
              z_other = capture.depth_exact_m[j];
            }
          }
          if (best_jump > noise.flying_jump_m) {
            const PixelRandom rng(ns.base, i);
            if (rng.Uniform(kDrawFlying) < noise.flying_probability) {
              z += rng.Uniform(kDrawFlyingWeight) * (z_other - z);
              ++c.flying;
            }
          }
          z += offset;
          if (ns.quantize) z = std::round(z / noise.quantization_m) * noise.quantization_m;
          WriteMeasured(&capture, i, z, f.Ray(u, v).cast<float>(), &c);
        }
      }
      std::lock_guard<std::mutex> lock(counts_mutex);
      total.Add(c);
    });
  }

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

namespace {

// Padding of a capsule's box before it is projected, and of the projected pixel range: both
// far above the rounding of the projection (~1e-12 m, ~1e-9 px) and of an orthonormal camera
// rotation (1e-6 of ~1 m, see ValidateSensorPose), so no ray that meets a capsule is culled.
constexpr double kScreenBoundsPadding_m = 1e-3;
constexpr double kScreenBoundsPadding_px = 2.0;

// The 4 x 4 pixel blocks whose camera rays may meet `tube`, as row-major indices over
// f.blocks_y x f.blocks_x in increasing order: the union of the screen-space boxes of its
// capsules. A capsule lies in its padded axis-aligned box, and a box whose corners are all in
// front of the camera projects inside the bounding rectangle of its projected corners (a point
// of the box is a convex combination of the corners, and its projection a convex combination
// of theirs), so a ray outside every rectangle meets no capsule of the tube. With lens
// distortion (rays not a grid in the image plane) or a capsule reaching behind the camera,
// every block is kept.
std::vector<int> TubeBlocks(const FrameSetup& f, const TubeCapsules& tube,
                            std::vector<std::uint8_t>* mask_buffer) {
  const std::size_t blocks = static_cast<std::size_t>(f.blocks_x) * f.blocks_y;
  std::vector<std::uint8_t>& mask = *mask_buffer;
  mask.assign(blocks, 0);
  auto all = [&] {
    std::vector<int> every(blocks);
    for (std::size_t b = 0; b < blocks; ++b) every[b] = static_cast<int>(b);
    return every;
  };
  if (f.x_of_u.empty()) return all();
  const CameraIntrinsics& in = f.intrinsics;
  const Mat3 R_camera_world = f.R_world_camera.transpose();
  const double pad = tube.radius_m + kScreenBoundsPadding_m;
  int by_lo = f.blocks_y, by_hi = -1;
  // A long capsule is the union of the capsules along pieces of its axis: boxed piece by
  // piece (pieces of at most kPieceRadii radii), a long diagonal run covers its own pixels
  // rather than its whole bounding rectangle.
  constexpr double kPieceRadii = 4.0;
  std::vector<std::array<Vec3, 2>> pieces;
  for (const Capsule& c : tube.segments) {
    const int n = std::clamp(
        static_cast<int>(std::ceil(c.length / (kPieceRadii * tube.radius_m))), 1, 1000);
    for (int i = 0; i < n; ++i) {
      pieces.push_back({c.a + (c.length * i / n) * c.w, c.a + (c.length * (i + 1) / n) * c.w});
    }
  }
  for (const auto& [a, b] : pieces) {
    const Vec3 lo = a.cwiseMin(b).array() - pad;
    const Vec3 hi = a.cwiseMax(b).array() + pad;
    double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min;
    double y_min = x_min, y_max = -x_min;
    for (int corner = 0; corner < 8; ++corner) {
      const Vec3 p_world((corner & 1) ? hi.x() : lo.x(), (corner & 2) ? hi.y() : lo.y(),
                         (corner & 4) ? hi.z() : lo.z());
      const Vec3 p = R_camera_world * (p_world - f.camera_world);
      if (!(p.z() > kScreenBoundsPadding_m)) return all();
      x_min = std::min(x_min, p.x() / p.z());
      x_max = std::max(x_max, p.x() / p.z());
      y_min = std::min(y_min, p.y() / p.z());
      y_max = std::max(y_max, p.y() / p.z());
    }
    // Pixel u's ray has x = (u - cx) / fx (MakeFrameSetup), and fx, fy > 0.
    const double u0 = std::floor(in.cx + in.fx * x_min - kScreenBoundsPadding_px);
    const double u1 = std::ceil(in.cx + in.fx * x_max + kScreenBoundsPadding_px);
    const double v0 = std::floor(in.cy + in.fy * y_min - kScreenBoundsPadding_px);
    const double v1 = std::ceil(in.cy + in.fy * y_max + kScreenBoundsPadding_px);
    if (!(u1 >= 0.0 && v1 >= 0.0 && u0 < in.width && v0 < in.height)) continue;
    const int bx0 = static_cast<int>(std::max(u0, 0.0)) / kBlock;
    const int by0 = static_cast<int>(std::max(v0, 0.0)) / kBlock;
    const int bx1 =
        std::min(static_cast<int>(std::min(u1, double(in.width))) / kBlock, f.blocks_x - 1);
    const int by1 =
        std::min(static_cast<int>(std::min(v1, double(in.height))) / kBlock, f.blocks_y - 1);
    for (int by = by0; by <= by1; ++by) {
      std::memset(mask.data() + static_cast<std::size_t>(by) * f.blocks_x + bx0, 1,
                  static_cast<std::size_t>(bx1 - bx0 + 1));
    }
    by_lo = std::min(by_lo, by0);
    by_hi = std::max(by_hi, by1);
  }
  std::vector<int> list;
  for (int by = by_lo; by <= by_hi; ++by) {
    for (int bx = 0; bx < f.blocks_x; ++bx) {
      const int b = by * f.blocks_x + bx;
      if (mask[static_cast<std::size_t>(b)]) list.push_back(b);
    }
  }
  return list;
}

}  // namespace

std::vector<int> SensorSimulator::UnoccludedPixelCounts(const SensorSpec& sensor) const {
  return AloneCounts(sensor, nullptr);
}

std::vector<int> SensorSimulator::UnoccludedPixelCounts(const SensorSpec& sensor,
                                                        const Capture& frame) const {
  if (frame.width != sensor.intrinsics.width || frame.height != sensor.intrinsics.height ||
      frame.labels.size() != frame.size() || frame.points.size() != frame.size()) {
    throw InputError("UnoccludedPixelCounts: the frame is " + std::to_string(frame.width) +
                     " x " + std::to_string(frame.height) + " but the sensor is " +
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
  // Each tube alone (CountTubeBlock) over the blocks its capsules may cover (TubeBlocks; a
  // block none of whose rays meets the tube adds nothing): integer sums, so the result does
  // not depend on the tiling, the thread count or the culling.
  struct Work {
    int tube, block;
  };
  std::vector<Work> work;
  {
    std::vector<std::uint8_t> mask;
    for (int k = 0; k < TubeCount(); ++k) {
      for (const int b : TubeBlocks(f, *im.tube_of_geometry[static_cast<std::size_t>(k)], &mask)) {
        work.push_back({k, b});
      }
    }
  }
  const auto camera_terms = MakeOriginTable(f.camera_world, im.tube_of_geometry);
  const auto projector_terms = MakeOriginTable(f.projector_world, im.tube_of_geometry);
  std::mutex counts_mutex;
  constexpr std::size_t kTaskBlocks = kTileBlocksX * kTileBlocksY;
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, work.size(), kTaskBlocks),
      [&](const tbb::blocked_range<std::size_t>& r) {
        std::vector<int> local(counts.size(), 0);
        CameraPacket camera(f, camera_terms);
        ShadowPacket shadow(f, projector_terms);
        for (std::size_t w = r.begin(); w != r.end(); ++w) {
          const auto k = static_cast<std::size_t>(work[w].tube);
          const int bx = work[w].block % f.blocks_x, by = work[w].block / f.blocks_x;
          if (frame) {
            // Every pixel of the block measured on tube k: all count, no ray needed.
            const auto label = static_cast<std::uint16_t>(kLabelFirstTube + k);
            int measured = 0, pixels = 0;
            for (int v = by * kBlock; v < std::min((by + 1) * kBlock, frame->height); ++v) {
              for (int u = bx * kBlock; u < std::min((bx + 1) * kBlock, frame->width); ++u) {
                const std::size_t i = static_cast<std::size_t>(v) * frame->width + u;
                ++pixels;
                measured += frame->labels[i] == label && frame->Measured(i) ? 1 : 0;
              }
            }
            if (measured == pixels) {
              local[k] += measured;
              continue;
            }
          }
          // Tube k is geometry 0 of its scene: its origin terms are the table's first row.
          camera.context.origin_terms = camera_terms.data() + k;
          shadow.context.origin_terms = projector_terms.data() + k;
          CountTubeBlock(im.tube_scenes[k], *im.tube_of_geometry[k], f, bx, by, &camera,
                         &shadow, &local[k]);
        }
        std::lock_guard<std::mutex> lock(counts_mutex);
        for (std::size_t k = 0; k < counts.size(); ++k) counts[k] += local[k];
      });
  return counts;
}

namespace {
// visible_pixels and visible_sections of every tube of `truth` from the measured pixels.
void FindVisibleSections(const Capture& capture, int tubes, GroundTruth* truth);
}  // namespace

void ComputeVisibility(const Capture& capture, const SensorSimulator& sim,
                       const SensorSpec& sensor, GroundTruth* truth) {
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
                       [&] { FindVisibleSections(capture, tubes, truth); });
  for (int k = 0; k < tubes; ++k) {
    TubeTruth& t = truth->tubes[static_cast<std::size_t>(k)];
    t.visible_fraction =
        alone[k] > 0 ? static_cast<double>(t.visible_pixels) / alone[k] : 0.0;
  }
}

namespace {

void FindVisibleSections(const Capture& capture, int tubes, GroundTruth* truth) {
  const int width = capture.width, height = capture.height;
  // tube[i]: the tube measured at pixel i, or -1; a pixel is set to -1 once its section has
  // taken it, so the flood fill needs no visited flags. Filled in parallel (no sums).
  std::vector<std::int32_t> tube(capture.size());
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
  for (TubeTruth& t : truth->tubes) {
    t.visible_pixels = 0;
    t.visible_sections.clear();
  }
  std::vector<int> stack;
  for (std::size_t start = 0; start < capture.size(); ++start) {
    const int k = tube[start];
    if (k < 0) continue;
    VisibleSection section;
    section.min_u = section.max_u = static_cast<int>(start % width);
    section.min_v = section.max_v = static_cast<int>(start / width);
    tube[start] = -1;
    stack.assign(1, static_cast<int>(start));
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      const int u = i % width, v = i / width;
      ++section.pixel_count;
      section.min_u = std::min(section.min_u, u);
      section.max_u = std::max(section.max_u, u);
      section.min_v = std::min(section.min_v, v);
      section.max_v = std::max(section.max_v, v);
      for (int dv = -1; dv <= 1; ++dv) {
        for (int du = -1; du <= 1; ++du) {
          const int uu = u + du, vv = v + dv;
          if ((du == 0 && dv == 0) || uu < 0 || vv < 0 || uu >= width || vv >= height) continue;
          const std::size_t j = static_cast<std::size_t>(vv) * width + uu;
          if (tube[j] != k) continue;
          tube[j] = -1;
          stack.push_back(static_cast<int>(j));
        }
      }
    }
    TubeTruth& t = truth->tubes[static_cast<std::size_t>(k)];
    t.visible_pixels += section.pixel_count;
    if (section.pixel_count >= GroundTruth::kMinSectionPixels) {
      t.visible_sections.push_back(section);
    }
  }
}

}  // namespace

}  // namespace tangle
