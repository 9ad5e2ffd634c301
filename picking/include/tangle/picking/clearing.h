#pragma once
// Closed-loop bin clearing: render the pile -> perceive -> rank grasps -> simulate
// the pick on the true pile -> remove what was lifted -> let the rest settle -> again, until
// the bin is empty, the pick budget is spent or too many picks in a row removed nothing.
// The same spec, seed, policy, pipeline and gripper give the same result (and clear.json
// bytes) for any thread count; wall times are kept apart (clear_times.json).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tangle/perception/grasping.h"
#include "tangle/scenes/capture.h"
#include "tangle/scenes/scene_spec.h"
#include "tangle/sim/picking.h"

namespace tangle {

struct ClearOptions {
  std::string policy = "highest";      ///< grasping.h GraspPolicyNames()
  std::string pipeline = "organized";  ///< perception pipeline (a "+bin" suffix: RunInBin)
  std::string gripper = "two_finger";  ///< two_finger | suction
  int max_picks = 0;                   ///< 0: three picks per tube
  int max_failures_in_row = 5;         ///< picks in a row that removed no tube before giving up
  /// [m] after a pick that removed no tube, candidates within this distance of its grasp point
  /// go to the end of the ranking until a pick removes a tube (a cell does not retry a grasp
  /// that just failed on an unchanged pile); 0 turns it off.
  double retry_elsewhere_m = 0.05;
  /// The grasp planner knows where the bin is (a calibrated cell): points on its walls are no
  /// cover of a tube lying against them (GraspCandidates' `bin`). false: the cloud alone.
  bool grasp_knows_bin = true;
  PickParams pick;
  GraspParams grasp;  ///< gripper.kind is set from `gripper`

  /// Throws InputError naming the option and value (unknown policy, pipeline or gripper,
  /// negative counts, bad pick or grasp parameters).
  void Validate() const;
};

/// Stage times of one cycle [s] (wall, or process CPU time over all threads); not repeatable,
/// so never in clear.json.
struct CycleTimes {
  double render_s = 0.0;
  double render_build_s = 0.0;  ///< part of render_s: the sensor's scene built and committed
  double perceive_s = 0.0;
  double grasp_s = 0.0;   ///< candidates and ranking
  double oracle_s = 0.0;  ///< entanglement truth (oracle policy only)
  double pick_s = 0.0;
  double settle_s = 0.0;
  double cycle_s = 0.0;
};

/// One pick. Tube ids are the ids of the initial pile (truth.json's).
struct PickRow {
  int index = 0;
  int tubes_in_bin = 0;  ///< before the pick
  int perceived_tubes = 0;
  int candidates = 0;
  int rank = 0;                 ///< rank of the executed candidate (0: the policy's first)
  int perceived_tube = -1;      ///< index into this cycle's perceived tubes; -1 without a grasp
  double tube_occlusion = 0.0;  ///< the executed candidate's GraspCandidate::tube_occlusion
  double free_stretch_m = 0.0;  ///< [m] ... and its free stretch
  int expected_id = -1;         ///< the true tube most of that perceived tube's points lie on
  int target_id = -1;           ///< the true tube under the grasp point; -1 when missed
  std::string outcome;          ///< success | entangled | dropped | missed | wrong_tube | no_grasp
  std::vector<int> lifted_ids;
  std::vector<int> dragged_ids;    ///< raised by the lift, then left behind (entangled)
  std::vector<int> disturbed_ids;  ///< moved >= 2 cm without being raised (not a failure)
  std::vector<int> fell_out_ids;   ///< left the bin while resettling (removed, not picked)
  Vec3 grasp_point_world = Vec3::Zero();
  double peak_vertical_force_n = 0.0;
  double peak_torque_n_m = 0.0;      ///< largest torque at the grasp (50 ms mean)
  std::string released_by;           ///< "force" | "torque" when the grasp let go, else empty
  double peak_pivot_deg = 0.0;       ///< [deg] largest turn of the tube in the fingers
  double simulated_s = 0.0;          ///< simulated lift and hold
  bool target_free_to_lift = false;  ///< oracle only: the truth said the target was free
  CycleTimes times;                  ///< wall
  /// Process CPU time (every thread) per stage: the work done, whatever else the machine runs;
  /// meaningful only while this is the one clearing in the process (not in RunClearBench).
  CycleTimes cpu_times;
};

struct ClearResult {
  std::string spec_name;
  std::uint64_t seed = 0;
  std::string policy, pipeline, gripper;
  std::string motion;  ///< LiftMotionName of the pick's motion
  int tube_count = 0;
  std::vector<PickRow> rows;
  int picks = 0;
  int successful_picks = 0;
  int tubes_removed = 0;         ///< lifted out (fell-out tubes are not counted)
  int disturbing_successes = 0;  ///< successes that moved a neighbour >= 2 cm (disturbed_ids)
  int entangled_picks = 0;
  int dropped_picks = 0;
  int missed_picks = 0;      ///< no tube surface within 5 mm of the grasp point
  int wrong_tube_picks = 0;  ///< the grasp landed on another tube than perception meant
  int no_grasp_picks = 0;    ///< no candidate survived the checks
  int missed_grasps = 0;     ///< missed + wrong_tube + no_grasp
  int tubes_left = 0;
  bool cleared = false;           ///< no tube left in the bin
  std::string stop_reason;        ///< cleared | max_picks | failures_in_row
  double settle_initial_s = 0.0;  ///< wall time of the first drop (clear_times.json)
  double total_s = 0.0;           ///< wall time of the whole clearing
};

/// One cycle as the loop saw it, for tools that audit picks: the pile before the pick and the
/// plan that chose it, with the finished row. Valid only during the call.
struct CycleView {
  const GroundTruth& pile;            ///< before the pick; tube k is labelled 2 + k in the frame
  const std::vector<int>& id_of;      ///< per pile tube: its id in the initial pile
  const PerceptionResult& perceived;  ///< camera frame (pile.sensor.T_world_camera)
  const std::vector<GraspCandidate>& candidates;  ///< camera frame
  const std::vector<int>& order;                  ///< the ranking, best first (after demotions)
  const std::vector<int>& believed;  ///< per perceived tube: the pile tube most of it lies on, -1
  const PickRow& row;                ///< the cycle's outcome
};

/// Runs the loop on the pile `spec` generates (tubes and settling as GenerateScene does, the
/// sensor of the spec). `progress` (may be empty) is called after every pick; `frame` (may be
/// empty) after every pick with the sensor frame that cycle perceived; `inspect` (may be empty)
/// after every cycle that executed a grasp.
ClearResult RunClearing(const SceneSpec& spec, const ClearOptions& options,
                        const std::function<void(const PickRow&)>& progress = {},
                        const std::function<void(const PickRow&, const Capture&)>& frame = {},
                        const std::function<void(const CycleView&)>& inspect = {});

/// clear.json: options, one row per pick, summary. Deterministic (no wall times).
std::string ClearResultToJson(const ClearResult& result);
/// clear_times.json: per-pick stage wall and CPU times and the median cycle time.
std::string ClearTimesToJson(const ClearResult& result);
/// Median of the rows' cycle_s (0 without rows).
double MedianCycleSeconds(const ClearResult& result);

}  // namespace tangle
