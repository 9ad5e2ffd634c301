#pragma once
// A simulated pick on the true pile: the tube under a grasp point is attached to a
// kinematic gripper body by a constraint (two fingers: a hinge about the pinch axis with a
// friction torque; suction: fixed), lifted and held, and the outcome says whether it came out
// alone. Also the entanglement ground truth derived from such lifts. Bullet stays inside
// picking.cpp. The model is rigid tubes: no finger geometry, no gripper dynamics beyond the
// constraint, its friction and its force limit (docs/picking.md).
#include <string>
#include <vector>

#include "tangle/scenes/bin.h"
#include "tangle/scenes/ground_truth.h"
#include "tangle/scenes/scene_spec.h"

namespace tangle {

enum class GripperType { kTwoFinger, kSuction };

/// "two_finger" | "suction"; throws InputError naming `where` and the value otherwise.
GripperType ParseGripperType(const std::string& name, const std::string& where = "--gripper");
const char* GripperTypeName(GripperType type);

/// A grasp in the world frame.
struct Grasp {
  Vec3 point_world = Vec3::Zero();  ///< [m] where the gripper touches the tube surface
  /// Unit direction the gripper moves in to reach the point (from above: about -z).
  Vec3 approach_world = -Vec3::UnitZ();
  GripperType gripper = GripperType::kTwoFinger;
  /// Index into the pile of the tube perception believes it grasps; -1 when unknown (then
  /// the outcome is never wrong_tube).
  int expected_tube = -1;
};

/// How the gripper leaves the pile once it holds the tube.
enum class LiftMotion {
  /// Straight up at lift_speed_m_s from the start (ramps at both ends).
  kStraight,
  /// The first slow_lift_height_m at slow_lift_speed_m_s, then on at lift_speed_m_s: a tube
  /// lying on the target that starts to slide off once the target tilts or rises clears it
  /// before it is carried far (its rise while sliding scales with the lift speed).
  kSlowStart,
};

/// "straight" | "slow_start"; throws InputError naming `where` and the value otherwise.
LiftMotion ParseLiftMotion(const std::string& name, const std::string& where = "--motion");
const char* LiftMotionName(LiftMotion motion);

/// Pick parameters, SI units. Defaults: the pick model of docs/picking.md.
struct PickParams {
  double lift_height_m = 0.30;   ///< [m] gripper travel upward
  double lift_speed_m_s = 0.20;  ///< [m/s] cruise speed of the lift
  /// [s] the gripper reaches the cruise speed over this time (constant acceleration) so the
  /// start of the lift is no impulse: 0.2 m/s over 0.1 s is 2 m/s^2, 0.2 g of extra load.
  double lift_ramp_s = 0.10;
  double hold_s = 1.0;  ///< [s] held at the top before the outcome is read
  LiftMotion motion = LiftMotion::kStraight;
  /// kSlowStart: the gripper rises this far [m] at slow_lift_speed_m_s before it speeds up.
  double slow_lift_height_m = 0.03;
  double slow_lift_speed_m_s = 0.02;  ///< [m/s]
  /// [m] a grasp point farther than this from every tube surface is `missed`.
  double max_surface_distance_m = 0.005;
  /// [m] another tube one of whose centreline nodes the lift raised this far (at a moment its
  /// centre had not sunk) was dragged up with the target: the pick is `entangled`. Another
  /// tube that moved this far without being raised (rolled aside, or slid into the room the
  /// target left) was only disturbed: the pick stays a `success`.
  double disturbed_displacement_m = 0.02;
  /// Two fingers: a parallel gripper squeezing the tube between two flat pads. Defaults: a
  /// Robotiq 2F-85 at its lowest force setting (Instruction Manual, section 6.1 Technical
  /// specifications: grip force 20-235 N), silicone/rubber pads on PVC.
  double grip_force_n = 20.0;         ///< [N] squeeze of the fingers on the tube
  double finger_friction = 0.5;       ///< static friction of a pad on PVC
  double finger_pad_length_m = 0.02;  ///< [m] a pad's contact line along the tube
  /// true: the tube may pivot in the fingers about the pinch axis (a hinge whose friction
  /// torque is PinchTorqueNm()), and only a pull beyond HoldingForceN() drops it. false: the
  /// rigid grasp (a fixed constraint released when either limit is exceeded), for comparison.
  bool two_finger_pivots = true;
  /// Suction: a 20 mm cup at 60 % vacuum (the holding force F = dp x A that vacuum makers quote
  /// at -60 kPa, Schmalz "Holding force": 60 kPa x pi x (0.01 m)^2 = 18.8 N), derated to half
  /// for the seal on a round 25 mm tube; it peels off beyond the cup radius x that force.
  double suction_force_limit_n = 9.5;       ///< [N]
  double suction_torque_limit_n_m = 0.095;  ///< [N m] peel torque, any axis

