// Chain and branch joins in one order of one price (joint_joining.h).
#include "tangle/perception/joint_joining.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <utility>

namespace tangle {

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

// A branch candidate: end `end` meets cylinder `cylinder`'s side at `meet`. `near_end` is
// that cylinder's end within min_end_clearance_m of the meeting point (-1: none); such a
// meeting is a side only once that end is joined (a joint, not a free end). With `pair` >= 0
// the side is the gap of that chain pair (its straight segment, `cylinder` the pair's first
// cylinder), a side only once the pair is joined: a junction often cuts the trunk there.
struct Side {
  double cost_m;
  double gap_m;
  int end, cylinder, near_end, pair;
  Vec3 meet;
};

double SideCost(const Vec3& end, const Vec3& out, const Vec3& meet, const JoiningParams& params,
                const BranchParams& branches) {
  const Vec3 to_meet = meet - end;
  const double gap = to_meet.norm();
  // As the chain key's angular distance is 0 below close_distance_m (paper §3.2).
  const double miss_deg = gap < params.close_distance_m
                              ? 0.0
                              : std::atan2(out.cross(to_meet).norm(), out.dot(to_meet)) * kRadToDeg;
  return gap + params.angle_weight_m_per_deg * miss_deg + branches.branch_cost_m;
}

// Whether cylinder c's axis points somewhere: not a fragment shorter than the tube's radius,
// not a piece marked aimless (an end cap, whose fitted axis is any line through its sphere's
// centre).
bool Aims(const std::vector<Cylinder>& cylinders, const std::vector<char>& aimless, int c) {
  if (c < static_cast<int>(aimless.size()) && aimless[c]) return false;
  return cylinders[c].length_m >= cylinders[c].radius_m;
}

// The gaps of chain pairs as sides.
void GapSides(const std::vector<Cylinder>& cylinders, const std::vector<JoinCandidate>& pairs,
              const JoiningParams& params, const BranchParams& branches,
              const std::vector<char>& aimless, std::vector<Side>* sides) {
  const int ends = 2 * static_cast<int>(cylinders.size());
  for (int k = 0; k < static_cast<int>(pairs.size()); ++k) {
    const JoinCandidate& p = pairs[k];
    Cylinder gap;
    gap.end0 = EndPoint(cylinders, p.a);
    gap.end1 = EndPoint(cylinders, p.b);
    const double half_m = 0.5 * (gap.end1 - gap.end0).norm();
    if (!(half_m > 0)) continue;
    const Vec3 mid = 0.5 * (gap.end0 + gap.end1);
    const double within_m =
        half_m + branches.max_reach_m + branches.max_offset_m + cylinders[p.a / 2].radius_m;
    for (int e = 0; e < ends; ++e) {
      if (e / 2 == p.a / 2 || e / 2 == p.b / 2) continue;
      if (!Aims(cylinders, aimless, e / 2)) continue;
      const Vec3& end = EndPoint(cylinders, e);
      if ((end - mid).norm() > within_m) continue;
      const Vec3 out = Outward(cylinders, e);
      double t = 0;
      Vec3 meet;
      if (!MeetsSide(end, out, cylinders[e / 2].radius_m, gap, branches, &t, &meet)) continue;
      const double cost = SideCost(end, out, meet, params, branches);
      if (params.no_join_cost_m > 0 && !(cost < params.no_join_cost_m)) continue;
      sides->push_back({cost, (meet - end).norm(), e, p.a / 2, -1, k, meet});
    }
  }
}

std::vector<Side> SideCandidates(const std::vector<Cylinder>& cylinders,
                                 const std::vector<JoinCandidate>& pairs,
                                 const JoiningParams& params, const BranchParams& branches,
                                 const std::vector<char>& aimless) {
  std::vector<Side> sides;
  GapSides(cylinders, pairs, params, branches, aimless, &sides);
  const int n = static_cast<int>(cylinders.size());
  for (int e = 0; e < 2 * n; ++e) {
    if (!Aims(cylinders, aimless, e / 2)) continue;
    const Cylinder& c = cylinders[e / 2];
    const Vec3& end = EndPoint(cylinders, e);
    const Vec3 out = Outward(cylinders, e);
    for (int j = 0; j < n; ++j) {
      if (j == e / 2) continue;
      double t = 0;
      Vec3 meet;
      if (!MeetsSide(end, out, c.radius_m, cylinders[j], branches, &t, &meet)) continue;
      const bool near0 = (meet - cylinders[j].end0).norm() < branches.min_end_clearance_m;
      const bool near1 = (meet - cylinders[j].end1).norm() < branches.min_end_clearance_m;
      if (near0 && near1) continue;  // a piece too short to have a side
      const double cost = SideCost(end, out, meet, params, branches);
      if (params.no_join_cost_m > 0 && !(cost < params.no_join_cost_m)) continue;
      sides.push_back({cost, (meet - end).norm(), e, j,
                       near0   ? 2 * j
                       : near1 ? 2 * j + 1
                               : -1,
                       -1, meet});
    }
  }
  std::stable_sort(sides.begin(), sides.end(),
                   [](const Side& x, const Side& y) { return x.cost_m < y.cost_m; });
  return sides;
}

// Union-find with a length per set.
class Sets {
 public:
  explicit Sets(const std::vector<Cylinder>& cylinders)
      : parent_(cylinders.size()), length_(cylinders.size()) {
    std::iota(parent_.begin(), parent_.end(), 0);
    for (std::size_t i = 0; i < cylinders.size(); ++i) length_[i] = cylinders[i].length_m;
  }
  int Find(int x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  double Length(int x) { return length_[Find(x)]; }
  // Unites the sets of a and b (different) with `gap_m` between them; returns the new root.
  int Unite(int a, int b, double gap_m) {
    const int ra = Find(a), rb = Find(b);
    parent_[rb] = ra;
    length_[ra] += length_[rb] + gap_m;
    return ra;
  }

 private:
  std::vector<int> parent_;
  std::vector<double> length_;
};

// The joint greedy: chain pairs and sides, cheapest first.
class Decision {
 public:
  Decision(const std::vector<Cylinder>& cylinders, const RangeImage* range_image,
           const JoiningParams& params, const BranchParams& branches, JoiningStats& st,
           BranchStats& bst)
      : cylinders_(cylinders),
        range_image_(range_image),
        params_(params),
        branches_(branches),
        st_(st),
        bst_(bst),
        chains_(cylinders),
        trees_(cylinders),
        partner_(2 * cylinders.size(), -1),
        used_(2 * cylinders.size(), 0),
        branch_chain_(cylinders.size(), 0),
        waiting_(2 * cylinders.size()) {}

