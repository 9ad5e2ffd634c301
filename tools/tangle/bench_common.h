#pragma once
// The parts of `tangle bench` shared by the tube-count bench (cmd_bench.cpp) and the Leão 2022
// bench (bench_leao.cpp): options, scenes held in memory, the pipelines under test, running
// and scoring one scene, and the worst scenes' reports.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "external_pipeline.h"
#include "tangle/perception/evaluation.h"
#include "tangle/perception/pipeline.h"
#include "tangle/report/report.h"
#include "tangle/scenes/io.h"

namespace tangle::cli {

struct BenchOptions {
  std::string pipelines = "paper";
  std::string sensor;
  std::string family = "paper_bin";
  int scenes = 5;
  int repeats = 3;
  int min_tubes = 1;
  int max_tubes = 10;
  std::string counts;  ///< comma list of tube counts; replaces min/max when given
  std::uint64_t seed = 1;
  std::string out = "out/bench";
  std::string leao;
  std::string params;  ///< parameter file for every built-in pipeline (empty: their own)
  std::vector<std::string> pipeline_cmds;  ///< NAME=COMMAND, external programs
  double cmd_timeout_s = ExternalPipeline::kDefaultTimeout_s;
};

/// A scene an external program failed on: reported, scored as an empty result (all missed).
struct Failure {
  std::string scene;
  std::uint64_t seed = 0;
  std::string what;
  std::string stderr_text;
};

/// Per external pipeline: its failures and the stderr of every run, for the report.
struct ExternalLog {
  std::vector<Failure> failures;
  std::string stderr_log;
};

struct BenchScene {
  GroundTruth truth;
  Cloud cloud;
  std::uint64_t seed = 0;
};

// A bench pipeline: "NAME" runs without knowing the bin, "NAME+bin" gets the scene's bin
// model (pose and inside size, from the ground truth) as a calibrated cell would.
struct BenchPipeline {
  std::string label;
  std::unique_ptr<Pipeline> pipeline;
  bool bin_model = false;
};

std::vector<std::string> SplitCommas(const std::string& s);

/// "NAME+bin" -> "NAME"; any other label unchanged.
std::string BasePipelineName(const std::string& label);

/// The built-in pipelines of --pipelines (NAME or NAME+bin; with --params each made with that
/// file), then the external programs of --pipeline-cmd. Throws InputError for an empty list,
/// a name given twice or a bad parameter file.
void MakeBenchPipelines(const BenchOptions& o, std::vector<std::string>* names,
                        std::vector<BenchPipeline>* pipelines);

/// A built-in pipeline for a camera `camera_height_m` above the bin floor (the paper
/// pipeline's depth window follows the height); with `params_file` that file's parameters
/// as they are.
std::unique_ptr<Pipeline> PipelineForHeight(const std::string& name, double camera_height_m,
                                            const std::string& params_file = {});

/// Runs `pipeline` `repeats` times on the scene and scores the first run; each phase time is
/// the median over the repeats. With `bin_model` the pipeline gets the scene's bin from its
/// ground truth. An external program that fails is logged in `log` and scored as an empty
/// result.
SceneMetrics RunScene(const Pipeline& pipeline, const BenchScene& scene, int repeats,
                      bool bin_model = false, ExternalLog* log = nullptr);

/// The failures section of a report; writes OUT/bench_NAME_stderr.txt.
std::string FailuresMarkdown(const std::string& name, const ExternalLog& log, std::size_t scenes,
                             const std::filesystem::path& out);

/// Reports of the scenes with the lowest micro-recall (OUT/reports/...), appended to `links`.
void WriteWorstReports(const Pipeline& pipeline, bool bin_model, const std::string& name,
                       const std::string& file_label, const std::vector<BenchScene>& scenes,
                       const std::vector<SceneMetrics>& metrics, const std::string& out,
                       const std::function<std::string(std::size_t)>& rerun,
                       std::vector<IndexLink>* links);

/// A preset name or JSON path as part of a file name.
std::string FileLabel(const std::string& text);

/// `tangle bench --leao ROOT` (bench_leao.cpp).
void RunLeaoBench(const BenchOptions& o);

}  // namespace tangle::cli
