#pragma once
// Phase 4 of the paper's pipeline (§3.2 "Tube Joining"): every cylinder starts as its own
// tube; end-point pairs of different tubes within 10 cm and 90° are sorted by
// dist = euclidean + 0.001 · angular[°] (angular = 0 below 1.25 cm) and united greedily
// under three constraints: different tubes, combined length <= 60 cm, and visibility
// (something nearer to the sensor than the deeper end point lies near the gap's midpoint in
// the range image of the filtered cloud).
#include <functional>
#include <optional>
#include <vector>

#include "tangle/perception/params.h"
#include "tangle/perception/tubes.h"
#include "tangle/scenes/cloud.h"
#include "tangle/scenes/pinhole.h"

namespace tangle {

/// For unorganized clouds: an assumed central projection from the origin with focal
/// `focal_px`, its image just covering `points`. The visibility neighbourhood is given in
/// metres, so the focal length only sets the image's quantisation; 1000 px (0.85 mm per
/// pixel at 0.85 m) is finer than the filtered cloud's ~2 mm spacing. Dimensions are capped
/// at 4096 px (the focal length shrinks to fit).
PinholeProjection CoveringProjection(const std::vector<Vec3f>& points, double focal_px = 1000.0);

/// Range image: per pixel the smallest depth (z) of the points projecting into it.
class RangeImage {
 public:
  RangeImage(const PinholeProjection& projection, const std::vector<Vec3f>& points);
  const PinholeProjection& projection() const { return projection_; }
  /// Depth of pixel (u, v), +inf where empty or outside the image.
  float DepthAt(int u, int v) const;
  /// True when a pixel within `radius_px` of (u, v) has depth < `depth_m`.
  bool AnyNearer(double u, double v, double radius_px, double depth_m) const;
  int filled_pixels() const { return filled_; }

