#pragma once
// Parameters of the paper's four-phase pipeline (paper §3.2), one struct per phase, SI units.
// Defaults reproduce the paper where it gives a value; elsewhere they are chosen for a
// Zivid One Plus L 0.85 m above the bin bottom (0.31 mm per pixel, 0.15-0.3 mm depth noise)
// and the reason is written beside the field. JSON is the edge format: angles are typed in
// degrees there (keys ending in _deg), radians inside.
#include <cstdint>
#include <filesystem>
#include <string>

namespace tangle {

/// Phase 1: filters, in the paper's order (§3.2 "Filtering").
struct FilterParams {
  /// Pass-through on depth (camera z). The bin bottom is 0.85 m from the sensor and the bin
  /// 0.20 m deep, so [0.40, 0.95] m keeps the whole bin with margin and cuts what lies
  /// 10 cm below its bottom (the table or floor under the bin).
  double min_depth_m = 0.40;  ///< [m]
  double max_depth_m = 0.95;  ///< [m]
  /// The window follows the scene: [min_depth_m, max_depth_m] is meant for a bin floor at
  /// this depth and moves by the scene's floor depth minus it, so it keeps 0.45 m above the
  /// floor and 0.10 m below it at any sensor height, as the paper's does at 0.85 m. The
  /// floor depth is the bin model's (its floor plane on the optical axis) when one is given,
  /// else the 99.5 % quantile of the cloud's depths (the floor, or with a hidden floor the
  /// deepest tubes; outliers are 2e-4 of the pixels). 0 = the fixed window, the default:
  /// the paper's pipeline stays as the paper ran it (on the paper bin the quantile sits a
  /// few cm below the floor and the moved window changed its result); set 0.85 for scenes
  /// seen from another height (full bins). A floor beyond 3 m also keeps the fixed window
  /// (most likely a cloud in millimetres, which the depth error then names).
  double window_floor_depth_m = 0.0;  ///< [m]
  /// First random sampler: fixed number of points (paper: "a fixed amount", no value).
  /// 200 k of the ~2.3 M Zivid points keeps ~1.2 mm spacing on a 0.55 x 0.37 m bin, ten
  /// points across a tube's 25 mm diameter after the later filters.
  int sample_count = 200000;
  /// First radius outlier filter (paper gives no values): at ~1.2 mm spacing a surface
  /// point has ~20 neighbours within 4 mm; isolated noise has none.
  double radius_m = 0.004;  ///< [m]
  int radius_min_neighbors = 5;
  /// Normals: least-squares plane of the neighbours within this radius in the UNFILTERED
  /// cloud (paper §3.2). 3 mm holds ~300 raw Zivid points (noise-averaged to < 1°) while the
  /// patch bends only 0.36 mm on a 12.5 mm tube.
  double normal_radius_m = 0.003;  ///< [m]
  /// Bin-bottom removal: RANSAC plane on points and normals (PCL SACMODEL_NORMAL_PLANE).
  /// Inlier when weight * angle_rad + (1 - weight) * distance_m < threshold. A tube on the
  /// floor is >= 12.25 mm away by that measure (its lowest visible points are 12.5 mm up
  /// with horizontal normals), so 8 mm removes the floor and its noise but no tube.
  bool remove_plane = true;           ///< false for clouds without the bin
  double plane_distance_m = 0.008;    ///< [m]
  double plane_normal_weight = 0.02;  ///< [-] ../shared/notes/dependencies.md
  int plane_max_iterations = 1000;    ///< paper: "a large number of iterations"
  double plane_probability = 0.99;    ///< [-] RANSAC early-exit confidence
  /// Fewer plane inliers than this means "no bin bottom": InputError (remove_plane = true).
  int plane_min_inliers = 1000;
  /// Not in the paper: the inliers must also spread over an area, their standard deviation
  /// across the plane's narrower in-plane direction at least this. Without a bin, RANSAC
  /// would otherwise take the crown of a tube (a ~1 cm strip whose upward normals pass the
  /// test, std ~3 mm) for the bottom and cut every tube in half; a visible bin bottom spreads
  /// over decimetres (std ~0.1 m across a 37 cm bin).
  double plane_min_spread_m = 0.02;  ///< [m]
  /// Not in the paper either: a plane with more than this fraction of the points farther than
  /// plane_distance_m behind it is not the bin bottom but a layer of tubes over a hidden floor
  /// (a full bin); then nothing is removed. Under a visible bottom lie only outliers
  /// (2e-4 of the Zivid's pixels).
  double plane_max_behind_fraction = 0.02;  ///< [-]
  /// ... and a plane whose inliers have more than this fraction of normals tilted by more
  /// than 10° from its normal is the crowns of a layer of tubes (their normals spread ±22°
  /// at the 8 mm threshold, about half of them beyond 10°), not a floor (all within ~1°).
  double plane_max_tilted_fraction = 0.25;  ///< [-]
  /// Second random sampler and radius outlier filter (paper: "to reduce the size"). 60 k
  /// points keeps region growing and RANSAC cheap (~2 mm spacing on tubes).
  int sample2_count = 60000;
  double radius2_m = 0.006;  ///< [m]
  int radius2_min_neighbors = 5;
  /// Statistical outlier filter (paper: k = 100, mult = 3.0).
  int sor_k = 100;
  double sor_std_mult = 3.0;  ///< [-]

