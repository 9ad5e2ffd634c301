#include "tangle/perception/tube_joining.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <numeric>

#include "tangle/scenes/error.h"

namespace tangle {

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
constexpr int kMaxImageSide_px = 4096;

double AngleBetweenDeg(const Vec3& a, const Vec3& b) {
  const double na = a.norm(), nb = b.norm();
  if (na == 0 || nb == 0) return 0.0;
  // atan2 of |a x b| and a.b is accurate near 0° and 180°, unlike acos.
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
}

}  // namespace

PinholeProjection CoveringProjection(const std::vector<Vec3f>& points, double focal_px) {
  double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min;
  double y_min = x_min, y_max = -x_min;
  for (const Vec3f& p : points) {
    if (!p.allFinite() || !(p.z() > 0)) continue;
    const double x = p.x() / static_cast<double>(p.z());
    const double y = p.y() / static_cast<double>(p.z());
    x_min = std::min(x_min, x);
    x_max = std::max(x_max, x);
    y_min = std::min(y_min, y);
    y_max = std::max(y_max, y);
  }
  PinholeProjection proj;
  proj.fitted = false;
  if (!std::isfinite(x_min)) {
    proj.fx = proj.fy = focal_px;
    proj.width = proj.height = 1;
    return proj;
  }
  const double span = std::max(x_max - x_min, y_max - y_min);
  const double f = std::min(focal_px, (kMaxImageSide_px - 3) / std::max(span, 1e-9));
  proj.fx = proj.fy = f;
  // One pixel of margin on every side.
  proj.cx = 1.0 - f * x_min;
  proj.cy = 1.0 - f * y_min;
  proj.width = static_cast<int>(std::ceil(f * (x_max - x_min))) + 3;
  proj.height = static_cast<int>(std::ceil(f * (y_max - y_min))) + 3;
  return proj;
}

RangeImage::RangeImage(const PinholeProjection& projection, const std::vector<Vec3f>& points)
    : projection_(projection) {
  if (projection.width <= 0 || projection.height <= 0 || projection.width > 16384 ||
      projection.height > 16384) {
    throw InputError("RangeImage: image size " + std::to_string(projection.width) + " x " +
                     std::to_string(projection.height) + " outside [1, 16384]");
  }
  depth_.assign(static_cast<std::size_t>(projection.width) * projection.height,
                std::numeric_limits<float>::infinity());
  for (const Vec3f& p : points) {
    double u, v;
    if (!p.allFinite() || !projection_.Project(p.cast<double>(), &u, &v)) continue;
    const int iu = static_cast<int>(std::lround(u));
    const int iv = static_cast<int>(std::lround(v));
    if (iu < 0 || iv < 0 || iu >= projection.width || iv >= projection.height) continue;
    float& d = depth_[static_cast<std::size_t>(iv) * projection.width + iu];
    if (std::isinf(d)) ++filled_;
    d = std::min(d, p.z());
  }
}

float RangeImage::DepthAt(int u, int v) const {
  if (u < 0 || v < 0 || u >= projection_.width || v >= projection_.height) {
    return std::numeric_limits<float>::infinity();
  }
  return depth_[static_cast<std::size_t>(v) * projection_.width + u];
}

bool RangeImage::AnyNearer(double u, double v, double radius_px, double depth_m) const {
  const int u0 = static_cast<int>(std::floor(u - radius_px));
  const int u1 = static_cast<int>(std::ceil(u + radius_px));
  const int v0 = static_cast<int>(std::floor(v - radius_px));
  const int v1 = static_cast<int>(std::ceil(v + radius_px));
  const double r2 = radius_px * radius_px;
  for (int iv = std::max(v0, 0); iv <= std::min(v1, projection_.height - 1); ++iv) {
    for (int iu = std::max(u0, 0); iu <= std::min(u1, projection_.width - 1); ++iu) {
      const double du = iu - u, dv = iv - v;
      if (du * du + dv * dv > r2) continue;
      if (depth_[static_cast<std::size_t>(iv) * projection_.width + iu] < depth_m) return true;
    }
  }
  return false;
}

