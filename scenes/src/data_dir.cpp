#include "tangle/scenes/data_dir.h"

#include <dlfcn.h>

#include <cstdlib>
#include <string>
#include <system_error>

#include "tangle/scenes/error.h"

namespace tangle {
namespace {

namespace fs = std::filesystem;

constexpr int kMaxLevelsUp = 4;
constexpr const char* kMarker = "tangle.data";

bool IsDataDir(const fs::path& dir) {
  std::error_code ec;
  return fs::is_regular_file(dir / kMarker, ec);
}

// The file this function was loaded from: the executable for a static link, the shared
// object (e.g. the Python module) otherwise.
fs::path ThisBinary() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<const void*>(&ThisBinary), &info) == 0 || !info.dli_fname) return {};
  std::error_code ec;
  fs::path p = fs::canonical(info.dli_fname, ec);
  return ec ? fs::path(info.dli_fname) : p;
}

fs::path FindDataDir(std::string* tried) {
  if (const char* env = std::getenv("TANGLE_DATA_DIR"); env && *env) {
    if (IsDataDir(env)) return env;
    throw InputError(std::string("TANGLE_DATA_DIR=") + env + ": not a tangle data folder (no " +
                     kMarker + " in it)");
  }
  fs::path dir = ThisBinary().parent_path();
  for (int level = 0; level <= kMaxLevelsUp && !dir.empty(); ++level) {
    if (IsDataDir(dir / "share" / "tangle")) return dir / "share" / "tangle";
    if (dir == dir.root_path()) break;
    dir = dir.parent_path();
  }
  *tried += " share/tangle above " + ThisBinary().string() + ";";
  const fs::path installed(TANGLE_INSTALL_DATA_DIR);
  if (IsDataDir(installed)) return installed;
  *tried += " " + installed.string();
  return {};
}

}  // namespace

fs::path DataDir() {
  std::string tried;
  fs::path dir = FindDataDir(&tried);
  if (dir.empty()) {
    throw InputError("cannot find tangle's data folder (tried" + tried +
                     "); set TANGLE_DATA_DIR to <prefix>/share/tangle");
  }
  return dir;
}

}  // namespace tangle
