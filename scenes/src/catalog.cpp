#include "tangle/scenes/catalog.h"

#include <cstdlib>

#include "tangle/scenes/data_dir.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"

namespace tangle {

namespace fs = std::filesystem;

fs::path SpecsDir() {
  if (const char* env = std::getenv("TANGLE_SPECS_DIR"); env && *env) return env;
  return DataDir() / "specs";
}

fs::path ResolveSpecPath(const std::string& name_or_path) {
  const fs::path as_path(name_or_path);
  std::error_code ec;
  if (fs::exists(as_path, ec)) return as_path;
  const fs::path builtin = SpecsDir() / (name_or_path + ".json");
  if (as_path.extension() != ".json" && fs::exists(builtin, ec)) return builtin;
  throw InputError(name_or_path + ": no such spec file, and no built-in spec of that name in " +
                   SpecsDir().string());
}

SceneSpec LoadSpec(const std::string& name_or_path, fs::path* spec_dir) {
  const auto path = ResolveSpecPath(name_or_path);
  if (spec_dir) *spec_dir = path.parent_path();
  return ReadSceneSpec(path);
}

SensorSpec LoadSensorPresetFor(const std::string& name_or_path, const std::string& who) {
  try {
    return LoadSensorPreset(name_or_path);
  } catch (const InputError& e) {
    throw InputError(who + ": " + e.what());
  }
}

}  // namespace tangle
