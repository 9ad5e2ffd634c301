// Field checks of the vocabulary types. Each message names the field (JSON pointer style,
// prefixed by `where`) and the offending value.
#include <cmath>
#include <sstream>

#include "tangle/scenes/bin.h"
#include "tangle/scenes/capture.h"
#include "tangle/scenes/cloud.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/scene_spec.h"
#include "tangle/scenes/sensor.h"

namespace tangle {
namespace {

[[noreturn]] void Fail(const std::string& where, const std::string& field, double value,
                       const std::string& expected) {
  std::ostringstream os;
  os << where << "/" << field << ": " << expected << ", got " << value;
  throw InputError(os.str());
}

void Positive(const std::string& where, const std::string& field, double v) {
  if (!std::isfinite(v) || v <= 0.0) Fail(where, field, v, "expected a finite value > 0");
}
void NonNegative(const std::string& where, const std::string& field, double v) {
  if (!std::isfinite(v) || v < 0.0) Fail(where, field, v, "expected a finite value >= 0");
}
void Probability(const std::string& where, const std::string& field, double v) {
  if (!std::isfinite(v) || v < 0.0 || v > 1.0) Fail(where, field, v, "expected a value in [0, 1]");
}
void Angle(const std::string& where, const std::string& field, double v) {
  if (!std::isfinite(v) || v < 0.0 || v >= M_PI) {
    Fail(where, field, v, "expected an angle in [0, pi) rad, i.e. [0°, 180°)");
  }
}

}  // namespace

void Bin::Validate(const std::string& where) const {
  Positive(where, "length_m", length_m);
  Positive(where, "width_m", width_m);
  Positive(where, "height_m", height_m);
  Positive(where, "wall_thickness_m", wall_thickness_m);
  Positive(where, "floor_thickness_m", floor_thickness_m);
}

void CameraIntrinsics::Validate(const std::string& where) const {
  constexpr int kMaxResolution = 16384;
  if (width < 1 || width > kMaxResolution) {
    Fail(where, "width", width, "expected a resolution in [1, 16384] px");
  }
  if (height < 1 || height > kMaxResolution) {
    Fail(where, "height", height, "expected a resolution in [1, 16384] px");
  }
  Positive(where, "fx", fx);
  Positive(where, "fy", fy);
  for (auto [name, v] : {std::pair{"cx", cx}, {"cy", cy}, {"k1", k1}, {"k2", k2}, {"p1", p1},
                         {"p2", p2}, {"k3", k3}}) {
    if (!std::isfinite(v)) Fail(where, name, v, "expected a finite value");
  }
}

void NoiseParams::Validate(const std::string& where) const {
  Positive(where, "sigma_ref_m", sigma_ref_m);
  Positive(where, "z_ref_m", z_ref_m);
  Positive(where, "sigma_cap_m", sigma_cap_m);
  if (!std::isfinite(grazing_start_rad) || grazing_start_rad < 0.0 ||
      grazing_start_rad > M_PI / 2) {
    Fail(where, "grazing_start_rad", grazing_start_rad, "expected an angle in [0, pi/2] rad");
  }
  if (!std::isfinite(grazing_end_rad) || grazing_end_rad <= grazing_start_rad ||
      grazing_end_rad > M_PI / 2) {
    Fail(where, "grazing_end_rad", grazing_end_rad,
         "expected an angle in (grazing_start_rad, pi/2] rad");
  }
  Positive(where, "flying_jump_m", flying_jump_m);
  Probability(where, "flying_probability", flying_probability);
  Probability(where, "outlier_rate", outlier_rate);
  NonNegative(where, "outlier_range_m", outlier_range_m);
  NonNegative(where, "quantization_m", quantization_m);
}

void SensorSpec::Validate(const std::string& where) const {
  intrinsics.Validate(where + "/intrinsics");
  if (!T_world_camera.matrix().allFinite()) {
    throw InputError(where + "/T_world_camera: must be finite");
  }
  const Mat3 R = T_world_camera.linear();
  if (!((R.transpose() * R - Mat3::Identity()).norm() < 1e-6) || !(R.determinant() > 0.0)) {
    throw InputError(where + "/T_world_camera: rotation part is not a proper rotation");
  }
  if (!T_camera_projector.matrix().allFinite()) {
    throw InputError(where + "/T_camera_projector: must be finite");
  }
  Positive(where, "min_range_m", min_range_m);
  if (!std::isfinite(max_range_m) || max_range_m <= min_range_m) {
    Fail(where, "max_range_m", max_range_m, "expected a finite value > min_range_m");
  }
  noise.Validate(where + "/noise");
}

void SceneSpec::Validate(const std::string& where) const {
  bin.Validate(where + "/bin");
  const std::string t = where + "/tubes";
  if (tubes.count < 1 || tubes.count > 1000) {
    Fail(t, "count", tubes.count, "expected a tube count in [1, 1000]");
  }
  if (tubes.generator != "chain" && tubes.generator != "bent" && tubes.generator != "tree" &&
      tubes.generator != "mesh") {
    throw InputError(t + "/generator: expected one of chain, bent, tree, mesh, got \"" +
                     tubes.generator + "\"");
  }
  Positive(t, "radius_m", tubes.radius_m);
  Positive(t, "length_m", tubes.length_m);
  if (tubes.length_m <= 2.0 * tubes.radius_m) {
    Fail(t, "length_m", tubes.length_m, "expected a length greater than the diameter");
  }
  const auto& c = tubes.chain;
  const std::string ct = t + "/chain";
  if (c.min_segments < 1) Fail(ct, "min_segments", c.min_segments, "expected >= 1");
  if (c.max_segments < c.min_segments) {
    Fail(ct, "max_segments", c.max_segments, "expected >= min_segments");
  }
  Positive(ct, "min_segment_length_m", c.min_segment_length_m);
  if (tubes.generator == "chain" && c.min_segment_length_m * c.max_segments > tubes.length_m) {
    std::ostringstream os;
    os << ct << "/min_segment_length_m: " << c.min_segment_length_m << " m x max_segments "
       << c.max_segments << " exceeds the tube length " << tubes.length_m << " m";
    throw InputError(os.str());
  }
  Angle(ct, "min_bend_rad", c.min_bend_rad);
  Angle(ct, "max_bend_rad", c.max_bend_rad);
  if (c.max_bend_rad < c.min_bend_rad) {
    Fail(ct, "max_bend_rad", c.max_bend_rad, "expected >= min_bend_rad");
  }
  const auto& b = tubes.bent;
  const std::string bt = t + "/bent";
  if (b.min_bends < 0) Fail(bt, "min_bends", b.min_bends, "expected >= 0");
  if (b.max_bends < b.min_bends) Fail(bt, "max_bends", b.max_bends, "expected >= min_bends");
  Angle(bt, "min_bend_rad", b.min_bend_rad);
  Angle(bt, "max_bend_rad", b.max_bend_rad);
  if (b.max_bend_rad < b.min_bend_rad) {
    Fail(bt, "max_bend_rad", b.max_bend_rad, "expected >= min_bend_rad");
  }
  Positive(bt, "bend_radius_m", b.bend_radius_m);
  Positive(bt, "min_run_length_m", b.min_run_length_m);
  Positive(bt, "max_chord_error_m", b.max_chord_error_m);
  const auto& tr = tubes.tree;
  const std::string tt = t + "/tree";
  if (tr.branches < 0) Fail(tt, "branches", tr.branches, "expected >= 0");
  Positive(tt, "branch_length_m", tr.branch_length_m);
  Positive(tt, "min_segment_length_m", tr.min_segment_length_m);
  Angle(tt, "min_bend_rad", tr.min_bend_rad);
  Angle(tt, "max_bend_rad", tr.max_bend_rad);
  Angle(tt, "min_branch_angle_rad", tr.min_branch_angle_rad);
  Angle(tt, "max_branch_angle_rad", tr.max_branch_angle_rad);
  if (tubes.generator == "mesh" && tubes.mesh.path.empty()) {
    throw InputError(t + "/mesh/path: the mesh generator needs a glTF file path");
  }
  const auto& p = physics;
  const std::string pt = where + "/physics";
  Positive(pt, "density_kg_m3", p.density_kg_m3);
  Positive(pt, "wall_thickness_m", p.wall_thickness_m);
  if (p.wall_thickness_m > tubes.radius_m) {
    Fail(pt, "wall_thickness_m", p.wall_thickness_m, "expected <= the tube radius");
  }
  NonNegative(pt, "friction", p.friction);
  Probability(pt, "restitution", p.restitution);
  if (!std::isfinite(p.rate_hz) || p.rate_hz < 60.0 || p.rate_hz > 10000.0) {
    Fail(pt, "rate_hz", p.rate_hz, "expected a step rate in [60, 10000] Hz");
  }
  Positive(pt, "time_limit_s", p.time_limit_s);
  Positive(pt, "settle_linear_m_s", p.settle_linear_m_s);
  Positive(pt, "settle_angular_rad_s", p.settle_angular_rad_s);
  Positive(pt, "max_penetration_m", p.max_penetration_m);
  if (p.max_retries < 0) Fail(pt, "max_retries", p.max_retries, "expected >= 0");
  if (p.waves < 1) Fail(pt, "waves", p.waves, "expected >= 1");
  NonNegative(pt, "drop_height_m", p.drop_height_m);
  const std::string st = where + "/sensor";
  if (sensor.preset.empty()) throw InputError(st + "/preset: must name a sensor preset");
  if (!sensor.position_m.allFinite()) throw InputError(st + "/position_m: must be finite");
  if (!sensor.look_at_m.allFinite()) throw InputError(st + "/look_at_m: must be finite");
  if (!((sensor.position_m - sensor.look_at_m).norm() > 1e-6)) {
    throw InputError(st + "/look_at_m: must differ from position_m");
  }
}

void Capture::Resize(int w, int h) {
  width = w;
  height = h;
  const std::size_t n = size();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  points.assign(n, Vec3f(nan, nan, nan));
  depth_m.assign(n, 0.0f);
  depth_exact_m.assign(n, 0.0f);
  labels.assign(n, kLabelNothing);
  gray.assign(n, 0);
}

std::size_t Cloud::CountFinite() const {
  std::size_t n = 0;
  for (const auto& p : points) n += p.allFinite() ? 1 : 0;
  return n;
}

}  // namespace tangle
