// Chain and branch joins decided together (joint_joining.h) on hand-made cylinders whose
// answer is known, beside the sequential passes (JoinTubes, then JoinBranches) they replace.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "support/cylinder_pieces.h"
#include "tangle/perception/branch_joining.h"
#include "tangle/perception/joint_joining.h"
#include "tangle/perception/tube_joining.h"
#include "tangle/perception/tubes.h"

namespace tangle {
namespace {

constexpr double kRadius_m = 0.0125;
// Inputs are exact decimals; only round-off separates results from the answer.
constexpr double kExact_m = 1e-9;

Cylinder Between(const Vec3& a, const Vec3& b) {
  return test::PieceBetween(a, b, kRadius_m, /*inlier_count=*/100);
}

// The organized pipeline's joining parameters without the range image.
JoiningParams Joining() {
  JoiningParams p;
  p.max_distance_m = 0.2;
  p.max_angle_rad = 120.0 * M_PI / 180.0;
  p.visibility = false;
  return p;
}

// Tubes as the paper pipeline builds them from chains (no bridges).
std::vector<PerceivedTube> Build(const std::vector<Cylinder>& cylinders,
                                 const std::vector<JoinedTube>& chains) {
  std::vector<PerceivedTube> tubes;
  for (const JoinedTube& jt : chains) {
    PerceivedTube t;
    t.length_m = jt.length_m;
    for (std::size_t k = 0; k < jt.cylinders.size(); ++k) {
      const Cylinder& c = cylinders[jt.cylinders[k]];
      t.cylinders.push_back(jt.reversed[k] ? Reversed(c) : c);
    }
    tubes.push_back(t);
  }
  return tubes;
}

struct Outcome {
  std::vector<PerceivedTube> tubes;
  BranchStats stats;
};

Outcome Perceive(const std::vector<Cylinder>& cylinders, const BranchParams& branches) {
  Outcome o;
  const JointJoins joins =
      JoinChainsAndBranches(cylinders, nullptr, Joining(), branches, nullptr, &o.stats);
  o.tubes = Build(cylinders, joins.tubes);
  AttachBranches(&o.tubes, cylinders, joins.tubes, joins.branches, branches, &o.stats);
  return o;
}

BranchParams Sequential() {
  BranchParams p;
  p.joint = false;
  return p;
}

// The joint decision with branches priced by their geometry alone, to show its mechanics.
BranchParams Unpriced() {
  BranchParams p;
  p.joint = true;
  p.branch_cost_m = 0.0;
  return p;
}

// A Y-junction at x = 0.0067: the trunk's left piece ends at x = 0.03, its right piece starts
// 13 cm on (the junction hid it), and the branch comes down at 31° to the trunk, its end
// (0.04, 0.02) 2.2 cm from the left piece's end. End to end through the junction the branch
// costs 0.117 (2.2 cm + 95°), less than the trunk's gap (0.13): the greedy joins the branch
// to the trunk piece. Its axis meets the left piece's side 2.3 cm from that end (gap 3.9 cm).
std::vector<Cylinder> ThroughTheJunction(double left_start_x = -0.2) {
  const Vec3 down = Vec3(-0.857, -0.514, 0).normalized();
  const Vec3 branch_end(0.04, 0.02, 1);
  return {Between({left_start_x, 0, 1}, {0.03, 0, 1}), Between({0.16, 0, 1}, {0.30, 0, 1}),
          Between(branch_end - 0.117 * down, branch_end)};
}

TEST(JointJoining, ABranchMeetingASideIsNotJoinedThroughTheJunction) {
  const std::vector<Cylinder> cylinders = ThroughTheJunction();
  const Outcome sequential = Perceive(cylinders, Sequential());
  EXPECT_EQ(sequential.tubes.size(), 2u) << "the greedy's chain through the junction";
  const Outcome joint = Perceive(cylinders, Unpriced());
  ASSERT_EQ(joint.tubes.size(), 1u);
  EXPECT_EQ(joint.stats.joins, 1);
  const PerceivedTube& tree = joint.tubes[0];
  EXPECT_EQ(GraphProblem(tree), "");
  const TubeGraph g = GraphOf(tree);
  ASSERT_EQ(g.BranchPoints().size(), 1u);
  // Where the branch's axis meets the trunk's: y = 0 at x = 0.04 - 0.02 * 0.857 / 0.514.
  const Vec3 junction(0.04 - 0.02 * 0.857 / 0.514, 0, 1);
  EXPECT_LT((g.nodes[g.BranchPoints()[0]] - junction).norm(), kExact_m);
  EXPECT_EQ(g.Leaves().size(), 3u);
}

TEST(JointJoining, TheChainLimitHoldsPerChainNotPerTree) {
  // The trunk 0.28 + 0.13 + 0.14 = 0.55 m (under the 60 cm chain limit), the tree with the
  // branch and its link 0.71 m (over it).
  const std::vector<Cylinder> cylinders = ThroughTheJunction(-0.25);
  const Outcome joint = Perceive(cylinders, Unpriced());
  ASSERT_EQ(joint.tubes.size(), 1u);
  EXPECT_GT(joint.tubes[0].length_m, Joining().max_tube_length_m);
  EXPECT_EQ(GraphOf(joint.tubes[0]).BranchPoints().size(), 1u);
  BranchParams short_trees = Unpriced();
  short_trees.max_tree_length_m = 0.65;
  const Outcome limited = Perceive(cylinders, short_trees);
  EXPECT_EQ(limited.tubes.size(), 2u) << "over max_tree_length_m";
}

TEST(JointJoining, ABranchMeetingAGapJoinsAtTheJoint) {
  // The trunk in two collinear pieces with a 4 cm gap where the branch meets it: the gap is a
  // side once the trunk's pieces are joined. The sequential passes see no side there.
  const std::vector<Cylinder> cylinders = {Between({-0.2, 0, 1}, {0.03, 0, 1}),
                                           Between({0.07, 0, 1}, {0.25, 0, 1}),
                                           Between({0.05, 0.15, 1}, {0.05, 0.03, 1})};
  EXPECT_EQ(Perceive(cylinders, Sequential()).tubes.size(), 2u);
  const Outcome joint = Perceive(cylinders, Unpriced());
  ASSERT_EQ(joint.tubes.size(), 1u);
  const TubeGraph g = GraphOf(joint.tubes[0]);
  EXPECT_EQ(GraphProblem(joint.tubes[0]), "");
  ASSERT_EQ(g.BranchPoints().size(), 1u);
  // The joint's node: the midpoint of the two trunk ends (GraphOf).
  EXPECT_LT((g.nodes[g.BranchPoints()[0]] - Vec3(0.05, 0, 1)).norm(), kExact_m);
}

TEST(JointJoining, TwoPiecesOfABendStayAChain) {
  // A 40° bend: the first piece's axis passes the second's 5 mm from its end, at 40°, a
  // branch-like meeting that is cheaper (3.4 cm) than the chain pair (5.6 cm). Near a free end
  // it is no side until that end is joined, and the chain join takes it first.
  const double a = 40.0 * M_PI / 180.0;
  const Vec3 start(0.015, 0.005, 1);
  const std::vector<Cylinder> cylinders = {
      Between({-0.2, 0, 1}, {0, 0, 1}),
      Between(start, start + 0.2 * Vec3(std::cos(a), std::sin(a), 0))};
  const Outcome joint = Perceive(cylinders, Unpriced());
  ASSERT_EQ(joint.tubes.size(), 1u);
  EXPECT_EQ(joint.tubes[0].cylinders.size(), 2u);
  EXPECT_TRUE(GraphOf(joint.tubes[0]).BranchPoints().empty());
  EXPECT_EQ(joint.stats.joins, 0);
}

TEST(JointJoining, OffOrSequentialGivesTheGreedysChains) {
  const std::vector<Cylinder> cylinders = ThroughTheJunction();
  for (const bool enabled : {false, true}) {
    BranchParams p = Sequential();
    p.enabled = enabled;
    const JointJoins joins = JoinChainsAndBranches(cylinders, nullptr, Joining(), p);
    const std::vector<JoinedTube> greedy = JoinTubes(cylinders, nullptr, Joining());
    ASSERT_EQ(joins.tubes.size(), greedy.size());
    for (std::size_t t = 0; t < greedy.size(); ++t) {
      EXPECT_EQ(joins.tubes[t].cylinders, greedy[t].cylinders);
      EXPECT_EQ(joins.tubes[t].reversed, greedy[t].reversed);
    }
    EXPECT_TRUE(joins.branches.empty());
  }
}

TEST(JointJoining, BranchCostKeepsAnEndForTheChain) {
  // At the default price (0.1 m above its geometry) the branch's side (3.9 cm + 0.1) costs
  // more than its chain join through the junction (0.117): the greedy's answer again. The
  // side wins up to a price of 0.117 - 0.039.
  BranchParams p;
  p.joint = true;
  ASSERT_DOUBLE_EQ(p.branch_cost_m, 0.1);
  EXPECT_EQ(Perceive(ThroughTheJunction(), p).tubes.size(), 2u);
  p.branch_cost_m = 0.07;
  EXPECT_EQ(Perceive(ThroughTheJunction(), p).tubes.size(), 1u);
  p.branch_cost_m = -0.01;
  EXPECT_THROW(p.Validate(), std::exception);
}

// A 50 cm trunk along x; a 12 cm piece coming down at 90° whose end stops 3 cm above the
// trunk's axis (its side costs 0.03 + 0.1 = 0.13); and that piece's continuation, 17 cm
// long, 14 cm beyond its upper end in line (a chain pair of 0.14). Piece and continuation
// make a 0.43 m chain, too long for a branch (0.28 m).
std::vector<Cylinder> RestingWithItsContinuation() {
  return {Between({-0.25, 0, 1}, {0.25, 0, 1}), Between({0, 0.15, 1}, {0, 0.03, 1}),
          Between({0, 0.29, 1}, {0, 0.46, 1})};
}

TEST(JointJoining, ASideWaitsForItsChainsContinuation) {
  BranchParams p;
  p.joint = true;
  ASSERT_DOUBLE_EQ(p.chain_first_m, 0.1);
  const Outcome waited = Perceive(RestingWithItsContinuation(), p);
  ASSERT_EQ(waited.tubes.size(), 2u) << "the trunk, and the piece with its continuation";
  for (const PerceivedTube& t : waited.tubes) EXPECT_TRUE(GraphOf(t).BranchPoints().empty());
  EXPECT_EQ(waited.stats.joins, 0);
  // Without waiting the side (0.13) goes before the chain pair (0.14), which then makes the
  // branch too long: a false branch and the continuation left alone.
  p.chain_first_m = 0.0;
  const Outcome greedy = Perceive(RestingWithItsContinuation(), p);
  EXPECT_EQ(greedy.tubes.size(), 2u);
  EXPECT_EQ(greedy.stats.joins, 1);
  // Waiting only for pairs at most 0.005 dearer than the side: the same as not waiting.
  p.chain_first_m = 0.005;
  EXPECT_EQ(Perceive(RestingWithItsContinuation(), p).stats.joins, 1);
  p.chain_first_m = -0.01;
  EXPECT_THROW(p.Validate(), std::exception);
}

TEST(JointJoining, AShortBranchChainStillTakesItsSide) {
  // The continuation 5 cm long: piece, gap and continuation (0.31 m) are too long for a
  // branch, so the side waits, the chain pair is joined and the side is refused by length.
  // With the continuation 1.9 cm long (0.12 + 0.14 + 0.019 = 0.279 m, not too long) the
  // side does not wait: one tree whose branch is the piece with its continuation.
  std::vector<Cylinder> cylinders = RestingWithItsContinuation();
  BranchParams p;
  p.joint = true;
  cylinders[2] = Between({0, 0.29, 1}, {0, 0.34, 1});
  EXPECT_EQ(Perceive(cylinders, p).stats.joins, 0);
  cylinders[2] = Between({0, 0.29, 1}, {0, 0.309, 1});
  const Outcome tree = Perceive(cylinders, p);
  ASSERT_EQ(tree.tubes.size(), 1u);
  EXPECT_EQ(tree.stats.joins, 1);
  EXPECT_EQ(GraphOf(tree.tubes[0]).BranchPoints().size(), 1u);
}

TEST(JointJoining, ASideWaitsForTheContinuationOfTheTreeItMeets) {
  // A 52 cm chain whose end stops 2 cm above the middle of a 26 cm piece (side 0.12), and
  // that piece's continuation in line, 20 cm long, 13 cm beyond its end (a chain pair of
  // 0.13). After the side the tree (0.80 m) could not take the continuation (1.13 m > 1.0).
  const std::vector<Cylinder> cylinders = {Between({-0.13, 0, 1}, {0.13, 0, 1}),
                                           Between({0, 0.54, 1}, {0, 0.02, 1}),
                                           Between({0.26, 0, 1}, {0.46, 0, 1})};
  BranchParams p;
  p.joint = true;
  const Outcome waited = Perceive(cylinders, p);
  EXPECT_EQ(waited.stats.joins, 0);
  ASSERT_EQ(waited.tubes.size(), 2u);
  EXPECT_EQ(waited.tubes[0].cylinders.size(), 2u) << "the piece and its continuation";
  p.chain_first_m = 0.0;
  const Outcome greedy = Perceive(cylinders, p);
  EXPECT_EQ(greedy.stats.joins, 1);
  EXPECT_EQ(greedy.tubes.size(), 2u) << "a false tree and the continuation alone";
}

TEST(JointJoining, AnAimlessPieceTakesNoSide) {
  // A piece coming down at 90° onto a trunk's side: a branch, unless it is marked aimless
  // (an end cap: its fitted axis is any line through the cap's centre).
  const std::vector<Cylinder> cylinders = {Between({-0.25, 0, 1}, {0.25, 0, 1}),
                                           Between({0, 0.15, 1}, {0, 0.03, 1})};
  BranchParams p;
  p.joint = true;
  EXPECT_EQ(JoinChainsAndBranches(cylinders, nullptr, Joining(), p).branches.size(), 1u);
  const JointJoins joins =
      JoinChainsAndBranches(cylinders, nullptr, Joining(), p, nullptr, nullptr, {}, {0, 1});
  EXPECT_TRUE(joins.branches.empty());
  EXPECT_EQ(joins.tubes.size(), 2u);
  // The trunk marked instead: it is still met.
  EXPECT_EQ(JoinChainsAndBranches(cylinders, nullptr, Joining(), p, nullptr, nullptr, {}, {1, 0})
                .branches.size(),
            1u);
}

}  // namespace
}  // namespace tangle
