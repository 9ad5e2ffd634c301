#pragma once
// Subcommand registration. Each Add*Command adds one subcommand to `app` with its own
// options and callback. Callbacks throw tangle::InputError for bad input (exit 2) and other
// exceptions for runtime failures (exit 1).
#include <CLI/CLI.hpp>

#include "tangle/scenes/ground_truth.h"
#include "tangle/scenes/scene_spec.h"

namespace tangle::cli {

void AddGenerateCommand(CLI::App& app);
void AddRenderCommand(CLI::App& app);
void AddPerceiveCommand(CLI::App& app);
void AddEvaluateCommand(CLI::App& app);
void AddRunCommand(CLI::App& app);
void AddDatasetCommand(CLI::App& app);
void AddSweepCommand(CLI::App& app);
void AddBenchCommand(CLI::App& app);
void AddImportLeaoCommand(CLI::App& app);
void AddReportCommand(CLI::App& app);
void AddClearCommand(CLI::App& app);
void AddSettleCommand(CLI::App& app);

/// Resettles `truth`'s tubes from their poses under `physics` (physics.h Resettle), prints
/// the per-tube farthest-node motion with median and p90, and stores the new poses, the
/// settle report and the resettle report in `truth` (cmd_settle.cpp).
void ResettleTruth(const PhysicsParams& physics, GroundTruth* truth);

/// `tangle bench --clear` (cmd_clear.cpp): policy comparison over seeded bins.
struct ClearBenchFlags {
  bool enabled = false;
  std::string policies = "highest,least_occluded,longest_free_stretch,random,oracle";
  std::string specs = "paper_bin_10,full_bin_30";
  std::string motions = "straight";
};
void RunClearBenchCommand(const ClearBenchFlags& flags, const std::string& pipelines, int seeds,
                          std::uint64_t base_seed, const std::string& out);

}  // namespace tangle::cli
