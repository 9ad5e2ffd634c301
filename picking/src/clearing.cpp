// The clearing loop (clearing.h). Each cycle works on the true pile (GroundTruth tubes and
// poses): a fresh sensor frame of it is perceived, the ranked grasp is simulated on it, the
// lifted tubes leave the world and the rest are resettled by physics.h's Resettle.
#include "tangle/picking/clearing.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>

#include <nlohmann/json.hpp>

#include "tangle/perception/bin_model.h"
#include "tangle/perception/pipeline.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"
#include "tangle/scenes/random.h"
#include "tangle/sim/physics.h"
#include "tangle/sim/scene_generator.h"
#include "tangle/sim/sensor.h"
#include "tangle/sim/tube_generator.h"

namespace tangle {
namespace {

using Clock = std::chrono::steady_clock;
/// SubSeed stream of the random policy's draws (beside random.h's streams).
constexpr std::uint64_t kSeedGraspRanking = 17;
constexpr const char* kBinSuffix = "+bin";
/// A tube whose centre leaves the bin's footprint or sinks this far below the floor while
/// resettling fell out [m].
constexpr double kFellBelow_m = -0.05;

double Since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

std::string BaseName(const std::string& pipeline, bool* with_bin) {
  const std::string suffix = kBinSuffix;
  *with_bin = pipeline.size() > suffix.size() &&
              pipeline.compare(pipeline.size() - suffix.size(), suffix.size(), suffix) == 0;
  return *with_bin ? pipeline.substr(0, pipeline.size() - suffix.size()) : pipeline;
}

/// The pile index most of a perceived tube's points are labelled with (labels 2 + index);
/// -1 when none is.
int BelievedTube(const PerceivedTube& tube, const Cloud& cloud, int pile_size) {
  std::vector<int> votes(static_cast<std::size_t>(pile_size), 0);
  for (int idx : tube.point_indices) {
    if (idx < 0 || static_cast<std::size_t>(idx) >= cloud.labels.size()) continue;
    const int k = static_cast<int>(cloud.labels[static_cast<std::size_t>(idx)]) - kLabelFirstTube;
    if (k >= 0 && k < pile_size) ++votes[static_cast<std::size_t>(k)];
  }
  int best = -1, best_votes = 0;
  for (int k = 0; k < pile_size; ++k) {
    if (votes[k] > best_votes) {
      best_votes = votes[k];
      best = k;
    }
  }
  return best;
}

std::vector<int> Ids(const std::vector<int>& pile_indices, const std::vector<int>& id_of) {
  std::vector<int> ids;
  for (int i : pile_indices) ids.push_back(id_of[static_cast<std::size_t>(i)]);
  std::sort(ids.begin(), ids.end());
  return ids;
}

}  // namespace

void ClearOptions::Validate() const {
  ParseGraspPolicy(policy, "--policy");
  ParseGripperType(gripper, "--gripper");
  bool with_bin = false;
  MakePipeline(BaseName(pipeline, &with_bin));  // throws InputError naming an unknown one
  if (max_picks < 0) {
    throw InputError("--max-picks: must be >= 0, got " + std::to_string(max_picks));
  }
  if (max_failures_in_row < 1) {
    throw InputError("max_failures_in_row: must be >= 1, got " + std::to_string(max_failures_in_row));
  }
  pick.Validate("pick");
  grasp.Validate("grasp");
}

ClearResult RunClearing(const SceneSpec& spec, const ClearOptions& options,
                        const std::function<void(const PickRow&)>& progress) {
  options.Validate();
  ValidateSceneSpec(spec);
  const auto t_start = Clock::now();
  const GraspPolicy policy = ParseGraspPolicy(options.policy);
  const GripperType gripper = ParseGripperType(options.gripper);
  bool with_bin = false;
  const auto pipeline = MakePipeline(BaseName(options.pipeline, &with_bin));
  GraspParams grasp_params = options.grasp;
  grasp_params.gripper.kind =
      gripper == GripperType::kSuction ? GraspKind::kSuction : GraspKind::kTwoFinger;

  ClearResult result;
  result.spec_name = spec.name;
  result.seed = spec.seed;
  result.policy = options.policy;
  result.pipeline = options.pipeline;
  result.gripper = options.gripper;
  result.tube_count = spec.tubes.count;

  // The initial pile, as GenerateScene makes it.
  const SensorSpec sensor = ResolveSensor(spec);
  GroundTruth pile;
  pile.scene_name = spec.name;
  pile.seed = spec.seed;
  pile.bin = spec.bin;
  pile.sensor = sensor;
  {
    const std::vector<TubeGeometry> tubes = GenerateTubes(spec.tubes, SubSeed(spec.seed, kSeedTubes));
    const SettleResult settled =
        SettleTubes(tubes, spec.bin, spec.physics, SubSeed(spec.seed, kSeedPlacement));
    for (std::size_t k = 0; k < tubes.size(); ++k) {
      TubeTruth t;
      t.id = static_cast<int>(k);
      t.geometry = tubes[k];
      t.T_world_tube = settled.T_world_tube[k];
      pile.tubes.push_back(std::move(t));
    }
  }
  result.settle_initial_s = Since(t_start);
  std::vector<int> id_of;  // pile index -> initial tube id
  for (std::size_t k = 0; k < pile.tubes.size(); ++k) id_of.push_back(static_cast<int>(k));

  const int max_picks = options.max_picks > 0 ? options.max_picks : 3 * spec.tubes.count;
  const Mat3 R_camera_world = sensor.T_world_camera.linear().transpose();
  const Vec3 up_camera = R_camera_world * Vec3::UnitZ();
  const BinModel bin_model = with_bin ? BinModelFromTruth(pile) : BinModel{};
  int failures_in_row = 0;
  Capture capture;
  for (int cycle = 0;; ++cycle) {
    if (pile.tubes.empty()) {
      result.stop_reason = "cleared";
      break;
    }
    if (cycle >= max_picks) {
      result.stop_reason = "max_picks";
      break;
    }
    if (failures_in_row >= options.max_failures_in_row) {
      result.stop_reason = "failures_in_row";
      break;
    }
    const auto t_cycle = Clock::now();
    PickRow row;
    row.index = cycle;
    row.tubes_in_bin = static_cast<int>(pile.tubes.size());
    const int n = static_cast<int>(pile.tubes.size());

    auto t = Clock::now();
    {
      SensorSimulator sim(pile);
      sim.Commit();
      sim.Render(sensor, SubSeed(spec.seed, kSeedNoise, static_cast<std::uint64_t>(cycle) + 1),
                 &capture);
    }
    const Cloud cloud = CloudFromCapture(capture);
    row.times.render_s = Since(t);

    t = Clock::now();
    const PerceptionResult perceived =
        with_bin ? pipeline->RunInBin(cloud, bin_model) : pipeline->Run(cloud);
    row.perceived_tubes = static_cast<int>(perceived.tubes.size());
    row.times.perceive_s = Since(t);

    t = Clock::now();
    const std::vector<GraspCandidate> candidates =
        GraspCandidates(cloud, perceived, up_camera, grasp_params);
    row.candidates = static_cast<int>(candidates.size());
    std::vector<int> believed;
    for (const auto& tube : perceived.tubes) believed.push_back(BelievedTube(tube, cloud, n));
    row.times.grasp_s = Since(t);
    std::vector<bool> oracle_free;
    EntanglementTruth entanglement;
    if (policy == GraspPolicy::kOracle) {
      t = Clock::now();
      entanglement = ComputeEntanglement(pile.tubes, pile.bin, spec.physics, options.pick);
      for (int b : believed) oracle_free.push_back(b >= 0 && entanglement.free_to_lift[b]);
      row.times.oracle_s = Since(t);
    }
    t = Clock::now();
    const std::vector<int> order =
        RankGrasps(candidates, policy,
                   SubSeed(spec.seed, kSeedGraspRanking, static_cast<std::uint64_t>(cycle)),
                   policy == GraspPolicy::kOracle ? &oracle_free : nullptr);
    row.times.grasp_s += Since(t);

    std::vector<int> removed;  // pile indices leaving the bin this cycle
    if (order.empty()) {
      row.outcome = "no_grasp";
    } else {
      const GraspCandidate& best = candidates[static_cast<std::size_t>(order.front())];
      row.rank = 0;
      row.perceived_tube = best.tube;
      const int expected = believed[static_cast<std::size_t>(best.tube)];
      row.expected_id = expected >= 0 ? id_of[static_cast<std::size_t>(expected)] : -1;
      Grasp grasp;
      grasp.point_world = sensor.T_world_camera * best.point;
      grasp.approach_world = sensor.T_world_camera.linear() * best.approach;
      grasp.gripper = gripper;
      grasp.expected_tube = expected;
      row.grasp_point_world = grasp.point_world;
      t = Clock::now();
      const PickResult pick = SimulatePick(pile.tubes, pile.bin, spec.physics, grasp, options.pick);
      row.times.pick_s = Since(t);
      row.outcome = PickOutcomeName(pick.outcome);
      row.target_id = pick.target >= 0 ? id_of[static_cast<std::size_t>(pick.target)] : -1;
      if (policy == GraspPolicy::kOracle && pick.target >= 0) {
        row.target_free_to_lift = entanglement.free_to_lift[static_cast<std::size_t>(pick.target)];
      }
      row.lifted_ids = Ids(pick.lifted, id_of);
      row.dragged_ids = Ids(pick.dragged, id_of);
      row.peak_vertical_force_n = pick.peak_vertical_force_n;
      row.simulated_s = pick.simulated_s;
      removed = pick.lifted;
      if (pick.outcome != PickOutcome::kMissed) {
        for (int i = 0; i < n; ++i) pile.tubes[static_cast<std::size_t>(i)].T_world_tube = pick.T_world_tube_after[static_cast<std::size_t>(i)];
      }
      if (!removed.empty() || !pick.dragged.empty() || pick.outcome == PickOutcome::kDropped) {
        // Remove what was lifted, let the rest settle where the pick left it.
        GroundTruth next = pile;
        next.tubes.clear();
        std::vector<int> next_id;
        for (int i = 0; i < n; ++i) {
          if (std::find(removed.begin(), removed.end(), i) != removed.end()) continue;
          next.tubes.push_back(pile.tubes[static_cast<std::size_t>(i)]);
          next_id.push_back(id_of[static_cast<std::size_t>(i)]);
        }
        t = Clock::now();
        if (!next.tubes.empty()) {
          std::vector<TubeGeometry> geometry;
          std::vector<Pose> poses;
          for (const auto& tube : next.tubes) {
            geometry.push_back(tube.geometry);
            poses.push_back(tube.T_world_tube);
          }
          const SettleResult settled = Resettle(geometry, poses, pile.bin, spec.physics);
          GroundTruth kept = next;
          kept.tubes.clear();
          std::vector<int> kept_id;
          for (std::size_t k = 0; k < next.tubes.size(); ++k) {
            TubeTruth tube = next.tubes[k];
            tube.T_world_tube = settled.T_world_tube[k];
            const Vec3 c = tube.T_world_tube.translation();
            const bool out = !tube.T_world_tube.matrix().allFinite() ||
                             std::abs(c.x()) > 0.5 * pile.bin.length_m ||
                             std::abs(c.y()) > 0.5 * pile.bin.width_m || c.z() < kFellBelow_m;
            if (out) {
              row.fell_out_ids.push_back(next_id[k]);
              continue;
            }
            tube.id = static_cast<int>(kept.tubes.size());
            kept.tubes.push_back(std::move(tube));
            kept_id.push_back(next_id[k]);
          }
          std::sort(row.fell_out_ids.begin(), row.fell_out_ids.end());
          next = std::move(kept);
          next_id = std::move(kept_id);
        }
        row.times.settle_s = Since(t);
        pile = std::move(next);
        id_of = std::move(next_id);
      }
    }
    ++result.picks;
    result.successful_picks += row.outcome == "success";
    result.entangled_picks += row.outcome == "entangled";
    result.dropped_picks += row.outcome == "dropped";
    result.missed_grasps +=
        row.outcome == "missed" || row.outcome == "wrong_tube" || row.outcome == "no_grasp";
    result.tubes_removed += static_cast<int>(row.lifted_ids.size());
    failures_in_row = row.lifted_ids.empty() ? failures_in_row + 1 : 0;
    row.times.cycle_s = Since(t_cycle);
    result.rows.push_back(row);
    if (progress) progress(result.rows.back());
  }
  result.tubes_left = static_cast<int>(pile.tubes.size());
  result.cleared = pile.tubes.empty();
  result.total_s = Since(t_start);
  return result;
}

std::string ClearResultToJson(const ClearResult& r) {
  using Json = nlohmann::ordered_json;
  Json j;
  j["format_version"] = 1;
  j["spec"] = r.spec_name;
  j["seed"] = r.seed;
  j["policy"] = r.policy;
  j["pipeline"] = r.pipeline;
  j["gripper"] = r.gripper;
  j["tube_count"] = r.tube_count;
  Json rows = Json::array();
  for (const PickRow& p : r.rows) {
    Json row;
    row["index"] = p.index;
    row["tubes_in_bin"] = p.tubes_in_bin;
    row["perceived_tubes"] = p.perceived_tubes;
    row["candidates"] = p.candidates;
    row["rank"] = p.rank;
    row["perceived_tube"] = p.perceived_tube;
    row["expected_id"] = p.expected_id;
    row["target_id"] = p.target_id;
    row["outcome"] = p.outcome;
    row["lifted_ids"] = p.lifted_ids;
    row["dragged_ids"] = p.dragged_ids;
    row["fell_out_ids"] = p.fell_out_ids;
    row["grasp_point_world_m"] = {p.grasp_point_world.x(), p.grasp_point_world.y(),
                                  p.grasp_point_world.z()};
    row["peak_vertical_force_n"] = p.peak_vertical_force_n;
    row["simulated_lift_s"] = p.simulated_s;
    if (r.policy == "oracle") row["target_free_to_lift"] = p.target_free_to_lift;
    rows.push_back(row);
  }
  j["picks"] = rows;
  Json s;
  s["picks"] = r.picks;
  s["successful_picks"] = r.successful_picks;
  s["tubes_removed"] = r.tubes_removed;
  s["entangled_picks"] = r.entangled_picks;
  s["dropped_picks"] = r.dropped_picks;
  s["missed_grasps"] = r.missed_grasps;
  s["tubes_left"] = r.tubes_left;
  s["cleared"] = r.cleared;
  s["clearance"] = r.tube_count > 0 ? static_cast<double>(r.tubes_removed) / r.tube_count : 0.0;
  s["success_rate"] = r.picks > 0 ? static_cast<double>(r.successful_picks) / r.picks : 0.0;
  s["picks_per_removed_tube"] =
      r.tubes_removed > 0 ? static_cast<double>(r.picks) / r.tubes_removed : 0.0;
  s["stop_reason"] = r.stop_reason;
  s["seconds_per_cycle"] = "see clear_times.json (wall time is not repeatable)";
  j["summary"] = s;
  return j.dump(2) + "\n";
}

double MedianCycleSeconds(const ClearResult& r) {
  std::vector<double> v;
  for (const auto& p : r.rows) v.push_back(p.times.cycle_s);
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

std::string ClearTimesToJson(const ClearResult& r) {
  using Json = nlohmann::ordered_json;
  Json j;
  j["unit"] = "s";
  j["initial_settle_s"] = r.settle_initial_s;
  j["total_s"] = r.total_s;
  j["median_cycle_s"] = MedianCycleSeconds(r);
  Json rows = Json::array();
  for (const PickRow& p : r.rows) {
    rows.push_back({{"index", p.index},
                    {"render_s", p.times.render_s},
                    {"perceive_s", p.times.perceive_s},
                    {"grasp_s", p.times.grasp_s},
                    {"oracle_s", p.times.oracle_s},
                    {"pick_s", p.times.pick_s},
                    {"settle_s", p.times.settle_s},
                    {"cycle_s", p.times.cycle_s}});
  }
  j["picks"] = rows;
  return j.dump(2) + "\n";
}

}  // namespace tangle
