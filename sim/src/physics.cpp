#include "tangle/sim/physics.h"

#include <btBulletDynamicsCommon.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <functional>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include "bullet_common.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/random.h"
#include "tangle/sim/mesh.h"
#include "tangle/sim/physics_diagnostics.h"

namespace tangle {
namespace {

using namespace bullet;  // ToBt/FromBt and the shared contact constants

constexpr double kPi = 3.14159265358979323846;
/// Spawn: tubes keep this clearance [m] from the inner walls and from each other, their
/// long axis tilts at most kMaxSpawnTilt_rad from horizontal, and the lowest of
/// kSpawnCandidates random placements is kept (a compact stack falls for less time).
constexpr double kSpawnWallClearance_m = 0.005;
constexpr double kSpawnGap_m = 0.005;
constexpr double kMaxSpawnTilt_rad = 0.5;
constexpr int kSpawnCandidates = 4;
constexpr int kSpawnOrientationDraws = 200;
constexpr double kSpawnStep_m = 0.005;
/// A body below this [m] has left the bin (fell past the floor outside it).
constexpr double kLostBelow_m = -0.2;
/// A tube is over the rim when its surface reaches this far [m] past a wall's inner face
/// (beyond what an allowed contact penetration explains).
constexpr double kOverRimTolerance_m = 0.002;

std::string Num(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v;
  return s.str();
}

/// Largest capsule extents of `tube` posed by T (nodes +- radius): min and max corner.
Eigen::AlignedBox3d PosedBounds(const TubeGeometry& tube, const Pose& T) {
  Eigen::AlignedBox3d box;
  for (const Vec3& q : tube.nodes) box.extend(T * q);
  box.min().array() -= tube.radius_m;
  box.max().array() += tube.radius_m;
  return box;
}

bool TubesClear(const TubeGeometry& a, const Pose& Ta, const TubeGeometry& b, const Pose& Tb,
                double gap) {
  const double needed = a.radius_m + b.radius_m + gap;
  std::vector<Vec3> na = a.NodesIn(Ta);
  std::vector<Vec3> nb = b.NodesIn(Tb);
  for (const auto& sa : a.segments) {
    for (const auto& sb : b.segments) {
      if (SegmentSegmentDistance(na[sa[0]], na[sa[1]], nb[sb[0]], nb[sb[1]]) < needed) {
        return false;
      }
    }
  }
  return true;
}

Mat3 RotZ(double a) { return Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix(); }
Mat3 RotY(double a) { return Eigen::AngleAxisd(a, Vec3::UnitY()).toRotationMatrix(); }
Mat3 RotX(double a) { return Eigen::AngleAxisd(a, Vec3::UnitX()).toRotationMatrix(); }

/// The Bullet world of one attempt. Members are declared in creation order so they are
/// destroyed in reverse (Bullet's HelloWorld); bodies are removed from the world first.
class World {
 public:
  World(const Bin& bin, const PhysicsParams& params) : params_(params) {
    config_ = std::make_unique<btDefaultCollisionConfiguration>();
    dispatcher_ = std::make_unique<btCollisionDispatcher>(config_.get());
    broadphase_ = std::make_unique<btDbvtBroadphase>();
    solver_ = std::make_unique<btSequentialImpulseConstraintSolver>();
    world_ = std::make_unique<btDiscreteDynamicsWorld>(dispatcher_.get(), broadphase_.get(),
                                                       solver_.get(), config_.get());
    ConfigureWorld(*world_, params_);
    static_bodies_ = AddBinBodies(bin, params_, *world_, parts_);
  }

  ~World() {
    for (auto it = bodies_.rbegin(); it != bodies_.rend(); ++it) world_->removeRigidBody(it->get());
    for (auto it = static_bodies_.rbegin(); it != static_bodies_.rend(); ++it) {
      world_->removeRigidBody(it->get());
    }
  }

  World(const World&) = delete;
  World& operator=(const World&) = delete;