  /// [N] the largest pull in the pads' plane two fingers hold before the tube slides out: 2
  /// pads x friction x grip force (Robotiq's payload formula without its safety factor): 20 N
  /// by default, 26 times the 0.76 N weight of a 50 cm tube. A push along the pinch axis
  /// loads one pad's normal, not its friction, and never drops the tube.
  double HoldingForceN() const { return 2.0 * finger_friction * grip_force_n; }
  /// [N m] the friction torque of the two pads about the pinch axis: each pad presses along a
  /// line of finger_pad_length_m, uniformly, so sliding about its centre resists with
  /// friction x force x length / 4; two pads: 0.10 N m by default (a 50 cm tube's weight
  /// held 13 cm or more off its centre turns it).
  double PinchTorqueNm() const {
    return 0.5 * finger_friction * grip_force_n * finger_pad_length_m;
  }

  void Validate(const std::string& where = "pick") const;
};

enum class PickOutcome { kSuccess, kEntangled, kDropped, kMissed, kWrongTube };
const char* PickOutcomeName(PickOutcome outcome);

struct PickResult {
  PickOutcome outcome = PickOutcome::kMissed;
  int target = -1;                  ///< pile index of the grasped tube, -1 when missed
  double surface_distance_m = 0.0;  ///< [m] grasp point to the target's surface
  /// Pile indices of the tubes carried up with the gripper at the end of the hold (their
  /// centre rose by more than half the lift height), target included when it stayed held.
  std::vector<int> lifted;
  /// Pile indices of other tubes that stayed behind but were raised >= disturbed_displacement_m
  /// during the lift (pulled up by the target, then slid off).
  std::vector<int> dragged;
  /// Pile indices of other tubes that moved >= disturbed_displacement_m without being raised
  /// (pushed aside, or collapsed into the target's place); not a failure of the pick.
  std::vector<int> disturbed;
  /// [N] largest upward force the grasp applied, averaged over 50 ms (see picking.cpp)
  double peak_vertical_force_n = 0.0;
  double target_weight_n = 0.0;  ///< [N] the target's weight, for comparison
  /// [N m] largest torque the grasp transmitted (50 ms mean, any axis)
  double peak_torque_n_m = 0.0;
  bool grasp_broke = false;   ///< the force or torque limit released the tube
  bool torque_broke = false;  ///< ... and it was the torque limit (suction, rigid fingers)
  /// [rad] largest angle the tube turned in the fingers about the pinch axis (0 for suction and
  /// the rigid grasp)
  double peak_pivot_rad = 0.0;
  double simulated_s = 0.0;  ///< [s] simulated time of the lift and hold
  double wall_s = 0.0;       ///< [s] CPU wall time (not repeatable)
  /// Poses of every pile tube at the end of the hold (lifted ones in the gripper).
  std::vector<Pose> T_world_tube_after;
};

/// Simulates `grasp` on `tubes` (their T_world_tube poses, e.g. a settled truth.json) in
/// `bin`: bodies as physics.h builds them (capsule compounds, PVC mass, params' friction and
/// restitution), the gripper a kinematic body that follows the lift profile, joined to the
/// target at the grasp point: two fingers by a hinge about the pinch axis (horizontal, across
/// the target's local axis) whose friction is PinchTorqueNm(), released when the pull exceeds
/// HoldingForceN(); suction by a fixed constraint released at its force or peel-torque limit.
/// The target is the tube whose surface is nearest the grasp point. Deterministic.
/// Outcomes: missed (no surface within max_surface_distance_m), wrong_tube (the target is not
/// grasp.expected_tube; the lift is still simulated), dropped (the target was not carried
/// up), entangled (carried up, another tube lifted or dragged), success (carried up alone).
/// Throws InputError for invalid tubes, bin, params or a non-finite grasp.
PickResult SimulatePick(const std::vector<TubeTruth>& tubes, const Bin& bin,
                        const PhysicsParams& physics, const Grasp& grasp,
                        const PickParams& params = {});

/// The grasp the entanglement truth uses for tube `index`: two fingers from straight above
/// onto the top surface at the centreline point nearest its centre of mass.
Grasp TopGrasp(const std::vector<TubeTruth>& tubes, int index);

/// [m] surfaces closer than this touch (settled contacts sit within Bullet's margins).
constexpr double kTouchTolerance_m = 0.001;

/// Runs one lift test per tube (SimulatePick with TopGrasp: two fingers, the grasp model of
/// `params`) and the contact geometry of every pair.
EntanglementTruth ComputeEntanglement(const std::vector<TubeTruth>& tubes, const Bin& bin,
                                      const PhysicsParams& physics, const PickParams& params = {});

}  // namespace tangle
