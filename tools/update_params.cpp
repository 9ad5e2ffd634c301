// tangle_update_params: rewrites perception/params/paper.json from the PaperParams defaults
// (or writes them to the path given as the only argument). params_test checks that the
// shipped file equals the defaults; when a default changes on purpose, this program, never
// a test, regenerates the file. Not built by default (EXCLUDE_FROM_ALL).
#include <cstdio>
#include <exception>
#include <filesystem>

#include "tangle/perception/params.h"
#include "tangle/scenes/io.h"

int main(int argc, char** argv) {
  if (argc > 2) {
    std::fprintf(stderr, "usage: tangle_update_params [OUT.json]\n");
    return 2;
  }
  const std::filesystem::path out =
      argc == 2 ? std::filesystem::path(argv[1])
                : std::filesystem::path(TANGLE_SOURCE_DIR) / "perception/params/paper.json";
  try {
    tangle::WriteFileAtomic(out, tangle::PaperParamsToJsonText(tangle::PaperParams{}));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tangle_update_params: error: %s\n", e.what());
    return 1;
  }
  std::printf("wrote %s\n", out.string().c_str());
  return 0;
}
