#pragma once
// One scene from a spec: generate tubes, settle them, render the sensor, fill the ground
// truth (DESIGN §2), and write the scene folder (DESIGN §7).
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "tangle/scenes/capture.h"
#include "tangle/scenes/ground_truth.h"
#include "tangle/scenes/scene_spec.h"

namespace tangle {

/// The sensor of a spec: the preset (by name or path) placed at spec.sensor's pose.
SensorSpec ResolveSensor(const SceneSpec& spec);

/// Checks everything about a spec that can be checked before any simulation: field ranges,
/// tube spec against bin, sensor preset and pose. Throws InputError prefixed by `where`.
void ValidateSceneSpec(const SceneSpec& spec, const std::string& where = "spec");

struct StageTimes {
  double generate_s = 0.0;
  double settle_s = 0.0;
  double render_s = 0.0;      ///< frame_s + visibility_s (and the scene's BVH build)
  double frame_s = 0.0;       ///< scene set-up and SensorSimulator::Render
  double visibility_s = 0.0;  ///< ComputeVisibility
  double write_s = 0.0;
};

struct GeneratedScene {
  SceneSpec spec;     ///< resolved (every default filled in)
  GroundTruth truth;  ///< poses, settle report, sensor, visibility figures
  Capture capture;    ///< the sensor frame
  StageTimes times;
};

/// Generate → settle → render → visibility. Deterministic in spec (and so in spec.seed):
/// the sub-seeds of each stage derive from spec.seed (random.h SubSeed). `spec_dir` resolves
/// relative paths in the spec (mesh generator). `recycled`, if set, is called once settling is
/// done and gives a capture whose buffers the frame reuses (a run of scenes of one sensor saves
/// allocating and faulting in ~53 MB per scene); every pixel is written, so the scene does not
/// depend on it.
GeneratedScene GenerateScene(const SceneSpec& spec, const std::filesystem::path& spec_dir = {},
                             const std::function<Capture()>& recycled = {});

/// Render an existing ground truth (tubes and poses fixed) with `sensor`; fills the
/// visibility figures of the returned truth. Used by `tangle render` and the Leão import.
/// `recycled` as for GenerateScene.
GeneratedScene RenderTruth(const GroundTruth& truth, const SensorSpec& sensor,
                           std::uint64_t noise_seed, Capture recycled = {});

/// Which files a scene folder gets (all by default; datasets may leave out the big ones).
struct SceneOutputs {
  bool ply = true;
  bool pcd = true;
  bool pngs = true;
  bool glb = true;
  /// More files written into the same folder in the same rename (name, bytes), e.g. the
  /// tubes.json and metrics.json of `tangle run`, so a failing rerun loses nothing.
  std::vector<std::pair<std::string, std::string>> extra_files;
  /// cloud.pcd as PCL's binary_compressed (LZF) instead of binary: the same points, smaller.
  bool pcd_compressed = false;
};

/// Writes spec.json, truth.json, cloud.ply, cloud.pcd, depth.png, depth_exact.png,
/// labels.png, gray.png (8-bit Capture::gray, with the png outputs), scene.glb into `dir`,
/// atomically as a whole: everything goes into a hidden temporary folder beside `dir`, which is
/// renamed into place at the end. An existing `dir` is replaced only if it is empty or a tangle
/// scene folder (has truth.json); otherwise InputError. On failure nothing is left behind and an
/// existing `dir` is untouched.
void WriteSceneFolder(const std::filesystem::path& dir, const GeneratedScene& scene,
                      const SceneOutputs& outputs = {});

}  // namespace tangle