double AngularDistanceDeg(const Vec3& a, const Vec3& a_out, const Vec3& b, const Vec3& b_out) {
  const Vec3 ab = b - a;
  return AngleBetweenDeg(a_out, ab) + AngleBetweenDeg(b_out, -ab);
}

bool GapIsCovered(const RangeImage& image, const Vec3& a, const Vec3& b, double radius_m) {
  double ua, va, ub, vb;
  const PinholeProjection& proj = image.projection();
  if (!proj.Project(a, &ua, &va) || !proj.Project(b, &ub, &vb)) return false;
  const double mean_depth = 0.5 * (a.z() + b.z());
  const double radius_px = std::max(1.0, proj.fx * radius_m / mean_depth);
  return image.AnyNearer(0.5 * (ua + ub), 0.5 * (va + vb), radius_px, std::max(a.z(), b.z()));
}

Vec3 HermitePoint(const Vec3& a, const Vec3& m0, const Vec3& b, const Vec3& m1, double t) {
  const double t2 = t * t, t3 = t2 * t;
  return (2 * t3 - 3 * t2 + 1) * a + (t3 - 2 * t2 + t) * m0 + (-2 * t3 + 3 * t2) * b +
         (t3 - t2) * m1;
}

std::vector<Vec3> BridgeSamples(const Vec3& a, const Vec3& a_out, const Vec3& b,
                                const Vec3& b_out) {
  const double length = (b - a).norm();
  constexpr double kSampleStep_m = 0.002;
  const int n = std::max(2, static_cast<int>(length / kSampleStep_m));
  const Vec3 m0 = length * a_out, m1 = -length * b_out;
  std::vector<Vec3> samples;
  samples.reserve(n);
  for (int k = 1; k <= n; ++k) {
    samples.push_back(HermitePoint(a, m0, b, m1, static_cast<double>(k) / (n + 1)));
  }
  return samples;
}

double GapBehindFraction(const RangeImage& image, const Vec3& a, const Vec3& a_out, const Vec3& b,
                         const Vec3& b_out, double radius_m, double tolerance_m) {
  int seen = 0, behind = 0;
  for (const Vec3& q : BridgeSamples(a, a_out, b, b_out)) {
    double u, v;
    if (!image.projection().Project(q, &u, &v)) continue;
    const float depth =
        image.DepthAt(static_cast<int>(std::lround(u)), static_cast<int>(std::lround(v)));
    if (!std::isfinite(depth)) continue;
    ++seen;
    if (depth > q.z() - radius_m + tolerance_m) ++behind;
  }
  return seen == 0 ? 0.0 : static_cast<double>(behind) / seen;
}

