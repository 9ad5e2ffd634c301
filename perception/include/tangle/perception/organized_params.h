#pragma once
// Parameters of the `organized` pipeline: the paper's phases rebuilt on the pixel grid of an
// organized (structured-light) cloud. One struct per stage, SI units, angles in radians
// inside and in degrees in JSON (keys ending in _deg). Defaults are chosen for the paper's
// setup: a Zivid One Plus L (f = 2730 px) 0.85 m above the bin bottom, 0.31 mm per pixel,
// tubes of 12.5 mm radius; the reason is written beside each field.
#include <cstdint>
#include <filesystem>
#include <string>

#include "tangle/perception/join_evidence.h"
#include "tangle/perception/params.h"

namespace tangle {

/// Stages 1 and 3 of organized_stages.h: the sub-sampled pixel grid, its normals and the
/// outlier test (organized_grid.cpp).
struct OrganizedGridParams {
  /// Every stride-th pixel in both directions becomes a grid cell; 0 = chosen per cloud so
  /// that the cells are target_spacing_m apart at the median depth (stride 4 for the Zivid
  /// One Plus L 0.85 m above the bin: 144 k cells instead of 2.3 M points; 1 for Leão 2022's
  /// camera 2 m high).
  int stride_px = 0;
  /// [m] 1.25 mm = a tenth of the paper's tube radius: 20 cells across a 25 mm tube.
  double target_spacing_m = 0.00125;
  /// Pass-through on depth. Wide, unlike the paper's [0.40, 0.95] m: the floor stage removes
  /// the bin floor wherever it is, so the window only drops what cannot be a tube in a bin
  /// (nearer than 0.3 m, beyond 3 m), and the same parameters serve any sensor height.
  double min_depth_m = 0.30;  ///< [m]
  double max_depth_m = 3.00;  ///< [m]
  /// A cell's point is the mean of the measured pixels of the (2k+1)^2 block around its
  /// pixel, k = (stride - 1) / 2 (3 x 3 for stride 3 or 4; none for stride 1), that lie
  /// within block_gate_m of the block's median depth, instead of its one pixel. Averaging 9
  /// pixels divides the depth noise by 3: the normals' window then sees a third of the noise,
  /// and its curvature (lambda0 / sum, ~ sigma^2 / (2 x 2.5 mm^2) for the 5 x 5 window) stays
  /// under curvature_threshold up to 3x the noise it did (the noise sweep's cliff between 3x
  /// and 5x the Zivid's sigma was the curvature of single pixels crossing 0.05). The gate
  /// keeps the other side of a depth jump (>= 12 mm at an occlusion) and flying pixels out:
  /// 6 mm = 4 sigma of 10x the Zivid's noise at 0.85 m, and a 75° flank changes depth by
  /// 4.7 mm across a 3 x 3 block. false = the centre pixel alone.
  bool block_average = true;
  double block_gate_m = 0.006;  ///< [m]
  /// Normals: covariance of the cells in a (2h+1)^2 window. h = 2 spans +-2.5 mm at 0.85 m,
  /// about the paper's 3 mm normal radius; the patch bends 0.25 mm on a 12.5 mm tube.
  int normal_half_window = 2;
  /// A window cell is a neighbour when within this 3D distance of the centre cell. 6 mm
  /// keeps the window's cells on a surface steeper than 60° and drops the far side of a
  /// depth jump (a tube over another or over the floor: >= 12 mm).
  double neighbor_distance_m = 0.006;  ///< [m]
  /// Outlier removal (the paper's radius filters, in image space): a cell needs this many
  /// of its 24 window cells as neighbours. Isolated outliers and flying pixels have few.
  int min_neighbors = 10;

