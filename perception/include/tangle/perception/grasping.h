#pragma once
// Grasp candidates on perceived tubes and their ranking. Candidates sit on the
// visible straight stretches (the fitted cylinders) and are checked for clearance against the
// measured cloud, seen as a height map along the cell's "up" direction: the sensor looks from
// above, so the highest measured point over each small cell is what a gripper coming from
// above can hit. Everything is in the cloud's frame (the camera frame for sensor clouds);
// `up` is the world's up direction in that frame (known in a calibrated cell).
#include <cstdint>
#include <string>
#include <vector>

#include "tangle/perception/bin_model.h"
#include "tangle/perception/tubes.h"
#include "tangle/scenes/cloud.h"

namespace tangle {

enum class GraspKind { kTwoFinger, kSuction };

/// Gripper geometry, SI units.
struct GripperParams {
  GraspKind kind = GraspKind::kTwoFinger;
  /// Two fingers: inner distance of the open fingers [m] (a 25 mm tube with 12.5 mm to
  /// spare on each side), finger cross-section [m] across and along the tube.
  double opening_m = 0.05;
  double finger_thickness_m = 0.01;
  double finger_width_m = 0.02;
  /// The fingers reach this far below the tube's axis [m] to cage it (a quarter radius).
  double finger_below_axis_m = 0.003;
  /// Largest angle [rad] between the approach and straight down (30°).
  double approach_cone_rad = 0.5236;
  /// Suction cup diameter [m] (must not exceed the tube's diameter to seal on it).
  double suction_diameter_m = 0.02;
};

struct GraspParams {
  GripperParams gripper;
  double sample_step_m = 0.01;    ///< [m] spacing of candidates along a cylinder
  double height_cell_m = 0.0025;  ///< [m] side of a height-map cell
  /// [m] a measured surface this much above the finger tips (or the cup) collides: 10 sigma
  /// of the Zivid's depth noise at 0.85 m (0.15 mm) plus the cell's slope on a tube flank.
  double clearance_tolerance_m = 0.002;
  double bin_length_m = 0.005;  ///< [m] axial bins for visibility along a cylinder
  int min_points_per_bin = 5;   ///< a bin with fewer tube points is not visible
  /// [m] beyond each end of a perceived tube the chain is probed this far for a surface above
  /// it (the tube continuing under another one).
  double end_probe_m = 0.03;
  /// [m] slide_out holds a covered tube this far from its centre, away from the cover: a 50 cm
  /// PVC tube's own weight (0.76 N) then loads the fingers with 0.076 N m, less than the 0.10 N m
  /// they hold before it turns (sim/picking.h PinchTorqueNm), so it turns only while the cover
  /// weighs on its far side.
  double slide_out_shift_m = 0.10;

