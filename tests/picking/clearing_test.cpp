#include "tangle/picking/clearing.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <set>

#include <nlohmann/json.hpp>

#include "../cli/cli_util.h"
#include "../scenes/test_util.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"
#include "tangle/sim/scene_generator.h"

namespace tangle {
namespace {

SceneSpec Spec(const std::string& name) {
  return ReadSceneSpec(std::filesystem::path(TANGLE_SOURCE_DIR) / "scenes/specs" /
                       (name + ".json"));
}

/// Bookkeeping that holds for any policy: every tube is removed once at most, the counts add
/// up, and the outcomes agree with what was lifted.
void ExpectConsistent(const ClearResult& r) {
  std::set<int> gone;
  int fell = 0;
  for (const PickRow& row : r.rows) {
    for (int id : row.lifted_ids)
      EXPECT_TRUE(gone.insert(id).second) << "tube " << id << " lifted twice";
    for (int id : row.fell_out_ids) {
      EXPECT_TRUE(gone.insert(id).second) << "tube " << id;
      ++fell;
    }
    if (row.outcome == "success") {
      EXPECT_EQ(row.lifted_ids, std::vector<int>{row.target_id});
      EXPECT_TRUE(row.dragged_ids.empty());
    }
    if (row.outcome == "entangled") {
      EXPECT_FALSE(row.lifted_ids.empty() && row.dragged_ids.empty());
    }
    if (row.outcome == "missed" || row.outcome == "no_grasp") {
      EXPECT_TRUE(row.lifted_ids.empty());
    }
  }
  EXPECT_EQ(static_cast<int>(r.rows.size()), r.picks);
  EXPECT_EQ(r.tubes_removed + r.tubes_left + fell, r.tube_count);
  EXPECT_EQ(r.cleared, r.tubes_left == 0);
  EXPECT_LE(r.successful_picks + r.entangled_picks + r.dropped_picks + r.missed_grasps, r.picks);
}

TEST(Clearing, OracleOnThreeTubes) {
  ClearOptions o;
  o.policy = "oracle";
  o.max_picks = 6;
  const ClearResult r = RunClearing(Spec("paper_bin_3"), o);
  ExpectConsistent(r);
  ASSERT_FALSE(r.rows.empty());
  EXPECT_GT(r.tubes_removed, 0);
  EXPECT_LE(r.picks, 6);
  const auto j = nlohmann::json::parse(ClearResultToJson(r));
  EXPECT_EQ(j["summary"]["picks"], r.picks);
  EXPECT_TRUE(j["picks"][0].contains("target_free_to_lift"));
}

TEST(Clearing, InspectSeesThePileBeforeEachPickAndThePlanThatChoseIt) {
  // Every executed grasp is shown once, with the pile it was made on (as many tubes as the row
  // says were in the bin, the target among them) and the ranking whose first candidate it was;
  // the result is the same with and without the callback.
  ClearOptions o;
  o.policy = "centred";
  o.max_picks = 4;
  const SceneSpec spec = Spec("paper_bin_3");
  std::vector<int> seen;
  const ClearResult r = RunClearing(spec, o, {}, {}, [&](const CycleView& v) {
    seen.push_back(v.row.index);
    EXPECT_EQ(static_cast<int>(v.pile.tubes.size()), v.row.tubes_in_bin);
    EXPECT_EQ(v.id_of.size(), v.pile.tubes.size());
    ASSERT_FALSE(v.order.empty());
    EXPECT_EQ(v.believed.size(), v.perceived.tubes.size());
    const GraspCandidate& first = v.candidates[static_cast<std::size_t>(v.order.front())];
    EXPECT_EQ(first.tube, v.row.perceived_tube);
    const Vec3 p = v.pile.sensor.T_world_camera * first.point;
    EXPECT_LT((p - v.row.grasp_point_world).norm(), 1e-9);
    if (v.row.target_id >= 0) {
      EXPECT_NE(std::find(v.id_of.begin(), v.id_of.end(), v.row.target_id), v.id_of.end());
    }
  });
  std::vector<int> executed;
  for (const PickRow& row : r.rows) {
    if (row.outcome != "no_grasp") executed.push_back(row.index);
  }
  ASSERT_FALSE(executed.empty());
  EXPECT_EQ(seen, executed);
  EXPECT_EQ(ClearResultToJson(r), ClearResultToJson(RunClearing(spec, o)));
}

// The first pick of a run that leaves the pile as it was (nothing lifted), if another pick
// follows it; -1 if none does.
int FirstFailedPickWithASuccessor(const ClearResult& r) {
  for (std::size_t i = 0; i + 1 < r.rows.size(); ++i) {
    if (r.rows[i].lifted_ids.empty()) return static_cast<int>(i);
  }
  return -1;
}

TEST(Clearing, AFailedGraspIsNotRepeatedOnTheSamePile) {
  // Under `highest` with the rigid two-finger grasp (the pivoting one seldom lets go), a pick
  // that twists out of a pinned tube leaves the pile as it was. Without the rule the ranking
  // grasps the same spot again; with it the next grasp is at least retry_elsewhere_m away. The
  // first paper-bin seed with such a pick is used (the runs are identical up to it, with and
  // without the rule).
  ClearOptions o;
  o.max_picks = 4;
  o.pick.two_finger_pivots = false;
  ClearOptions repeat = o;
  repeat.retry_elsewhere_m = 0.0;
  SceneSpec spec = Spec("paper_bin_10");
  constexpr int kSeedsTried = 6;
  int failed = -1;
  ClearResult a;
  for (int seed = 1; seed <= kSeedsTried && failed < 0; ++seed) {
    spec.seed = static_cast<std::uint64_t>(seed);
    a = RunClearing(spec, repeat);
    failed = FirstFailedPickWithASuccessor(a);
  }
  ASSERT_GE(failed, 0) << "no pick in " << kSeedsTried << " seeds left the pile unchanged";
  const auto i = static_cast<std::size_t>(failed);
  EXPECT_LT((a.rows[i + 1].grasp_point_world - a.rows[i].grasp_point_world).norm(),
            o.retry_elsewhere_m);
  const ClearResult b = RunClearing(spec, o);
  ExpectConsistent(b);
  ASSERT_GT(b.rows.size(), i + 1);
  ASSERT_TRUE(b.rows[i].lifted_ids.empty());
  EXPECT_GE((b.rows[i + 1].grasp_point_world - b.rows[i].grasp_point_world).norm(),
            o.retry_elsewhere_m);
  o.retry_elsewhere_m = -1.0;
  EXPECT_THROW(o.Validate(), InputError);
}

TEST(Clearing, BadOptionsNameThemselves) {
  ClearOptions o;
  o.policy = "greedy";
  EXPECT_THROW(o.Validate(), InputError);
  o = ClearOptions{};
  o.gripper = "vacuum";
  EXPECT_THROW(o.Validate(), InputError);
  o = ClearOptions{};
  o.pipeline = "magic";
  EXPECT_THROW(o.Validate(), InputError);
  o = ClearOptions{};
  o.max_picks = -1;
  EXPECT_THROW(o.Validate(), InputError);
}

TEST(ClearingCli, SameBytesForOneAndTwoThreads) {
  for (const std::string motion : {"straight", "slow_start"}) {
    test::TempDir dir;
    const std::string base =
        "clear paper_bin_5 --policy random --max-picks 3 --motion " + motion + " -o ";
    const auto a = test::RunCli(base + "'" + (dir / "t1").string() + "' --threads 1", dir.path());
    ASSERT_EQ(a.exit_code, 0) << a.err;
    const auto b = test::RunCli(base + "'" + (dir / "t2").string() + "' --threads 2", dir.path());
    ASSERT_EQ(b.exit_code, 0) << b.err;
    const std::string ja = test::Slurp(dir / "t1" / "clear.json");
    ASSERT_FALSE(ja.empty());
    EXPECT_EQ(ja, test::Slurp(dir / "t2" / "clear.json")) << motion;
    EXPECT_NE(ja.find("\"motion\": \"" + motion + "\""), std::string::npos) << ja.substr(0, 300);
    EXPECT_TRUE(std::filesystem::exists(dir / "t1" / "clear_times.json"));
    EXPECT_NE(a.out.find("picks 3"), std::string::npos) << a.out;
  }
}

TEST(ClearingCli, FramesWritesTheDepthAndCloudOfEveryCycle) {
  test::TempDir dir;
  const auto r = test::RunCli(
      "clear paper_bin_1 --policy centred --max-picks 2 --frames -o '" + (dir / "c").string() + "'",
      dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(test::Slurp(dir / "c" / "clear.json"));
  const int picks = j["summary"]["picks"];
  ASSERT_GE(picks, 1);
  const SensorSpec sensor = ResolveSensor(Spec("paper_bin_1"));
  for (int k = 0; k < picks; ++k) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "pick_%03d", k);
    int w = 0, h = 0;
    const std::vector<std::uint16_t> depth =
        ReadPng16(dir / "c" / "frames" / (std::string(stem) + "_depth.png"), &w, &h);
    EXPECT_EQ(w, sensor.intrinsics.width);
    EXPECT_EQ(h, sensor.intrinsics.height);
    EXPECT_GT(std::count_if(depth.begin(), depth.end(), [](std::uint16_t d) { return d > 0; }), 0);
    const Cloud cloud = ReadCloud(dir / "c" / "frames" / (std::string(stem) + "_cloud.ply"));
    EXPECT_EQ(cloud.width, sensor.intrinsics.width);
    // The cycle's cloud holds the one tube (labels 2 + id) while it is still in the bin.
    if (k == 0) {
      EXPECT_NE(std::find(cloud.labels.begin(), cloud.labels.end(), kLabelFirstTube),
                cloud.labels.end());
    }
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "c" / "frames" / "pick_099_depth.png"));
  // Nothing is left beside the output folder.
  int entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path()))
    entries += e.path() != dir / "c";
  EXPECT_EQ(entries, 0);
}

