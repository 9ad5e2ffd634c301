// `tangle evaluate SCENE_DIR [--tubes tubes.json] [-o metrics.json]`: scores perceived tubes
// against the scene's ground truth (DESIGN §9), prints a table and writes metrics.json.
#include <iostream>
#include <memory>
#include <string>

#include "cli_util.h"
#include "commands.h"
#include "tangle/perception/evaluation.h"
#include "tangle/scenes/io.h"

namespace tangle::cli {
namespace {

struct EvaluateOptions {
  std::string scene_dir;
  std::string tubes;
  std::string output;
  bool quiet = false;
};

void RunEvaluate(const EvaluateOptions& o) {
  const fs::path scene_dir = o.scene_dir;
  const fs::path tubes = o.tubes.empty() ? scene_dir / "tubes.json" : fs::path(o.tubes);
  const fs::path output = o.output.empty() ? scene_dir / "metrics.json" : fs::path(o.output);
  if (!o.output.empty()) CheckOutputFile(output, "-o");
  const SceneMetrics metrics = EvaluateSceneFolder(scene_dir, tubes);
  WriteFileAtomic(output, MetricsToJson(metrics));
  if (!o.quiet) {
    std::cout << FormatMetricsTable(metrics);
    std::cout << "metrics written to " << output.string() << "\n";
  }
}

}  // namespace

void AddEvaluateCommand(CLI::App& app) {
  auto options = std::make_shared<EvaluateOptions>();
  auto* cmd = app.add_subcommand(
      "evaluate",
      "Score perceived tubes (tubes.json) against a scene's ground truth; writes metrics.json");
  cmd->add_option("scene_dir", options->scene_dir,
                  "Scene folder with truth.json and cloud.pcd or cloud.ply (labelled)")
      ->required();
  cmd->add_option("--tubes", options->tubes, "Perceived tubes (default: SCENE_DIR/tubes.json)");
  cmd->add_option("-o,--output", options->output,
                  "Where to write metrics.json (default: SCENE_DIR/metrics.json)");
  cmd->add_flag("-q,--quiet", options->quiet, "Do not print the table");
  cmd->callback([options] { RunEvaluate(*options); });
}

}  // namespace tangle::cli
