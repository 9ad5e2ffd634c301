// Floors for branched tubes: the shipped Leão 2022 set-C scenes (G. Leão et al.,
// Robotics 11(2):46, 2022; BSD-3-Clause) and the synthetic tree family tree_bin_N, perceived
// by `organized` with branch joining; and chains staying chains (no false branch) on the
// chain scenes of set B and the paper bin. Scenes and pipeline are deterministic; the
// margins (in the comments) absorb deliberate small changes, as in the other floors.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "accuracy_scenes.h"
#include "support/leao_data.h"
#include "tangle/perception/evaluation.h"
#include "tangle/perception/pipeline.h"
#include "tangle/scenes/io.h"
#include "tangle/scenes/leao2022.h"
#include "tangle/scenes/random.h"
#include "tangle/sim/scene_generator.h"

namespace tangle {
namespace {

const fs::path kDataset = test::LeaoDir();
constexpr std::uint64_t kNoiseSeed = 1;  // as `tangle import-leao` and `bench --leao`

// Floors, each a stated margin under what was measured (docs/trees.md): one tree, and 0.03
// of micro-recall (0.02 as the other floors, plus up to 0.01 between the pooled recall here
// and the per-scene mean the bench prints), rounded down. Measured 2026-12-22 (sequential
// branch joining, the skew cap and the straight bridges of the chain joining), pooled:
// C5 gazebo: micro-recall 0.879, 8 of 15 trees correct.
constexpr double kC5GazeboMicroRecall = 0.84;
constexpr int kC5GazeboTreesCorrect = 7;
// C5 Zivid: 0.831, 6 of 15 (the Zivid's shadows at 1.4 m leave shorter pieces; see the page).
constexpr double kC5ZividMicroRecall = 0.80;
constexpr int kC5ZividTreesCorrect = 5;
// tree_bin_5 on seeds 101, 202, 303: 0.810, 4 of 15.
constexpr double kTreeBin5MicroRecall = 0.78;
constexpr int kTreeBin5TreesCorrect = 3;

struct TreeTotals {
  int trees = 0, trees_correct = 0, false_branches = 0, branch_true = 0, branch_found = 0;
  std::int64_t matched = 0, tube_points = 0;
  double MicroRecall() const { return tube_points ? double(matched) / tube_points : 0.0; }
  void Add(const SceneMetrics& m) {
    trees += m.tree_count;
    trees_correct += m.tree_correct_count;
    false_branches += m.false_branches;
    branch_true += m.branch_points_true;
    branch_found += m.branch_points_found;
    matched += m.matched_points;
    tube_points += m.tube_points;
  }
  void Print(const std::string& what) const {
    std::printf(
        "[ measured ] %s: micro-recall %.3f, trees correct %d of %d, branch points found "
        "%d of %d, false branches %d\n",
        what.c_str(), MicroRecall(), trees_correct, trees, branch_found, branch_true,
        false_branches);
  }
};

// A Leão 2022 scene as `tangle import-leao FILE --sensor PRESET` renders it.
SceneMetrics PerceiveLeao(const std::string& name, const std::string& preset) {
  const GroundTruth truth = ReadLeaoScene(kDataset / (name + ".txt"));
  const SensorSpec loaded = LoadSensorPreset(preset);
  const SceneSpec spec =
      LeaoSceneSpec(truth, LeaoSensorPlacement(loaded.name, loaded.intrinsics, truth.bin));
  const GeneratedScene scene =
      RenderTruth(truth, ResolveSensor(spec), SubSeed(kNoiseSeed, kSeedNoise));
  const Cloud cloud = CloudFromCapture(scene.capture);
  return Evaluate(scene.truth, cloud, MakePipeline("organized")->Run(cloud));
}

TreeTotals RunLeaoSet(const std::string& set, const std::string& preset) {
  TreeTotals t;
  for (const std::string id : {"1", "2", "3"}) t.Add(PerceiveLeao(set + "/" + id, preset));
  t.Print(set + " " + preset);
  return t;
}

TreeTotals RunFamily(const std::string& family, int tubes) {
  const auto spec_dir = fs::path(TANGLE_SOURCE_DIR) / "scenes/specs";
  SceneSpec spec = ReadSceneSpec(spec_dir / (family + "_" + std::to_string(tubes) + ".json"));
  const auto pipeline = MakePipeline("organized");
  TreeTotals t;
  for (const std::uint64_t seed : test::kSeeds) {
    spec.seed = seed;
    const GeneratedScene scene = GenerateScene(spec, spec_dir);
    const Cloud cloud = CloudFromCapture(scene.capture);
    t.Add(Evaluate(scene.truth, cloud, pipeline->Run(cloud)));
  }
  t.Print(family + "_" + std::to_string(tubes));
  return t;
}

TEST(TreeAccuracy, LeaoC5GazeboPassesTheFloors) {
  TANGLE_REQUIRE_LEAO();
  const TreeTotals t = RunLeaoSet("C5", "leao2022-gazebo");
  EXPECT_EQ(t.trees, 15);
  EXPECT_GE(t.MicroRecall(), kC5GazeboMicroRecall);
  EXPECT_GE(t.trees_correct, kC5GazeboTreesCorrect);
}

TEST(TreeAccuracy, LeaoC5ZividPassesTheFloors) {
  TANGLE_REQUIRE_LEAO();
  const TreeTotals t = RunLeaoSet("C5", "zivid-one-plus-l");
  EXPECT_EQ(t.trees, 15);
  EXPECT_GE(t.MicroRecall(), kC5ZividMicroRecall);
  EXPECT_GE(t.trees_correct, kC5ZividTreesCorrect);
}

TEST(TreeAccuracy, TreeFamilyPassesTheFloors) {
  const TreeTotals t = RunFamily("tree_bin", 5);
  EXPECT_GE(t.MicroRecall(), kTreeBin5MicroRecall);
  EXPECT_GE(t.trees_correct, kTreeBin5TreesCorrect);
}

// Chains stay chains: not one branch point on chain scenes.
TEST(TreeAccuracy, ChainsGetNoFalseBranch) {
  EXPECT_EQ(RunFamily("paper_bin", 5).false_branches, 0);
  TANGLE_REQUIRE_LEAO();
  EXPECT_EQ(RunLeaoSet("B5", "leao2022-gazebo").false_branches, 0);
}

}  // namespace
}  // namespace tangle
