#pragma once
// The built-in catalogue: scene specs and sensor presets by name or by path, as every front
// end (the `tangle` program, the Python module, other programs) resolves them.
#include <filesystem>
#include <string>

#include "tangle/scenes/scene_spec.h"
#include "tangle/scenes/sensor.h"

namespace tangle {

/// The folder of the built-in specs (TANGLE_SPECS_DIR env var, else DataDir()/specs).
std::filesystem::path SpecsDir();

/// A spec by path, or by built-in name ("paper_bin_10" -> SpecsDir()/paper_bin_10.json).
/// Throws InputError naming what was tried.
std::filesystem::path ResolveSpecPath(const std::string& name_or_path);

/// Reads a spec (by path or built-in name); sets *spec_dir to its folder (relative paths in
/// the spec, such as a mesh generator's file, are resolved against it).
SceneSpec LoadSpec(const std::string& name_or_path, std::filesystem::path* spec_dir = nullptr);

/// LoadSensorPreset with errors prefixed by `who` (a command-line flag or a field).
SensorSpec LoadSensorPresetFor(const std::string& name_or_path, const std::string& who);

}  // namespace tangle