namespace {

struct Pair {
  double dist;  // the sort key
  double euclid;
  int a, b;
};

// Every pair of ends of different cylinders within distance and angle that neither the
// inflection limit nor the occlusion evidence refuses, sorted by key (stable: ties keep the
// order of the ends).
std::vector<Pair> CandidatePairs(const std::vector<Cylinder>& cylinders,
                                 const RangeImage* range_image, const JoiningParams& params,
                                 const JoinTest& test, JoiningStats& st) {
  std::vector<Pair> pairs;
  const int n = static_cast<int>(cylinders.size());
  const double max_angle_deg = params.max_angle_rad * kRadToDeg;
  const double max_inflection_deg = params.max_inflection_rad * kRadToDeg;
  for (int ea = 0; ea < 2 * n; ++ea) {
    for (int eb = ea + 1; eb < 2 * n; ++eb) {
      if (ea / 2 == eb / 2) continue;  // initially every cylinder is its own tube
      const Vec3& a = EndPoint(cylinders, ea);
      const Vec3& b = EndPoint(cylinders, eb);
      const double euclid = (b - a).norm();
      if (euclid > params.max_distance_m) continue;
      const Vec3 out_a = Outward(cylinders, ea), out_b = Outward(cylinders, eb);
      // Paper: below 1.25 cm (a tube radius) the ends almost surely belong together, so the
      // angular distance is set to 0 — before the 90° test, so such pairs are never dropped.
      const bool close = euclid < params.close_distance_m;
      const double angular = close ? 0.0 : AngularDistanceDeg(a, out_a, b, out_b);
      if (angular > max_angle_deg) continue;
      const double inflection = close ? 0.0 : angular - AngleBetweenDeg(out_a, -out_b);
      if (!close && max_inflection_deg < 180.0 && inflection > max_inflection_deg) {
        ++st.rejected_inflection;
        continue;
      }
      if (params.max_behind_fraction < 1.0 && range_image && !close) {
        const double radius = 0.5 * (cylinders[ea / 2].radius_m + cylinders[eb / 2].radius_m);
        if (GapBehindFraction(*range_image, a, out_a, b, out_b, radius, params.behind_tolerance_m) >
            params.max_behind_fraction) {
          ++st.rejected_behind;
          continue;
        }
      }
      const double extra =
          test && !close ? test(a, out_a, b, out_b,
                                0.5 * (cylinders[ea / 2].radius_m + cylinders[eb / 2].radius_m))
                         : 0.0;
      if (!(extra < std::numeric_limits<double>::infinity())) {
        ++st.rejected_evidence;
        continue;
      }
      const double key = euclid + params.angle_weight_m_per_deg * angular +
                         params.inflection_weight_m_per_deg * std::max(0.0, inflection) + extra;
      // With the exchange search on, a join dearer than leaving both ends free is no gain.
      if (params.no_join_cost_m > 0 && !(key < params.no_join_cost_m)) continue;
      pairs.push_back({key, euclid, ea, eb});
    }
  }
  std::stable_sort(pairs.begin(), pairs.end(),
                   [](const Pair& x, const Pair& y) { return x.dist < y.dist; });
  return pairs;
}

bool PairVisible(const std::vector<Cylinder>& cylinders, const RangeImage* range_image,
                 const JoiningParams& params, const Pair& p) {
  return !params.visibility || GapIsCovered(*range_image, EndPoint(cylinders, p.a),
                                            EndPoint(cylinders, p.b), params.visibility_radius_m);
}

// Chains as deques of (cylinder, reversed), every cylinder starting as its own chain.
class Chains {
 public:
  explicit Chains(const std::vector<Cylinder>& cylinders) {
    const int n = static_cast<int>(cylinders.size());
    chains_.resize(n);
    length_.resize(n);
    tube_of_.resize(n);
    for (int i = 0; i < n; ++i) {
      chains_[i].push_back({i, false});
      length_[i] = cylinders[i].length_m;
      tube_of_[i] = i;
    }
  }
  int TubeOf(int cylinder) const { return tube_of_[cylinder]; }
  double Length(int t) const { return length_[t]; }
  bool IsEnd(int t, int e) const { return HeadEnd(t) == e || TailEnd(t) == e; }
  // Appends the chain of end b to the chain of end a (both chain ends of different chains).
  void Unite(int a, int b, double joined_length_m) {
    const int ta = tube_of_[a / 2], tb = tube_of_[b / 2];
    // Orient so that a is ta's tail and b is tb's head. A one-cylinder chain has both ends
    // free: the head test decides which way it goes.
    if (TailEnd(ta) != a) Reverse(ta);
    if (HeadEnd(tb) != b) Reverse(tb);
    for (const Link& l : chains_[tb]) {
      chains_[ta].push_back(l);
      tube_of_[l.cylinder] = ta;
    }
    chains_[tb].clear();
    length_[ta] = joined_length_m;
  }
  // Output order: by each chain's smallest cylinder index.
  std::vector<JoinedTube> Tubes() const {
    const int n = static_cast<int>(chains_.size());
    std::vector<std::pair<int, int>> order;  // (smallest cylinder index, chain)
    for (int t = 0; t < n; ++t) {
      if (chains_[t].empty()) continue;
      int smallest = n;
      for (const Link& l : chains_[t]) smallest = std::min(smallest, l.cylinder);
      order.emplace_back(smallest, t);
    }
    std::sort(order.begin(), order.end());
    std::vector<JoinedTube> tubes;
    tubes.reserve(order.size());
    for (const auto& [smallest, t] : order) {
      JoinedTube jt;
      for (const Link& l : chains_[t]) {
        jt.cylinders.push_back(l.cylinder);
        jt.reversed.push_back(l.reversed);
      }
      jt.length_m = length_[t];
      tubes.push_back(std::move(jt));
    }
    return tubes;
  }

