#pragma once
// Why a settled pile creeps when it is restarted (docs/physics.md, "The restart creep"): a
// bench instrument that watches SettleTubes' world without changing the pile.
#include <cstdint>
#include <vector>

#include "tangle/sim/physics.h"

namespace tangle {

/// What a pile woken in the world that settled it keeps of its contact state.
enum class RestartContacts {
  kKept,              ///< manifold points and their impulses (Bullet's warm start)
  kImpulsesCleared,   ///< the points, with their accumulated impulses set to zero
  kManifoldsCleared,  ///< nothing: contacts are found again, as in a new world (HoldPile)
};

struct RestartDiagnosis {
  /// What SettleTubes returns for the same inputs, bit for bit apart from wall_time_s (the
  /// hooks only read the settling world).
  SettleResult settle;
  /// Over the last deactivation time before Bullet put the pile to sleep (0.5 s, every island
  /// below the sleeping thresholds all along; the last 0.5 s before the time limit if it never
  /// slept): fastest body's linear [m/s] and angular [rad/s] speed, and each tube's
  /// farthest-node motion [m].
  double window_max_speed_m_s = 0.0;
  double window_max_angular_rad_s = 0.0;
  std::vector<double> window_node_motion_m;
  /// Each tube's farthest-node motion [m] after the sleeping pile was woken in place with zero
  /// velocity (contacts as `contacts` said) and stepped hold_s; whether it slept again.
  std::vector<double> woken_node_motion_m;
  bool asleep_after_hold = false;
};

/// Settles as SettleTubes(tubes, bin, params, seed) does, then wakes the pile in its own world
/// and holds it hold_s. Throws what SettleTubes throws, and InputError for a negative or
/// non-finite hold_s.
RestartDiagnosis DiagnoseRestart(const std::vector<TubeGeometry>& tubes, const Bin& bin,
                                 const PhysicsParams& params, std::uint64_t seed,
                                 RestartContacts contacts, double hold_s);

}  // namespace tangle
