#pragma once
// The field lists of the paper pipeline's parameter structs (params.h), each field with its
// key in the parameter files and its range rule (scenes/json_fields.h). One list drives
// reading, writing and validating, in paper.json and, for the stages organized.json shares
// with it (joining, branches), in organized.json, so neither file can drift from the structs.
#include "tangle/perception/params.h"
#include "tangle/scenes/json_fields.h"

namespace tangle::detail {

constexpr double kPi = 3.14159265358979323846;

template <class V, class F>
void FilterFields(V& v, F& f) {
  using namespace rule;
  v("min_depth_m", f.min_depth_m, Positive{});
  v("max_depth_m", f.max_depth_m, Positive{});
  v("window_floor_depth_m", f.window_floor_depth_m, NonNegative{});
  v("sample_count", f.sample_count, Positive{});
  v("radius_m", f.radius_m, Positive{});
  v("radius_min_neighbors", f.radius_min_neighbors, NonNegative{});
  v("normal_radius_m", f.normal_radius_m, Positive{});
  v("remove_plane", f.remove_plane);
  v("plane_distance_m", f.plane_distance_m, Positive{});
  v("plane_normal_weight", f.plane_normal_weight, Fraction{});
  v("plane_max_iterations", f.plane_max_iterations, Positive{});
  v("plane_probability", f.plane_probability, Probability{});
  v("plane_min_inliers", f.plane_min_inliers, Positive{});
  v("plane_min_spread_m", f.plane_min_spread_m, NonNegative{});
  v("plane_max_behind_fraction", f.plane_max_behind_fraction, Probability{});
  v("plane_max_tilted_fraction", f.plane_max_tilted_fraction, Probability{});
  v("sample2_count", f.sample2_count, Positive{});
  v("radius2_m", f.radius2_m, Positive{});
  v("radius2_min_neighbors", f.radius2_min_neighbors, NonNegative{});
  v("sor_k", f.sor_k, Positive{});
  v("sor_std_mult", f.sor_std_mult, NonNegative{});
}

template <class V, class S>
void SegmentationFields(V& v, S& s) {
  using namespace rule;
  v("neighbors", s.neighbors, Positive{});
  v.Degrees("smoothness_deg", s.smoothness_rad, AngleIn{1e-6, kPi / 2, false, false, "(0°, 90°]"});
  v("curvature_threshold", s.curvature_threshold, Positive{});
  v("min_cluster_size", s.min_cluster_size, Positive{});
  v("max_cluster_size", s.max_cluster_size);
}

template <class V, class F>
void FittingFields(V& v, F& f) {
  using namespace rule;
  v("min_points", f.min_points, AtLeast{3});
  v("min_inliers", f.min_inliers, AtLeast{2});
  v("max_iterations", f.max_iterations, Positive{});
  v("probability", f.probability, Probability{});
  v("radius_min_m", f.radius_min_m, Positive{});
  v("radius_max_m", f.radius_max_m, Positive{});
  v("distance_m", f.distance_m, Positive{});
  v("normal_weight", f.normal_weight, Fraction{});
  v("clear_radius_m", f.clear_radius_m, Positive{});
  v("clear_extension_m", f.clear_extension_m, NonNegative{});
  v("optimize", f.optimize);
}

/// The joining fields of paper.json (the paper's constraints, §3.2).
template <class V, class J>
void JoiningFields(V& v, J& j) {
  using namespace rule;
  v("max_distance_m", j.max_distance_m, NonNegative{});
  v.Degrees("max_angle_deg", j.max_angle_rad, AngleIn{0.0, 2 * kPi, false, false, "[0°, 360°]"});
  v("angle_weight_m_per_deg", j.angle_weight_m_per_deg, NonNegative{});
  v("close_distance_m", j.close_distance_m, NonNegative{});
  v("max_tube_length_m", j.max_tube_length_m, Positive{});
  v("visibility", j.visibility);
  v("visibility_radius_m", j.visibility_radius_m, Positive{});
}

/// The joining constraints beyond the paper's (off in paper.json), which organized.json sets.
template <class V, class J>
void JoiningLimitFields(V& v, J& j) {
  using namespace rule;
  v.Degrees("max_inflection_deg", j.max_inflection_rad,
            AngleIn{0.0, kPi, false, false, "[0°, 180°]"});
  v("inflection_weight_m_per_deg", j.inflection_weight_m_per_deg, NonNegative{});
  v("max_behind_fraction", j.max_behind_fraction, Fraction{});
  v("behind_tolerance_m", j.behind_tolerance_m, Positive{});
  v("no_join_cost_m", j.no_join_cost_m, NonNegative{});
}

/// The "branches" section of both files.
template <class V, class B>
void BranchFields(V& v, B& b) {
  using namespace rule;
  v("enabled", b.enabled);
  v("max_reach_m", b.max_reach_m, NonNegative{});
  v("max_offset_m", b.max_offset_m, NonNegative{});
  v.Degrees("min_angle_deg", b.min_angle_rad, AngleIn{0.0, kPi / 2, false, false, "[0°, 90°]"});
  v("min_end_clearance_m", b.min_end_clearance_m, NonNegative{});
  v("max_tree_length_m", b.max_tree_length_m, Positive{});
  v("max_branch_length_m", b.max_branch_length_m, Positive{});
  v("node_snap_m", b.node_snap_m, NonNegative{});
  v("joint", b.joint);
  v("branch_cost_m", b.branch_cost_m, NonNegative{});
  v("chain_first_m", b.chain_first_m, NonNegative{});
}

}  // namespace tangle::detail
