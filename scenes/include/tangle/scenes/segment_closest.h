#pragma once
// The closest points of two segments, as parameters along them (defined in geometry.cpp beside
// SegmentSegmentDistance, which uses it).
#include "tangle/scenes/geometry.h"

namespace tangle {

/// Parameters s, t in [0, 1] of the closest points a0 + s (a1 - a0) and b0 + t (b1 - b0) of
/// segments [a0, a1] and [b0, b1] (degenerate segments allowed).
void SegmentClosestParams(const Vec3& a0, const Vec3& a1, const Vec3& b0, const Vec3& b1, double* s,
                          double* t);

}  // namespace tangle