  void Run(const std::vector<JoinCandidate>& pairs, const std::vector<Side>& sides) {
    pairs_ = &pairs;
    sides_ = &sides;
    deferred_.assign(pairs.size(), {});
    std::size_t k = 0;
    while (next_pair_ < static_cast<int>(pairs.size()) || k < sides.size()) {
      // Ties go to the chain pair: a chain join is the paper's default.
      if (k == sides.size() || (next_pair_ < static_cast<int>(pairs.size()) &&
                                !(sides[k].cost_m < pairs[next_pair_].cost_m))) {
        const int j = next_pair_++;
        TryChain(pairs[j]);
        const std::vector<int> retry = std::move(deferred_[j]);
        for (const int w : retry) TrySide(w);
      } else {
        TrySide(static_cast<int>(k++));
      }
    }
  }

  JointJoins Result() {
    JointJoins out;
    out.branches = std::move(links_);
    const int n = static_cast<int>(cylinders_.size());
    std::vector<char> done(n, 0);
    // Each chain from its terminal cylinder of the smaller index, from the unjoined end.
    for (int c = 0; c < n; ++c) {
      if (done[c] || (partner_[2 * c] >= 0 && partner_[2 * c + 1] >= 0)) continue;
      JoinedTube tube;
      int entry = partner_[2 * c] < 0 ? 2 * c : 2 * c + 1;
      for (;;) {
        const int cyl = entry / 2;
        done[cyl] = 1;
        tube.cylinders.push_back(cyl);
        tube.reversed.push_back(entry % 2 == 1);
        const int next = partner_[entry ^ 1];
        if (next < 0) break;
        entry = next;
      }
      tube.length_m = chains_.Length(c);
      out.tubes.push_back(std::move(tube));
    }
    // By each chain's smallest cylinder index, as JoinTubes.
    std::vector<std::pair<int, int>> order;
    for (int t = 0; t < static_cast<int>(out.tubes.size()); ++t) {
      const auto& cs = out.tubes[t].cylinders;
      order.emplace_back(*std::min_element(cs.begin(), cs.end()), t);
    }
    std::sort(order.begin(), order.end());
    std::vector<JoinedTube> sorted;
    sorted.reserve(order.size());
    for (const auto& [smallest, t] : order) sorted.push_back(std::move(out.tubes[t]));
    out.tubes = std::move(sorted);
    return out;
  }

