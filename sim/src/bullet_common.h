#pragma once
// What the settling world (physics.cpp) and the pick world (picking.cpp) share: the
// conversions between tangle's Eigen types and Bullet's, and the contact and bin constants.
// One definition, so a settled pile rebuilt for a pick rests under the same contact model.
// Private to sim/src: Bullet headers never reach a public header.
#include <btBulletDynamicsCommon.h>

#include <Eigen/Geometry>

#include "tangle/scenes/geometry.h"

namespace tangle::bullet {

constexpr double kGravity_m_s2 = 9.81;
/// Capsules roll without end on a flat floor; a little rolling resistance and angular
/// damping (real PVC on PVC or plastic) bring them to rest. Dimensionless.
constexpr btScalar kRollingFriction = 0.002f;
constexpr btScalar kAngularDamping = 0.05f;
/// Box margin [m]: Bullet's default 4 cm would round the rim edges by 4 cm.
constexpr btScalar kBoxMargin_m = 0.001f;
/// Static boxes are thickened outward to this [m] so fast tubes cannot tunnel through a
/// 1 cm wall; the inner faces stay where the bin says.
constexpr double kMinPhysicsThickness_m = 0.10;

inline btVector3 ToBt(const Vec3& v) {
  return btVector3(static_cast<btScalar>(v.x()), static_cast<btScalar>(v.y()),
                   static_cast<btScalar>(v.z()));
}
inline Vec3 FromBt(const btVector3& v) { return Vec3(v.x(), v.y(), v.z()); }

inline btTransform ToBt(const Pose& T) {
  const Eigen::Quaterniond q(T.linear());
  return btTransform(btQuaternion(static_cast<btScalar>(q.x()), static_cast<btScalar>(q.y()),
                                  static_cast<btScalar>(q.z()), static_cast<btScalar>(q.w())),
                     ToBt(Vec3(T.translation())));
}

inline Pose FromBt(const btTransform& t) {
  const btQuaternion q = t.getRotation();
  Pose T = Pose::Identity();
  T.linear() = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized().toRotationMatrix();
  T.translation() = FromBt(t.getOrigin());
  return T;
}

}  // namespace tangle::bullet