  /// Throws InputError naming the field and value.
  void Validate() const;
};

/// Phase 2: region growing on normals (PCL RegionGrowing, seeds by lowest curvature).
struct SegmentationParams {
  /// Neighbours considered around each point (PCL's default 30).
  int neighbors = 30;
  /// Max angle between neighbouring normals. Neighbours ~2 mm apart on a 12.5 mm tube
  /// differ by ~9°, so 3° (PCL tutorial) would shatter tubes; 15° still separates a tube from
  /// the one it lies on (their normals differ by tens of degrees at the contact).
  double smoothness_rad = 0.2617993877991494;  ///< [rad] 15°
  /// Points with curvature (λ0 / Σλ) above this grow the region but do not seed it. A tube
  /// patch has ~0.005 (sagitta + noise); depth edges and mixed pixels reach 0.05-0.3.
  double curvature_threshold = 0.03;  ///< [-]
  int min_cluster_size = 100;         ///< = the fitting phase's minimum (paper: 100)
  int max_cluster_size = 10000000;

  void Validate() const;
};

/// Phase 3: repeated RANSAC cylinders per segment (paper §3.2 "Cylinder Fitting").
struct FittingParams {
  int min_points = 100;         ///< stop when fewer points remain (paper: 100)
  int min_inliers = 100;        ///< a cylinder needs this many inliers (Alg. 1)
  int max_iterations = 1000;    ///< per RANSAC call (paper: 1000)
  double probability = 0.99;    ///< [-] RANSAC early-exit confidence
  double radius_min_m = 0.007;  ///< [m] paper: 0.7 cm
  double radius_max_m = 0.015;  ///< [m] paper: 1.5 cm
  /// Inlier distance (paper gives none): 3 mm is ten times the Zivid depth noise and a
  /// quarter of the tube radius.
  double distance_m = 0.003;    ///< [m]
  double normal_weight = 0.02;  ///< [-] ../shared/notes/dependencies.md
  /// Outliers inside this enlarged cylinder are removed after each fit (paper: 2 cm, 1 cm).
  double clear_radius_m = 0.02;     ///< [m]
  double clear_extension_m = 0.01;  ///< [m] at both bases
  /// Refine the RANSAC model on its inliers (PCL SACSegmentation's default).
  bool optimize = true;

