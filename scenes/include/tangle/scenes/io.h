#pragma once
// File IO for the vocabulary (DESIGN §7). Every reader throws InputError naming the file and
// the field (JSON pointer), line or byte offset that is wrong. Every writer is atomic: it
// writes a temporary file beside the target and renames it, so a failure leaves no partial
// file and does not touch an existing target.
#include <filesystem>
#include <string>
#include <vector>

#include "tangle/scenes/capture.h"
#include "tangle/scenes/cloud.h"
#include "tangle/scenes/ground_truth.h"
#include "tangle/scenes/scene_spec.h"

namespace tangle {

namespace fs = std::filesystem;

/// Write `bytes` to `path` atomically (temp file in the same folder, then rename). Throws InputError if the
/// folder does not exist or is not writable, std::runtime_error on a write failure.
void WriteFileAtomic(const fs::path& path, const std::string& bytes);
/// Whole file as bytes; throws InputError if missing or unreadable.
std::string ReadFile(const fs::path& path);

// ---- JSON (nlohmann, comments allowed) ----
SceneSpec ReadSceneSpec(const fs::path& path);
SceneSpec SceneSpecFromJsonText(const std::string& text, const std::string& source_name);
std::string SceneSpecToJsonText(const SceneSpec& spec);

GroundTruth ReadGroundTruth(const fs::path& path);
GroundTruth GroundTruthFromJsonText(const std::string& text, const std::string& source_name);
std::string GroundTruthToJsonText(const GroundTruth& truth);

/// A sensor preset by name (looked up in the assets/sensors folder) or by path to a JSON
/// file. Throws InputError for an unknown name.
SensorSpec LoadSensorPreset(const std::string& name_or_path);
SensorSpec SensorSpecFromJsonText(const std::string& text, const std::string& source_name);
std::string SensorSpecToJsonText(const SensorSpec& sensor);
/// Folder holding the sensor presets and meshes (TANGLE_ASSETS_DIR env var, else
/// DataDir()/assets).
fs::path AssetsDir();
std::vector<std::string> SensorPresetNames();

// ---- Point clouds ----
enum class Units { kAuto, kMetres, kMillimetres };
/// Parses "m", "mm", "auto"; throws InputError naming `flag`.
Units ParseUnits(const std::string& text, const std::string& flag = "--units");

struct CloudReadOptions {
  Units units = Units::kAuto;
  /// Receives a warning when units were detected rather than declared (may be null).
  std::string* warning = nullptr;
};
/// PLY (ascii, binary little/big endian; float or double x y z; optional label; other
/// properties ignored; organized size from a "comment organized W H" line) or PCD (through
/// PCL io). Rejects: truncated data, a header whose vertex count disagrees with the data,
/// non-finite coordinates in an unorganized cloud, an empty cloud.
Cloud ReadCloud(const fs::path& path, const CloudReadOptions& options = {});
/// Binary little-endian PLY: float x y z, uint16 label (if present), int pixel (if
/// organized: row-major pixel index; 32-bit signed, as Open3D reads no unsigned 32-bit type);
/// missing (NaN) pixels omitted; organized size in a header comment. Coordinates in metres.
void WritePly(const fs::path& path, const Cloud& cloud);
/// Binary PCD, organized when the cloud is (NaN kept), PointXYZL when labelled. Every point
/// keeps its label, measured or not (NaN point, label of the surface its ray hit), so the
/// label channel equals labels.png pixel for pixel.
void WritePcd(const fs::path& path, const Cloud& cloud);

/// Cloud of a capture (organized, NaN for missing pixels, labels kept).
Cloud CloudFromCapture(const Capture& capture);

// ---- Images (libpng) ----
/// 16-bit grayscale PNG.
void WritePng16(const fs::path& path, int width, int height, const std::vector<std::uint16_t>& px);
/// 8-bit grayscale PNG (e.g. 0/255 masks).
void WritePng8(const fs::path& path, int width, int height, const std::vector<std::uint8_t>& px);
/// 8-bit RGB PNG bytes (row-major r g b), in memory (for overlays and pages embedding them).
std::string EncodePngRgb8(int width, int height, const std::vector<std::uint8_t>& rgb);
std::vector<std::uint16_t> ReadPng16(const fs::path& path, int* width, int* height);
/// 8-bit grayscale PNG (gray.png, masks); InputError for any other kind.
std::vector<std::uint8_t> ReadPng8(const fs::path& path, int* width, int* height);
/// Depth in units of 0.1 mm (0 = missing) — DESIGN §7.
constexpr double kDepthPngScale_m = 0.0001;
std::vector<std::uint16_t> DepthToPng16(const std::vector<float>& depth_m);

}  // namespace tangle
