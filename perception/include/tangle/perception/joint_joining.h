#pragma once
// Chain and branch joins decided together (BranchParams::joint). The paper's greedy joining
// (tube_joining.h) takes end pairs cheapest first; a branch join (branch_joining.h) is a free
// end meeting another piece's side. Run one after the other, the chain joining may take a
// branch's end for a join through the junction, and a piece refused as a chain join is left
// over for the branch pass. Here both kinds of join are one list sorted by one price — a chain
// pair by the paper's key (gap + 0.001 m/° · angular distance), a branch by its gap to the
// side + the same weight · the angle by which its axis misses the meeting point +
// BranchParams::branch_cost_m — and taken cheapest first: each end joins once (to another end,
// or to a side) or stays free. The 60 cm limit (JoiningParams::max_tube_length_m) applies to
// each chain, the tree limit (BranchParams::max_tree_length_m) to the whole tree. Chains
// stay chains: a side waits for the continuation of its chain's other end when that is
// nearly as cheap (BranchParams::chain_first_m), since a branch may not grow beyond
// max_branch_length_m, and pieces whose axis aims nowhere (end caps) take no side.
#include <vector>

#include "tangle/perception/branch_joining.h"
#include "tangle/perception/params.h"
#include "tangle/perception/tube_joining.h"
#include "tangle/perception/tubes.h"

namespace tangle {

struct JointJoins {
  std::vector<JoinedTube> tubes;     ///< the chains, as JoinTubes returns them
  std::vector<BranchLink> branches;  ///< in the order taken; each joins two different trees
};

/// The joint decision. With branches.enabled or branches.joint false: JoinTubes' chains and
/// no links (the sequential passes; AttachBranches then runs JoinBranches). The exchange
/// search of JoiningParams::no_join_cost_m is not run in the joint order (its cut-off is).
/// `range_image` and `test` as for JoinTubes. `aimless` (per cylinder, may be shorter or
/// empty) marks pieces whose axis points nowhere, e.g. end caps (a sphere fits a cylinder in
/// any direction through its centre): their ends take no side; they still chain-join and
/// can be met. The trees are made by AttachBranches (branch_joining.h) from the tubes built
/// of the chains. Deterministic.
JointJoins JoinChainsAndBranches(const std::vector<Cylinder>& cylinders,
                                 const RangeImage* range_image, const JoiningParams& params,
                                 const BranchParams& branches, JoiningStats* stats = nullptr,
                                 BranchStats* branch_stats = nullptr, const JoinTest& test = {},
                                 const std::vector<char>& aimless = {});

}  // namespace tangle