 private:
  PinholeProjection projection_;
  std::vector<float> depth_;
  int filled_ = 0;
};

/// Angular distance of paper Fig. 2 [°]: the angle between the outward axis direction at
/// end point A and the vector A->B plus the angle between the outward direction at B and
/// B->A. 0 for perfectly collinear pieces facing each other.
double AngularDistanceDeg(const Vec3& a, const Vec3& a_out, const Vec3& b, const Vec3& b_out);

/// Paper §3.2 visibility constraint: both end points projected, the midpoint of the
/// projections searched within radius_m (at the mean end depth, in pixels) for a pixel nearer
/// than the deeper end point.
bool GapIsCovered(const RangeImage& image, const Vec3& a, const Vec3& b, double radius_m);

/// The cubic Hermite curve from a (tangent m0) to b (tangent m1) at t in [0, 1].
Vec3 HermitePoint(const Vec3& a, const Vec3& m0, const Vec3& b, const Vec3& m1, double t);

/// The bridge a join from end point a (outward direction a_out) to b (b_out) implies, as
/// samples about every 2 mm, ends excluded (at least 2): the cubic Hermite curve from a to b
/// tangent to a_out at a and to -b_out at b (the curve the organized pipeline fills in).
std::vector<Vec3> BridgeSamples(const Vec3& a, const Vec3& a_out, const Vec3& b, const Vec3& b_out);

/// Occlusion evidence of a join from end point a (outward direction a_out) to b (b_out):
/// the fraction of its BridgeSamples where the range image shows a surface deeper than the
/// predicted tube's top (sample depth - radius_m) by more than tolerance_m. Pixels without a depth
/// count as no evidence either way. 0 when nothing projects.
double GapBehindFraction(const RangeImage& image, const Vec3& a, const Vec3& a_out, const Vec3& b,
                         const Vec3& b_out, double radius_m, double tolerance_m);

/// One joined tube: cylinder indices in chain order; reversed[i] means cylinder i runs from
/// its end1 to its end0 along the chain.
struct JoinedTube {
  std::vector<int> cylinders;
  std::vector<bool> reversed;
  double length_m = 0.0;  ///< [m] sum of cylinder lengths + gaps between joined ends
};

struct JoiningStats {
  int candidate_pairs = 0;  ///< pairs within distance and angle
  int joins = 0;
  int rejected_same_tube = 0;
  int rejected_not_free = 0;  ///< an end already joined (tubes are chains)
  int rejected_length = 0;
  int rejected_visibility = 0;
  int rejected_inflection = 0;  ///< not candidates: S-shaped (JoiningParams::max_inflection_rad)
  int rejected_behind = 0;      ///< not candidates: gap seen empty (max_behind_fraction)
  int exchanges = 0;            ///< moves of the exchange search (no_join_cost_m)
  int rejected_evidence = 0;    ///< not candidates: refused by the JoinTest
};

/// A caller's test of a candidate end pair beyond the constraints of JoiningParams (end
/// points, outward unit axis directions, the pieces' mean radius; pairs closer than
/// close_distance_m are not tested): the sort key's increase [m], +infinity to refuse the
/// pair. The organized pipeline's is join_evidence.h.
using JoinTest = std::function<double(const Vec3& a, const Vec3& a_out, const Vec3& b,
                                      const Vec3& b_out, double radius_m)>;

/// A candidate join of two cylinder ends (end e: cylinder e / 2's end0 when e is even, its
/// end1 when odd) and its cost, JoinTubes' sort key.
/// End e of cylinder e / 2, the numbering of every end index here (JoinCandidate's a and b):
/// even = end0, odd = end1.
inline const Vec3& EndPoint(const std::vector<Cylinder>& cylinders, int e) {
  const Cylinder& c = cylinders[e / 2];
  return (e % 2 == 0) ? c.end0 : c.end1;
}

/// The outward direction at end e: -axis at end0, +axis at end1.
inline Vec3 Outward(const std::vector<Cylinder>& cylinders, int e) {
  const Cylinder& c = cylinders[e / 2];
  return (e % 2 == 0) ? Vec3(-c.axis) : Vec3(c.axis);
}

struct JoinCandidate {
  double cost_m;  ///< [m]
  int a, b;
};

/// The exchange search of JoiningParams::no_join_cost_m, after the greedy. `candidates` are
/// sorted by cost; `joined` holds the indices of joins that form chains (each end at most once,
/// no cycle, no chain longer than params.max_tube_length_m) and receives the improved set,
/// sorted. The total cost is the joins' costs plus no_join_cost_m / 2 per free end; a move
/// adds a join between free ends, or gives up a join for one or two joins of its ends to free
/// ends, and the best move whose new joins pass `allowed` (called at most once per candidate)
/// and that still forms chains is applied, until none lowers the cost. Returns the number
/// of moves applied. Deterministic.
int ExchangeJoins(const std::vector<Cylinder>& cylinders,
                  const std::vector<JoinCandidate>& candidates,
                  const std::function<bool(int)>& allowed, const JoiningParams& params,
                  std::vector<int>* joined);

/// JoinTubes' candidate pairs (`test` as for JoinTubes), sorted by cost (its sort key); `stats`
/// gets the candidate tests' rejected_inflection and rejected_behind counts. For
/// JoinChainsAndBranches.
std::vector<JoinCandidate> ChainCandidates(const std::vector<Cylinder>& cylinders,
                                           const RangeImage* range_image,
                                           const JoiningParams& params, JoiningStats* stats,
                                           const JoinTest& test = {});

/// Greedy joining. `range_image` may be null only when params.visibility is false. Tubes are
/// chains, so an end point that has been joined is no longer free (the paper's linked list).
/// With params.no_join_cost_m > 0, pairs costing that much or more are no candidates, and
/// the greedy's joins are improved by ExchangeJoins (the visibility test as its `allowed`).
/// A non-empty `test` refuses pairs or raises their keys before sorting.
/// Output order: by each tube's smallest cylinder index.
std::vector<JoinedTube> JoinTubes(const std::vector<Cylinder>& cylinders,
                                  const RangeImage* range_image, const JoiningParams& params,
                                  JoiningStats* stats = nullptr, const JoinTest& test = {});

}  // namespace tangle
