#pragma once
// Whether a candidate join of two cylinder ends can be one tube, from the two ends' geometry
// alone (the organized pipeline's test beyond the paper's distance, angle, length and
// visibility constraints; JoinTubes calls it as its JoinTest).
//
// A bent conduit between two straight pieces turns in one plane per bend: its two legs' axis
// lines meet where the bend's tangents cross. Two tubes crossing in a pile, one over the other,
// have axis lines that pass each other at about a tube diameter (touching tubes: 2 radii), so
// the distance between the two end axes ("skew") tells a bend from a crossing where the
// angles alone cannot (docs/full_bins.md has the measurements).
#include "tangle/perception/tube_joining.h"
#include "tangle/scenes/geometry.h"

namespace tangle {

/// [m] Distance between the axis lines through end point a (direction a_out) and b (b_out):
/// the length of their common perpendicular; for (anti-)parallel lines the distance of b from
/// a's line. 0 for two lines that meet (any planar bend).
double AxisSkew(const Vec3& a, const Vec3& a_out, const Vec3& b, const Vec3& b_out);

struct JoinEvidenceParams {
  /// [m] A pair whose end axes pass each other farther apart than
  /// max(max_skew_m, min(max_skew_cap_m, max_skew_per_gap * gap)) is no candidate: not one planar
  /// bend. One tube radius (the paper's tubes: 12.5 mm): half the 2 radii of two tubes crossing in
  /// contact, and several times the few millimetres that fitted end directions and points err by.
  /// 0 = off.
  double max_skew_m = 0.0125;
  /// [-] A longer hidden gap can hold more than one bend, about different axes (a Leão 2022
  /// chain turns at every 2 cm or more): its axes then pass each other by up to a fraction of
  /// the gap. A fifth: right joins of chains measured up to 0.16 (docs/full_bins.md).
  double max_skew_per_gap = 0.2;
  /// [m] The gap's share of the allowance grows up to this, no further. Two tubes crossing in
  /// contact have their axes two radii (25 mm) apart, and a skew near that is a crossing
  /// whatever the gap; 18 mm: the largest skew of a right join measured (paper bin, full bins,
  /// Leão 2022) is 17.8 mm, wrong joins of full bins reach 35 mm, 16 of 43 of them above 18 mm
  /// (docs/full_bins.md). 0 = no cap.
  double max_skew_cap_m = 0.018;
  /// [m] End pairs closer than this are not tested: points on the centrelines of two tubes
  /// that do not interpenetrate are at least two radii apart, so such a pair is one tube.
  double min_gap_m = 0.025;

  void Validate() const;
};

/// The test of `params` as a JoinTest; empty (no test) when it is off.
JoinTest MakeJoinTest(const JoinEvidenceParams& params);

}  // namespace tangle
