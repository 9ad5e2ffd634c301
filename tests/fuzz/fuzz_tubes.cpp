// libFuzzer harness: tubes.json, the perception output read by `tangle evaluate`
// (TubesFromJsonText). An accepted result, written back, must be accepted again.
#include "fuzz_util.h"
#include "tangle/perception/tubes_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tangle;
  fuzz::CheckRereadsItsOutput(
      fuzz::AsText(data, size), TubesFromJsonText,
      [](const PerceptionResult& result) { return TubesToJsonText(result, ""); }, "tubes.json");
  return 0;
}
