#pragma once
// A perception pipeline turns one point cloud into tubes (cylinder chains). Pipelines take
// their parameters once, in their constructor, and Run is const: one pipeline object can
// perceive many clouds, from several threads.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "tangle/perception/bin_model.h"
#include "tangle/perception/tubes.h"
#include "tangle/scenes/cloud.h"

namespace tangle {

class Pipeline {
 public:
  virtual ~Pipeline() = default;
  /// `cloud`: metres, camera frame (z = depth, sensor at the origin), organized with NaN for
  /// missing pixels or unorganized. Index fields of the result refer to `cloud`. Throws
  /// InputError for an empty or all-NaN cloud and for what the pipeline cannot work with
  /// (the paper pipeline: no bin-bottom plane).
  virtual PerceptionResult Run(const Cloud& cloud) const = 0;
  /// Run with the bin known (a calibrated cell, bin_model.h): its floor and walls are removed
  /// by geometry instead of being searched for. A pipeline without that stage ignores it.
  virtual PerceptionResult RunInBin(const Cloud& cloud, const BinModel& bin) const {
    (void)bin;
    return Run(cloud);
  }
  virtual std::string Name() const = 0;
  /// The parameters in use, as the JSON text of the pipeline's parameter file.
  virtual std::string ParamsJson() const = 0;
};

/// Pipelines by name: "paper" (the paper's algorithm on PCL, the faithful baseline) and
/// "organized" (the same stages on the sensor's pixel grid; organized_pipeline.h).
/// `params_json` empty = that pipeline's defaults.
/// Throws InputError for an unknown name or a bad parameter file.
std::unique_ptr<Pipeline> MakePipeline(const std::string& name,
                                       const std::filesystem::path& params_json = {});
std::vector<std::string> PipelineNames();

}  // namespace tangle
