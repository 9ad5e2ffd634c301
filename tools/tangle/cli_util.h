#pragma once
// Helpers shared by the subcommands (no CLI11 here: it is expensive to compile).
#include <filesystem>
#include <string>

#include "tangle/scenes/catalog.h"
#include "tangle/scenes/scene_spec.h"
#include "tangle/scenes/sensor.h"

namespace tangle::cli {

// The catalogue (specs and presets by name) lives in scenes (tangle/scenes/catalog.h).
using tangle::LoadSpec;
using tangle::ResolveSpecPath;
using tangle::SpecsDir;

/// Applies the --seed and --sensor flags (empty: not given) to a spec read from `spec_path`
/// and checks all of it before anything is simulated or written: a bad flag is named as the
/// flag, anything else as the spec file and field.
void ApplyAndValidate(SceneSpec* spec, const std::filesystem::path& spec_path,
                      const std::string& seed, const std::string& sensor);

/// LoadSensorPreset for a flag's value; errors name the flag.
SensorSpec LoadSensorFlag(const std::string& value, const std::string& flag = "--sensor");

/// Checks that `path` can become an output file (-o FILE): not a folder, its folder exists.
void CheckOutputFile(const std::filesystem::path& path, const std::string& flag);

/// The default scene of `tangle run`, `generate` and the Quick start.
constexpr const char* kDefaultSpec = "paper_bin_10";

/// Parses a "--seed" style unsigned integer; throws InputError naming the flag.
std::uint64_t ParseSeed(const std::string& text, const std::string& flag);

}  // namespace tangle::cli