  /// Adds a tube posed by T_world_tube; returns its index.
  int AddTube(const TubeGeometry& tube, const Pose& T_world_tube) {
    Pose T_body_tube;
    auto body = MakeTubeBody(tube, params_, T_world_tube, parts_, &T_body_tube);
    world_->addRigidBody(body.get());
    bodies_.push_back(std::move(body));
    T_body_tube_.push_back(T_body_tube);
    return static_cast<int>(bodies_.size()) - 1;
  }

  void Step() {
    const double dt = 1.0 / params_.rate_hz;
    world_->stepSimulation(static_cast<btScalar>(dt), 1, static_cast<btScalar>(dt));
  }

  int size() const { return static_cast<int>(bodies_.size()); }

  Pose TubePose(int i) const { return FromBt(bodies_[i]->getWorldTransform()) * T_body_tube_[i]; }

  /// Bullet put the body to sleep: its whole island stayed below the sleeping thresholds
  /// (MakeTubeBody) for Bullet's deactivation time, and is frozen until something wakes it.
  bool AtRest(int i) const { return !bodies_[i]->isActive(); }

  bool AllAtRest() const {
    for (int i = 0; i < size(); ++i) {
      if (!AtRest(i)) return false;
    }
    return true;
  }

  double LowestBodyZ() const {
    double z = std::numeric_limits<double>::infinity();
    for (const auto& b : bodies_)
      z = std::min(z, static_cast<double>(b->getWorldTransform().getOrigin().z()));
    return z;
  }

  bool AnyNonFinite() const {
    for (const auto& b : bodies_) {
      const btTransform& t = b->getWorldTransform();
      const btVector3 o = t.getOrigin();
      const btQuaternion q = t.getRotation();
      if (!std::isfinite(o.x()) || !std::isfinite(o.y()) || !std::isfinite(o.z()) ||
          !std::isfinite(q.w()) || !std::isfinite(q.x()) || !std::isfinite(q.y()) ||
          !std::isfinite(q.z())) {
        return true;
      }
    }
    return false;
  }

  /// Fastest body: largest linear [m/s] and angular [rad/s] speed.
  std::pair<double, double> MaxSpeeds() const {
    double v = 0.0, w = 0.0;
    for (const auto& b : bodies_) {
      v = std::max(v, static_cast<double>(b->getLinearVelocity().length()));
      w = std::max(w, static_cast<double>(b->getAngularVelocity().length()));
    }
    return {v, w};
  }

  /// Wakes every tube in place with zero velocity, keeping or dropping the contact state as
  /// `contacts` says (RestartContacts, physics_diagnostics.h).
  void WakeInPlace(RestartContacts contacts) {
    if (contacts == RestartContacts::kImpulsesCleared) {
      for (int m = 0; m < dispatcher_->getNumManifolds(); ++m) {
        btPersistentManifold* manifold = dispatcher_->getManifoldByIndexInternal(m);
        for (int c = 0; c < manifold->getNumContacts(); ++c) {
          btManifoldPoint& cp = manifold->getContactPoint(c);
          cp.m_appliedImpulse = 0.0f;
          cp.m_appliedImpulseLateral1 = 0.0f;
          cp.m_appliedImpulseLateral2 = 0.0f;
        }
      }
    }
    for (auto& b : bodies_) {
      if (contacts == RestartContacts::kManifoldsCleared) {
        world_->getBroadphase()->getOverlappingPairCache()->cleanProxyFromPairs(
            b->getBroadphaseHandle(), dispatcher_.get());
      }
      b->activate(true);
      b->setLinearVelocity(btVector3(0, 0, 0));
      b->setAngularVelocity(btVector3(0, 0, 0));
    }
  }

