// tangle_join_audit: the organized pipeline's cylinders and end pairs on scene folders, with
// the ground truth's tube of each cylinder, as CSV for studying joins (docs/full_bins.md).
// A development tool, not a test and not part of the pipeline: it reads labels, which a real
// cloud does not have.
//
//   tangle_join_audit [--params FILE] [--bin] OUT_DIR SCENE_DIR...
//
// writes OUT_DIR/cylinders.csv (one row per fitted cylinder: geometry, inlier cells, the
// label most of its inlier pixels carry and that share, whether it is an end cap),
// OUT_DIR/pairs.csv (every end pair of different cylinders within the joining's distance:
// both labels, angular distance, axis skew, the visibility test, the occlusion evidence along
// the bridge, whether the chain joining united it, its sort key if a candidate (else -1), both
// ends' chains, what the range image shows along the bridge as shares and as a per-sample
// trace, and the cylinder most often in front), OUT_DIR/tubes.csv (per true tube: its
// score and why) and OUT_DIR/perceived.csv (per perceived tube: pure or not, its pieces lying
// on a true tube, bridge pieces, how many true tubes its fitted cylinders' labels name, branch
// points, its fitted cylinders with their labels). Labels are tube indices (-1 none).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "tangle/perception/bin_model.h"
#include "tangle/perception/evaluation.h"
#include "tangle/perception/join_evidence.h"
#include "tangle/perception/organized_pipeline.h"
#include "tangle/perception/tube_joining.h"
#include "tangle/perception/tubes.h"
#include "tangle/scenes/capture.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"

namespace fs = std::filesystem;
using namespace tangle;

