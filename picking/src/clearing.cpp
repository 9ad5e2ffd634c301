// The clearing loop (clearing.h). Each cycle works on the true pile (GroundTruth tubes and
// poses): a fresh sensor frame of it is perceived, the ranked grasp is simulated on it, the
// lifted tubes leave the world and the rest are resettled by physics.h's Resettle.
#include "tangle/picking/clearing.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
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
constexpr double kPi = 3.14159265358979323846;

double Since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

/// [s] CPU time of the whole process (every thread): with one clearing in the process, the
/// work a stage did, whatever else the machine runs.
double ProcessCpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

/// Wall and process CPU time since construction, stored into one CycleTimes field of a row's
/// wall and CPU times.
class StageClock {
 public:
  StageClock() : wall_(Clock::now()), cpu_(ProcessCpuSeconds()) {}
  void Into(double CycleTimes::*field, PickRow* row) const {
    row->times.*field = Since(wall_);
    row->cpu_times.*field = ProcessCpuSeconds() - cpu_;
  }

 private:
  Clock::time_point wall_;
  double cpu_;
};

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
  if (!std::isfinite(retry_elsewhere_m) || retry_elsewhere_m < 0.0) {
    throw InputError("retry_elsewhere_m: must be finite and >= 0, got " +
                     std::to_string(retry_elsewhere_m));
  }
  if (max_failures_in_row < 1) {
    throw InputError("max_failures_in_row: must be >= 1, got " +
                     std::to_string(max_failures_in_row));
  }
  pick.Validate("pick");
  grasp.Validate("grasp");
}

namespace {

/// The pile as it stands: the true tubes, numbered 0..n-1 as the sensor labels them, and the
/// id each had in the initial pile.
struct Pile {
  GroundTruth truth;
  std::vector<int> id_of;
};

/// What stays the same from cycle to cycle.
struct Setup {
  GraspPolicy policy = GraspPolicy::kHighest;
  GripperType gripper = GripperType::kTwoFinger;
  bool with_bin = false;
  std::unique_ptr<Pipeline> pipeline;
  GraspParams grasp;
  SensorSpec sensor;
  Vec3 up_camera = Vec3::UnitZ();
  BinModel bin_model;  ///< with_bin or grasp_knows_bin
  bool grasp_knows_bin = false;
};

/// One cycle's view of the pile and the ranked grasps.
struct Plan {
  Cloud cloud;
  PerceptionResult perceived;
  std::vector<GraspCandidate> candidates;
  std::vector<int> believed;       ///< per perceived tube: BelievedTube
  std::vector<int> order;          ///< RankGrasps
  EntanglementTruth entanglement;  ///< oracle only
};

/// Renders the pile. The sensor's scene is built once per pile state and kept while the
/// pile does not change (a missed grasp or a cycle without one leaves every tube in place).
class PileCamera {
 public:
  void PileChanged() { sim_.reset(); }

  void Render(const GroundTruth& pile, const SensorSpec& sensor, std::uint64_t noise_seed,
              Capture* capture, PickRow* row) {
    const StageClock render;
    if (!sim_) {
      const StageClock build;
      sim_ = std::make_unique<SensorSimulator>(pile);
      sim_->Commit();
      build.Into(&CycleTimes::render_build_s, row);
    }
    sim_->Render(sensor, noise_seed, capture);
    render.Into(&CycleTimes::render_s, row);
  }