  void Validate() const;
};

/// Stage 2: the bin floor, found once by RANSAC on a sample of cells (organized_grid.cpp).
struct OrganizedFloorParams {
  bool remove_floor = true;    ///< false for clouds without the bin
  int sample_count = 4000;     ///< cells the RANSAC scores on
  int max_iterations = 300;    ///< 3-point hypotheses at most
  double probability = 0.999;  ///< [-] early-exit confidence
  /// RANSAC inlier distance on the sample: 3 mm is ten times the Zivid's depth noise.
  double ransac_distance_m = 0.003;  ///< [m]
  /// Cells nearer the refined plane than this are floor. A tube lying on the floor has no
  /// visible point below 12.5 mm (its equator); 6 mm removes the floor and its noise.
  double remove_distance_m = 0.006;  ///< [m]
  /// A floor cell is locally flat: the cells about flat_radius_m away in the 8 grid
  /// directions (the disk's rim) lie within flat_tolerance_m of the plane through them and
  /// the cell. The crown of a tube is not: 15 mm sideways a 12.5 mm tube has dropped away
  /// completely in at least one of the 8 directions (22.5° apart), and two touching tubes
  /// still differ by 5 mm there. Only flat cells seed and score the RANSAC, so the top layer
  /// of a full bin (tube crowns at one height) cannot pass for the floor.
  double flat_radius_m = 0.015;  ///< [m]
  /// 2 mm: six times the Zivid's depth noise at 1.3 m (0.35 mm), a third of remove_distance_m.
  double flat_tolerance_m = 0.002;  ///< [m]
  /// Fewer flat sample cells on the plane than this fraction of the sample: no floor is
  /// removed (not an error: a cloud of tubes without a bin, or a full bin whose floor is
  /// hidden). 1 % of 4000 cells = 40 cells of a 15 mm disk of free floor each.
  double min_inlier_fraction = 0.01;  ///< [-]
  /// A plane with more than this fraction of the sample behind it (beyond remove_distance_m)
  /// is not the floor: nothing but outliers (2e-4 of the pixels) lies under a bin's floor,
  /// while a layer of tubes has the tubes below it behind it.
  double max_behind_fraction = 0.02;  ///< [-]

  void Validate() const;
};

/// Stage 4: region growing on the grid (organized_growing.cpp).
struct OrganizedGrowingParams {
  /// Two 4-neighbour cells are connected when their normals differ by less than this.
  /// Neighbours 1.24 mm apart on a 12.5 mm tube differ by 5.7°; two tubes that touch meet
  /// at tens of degrees.
  double smoothness_rad = 0.2617993877991494;  ///< [rad] 15°
  /// ... and their distance is below this multiple of the grid spacing (stride * z / f).
  /// 4x admits surfaces up to 75° steep and cuts at the >= 12 mm jump of an occlusion.
  double max_step_factor = 4.0;  ///< [-]
  /// Cells of higher curvature (λ0 / Σλ) are edges: they join a region but do not grow it.
  double curvature_threshold = 0.05;  ///< [-]
  /// Smaller regions are dropped: 60 cells = 90 mm² at 0.85 m, a 4 mm strip of a tube.
  int min_cells = 60;

