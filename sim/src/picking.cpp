// Simulated picks in Bullet (picking.h). The world mirrors physics.cpp's settling world
// (capsule compounds, PVC mass, the bin as static boxes) so a pile settled there stays at
// rest here; the gripper is a kinematic body joined to the target by a constraint (two
// fingers: a btHingeConstraint about the pinch axis whose motor, held at zero speed with a
// bounded impulse, is the pads' friction; suction: a btFixedConstraint) whose joint feedback
// gives the grasp force and torque each step.
#include "tangle/sim/picking.h"

#include <btBulletDynamicsCommon.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>
#include <string>

#include "bullet_common.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/segment_closest.h"
#include "tangle/sim/mesh.h"
#include "tangle/sim/physics.h"

namespace tangle {
namespace {

// The contact and bin constants are the settling world's (bullet_common.h), so a settled
// pile does not start moving when it is rebuilt here.
using namespace bullet;  // ToBt/FromBt and the shared contact constants

/// [s] window over which the grasp force and torque are averaged before they are compared
/// with the limits: a friction grip slips under a sustained load, not under a one-step
/// contact impulse (50 ms is about the settling time of a compliant finger pad).
constexpr double kSlipWindow_s = 0.05;
/// Radius [m] of the gripper body's sphere; it collides with nothing, Bullet just needs a shape.
constexpr btScalar kGripperShapeRadius_m = 0.001f;
/// Sampling step [m] along a centreline when looking for a tube's grasp point.
constexpr double kCentrelineStep_m = 0.005;
/// A contact is "on top" when the line between the two closest centreline points is within
/// 45 degrees of vertical (cos 45°); flatter contacts are side by side.
constexpr double kOnTopCos = 0.70710678118654752;

std::string Num(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

/// The pile in a Bullet world, plus the gripper. Members in creation order (destroyed in
/// reverse); bodies leave the world before they are destroyed.
class PickWorld {
 public:
  PickWorld(const std::vector<TubeTruth>& tubes, const Bin& bin, const PhysicsParams& params)
      : params_(params) {
    config_ = std::make_unique<btDefaultCollisionConfiguration>();
    dispatcher_ = std::make_unique<btCollisionDispatcher>(config_.get());
    broadphase_ = std::make_unique<btDbvtBroadphase>();
    solver_ = std::make_unique<btSequentialImpulseConstraintSolver>();
    world_ = std::make_unique<btDiscreteDynamicsWorld>(dispatcher_.get(), broadphase_.get(),
                                                       solver_.get(), config_.get());
    ConfigureWorld(*world_, params_);
    static_bodies_ = AddBinBodies(bin, params_, *world_, parts_);
    for (const TubeTruth& t : tubes) AddTube(t.geometry, t.T_world_tube);
  }

  ~PickWorld() {
    if (constraint_) world_->removeConstraint(constraint_.get());
    if (gripper_) world_->removeRigidBody(gripper_.get());
    for (auto it = bodies_.rbegin(); it != bodies_.rend(); ++it) world_->removeRigidBody(it->get());
  }

  PickWorld(const PickWorld&) = delete;
  PickWorld& operator=(const PickWorld&) = delete;

  /// Joins tube `target` to a kinematic gripper body placed at `T_world_grasp`: by a hinge
  /// about the frame's z axis whose friction torque is `hinge_friction_n_m` when that is > 0,
  /// rigidly otherwise.
  void Attach(int target, const Pose& T_world_grasp, double hinge_friction_n_m) {
    gripper_shape_ = std::make_unique<btSphereShape>(kGripperShapeRadius_m);
    gripper_motion_ = std::make_unique<btDefaultMotionState>(ToBt(T_world_grasp));
    btRigidBody::btRigidBodyConstructionInfo info(0.0f, gripper_motion_.get(),
                                                  gripper_shape_.get());
    gripper_ = std::make_unique<btRigidBody>(info);
    gripper_->setCollisionFlags(gripper_->getCollisionFlags() |
                                btCollisionObject::CF_KINEMATIC_OBJECT |
                                btCollisionObject::CF_NO_CONTACT_RESPONSE);
    gripper_->setActivationState(DISABLE_DEACTIVATION);
    world_->addRigidBody(gripper_.get(), /*group=*/0, /*mask=*/0);  // touches nothing
    btRigidBody& tube = *bodies_[target];
    const btTransform frame_in_tube = tube.getWorldTransform().inverse() * ToBt(T_world_grasp);
    btTransform frame_in_gripper;
    frame_in_gripper.setIdentity();
    if (hinge_friction_n_m > 0.0) {
      auto hinge =
          std::make_unique<btHingeConstraint>(*gripper_, tube, frame_in_gripper, frame_in_tube);
      // A motor held at zero speed whose impulse per step is bounded by torque x dt: static
      // friction up to the pads' torque, sliding at that torque beyond it.
      hinge->enableAngularMotor(true, 0.0f,
                                static_cast<btScalar>(hinge_friction_n_m / params_.rate_hz));
      hinge_ = hinge.get();
      constraint_ = std::move(hinge);
    } else {
      constraint_ =
          std::make_unique<btFixedConstraint>(*gripper_, tube, frame_in_gripper, frame_in_tube);
    }
    constraint_->setJointFeedback(&feedback_);
    constraint_->enableFeedback(true);
    world_->addConstraint(constraint_.get(), /*disableCollisionsBetweenLinkedBodies=*/true);
    grasp_start_ = T_world_grasp;
  }

  /// [rad] the tube's turn in the fingers since the grasp (0 without a hinge).
  double PivotAngle() const { return hinge_ ? std::abs(hinge_->getHingeAngle()) : 0.0; }

  /// Moves the gripper to grasp start + (0, 0, rise) and steps once. Returns the force on the
  /// tube and the torque on the gripper about the grasp point from the last step.
  void Step(double rise_m, Vec3* force_on_tube, Vec3* torque_at_grasp) {
    if (gripper_) {
      Pose T = grasp_start_;
      T.translation().z() += rise_m;
      gripper_motion_->setWorldTransform(ToBt(T));
      feedback_ = btJointFeedback();
    }
    const double dt = 1.0 / params_.rate_hz;
    world_->stepSimulation(static_cast<btScalar>(dt), 1, static_cast<btScalar>(dt));
    if (force_on_tube) *force_on_tube = FromBt(feedback_.m_appliedForceBodyB);
    if (torque_at_grasp) *torque_at_grasp = FromBt(feedback_.m_appliedTorqueBodyA);
  }

  void Release() {
    if (constraint_ && constraint_->isEnabled()) constraint_->setEnabled(false);
  }
  bool Attached() const { return constraint_ && constraint_->isEnabled(); }

  Pose TubePose(int i) const { return FromBt(bodies_[i]->getWorldTransform()) * T_body_tube_[i]; }
  int size() const { return static_cast<int>(bodies_.size()); }
  double Mass(int i) const { return 1.0 / static_cast<double>(bodies_[i]->getInvMass()); }

 private:
  void AddTube(const TubeGeometry& tube, const Pose& T_world_tube) {
    Pose T_body_tube;
    auto body = MakeTubeBody(tube, params_, T_world_tube, parts_, &T_body_tube);
    body->setActivationState(DISABLE_DEACTIVATION);
    world_->addRigidBody(body.get());
    T_body_tube_.push_back(T_body_tube);
    bodies_.push_back(std::move(body));
  }

  PhysicsParams params_;
  std::unique_ptr<btDefaultCollisionConfiguration> config_;
  std::unique_ptr<btCollisionDispatcher> dispatcher_;
  std::unique_ptr<btBroadphaseInterface> broadphase_;
  std::unique_ptr<btSequentialImpulseConstraintSolver> solver_;
  std::unique_ptr<btDiscreteDynamicsWorld> world_;
  BodyParts parts_;
  std::vector<std::unique_ptr<btRigidBody>> static_bodies_;
  std::vector<std::unique_ptr<btRigidBody>> bodies_;
  std::vector<Pose> T_body_tube_;
  std::unique_ptr<btSphereShape> gripper_shape_;
  std::unique_ptr<btDefaultMotionState> gripper_motion_;
  std::unique_ptr<btRigidBody> gripper_;
  std::unique_ptr<btTypedConstraint> constraint_;
  btHingeConstraint* hinge_ = nullptr;  ///< constraint_ when the grasp pivots
  btJointFeedback feedback_;
  Pose grasp_start_ = Pose::Identity();
};

/// Signed distance [m] from a world point to a tube's surface (negative inside).
double SurfaceDistance(const TubeTruth& tube, const Vec3& p_world) {
  return DistanceToCentreline(tube.geometry, tube.T_world_tube.inverse() * p_world) -
         tube.geometry.radius_m;
}

/// Follows every tube but the target through the lift: the largest rise [m] of any of its
/// centreline nodes above where it started, counted only at steps where its centre has not
/// sunk. A tube the target pulls up rises there; a neighbour that rolls aside or collapses into
/// the room the target left does not (its centre sinks, even when one end tips up).
class RiseTracker {
 public:
  RiseTracker(const std::vector<TubeTruth>& tubes, int target)
      : tubes_(tubes), target_(target), rise_(tubes.size(), 0.0) {
    for (const TubeTruth& t : tubes) start_.push_back(t.NodesWorld());
  }

  template <class PoseOf>
  void Observe(PoseOf pose_of) {
    for (int i = 0; i < static_cast<int>(tubes_.size()); ++i) {
      if (i == target_) continue;
      const Pose T = pose_of(i);
      if (T.translation().z() < tubes_[i].T_world_tube.translation().z()) continue;
      const std::vector<Vec3> nodes = tubes_[i].geometry.NodesIn(T);
      for (std::size_t k = 0; k < nodes.size(); ++k) {
        rise_[i] = std::max(rise_[i], nodes[k].z() - start_[i][k].z());
      }
    }
  }

  double MaxRise(int i) const { return rise_[static_cast<std::size_t>(i)]; }

 private:
  const std::vector<TubeTruth>& tubes_;
  int target_;
  std::vector<std::vector<Vec3>> start_;
  std::vector<double> rise_;
};

/// Largest displacement [m] of a tube's centreline nodes between two poses.
double LargestNodeMotion(const TubeTruth& tube, const Pose& T_after) {
  const std::vector<Vec3> before = tube.NodesWorld();
  const std::vector<Vec3> after = tube.geometry.NodesIn(T_after);
  double moved = 0.0;
  for (std::size_t k = 0; k < before.size(); ++k)
    moved = std::max(moved, (after[k] - before[k]).norm());
  return moved;
}

/// Gripper height [m] above its start at time t of the straight lift: accelerate over ramp,
/// cruise, decelerate over ramp, reaching `height` at ramp + height / speed.
double LiftProfile(double t, const PickParams& p) {
  const double v = p.lift_speed_m_s, r = p.lift_ramp_s, h = p.lift_height_m;
  const double total = r + h / v;
  if (t <= 0.0) return 0.0;
  if (t >= total) return h;
  if (r <= 0.0) return v * t;
  const double a = v / r;
  if (t < r) return 0.5 * a * t * t;
  if (t <= total - r) return 0.5 * v * r + v * (t - r);
  const double left = total - t;
  return h - 0.5 * a * left * left;
}

/// The slow start's phases: up to the slow speed, slow until slow_lift_height_m, up to the cruise
/// speed, cruise, stop; every change of speed at the straight lift's acceleration
/// (lift_speed_m_s over lift_ramp_s). Times [s] from the start and heights [m] at their ends.
struct SlowStartPhases {
  double t_slow = 0.0, t_fast = 0.0, t_cruise = 0.0, t_top = 0.0;  ///< end times
  double z_slow = 0.0, z_fast = 0.0;                               ///< heights at t_slow, t_fast
};

SlowStartPhases PhasesOf(const PickParams& p) {
  const double v0 = p.slow_lift_speed_m_s, v = p.lift_speed_m_s, r = p.lift_ramp_s;
  const double t0 = r * v0 / v, t1 = r * (v - v0) / v;  // the two speed-ups
  SlowStartPhases ph;
  ph.z_slow = std::max(p.slow_lift_height_m, 0.5 * v0 * t0);
  ph.t_slow = t0 + (ph.z_slow - 0.5 * v0 * t0) / v0;
  ph.t_fast = ph.t_slow + t1;
  ph.z_fast = ph.z_slow + 0.5 * (v0 + v) * t1;
  ph.t_cruise = ph.t_fast + std::max(0.0, p.lift_height_m - 0.5 * v * r - ph.z_fast) / v;
  ph.t_top = ph.t_cruise + r;
  return ph;
}

/// Gripper height [m] above its start at time t of the slow start (PhasesOf).
double SlowStartProfile(double t, const PickParams& p) {
  const double v0 = p.slow_lift_speed_m_s, v = p.lift_speed_m_s, r = p.lift_ramp_s;
  const SlowStartPhases ph = PhasesOf(p);
  const double t0 = r * v0 / v;
  if (t <= 0.0) return 0.0;
  if (t >= ph.t_top) return p.lift_height_m;
  if (t < t0) return 0.5 * (v / r) * t * t;
  if (t <= ph.t_slow) return 0.5 * v0 * t0 + v0 * (t - t0);
  if (t < ph.t_fast) {
    const double u = t - ph.t_slow;
    return ph.z_slow + v0 * u + 0.5 * (v / r) * u * u;
  }
  if (t <= ph.t_cruise) return ph.z_fast + v * (t - ph.t_fast);
  const double left = ph.t_top - t;
  return p.lift_height_m - 0.5 * (v / r) * left * left;
}

/// Gripper height [m] above its start at every step of the lift and hold (step k at k x dt).
std::vector<double> LiftHeights(const PickParams& p, double rate_hz) {
  const double dt = 1.0 / rate_hz;
  const bool slow = p.motion == LiftMotion::kSlowStart;
  const double lift_s =
      slow ? PhasesOf(p).t_top : p.lift_ramp_s + p.lift_height_m / p.lift_speed_m_s;
  const auto steps = static_cast<long>(std::ceil((lift_s + p.hold_s) * rate_hz));
  std::vector<double> heights;
  for (long k = 1; k <= steps; ++k)
    heights.push_back(slow ? SlowStartProfile(k * dt, p) : LiftProfile(k * dt, p));
  return heights;
}

/// Unit direction [world] of the target's centreline segment nearest a world point.
Vec3 LocalAxis(const TubeTruth& tube, const Vec3& p_world) {
  const std::vector<Vec3> nodes = tube.NodesWorld();
  Vec3 axis = Vec3::UnitX();
  double best = std::numeric_limits<double>::infinity();
  for (const auto& seg : tube.geometry.segments) {
    const Vec3& a = nodes[seg[0]];
    const Vec3 d = nodes[seg[1]] - a;
    const double t = std::clamp((p_world - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
    const double dist = (a + t * d - p_world).norm();
    if (dist < best) {
      best = dist;
      axis = d.normalized();
    }
  }
  return axis;
}

/// The grasp frame at the grasp point: z the pinch axis (the line through both finger pads,
/// across the target's local axis and the approach), y up the approach (against it).
Pose GraspFrame(const TubeTruth& target, const Grasp& grasp) {
  const Vec3 up = -grasp.approach_world.normalized();
  Vec3 pinch = up.cross(LocalAxis(target, grasp.point_world));
  if (pinch.norm() < 1e-6) pinch = up.unitOrthogonal();  // a tube along the approach
  pinch.normalize();
  Pose T = Pose::Identity();
  T.linear().col(2) = pinch;
  T.linear().col(1) = up;
  T.linear().col(0) = up.cross(pinch);
  T.translation() = grasp.point_world;
  return T;
}

/// What holds the tube in the gripper: a force limit [N], a torque limit [N m] (infinite when
/// the tube pivots instead) and the hinge's friction torque [N m] (0: a rigid grasp). Fingers
/// hold by friction only in the plane of their pads: a force along the pinch axis
/// (`pinch_world`) presses one pad harder and is not counted against the limit; suction counts
/// the whole force (pinch_world zero).
struct GraspHold {
  double force_limit_n = 0.0;
  double torque_limit_n_m = 0.0;
  double hinge_friction_n_m = 0.0;
  Vec3 pinch_world = Vec3::Zero();

  double SlipForce(const Vec3& force) const {
    return (force - force.dot(pinch_world) * pinch_world).norm();
  }
};

GraspHold HoldOf(GripperType gripper, const PickParams& p, const Pose& T_world_grasp) {
  GraspHold h;
  if (gripper != GripperType::kSuction) h.pinch_world = T_world_grasp.linear().col(2);
  if (gripper == GripperType::kSuction) {
    h.force_limit_n = p.suction_force_limit_n;
    h.torque_limit_n_m = p.suction_torque_limit_n_m;
  } else if (p.two_finger_pivots) {
    h.force_limit_n = p.HoldingForceN();
    h.torque_limit_n_m = std::numeric_limits<double>::infinity();
    h.hinge_friction_n_m = p.PinchTorqueNm();
  } else {
    h.force_limit_n = p.HoldingForceN();
    h.torque_limit_n_m = p.PinchTorqueNm();
  }
  return h;
}

/// Steps the lift and hold, following every other tube's rise, recording the grasp's peak
/// load (kSlipWindow_s means) and releasing the tube when the load exceeds `hold`'s limits.
void RunLift(PickWorld& world, const PickParams& params, double rate_hz, const GraspHold& hold,
             RiseTracker& rises, PickResult* result) {
  const double dt = 1.0 / rate_hz;
  const std::vector<double> heights = LiftHeights(params, rate_hz);
  const auto steps = static_cast<long>(heights.size());
  // The grasp load is averaged over kSlipWindow_s: a contact impulse of one step (a tube
  // dropping onto the target) would otherwise read as tens of newtons.
  const int window = std::max(1, static_cast<int>(std::lround(kSlipWindow_s * rate_hz)));
  std::vector<Vec3> forces(window, Vec3::Zero()), torques(window, Vec3::Zero());
  Vec3 force_sum = Vec3::Zero(), torque_sum = Vec3::Zero();
  for (long k = 1; k <= steps; ++k) {
    Vec3 force, torque;
    world.Step(heights[static_cast<std::size_t>(k - 1)], &force, &torque);
    rises.Observe([&world](int i) { return world.TubePose(i); });
    if (!world.Attached()) continue;
    result->peak_pivot_rad = std::max(result->peak_pivot_rad, world.PivotAngle());
    const int slot = static_cast<int>(k % window);
    force_sum += force - forces[slot];
    torque_sum += torque - torques[slot];
    forces[slot] = force;
    torques[slot] = torque;
    const long filled = std::min<long>(k, window);
    const Vec3 mean_force = force_sum / static_cast<double>(filled);
    const Vec3 mean_torque = torque_sum / static_cast<double>(filled);
    result->peak_vertical_force_n = std::max(result->peak_vertical_force_n, mean_force.z());
    result->peak_torque_n_m = std::max(result->peak_torque_n_m, mean_torque.norm());
    if (hold.SlipForce(mean_force) > hold.force_limit_n ||
        mean_torque.norm() > hold.torque_limit_n_m) {
      world.Release();
      result->grasp_broke = true;
      result->torque_broke = mean_torque.norm() > hold.torque_limit_n_m;
    }
  }
  result->simulated_s = steps * dt;
}

}  // namespace

GripperType ParseGripperType(const std::string& name, const std::string& where) {
  if (name == "two_finger") return GripperType::kTwoFinger;
  if (name == "suction") return GripperType::kSuction;
  throw InputError(where + ": unknown gripper \"" + name + "\" (known: two_finger, suction)");
}

const char* GripperTypeName(GripperType type) {
  return type == GripperType::kSuction ? "suction" : "two_finger";
}

LiftMotion ParseLiftMotion(const std::string& name, const std::string& where) {
  if (name == "straight") return LiftMotion::kStraight;
  if (name == "slow_start") return LiftMotion::kSlowStart;
  throw InputError(where + ": unknown motion \"" + name + "\" (known: straight, slow_start)");
}

const char* LiftMotionName(LiftMotion motion) {
  return motion == LiftMotion::kSlowStart ? "slow_start" : "straight";
}

const char* PickOutcomeName(PickOutcome outcome) {
  switch (outcome) {
    case PickOutcome::kSuccess:
      return "success";
    case PickOutcome::kEntangled:
      return "entangled";
    case PickOutcome::kDropped:
      return "dropped";
    case PickOutcome::kMissed:
      return "missed";
    case PickOutcome::kWrongTube:
      return "wrong_tube";
  }
  return "missed";
}

void PickParams::Validate(const std::string& where) const {
  auto positive = [&where](double v, const char* field) {
    if (!std::isfinite(v) || v <= 0.0) {
      throw InputError(where + "." + field + ": must be finite and > 0, got " + Num(v));
    }
  };
  positive(lift_height_m, "lift_height_m");
  positive(lift_speed_m_s, "lift_speed_m_s");
  if (!std::isfinite(lift_ramp_s) || lift_ramp_s < 0.0 ||
      lift_speed_m_s * lift_ramp_s > lift_height_m) {
    throw InputError(where + ".lift_ramp_s: must be >= 0 and ramp x speed <= lift height, got " +
                     Num(lift_ramp_s));
  }
  if (!std::isfinite(hold_s) || hold_s < 0.0) {
    throw InputError(where + ".hold_s: must be finite and >= 0, got " + Num(hold_s));
  }
  positive(slow_lift_speed_m_s, "slow_lift_speed_m_s");
  if (slow_lift_speed_m_s > lift_speed_m_s) {
    throw InputError(where + ".slow_lift_speed_m_s: must be <= lift_speed_m_s, got " +
                     Num(slow_lift_speed_m_s));
  }
  // Room above the slow stretch for the speed-up to the cruise speed and the stop at the top.
  const double v0 = slow_lift_speed_m_s, v = lift_speed_m_s;
  const double ramps_m = 0.5 * (v0 + v) * lift_ramp_s * (v - v0) / v + 0.5 * v * lift_ramp_s;
  if (!std::isfinite(slow_lift_height_m) || slow_lift_height_m < 0.0 ||
      slow_lift_height_m + ramps_m > lift_height_m) {
    throw InputError(where +
                     ".slow_lift_height_m: must be >= 0 and leave room for the ramps below "
                     "lift_height_m, got " +
                     Num(slow_lift_height_m));
  }
  positive(max_surface_distance_m, "max_surface_distance_m");
  positive(disturbed_displacement_m, "disturbed_displacement_m");
  positive(grip_force_n, "grip_force_n");
  positive(finger_friction, "finger_friction");
  positive(finger_pad_length_m, "finger_pad_length_m");
  positive(suction_force_limit_n, "suction_force_limit_n");
  positive(suction_torque_limit_n_m, "suction_torque_limit_n_m");
}

PickResult SimulatePick(const std::vector<TubeTruth>& tubes, const Bin& bin,
                        const PhysicsParams& physics, const Grasp& grasp,
                        const PickParams& params) {
  const auto wall_start = std::chrono::steady_clock::now();
  bin.Validate("SimulatePick: bin");
  ValidatePhysicsParams(physics, "SimulatePick: physics");
  params.Validate("SimulatePick: pick");
  for (std::size_t i = 0; i < tubes.size(); ++i) {
    tubes[i].geometry.Validate("SimulatePick: tubes[" + std::to_string(i) + "]");
    if (!tubes[i].T_world_tube.matrix().allFinite()) {
      throw InputError("SimulatePick: tubes[" + std::to_string(i) + "].T_world_tube is not finite");
    }
  }
  if (!grasp.point_world.allFinite() || !grasp.approach_world.allFinite() ||
      grasp.approach_world.norm() < 1e-9) {
    throw InputError("SimulatePick: the grasp point or approach is not finite");
  }
  const int n = static_cast<int>(tubes.size());
  PickResult result;
  result.T_world_tube_after.reserve(tubes.size());
  for (const auto& t : tubes) result.T_world_tube_after.push_back(t.T_world_tube);

  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    const double d = SurfaceDistance(tubes[i], grasp.point_world);
    if (d < best) {
      best = d;
      result.target = i;
    }
  }
  result.surface_distance_m = std::max(0.0, best);
  if (result.target < 0 || best > params.max_surface_distance_m) {
    result.target = -1;
    result.outcome = PickOutcome::kMissed;
    result.wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
    return result;
  }

  PickWorld world(tubes, bin, physics);
  result.target_weight_n = world.Mass(result.target) * kGravity_m_s2;
  const Pose T_world_grasp = GraspFrame(tubes[result.target], grasp);
  const GraspHold hold = HoldOf(grasp.gripper, params, T_world_grasp);
  world.Attach(result.target, T_world_grasp, hold.hinge_friction_n_m);
  RiseTracker rises(tubes, result.target);
  RunLift(world, params, physics.rate_hz, hold, rises, &result);

  for (int i = 0; i < n; ++i) {
    const Pose T = world.TubePose(i);
    result.T_world_tube_after[i] = T;
    const double rise = (T.translation() - tubes[i].T_world_tube.translation()).z();
    if (rise > 0.5 * params.lift_height_m) {
      result.lifted.push_back(i);
      continue;
    }
    if (i == result.target) continue;
    if (rises.MaxRise(i) >= params.disturbed_displacement_m) {
      result.dragged.push_back(i);
    } else if (LargestNodeMotion(tubes[i], T) >= params.disturbed_displacement_m) {
      result.disturbed.push_back(i);
    }
  }
  const bool carried = world.Attached() && std::find(result.lifted.begin(), result.lifted.end(),
                                                     result.target) != result.lifted.end();
  const bool others = result.dragged.size() + result.lifted.size() > (carried ? 1u : 0u);
  if (grasp.expected_tube >= 0 && grasp.expected_tube != result.target) {
    result.outcome = PickOutcome::kWrongTube;
  } else if (!carried) {
    result.outcome = PickOutcome::kDropped;
  } else if (others) {
    result.outcome = PickOutcome::kEntangled;
  } else {
    result.outcome = PickOutcome::kSuccess;
  }
  result.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return result;
}

Grasp TopGrasp(const std::vector<TubeTruth>& tubes, int index) {
  const TubeTruth& tube = tubes.at(static_cast<std::size_t>(index));
  const std::vector<Vec3> nodes = tube.NodesWorld();
  const Vec3 centre = tube.T_world_tube.translation();  // tube frame origin: the centroid
  Vec3 best = nodes.front();
  double best_d = std::numeric_limits<double>::infinity();
  for (const auto& s : tube.geometry.segments) {
    const Vec3& a = nodes[s[0]];
    const Vec3& b = nodes[s[1]];
    const int samples =
        std::max(1, static_cast<int>(std::ceil((b - a).norm() / kCentrelineStep_m)));
    for (int k = 0; k <= samples; ++k) {
      const Vec3 p = a + (b - a) * (static_cast<double>(k) / samples);
      const double d = (p - centre).norm();
      if (d < best_d) {
        best_d = d;
        best = p;
      }
    }
  }
  Grasp g;
  g.point_world = best + Vec3(0.0, 0.0, tube.geometry.radius_m);
  g.approach_world = -Vec3::UnitZ();
  g.gripper = GripperType::kTwoFinger;
  g.expected_tube = index;
  return g;
}

EntanglementTruth ComputeEntanglement(const std::vector<TubeTruth>& tubes, const Bin& bin,
                                      const PhysicsParams& physics, const PickParams& params) {
  const int n = static_cast<int>(tubes.size());
  EntanglementTruth truth;
  truth.free_to_lift.assign(tubes.size(), false);
  truth.moved_by_lift.assign(tubes.size(), {});
  std::vector<std::vector<int>> lifted(tubes.size());
  for (int i = 0; i < n; ++i) {
    const PickResult r = SimulatePick(tubes, bin, physics, TopGrasp(tubes, i), params);
    truth.free_to_lift[i] = r.outcome == PickOutcome::kSuccess;
    for (int j : r.lifted) {
      if (j != i) lifted[i].push_back(j);
    }
    std::vector<int>& moved = truth.moved_by_lift[i];
    moved = lifted[i];
    moved.insert(moved.end(), r.dragged.begin(), r.dragged.end());
    std::sort(moved.begin(), moved.end());
  }
  auto carries = [&lifted](int i, int j) {
    return std::find(lifted[i].begin(), lifted[i].end(), j) != lifted[i].end();
  };
  for (int a = 0; a < n; ++a) {
    const std::vector<Vec3> na = tubes[a].NodesWorld();
    for (int b = a + 1; b < n; ++b) {
      const std::vector<Vec3> nb = tubes[b].NodesWorld();
      double gap = std::numeric_limits<double>::infinity();
      Vec3 ca = Vec3::Zero(), cb = Vec3::Zero();
      for (const auto& sa : tubes[a].geometry.segments) {
        for (const auto& sb : tubes[b].geometry.segments) {
          double s = 0.0, t = 0.0;
          SegmentClosestParams(na[sa[0]], na[sa[1]], nb[sb[0]], nb[sb[1]], &s, &t);
          const Vec3 pa = na[sa[0]] + s * (na[sa[1]] - na[sa[0]]);
          const Vec3 pb = nb[sb[0]] + t * (nb[sb[1]] - nb[sb[0]]);
          const double d =
              (pb - pa).norm() - tubes[a].geometry.radius_m - tubes[b].geometry.radius_m;
          if (d < gap) {
            gap = d;
            ca = pa;
            cb = pb;
          }
        }
      }
      TubePairTruth pair;
      pair.a = a;
      pair.b = b;
      pair.touching = gap <= kTouchTolerance_m;
      pair.interlocked = carries(a, b) || carries(b, a);
      if (!pair.touching && !pair.interlocked) continue;
      const Vec3 d = cb - ca;
      if (pair.touching && d.norm() > 0.0 && std::abs(d.z()) >= kOnTopCos * d.norm()) {
        pair.on_top_of = d.z() > 0.0 ? b : a;
      }
      truth.pairs.push_back(pair);
    }
  }
  return truth;
}

}  // namespace tangle
