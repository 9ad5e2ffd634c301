#include "tangle/perception/organized_params.h"

#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "param_fields.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/json_reader.h"

namespace tangle {

namespace {

using Json = nlohmann::ordered_json;
constexpr int kFormatVersion = 1;
using detail::kPi;
using detail::Num;
using detail::Validator;

template <class V, class G>
void GridFields(V& v, G& g) {
  using namespace detail::rule;
  v("stride_px", g.stride_px, NonNegative{});
  v("target_spacing_m", g.target_spacing_m, Positive{});
  v("min_depth_m", g.min_depth_m, Positive{});
  v("max_depth_m", g.max_depth_m);
  v("block_average", g.block_average);
  v("block_gate_m", g.block_gate_m, Positive{});
  v("normal_half_window", g.normal_half_window, Positive{});
  v("neighbor_distance_m", g.neighbor_distance_m, Positive{});
  v("min_neighbors", g.min_neighbors, NonNegative{});
}

template <class V, class F>
void FloorFields(V& v, F& f) {
  using namespace detail::rule;
  v("remove_floor", f.remove_floor);
  v("sample_count", f.sample_count, Positive{});
  v("max_iterations", f.max_iterations, Positive{});
  v("probability", f.probability, Probability{});
  v("ransac_distance_m", f.ransac_distance_m, Positive{});
  v("remove_distance_m", f.remove_distance_m, Positive{});
  v("min_inlier_fraction", f.min_inlier_fraction, Probability{});
  v("flat_radius_m", f.flat_radius_m, Positive{});
  v("flat_tolerance_m", f.flat_tolerance_m, Positive{});
  v("max_behind_fraction", f.max_behind_fraction, Probability{});
}

// Angles strictly between 0° and 90° (a region's smoothness, a normal's deviation).
constexpr detail::rule::AngleIn kBelowRightAngle{0.0, kPi / 2, true, true, "(0°, 90°)"};

template <class V, class G>
void GrowingFields(V& v, G& g) {
  using namespace detail::rule;
  v.Degrees("smoothness_deg", g.smoothness_rad, kBelowRightAngle);
  v("max_step_factor", g.max_step_factor, Positive{});
  v("curvature_threshold", g.curvature_threshold, Positive{});
  v("min_cells", g.min_cells, Positive{});
}

template <class V, class F>
void FitFields(V& v, F& f) {
  using namespace detail::rule;
  v("radius_m", f.radius_m);
  v("refine_radius", f.refine_radius);
  v("radius_min_m", f.radius_min_m, Positive{});
  v("radius_max_m", f.radius_max_m);
  v("distance_m", f.distance_m, Positive{});
  v.Degrees("normal_angle_deg", f.normal_angle_rad, kBelowRightAngle);
  v("max_iterations", f.max_iterations, Positive{});
  v("probability", f.probability, Probability{});
  v("min_inliers", f.min_inliers, Positive{});
  v("min_points", f.min_points, Positive{});
  v("max_gap_m", f.max_gap_m, Positive{});
  v.Degrees("min_arc_deg", f.min_arc_rad, AngleIn{0.0, kPi, false, true, "[0°, 180°)"});
  v.Degrees("sliver_arc_deg", f.sliver_arc_rad, AngleIn{0.0, kPi, false, true, "[0°, 180°)"});
  v("sliver_length_m", f.sliver_length_m, NonNegative{});
  v("reject_end_caps", f.reject_end_caps);
  v("clear_radius_m", f.clear_radius_m, Positive{});
  v("clear_extension_m", f.clear_extension_m, NonNegative{});
  v("refine_iterations", f.refine_iterations, NonNegative{});
  v("end_offset_m", f.end_offset_m, NonNegative{});
  v("end_bin_m", f.end_bin_m, Positive{});
}

/// The paper's joining fields and limits, then the organized pipeline's own.
template <class V, class J>
void OrganizedJoiningFields(V& v, J& j) {
  using namespace detail::rule;
  detail::JoiningFields(v, j.paper);
  detail::JoiningLimitFields(v, j.paper);
  v("missing_pixels_cover", j.missing_pixels_cover);
  v("absorb_fragments", j.absorb_fragments);
  v("max_skew_m", j.evidence.max_skew_m, NonNegative{});
  v("max_skew_per_gap", j.evidence.max_skew_per_gap, NonNegative{});
  v("skew_min_gap_m", j.evidence.min_gap_m, NonNegative{});
  v("max_skew_cap_m", j.evidence.max_skew_cap_m, NonNegative{});
  v("bridge_max_gap_m", j.bridge_max_gap_m, NonNegative{});
  v("bridge_min_gap_m", j.bridge_min_gap_m, NonNegative{});
  v("bridge_piece_m", j.bridge_piece_m, Positive{});
  v("bridge_straight_max_gap_m", j.bridge_straight_max_gap_m, NonNegative{});
  v("bridge_straight_offset_m", j.bridge_straight_offset_m, NonNegative{});
}

template <class V, class P>
void PointFields(V& v, P& p) {
  using namespace detail::rule;
  v("distance_m", p.distance_m, Positive{});
  v("extension_m", p.extension_m, NonNegative{});
}

template <class V, class P>
void OrganizedFields(V& v, P& p) {
  v("seed", p.seed);
  v("threads", p.threads);
  v.Child("grid", [&](auto& c) { GridFields(c, p.grid); });
  v.Child("floor", [&](auto& c) { FloorFields(c, p.floor); });
  v.Child("growing", [&](auto& c) { GrowingFields(c, p.growing); });
  v.Child("fitting", [&](auto& c) { FitFields(c, p.fitting); });
  v.Child("joining", [&](auto& c) { OrganizedJoiningFields(c, p.joining); });
  v.Child("branches", [&](auto& c) { detail::BranchFields(c, p.branches); });
  v.Child("points", [&](auto& c) { PointFields(c, p.points); });
}

}  // namespace

void OrganizedGridParams::Validate() const {
  Validator v{detail::Checks("/grid")};
  GridFields(v, *this);
  if (!(max_depth_m > min_depth_m)) {
    v.checks.Fail("max_depth_m", "a value > min_depth_m = " + Num(min_depth_m), max_depth_m);
  }
  const int window = (2 * normal_half_window + 1) * (2 * normal_half_window + 1) - 1;
  if (min_neighbors > window) {
    v.checks.Fail("min_neighbors", "at most the " + std::to_string(window) + " cells of the window",
                  std::to_string(min_neighbors));
  }
}

void OrganizedFloorParams::Validate() const {
  Validator v{detail::Checks("/floor")};
  FloorFields(v, *this);
}

void OrganizedGrowingParams::Validate() const {
  Validator v{detail::Checks("/growing")};
  GrowingFields(v, *this);
}

void OrganizedFitParams::Validate() const {
  Validator v{detail::Checks("/fitting")};
  FitFields(v, *this);
  if (!(radius_max_m >= radius_min_m)) {
    v.checks.Fail("radius_max_m", "a value >= radius_min_m = " + Num(radius_min_m), radius_max_m);
  }
  if (!(radius_m >= radius_min_m && radius_m <= radius_max_m)) {
    v.checks.Fail("radius_m", "a value in [radius_min_m, radius_max_m]", radius_m);
  }
}

void OrganizedJoiningParams::Validate() const {
  Validator v{detail::Checks("/joining")};
  OrganizedJoiningFields(v, *this);
}

void OrganizedPointParams::Validate() const {
  Validator v{detail::Checks("/points")};
  PointFields(v, *this);
}

void OrganizedParams::Validate() const {
  detail::Checks("").NonNegative("threads", threads);
  grid.Validate();
  floor.Validate();
  growing.Validate();
  fitting.Validate();
  joining.Validate();
  branches.Validate();
  points.Validate();
  fallback.Validate();
}

OrganizedParams OrganizedParamsFromJsonText(const std::string& text,
                                            const std::string& source_name) {
  const detail::Json root = detail::ParseJson(text, source_name);
  OrganizedParams p;
  detail::ObjectReader r(root, source_name, "");
  if (const detail::Json* v = r.Raw("format_version")) {
    if (!v->is_number_integer() || v->get<int>() != kFormatVersion) {
      r.Fail("format_version", std::to_string(kFormatVersion), *v);
    }
  }
  if (const detail::Json* v = r.Raw("pipeline")) {
    if (!v->is_string() || v->get<std::string>() != "organized")
      r.Fail("pipeline", "\"organized\"", *v);
  }
  detail::Reader reader{r};
  OrganizedFields(reader, p);
  if (const detail::Json* j = r.Raw("fallback")) {
    if (!j->is_object()) r.Fail("fallback", "an object", *j);
    p.fallback = PaperParamsFromJsonText(j->dump(), source_name + " /fallback");
  }
  r.Finish();
  try {
    p.Validate();
  } catch (const InputError& e) {
    throw InputError(source_name + ": " + e.what());
  }
  return p;
}

OrganizedParams LoadOrganizedParams(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open the parameter file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return OrganizedParamsFromJsonText(ss.str(), path.string());
}

std::string OrganizedParamsToJsonText(const OrganizedParams& p) {
  Json j;
  j["format_version"] = kFormatVersion;
  j["pipeline"] = "organized";
  detail::OrderedWriter writer{j};
  OrganizedFields(writer, p);
  j["fallback"] = Json::parse(PaperParamsToJsonText(p.fallback));
  return j.dump(2) + "\n";
}

}  // namespace tangle