namespace {

struct CylinderLabel {
  int label = -1;
  double share = 0;
  int second = -1;
  double second_share = 0;
};

CylinderLabel LabelOf(const OrganizedCylinder& oc, const OrganizedGrid& grid, const Cloud& cloud) {
  std::map<int, int> count;
  int total = 0;
  for (const int cell : oc.inliers) {
    const int l = cloud.labels[grid.InputIndex(cell)];
    ++count[l >= kLabelFirstTube ? l - kLabelFirstTube : -1];
    ++total;
  }
  CylinderLabel out;
  for (const auto& [l, c] : count) {
    const double s = static_cast<double>(c) / total;
    if (s > out.share) {
      out.second = out.label;
      out.second_share = out.share;
      out.label = l;
      out.share = s;
    } else if (s > out.second_share) {
      out.second = l;
      out.second_share = s;
    }
  }
  return out;
}

// The 5-95 % span of the inlier normals' angles about the axis and the largest step between
// consecutive angles inside it [deg] (as the fit's arc test measures them).
std::pair<double, double> NormalSpread(const OrganizedCylinder& oc, const OrganizedGrid& grid) {
  const Vec3 axis = oc.cylinder.axis;
  Vec3 mean = Vec3::Zero();
  for (const int c : oc.inliers) mean += grid.normals[c].cast<double>();
  mean -= mean.dot(axis) * axis;
  if (oc.inliers.size() < 2 || !(mean.norm() > 1e-9)) return {0.0, 0.0};
  const Vec3 e1 = mean.normalized(), e2 = axis.cross(e1);
  std::vector<double> angle;
  for (const int c : oc.inliers) {
    const Vec3 n = grid.normals[c].cast<double>();
    angle.push_back(std::atan2(n.dot(e2), n.dot(e1)) * 180.0 / 3.14159265358979323846);
  }
  std::sort(angle.begin(), angle.end());
  const std::size_t lo = angle.size() / 20, hi = angle.size() - 1 - angle.size() / 20;
  // The angles' standard deviation over the span: a uniform spread gives 1 / sqrt(12) = 0.29.
  double mean_a = 0, sq = 0;
  for (std::size_t k = lo; k <= hi; ++k) mean_a += angle[k];
  mean_a /= (hi - lo + 1);
  for (std::size_t k = lo; k <= hi; ++k) sq += (angle[k] - mean_a) * (angle[k] - mean_a);
  const double span = angle[hi] - angle[lo];
  return {span, span > 0 ? std::sqrt(sq / (hi - lo + 1)) / span : 0.0};
}

// One scene perceived and scored, and its cylinders' labels.
struct SceneRun {
  std::string name;
  Cloud cloud;
  OrganizedDetails d;
  PerceptionResult result;
  SceneMetrics m;
  std::vector<CylinderLabel> labels;
};

// What the range image shows along a pair's bridge (its BridgeSamples): per sample the measured
// surface is missing (no measurement: the near placeholder or nothing), behind the predicted tube
// top by more than `tol` (seen empty), at it, or in front (occluded); for the samples in front, the
// fitted cylinder owning that cell (the most frequent one that is neither end's), and how many lie
// less than 3 radii in front of the bridge's axis (the bridge would run through the occluder's
// body).
struct GapEvidence {
  double missing = 0, empty = 0, at = 0, front = 0, through = 0;
  int occluder = -1;
  // Per sample from a to b: '.' missing, 'e' empty, 'a' at the tube top, in front: 'A', 'B', ...
  // per occluding cylinder in order of appearance, '#' one of the pair's, '?' no cylinder's.
  std::string trace;
};

GapEvidence EvidenceAlong(const RangeImage& image, const OrganizedGrid& grid,
                          const std::vector<int>& inlier_of, const Vec3& a, const Vec3& oa,
                          const Vec3& b, const Vec3& ob, double radius, double tol, int ca,
                          int cb) {
  const int margin = (image.projection().width - grid.width) / 2;
  GapEvidence e;
  std::map<int, int> occluders;
  std::map<int, char> letter;
  int samples = 0;
  for (const Vec3& q : BridgeSamples(a, oa, b, ob)) {
    double u, v;
    if (!image.projection().Project(q, &u, &v)) continue;
    const int iu = static_cast<int>(std::lround(u)), iv = static_cast<int>(std::lround(v));
    const float depth = image.DepthAt(iu, iv);
    ++samples;
    const double top = q.z() - radius;
    if (!std::isfinite(depth) || depth < 0.02f) {
      ++e.missing;
      e.trace += '.';
    } else if (depth > top + tol) {
      ++e.empty;
      e.trace += 'e';
    } else if (depth >= top - tol) {
      ++e.at;
      e.trace += 'a';
    } else {
      ++e.front;
      if (q.z() - depth < 3 * radius) ++e.through;
      const int gu = iu - margin, gv = iv - margin;
      if (gu >= 0 && gv >= 0 && gu < grid.width && gv < grid.height) {
        const int owner = inlier_of[gv * grid.width + gu];
        if (owner >= 0 && owner != ca && owner != cb) {
          ++occluders[owner];
          if (!letter.count(owner)) letter[owner] = static_cast<char>('A' + letter.size() % 26);
          e.trace += letter[owner];
        } else {
          e.trace += owner >= 0 ? '#' : '?';
        }
      } else {
        e.trace += '?';
      }
    }
  }
  if (samples > 0) {
    e.missing /= samples;
    e.empty /= samples;
    e.at /= samples;
    e.front /= samples;
    e.through /= samples;
  }
  int best = 0;
  for (const auto& [c, count] : occluders) {
    if (count > best) {
      best = count;
      e.occluder = c;
    }
  }
  return e;
}

void WritePairs(const SceneRun& r, const OrganizedPipeline& pipeline, std::ofstream& pair_csv) {
  const std::string& name = r.name;
  const Cloud& cloud = r.cloud;
  const OrganizedDetails& d = r.d;
  const int n = static_cast<int>(d.cylinders.size());
  // Joined end pairs from the chains, and each cylinder's chain.
  std::set<std::pair<int, int>> joined;
  std::vector<int> chain_of(n, -1);
  for (std::size_t c = 0; c < d.chains.size(); ++c) {
    const JoinedTube& t = d.chains[c];
    for (const int k : t.cylinders) chain_of[k] = static_cast<int>(c);
    for (std::size_t k = 1; k < t.cylinders.size(); ++k) {
      const int ea = 2 * t.cylinders[k - 1] + (t.reversed[k - 1] ? 0 : 1);
      const int eb = 2 * t.cylinders[k] + (t.reversed[k] ? 1 : 0);
      joined.insert({std::min(ea, eb), std::max(ea, eb)});
    }
  }
  std::vector<int> inlier_of(d.grid.size(), -1);
  for (int i = 0; i < n; ++i) {
    for (const int c : d.cylinders[i].inliers) inlier_of[c] = i;
  }
  std::vector<Cylinder> cylinders;
  for (const auto& oc : d.cylinders) cylinders.push_back(oc.cylinder);
  const RangeImage image =
      JoiningRangeImage(cloud, d.grid, pipeline.params().joining.missing_pixels_cover);
  const JoiningParams& jp = pipeline.params().joining.paper;
  std::map<std::pair<int, int>, double> key;
  for (const JoinCandidate& c : ChainCandidates(cylinders, &image, jp, nullptr,
                                                MakeJoinTest(pipeline.params().joining.evidence))) {
    key[{std::min(c.a, c.b), std::max(c.a, c.b)}] = c.cost_m;
  }
  for (int ea = 0; ea < 2 * n; ++ea) {
    for (int eb = ea + 1; eb < 2 * n; ++eb) {
      if (ea / 2 == eb / 2) continue;
      const Cylinder &ca = cylinders[ea / 2], &cb = cylinders[eb / 2];
      const Vec3 &a = EndPoint(cylinders, ea), &b = EndPoint(cylinders, eb);
      const double euclid = (b - a).norm();
      if (euclid > jp.max_distance_m) continue;
      const Vec3 oa = Outward(cylinders, ea), ob = Outward(cylinders, eb);
      const bool visible = GapIsCovered(image, a, b, jp.visibility_radius_m);
      const double radius = 0.5 * (ca.radius_m + cb.radius_m);
      const double behind = GapBehindFraction(image, a, oa, b, ob, radius, jp.behind_tolerance_m);
      const double angular = AngularDistanceDeg(a, oa, b, ob);
      const GapEvidence e = EvidenceAlong(image, d.grid, inlier_of, a, oa, b, ob, radius,
                                          jp.behind_tolerance_m, ea / 2, eb / 2);
      const auto k = key.find({ea, eb});
      const int occ_label = e.occluder >= 0 ? r.labels[e.occluder].label : -2;
      const int occ_chain = e.occluder >= 0 ? chain_of[e.occluder] : -2;
      char row[1024];
      std::snprintf(row, sizeof row,
                    "%s,%d,%d,%d,%d,%.5f,%.1f,%.5f,%d,%.4f,%d,%.5f,%d,%d,%.3f,%.3f,%.3f,%.3f,%.3f,"
                    "%d,%d,%d,%s\n",
                    name.c_str(), ea, eb, r.labels[ea / 2].label, r.labels[eb / 2].label, euclid,
                    angular, AxisSkew(a, oa, b, ob), visible ? 1 : 0, behind,
                    joined.count({ea, eb}) ? 1 : 0, k == key.end() ? -1.0 : k->second,
                    chain_of[ea / 2], chain_of[eb / 2], e.missing, e.empty, e.at, e.front,
                    e.through, e.occluder, occ_label, occ_chain, e.trace.c_str());
      pair_csv << row;
    }
  }
}

void WritePerceived(const SceneRun& r, std::ofstream& perceived_csv) {
  const std::string& name = r.name;
  const OrganizedDetails& d = r.d;
  const PerceptionResult& result = r.result;
  const SceneMetrics& m = r.m;
  const std::vector<CylinderLabel>& labels = r.labels;
  const int n = static_cast<int>(d.cylinders.size());
  for (std::size_t j = 0; j < result.tubes.size(); ++j) {
    const PerceivedTube& pt = result.tubes[j];
    const PerceivedTubeMetrics& pm = m.perceived[j];
    std::set<int> tube_labels;
    std::string members;  // fitted cylinder:label in the tube's order ('?' a split piece)
    int bridges = 0;
    for (const Cylinder& c : pt.cylinders) {
      if (c.inlier_count == 0) {
        ++bridges;
        continue;
      }
      std::string member = "?";
      for (int i = 0; i < n; ++i) {
        const Cylinder& f = d.cylinders[i].cylinder;
        if ((f.centre - c.centre).norm() < 1e-9) {
          tube_labels.insert(labels[i].label);
          member = std::to_string(i) + ':' + std::to_string(labels[i].label);
        }
      }
      members += (members.empty() ? "" : " ") + member;
    }
    const int degree3 = static_cast<int>(GraphOf(pt).BranchPoints().size());
    perceived_csv << name << ',' << j << ',' << (pm.pure ? 1 : 0) << ',' << pt.cylinders.size()
                  << ',' << pm.cylinders_lying << ',' << bridges << ',' << tube_labels.size() << ','
                  << degree3 << ',' << pt.length_m << ',' << members << '\n';
  }
}

void WriteTubes(const SceneRun& r, std::ofstream& tube_csv) {
  const std::string& name = r.name;
  const Cloud& cloud = r.cloud;
  const OrganizedDetails& d = r.d;
  const SceneMetrics& m = r.m;
  const std::vector<CylinderLabel>& labels = r.labels;
  const int n = static_cast<int>(d.cylinders.size());
  // Per true tube, where its grid cells went: not valid (outlier, floor), in no region, in a
  // region whose cells are mostly another tube's, in a region but no cylinder's inlier, or
  // an inlier.
  const int cells = static_cast<int>(d.grid.size());
  std::vector<int> region_of(cells, -1), inlier_of(cells, -1);
  for (std::size_t r = 0; r < d.regions.size(); ++r) {
    for (const int c : d.regions[r]) region_of[c] = static_cast<int>(r);
  }
  for (int i = 0; i < n; ++i) {
    for (const int c : d.cylinders[i].inliers) inlier_of[c] = i;
  }
  std::vector<std::map<int, int>> region_labels(d.regions.size());
  auto label_of_cell = [&](int c) {
    const int l = cloud.labels[d.grid.InputIndex(c)];
    return l >= kLabelFirstTube ? l - kLabelFirstTube : -1;
  };
  for (std::size_t r = 0; r < d.regions.size(); ++r) {
    for (const int c : d.regions[r]) ++region_labels[r][label_of_cell(c)];
  }
  std::vector<std::array<int, 5>> fate(m.tubes.size(), std::array<int, 5>{0, 0, 0, 0, 0});
  for (int c = 0; c < cells; ++c) {
    if (d.grid.state[c] == CellState::kEmpty) continue;
    const int l = label_of_cell(c);
    if (l < 0 || l >= static_cast<int>(m.tubes.size())) continue;
    int k = 0;
    if (!d.grid.Valid(c)) {
      k = 0;
    } else if (region_of[c] < 0) {
      k = 1;
    } else if (inlier_of[c] >= 0) {
      k = 4;
    } else {
      const auto& rl = region_labels[region_of[c]];
      int mine = 0, total = 0;
      for (const auto& [lab, count] : rl) {
        total += count;
        if (lab == l) mine = count;
      }
      k = 2 * mine < total ? 2 : 3;
    }
    ++fate[l][k];
  }
  for (std::size_t t = 0; t < m.tubes.size(); ++t) {
    const TubeMetrics& tm = m.tubes[t];
    int cyls = 0;
    std::set<int> chains;
    for (int i = 0; i < n; ++i) {
      if (labels[i].label != static_cast<int>(t)) continue;
      ++cyls;
      for (std::size_t c = 0; c < d.chains.size(); ++c) {
        for (const int k : d.chains[c].cylinders) {
          if (k == i) chains.insert(static_cast<int>(c));
        }
      }
    }
    tube_csv << name << ',' << t << ',' << ToString(tm.status) << ',' << ToString(tm.reason) << ','
             << tm.visible_fraction << ',' << tm.visible_length_m << ',' << cyls << ','
             << chains.size() << ',' << tm.merged_tubes.size() << ',' << tm.coverage << ','
             << tm.pure_coverage << ',' << tm.best_single_coverage << ',' << tm.pure_tubes.size();
    for (const int f : fate[t]) tube_csv << ',' << f;
    tube_csv << '\n';
  }
}

void Audit(const fs::path& scene, const OrganizedPipeline& pipeline, bool with_bin,
           std::ofstream& cyl_csv, std::ofstream& pair_csv, std::ofstream& tube_csv,
           std::ofstream& perceived_csv) {
  const GroundTruth truth = ReadGroundTruth(scene / "truth.json");
  CloudReadOptions options;
  options.units = Units::kMetres;
  SceneRun r;
  r.cloud = ReadCloud(scene / "cloud.pcd", options);
  const BinModel bin = BinModelFromTruth(truth);
  r.result = pipeline.Run(r.cloud, with_bin ? &bin : nullptr, &r.d);
  r.m = Evaluate(truth, r.cloud, r.result);
  r.name = scene.filename().string();
  const std::string& name = r.name;
  const Cloud& cloud = r.cloud;
  const OrganizedDetails& d = r.d;
  const SceneMetrics& m = r.m;
  const int n = static_cast<int>(d.cylinders.size());
  std::vector<CylinderLabel>& labels = r.labels;
  labels.resize(n);
  for (int i = 0; i < n; ++i) {
    labels[i] = LabelOf(d.cylinders[i], d.grid, cloud);
    const Cylinder& c = d.cylinders[i].cylinder;
    const auto [arc_deg, arc_gap_deg] = NormalSpread(d.cylinders[i], d.grid);
    char row[512];
    std::snprintf(
        row, sizeof row,
        "%s,%d,%d,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.4f,%d,%d,%.3f,%d,%.3f,%.1f,%.3f,%d\n",
        name.c_str(), i, d.cylinders[i].segment, c.end0.x(), c.end0.y(), c.end0.z(), c.end1.x(),
        c.end1.y(), c.end1.z(), c.radius_m, c.length_m, c.inlier_count, labels[i].label,
        labels[i].share, labels[i].second, labels[i].second_share, arc_deg, arc_gap_deg,
        d.cylinders[i].end_cap ? 1 : 0);
    cyl_csv << row;
  }
  WritePairs(r, pipeline, pair_csv);
  WritePerceived(r, perceived_csv);
  WriteTubes(r, tube_csv);
  std::cerr << name << ": " << m.correct_count << " of " << m.visible_tube_count
            << " correct, merged " << m.merged_count << ", insufficient " << m.insufficient_count
            << ", pickable " << m.pickable_correct_count << "/" << m.pickable_count
            << ", false branches " << m.false_branches << ", micro-recall " << m.micro_recall
            << ", " << n << " cylinders, " << d.joining.joins << " joins, total "
            << r.result.summary.total_s << " s\n";
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::vector<std::string> args(argv + 1, argv + argc);
    OrganizedParams params;
    bool with_bin = false;
    std::size_t i = 0;
    for (; i < args.size(); ++i) {
      if (args[i] == "--params" && i + 1 < args.size()) {
        params = LoadOrganizedParams(args[++i]);
      } else if (args[i] == "--bin") {
        with_bin = true;
      } else {
        break;
      }
    }
    if (args.size() < i + 2) {
      std::cerr << "usage: tangle_join_audit [--params FILE] [--bin] OUT_DIR SCENE_DIR...\n";
      return 2;
    }
    const fs::path out = args[i++];
    fs::create_directories(out);
    std::ofstream cyl(out / "cylinders.csv"), pairs(out / "pairs.csv"), tubes(out / "tubes.csv");
    cyl << "scene,cyl,segment,x0,y0,z0,x1,y1,z1,radius,length,inliers,label,share,second,"
           "second_share,arc_deg,arc_gap_deg,end_cap\n";
    pairs
        << "scene,ea,eb,label_a,label_b,euclid,angular_deg,skew,visible,behind,joined,key,chain_a,"
           "chain_b,missing,empty,at,front,through,occluder,occluder_label,occluder_chain,trace\n";
    std::ofstream perceived(out / "perceived.csv");
    perceived << "scene,tube,pure,cylinders,lying,bridges,labels,branch_points,length,members\n";
    tubes << "scene,tube,status,reason,visible_fraction,visible_length,cylinders,chains,merged,"
             "coverage,pure_coverage,best_single,pure_tubes,cells_invalid,cells_no_region,"
             "cells_foreign_region,cells_unfitted,cells_inlier\n";
    const OrganizedPipeline pipeline(params);
    for (; i < args.size(); ++i) Audit(args[i], pipeline, with_bin, cyl, pairs, tubes, perceived);
    return 0;
  } catch (const InputError& e) {
    std::cerr << "tangle_join_audit: " << e.what() << "\n";
    return 2;
  }
}