 private:
  void TryChain(const JoinCandidate& p) {
    const int ca = p.a / 2, cb = p.b / 2;
    if (trees_.Find(ca) == trees_.Find(cb)) {
      ++st_.rejected_same_tube;
      return;
    }
    if (used_[p.a] || used_[p.b]) {
      ++st_.rejected_not_free;
      return;
    }
    const double euclid = Euclid(p);
    const bool branch = branch_chain_[chains_.Find(ca)] || branch_chain_[chains_.Find(cb)];
    if (!LengthsAllow(p)) {
      ++st_.rejected_length;
      return;
    }
    if (params_.visibility &&
        !GapIsCovered(*range_image_, EndPoint(cylinders_, p.a), EndPoint(cylinders_, p.b),
                      params_.visibility_radius_m)) {
      ++st_.rejected_visibility;
      return;
    }
    used_[p.a] = used_[p.b] = 1;
    partner_[p.a] = p.b;
    partner_[p.b] = p.a;
    branch_chain_[chains_.Unite(ca, cb, euclid)] = branch ? 1 : 0;
    trees_.Unite(ca, cb, euclid);
    ++st_.joins;
    // Sides that met these ends are sides of a joint now.
    for (const int end : {p.a, p.b}) {
      const std::vector<int> waiting = std::move(waiting_[end]);
      for (const int k : waiting) TrySide(k);
    }
  }

  void TrySide(int k) {
    const Side& s = (*sides_)[k];
    const int c = s.end / 2;
    if (used_[s.end] || trees_.Find(c) == trees_.Find(s.cylinder)) return;
    if (s.near_end >= 0 && !used_[s.near_end]) {
      waiting_[s.near_end].push_back(k);
      return;
    }
    if (s.pair >= 0) {
      const JoinCandidate& p = (*pairs_)[s.pair];
      if (partner_[p.a] != p.b) {
        if (!used_[p.a] && !used_[p.b]) {
          waiting_[p.a].push_back(k);
          waiting_[p.b].push_back(k);
        }
        return;
      }
    }
    const int before = ChainFirst(s);
    if (before >= 0) {
      deferred_[before].push_back(k);
      return;
    }
    if (std::min(trees_.Length(c), trees_.Length(s.cylinder)) > branches_.max_branch_length_m ||
        trees_.Length(c) + trees_.Length(s.cylinder) + s.gap_m > branches_.max_tree_length_m) {
      ++bst_.rejected_length;
      return;
    }
    used_[s.end] = 1;
    branch_chain_[chains_.Find(c)] = 1;
    trees_.Unite(s.cylinder, c, s.gap_m);
    links_.push_back({s.end, s.cylinder, s.meet, s.cost_m});
    const std::vector<int> waiting = std::move(waiting_[s.end]);
    for (const int w : waiting) TrySide(w);
  }

  double Euclid(const JoinCandidate& p) const {
    return (EndPoint(cylinders_, p.b) - EndPoint(cylinders_, p.a)).norm();
  }

  // The length limits of a chain pair: the chain, a branch's chain, the tree.
  bool LengthsAllow(const JoinCandidate& p) {
    const int ca = p.a / 2, cb = p.b / 2;
    const double euclid = Euclid(p);
    const double joined = chains_.Length(ca) + chains_.Length(cb) + euclid;
    const bool branch = branch_chain_[chains_.Find(ca)] || branch_chain_[chains_.Find(cb)];
    return !(joined > params_.max_tube_length_m ||
             (branch && joined > branches_.max_branch_length_m) ||
             trees_.Length(ca) + trees_.Length(cb) + euclid > branches_.max_tree_length_m);
  }

