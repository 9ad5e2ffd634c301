// libFuzzer harness: the PLY reader (ReadCloud on a .ply file: header, ascii and binary bodies,
// organized pixel indices, unit detection). An accepted cloud must satisfy the Cloud contract.
#include "fuzz_util.h"
#include "tangle/scenes/io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tangle;
  static fuzz::ScratchFile file(".ply");
  const auto& path = file.Write(data, size);
  std::string warning;
  Cloud cloud;
  if (fuzz::AcceptsOrRejects([&] { cloud = ReadCloud(path, {Units::kAuto, &warning}); })) {
    fuzz::CheckCloudContract(cloud, "PLY");
  }
  return 0;
}