TEST(ClearingCli, BenchWritesItsTableAndPlot) {
  test::TempDir dir;
  const auto r = test::RunCli(
      "bench --clear --clear-specs paper_bin_1 --scenes 1 --seed 3 "
      "--policies slide_out,centred -o '" +
          (dir / "b").string() + "'",
      dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string csv = test::Slurp(dir / "b" / "clear_bench.csv");
  EXPECT_EQ(test::LineCount(csv), 3) << csv;  // header and one row per policy
  EXPECT_NE(csv.find("\npaper_bin_1,slide_out,organized,1,1,"), std::string::npos) << csv;
  EXPECT_NE(test::Slurp(dir / "b" / "clear_bench.md").find("| slide_out |"), std::string::npos);
  // gnuplot (tools/setup.sh installs it) draws two panels: far more than an empty PNG.
  ASSERT_TRUE(std::filesystem::exists(dir / "b" / "clear_bench.png")) << r.err;
  EXPECT_GT(std::filesystem::file_size(dir / "b" / "clear_bench.png"), 10000u);
  for (const auto& e : std::filesystem::directory_iterator(dir / "b"))
    EXPECT_NE(e.path().filename().string().front(), '.') << e.path();  // no temporary left
}

TEST(ClearingCli, BenchComparesLiftMotionsOnTheSamePiles) {
  test::TempDir dir;
  const auto r = test::RunCli(
      "bench --clear --clear-specs paper_bin_1 --scenes 1 --seed 3 --policies centred "
      "--motions straight,slow_start -o '" +
          (dir / "b").string() + "'",
      dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string csv = test::Slurp(dir / "b" / "clear_bench.csv");
  EXPECT_EQ(test::LineCount(csv), 3) << csv;  // header and one row per motion
  // One tube alone in the bin comes out with either motion.
  EXPECT_NE(csv.find("\npaper_bin_1,centred,organized,1,1,1,1,0,1,1,"), std::string::npos) << csv;
  EXPECT_NE(csv.find(",straight\n"), std::string::npos) << csv;
  EXPECT_NE(csv.find(",slow_start\n"), std::string::npos) << csv;
  EXPECT_NE(test::Slurp(dir / "b" / "clear_bench.md").find("| centred | slow_start |"),
            std::string::npos);
  const auto bad =
      test::RunCli("bench --clear --clear-specs paper_bin_1 --scenes 1 --motions jerk -o '" +
                       (dir / "c").string() + "'",
                   dir.path());
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("\"jerk\""), std::string::npos) << bad.err;
}

TEST(ClearingCli, UnknownPolicyOrGripperExitsTwoNamingIt) {
  test::TempDir dir;
  struct Case {
    std::string flags, named;
  };
  for (const Case& c : {Case{"--policy greedy", "\"greedy\""},
                        Case{"--gripper vacuum", "\"vacuum\""}, Case{"--pipeline magic", "magic"},
                        Case{"--max-picks -2", "--max-picks"}, Case{"--motion jerk", "\"jerk\""}}) {
    const auto r = test::RunCli("clear paper_bin_1 -o '" + (dir / "out").string() + "' " + c.flags,
                                dir.path());
    EXPECT_EQ(r.exit_code, 2) << c.flags;
    EXPECT_NE(r.err.find(c.named), std::string::npos) << r.err;
    EXPECT_EQ(test::LineCount(r.err), 1) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir / "out")) << c.flags;
  }
}

}  // namespace
}  // namespace tangle
