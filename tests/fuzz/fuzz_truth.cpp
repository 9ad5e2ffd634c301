// libFuzzer harness: truth.json (GroundTruthFromJsonText), read by `tangle render` and
// `tangle evaluate`. An accepted truth, written back, must be accepted again.
#include "fuzz_util.h"
#include "tangle/scenes/io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tangle;
  fuzz::CheckRereadsItsOutput(fuzz::AsText(data, size), GroundTruthFromJsonText,
                              GroundTruthToJsonText, "truth");
  return 0;
}
