// Accuracy floors of full bins: full_bin_20 and full_bin_30 (the paper's tubes in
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
  // Measured (seeds 101/202/303, with the join skew allowance capped at 18 mm): 11, 12, 12 of
  // 20 correct (35 of 60, 0.583), pickable 8 of 10, 8 of 9, 10 of 10 (26 of 29, 0.897),
  // micro-recall 0.950, 0.942, 0.952 (mean 0.948). Margins: one tube of one scene (1/60,
  // 1/29), 0.02 micro-recall.
  constexpr double kMinCorrectShare = 0.56;
  constexpr double kMinPickableShare = 0.86;
  constexpr double kMinMicroRecall = 0.92;
  EXPECT_GE(Share(r.correct, r.visible), kMinCorrectShare);
  EXPECT_GE(Share(r.pickable_correct, r.pickable), kMinPickableShare);
  EXPECT_GE(r.mean_micro_recall, kMinMicroRecall);
}

TEST(FullBinAccuracy, ThirtyTubesOrganized) {
  const CountResult r = RunCount("organized", 30, "full_bin");
  // Measured (seeds 101/202/303, with the join skew allowance capped at 18 mm): 11, 15, 11 of
  // 30, 29, 29 visible correct (37 of 88, 0.420), pickable 7 of 9, 8 of 9, 10 of 10 (25 of
  // 28, 0.893; seed 101 loses one to a branch from a piece whose wrong chain join the cap
  // refuses), micro-recall 0.936, 0.938, 0.941 (mean 0.938). Margins: one tube of one scene
  // (1/88, 1/28), 0.02 micro-recall.
  constexpr double kMinCorrectShare = 0.40;
  constexpr double kMinPickableShare = 0.85;
  constexpr double kMinMicroRecall = 0.91;
  EXPECT_GE(Share(r.correct, r.visible), kMinCorrectShare);
  EXPECT_GE(Share(r.pickable_correct, r.pickable), kMinPickableShare);
  EXPECT_GE(r.mean_micro_recall, kMinMicroRecall);
}

TEST(FullBinAccuracy, ThirtyTubesWithTheBinModelAtLeastAsWell) {
  // The bin model removes floor and walls by geometry; it must not lose tubes. Measured: 36
  // of 88 correct with the model, 37 of 88 without (docs/full_bins.md; the same with the skew
  // cap).
  const CountResult with_model = RunCount("organized", 30, "full_bin", /*bin_model=*/true);
  const CountResult without = RunCount("organized", 30, "full_bin");
  // Margin: one tube of one scene, in integers (with / visible >= (without - 1) / visible).
  EXPECT_GE(static_cast<long>(with_model.correct) * without.visible,
            static_cast<long>(without.correct - 1) * with_model.visible)
      << with_model.correct << " of " << with_model.visible << " with the model, "
      << without.correct << " of " << without.visible << " without";
}

}  // namespace
}  // namespace tangle
