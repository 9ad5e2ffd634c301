#include "cli_util.h"

#include <cstdlib>

#include "tangle/scenes/data_dir.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"
#include "tangle/scenes/limits.h"
#include "tangle/sim/scene_generator.h"

namespace tangle::cli {

std::filesystem::path SpecsDir() {
  if (const char* env = std::getenv("TANGLE_SPECS_DIR"); env && *env) return env;
  return DataDir() / "specs";
}

std::filesystem::path ResolveSpecPath(const std::string& name_or_path) {
  namespace fs = std::filesystem;
  const fs::path as_path(name_or_path);
  std::error_code ec;
  if (fs::exists(as_path, ec)) return as_path;
  const fs::path builtin = SpecsDir() / (name_or_path + ".json");
  if (as_path.extension() != ".json" && fs::exists(builtin, ec)) return builtin;
  throw InputError(name_or_path + ": no such spec file, and no built-in spec of that name in " +
                   SpecsDir().string());
}

SceneSpec LoadSpec(const std::string& name_or_path, std::filesystem::path* spec_dir) {
  const auto path = ResolveSpecPath(name_or_path);
  if (spec_dir) *spec_dir = path.parent_path();
  return ReadSceneSpec(path);
}

std::uint64_t ParseSeed(const std::string& text, const std::string& flag) {
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno != 0 || text[0] == '-') {
    throw InputError(flag + ": expected a non-negative integer below 2^64, got \"" +
                     Printable(text) + "\"");
  }
  return v;
}

void ApplyAndValidate(SceneSpec* spec, const std::filesystem::path& spec_path,
                      const std::string& seed, const std::string& sensor) {
  if (!seed.empty()) spec->seed = ParseSeed(seed, "--seed");
  if (!sensor.empty()) {
    LoadSensorFlag(sensor);
    spec->sensor.preset = sensor;
  }
  ValidateSceneSpec(*spec, spec_path.string() + ": ");
}

SensorSpec LoadSensorFlag(const std::string& value, const std::string& flag) {
  try {
    return LoadSensorPreset(value);
  } catch (const InputError& e) {
    throw InputError(flag + ": " + e.what());
  }
}

void CheckOutputFile(const std::filesystem::path& path, const std::string& flag) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    throw InputError(flag + " " + path.string() + ": is a folder; give the file to write");
  }
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  if (!fs::is_directory(dir, ec)) {
    throw InputError(flag + " " + path.string() + ": folder " + dir.string() +
                     " does not exist");
  }
}

}  // namespace tangle::cli
