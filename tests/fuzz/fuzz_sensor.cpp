// libFuzzer harness: sensor preset JSON (SensorSpecFromJsonText, the format of
// assets/sensors/*.json). An accepted preset, written back, must be accepted again.
#include "fuzz_util.h"
#include "tangle/scenes/io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tangle;
  fuzz::CheckRereadsItsOutput(fuzz::AsText(data, size), SensorSpecFromJsonText,
                              SensorSpecToJsonText, "sensor preset");
  return 0;
}
