#pragma once
// The analytic scene and organized parameters shared by the perception tests: half the Zivid
// One Plus L's resolution (960 x 600, f = 1365 px) with half the grid stride, so the grid
// spacing is the full-size one.
#include <cstdint>

#include "support/analytic_cloud.h"
#include "tangle/perception/organized_params.h"

namespace tangle::test {

inline AnalyticScene HalfZividScene(std::uint64_t seed) {
  AnalyticScene scene;
  scene.intrinsics.width = 960;
  scene.intrinsics.height = 600;
  scene.intrinsics.fx = scene.intrinsics.fy = 1365.0;
  scene.intrinsics.cx = 479.5;
  scene.intrinsics.cy = 299.5;
  scene.seed = seed;
  return scene;
}

/// Stride 2 on the half-size image = stride 4 on the full-size one.
inline OrganizedParams HalfParams() {
  OrganizedParams p;
  p.grid.stride_px = 2;
  return p;
}

}  // namespace tangle::test