  /// Deepest contact [m] over all manifolds after a fresh collision pass (0 if none).
  double MaxPenetration() {
    world_->performDiscreteCollisionDetection();
    double deepest = 0.0;
    const int n = dispatcher_->getNumManifolds();
    for (int m = 0; m < n; ++m) {
      const btPersistentManifold* manifold = dispatcher_->getManifoldByIndexInternal(m);
      for (int c = 0; c < manifold->getNumContacts(); ++c) {
        deepest =
            std::max(deepest, -static_cast<double>(manifold->getContactPoint(c).getDistance()));
      }
    }
    return deepest;
  }

 private:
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
};

/// Outcome of stepping until rest.
struct RunOutcome {
  double simulated_s = 0.0;
  bool at_rest = false;
  bool lost = false;  ///< a body fell out of the bin
  bool non_finite = false;
};

/// Steps until every body is at rest or time_limit_s passed; with `fixed_s` >= 0 steps
/// exactly that long instead (at_rest then says whether the pile was at rest at the end).
/// `each`, if set, is called after every step.
RunOutcome RunUntilRest(World& world, const PhysicsParams& params, double fixed_s = -1.0,
                        const std::function<void()>& each = {}) {
  RunOutcome out;
  const double limit_s = fixed_s >= 0.0 ? fixed_s : params.time_limit_s;
  const auto max_steps = static_cast<long>(std::llround(limit_s * params.rate_hz));
  const double dt = 1.0 / params.rate_hz;
  for (long step = 0; step < max_steps; ++step) {
    world.Step();
    if (each) each();
    out.simulated_s += dt;
    if (world.AnyNonFinite()) {
      out.non_finite = true;
      return out;
    }
    if (world.LowestBodyZ() < kLostBelow_m) {
      out.lost = true;
      return out;
    }
    if (fixed_s < 0.0 && world.AllAtRest()) {
      out.at_rest = true;
      return out;
    }
  }
  out.at_rest = world.AllAtRest();
  return out;
}

/// Spawns the tubes `indices` above `base_z` (their lowest surface point), stacked upward.
/// Returns their world poses (indexed like `indices`).
std::vector<Pose> SpawnWave(const std::vector<TubeGeometry>& tubes,
                            const std::vector<MassProperties>& mass,
                            const std::vector<int>& indices, const Bin& bin, double base_z,
                            Rng& rng) {
  const double hx = 0.5 * bin.length_m - kSpawnWallClearance_m;
  const double hy = 0.5 * bin.width_m - kSpawnWallClearance_m;
  std::vector<Pose> placed;
  std::vector<int> placed_tube;
  for (int index : indices) {
    const TubeGeometry& tube = tubes[index];
    Pose best;
    double best_z = std::numeric_limits<double>::infinity();
    for (int candidate = 0; candidate < kSpawnCandidates; ++candidate) {
      // Orientation of the body (principal axes): roll about the long axis, tilt it, yaw.
      Mat3 R_world_body;
      Eigen::AlignedBox3d bounds;
      bool fits = false;
      for (int draw = 0; draw < kSpawnOrientationDraws && !fits; ++draw) {
        const double roll = rng.Uniform(0.0, 2.0 * kPi);
        const double tilt = rng.Uniform(-kMaxSpawnTilt_rad, kMaxSpawnTilt_rad);
        const double yaw = rng.Uniform(0.0, 2.0 * kPi);
        R_world_body = RotZ(yaw) * RotY(tilt) * RotX(roll);
        Pose T = Pose::Identity();
        T.linear() = R_world_body * mass[index].T_tube_body.linear().transpose();
        bounds = PosedBounds(tube, T);
        fits = bounds.sizes().x() <= 2.0 * hx && bounds.sizes().y() <= 2.0 * hy;
      }
      if (!fits) {
        throw InputError("SettleTubes: tube " + std::to_string(index) +
                         " does not fit the bin opening (" + Num(bin.length_m) + " x " +
                         Num(bin.width_m) + " m) in any of " +
                         std::to_string(kSpawnOrientationDraws) + " orientations tried");
      }
      // Position: xy so the bounds stay inside the opening, z from the base upward.
      Pose T_world_tube = Pose::Identity();
      T_world_tube.linear() = R_world_body * mass[index].T_tube_body.linear().transpose();
      const double x = rng.Uniform(-hx - bounds.min().x(), hx - bounds.max().x());
      const double y = rng.Uniform(-hy - bounds.min().y(), hy - bounds.max().y());
      double z = base_z - bounds.min().z();
      for (;; z += kSpawnStep_m) {
        T_world_tube.translation() = Vec3(x, y, z);
        if (z + bounds.min().z() > best_z) break;  // already worse than the best
        bool clear = true;
        const Eigen::AlignedBox3d mine = PosedBounds(tube, T_world_tube);
        for (std::size_t k = 0; k < placed.size() && clear; ++k) {
          const TubeGeometry& other = tubes[placed_tube[k]];
          Eigen::AlignedBox3d theirs = PosedBounds(other, placed[k]);
          theirs.min().array() -= kSpawnGap_m;
          theirs.max().array() += kSpawnGap_m;
          if (!mine.intersects(theirs)) continue;
          clear = TubesClear(tube, T_world_tube, other, placed[k], kSpawnGap_m);
        }
        if (clear) break;
      }
      const double lowest = z + bounds.min().z();
      if (lowest < best_z) {
        best_z = lowest;
        best = T_world_tube;
      }
    }
    placed.push_back(best);
    placed_tube.push_back(index);
  }
  return placed;
}

double TopOfPile(const World& world, const std::vector<TubeGeometry>& tubes,
                 const std::vector<int>& body_tube) {
  double top = -std::numeric_limits<double>::infinity();
  for (int b = 0; b < world.size(); ++b) {
    top = std::max(top, PosedBounds(tubes[body_tube[b]], world.TubePose(b)).max().z());
  }
  return top;
}

bool OverRim(const TubeGeometry& tube, const Pose& T, const Bin& bin) {
  const Eigen::AlignedBox3d box = PosedBounds(tube, T);
  const double hx = 0.5 * bin.length_m + kOverRimTolerance_m;
  const double hy = 0.5 * bin.width_m + kOverRimTolerance_m;
  return box.min().x() < -hx || box.max().x() > hx || box.min().y() < -hy || box.max().y() > hy;
}

/// Checks shared by SettleTubes and Resettle; fills result poses and flags. Returns an empty
/// string when the scene passes, else why it failed.
std::string CheckAndCollect(World& world, const std::vector<TubeGeometry>& tubes,
                            const std::vector<MassProperties>& mass,
                            const std::vector<int>& body_tube, const std::vector<Pose>& start_poses,
                            const Bin& bin, const PhysicsParams& params, SettleResult& result) {
  const std::size_t n = tubes.size();
  result.T_world_tube.assign(n, Pose::Identity());
  result.over_rim.assign(n, false);
  result.max_node_displacement_m.assign(n, 0.0);
  std::string failure;
  for (int b = 0; b < world.size(); ++b) {
    const int i = body_tube[b];
    const Pose T = world.TubePose(b);
    result.T_world_tube[i] = T;
    const Vec3 com = T * mass[i].T_tube_body.translation();
    if (!T.matrix().allFinite()) {
      failure = "tube " + std::to_string(i) + " has a non-finite pose";
      continue;
    }
    if (std::abs(com.x()) > 0.5 * bin.length_m || std::abs(com.y()) > 0.5 * bin.width_m ||
        com.z() < 0.0) {
      if (failure.empty()) {
        failure = "tube " + std::to_string(i) + " fell out of the bin (centre of mass at " +
                  Num(com.x()) + ", " + Num(com.y()) + ", " + Num(com.z()) + " m)";
      }
    }
    result.over_rim[i] = OverRim(tubes[i], T, bin);
    const std::vector<Vec3> now = tubes[i].NodesIn(T);
    const std::vector<Vec3> before = tubes[i].NodesIn(start_poses[i]);
    for (std::size_t k = 0; k < now.size(); ++k) {
      result.max_node_displacement_m[i] =
          std::max(result.max_node_displacement_m[i], (now[k] - before[k]).norm());
    }
  }
  result.report.max_penetration_m = world.MaxPenetration();
  if (failure.empty() && result.report.max_penetration_m > params.max_penetration_m) {
    failure = "contact penetration " + Num(result.report.max_penetration_m * 1000.0) +
              " mm exceeds max_penetration_m " + Num(params.max_penetration_m * 1000.0) + " mm";
  }
  return failure;
}

void ValidateInputs(const std::vector<TubeGeometry>& tubes, const Bin& bin,
                    const PhysicsParams& params, const std::string& fn) {
  bin.Validate(fn + ": bin");
  for (std::size_t i = 0; i < tubes.size(); ++i) {
    tubes[i].Validate(fn + ": tubes[" + std::to_string(i) + "]");
  }
  double radius_m = std::numeric_limits<double>::infinity();
  for (const auto& t : tubes) radius_m = std::min(radius_m, t.radius_m);
  ValidatePhysicsParams(params, fn + ": physics", radius_m);
}

/// Read-only hooks into SettleTubes for DiagnoseRestart: `last_wave_step` after every step of
/// an attempt's last wave, `passed` on the attempt that passed its checks (its world still
/// alive). Bodies are added in tube order, so body i is tube i.
struct SettleProbe {
  std::function<void(const World&)> last_wave_step;
  std::function<void(World&)> passed;
};

/// Resettle and HoldPile: the bodies start at `initial` with zero velocity.
SettleResult RunFromPoses(const std::vector<TubeGeometry>& tubes, const std::vector<Pose>& initial,
                          const Bin& bin, const PhysicsParams& params, double fixed_s,
                          const std::string& fn) {
  ValidateInputs(tubes, bin, params, fn);
  if (initial.size() != tubes.size()) {
    throw InputError(fn + ": initial_T_world_tube has " + std::to_string(initial.size()) +
                     " poses for " + std::to_string(tubes.size()) + " tubes");
  }
  for (std::size_t i = 0; i < tubes.size(); ++i) {
    if (!initial[i].matrix().allFinite()) {
      throw InputError(fn + ": initial_T_world_tube[" + std::to_string(i) + "] is not finite");
    }
  }
  const auto wall_start = std::chrono::steady_clock::now();
  std::vector<MassProperties> mass;
  for (const auto& t : tubes) mass.push_back(ComputeMass(t, params));
  World world(bin, params);
  std::vector<int> body_tube;
  for (std::size_t i = 0; i < tubes.size(); ++i) {
    world.AddTube(tubes[i], initial[i]);
    body_tube.push_back(static_cast<int>(i));
  }
  const RunOutcome outcome = RunUntilRest(world, params, fixed_s);
  SettleResult result;
  std::string failure =
      CheckAndCollect(world, tubes, mass, body_tube, initial, bin, params, result);
  if (outcome.non_finite) failure = "a pose became non-finite";
  if (outcome.lost) failure = "a tube fell out of the bin";
  result.report.simulated_time_s = outcome.simulated_s;
  result.report.settled = outcome.at_rest && failure.empty();
  double moved = 0.0;
  for (double d : result.max_node_displacement_m) moved = std::max(moved, d);
  result.report.note = "resettled: largest node displacement " + Num(moved * 1000.0) + " mm" +
                       (failure.empty() ? "" : "; check failed: " + failure);
  result.report.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return result;
}

SettleResult SettleWithProbe(const std::vector<TubeGeometry>& tubes, const Bin& bin,
                             const PhysicsParams& params, std::uint64_t seed,
                             const SettleProbe* probe) {
  ValidateInputs(tubes, bin, params, "SettleTubes");
  const auto wall_start = std::chrono::steady_clock::now();
  std::vector<MassProperties> mass;
  for (const auto& t : tubes) mass.push_back(ComputeMass(t, params));
  const int n = static_cast<int>(tubes.size());
  const int waves = std::max(1, std::min(params.waves, n));

  SettleResult result;
  std::string notes;
  bool passed = false;
  for (int attempt = 0; attempt <= params.max_retries; ++attempt) {
    Rng rng(SubSeed(seed, kSeedPlacement, static_cast<std::uint64_t>(attempt)));
    World world(bin, params);
    std::vector<int> body_tube;
    std::vector<Pose> start(n, Pose::Identity());
    RunOutcome outcome;
    double simulated = 0.0;
    bool all_rest = true;
    for (int w = 0; w < waves; ++w) {
      std::vector<int> indices;
      for (int i = w * n / waves; i < (w + 1) * n / waves; ++i) indices.push_back(i);
      double base = bin.height_m + params.drop_height_m;
      if (world.size() > 0)
        base = std::max(base, TopOfPile(world, tubes, body_tube) + params.drop_height_m);
      const std::vector<Pose> poses = SpawnWave(tubes, mass, indices, bin, base, rng);
      for (std::size_t k = 0; k < indices.size(); ++k) {
        world.AddTube(tubes[indices[k]], poses[k]);
        body_tube.push_back(indices[k]);
        start[indices[k]] = poses[k];
      }
      std::function<void()> each;
      if (probe && probe->last_wave_step && w == waves - 1) {
        each = [&world, probe] { probe->last_wave_step(world); };
      }
      outcome = RunUntilRest(world, params, -1.0, each);
      simulated += outcome.simulated_s;
      all_rest = all_rest && outcome.at_rest;
      if (outcome.lost || outcome.non_finite) break;
    }
    result = SettleResult{};
    std::string failure;
    if (outcome.non_finite) {
      failure = "a pose became non-finite";
    } else if (outcome.lost) {
      failure = "a tube fell out of the bin";
    }
    const std::string check =
        CheckAndCollect(world, tubes, mass, body_tube, start, bin, params, result);
    if (failure.empty()) failure = check;
    result.report.simulated_time_s = simulated;
    result.report.settled = all_rest && failure.empty();
    result.report.retries = attempt;
    if (failure.empty()) {
      result.report.note = notes;
      passed = true;
      if (probe && probe->passed) probe->passed(world);
      break;
    }
    notes += (notes.empty() ? "" : "; ") + std::string("attempt ") + std::to_string(attempt) +
             " re-dropped: " + failure;
    result.report.note = notes;
  }
  // A pile that never passed its checks (non-finite poses, tubes lost, deep contacts) is no
  // scene: a runtime failure, so that nothing is written.
  if (!passed) {
    throw std::runtime_error("settle failed: none of the " +
                             std::to_string(params.max_retries + 1) + " drops passed the checks (" +
                             notes + ")");
  }
  result.report.wall_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return result;
}

/// Farthest centreline node [m] of each tube between two sets of poses.
std::vector<double> NodeMotion(const std::vector<TubeGeometry>& tubes, const std::vector<Pose>& a,
                               const std::vector<Pose>& b) {
  std::vector<double> motion(tubes.size(), 0.0);
  for (std::size_t i = 0; i < tubes.size(); ++i) {
    const std::vector<Vec3> from = tubes[i].NodesIn(a[i]);
    const std::vector<Vec3> to = tubes[i].NodesIn(b[i]);
    for (std::size_t k = 0; k < from.size(); ++k) {
      motion[i] = std::max(motion[i], (to[k] - from[k]).norm());
    }
  }
  return motion;
}

std::vector<Pose> Poses(const World& world) {
  std::vector<Pose> poses;
  for (int b = 0; b < world.size(); ++b) poses.push_back(world.TubePose(b));
  return poses;
}

}  // namespace

double TubeMass(const TubeGeometry& tube, const PhysicsParams& params) {
  return ComputeMass(tube, params).mass_kg;
}

void ValidatePhysicsParams(const PhysicsParams& p, const std::string& where, double tube_radius_m) {
  p.Validate(where, tube_radius_m);
}

SettleResult SettleTubes(const std::vector<TubeGeometry>& tubes, const Bin& bin,
                         const PhysicsParams& params, std::uint64_t seed) {
  return SettleWithProbe(tubes, bin, params, seed, nullptr);
}

RestartDiagnosis DiagnoseRestart(const std::vector<TubeGeometry>& tubes, const Bin& bin,
                                 const PhysicsParams& params, std::uint64_t seed,
                                 RestartContacts contacts, double hold_s) {
  if (!std::isfinite(hold_s) || hold_s < 0.0) {
    throw InputError("DiagnoseRestart: hold_s must be finite and >= 0, got " + Num(hold_s));
  }
  // The speeds of the last deactivation time's steps before the pile slept, and the poses
  // from before the first of those steps to after the last.
  const auto window = static_cast<std::size_t>(std::llround(kDeactivationTime_s * params.rate_hz));
  std::deque<std::vector<Pose>> poses;
  std::deque<std::pair<double, double>> speeds;
  RestartDiagnosis d;
  SettleProbe probe;
  probe.last_wave_step = [&](const World& world) {
    poses.push_back(Poses(world));
    speeds.push_back(world.MaxSpeeds());
    if (poses.size() > window + 1) poses.pop_front();
    if (speeds.size() > window) speeds.pop_front();
  };
  probe.passed = [&](World& world) {
    for (const auto& [v, w] : speeds) {
      d.window_max_speed_m_s = std::max(d.window_max_speed_m_s, v);
      d.window_max_angular_rad_s = std::max(d.window_max_angular_rad_s, w);
    }
    if (!poses.empty()) d.window_node_motion_m = NodeMotion(tubes, poses.front(), poses.back());
    const std::vector<Pose> before = Poses(world);
    world.WakeInPlace(contacts);
    const RunOutcome held = RunUntilRest(world, params, hold_s);
    d.woken_node_motion_m = NodeMotion(tubes, before, Poses(world));
    d.asleep_after_hold = held.at_rest;
  };
  d.settle = SettleWithProbe(tubes, bin, params, seed, &probe);
  return d;
}

SettleResult Resettle(const std::vector<TubeGeometry>& tubes,
                      const std::vector<Pose>& initial_T_world_tube, const Bin& bin,
                      const PhysicsParams& params) {
  return RunFromPoses(tubes, initial_T_world_tube, bin, params, -1.0, "Resettle");
}

SettleResult HoldPile(const std::vector<TubeGeometry>& tubes, const std::vector<Pose>& T_world_tube,
                      const Bin& bin, const PhysicsParams& params, double duration_s) {
  if (!std::isfinite(duration_s) || duration_s < 0.0) {
    throw InputError("HoldPile: duration_s must be finite and >= 0, got " + Num(duration_s));
  }
  return RunFromPoses(tubes, T_world_tube, bin, params, duration_s, "HoldPile");
}

ResettleReport SummarizeMotion(const std::vector<double>& node_motion_m) {
  ResettleReport report;
  report.node_motion_m = node_motion_m;
  if (node_motion_m.empty()) return report;
  std::vector<double> sorted = node_motion_m;
  std::sort(sorted.begin(), sorted.end());
  const auto quantile = [&sorted](double q) {
    const double at = q * static_cast<double>(sorted.size() - 1);
    const auto lo = static_cast<std::size_t>(std::floor(at));
    const std::size_t hi = std::min(lo + 1, sorted.size() - 1);
    return sorted[lo] + (at - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
  };
  report.median_m = quantile(0.5);
  report.p90_m = quantile(0.9);
  report.max_m = sorted.back();
  return report;
}

}  // namespace tangle
