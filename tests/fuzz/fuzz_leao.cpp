// libFuzzer harness: the Leão 2022 tube configuration reader (LeaoSceneFromText, with its
// cross-checks). An accepted scene must have tubes, each a tree of nodes with a finite radius.
#include <cmath>

#include "fuzz_util.h"
#include "tangle/scenes/leao2022.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tangle;
  GroundTruth truth;
  const std::string text = fuzz::AsText(data, size);
  if (!fuzz::AcceptsOrRejects([&] { truth = LeaoSceneFromText(text, "fuzz.txt"); })) return 0;
  for (const auto& tube : truth.tubes) {
    const auto& g = tube.geometry;
    if (!(std::isfinite(g.radius_m) && g.radius_m > 0)) fuzz::Finding("Leão: bad radius accepted");
    if (g.segments.size() + 1 != g.nodes.size()) fuzz::Finding("Leão: a tube that is not a tree");
    for (const auto& s : g.segments) {
      for (const auto node : {s[0], s[1]}) {
        if (node < 0 || static_cast<std::size_t>(node) >= g.nodes.size()) {
          fuzz::Finding("Leão: a segment names a node out of range");
        }
      }
    }
  }
  return 0;
}
