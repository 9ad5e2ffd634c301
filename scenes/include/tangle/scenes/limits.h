#pragma once
// Upper bounds on every size read from outside (specs, sensor presets, clouds, truth and
// tubes files, Leão scenes), checked before anything is allocated or simulated, so that a
// typo or a hostile file gets exit 2 and one line instead of a hang or std::bad_alloc.
// They sit far above any bin-picking setup (a 55 cm bin, 50 cm tubes, a 2.3 MP sensor)
// and far below what breaks the float/double arithmetic of the simulator; docs/limits.md
// lists them with their reasons.
#include <cstddef>
#include <string>
#include <string_view>

namespace tangle {

/// Points in one cloud file (a 16384 x 16384 grid would be 268 M; the Zivid has 2.3 M).
/// 50 M float points are 600 MB, what a 24 GiB machine can still perceive.
constexpr std::size_t kMaxCloudPoints = 50'000'000;
/// Width or height of an image or organized cloud [px].
constexpr int kMaxImageSide_px = 16384;
/// Pixels of an image or organized grid (W x H), the same bound as the points.
constexpr std::size_t kMaxImagePixels = kMaxCloudPoints;
/// Tubes in one scene.
constexpr int kMaxTubeCount = 1000;
/// Centreline length of one tube [m] (the paper's are 0.5 m).
constexpr double kMaxTubeLength_m = 10.0;
/// Radius of a tube or a perceived cylinder [m] (the paper's are 0.0125 m).
constexpr double kMaxTubeRadius_m = 0.5;
/// Inside length, width and height of a bin, and its wall and floor thickness [m] (the
/// paper's is 0.55 m; tests use a 40 m floor as an infinite plane).
constexpr double kMaxBinSize_m = 100.0;
/// Any coordinate in the world or camera frame [m]: a sensor, a look-at point, a node, a
/// perceived cylinder. Beyond ~1e3 m a float cloud's resolution is worse than 0.1 mm.
constexpr double kMaxCoordinate_m = 1000.0;
/// Largest sensor range a preset may declare [m]; the sensor must also be within its own
/// max_range_m of the bin, or the frame would hold no points.
constexpr double kMaxSensorRange_m = 100.0;
/// Centreline nodes of one tube (file or generator).
constexpr std::size_t kMaxTubeNodes = 100'000;

/// `bytes` made safe to print in a one-line message: printable ASCII kept, every other byte
/// written as \xNN (\n, \t, \r as such), cut after `max_chars` input bytes with "...".
std::string Printable(std::string_view bytes, std::size_t max_chars = 40);

}  // namespace tangle
