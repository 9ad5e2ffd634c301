#pragma once
// Policy comparison for bin clearing (`tangle bench --clear`): every policy and
// pipeline clears the same seeded piles; rows pool the picks of all seeds of a spec.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tangle/picking/clearing.h"
#include "tangle/scenes/scene_spec.h"

namespace tangle {

struct ClearBenchOptions {
  std::vector<SceneSpec> specs;  ///< each run with seeds base_seed .. base_seed + seeds - 1
  int seeds = 10;
  std::uint64_t base_seed = 1;
  std::vector<std::string> policies = {"highest", "oracle"};
  std::vector<std::string> pipelines = {"organized"};
  std::string gripper = "two_finger";
  /// Lift motions (picking.h ParseLiftMotion); every policy is run with each, on the same piles.
  std::vector<std::string> motions = {"straight"};
};

struct ClearBenchRow {
  std::string spec, policy, pipeline;
  std::string motion = "straight";
  int bins = 0;   ///< seeds
  int tubes = 0;  ///< over all bins
  int picks = 0;
  int successful_picks = 0;
  int entangled_picks = 0;
  int dropped_picks = 0;
  int missed_picks = 0;
  int wrong_tube_picks = 0;
  int no_grasp_picks = 0;
  int disturbing_successes = 0;  ///< successes that moved a neighbour >= 2 cm
  int tubes_removed = 0;
  int cleared_bins = 0;
  double success_rate = 0.0;  ///< successful / picks
  double picks_per_removed_tube = 0.0;
  double entangled_rate = 0.0;     ///< entangled / picks
  double clearance = 0.0;          ///< removed / tubes
  double median_cycle_s = 0.0;     ///< wall, over all picks
  double median_clearing_s = 0.0;  ///< wall, over bins
};

/// Runs every (spec, policy, pipeline, seed) clearing, bins in parallel (TBB); the counts do
/// not depend on the thread count. `progress(done, total)` may be empty.
std::vector<ClearBenchRow> RunClearBench(const ClearBenchOptions& options,
                                         const std::function<void(int, int)>& progress = {});
std::string ClearBenchCsv(const std::vector<ClearBenchRow>& rows);
/// The comparison table, then the failures broken down by outcome.
std::string ClearBenchMarkdown(const std::vector<ClearBenchRow>& rows);

}  // namespace tangle
