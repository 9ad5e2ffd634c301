// libFuzzer harness: the paper pipeline's parameter file (PaperParamsFromJsonText, the format of
// perception/params/paper.json). Accepted parameters, written back, must be accepted again.
#include "fuzz_util.h"
#include "tangle/perception/params.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tangle;
  fuzz::CheckRereadsItsOutput(fuzz::AsText(data, size), PaperParamsFromJsonText,
                              PaperParamsToJsonText, "paper params");
  return 0;
}