 private:
  std::unique_ptr<SensorSimulator> sim_;
};

Pile InitialPile(const SceneSpec& spec, const SensorSpec& sensor) {
  Pile pile;
  pile.truth.scene_name = spec.name;
  pile.truth.seed = spec.seed;
  pile.truth.bin = spec.bin;
  pile.truth.sensor = sensor;
  const std::vector<TubeGeometry> tubes = GenerateTubes(spec.tubes, SubSeed(spec.seed, kSeedTubes));
  const SettleResult settled =
      SettleTubes(tubes, spec.bin, spec.physics, SubSeed(spec.seed, kSeedPlacement));
  for (std::size_t k = 0; k < tubes.size(); ++k) {
    TubeTruth t;
    t.id = static_cast<int>(k);
    t.geometry = tubes[k];
    t.T_world_tube = settled.T_world_tube[k];
    pile.truth.tubes.push_back(std::move(t));
    pile.id_of.push_back(static_cast<int>(k));
  }
  return pile;
}

Setup MakeSetup(const ClearOptions& options, const Pile& pile) {
  Setup s;
  s.policy = ParseGraspPolicy(options.policy);
  s.gripper = ParseGripperType(options.gripper);
  s.pipeline = MakePipeline(BaseName(options.pipeline, &s.with_bin));
  s.grasp = options.grasp;
  s.grasp.gripper.kind =
      s.gripper == GripperType::kSuction ? GraspKind::kSuction : GraspKind::kTwoFinger;
  s.sensor = pile.truth.sensor;
  s.up_camera = s.sensor.T_world_camera.linear().transpose() * Vec3::UnitZ();
  if (s.with_bin || options.grasp_knows_bin) s.bin_model = BinModelFromTruth(pile.truth);
  s.grasp_knows_bin = options.grasp_knows_bin;
  return s;
}

/// Perceive the frame, place and rank grasps (with the entanglement truth for the oracle).
/// Moves the candidates within `radius` [m] of a failed grasp point (world frame) behind the
/// others, keeping the order within both groups.
void DemoteFailedSpots(const std::vector<GraspCandidate>& candidates, const Pose& T_world_camera,
                       const std::vector<Vec3>& failed_world, double radius,
                       std::vector<int>* order) {
  if (failed_world.empty() || radius <= 0.0) return;
  std::stable_partition(order->begin(), order->end(), [&](int k) {
    const Vec3 p = T_world_camera * candidates[static_cast<std::size_t>(k)].point;
    for (const Vec3& f : failed_world) {
      if ((p - f).norm() < radius) return false;
    }
    return true;
  });
}

Plan PlanCycle(const Setup& s, const SceneSpec& spec, const ClearOptions& options, const Pile& pile,
               const Capture& capture, int cycle, const std::vector<Vec3>& failed_world,
               PickRow* row) {
  Plan plan;
  plan.cloud = CloudFromCapture(capture);
  const StageClock perceive;
  plan.perceived =
      s.with_bin ? s.pipeline->RunInBin(plan.cloud, s.bin_model) : s.pipeline->Run(plan.cloud);
  row->perceived_tubes = static_cast<int>(plan.perceived.tubes.size());
  perceive.Into(&CycleTimes::perceive_s, row);

  const StageClock grasp;
  plan.candidates = GraspCandidates(plan.cloud, plan.perceived, s.up_camera, s.grasp, nullptr,
                                    s.grasp_knows_bin ? &s.bin_model : nullptr);
  row->candidates = static_cast<int>(plan.candidates.size());
  const int n = static_cast<int>(pile.truth.tubes.size());
  for (const auto& tube : plan.perceived.tubes) {
    plan.believed.push_back(BelievedTube(tube, plan.cloud, n));
  }
  std::vector<bool> oracle_free;
  if (s.policy == GraspPolicy::kOracle) {
    const StageClock oracle;
    plan.entanglement =
        ComputeEntanglement(pile.truth.tubes, pile.truth.bin, spec.physics, options.pick);
    for (int b : plan.believed) oracle_free.push_back(b >= 0 && plan.entanglement.free_to_lift[b]);
    oracle.Into(&CycleTimes::oracle_s, row);
  }
  // The oracle holds a tube where the truth's lift test did (TopGrasp: nearest its centre).
  std::vector<double> offsets;
  if (s.policy == GraspPolicy::kCentred || s.policy == GraspPolicy::kOracle)
    offsets = GraspCentreOffsets(plan.perceived, plan.candidates);
  if (s.policy == GraspPolicy::kSlideOut)
    offsets = GraspSlideOutOffsets(plan.perceived, plan.candidates, s.grasp.slide_out_shift_m);
  const bool by_offset = s.policy == GraspPolicy::kCentred || s.policy == GraspPolicy::kSlideOut ||
                         s.policy == GraspPolicy::kOracle;
  plan.order = RankGrasps(plan.candidates, s.policy,
                          SubSeed(spec.seed, kSeedGraspRanking, static_cast<std::uint64_t>(cycle)),
                          s.policy == GraspPolicy::kOracle ? &oracle_free : nullptr,
                          by_offset ? &offsets : nullptr);
  DemoteFailedSpots(plan.candidates, s.sensor.T_world_camera, failed_world,
                    options.retry_elsewhere_m, &plan.order);
  grasp.Into(&CycleTimes::grasp_s, row);
  row->times.grasp_s -= row->times.oracle_s;
  row->cpu_times.grasp_s -= row->cpu_times.oracle_s;
  return plan;
}

/// Simulates the plan's first grasp on the true pile, fills the row's outcome and moves the
/// pile's tubes to where the lift left them.
PickResult ExecutePick(const Setup& s, const SceneSpec& spec, const ClearOptions& options,
                       const Plan& plan, Pile* pile, PickRow* row) {
  const GraspCandidate& best = plan.candidates[static_cast<std::size_t>(plan.order.front())];
  row->rank = 0;
  row->perceived_tube = best.tube;
  row->tube_occlusion = best.tube_occlusion;
  row->free_stretch_m = best.free_stretch_m;
  const int expected = plan.believed[static_cast<std::size_t>(best.tube)];
  row->expected_id = expected >= 0 ? pile->id_of[static_cast<std::size_t>(expected)] : -1;
  Grasp grasp;
  grasp.point_world = s.sensor.T_world_camera * best.point;
  grasp.approach_world = s.sensor.T_world_camera.linear() * best.approach;
  grasp.gripper = s.gripper;
  grasp.expected_tube = expected;
  row->grasp_point_world = grasp.point_world;
  const StageClock clock;
  const PickResult pick =
      SimulatePick(pile->truth.tubes, pile->truth.bin, spec.physics, grasp, options.pick);
  clock.Into(&CycleTimes::pick_s, row);
  row->outcome = PickOutcomeName(pick.outcome);
  row->target_id = pick.target >= 0 ? pile->id_of[static_cast<std::size_t>(pick.target)] : -1;
  if (s.policy == GraspPolicy::kOracle && pick.target >= 0) {
    row->target_free_to_lift =
        plan.entanglement.free_to_lift[static_cast<std::size_t>(pick.target)];
  }
  row->lifted_ids = Ids(pick.lifted, pile->id_of);
  row->dragged_ids = Ids(pick.dragged, pile->id_of);
  row->disturbed_ids = Ids(pick.disturbed, pile->id_of);
  row->peak_vertical_force_n = pick.peak_vertical_force_n;
  row->peak_torque_n_m = pick.peak_torque_n_m;
  if (pick.grasp_broke) row->released_by = pick.torque_broke ? "torque" : "force";
  row->peak_pivot_deg = pick.peak_pivot_rad * 180.0 / kPi;
  row->simulated_s = pick.simulated_s;
  if (pick.outcome != PickOutcome::kMissed) {
    for (std::size_t i = 0; i < pile->truth.tubes.size(); ++i) {
      pile->truth.tubes[i].T_world_tube = pick.T_world_tube_after[i];
    }
  }
  return pick;
}

/// Removes the pile indices `removed` and lets the rest settle from where they are; tubes that
/// leave the bin while settling are removed too and listed in row->fell_out_ids.
void RemoveAndResettle(const SceneSpec& spec, const std::vector<int>& removed, Pile* pile,
                       PickRow* row) {
  const StageClock clock;
  Pile next;
  next.truth = pile->truth;
  next.truth.tubes.clear();
  std::vector<TubeGeometry> geometry;
  std::vector<Pose> poses;
  for (std::size_t i = 0; i < pile->truth.tubes.size(); ++i) {
    if (std::find(removed.begin(), removed.end(), static_cast<int>(i)) != removed.end()) continue;
    geometry.push_back(pile->truth.tubes[i].geometry);
    poses.push_back(pile->truth.tubes[i].T_world_tube);
  }
  if (!geometry.empty()) {
    const SettleResult settled = Resettle(geometry, poses, pile->truth.bin, spec.physics);
    const Bin& bin = pile->truth.bin;
    std::size_t k = 0;
    for (std::size_t i = 0; i < pile->truth.tubes.size(); ++i) {
      if (std::find(removed.begin(), removed.end(), static_cast<int>(i)) != removed.end()) continue;
      TubeTruth tube = pile->truth.tubes[i];
      tube.T_world_tube = settled.T_world_tube[k++];
      const Vec3 c = tube.T_world_tube.translation();
      const bool out = !tube.T_world_tube.matrix().allFinite() ||
                       std::abs(c.x()) > 0.5 * bin.length_m ||
                       std::abs(c.y()) > 0.5 * bin.width_m || c.z() < kFellBelow_m;
      if (out) {
        row->fell_out_ids.push_back(pile->id_of[i]);
        continue;
      }
      tube.id = static_cast<int>(next.truth.tubes.size());
      next.truth.tubes.push_back(std::move(tube));
      next.id_of.push_back(pile->id_of[i]);
    }
    std::sort(row->fell_out_ids.begin(), row->fell_out_ids.end());
  }
  clock.Into(&CycleTimes::settle_s, row);
  *pile = std::move(next);
}

void Tally(const PickRow& row, ClearResult* result, int* failures_in_row) {
  ++result->picks;
  result->successful_picks += row.outcome == "success";
  result->disturbing_successes += row.outcome == "success" && !row.disturbed_ids.empty();
  result->entangled_picks += row.outcome == "entangled";
  result->dropped_picks += row.outcome == "dropped";
  result->missed_picks += row.outcome == "missed";
  result->wrong_tube_picks += row.outcome == "wrong_tube";
  result->no_grasp_picks += row.outcome == "no_grasp";
  result->missed_grasps = result->missed_picks + result->wrong_tube_picks + result->no_grasp_picks;
  result->tubes_removed += static_cast<int>(row.lifted_ids.size());
  *failures_in_row = row.lifted_ids.empty() ? *failures_in_row + 1 : 0;
}

}  // namespace

