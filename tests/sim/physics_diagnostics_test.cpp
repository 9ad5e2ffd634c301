#include "tangle/sim/physics_diagnostics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "tangle/scenes/error.h"
#include "tangle/sim/tube_generator.h"

namespace tangle {
namespace {

/// Bullet's deactivation time (bullet_common.h) and one step of 1/240 s: the window the
/// diagnosis watches is one step longer than the time every island stayed below the
/// sleeping thresholds.
constexpr double kDeactivationTime_s = 0.5;
constexpr double kStep_s = 1.0 / 240.0;

double Diameter(const TubeGeometry& tube) {
  double d = 0.0;
  for (const Vec3& a : tube.nodes) {
    for (const Vec3& b : tube.nodes) d = std::max(d, (a - b).norm());
  }
  return d;
}

TEST(PhysicsDiagnostics, WatchingTheSettleLeavesThePileAsSettleTubesMakesIt) {
  SceneSpec spec;
  spec.tubes.count = 6;
  const auto tubes = GenerateTubes(spec.tubes, 4);
  const SettleResult plain = SettleTubes(tubes, spec.bin, spec.physics, 4);
  for (const RestartContacts c : {RestartContacts::kKept, RestartContacts::kImpulsesCleared,
                                  RestartContacts::kManifoldsCleared}) {
    const RestartDiagnosis d = DiagnoseRestart(tubes, spec.bin, spec.physics, 4, c, 0.5);
    ASSERT_EQ(d.settle.T_world_tube.size(), tubes.size());
    for (std::size_t i = 0; i < tubes.size(); ++i) {
      EXPECT_EQ(d.settle.T_world_tube[i].matrix(), plain.T_world_tube[i].matrix()) << "tube " << i;
    }
    EXPECT_EQ(d.settle.report.simulated_time_s, plain.report.simulated_time_s);
    EXPECT_EQ(d.settle.report.settled, plain.report.settled);
    EXPECT_EQ(d.settle.report.retries, plain.report.retries);
    EXPECT_EQ(d.woken_node_motion_m.size(), tubes.size());
    for (double m : d.woken_node_motion_m) EXPECT_TRUE(std::isfinite(m));
  }
}

TEST(PhysicsDiagnostics, LastHalfSecondStaysBelowTheSleepingThresholds) {
  // Bullet puts an island to sleep once every body in it stayed below both thresholds for
  // the deactivation time, so no body in the window may be faster, and no node may travel
  // farther than the fastest allowed body would carry it: linear speed plus angular speed
  // times the tube's diameter (a bound on any node's distance from the centre of mass).
  SceneSpec spec;
  spec.tubes.count = 6;
  const auto tubes = GenerateTubes(spec.tubes, 4);
  const RestartDiagnosis d =
      DiagnoseRestart(tubes, spec.bin, spec.physics, 4, RestartContacts::kKept, 0.0);
  ASSERT_TRUE(d.settle.report.settled) << d.settle.report.note;
  EXPECT_LE(d.window_max_speed_m_s, spec.physics.settle_linear_m_s);
  EXPECT_LE(d.window_max_angular_rad_s, spec.physics.settle_angular_rad_s);
  ASSERT_EQ(d.window_node_motion_m.size(), tubes.size());
  for (std::size_t i = 0; i < tubes.size(); ++i) {
    const double bound =
        (spec.physics.settle_linear_m_s + spec.physics.settle_angular_rad_s * Diameter(tubes[i])) *
        (kDeactivationTime_s + kStep_s);
    EXPECT_LE(d.window_node_motion_m[i], bound) << "tube " << i;
  }
  // A zero hold steps nothing: the woken pile is where it slept.
  for (double m : d.woken_node_motion_m) EXPECT_EQ(m, 0.0);
}

TEST(PhysicsDiagnostics, RejectsANegativeOrNonFiniteHold) {
  SceneSpec spec;
  spec.tubes.count = 1;
  const auto tubes = GenerateTubes(spec.tubes, 1);
  for (const double hold : {-1.0, std::numeric_limits<double>::quiet_NaN()}) {
    EXPECT_THROW(DiagnoseRestart(tubes, spec.bin, spec.physics, 1, RestartContacts::kKept, hold),
                 InputError);
  }
}

}  // namespace
}  // namespace tangle