  // A side makes one tree of two and its end's chain a branch, which may then not grow
  // beyond max_branch_length_m. The first chain pair not yet tried, at most chain_first_m
  // dearer than the side, from a free end of one of the two trees (not the side's own end) to
  // a third tree, that the lengths allow now but would refuse after the side; or -1. Such a
  // side waits until that pair is decided.
  int ChainFirst(const Side& s) {
    const int c = s.end / 2;
    const int ta = trees_.Find(c), tb = trees_.Find(s.cylinder);
    const int branch = chains_.Find(c);
    const double merged_m = trees_.Length(c) + trees_.Length(s.cylinder) + s.gap_m;
    const double until_m = s.cost_m + branches_.chain_first_m;
    const int n = static_cast<int>(pairs_->size());
    for (int j = next_pair_; j < n && (*pairs_)[j].cost_m < until_m; ++j) {
      const JoinCandidate& p = (*pairs_)[j];
      if (used_[p.a] || used_[p.b] || p.a == s.end || p.b == s.end) continue;
      const int ra = trees_.Find(p.a / 2), rb = trees_.Find(p.b / 2);
      const bool in_a = ra == ta || ra == tb, in_b = rb == ta || rb == tb;
      if (in_a == in_b || !LengthsAllow(p)) continue;
      const int mine = in_a ? p.a : p.b, other = in_a ? p.b : p.a;
      const double euclid = Euclid(p);
      const double chain_m = chains_.Length(p.a / 2) + chains_.Length(p.b / 2) + euclid;
      if (merged_m + trees_.Length(other / 2) + euclid > branches_.max_tree_length_m ||
          (chains_.Find(mine / 2) == branch && chain_m > branches_.max_branch_length_m)) {
        return j;
      }
    }
    return -1;
  }

  const std::vector<Cylinder>& cylinders_;
  const RangeImage* range_image_;
  const JoiningParams& params_;
  const BranchParams& branches_;
  JoiningStats& st_;
  BranchStats& bst_;
  Sets chains_, trees_;
  std::vector<int> partner_;
  std::vector<char> used_;          // per end: chain-joined or a branch's root
  std::vector<char> branch_chain_;  // per chain root: its end is a branch's root
  std::vector<std::vector<int>> waiting_;
  std::vector<std::vector<int>> deferred_;  // per chain pair: the sides waiting for it
  int next_pair_ = 0;
  const std::vector<JoinCandidate>* pairs_ = nullptr;
  const std::vector<Side>* sides_ = nullptr;
  std::vector<BranchLink> links_;
};

}  // namespace

JointJoins JoinChainsAndBranches(const std::vector<Cylinder>& cylinders,
                                 const RangeImage* range_image, const JoiningParams& params,
                                 const BranchParams& branches, JoiningStats* stats,
                                 BranchStats* branch_stats, const JoinTest& test,
                                 const std::vector<char>& aimless) {
  branches.Validate();
  if (!branches.enabled || !branches.joint) {
    return {JoinTubes(cylinders, range_image, params, stats, test), {}};
  }
  params.Validate();
  if (params.visibility && range_image == nullptr) {
    throw std::invalid_argument(
        "JoinChainsAndBranches: visibility constraint without a range image");
  }
  JoiningStats local;
  JoiningStats& st = stats ? *stats : local;
  st = JoiningStats{};
  BranchStats local_branches;
  BranchStats& bst = branch_stats ? *branch_stats : local_branches;
  bst = BranchStats{};
  const std::vector<JoinCandidate> pairs =
      ChainCandidates(cylinders, range_image, params, &st, test);
  st.candidate_pairs = static_cast<int>(pairs.size());
  const std::vector<Side> sides = SideCandidates(cylinders, pairs, params, branches, aimless);
  bst.candidates = static_cast<int>(sides.size());
  Decision decision(cylinders, range_image, params, branches, st, bst);
  decision.Run(pairs, sides);
  JointJoins out = decision.Result();
  bst.joins = static_cast<int>(out.branches.size());
  return out;
}

}  // namespace tangle
