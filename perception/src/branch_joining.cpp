// Branch joining: a chain's free end attached to another tube's side (branch_joining.h).
#include "tangle/perception/branch_joining.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iterator>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

namespace tangle {

namespace {

// Below this a direction or a gap has no length (m); far below any fitted cylinder.
constexpr double kTiny_m = 1e-9;

struct Candidate {
  double cost = std::numeric_limits<double>::infinity();
  int branch = -1;           ///< tube whose free end attaches
  int leaf = -1;             ///< that end's node in the branch tube's graph
  int trunk = -1;            ///< tube it attaches to
  int piece = -1;            ///< the trunk's piece it meets
  double t = 0;              ///< where along that piece (0 = end0, 1 = end1)
  Vec3 end = Vec3::Zero();   ///< the free end's cylinder end point
  Vec3 meet = Vec3::Zero();  ///< the meeting point on the trunk piece's axis
  double radius_m = 0;
};

void MakeGraph(PerceivedTube* tube) {
  if (!tube->nodes.empty()) return;
  TubeGraph g = GraphOf(*tube);
  tube->nodes = std::move(g.nodes);
  tube->piece_nodes = std::move(g.piece_nodes);
}

TubeGraph ViewGraph(const PerceivedTube& tube) { return GraphOf(tube); }

// The best attachment of any free end of tube `b` to a side of tube `a`.
void Consider(const std::vector<PerceivedTube>& tubes, const std::vector<TubeGraph>& graphs, int b,
              int a, const BranchParams& params, BranchStats* st, Candidate* best) {
  const PerceivedTube& tb = tubes[b];
  const PerceivedTube& ta = tubes[a];
  const TubeGraph& gb = graphs[b];
  const TubeGraph& ga = graphs[a];
  const std::vector<int> degree_b = gb.Degrees();
  const std::vector<int> leaves_a = ga.Leaves();
  if (std::min(ta.length_m, tb.length_m) > params.max_branch_length_m) return;
  for (int piece_b = 0; piece_b < static_cast<int>(tb.cylinders.size()); ++piece_b) {
    for (int side = 0; side < 2; ++side) {
      const int leaf = gb.piece_nodes[piece_b][side];
      if (degree_b[leaf] != 1) continue;
      const Cylinder& cb = tb.cylinders[piece_b];
      // A piece shorter than the tube's radius has no axis to aim by (a fragment), as in the
      // joint order (joint_joining.cpp).
      if (!(cb.length_m >= cb.radius_m)) continue;
      const Vec3 along = cb.end1 - cb.end0;
      if (!(along.norm() > kTiny_m)) continue;
      const Vec3 out = (side == 1 ? along : Vec3(-along)).normalized();
      const Vec3 end = side == 1 ? cb.end1 : cb.end0;
      for (int piece_a = 0; piece_a < static_cast<int>(ta.cylinders.size()); ++piece_a) {
        const Cylinder& ca = ta.cylinders[piece_a];
        double t = 0;
        Vec3 meet;
        if (!MeetsSide(end, out, cb.radius_m, ca, params, &t, &meet)) continue;
        bool near_end = false;
        for (const int leaf_a : leaves_a) {
          near_end |= (ga.nodes[leaf_a] - meet).norm() < params.min_end_clearance_m;
        }
        if (near_end) continue;
        ++st->candidates;
        const double gap = (meet - end).norm();
        if (ta.length_m + tb.length_m + gap > params.max_tree_length_m) {
          ++st->rejected_length;
          continue;
        }
        if (gap < best->cost) {
          *best =
              Candidate{gap, b, leaf, a, piece_a, t, end, meet, 0.5 * (ca.radius_m + cb.radius_m)};
        }
      }
    }
  }
}

// Replaces node `from` by `to` in the graph and deletes `from` (indices above it shift down).
void MergeNode(PerceivedTube* tube, int from, int to) {
  for (auto& p : tube->piece_nodes) {
    for (int& n : p) {
      if (n == from) n = to;
    }
  }
  tube->nodes.erase(tube->nodes.begin() + from);
  for (auto& p : tube->piece_nodes) {
    for (int& n : p) {
      if (n > from) --n;
    }
  }
}

void Attach(std::vector<PerceivedTube>* tubes, const Candidate& c, const BranchParams& params) {
  PerceivedTube& trunk = (*tubes)[c.trunk];
  PerceivedTube& branch = (*tubes)[c.branch];
  MakeGraph(&trunk);
  MakeGraph(&branch);
  // The node on the trunk: an existing one of the piece met, or the piece split in two.
  const std::array<int, 2> ends = trunk.piece_nodes[c.piece];
  int node = -1;
  for (const int n : ends) {
    if ((trunk.nodes[n] - c.meet).norm() <= params.node_snap_m) node = n;
  }
  if (node < 0) {
    node = static_cast<int>(trunk.nodes.size());
    trunk.nodes.push_back(c.meet);
    Cylinder first = trunk.cylinders[c.piece];
    Cylinder second = first;
    first.end1 = c.meet;
    second.end0 = c.meet;
    for (Cylinder* half : {&first, &second}) {
      half->length_m = (half->end1 - half->end0).norm();
      half->centre = 0.5 * (half->end0 + half->end1);
    }
    const int inliers = trunk.cylinders[c.piece].inlier_count;
    first.inlier_count = static_cast<int>(std::lround(inliers * std::clamp(c.t, 0.0, 1.0)));
    second.inlier_count = inliers - first.inlier_count;
    trunk.cylinders[c.piece] = first;
    trunk.piece_nodes[c.piece] = {ends[0], node};
    trunk.cylinders.push_back(second);
    trunk.piece_nodes.push_back({node, ends[1]});
  }
  // The branch's pieces and nodes, renumbered after the trunk's.
  const int offset = static_cast<int>(trunk.nodes.size());
  trunk.nodes.insert(trunk.nodes.end(), branch.nodes.begin(), branch.nodes.end());
  for (std::size_t i = 0; i < branch.cylinders.size(); ++i) {
    trunk.cylinders.push_back(branch.cylinders[i]);
    trunk.piece_nodes.push_back(
        {branch.piece_nodes[i][0] + offset, branch.piece_nodes[i][1] + offset});
  }
  const double gap = (c.meet - c.end).norm();
  if (gap > kTiny_m) {
    Cylinder link;  // inferred, like a bridge: from the free end to the trunk's axis
    link.end0 = c.end;
    link.end1 = c.meet;
    link.length_m = gap;
    link.axis = (c.meet - c.end) / gap;
    link.centre = 0.5 * (c.end + c.meet);
    link.radius_m = c.radius_m;
    link.inlier_count = 0;
    trunk.cylinders.push_back(link);
    trunk.piece_nodes.push_back({c.leaf + offset, node});
  } else {
    MergeNode(&trunk, c.leaf + offset, node);
  }
  trunk.length_m += branch.length_m + gap;
  std::vector<int> points;
  points.reserve(trunk.point_indices.size() + branch.point_indices.size());
  std::merge(trunk.point_indices.begin(), trunk.point_indices.end(), branch.point_indices.begin(),
             branch.point_indices.end(), std::back_inserter(points));
  points.erase(std::unique(points.begin(), points.end()), points.end());
  trunk.point_indices = std::move(points);
  branch = PerceivedTube{};
}

}  // namespace

bool MeetsSide(const Vec3& end, const Vec3& out, double radius_m, const Cylinder& piece,
               const BranchParams& params, double* t, Vec3* meet) {
  const Vec3 axis = piece.end1 - piece.end0;
  const double length = axis.norm();
  if (!(length > kTiny_m)) return false;
  if (std::abs(out.dot(axis / length)) > std::cos(params.min_angle_rad)) return false;
  // The end's axis from one radius back (a branch may overlap the trunk a little) to well
  // beyond max_reach_m, so that the closest approach is found, then judged.
  const double back_m = radius_m;
  const double span_m = back_m + 2 * (params.max_reach_m + params.max_offset_m);
  const Vec3 ray0 = end - back_m * out;
  const Vec3 ray1 = ray0 + span_m * out;
  double s = 0;
  ClosestSegmentPoints(ray0, ray1, piece.end0, piece.end1, &s, t);
  *meet = piece.end0 + *t * axis;
  if ((ray0 + s * (ray1 - ray0) - *meet).norm() > params.max_offset_m) return false;
  return s * span_m - back_m <= params.max_reach_m;
}

void ClosestSegmentPoints(const Vec3& p0, const Vec3& p1, const Vec3& q0, const Vec3& q1, double* s,
                          double* t) {
  const Vec3 d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double kEps = 1e-18;
  if (a <= kEps && e <= kEps) {
    *s = *t = 0;
    return;
  }
  if (a <= kEps) {
    *s = 0;
    *t = std::clamp(f / e, 0.0, 1.0);
    return;
  }
  const double c = d1.dot(r);
  if (e <= kEps) {
    *t = 0;
    *s = std::clamp(-c / a, 0.0, 1.0);
    return;
  }
  const double b = d1.dot(d2), denom = a * e - b * b;
  double sc = denom > kEps * a * e ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
  double tc = (b * sc + f) / e;
  if (tc < 0) {
    tc = 0;
    sc = std::clamp(-c / a, 0.0, 1.0);
  } else if (tc > 1) {
    tc = 1;
    sc = std::clamp((b - c) / a, 0.0, 1.0);
  }
  *s = sc;
  *t = tc;
}

void JoinBranches(std::vector<PerceivedTube>* tubes, const BranchParams& params,
                  BranchStats* stats) {
  params.Validate();
  BranchStats local;
  BranchStats& st = stats ? *stats : local;
  st = BranchStats{};
  if (!params.enabled) return;
  const int n = static_cast<int>(tubes->size());
  std::vector<char> alive(n, 1);
  std::vector<TubeGraph> graphs(n);
  for (int i = 0; i < n; ++i) graphs[i] = ViewGraph((*tubes)[i]);
  for (;;) {
    Candidate best;
    BranchStats round;
    for (int b = 0; b < n; ++b) {
      if (!alive[b] || (*tubes)[b].cylinders.empty()) continue;
      for (int a = 0; a < n; ++a) {
        if (a == b || !alive[a] || (*tubes)[a].cylinders.empty()) continue;
        Consider(*tubes, graphs, b, a, params, &round, &best);
      }
    }
    if (st.joins == 0) {  // the first round sees every pair as it came from the chain joining
      st.candidates = round.candidates;
      st.rejected_length = round.rejected_length;
    }
    if (best.branch < 0) break;
    Attach(tubes, best, params);
    alive[best.branch] = 0;
    graphs[best.trunk] = ViewGraph((*tubes)[best.trunk]);
    ++st.joins;
  }
  std::vector<PerceivedTube> kept;
  kept.reserve(n);
  for (int i = 0; i < n; ++i) {
    if (alive[i]) kept.push_back(std::move((*tubes)[i]));
  }
  *tubes = std::move(kept);
}

void AttachBranches(std::vector<PerceivedTube>* tubes, const std::vector<Cylinder>& cylinders,
                    const std::vector<JoinedTube>& chains, const std::vector<BranchLink>& links,
                    const BranchParams& params, BranchStats* stats) {
  params.Validate();
  if (!params.enabled) return;
  if (!params.joint) {
    JoinBranches(tubes, params, stats);
    return;
  }
  const int n = static_cast<int>(tubes->size());
  if (static_cast<int>(chains.size()) != n) {
    throw std::invalid_argument("AttachBranches: " + std::to_string(n) + " tubes for " +
                                std::to_string(chains.size()) + " chains");
  }
  std::vector<int> tube_of(cylinders.size(), -1);
  for (int t = 0; t < n; ++t) {
    for (const int c : chains[t].cylinders) tube_of[c] = t;
  }
  std::vector<int> owner(n);  // the tube an attached tube went into, a root for the others
  std::iota(owner.begin(), owner.end(), 0);
  auto find = [&owner](int x) {
    while (owner[x] != x) x = owner[x] = owner[owner[x]];
    return x;
  };
  for (const BranchLink& link : links) {
    const int b = find(tube_of[link.end / 2]), a = find(tube_of[link.cylinder]);
    if (a == b) continue;  // not from one decision: each link joins two trees
    const Cylinder& cb = cylinders[link.end / 2];
    const Vec3& end = link.end % 2 == 0 ? cb.end0 : cb.end1;
    const TubeGraph gb = GraphOf((*tubes)[b]);
    int leaf = -1;
    for (const int l : gb.Leaves()) {
      if (leaf < 0 || (gb.nodes[l] - end).norm() < (gb.nodes[leaf] - end).norm()) leaf = l;
    }
    const PerceivedTube& trunk = (*tubes)[a];
    Candidate c;
    double best_m = std::numeric_limits<double>::infinity();
    for (int p = 0; p < static_cast<int>(trunk.cylinders.size()); ++p) {
      const Cylinder& piece = trunk.cylinders[p];
      const Vec3 axis = piece.end1 - piece.end0;
      const double t =
          axis.squaredNorm() > kTiny_m * kTiny_m
              ? std::clamp((link.meet - piece.end0).dot(axis) / axis.squaredNorm(), 0.0, 1.0)
              : 0.0;
      const Vec3 on = piece.end0 + t * axis;
      if ((on - link.meet).norm() < best_m) {
        best_m = (on - link.meet).norm();
        c = Candidate{link.cost_m, b,  leaf,
                      a,           p,  t,
                      end,         on, 0.5 * (cb.radius_m + cylinders[link.cylinder].radius_m)};
      }
    }
    if (leaf < 0 || c.piece < 0) continue;
    if (c.t <= 0 || c.t >= 1) {  // beyond the piece: at the node there (a joint, in a gap)
      const TubeGraph ga = GraphOf(trunk);
      c.meet = ga.nodes[ga.piece_nodes[c.piece][c.t >= 1 ? 1 : 0]];
    }
    Attach(tubes, c, params);
    owner[b] = a;
  }
  std::vector<PerceivedTube> kept;
  kept.reserve(n);
  for (int i = 0; i < n; ++i) {
    if (owner[i] == i) kept.push_back(std::move((*tubes)[i]));
  }
  *tubes = std::move(kept);
}

}  // namespace tangle
