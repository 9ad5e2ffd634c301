// Accuracy floors of full bins (issue 15): full_bin_20 and full_bin_30 (the paper's tubes in
// a bin deep enough that its floor is mostly hidden), the same fixed seeds as the paper-bin
// floors, zivid-one-plus-l with every noise part on. Each floor sits under the value
// measured when it was written (docs/full_bins.md, "Measurements"), by the margin given
// beside it: about one tube of one scene for counts, 0.02 for micro-recall.
#include <gtest/gtest.h>

#include "accuracy_scenes.h"

namespace tangle {
namespace {

using test::CountResult;
using test::RunCount;

double Share(int part, int whole) { return whole > 0 ? static_cast<double>(part) / whole : 0.0; }

TEST(FullBinAccuracy, TwentyTubesOrganized) {
  const CountResult r = RunCount("organized", 20, "full_bin");
  // Measured (seeds 101/202/303, inflection weight and block mean): 11, 13, 12 of 20 correct
  // (36 of 60, 0.600), pickable 8 of 9, 10 of 10, 10 of 10 (28 of 29, 0.966), micro-recall
  // 0.900, 0.935, 0.964 (mean 0.933). Margins: one tube of one scene (1/60, 1/29), 0.02
  // micro-recall.
  constexpr double kMinCorrectShare = 0.58;
  constexpr double kMinPickableShare = 0.93;
  constexpr double kMinMicroRecall = 0.91;
  EXPECT_GE(Share(r.correct, r.visible), kMinCorrectShare);
  EXPECT_GE(Share(r.pickable_correct, r.pickable), kMinPickableShare);
  EXPECT_GE(r.mean_micro_recall, kMinMicroRecall);
}

TEST(FullBinAccuracy, ThirtyTubesOrganized) {
  const CountResult r = RunCount("organized", 30, "full_bin");
  // Measured (seeds 101/202/303, inflection weight and block mean): 13, 15, 12 of 30 correct
  // (40 of 90, 0.444), pickable 10 of 10, 11 of 11, 9 of 10 (30 of 31, 0.968), micro-recall
  // 0.915, 0.929, 0.905 (mean 0.916). Margins: one tube of one scene (1/90, 1/31), 0.02
  // micro-recall.
  constexpr double kMinCorrectShare = 0.43;
  constexpr double kMinPickableShare = 0.93;
  constexpr double kMinMicroRecall = 0.89;
  EXPECT_GE(Share(r.correct, r.visible), kMinCorrectShare);
  EXPECT_GE(Share(r.pickable_correct, r.pickable), kMinPickableShare);
  EXPECT_GE(r.mean_micro_recall, kMinMicroRecall);
}

TEST(FullBinAccuracy, ThirtyTubesWithTheBinModelAtLeastAsWell) {
  // The bin model removes floor and walls by geometry; it must not lose tubes. Measured: 37
  // of 90 correct both ways (micro-recall 0.902 with the model, 0.895 without).
  const CountResult with_model = RunCount("organized", 30, "full_bin", /*bin_model=*/true);
  const CountResult without = RunCount("organized", 30, "full_bin");
  // One tube of one scene: 1 / 90 of the correct share.
  constexpr double kMargin = 1.0 / 90;
  EXPECT_GE(Share(with_model.correct, with_model.visible), Share(without.correct, without.visible) - kMargin);
}

}  // namespace
}  // namespace tangle
