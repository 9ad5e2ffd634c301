// libFuzzer harness: the organized pipeline's parameter file (OrganizedParamsFromJsonText, the
// format of perception/params/organized.json). Accepted parameters, written back, must be
// accepted again.
#include "fuzz_util.h"
#include "tangle/perception/organized_params.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tangle;
  fuzz::CheckRereadsItsOutput(fuzz::AsText(data, size), OrganizedParamsFromJsonText,
                              OrganizedParamsToJsonText, "organized params");
  return 0;
}