  void Validate() const;
};

/// Phase 4: greedy tube joining (paper §3.2 "Tube Joining", eq. 2).
struct JoiningParams {
  double max_distance_m = 0.10;               ///< [m] paper: 10 cm
  double max_angle_rad = 1.5707963267948966;  ///< [rad] paper: 90°
  double angle_weight_m_per_deg = 0.001;      ///< [m/°] paper eq. 2: 0.1 / 90 ≈ 0.001
  /// Below this end-point distance the angular distance counts as 0 (paper: 1.25 cm).
  double close_distance_m = 0.0125;  ///< [m]
  double max_tube_length_m = 0.60;   ///< [m] paper: 50 cm tubes + 10 cm margin
  /// Visibility: something nearer than the deeper end point must lie within this radius of
  /// the gap's midpoint in the range image (paper: "a small neighborhood"). 6 mm at the
  /// midpoint's depth: a few filtered points (~2 mm apart), well under a tube's width.
  bool visibility = true;
  double visibility_radius_m = 0.006;  ///< [m]
  /// Not in the paper (so not in its parameter file; π = off): a pair of ends farther apart
  /// than close_distance_m is no candidate when the sum of its two angles exceeds the turn
  /// between the tube directions by more than this. Along any planar bend without
  /// inflection (an arc, a straight run and an arc) the gap's chord lies between the two
  /// tangents, so the sum equals the turn; two tubes crossing in a dense pile give an S.
  double max_inflection_rad = 3.14159265358979323846;  ///< [rad]
  /// Not in the paper (0 = off): a pair's sort key also grows by this much per degree of
  /// inflection (the angle sum above the turn), so that a smooth continuation is united
  /// before an S of the same length and angle. Curvature continuity as a preference, where
  /// max_inflection_rad is a hard limit.
  double inflection_weight_m_per_deg = 0.0;  ///< [m/°]
  /// Not in the paper (1 = off): occlusion evidence along the gap. The bridge a join implies
  /// (the curve tangent to both ends, GapBehindFraction) is sampled; where the range image
  /// shows a surface more than behind_tolerance_m behind the top of the predicted tube, the
  /// sensor looked through the gap, so the tube is not there. A pair with more than this
  /// fraction of such samples is not joined. Samples covered by something in front (an
  /// occluding tube) or matching the predicted tube are consistent with a join.
  double max_behind_fraction = 1.0;  ///< [-]
  /// Half the paper's tube radius (the evaluation's lies-on tolerance): covers the curve's
  /// deviation from a bend (< 1 mm), the end directions' error and the depth noise.
  double behind_tolerance_m = 0.00625;  ///< [m]
  /// Not in the paper (0 = off, the paper's greedy alone): the worth of a join. A join is
  /// worth this minus its sort key, so pairs with a key of this or more are no candidates,
  /// and after the greedy an exchange search (ExchangeJoins) trades one join for two of its
  /// ends' other pairs while the total worth grows: an assignment of end pairs, not only the
  /// cheapest pair first.
  double no_join_cost_m = 0.0;  ///< [m]

