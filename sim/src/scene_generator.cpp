#include "tangle/sim/scene_generator.h"

#include <signal.h>
#include <tbb/parallel_invoke.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <utility>
#include <vector>

#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"
#include "tangle/scenes/random.h"
#include "tangle/sim/gltf.h"
#include "tangle/sim/physics.h"
#include "tangle/sim/sensor.h"
#include "tangle/sim/tube_generator.h"

namespace tangle {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// A process killed while writing (SIGKILL, a power cut) leaves its hidden
// ".<name>.partial.<pid>.<n>" folder behind. The next write of the same folder removes those
// whose process is gone on this machine; a live writer's are left alone. (".old." folders
// stay: killed between its two renames, the old one is the only copy of the scene.)
void RemoveStaleTemporaries(const std::filesystem::path& parent, const std::string& name) {
  namespace fs = std::filesystem;
  std::error_code ec;
  std::vector<fs::path> entries;
  for (fs::directory_iterator it(parent, ec), end; !ec && it != end; it.increment(ec)) {
    entries.push_back(it->path());
  }
  {
    const std::string prefix = "." + name + ".partial.";
    for (const fs::path& path : entries) {
      const std::string entry = path.filename().string();
      if (entry.compare(0, prefix.size(), prefix) != 0) continue;
      const std::string rest = entry.substr(prefix.size());
      const std::size_t dot = rest.find('.');
      if (dot == 0 || dot == std::string::npos) continue;
      if (rest.find_first_not_of("0123456789") != dot) continue;
      const long pid = std::strtol(rest.substr(0, dot).c_str(), nullptr, 10);
      if (pid <= 0 || pid == ::getpid()) continue;
      if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // alive
      std::error_code rm;
      fs::remove_all(path, rm);
    }
  }
}

}  // namespace

SensorSpec ResolveSensor(const SceneSpec& spec) {
  SensorSpec sensor = LoadSensorPreset(spec.sensor.preset);
  sensor.T_world_camera =
      LookAt(spec.sensor.position_m, spec.sensor.look_at_m, spec.sensor.up_hint);
  return sensor;
}

void ValidateSceneSpec(const SceneSpec& spec, const std::string& where) {
  spec.Validate(where);
  ValidateTubeSpec(spec.tubes, spec.bin, where + "/tubes");
  SensorSpec sensor;
  try {
    sensor = ResolveSensor(spec);
  } catch (const InputError& e) {
    throw InputError(where + "/sensor/preset: " + e.what());
  }
  sensor.Validate(where + "/sensor");
  ValidateSensorPose(sensor, spec.bin, where + "/sensor");
}

GeneratedScene RenderTruth(const GroundTruth& truth, const SensorSpec& sensor,
                           std::uint64_t noise_seed, Capture recycled) {
  GeneratedScene scene;
  scene.truth = truth;
  scene.truth.sensor = sensor;
  scene.capture = std::move(recycled);
  const auto t0 = std::chrono::steady_clock::now();
  SensorSimulator sim(scene.truth);
  sim.Commit();
  sim.Render(sensor, noise_seed, &scene.capture);
  scene.times.frame_s = Seconds(t0);
  const auto t1 = std::chrono::steady_clock::now();
  ComputeVisibility(scene.capture, sim, sensor, &scene.truth);
  scene.times.visibility_s = Seconds(t1);
  scene.times.render_s = Seconds(t0);
  return scene;
}