  void Validate() const;
};

/// Stage 5: cylinders of known radius from two points with normals (organized_cylinders.cpp).
struct OrganizedFitParams {
  /// Known tube radius (the paper's tubes: 12.5 mm). With it a hypothesis has 4 unknowns
  /// (the axis line), fixed by two points with normals.
  double radius_m = 0.0125;  ///< [m]
  /// Refine the radius too (5 unknowns), within [radius_min_m, radius_max_m] (the paper's).
  bool refine_radius = false;
  double radius_min_m = 0.007;  ///< [m]
  double radius_max_m = 0.015;  ///< [m]
  /// Inlier: |distance to axis - radius| below this and normal within normal_angle of the
  /// radial direction. 2 mm is seven times the depth noise; 30° tolerates noisy normals.
  double distance_m = 0.002;                     ///< [m]
  double normal_angle_rad = 0.5235987755982988;  ///< [rad] 30°
  int max_iterations = 400;
  double probability = 0.999;  ///< [-] adaptive early exit
  int min_inliers = 40;        ///< cells (40 cells = 60 mm² at 0.85 m)
  int min_points = 40;         ///< stop when fewer cells remain
  /// Inliers separated by a gap longer than this along the axis belong to different pieces;
  /// only the largest contiguous piece is kept. 3 cm (a tube's width, e.g. a noisy strip)
  /// gave 9.5 instead of 9.17 correct of 10 on the validation scenes (1.5 cm).
  double max_gap_m = 0.03;  ///< [m]
  /// A cylinder whose inlier normals span less than this arc around the axis is a strip of a
  /// plane (a bin wall) or a sliver, not a tube.
  double min_arc_rad = 0.6981317007977318;  ///< [rad] 40°
  /// A piece no longer than sliver_length_m needs only sliver_arc_rad: beside an occluding
  /// tube a tube shows a side strip of 20-40° of arc, while the bin's straight edges (rim,
  /// wall corners), whose blended window normals span 20-35°, run the bin's length
  /// (>= 37 cm). sliver_length_m = 0: every piece needs min_arc_rad.
  double sliver_arc_rad = 0.4363323129985824;  ///< [rad] 25°
  double sliver_length_m = 0.10;               ///< [m]
  /// A piece no longer than the band over which a sphere of radius_m stays within distance_m
  /// of a cylinder (13.6 mm) whose cells' axis points (p - r n) collapse to a point instead of
  /// spanning the piece is a tube's hemispherical end cap. Joined to a piece of its tube it
  /// is that tube's end; a chain of caps alone (the top of a tube standing up in the pile,
  /// whose axis no piece shows) is no tube: its points stay unassigned.
  bool reject_end_caps = true;
  /// As the paper: remaining cells within this enlarged cylinder are removed after a fit, so
  /// that cylinders of one region do not overlap. The paper's 1 cm extension cleared the
  /// start of every bend: 3 mm gave 9.17 instead of 9.0 correct of 10 on the validation
  /// scenes (2 mm more inlier distance: 8.83; 1.5 cm clear radius: 8.83).
  double clear_radius_m = 0.02;      ///< [m]
  double clear_extension_m = 0.003;  ///< [m]
  int refine_iterations = 8;         ///< Gauss-Newton steps
  /// End trimming: bins of end_bin_m at a cylinder's ends are dropped while the median
  /// distance of their cells' axis points (p - r n) from the fitted axis exceeds
  /// end_offset_m. 3 mm is half the evaluation's lies-on tolerance (half a radius) and three
  /// times the axis-point noise of 5° normal errors; 0 disables trimming.
  double end_offset_m = 0.003;  ///< [m]
  double end_bin_m = 0.005;     ///< [m]