  void Validate() const;
};

/// Joining, second pass (not in the paper, on by default): a tube's free end that
/// meets another tube's side becomes a branch of it (branch_joining.h). At a junction of the
/// Leão 2022 set-C trees (capsule branches leaving the trunk's centreline at 30-70°) a
/// branch's fitted cylinder stops where its surface leaves the trunk's, so its axis, extended,
/// meets the trunk's axis a little beyond its end. Measured on the organized pipeline's
/// pieces of the 3 shipped C5 scenes (docs/trees.md): 0.3-10 mm from the trunk's axis, 6-36 mm
/// beyond the end (some to 57 mm). A chain resting against another tube looks alike (its capsule
/// end stops two radii from the other's axis); what keeps it out is the length (two 50 cm chains
/// are longer than any tree) and the clearance from the other tube's free ends.
struct BranchParams {
  bool enabled = true;
  /// [m] farthest the other axis may be beyond the free end, along the end's axis.
  double max_reach_m = 0.045;
  /// [m] how close the extended end axis must pass the other axis: one tube radius.
  double max_offset_m = 0.0125;
  /// [rad] smallest angle between the end's axis and the piece it meets ("steep"; the set-C
  /// branches leave at >= 30°, fitted directions scatter by ~10°); below it the pair is the
  /// chain joining's business (end to end).
  double min_angle_rad = 20.0 * 3.14159265358979323846 / 180.0;
  /// [m] the meeting point must be this far from the other tube's free ends (else it meets
  /// an end, not a side): 1.6 tube radii.
  double min_end_clearance_m = 0.02;
  /// [m] a tree longer than this is not made. Set C has 75 cm of centreline, but a perceived
  /// tree is longer where pieces overlap at its junctions (0.82 m measured with only one
  /// branch attached); two whole 50 cm chains, the pair this must refuse, measured 1.05-1.09 m
  /// (with their gaps) on the chain scenes. 0.85 m gave 5 of 15 C5 trees correct, 1.0 m 8.
  double max_tree_length_m = 1.0;
  /// [m] of the two tubes joined, the shorter (the branch) is at most this long. A set-C
  /// branch is 12.5 cm, and the parts attached on the C5 scenes measured 0.07-0.27 m; the
  /// three false branches of the 100-scene paper-bin bench at 7-10 tubes attached chain
  /// pieces of 0.305-0.36 m (docs/trees.md).
  double max_branch_length_m = 0.28;
  /// [m] a meeting point this close to a node of the piece it meets uses that node instead of
  /// splitting the piece.
  double node_snap_m = 0.005;
  /// Chain and branch joins decided together, in one order of one price (joint_joining.h):
  /// an end goes to another end, to a side, or stays free; the 60 cm chain limit holds per
  /// chain, max_tree_length_m per tree. Off (the default): the chains first, then
  /// JoinBranches. On, with chain_first_m and no sides from end caps, the tree family gains
  /// (micro-recall +0.04 to +0.06) and the paper bin and Leão A/B keep the sequential
  /// answer, but full bins get false branches (bench seeds 1-3, 30 and 40 tubes: 10 against
  /// 2) and lose tubes (docs/trees.md).
  bool joint = false;
  /// [m] (joint only) added to a branch join's price (its gap + the chain joining's angle
  /// weight times the angle by which the end's axis misses the meeting point): a branch
  /// point must be this much cheaper than a chain join for the same end to win it. At 0, ends
  /// of chain pieces resting against other tubes took sides (paper-bin scenes of 4-10 tubes:
  /// 26 false branches on 22 scenes); 0.05-0.15 gave the same trees on C5 and tree_bin_5
  /// (docs/trees.md); 0.1 is the price of 100° of angular distance, most of the 120° range.
  double branch_cost_m = 0.1;
  /// [m] (joint only) a side makes one tree of two and its end's chain a branch, which may
  /// then not grow beyond max_branch_length_m. So a side waits while a chain pair not yet
  /// decided, from another free end of one of the two trees, costs at most this much more
  /// than the side and would be allowed now but refused after it (the tree or the branch too
  /// long); once that pair is decided the side is tried again. On the paper bin pieces of a
  /// tube resting against another took that side before their own continuation 0.009-0.023 m
  /// dearer (3 false branches at 7-10 tubes), in full_bin_30 before its neighbour's
  /// (docs/trees.md). The same 0.1 as branch_cost_m: its other ends are judged as its own.
  double chain_first_m = 0.1;

  void Validate() const;
};

struct PaperParams {
  /// Master seed of the random samplers and RANSAC (each stage draws a SubSeed).
  std::uint64_t seed = 1;
  /// Threads for normals and per-segment fitting; 0 = all cores. Results do not depend on it.
  int threads = 0;
  FilterParams filter;
  SegmentationParams segmentation;
  FittingParams fitting;
  JoiningParams joining;
  /// Off: the paper joins chains only, and `paper` stays the paper's algorithm (on, it moved
  /// the 10-tube accuracy scenes from 7.33 to 6.33 correct). A parameter file may turn it on.
  BranchParams branches{false};

  void Validate() const;
};

/// Parses a parameter file: every key optional (defaults fill the rest); unknown keys,
/// wrong types and out-of-range values throw InputError naming the file, key and value.
PaperParams LoadPaperParams(const std::filesystem::path& path);
PaperParams PaperParamsFromJsonText(const std::string& text, const std::string& source_name);
/// Every field, angles in degrees; the inverse of PaperParamsFromJsonText.
std::string PaperParamsToJsonText(const PaperParams& params);
/// perception/params/paper.json in the source tree (written from the defaults).
std::filesystem::path DefaultPaperParamsPath();

}  // namespace tangle