  void Validate(const std::string& where = "grasp") const;
};

struct GraspCandidate {
  int tube = -1;                 ///< index into PerceptionResult::tubes
  int cylinder = -1;             ///< index into that tube's cylinders
  Vec3 point = Vec3::Zero();     ///< [m] on the tube's top surface
  Vec3 approach = Vec3::Zero();  ///< unit, the gripper's motion toward the point
  Vec3 axis = Vec3::Zero();      ///< unit tube axis at the point
  double height_m = 0.0;         ///< [m] up . point
  /// [m] length of the contiguous visible, uncovered run of the cylinder holding the point.
  double free_stretch_m = 0.0;
  /// Fraction of the tube's chain (with its gaps and end probes) that has a surface above it.
  double tube_occlusion = 0.0;
  /// [m] the mean of the tube's covered chain samples (where something lies on it or where it
  /// runs under something); zero when tube_occlusion is 0.
  Vec3 cover_centre = Vec3::Zero();
  /// How many other perceived tubes lie over this one somewhere: the depth order at their
  /// crossings (TubesOver). A tube nothing lies on comes up without lifting another.
  int tubes_over = 0;
};

struct GraspSummary {
  int samples = 0;       ///< positions tried
  int outside_cone = 0;  ///< rejected: tube too steep for the approach cone
  int not_visible = 0;   ///< rejected: too few tube points under the gripper
  int collision = 0;     ///< rejected: fingers or cup would hit measured points
  int too_narrow = 0;    ///< rejected: tube wider than the opening or narrower than the cup
};

/// Candidates of every perceived tube, in tube then cylinder then position order. `up` need
/// not be normalized. With `bin` (the cell's bin in the cloud's frame), measured points on or
/// beyond its walls are no cover: a tube lying against a wall is not occluded by the wall (its
/// end probe would otherwise run into it); they still count for the fingers' clearance. Throws
/// InputError for invalid params, an invalid bin or a zero `up`.
std::vector<GraspCandidate> GraspCandidates(const Cloud& cloud, const PerceptionResult& perceived,
                                            const Vec3& up, const GraspParams& params,
                                            GraspSummary* summary = nullptr,
                                            const BinModel* bin = nullptr);

/// Which perceived tube lies over which: `[a][b]` is 1 when tube a crosses over tube b at some
/// pair of their cylinders. Two tubes cross where their fitted axes, seen along `up`, pass
/// within the sum of their radii; the one whose axis is higher there by more than the lower
/// one's radius lies over the other (tubes side by side, at one height, do not). `up` need not
/// be normalized; zero `up` throws InputError.
std::vector<std::vector<char>> TubesLyingOver(const PerceptionResult& perceived, const Vec3& up);

/// Per perceived tube: how many other perceived tubes cross over it (TubesLyingOver's column
/// sums).
std::vector<int> TubesOver(const PerceptionResult& perceived, const Vec3& up);

enum class GraspPolicy {
  kHighest,
  kLeastOccluded,
  kLongestFreeStretch,
  kRandom,
  kOracle,
  kCentred,
  kSlideOut
};

/// "highest" | "least_occluded" | "longest_free_stretch" | "random" | "oracle" | "centred" |
/// "slide_out";
/// InputError naming `where` and the value otherwise.
GraspPolicy ParseGraspPolicy(const std::string& name, const std::string& where = "--policy");
const char* GraspPolicyName(GraspPolicy policy);
std::vector<std::string> GraspPolicyNames();

/// Per candidate: [m] distance from its point to its tube's centre (the length-weighted mean
/// of the tube's cylinder centres), the lever arm of the tube's weight about the grasp as far
/// as perception sees the tube. Throws std::invalid_argument for a candidate whose tube is not
/// in `perceived`.
std::vector<double> GraspCentreOffsets(const PerceptionResult& perceived,
                                       const std::vector<GraspCandidate>& candidates);

/// Per candidate: [m] distance from its point to where slide_out aims on its tube: the tube's
/// centre (as GraspCentreOffsets) moved `shift_m` away from cover_centre when something covers
/// the tube off its middle. Held there, the fingers turn the tube (the hinge of sim/picking.h) so
/// that the covered side sinks and slides out from under what lies on it instead of lifting it;
/// held at the centre the tube comes up level and carries the cover up. Throws
/// std::invalid_argument for a candidate whose tube is not in `perceived` or a negative shift.
std::vector<double> GraspSlideOutOffsets(const PerceptionResult& perceived,
                                         const std::vector<GraspCandidate>& candidates,
                                         double shift_m);

/// Candidate indices, best first:
/// - highest: by height;
/// - least_occluded: the tube the fewest other tubes lie over (tubes_over), then the least
///   covered (tube_occlusion), then height;
/// - longest_free_stretch: by free_stretch_m, then height;
/// - random: a uniform shuffle from `seed`;
/// - oracle: tubes with `oracle_free[tube]` first (ground truth free_to_lift mapped onto the
///   perceived tubes by the caller); then, when `centre_offsets` is given, as centred (the
///   least occluded tube, nearest its centre, where the truth's lift test held it); then
///   height. Throws
///   std::invalid_argument when `oracle_free` is missing or too short, or `centre_offsets` of
///   another size than `candidates`;
/// - centred: the least occluded tube (as least_occluded), grasped nearest its centre
///   (`centre_offsets`, GraspCentreOffsets), then height: a tube held near its centre comes up
///   level instead of swinging its far end through the pile. Throws std::invalid_argument when
///   `centre_offsets` is missing or of another size than `candidates`;
/// - slide_out: as centred with GraspSlideOutOffsets in `centre_offsets`.
/// Ties keep candidate order, so the ranking is deterministic.
std::vector<int> RankGrasps(const std::vector<GraspCandidate>& candidates, GraspPolicy policy,
                            std::uint64_t seed, const std::vector<bool>* oracle_free = nullptr,
                            const std::vector<double>* centre_offsets = nullptr);

}  // namespace tangle