  void Validate() const;
};

/// Stage 6: the paper's greedy joining (distance, angle, length and visibility constraints;
/// tube_joining.h) with the organized cloud's extra knowledge.
struct OrganizedJoiningParams {
  /// The paper's values except max_distance_m = 0.20: bends of up to 100° (6 cm bend
  /// radius) next to a crossing tube leave gaps over 10 cm between the cylinders of one tube;
  /// measured on 6 validation scenes of 10 tubes (seeds not in the bench): 8.67 -> 9.0
  /// correct, with the visibility constraint still guarding against merges.
  /// max_angle_deg = 120 instead of 90: the two legs of a bend are about its turn apart in
  /// the paper's angular distance, and the generator's bends (like bent conduit) turn up to
  /// 100°; on the 100 bench scenes (1-10 tubes) 90° left 4 more tubes not correct.
  /// max_inflection_deg (JoiningParams::max_inflection_rad) stays off (180°): in a full bin
  /// most wrong joins link two crossing tubes by an S, and 15° gave 40 instead of 35 of 90
  /// correct on the 30-tube full-bin scenes of --seed 1, but 197 instead of 199 of 208 on
  /// paper-bin scenes of 7-10 tubes (a bent tube with two opposite bends is an S too).
  /// inflection_weight_m_per_deg = 0.002: an S pays 2 mm of sort key per degree of
  /// inflection, so a smooth continuation of similar length wins (a 30° S: 6 cm). On the
  /// full-bin scenes of --seed 1 (3 per count) 35 -> 40 of 90 correct at 30 tubes and
  /// 30 -> 38 of 117 at 40, while 18 paper-bin scenes of 8-10 tubes (seeds not in the bench)
  /// stayed at 152 of 162 (the hard 15° limit: 150). 0.005 gave 41 and 37; see
  /// docs/full_bins.md.
  JoiningParams paper = [] {
    JoiningParams p;
    p.max_distance_m = 0.20;
    p.max_angle_rad = 120.0 * 3.14159265358979323846 / 180.0;
    p.inflection_weight_m_per_deg = 0.002;
    return p;
  }();
  /// Visibility: a pixel the sensor did not measure (projector shadow, grazing dropout) cannot
  /// show that a gap is empty, so it counts as covering it, like a nearer surface. The paper's
  /// test sees only the filtered points and rejects every gap that falls into a hole.
  bool missing_pixels_cover = true;
  /// Whether a pair's geometry can be one tube (join_evidence.h).
  JoinEvidenceParams evidence;
  /// After joining, a tube of fitted pieces all shorter than their radius (fragments cut off
  /// in a bend or at a crossing) lying within a radius of another tube's piece gives its
  /// points to that tube instead of staying a tube of its own.
  bool absorb_fragments = true;
  /// Bridges (BridgeGap): a joint's gap up to this long is filled by inferred pieces along
  /// the smooth curve tangent to both cylinders, so that a perceived tube follows its bends
  /// (a straight cylinder fitted with 2 mm tolerance stops about 27° into a bend of 6 cm
  /// radius, leaving ~3 cm of a 90° bend without a fit). 5 cm: a chord of 5 cm deviates
  /// 5.2 mm from an arc of 6 cm radius (c² / 8R), within half a tube radius; the Hermite curve
  /// follows the arc closer still. 0 disables bridges.
  double bridge_max_gap_m = 0.05;  ///< [m]
  /// Shorter gaps are left as they are (the cylinders already meet).
  double bridge_min_gap_m = 0.002;  ///< [m]
  /// Longest straight piece of a bridge: 2 cm pieces of a 6 cm radius arc deviate 0.8 mm.
  double bridge_piece_m = 0.02;  ///< [m]
  /// A gap longer than bridge_max_gap_m, up to this long, is bridged when the joint is
  /// straight: each end of the gap lies within bridge_straight_offset_m of the other piece's
  /// axis line. In full bins the visible gaps inside a chain that no piece covers (a crossing
  /// tube cut the region) are 5–17 cm long and mostly straight; where the pieces' axes pass
  /// each other farther apart, the tube may bend in the gap (an S), and a bridge that leaves
  /// the tube makes its chain impure. 20 cm: the longest joint (max_distance_m above). 0
  /// disables these bridges.
  double bridge_straight_max_gap_m = 0.2;  ///< [m]
  /// Half a 12.5 mm tube radius: pieces fitted on one straight tube have their axes within
  /// ~1 mm of its centreline, and a bridge more than half a radius off the tube is no longer
  /// on it.
  double bridge_straight_offset_m = 0.00625;  ///< [m]

  void Validate() const;
};

/// Stage 7: every input point explained by a cylinder joins its tube (organized_points.cpp).
struct OrganizedPointParams {
  /// A pixel belongs to a cylinder when |distance to axis - radius| is below this and it lies
  /// within the cylinder's extent (plus extension_m). 3 mm = the fitting tolerance + noise.
  double distance_m = 0.003;   ///< [m]
  double extension_m = 0.005;  ///< [m]

  void Validate() const;
};

struct OrganizedParams {
  std::uint64_t seed = 1;
  int threads = 0;  ///< 0 = all cores; results do not depend on it
  OrganizedGridParams grid;
  OrganizedFloorParams floor;
  OrganizedGrowingParams growing;
  OrganizedFitParams fitting;
  OrganizedJoiningParams joining;
  /// Branch joining after the chains and their bridges (params.h, branch_joining.h).
  BranchParams branches;
  OrganizedPointParams points;
  /// For clouds that are not organized: the paper's pipeline with these parameters.
  PaperParams fallback;

  void Validate() const;
};

/// Every key optional; unknown keys, wrong types and bad values throw InputError naming the
/// source, the key and the value.
OrganizedParams OrganizedParamsFromJsonText(const std::string& text,
                                            const std::string& source_name);
OrganizedParams LoadOrganizedParams(const std::filesystem::path& path);
/// Every field (angles in degrees); the fallback as the paper's parameter file text.
std::string OrganizedParamsToJsonText(const OrganizedParams& params);

}  // namespace tangle
