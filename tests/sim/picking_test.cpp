#include "tangle/sim/picking.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "tangle/scenes/error.h"
#include "tangle/sim/physics.h"
#include "tangle/sim/tube_generator.h"

namespace tangle {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kGravity_m_s2 = 9.81;
/// The lift's peak vertical force on a lone tube is its weight plus the ramp's acceleration
/// (0.2 m/s over 0.1 s: +20 %) plus solver jitter; more than +60 % would mean the tube drags
/// something or the profile jerks.
constexpr double kLoneForceOverWeightMax = 1.6;
constexpr double kLoneForceOverWeightMin = 0.9;
/// [rad] a tube held at its centre comes up level: the weight's lever is the few millimetres
/// between the grasp and the centre of mass, far below the pads' friction torque (2°).
constexpr double kLevelPivotMax_rad = 0.035;

std::vector<TubeTruth> Settled(int count, std::uint64_t seed, Bin* bin) {
  TubeSpec spec;
  spec.count = count;
  const std::vector<TubeGeometry> tubes = GenerateTubes(spec, seed);
  const SettleResult settled = SettleTubes(tubes, *bin, PhysicsParams{}, seed);
  std::vector<TubeTruth> out;
  for (int i = 0; i < count; ++i) {
    TubeTruth t;
    t.id = i;
    t.geometry = tubes[i];
    t.T_world_tube = settled.T_world_tube[i];
    out.push_back(t);
  }
  return out;
}

/// A straight 0.5 m bar along x at height z, and a U-shaped tube (plane y-z, arc of centreline
/// radius 0.03 m around the bar's axis, legs 0.1 m straight down) hung over it at x = 0.1:
/// the U's arc clears the bar by 5 mm, so it drops onto the bar and hangs there.
std::vector<TubeTruth> HookedPair(double z) {
  const double r = 0.0125;
  TubeTruth bar;
  bar.id = 0;
  bar.geometry.radius_m = r;
  bar.geometry.nodes = {Vec3(-0.25, 0, 0), Vec3(0.25, 0, 0)};
  bar.geometry.segments = {{0, 1}};
  bar.T_world_tube.translation() = Vec3(0, 0, z);
  TubeTruth hook;
  hook.id = 1;
  hook.geometry.radius_m = r;
  const double arc_r = 0.03, leg = 0.10;
  const int arc_segments = 16;
  hook.geometry.nodes.push_back(Vec3(0, arc_r, -leg));
  for (int k = 0; k <= arc_segments; ++k) {
    const double phi = kPi * k / arc_segments;
    hook.geometry.nodes.push_back(Vec3(0, arc_r * std::cos(phi), arc_r * std::sin(phi)));
  }
  hook.geometry.nodes.push_back(Vec3(0, -arc_r, -leg));
  for (int k = 0; k + 1 < static_cast<int>(hook.geometry.nodes.size()); ++k) {
    hook.geometry.segments.push_back({k, k + 1});
  }
  hook.T_world_tube.translation() = Vec3(0.1, 0, z);
  return {bar, hook};
}

bool Contains(const std::vector<int>& v, int x) {
  return std::find(v.begin(), v.end(), x) != v.end();
}

TEST(Picking, LoneTubeIsPickedAlone) {
  Bin bin;
  const std::vector<TubeTruth> pile = Settled(1, 7, &bin);
  const Grasp grasp = TopGrasp(pile, 0);
  const PickResult r = SimulatePick(pile, bin, PhysicsParams{}, grasp);
  EXPECT_EQ(r.outcome, PickOutcome::kSuccess) << PickOutcomeName(r.outcome);
  EXPECT_EQ(r.target, 0);
  EXPECT_EQ(r.lifted, std::vector<int>{0});
  EXPECT_TRUE(r.dragged.empty());
  EXPECT_FALSE(r.grasp_broke);
  // Held near its centre of mass the tube loads the grasp with little torque and hardly turns
  // in the fingers (kLevelPivotMax_rad).
  EXPECT_LT(r.peak_torque_n_m, 0.5 * PickParams{}.PinchTorqueNm());
  EXPECT_LT(r.peak_pivot_rad, kLevelPivotMax_rad);
  const double weight = TubeMass(pile[0].geometry, PhysicsParams{}) * kGravity_m_s2;
  EXPECT_NEAR(r.target_weight_n, weight, 1e-3 * weight);
  EXPECT_GE(r.peak_vertical_force_n, kLoneForceOverWeightMin * weight);
  EXPECT_LE(r.peak_vertical_force_n, kLoneForceOverWeightMax * weight);
  // Lifted by the lift height (0.3 m) within a centimetre of sag and swing.
  const double rise =
      (r.T_world_tube_after[0].translation() - pile[0].T_world_tube.translation()).z();
  EXPECT_NEAR(rise, PickParams{}.lift_height_m, 0.01);
  const PickParams p;
  EXPECT_NEAR(r.simulated_s, p.lift_ramp_s + p.lift_height_m / p.lift_speed_m_s + p.hold_s, 0.01);
}

TEST(Picking, HookedTubesLiftTogether) {
  // Held at the bar's centre, the hook 10 cm away loads the fingers with less than their
  // friction torque, so the bar comes up level and the hook stays on it (held farther out the
  // bar would tilt and the hook slide off its end).
  const std::vector<TubeTruth> pile = HookedPair(0.15);
  Grasp grasp;
  grasp.point_world = Vec3(0.0, 0, 0.15 + 0.0125);
  grasp.expected_tube = 0;
  const PickResult r = SimulatePick(pile, Bin{}, PhysicsParams{}, grasp);
  EXPECT_EQ(r.outcome, PickOutcome::kEntangled) << PickOutcomeName(r.outcome);
  EXPECT_EQ(r.target, 0);
  EXPECT_TRUE(Contains(r.lifted, 0));
  EXPECT_TRUE(Contains(r.lifted, 1));
  // The grasp carries both tubes: the force exceeds the bar's own weight by the hook's.
  const double bar_weight = TubeMass(pile[0].geometry, PhysicsParams{}) * kGravity_m_s2;
  const double hook_weight = TubeMass(pile[1].geometry, PhysicsParams{}) * kGravity_m_s2;
  EXPECT_GE(r.peak_vertical_force_n, 0.9 * (bar_weight + hook_weight));
}

TEST(Picking, GraspOnTheOtherTubeIsWrongTube) {
  const std::vector<TubeTruth> pile = HookedPair(0.15);
  Grasp grasp;
  grasp.point_world = Vec3(-0.1, 0, 0.15 + 0.0125);
  grasp.expected_tube = 1;
  EXPECT_EQ(SimulatePick(pile, Bin{}, PhysicsParams{}, grasp).outcome, PickOutcome::kWrongTube);
}

TEST(Picking, GraspInTheAirIsMissed) {
  Bin bin;
  const std::vector<TubeTruth> pile = Settled(1, 7, &bin);
  Grasp grasp = TopGrasp(pile, 0);
  grasp.point_world.z() += 0.1;
  const PickResult r = SimulatePick(pile, bin, PhysicsParams{}, grasp);
  EXPECT_EQ(r.outcome, PickOutcome::kMissed);
  EXPECT_EQ(r.target, -1);
  EXPECT_TRUE(r.lifted.empty());
  // Just inside the 5 mm tolerance it is a grasp.
  grasp.point_world.z() -= 0.1 - 0.004;
  EXPECT_EQ(SimulatePick(pile, bin, PhysicsParams{}, grasp).outcome, PickOutcome::kSuccess);
}

TEST(Picking, WeakGraspDropsTheTube) {
  Bin bin;
  const std::vector<TubeTruth> pile = Settled(1, 7, &bin);
  PickParams params;
  const double weight = TubeMass(pile[0].geometry, PhysicsParams{}) * kGravity_m_s2;
  params.grip_force_n = 0.5 * weight / (2.0 * params.finger_friction);  // holds half its weight
  ASSERT_NEAR(params.HoldingForceN(), 0.5 * weight, 1e-9);
  const PickResult r = SimulatePick(pile, bin, PhysicsParams{}, TopGrasp(pile, 0), params);
  EXPECT_EQ(r.outcome, PickOutcome::kDropped);
  EXPECT_TRUE(r.grasp_broke);
  EXPECT_FALSE(r.torque_broke);  // the force limit let go, not the torque limit
  EXPECT_TRUE(r.lifted.empty());
}

/// A straight 0.5 m bar lying on the floor along x, and a two-finger grasp on its top
/// `offset_m` from its centre.
std::vector<TubeTruth> BarOnTheFloor(Grasp* grasp, double offset_m) {
  const double r = 0.0125;
  std::vector<TubeTruth> pile(1);
  pile[0].geometry.radius_m = r;
  pile[0].geometry.nodes = {Vec3(-0.25, 0, 0), Vec3(0.25, 0, 0)};
  pile[0].geometry.segments = {{0, 1}};
  pile[0].T_world_tube.translation() = Vec3(0, 0, r);
  grasp->point_world = Vec3(offset_m, 0, 2 * r);
  grasp->expected_tube = 0;
  return pile;
}

TEST(Picking, ATubeHeldOffCentrePivotsInTheFingersAndIsLifted) {
  // Held 15 cm from its centre the bar's weight (0.76 N) loads the grasp with 0.11 N m, more
  // than the pads' 0.10 N m friction torque: the rigid grasp twists out and drops it; the
  // fingers let it turn about the pinch axis until the torque falls to the friction (about
  // 29° from level), and it comes up hanging: its centre still rises by more than half the
  // lift (at most 15 cm below the fingers, 30 cm lift).
  constexpr double kOffset_m = 0.15;
  Grasp grasp;
  const std::vector<TubeTruth> pile = BarOnTheFloor(&grasp, kOffset_m);
  PickParams rigid;
  rigid.two_finger_pivots = false;
  const double weight = TubeMass(pile[0].geometry, PhysicsParams{}) * kGravity_m_s2;
  ASSERT_GT(weight * kOffset_m, rigid.PinchTorqueNm());
  const PickResult old = SimulatePick(pile, Bin{}, PhysicsParams{}, grasp, rigid);
  EXPECT_EQ(old.outcome, PickOutcome::kDropped) << PickOutcomeName(old.outcome);
  EXPECT_TRUE(old.torque_broke);

  const PickResult r = SimulatePick(pile, Bin{}, PhysicsParams{}, grasp);
  EXPECT_EQ(r.outcome, PickOutcome::kSuccess) << PickOutcomeName(r.outcome);
  EXPECT_FALSE(r.grasp_broke);
  EXPECT_EQ(r.lifted, std::vector<int>{0});
  // It turned: by 15° at least (the static angle is acos(0.10 / 0.11) = 29°, less the
  // pads' friction holding it back while its far end still drags on the floor), by less
  // than hanging straight down.
  EXPECT_GT(r.peak_pivot_rad, 15.0 * kPi / 180.0);
  EXPECT_LT(r.peak_pivot_rad, 0.5 * kPi);
  // About the pinch axis, which is horizontal and across the bar: the bar's axis stays in
  // its vertical plane (y = 0) and its far end hangs below the fingers.
  const Vec3 axis = r.T_world_tube_after[0].linear() * Vec3::UnitX();
  EXPECT_LT(std::abs(axis.y()), 0.01);
  EXPECT_GT(std::abs(axis.z()), std::sin(15.0 * kPi / 180.0));
}

TEST(Picking, ASuctionCupHeldOffCentrePeelsOff) {
  // The cup has no hinge: the same 0.11 N m is beyond its 0.095 N m peel torque.
  Grasp grasp;
  const std::vector<TubeTruth> pile = BarOnTheFloor(&grasp, 0.15);
  grasp.gripper = GripperType::kSuction;
  const PickResult r = SimulatePick(pile, Bin{}, PhysicsParams{}, grasp);
  EXPECT_EQ(r.outcome, PickOutcome::kDropped) << PickOutcomeName(r.outcome);
  EXPECT_TRUE(r.torque_broke);
  EXPECT_EQ(r.peak_pivot_rad, 0.0);
}

TEST(Picking, TheSlowStartLiftsTheFirstCentimetresSlowlyAndStillPicksALoneTube) {
  Bin bin;
  const std::vector<TubeTruth> pile = Settled(1, 7, &bin);
  PickParams slow;
  slow.motion = LiftMotion::kSlowStart;
  const PickResult r = SimulatePick(pile, bin, PhysicsParams{}, TopGrasp(pile, 0), slow);
  EXPECT_EQ(r.outcome, PickOutcome::kSuccess) << PickOutcomeName(r.outcome);
  EXPECT_EQ(r.lifted, std::vector<int>{0});
  const double rise =
      (r.T_world_tube_after[0].translation() - pile[0].T_world_tube.translation()).z();
  EXPECT_NEAR(rise, slow.lift_height_m, 0.01);
  // Time of the profile: the slow stretch and the rest at their speeds, plus what each change
  // of speed at the ramp's acceleration a = v / ramp costs over moving at the new speed
  // throughout: dv^2 / (2 a v_new) speeding up, v / (2 a) stopping at the top.
  const double a = slow.lift_speed_m_s / slow.lift_ramp_s;
  const double v0 = slow.slow_lift_speed_m_s, v = slow.lift_speed_m_s;
  const double expected_s = slow.slow_lift_height_m / v0 +
                            (slow.lift_height_m - slow.slow_lift_height_m) / v + v0 / (2.0 * a) +
                            (v - v0) * (v - v0) / (2.0 * a * v) + v / (2.0 * a) + slow.hold_s;
  // The last step ends at or after the hold's end: one step of 1/240 s.
  constexpr double kProfileStepsTolerance_s = 1.0 / 240.0;
  EXPECT_NEAR(r.simulated_s, expected_s, kProfileStepsTolerance_s);
  EXPECT_EQ(ParseLiftMotion("slow_start"), LiftMotion::kSlowStart);
  EXPECT_STREQ(LiftMotionName(LiftMotion::kStraight), "straight");
}

TEST(Picking, Deterministic) {
  Bin bin;
  const std::vector<TubeTruth> pile = Settled(5, 11, &bin);
  const PickResult a = SimulatePick(pile, bin, PhysicsParams{}, TopGrasp(pile, 2));
  const PickResult b = SimulatePick(pile, bin, PhysicsParams{}, TopGrasp(pile, 2));
  EXPECT_EQ(a.outcome, b.outcome);
  EXPECT_EQ(a.peak_vertical_force_n, b.peak_vertical_force_n);
  EXPECT_EQ(a.peak_pivot_rad, b.peak_pivot_rad);
  for (std::size_t i = 0; i < pile.size(); ++i) {
    EXPECT_TRUE(a.T_world_tube_after[i].matrix() == b.T_world_tube_after[i].matrix());
  }
}

TEST(Picking, ANeighbourThatFallsIsDisturbedNotEntangled) {
  // The target lies on the floor; a second bar starts 6 cm above the floor beside it and
  // drops while the target is lifted: it moves far more than 2 cm but is never raised.
  const double r = 0.0125;
  std::vector<TubeTruth> pile(2);
  for (int k = 0; k < 2; ++k) {
    pile[k].id = k;
    pile[k].geometry.radius_m = r;
    pile[k].geometry.nodes = {Vec3(-0.2, 0, 0), Vec3(0.2, 0, 0)};
    pile[k].geometry.segments = {{0, 1}};
  }
  pile[0].T_world_tube.translation() = Vec3(0, -0.08, r);
  pile[1].T_world_tube.translation() = Vec3(0, 0.08, r + 0.06);
  Grasp grasp;
  grasp.point_world = Vec3(0, -0.08, 2 * r);
  grasp.expected_tube = 0;
  const PickResult p = SimulatePick(pile, Bin{}, PhysicsParams{}, grasp);
  EXPECT_EQ(p.outcome, PickOutcome::kSuccess) << PickOutcomeName(p.outcome);
  EXPECT_EQ(p.lifted, std::vector<int>{0});
  EXPECT_TRUE(p.dragged.empty());
  EXPECT_EQ(p.disturbed, std::vector<int>{1});
}

TEST(Picking, EntanglementTruthOfTheHookedPair) {
  const std::vector<TubeTruth> pile = HookedPair(0.15);
  const EntanglementTruth e = ComputeEntanglement(pile, Bin{}, PhysicsParams{});
  ASSERT_EQ(e.free_to_lift.size(), 2u);
  EXPECT_FALSE(e.free_to_lift[0]);
  EXPECT_EQ(e.moved_by_lift[0], std::vector<int>{1});
  ASSERT_EQ(e.pairs.size(), 1u);
  EXPECT_TRUE(e.pairs[0].interlocked);
  EXPECT_FALSE(e.pairs[0].touching);  // 5 mm apart before the hook drops
}

TEST(Picking, EntanglementTruthOfALoneTube) {
  Bin bin;
  const std::vector<TubeTruth> pile = Settled(1, 7, &bin);
  const EntanglementTruth e = ComputeEntanglement(pile, bin, PhysicsParams{});
  EXPECT_EQ(e.free_to_lift, std::vector<bool>{true});
  EXPECT_TRUE(e.pairs.empty());
}

TEST(Picking, BadInputs) {
  EXPECT_THROW(ParseGripperType("vacuum"), InputError);
  EXPECT_EQ(ParseGripperType("suction"), GripperType::kSuction);
  PickParams p;
  p.lift_speed_m_s = 0.0;
  EXPECT_THROW(p.Validate(), InputError);
  p = PickParams{};
  p.grip_force_n = -1.0;
  EXPECT_THROW(p.Validate(), InputError);
  EXPECT_THROW(ParseLiftMotion("fast"), InputError);
  p = PickParams{};
  p.slow_lift_speed_m_s = 2.0 * p.lift_speed_m_s;  // a slow start faster than the lift
  EXPECT_THROW(p.Validate(), InputError);
  p = PickParams{};
  p.slow_lift_height_m = 2.0 * p.lift_height_m;
  EXPECT_THROW(p.Validate(), InputError);
  Grasp g;
  g.point_world.x() = std::nan("");
  EXPECT_THROW(SimulatePick(HookedPair(0.15), Bin{}, PhysicsParams{}, g), InputError);
}

}  // namespace
}  // namespace tangle