ClearResult RunClearing(const SceneSpec& spec, const ClearOptions& options,
                        const std::function<void(const PickRow&)>& progress,
                        const std::function<void(const PickRow&, const Capture&)>& frame,
                        const std::function<void(const CycleView&)>& inspect) {
  options.Validate();
  ValidateSceneSpec(spec);
  const auto t_start = Clock::now();
  ClearResult result;
  result.spec_name = spec.name;
  result.seed = spec.seed;
  result.policy = options.policy;
  result.pipeline = options.pipeline;
  result.gripper = options.gripper;
  result.motion = LiftMotionName(options.pick.motion);
  result.tube_count = spec.tubes.count;

  Pile pile = InitialPile(spec, ResolveSensor(spec));
  result.settle_initial_s = Since(t_start);
  const Setup setup = MakeSetup(options, pile);
  const int max_picks = options.max_picks > 0 ? options.max_picks : 3 * spec.tubes.count;
  int failures_in_row = 0;
  std::vector<Vec3> failed_world;  // grasp points of the picks since one last removed a tube
  Capture capture;
  PileCamera camera;
  for (int cycle = 0;; ++cycle) {
    if (pile.truth.tubes.empty()) {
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
    const StageClock cycle_clock;
    PickRow row;
    row.index = cycle;
    row.tubes_in_bin = static_cast<int>(pile.truth.tubes.size());
    camera.Render(pile.truth, setup.sensor,
                  SubSeed(spec.seed, kSeedNoise, static_cast<std::uint64_t>(cycle) + 1), &capture,
                  &row);
    const Plan plan = PlanCycle(setup, spec, options, pile, capture, cycle, failed_world, &row);
    Pile before;
    if (plan.order.empty()) {
      row.outcome = "no_grasp";
    } else {
      if (inspect) before = pile;
      const PickResult pick = ExecutePick(setup, spec, options, plan, &pile, &row);
      if (pick.outcome != PickOutcome::kMissed) {
        RemoveAndResettle(spec, pick.lifted, &pile, &row);
        camera.PileChanged();
      }
    }
    Tally(row, &result, &failures_in_row);
    if (!row.lifted_ids.empty()) {
      failed_world.clear();
    } else if (row.outcome != "no_grasp") {
      failed_world.push_back(row.grasp_point_world);
    }
    cycle_clock.Into(&CycleTimes::cycle_s, &row);
    result.rows.push_back(row);
    if (inspect && !plan.order.empty()) {
      inspect(CycleView{before.truth, before.id_of, plan.perceived, plan.candidates, plan.order,
                        plan.believed, result.rows.back()});
    }
    if (frame) frame(result.rows.back(), capture);
    if (progress) progress(result.rows.back());
  }
  result.tubes_left = static_cast<int>(pile.truth.tubes.size());
  result.cleared = pile.truth.tubes.empty();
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
  j["motion"] = r.motion;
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
    row["tube_occlusion"] = p.tube_occlusion;
    row["free_stretch_m"] = p.free_stretch_m;
    row["expected_id"] = p.expected_id;
    row["target_id"] = p.target_id;
    row["outcome"] = p.outcome;
    row["lifted_ids"] = p.lifted_ids;
    row["dragged_ids"] = p.dragged_ids;
    row["disturbed_ids"] = p.disturbed_ids;
    row["fell_out_ids"] = p.fell_out_ids;
    row["grasp_point_world_m"] = {p.grasp_point_world.x(), p.grasp_point_world.y(),
                                  p.grasp_point_world.z()};
    row["peak_vertical_force_n"] = p.peak_vertical_force_n;
    row["peak_torque_n_m"] = p.peak_torque_n_m;
    row["released_by"] = p.released_by;
    row["peak_pivot_deg"] = p.peak_pivot_deg;
    row["simulated_lift_s"] = p.simulated_s;
    if (r.policy == "oracle") row["target_free_to_lift"] = p.target_free_to_lift;
    rows.push_back(row);
  }
  j["picks"] = rows;
  Json s;
  s["picks"] = r.picks;
  s["successful_picks"] = r.successful_picks;
  s["tubes_removed"] = r.tubes_removed;
  s["disturbing_successes"] = r.disturbing_successes;
  s["entangled_picks"] = r.entangled_picks;
  s["dropped_picks"] = r.dropped_picks;
  s["missed_picks"] = r.missed_picks;
  s["wrong_tube_picks"] = r.wrong_tube_picks;
  s["no_grasp_picks"] = r.no_grasp_picks;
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
  auto stages = [](const CycleTimes& t) {
    return Json{{"render_s", t.render_s},     {"render_build_s", t.render_build_s},
                {"perceive_s", t.perceive_s}, {"grasp_s", t.grasp_s},
                {"oracle_s", t.oracle_s},     {"pick_s", t.pick_s},
                {"settle_s", t.settle_s},     {"cycle_s", t.cycle_s}};
  };
  Json rows = Json::array();
  for (const PickRow& p : r.rows) {
    rows.push_back({{"index", p.index}, {"wall", stages(p.times)}, {"cpu", stages(p.cpu_times)}});
  }
  j["picks"] = rows;
  return j.dump(2) + "\n";
}

}  // namespace tangle
