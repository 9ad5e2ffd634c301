// Why picks fail (docs/picking.md, "What the entangled picks are"): clears bins with one policy
// and, for every pick that was not a success, takes the entanglement truth of the pile the pick
// was made on (one lift test per tube, ComputeEntanglement) and the contact geometry of the
// target with every tube the lift raised. One CSV row per such pick on stdout, counts on
// stderr. A development tool, never a test.
// With a fifth argument, every cycle's perceived tubes go to that CSV file with their features
// (occlusion, depth order at crossings, length, height) and the truth of the tube each lies on.
// A sixth argument names the lift motion (picking.h ParseLiftMotion; default straight), used for
// the clearing's picks and the truth's lift tests alike.
// Usage: tangle_pick_audit POLICY [first seed (default 1)] [seeds (default 10)] [spec] [features
// or -] [motion]
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "tangle/perception/grasping.h"
#include "tangle/picking/clearing.h"
#include "tangle/scenes/data_dir.h"
#include "tangle/scenes/io.h"

namespace {

using tangle::Vec3;

/// [m] sampling step along a centreline.
constexpr double kStep_m = 0.005;
/// [m] two surfaces this close are in contact (settled contacts sit within Bullet's margins;
/// a few mm more catches the contact a pile's creep opened).
constexpr double kContactGap_m = 0.003;
/// [m] contact samples this far apart along the target are separate contacts.
constexpr double kContactSplit_m = 0.03;
/// [m] a tube with a node this close to a wall (surface to wall) lies against it.
constexpr double kWallGap_m = 0.005;
/// [rad] the target's axis turning this much within kBendSpan_m of a contact: at a bend.
constexpr double kBendAngle_rad = 0.35;
constexpr double kBendSpan_m = 0.04;

struct Sample {
  Vec3 p;
  Vec3 dir;
  double s;  ///< [m] arclength along the chain
};

std::vector<Sample> Centreline(const tangle::TubeTruth& tube) {
  const std::vector<Vec3> nodes = tube.NodesWorld();
  std::vector<Sample> out;
  double s0 = 0.0;
  for (const auto& seg : tube.geometry.segments) {
    const Vec3 a = nodes[seg[0]], b = nodes[seg[1]];
    const double len = (b - a).norm();
    const int n = std::max(1, static_cast<int>(std::ceil(len / kStep_m)));
    for (int k = 0; k <= n; ++k) {
      out.push_back({a + (b - a) * (static_cast<double>(k) / n), (b - a) / len, s0 + len * k / n});
    }
    s0 += len;
  }
  return out;
}

std::size_t Nearest(const std::vector<Sample>& line, const Vec3& p) {
  std::size_t best = 0;
  for (std::size_t k = 1; k < line.size(); ++k) {
    if ((line[k].p - p).squaredNorm() < (line[best].p - p).squaredNorm()) best = k;
  }
  return best;
}

/// One contact of the target with another tube: where along the target, and whether the
/// other tube lies above it there.
struct Contact {
  double s_target = 0.0;
  bool other_above = false;
  bool at_bend = false;
};

std::vector<Contact> Contacts(const std::vector<Sample>& t, const std::vector<Sample>& o,
                              double reach) {
  std::vector<std::pair<std::size_t, std::size_t>> close;
  for (std::size_t i = 0; i < t.size(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    std::size_t bj = 0;
    for (std::size_t j = 0; j < o.size(); ++j) {
      const double d = (t[i].p - o[j].p).norm();
      if (d < best) {
        best = d;
        bj = j;
      }
    }
    if (best < reach) close.push_back({i, bj});
  }
  std::vector<Contact> contacts;
  std::size_t k = 0;
  while (k < close.size()) {
    std::size_t end = k, deepest = k;
    double depth = std::numeric_limits<double>::infinity();
    while (end < close.size() &&
           (end == k || t[close[end].first].s - t[close[end - 1].first].s < kContactSplit_m)) {
      const double d = (t[close[end].first].p - o[close[end].second].p).norm();
      if (d < depth) {
        depth = d;
        deepest = end;
      }
      ++end;
    }
    const Sample& a = t[close[deepest].first];
    Contact c;
    c.s_target = a.s;
    c.other_above = o[close[deepest].second].p.z() > a.p.z();
    for (const Sample& q : t) {
      if (std::abs(q.s - a.s) <= kBendSpan_m &&
          std::acos(std::clamp(q.dir.dot(a.dir), -1.0, 1.0)) > kBendAngle_rad) {
        c.at_bend = true;
      }
    }
    contacts.push_back(c);
    k = end;
  }
  return contacts;
}

bool AgainstWall(const tangle::TubeTruth& tube, const tangle::Bin& bin) {
  const double r = tube.geometry.radius_m;
  for (const Vec3& p : tube.NodesWorld()) {
    if (0.5 * bin.length_m - std::abs(p.x()) - r < kWallGap_m ||
        0.5 * bin.width_m - std::abs(p.y()) - r < kWallGap_m) {
      return true;
    }
  }
  return false;
}

/// How a raised neighbour was held to the target.
std::string Relation(const std::vector<Contact>& contacts, bool wall) {
  std::string r;
  if (contacts.empty()) {
    r = "no_contact";
  } else {
    int above = 0, below = 0, bend = 0;
    for (const Contact& c : contacts) {
      (c.other_above ? above : below) += 1;
      bend += c.at_bend;
    }
    if (above > 0 && below > 0) {
      r = "over_and_under";
    } else if (above > 1) {
      r = "across_twice";
    } else if (above == 1) {
      r = "across";
    } else {
      r = "under";
    }
    if (bend > 0) r += "_at_bend";
  }
  if (wall) r += "+wall";
  return r;
}

/// Per perceived tube of the cycle (those with candidates): its features as the cloud shows
/// them and the truth of the tube it lies on, one CSV row each, to compare rankings offline.
void WriteFeatures(const tangle::CycleView& v, const tangle::EntanglementTruth& truth, int seed,
                   std::FILE* out) {
  const tangle::Pose& T = v.pile.sensor.T_world_camera;
  const auto& tubes = v.perceived.tubes;
  std::vector<int> rank(tubes.size(), -1);
  int next = 0;
  for (int c : v.order) {
    const int pt = v.candidates[static_cast<std::size_t>(c)].tube;
    if (rank[static_cast<std::size_t>(pt)] < 0) rank[static_cast<std::size_t>(pt)] = next++;
  }
  // Depth order at crossings, as the ranking sees it (TubesOver's pairs).
  const std::vector<std::vector<char>> over =
      tangle::TubesLyingOver(v.perceived, T.linear().transpose() * Vec3::UnitZ());
  for (std::size_t t = 0; t < tubes.size(); ++t) {
    if (rank[t] < 0) continue;
    double occlusion = 0.0, top = -1.0;
    for (const auto& c : v.candidates) {
      if (c.tube != static_cast<int>(t)) continue;
      occlusion = c.tube_occlusion;
      top = std::max(top, (T * c.point).z());
    }
    int under = 0, above = 0;
    for (std::size_t o = 0; o < tubes.size(); ++o) {
      under += over[o][t];
      above += over[t][o];
    }
    const int b = v.believed[t];
    bool covered = false;
    for (const auto& pair : truth.pairs) {
      if ((pair.a == b || pair.b == b) && pair.on_top_of >= 0 && pair.on_top_of != b)
        covered = true;
    }
    std::fprintf(
        out, "%d,%d,%d,%d,%d,%d,%.4f,%.4f,%zu,%d,%d,%.4f,%d,%d\n", seed, v.row.index,
        static_cast<int>(t), rank[t], b,
        b >= 0 ? static_cast<int>(truth.free_to_lift[static_cast<std::size_t>(b)]) : 0, occlusion,
        tubes[t].length_m, tubes[t].cylinders.size(), under, above, top, static_cast<int>(covered),
        b >= 0
            ? static_cast<int>(AgainstWall(v.pile.tubes[static_cast<std::size_t>(b)], v.pile.bin))
            : 0);
  }
}

/// The ranking's tubes in order as "occlusion:flags" (F free to lift, C covered in the truth,
/// W against a wall), and the rank (0 = chosen) of the first that lies on a free tube, -1 none.
std::string RankingText(const tangle::CycleView& v, const tangle::EntanglementTruth& truth,
                        int* first_free) {
  std::vector<int> seen;
  std::string ranking;
  *first_free = -1;
  for (int c : v.order) {
    const auto& cand = v.candidates[static_cast<std::size_t>(c)];
    if (std::find(seen.begin(), seen.end(), cand.tube) != seen.end()) continue;
    seen.push_back(cand.tube);
    const int b = v.believed[static_cast<std::size_t>(cand.tube)];
    const bool free = b >= 0 && truth.free_to_lift[static_cast<std::size_t>(b)];
    if (free && *first_free < 0) *first_free = static_cast<int>(seen.size()) - 1;
    bool cov = false;
    for (const auto& pair : truth.pairs) {
      if ((pair.a == b || pair.b == b) && pair.on_top_of >= 0 && pair.on_top_of != b) cov = true;
    }
    char buf[64];
    std::snprintf(
        buf, sizeof buf, "%s%.3f:%s%s%s", ranking.empty() ? "" : " ", cand.tube_occlusion,
        free ? "F" : "", cov ? "C" : "",
        b >= 0 && AgainstWall(v.pile.tubes[static_cast<std::size_t>(b)], v.pile.bin) ? "W" : "");
    ranking += buf;
  }
  return ranking;
}

/// How the raised tube `id` lay on the target `t` (pile index), and where the grasp was.
struct RiserFacts {
  std::string how = "-", on_top = "-", carried = "-", side = "-";
  double to_contact = std::nan("");
};

RiserFacts Riser(const tangle::CycleView& v, const tangle::EntanglementTruth& truth, int t, int id,
                 double s_grasp, double s_centre) {
  RiserFacts f;
  if (id < 0) return f;
  const auto& tubes = v.pile.tubes;
  const int j = static_cast<int>(std::find(v.id_of.begin(), v.id_of.end(), id) - v.id_of.begin());
  const std::vector<Contact> cs =
      Contacts(Centreline(tubes[t]), Centreline(tubes[j]),
               tubes[t].geometry.radius_m + tubes[j].geometry.radius_m + kContactGap_m);
  f.how = Relation(cs, AgainstWall(tubes[j], v.pile.bin));
  f.on_top = "no";
  for (const auto& pair : truth.pairs) {
    if ((pair.a == t && pair.b == j) || (pair.a == j && pair.b == t)) {
      f.on_top = pair.on_top_of == j ? "yes" : pair.on_top_of == t ? "target_on_it" : "no";
    }
  }
  const auto& lifted = v.row.lifted_ids;
  f.carried = std::find(lifted.begin(), lifted.end(), id) != lifted.end() ? "lifted" : "dragged";
  double best = std::numeric_limits<double>::infinity();
  for (const Contact& c : cs) {
    if (std::abs(c.s_target - s_grasp) < std::abs(best)) best = c.s_target - s_grasp;
  }
  if (!cs.empty()) {
    f.to_contact = std::abs(best);
    const double c_rel = s_grasp + best - s_centre, g_rel = s_grasp - s_centre;
    f.side = f.to_contact < 0.03          ? "at_contact"
             : (c_rel > 0) == (g_rel > 0) ? "contact_side"
                                          : "far_side";
  }
  return f;
}

/// One CSV row per raised tube of a failed pick (one row with riser -1 when none rose).
void AuditFailedPick(const tangle::CycleView& v, const tangle::EntanglementTruth& truth, int seed,
                     std::map<std::string, int>* counts) {
  const tangle::PickRow& row = v.row;
  const auto& tubes = v.pile.tubes;
  const int t =
      static_cast<int>(std::find(v.id_of.begin(), v.id_of.end(), row.target_id) - v.id_of.begin());
  std::string covered;
  for (const auto& pair : truth.pairs) {
    const int other = pair.a == t ? pair.b : pair.b == t ? pair.a : -1;
    if (other >= 0 && pair.on_top_of == other) {
      covered += (covered.empty() ? "" : " ") + std::to_string(v.id_of[other]);
    }
  }
  int free_tubes = 0;
  for (bool f : truth.free_to_lift) free_tubes += f;
  int first_free = -1;
  const std::string ranking = RankingText(v, truth, &first_free);
  const std::vector<Sample> lt = Centreline(tubes[t]);
  const double s_grasp = lt[Nearest(lt, row.grasp_point_world)].s;
  const double s_centre = lt[Nearest(lt, tubes[t].T_world_tube.translation())].s;
  std::vector<int> risers = row.dragged_ids;
  for (int id : row.lifted_ids) {
    if (id != row.target_id) risers.push_back(id);
  }
  if (risers.empty()) risers.push_back(-1);
  const std::string of = " (" + row.outcome + ")";
  ++(*counts)[std::string("free tube available: ") + (free_tubes > 0 ? "yes" : "no") + of];
  ++(*counts)[std::string("target free_to_lift: ") + (truth.free_to_lift[t] ? "yes" : "no") + of];
  ++(*counts)[std::string("target covered in truth: ") + (covered.empty() ? "no" : "yes") + of];
  for (int id : risers) {
    const RiserFacts f = Riser(v, truth, t, id, s_grasp, s_centre);
    if (id >= 0 && row.outcome == "entangled") {
      ++(*counts)["entangled riser: " + f.how];
      ++(*counts)["entangled grasp: " + f.side];
    }
    std::printf("%d,%d,%s,%d,%d,%.3f,%d,%s,%d,%d,%.3f,%d,%s,%s,%s,%.3f,%s,%s\n", seed, row.index,
                row.outcome.c_str(), row.tubes_in_bin, row.target_id, row.tube_occlusion,
                static_cast<int>(truth.free_to_lift[t]), covered.empty() ? "-" : covered.c_str(),
                free_tubes, first_free, std::abs(s_grasp - s_centre), id, f.how.c_str(),
                f.on_top.c_str(), f.carried.c_str(), f.to_contact, f.side.c_str(), ranking.c_str());
  }
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(
        stderr,
        "usage: tangle_pick_audit POLICY [first_seed] [seeds] [spec] [features|-] [motion]\n");
    return 2;
  }
  tangle::ClearOptions options;
  options.policy = argv[1];
  const int first_seed = argc > 2 ? std::atoi(argv[2]) : 1;
  const int seeds = argc > 3 ? std::max(1, std::atoi(argv[3])) : 10;
  const std::string spec_name = argc > 4 ? argv[4] : "paper_bin_10";
  const tangle::SceneSpec base =
      tangle::ReadSceneSpec(tangle::DataDir() / "specs" / (spec_name + ".json"));
  std::printf(
      "seed,pick,outcome,tubes,target,target_occlusion,target_free,covered_by,free_tubes,"
      "first_free_rank,grasp_from_centre_m,riser,riser_how,riser_on_top_in_truth,riser_carried,"
      "grasp_to_riser_contact_m,grasp_side,ranking\n");
  if (argc > 6) options.pick.motion = tangle::ParseLiftMotion(argv[6], "motion");
  std::FILE* features =
      argc > 5 && std::string(argv[5]) != "-" ? std::fopen(argv[5], "w") : nullptr;
  if (features != nullptr) {
    std::fprintf(features,
                 "seed,pick,tube,rank,pile,free,occlusion,length_m,cylinders,under,over,top_m,"
                 "covered,wall\n");
  }
  std::map<std::string, int> counts;
  for (int k = 0; k < seeds; ++k) {
    tangle::SceneSpec spec = base;
    spec.seed = static_cast<std::uint64_t>(first_seed + k);
    auto inspect = [&](const tangle::CycleView& v) {
      const tangle::PickRow& row = v.row;
      ++counts["picks"];
      ++counts["outcome " + row.outcome];
      if (features == nullptr && (row.outcome == "success" || row.target_id < 0)) return;
      const auto& tubes = v.pile.tubes;
      const tangle::EntanglementTruth truth =
          tangle::ComputeEntanglement(tubes, v.pile.bin, spec.physics, options.pick);
      if (features != nullptr) WriteFeatures(v, truth, first_seed + k, features);
      if (row.outcome == "success" || row.target_id < 0) return;
      AuditFailedPick(v, truth, first_seed + k, &counts);
    };
    tangle::RunClearing(spec, options, {}, {}, inspect);
  }
  for (const auto& [name, n] : counts) std::fprintf(stderr, "%s: %d\n", name.c_str(), n);
  if (features != nullptr) std::fclose(features);
  return 0;
}