 private:
  struct Link {
    int cylinder;
    bool reversed;
  };
  // The end of a chain's first link that faces outward, and of its last link.
  int HeadEnd(int t) const {
    const Link& l = chains_[t].front();
    return 2 * l.cylinder + (l.reversed ? 1 : 0);
  }
  int TailEnd(int t) const {
    const Link& l = chains_[t].back();
    return 2 * l.cylinder + (l.reversed ? 0 : 1);
  }
  void Reverse(int t) {
    std::reverse(chains_[t].begin(), chains_[t].end());
    for (Link& l : chains_[t]) l.reversed = !l.reversed;
  }
  std::vector<std::deque<Link>> chains_;
  std::vector<double> length_;
  std::vector<int> tube_of_;
};

// The paper's greedy: pairs in key order, each united unless a constraint refuses it. Returns
// the indices of the pairs united.
std::vector<int> GreedyJoins(const std::vector<Cylinder>& cylinders, const std::vector<Pair>& pairs,
                             const RangeImage* range_image, const JoiningParams& params,
                             Chains& chains, JoiningStats& st) {
  std::vector<int> united;
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    const Pair& p = pairs[i];
    const int ta = chains.TubeOf(p.a / 2);
    const int tb = chains.TubeOf(p.b / 2);
    if (ta == tb) {
      ++st.rejected_same_tube;
      continue;
    }
    if (!chains.IsEnd(ta, p.a) || !chains.IsEnd(tb, p.b)) {
      ++st.rejected_not_free;
      continue;
    }
    const double joined = chains.Length(ta) + chains.Length(tb) + p.euclid;
    if (joined > params.max_tube_length_m) {
      ++st.rejected_length;
      continue;
    }
    if (!PairVisible(cylinders, range_image, params, p)) {
      ++st.rejected_visibility;
      continue;
    }
    chains.Unite(p.a, p.b, joined);
    united.push_back(static_cast<int>(i));
  }
  return united;
}

}  // namespace

std::vector<JoinCandidate> ChainCandidates(const std::vector<Cylinder>& cylinders,
                                           const RangeImage* range_image,
                                           const JoiningParams& params, JoiningStats* stats,
                                           const JoinTest& test) {
  JoiningStats local;
  std::vector<JoinCandidate> out;
  for (const Pair& p :
       CandidatePairs(cylinders, range_image, params, test, stats ? *stats : local)) {
    out.push_back({p.dist, p.a, p.b});
  }
  return out;
}

std::vector<JoinedTube> JoinTubes(const std::vector<Cylinder>& cylinders,
                                  const RangeImage* range_image, const JoiningParams& params,
                                  JoiningStats* stats, const JoinTest& test) {
  params.Validate();
  if (params.visibility && range_image == nullptr) {
    throw std::invalid_argument("JoinTubes: visibility constraint without a range image");
  }
  JoiningStats local;
  JoiningStats& st = stats ? *stats : local;
  st = JoiningStats{};
  const std::vector<Pair> pairs = CandidatePairs(cylinders, range_image, params, test, st);
  st.candidate_pairs = static_cast<int>(pairs.size());
  Chains chains(cylinders);
  std::vector<int> united = GreedyJoins(cylinders, pairs, range_image, params, chains, st);
  if (params.no_join_cost_m > 0) {
    std::vector<JoinCandidate> candidates;
    candidates.reserve(pairs.size());
    for (const Pair& p : pairs) candidates.push_back({p.dist, p.a, p.b});
    auto visible = [&](int i) { return PairVisible(cylinders, range_image, params, pairs[i]); };
    st.exchanges = ExchangeJoins(cylinders, candidates, visible, params, &united);
    // The chains again from the joins kept: every one joins two chain ends of different
    // chains within the length limit, so the key order unites them all.
    std::sort(united.begin(), united.end());
    chains = Chains(cylinders);
    for (const int i : united) {
      const Pair& p = pairs[i];
      const int ta = chains.TubeOf(p.a / 2), tb = chains.TubeOf(p.b / 2);
      chains.Unite(p.a, p.b, chains.Length(ta) + chains.Length(tb) + p.euclid);
    }
  }
  st.joins = static_cast<int>(united.size());
  return chains.Tubes();
}

}  // namespace tangle
