#include "tangle/perception/organized_pipeline.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <tbb/task_arena.h>

#include "tangle/perception/joint_joining.h"
#include "tangle/perception/paper_pipeline.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/geometry.h"
#include "tangle/scenes/random.h"

namespace tangle {

namespace {

using Clock = std::chrono::steady_clock;

// Sub-seed indices of the random stages (SubSeed(seed, kSeedPerception, index)).
constexpr std::uint64_t kSeedFloor = 21;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Chains of end caps alone (OrganizedCylinder::end_cap) that no branch link touches are
// removed: the top of a tube standing up in the pile, whose axis no piece shows.
void DropCapChains(const std::vector<OrganizedCylinder>& fitted, JointJoins* joins) {
  std::vector<char> linked(fitted.size(), 0);
  for (const BranchLink& l : joins->branches) {
    linked[l.end / 2] = 1;
    linked[l.cylinder] = 1;
  }
  std::vector<JoinedTube> kept;
  kept.reserve(joins->tubes.size());
  for (JoinedTube& t : joins->tubes) {
    bool caps_alone = !t.cylinders.empty();
    for (const int c : t.cylinders) caps_alone = caps_alone && fitted[c].end_cap && !linked[c];
    if (!caps_alone) kept.push_back(std::move(t));
  }
  joins->tubes = std::move(kept);
}

// A tube made only of fitted pieces shorter than their radius (fragments: no axis of their own)
// whose pieces' centres lie within a radius of another tube's piece is a bit of that tube's
// surface that the fitting cut off (in a bend, at a crossing): its points go to that tube
// and it is no tube of its own. Two tubes that do not interpenetrate keep their axes two
// radii apart, so a fragment on another tube is not absorbed. Tubes keep their order.
void AbsorbFragments(std::vector<PerceivedTube>* tubes) {
  auto is_fragment = [](const PerceivedTube& t) {
    if (t.cylinders.empty()) return false;
    for (const Cylinder& c : t.cylinders) {
      if (c.inlier_count == 0 || !(c.length_m < c.radius_m)) return false;
    }
    return true;
  };
  const int n = static_cast<int>(tubes->size());
  std::vector<int> host(n, -1);
  for (int f = 0; f < n; ++f) {
    const PerceivedTube& frag = (*tubes)[f];
    if (!is_fragment(frag)) continue;
    double best = std::numeric_limits<double>::infinity();
    for (int t = 0; t < n; ++t) {
      if (t == f || host[t] >= 0 || is_fragment((*tubes)[t])) continue;
      double worst = 0;  // the farthest fragment piece from this tube
      for (const Cylinder& c : frag.cylinders) {
        double nearest = std::numeric_limits<double>::infinity();
        for (const Cylinder& p : (*tubes)[t].cylinders) {
          nearest = std::min(nearest, PointSegmentDistance(c.centre, p.end0, p.end1));
        }
        worst = std::max(worst, nearest - c.radius_m);
      }
      if (worst <= 0 && worst < best) {
        best = worst;
        host[f] = t;
      }
    }
  }
  std::vector<PerceivedTube> kept;
  kept.reserve(n);
  for (int f = 0; f < n; ++f) {
    if (host[f] < 0) continue;
    std::vector<int>& into = (*tubes)[host[f]].point_indices;
    const std::vector<int>& from = (*tubes)[f].point_indices;
    std::vector<int> merged(into.size() + from.size());
    std::merge(into.begin(), into.end(), from.begin(), from.end(), merged.begin());
    into = std::move(merged);
  }
  for (int t = 0; t < n; ++t) {
    if (host[t] < 0) kept.push_back(std::move((*tubes)[t]));
  }
  *tubes = std::move(kept);
}

}  // namespace

RangeImage JoiningRangeImage(const Cloud& cloud, const OrganizedGrid& grid,
                             bool missing_pixels_cover) {
  // Every measured cell (the floor too: seen through a gap it proves the gap empty) and, with
  // missing_pixels_cover, a point just in front of the sensor on the ray of every pixel
  // without a measurement, and of every pixel of a margin around the image: a tube along the
  // image's edge has its axis, and so its joints' gaps, just outside the field of view, where
  // the sensor saw nothing either.
  std::vector<Vec3f> visible;
  visible.reserve(grid.size());
  const PinholeProjection& gp = grid.projection;
  constexpr float kNearDepth_m = 0.01f;
  float nearest_m = std::numeric_limits<float>::infinity();
  for (int i = 0; i < static_cast<int>(grid.size()); ++i) {
    const Vec3f& p = cloud.points[grid.InputIndex(i)];
    if (p.allFinite()) {
      visible.push_back(p);
      nearest_m = std::min(nearest_m, p.z());
    }
  }
  if (!missing_pixels_cover) return RangeImage(gp, visible);
  // The margin: a tube radius, the visibility disc and the fitted ends' overshoot, at the
  // nearest depth measured.
  constexpr double kMargin_m = 0.05;
  const int margin = std::isfinite(nearest_m) && nearest_m > 0
                         ? static_cast<int>(std::ceil(gp.fx * kMargin_m / nearest_m))
                         : 0;
  PinholeProjection padded = gp;
  padded.cx += margin;
  padded.cy += margin;
  padded.width += 2 * margin;
  padded.height += 2 * margin;
  for (int v = 0; v < padded.height; ++v) {
    for (int u = 0; u < padded.width; ++u) {
      const int gu = u - margin, gv = v - margin;
      const bool inside = gu >= 0 && gv >= 0 && gu < grid.width && gv < grid.height;
      if (inside && cloud.points[grid.InputIndex(gv * grid.width + gu)].allFinite()) continue;
      visible.emplace_back(static_cast<float>((u - padded.cx) / padded.fx) * kNearDepth_m,
                           static_cast<float>((v - padded.cy) / padded.fy) * kNearDepth_m,
                           kNearDepth_m);
    }
  }
  return RangeImage(padded, visible);
}

OrganizedPipeline::OrganizedPipeline(const OrganizedParams& params) : params_(params) {
  params_.Validate();
}

std::string OrganizedPipeline::ParamsJson() const { return OrganizedParamsToJsonText(params_); }

PerceptionResult OrganizedPipeline::Run(const Cloud& cloud) const {
  return Run(cloud, nullptr, nullptr);
}

PerceptionResult OrganizedPipeline::Run(const Cloud& cloud, OrganizedDetails* details) const {
  return Run(cloud, nullptr, details);
}

PerceptionResult OrganizedPipeline::RunInBin(const Cloud& cloud, const BinModel& bin) const {
  return Run(cloud, &bin, nullptr);
}

PerceptionResult OrganizedPipeline::Run(const Cloud& cloud, const BinModel* bin,
                                        OrganizedDetails* details) const {
  if (bin) bin->Validate("bin model");
  OrganizedDetails local;
  OrganizedDetails& d = details ? *details : local;
  d = OrganizedDetails{};
  if (cloud.empty()) throw InputError("OrganizedPipeline: the cloud is empty");
  PerceptionResult result;
  if (cloud.IsOrganized()) {
    if (params_.threads > 0) {
      tbb::task_arena arena(params_.threads);
      arena.execute([&] { result = RunOrganized(cloud, bin, d); });
    } else {
      result = RunOrganized(cloud, bin, d);
    }
  }
  if (d.fell_back || !cloud.IsOrganized()) {
    d = OrganizedDetails{};
    d.fell_back = true;
    const PaperPipeline fallback(params_.fallback);
    result = bin ? fallback.RunInBin(cloud, *bin) : fallback.Run(cloud);
    result.summary.pipeline = Name() + " (paper fallback: cloud not an organized pinhole image)";
  }
  return result;
}

PerceptionResult OrganizedPipeline::RunOrganized(const Cloud& cloud, const BinModel* bin,
                                                 OrganizedDetails& d) const {
  PerceptionResult result;
  PerceptionSummary& s = result.summary;
  s.pipeline = Name();
  const auto t0 = Clock::now();
  const int finite = static_cast<int>(cloud.CountFinite());
  if (finite == 0) {
    throw InputError("OrganizedPipeline: the cloud has no finite point (" +
                     std::to_string(cloud.size()) + " points)");
  }
  d.grid = BuildGrid(cloud, params_.grid);
  if (!d.grid.projection.fitted) {
    d.fell_back = true;
    return result;
  }
  s.filter_counts.emplace_back("input", finite);
  s.filter_counts.emplace_back("grid", d.grid.finite_cells);
  // The floor first: its cells (most of the image with few tubes) then need no normal.
  if (bin) {
    d.floor = RemoveBin(d.grid, *bin, params_.floor);
    s.filter_counts.emplace_back("bin", d.grid.finite_cells - d.floor.removed_cells);
  } else if (params_.floor.remove_floor) {
    d.floor =
        RemoveFloor(d.grid, params_.floor, SubSeed(params_.seed, kSeedPerception, kSeedFloor));
    s.filter_counts.emplace_back("floor", d.grid.finite_cells - d.floor.removed_cells);
  }
  EstimateNormals(d.grid, params_.grid);
  s.filter_counts.emplace_back("normals", d.grid.valid_cells);
  const auto t1 = Clock::now();
  d.regions = GrowRegions(d.grid, params_.growing);
  const auto t2 = Clock::now();
  d.cylinders = FitAllCylinders(d.grid, d.regions, params_.fitting, params_.seed);
  const auto t3 = Clock::now();

  std::vector<Cylinder> cylinders;
  std::vector<char> caps;
  cylinders.reserve(d.cylinders.size());
  for (const auto& oc : d.cylinders) {
    cylinders.push_back(oc.cylinder);
    caps.push_back(oc.end_cap ? 1 : 0);
  }
  const RangeImage range_image =
      JoiningRangeImage(cloud, d.grid, params_.joining.missing_pixels_cover);
  JointJoins joins =
      JoinChainsAndBranches(cylinders, &range_image, params_.joining.paper, params_.branches,
                            &d.joining, &d.branches, MakeJoinTest(params_.joining.evidence), caps);
  if (params_.fitting.reject_end_caps) DropCapChains(d.cylinders, &joins);
  d.chains = std::move(joins.tubes);
  const std::vector<JoinedTube>& joined = d.chains;

  // The input camera from the grid's: pixel u = stride * u_grid + offset.
  PinholeProjection input = d.grid.projection;
  const double st = d.grid.stride_px;
  input.fx *= st;
  input.fy *= st;
  input.cx = input.cx * st + d.grid.offset_px;
  input.cy = input.cy * st + d.grid.offset_px;
  input.width = cloud.width;
  input.height = cloud.height;
  d.point_owner = AssignPoints(cloud, input, cylinders, params_.points);
  std::vector<int> tube_of_cylinder(cylinders.size(), -1);
  for (std::size_t t = 0; t < joined.size(); ++t) {
    for (const int c : joined[t].cylinders) tube_of_cylinder[c] = static_cast<int>(t);
  }
  result.tubes.resize(joined.size());
  for (std::size_t i = 0; i < d.point_owner.size(); ++i) {
    const int c = d.point_owner[i];
    if (c >= 0 && tube_of_cylinder[c] >= 0) {
      result.tubes[tube_of_cylinder[c]].point_indices.push_back(static_cast<int>(i));
    }
  }
  for (std::size_t t = 0; t < joined.size(); ++t) {
    PerceivedTube& tube = result.tubes[t];
    tube.length_m = joined[t].length_m;
    for (std::size_t k = 0; k < joined[t].cylinders.size(); ++k) {
      const Cylinder& c = cylinders[joined[t].cylinders[k]];
      const Cylinder oriented = joined[t].reversed[k] ? Reversed(c) : c;
      if (k > 0) {
        // The joint's gap counted in length_m as a straight line; a bridge replaces it.
        const Cylinder& last = tube.cylinders.back();
        const std::vector<Cylinder> bridge = BridgeGap(last, oriented, params_.joining);
        if (!bridge.empty()) tube.length_m -= (oriented.end0 - last.end1).norm();
        for (const Cylinder& piece : bridge) {
          tube.length_m += piece.length_m;
          tube.cylinders.push_back(piece);
          ++d.bridge_pieces;
        }
      }
      tube.cylinders.push_back(oriented);
    }
  }
  AttachBranches(&result.tubes, cylinders, joined, joins.branches, params_.branches, &d.branches);
  if (params_.joining.absorb_fragments) AbsorbFragments(&result.tubes);
  const auto t4 = Clock::now();

  std::vector<char> has_cylinder(d.regions.size(), 0);
  for (const auto& oc : d.cylinders) has_cylinder[oc.segment] = 1;
  for (std::size_t k = 0; k < d.regions.size(); ++k) {
    if (!has_cylinder[k]) continue;
    std::vector<int> in;
    in.reserve(d.regions[k].size());
    for (const int cell : d.regions[k]) in.push_back(d.grid.InputIndex(cell));
    std::sort(in.begin(), in.end());
    result.segments.push_back(std::move(in));
  }
  s.filtering_s = Seconds(t0, t1);
  s.segmentation_s = Seconds(t1, t2);
  s.fitting_s = Seconds(t2, t3);
  s.joining_s = Seconds(t3, t4);
  s.total_s = Seconds(t0, t4);
  s.input_points = finite;
  s.filtered_points = d.grid.valid_cells;
  s.segment_count = static_cast<int>(result.segments.size());
  s.cylinder_count = static_cast<int>(cylinders.size());
  return result;
}

}  // namespace tangle