GeneratedScene GenerateScene(const SceneSpec& spec, const std::filesystem::path& spec_dir,
                             const std::function<Capture()>& recycled) {
  ValidateSceneSpec(spec);
  const SensorSpec sensor = ResolveSensor(spec);

  auto t = std::chrono::steady_clock::now();
  const std::vector<TubeGeometry> tubes =
      GenerateTubes(spec.tubes, SubSeed(spec.seed, kSeedTubes), spec_dir);
  const double generate_s = Seconds(t);

  t = std::chrono::steady_clock::now();
  const SettleResult settled =
      SettleTubes(tubes, spec.bin, spec.physics, SubSeed(spec.seed, kSeedPlacement));
  const double settle_s = Seconds(t);

  GroundTruth truth;
  truth.scene_name = spec.name;
  truth.seed = spec.seed;
  truth.bin = spec.bin;
  truth.settle = settled.report;
  for (std::size_t k = 0; k < tubes.size(); ++k) {
    TubeTruth tube;
    tube.id = static_cast<int>(k);
    tube.geometry = tubes[k];
    tube.T_world_tube = settled.T_world_tube[k];
    tube.over_rim = settled.over_rim[k];
    truth.tubes.push_back(std::move(tube));
  }

  GeneratedScene scene =
      RenderTruth(truth, sensor, SubSeed(spec.seed, kSeedNoise), recycled ? recycled() : Capture());
  scene.spec = spec;
  scene.times.generate_s = generate_s;
  scene.times.settle_s = settle_s;
  return scene;
}

void WriteSceneFolder(const std::filesystem::path& dir, const GeneratedScene& scene,
                      const SceneOutputs& outputs) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path target = fs::absolute(dir).lexically_normal();
  const fs::path parent = target.parent_path();
  if (!fs::is_directory(parent, ec)) {
    throw InputError(dir.string() + ": parent folder " + parent.string() + " does not exist");
  }
  const bool exists = fs::exists(target, ec);
  if (exists && (!fs::is_directory(target, ec) ||
                 (!fs::is_empty(target, ec) && !fs::exists(target / "truth.json", ec)))) {
    throw InputError(dir.string() +
                     ": exists and is not a tangle scene folder; refusing to replace it");
  }
  RemoveStaleTemporaries(parent, target.filename().string());
  static std::atomic<unsigned> counter{0};
  const std::string tag = std::to_string(::getpid()) + "." + std::to_string(counter++);
  const fs::path tmp = parent / ("." + target.filename().string() + ".partial." + tag);
  if (!fs::create_directory(tmp, ec)) {
    throw InputError(dir.string() + ": cannot create a folder in " + parent.string() + ": " +
                     ec.message());
  }
  try {
    WriteFileAtomic(tmp / "spec.json", SceneSpecToJsonText(scene.spec));
    WriteFileAtomic(tmp / "truth.json", GroundTruthToJsonText(scene.truth));
    for (const auto& [name, bytes] : outputs.extra_files) WriteFileAtomic(tmp / name, bytes);
    const Capture& c = scene.capture;
    const CloudView cloud = ViewOf(c);  // the capture's own arrays: no copy of the points
    // The writers are independent; run them side by side (output bytes do not depend on it),
    // the two big clouds first so that the small files fill in behind them.
    tbb::parallel_invoke(
        [&] {
          if (outputs.ply) WritePly(tmp / "cloud.ply", cloud);
        },
        [&] {
          if (outputs.pcd) {
            WritePcd(tmp / "cloud.pcd", cloud,
                     outputs.pcd_compressed ? PcdFormat::kBinaryCompressed : PcdFormat::kBinary);
          }
        },
        [&] {
          if (outputs.pngs) WriteDepthPng16(tmp / "depth.png", c.width, c.height, c.depth_m);
        },
        [&] {
          if (outputs.pngs) {
            WriteDepthPng16(tmp / "depth_exact.png", c.width, c.height, c.depth_exact_m);
          }
        },
        [&] {
          if (outputs.pngs) WritePng16(tmp / "labels.png", c.width, c.height, c.labels);
        },
        [&] {
          if (outputs.pngs && c.gray.size() == c.size()) {
            WritePng8(tmp / "gray.png", c.width, c.height, c.gray);
          }
        },
        [&] {
          if (outputs.glb) WriteSceneGlb(tmp / "scene.glb", scene.truth);
        });
    if (exists) {
      const fs::path old = parent / ("." + target.filename().string() + ".old." + tag);
      fs::rename(target, old);
      fs::rename(tmp, target);
      fs::remove_all(old, ec);
    } else {
      fs::rename(tmp, target);
    }
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
}

}  // namespace tangle
