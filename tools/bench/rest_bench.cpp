// Whether tangle's piles come to rest (docs/physics.md): for 10 and 30 bent tubes over N
// seeds, the settle time (thread CPU and simulated), how many scenes were re-dropped and how
// many ended without meeting the rest criterion; the creep of each settled 30-tube pile left
// alone for 2 s (farthest node in mm: of the farthest tube, median and max over the seeds, and
// the largest per-pile median tube; 0 for 10 tubes); the deepest overlap of the true tube
// surfaces in the settled piles (the physics compound approximates them); and the
// resettle of the shipped Leão 2022 scenes (median and p90 of the farthest-node motion over all
// their tubes), beside each scene's upstream contacts (deepest overlap, tubes touching nothing).
// Usage: rest_bench [--seeds N] [--first-seed S] [--leao DIR | --no-leao] [--no-creep]
//                   [--restart] [--hold S] [FIELD=VALUE ...]
// --hold sets the creep test's hold time (default 2 s). --restart takes the restart creep of
// each 30-tube pile apart (DiagnoseRestart): its motion and fastest body over the last 0.5 s
// before Bullet put it to sleep, and its creep when woken in its own world with the contacts
// kept, their impulses cleared, the manifolds cleared, beside the creep in a new world
// (HoldPile); one line per seed, then median / max over the seeds.
// FIELD=VALUE sets a physics field of the spec (e.g. rate_hz=480 solver_iterations=10),
// parsed as the spec file would be.
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_util.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/geometry.h"
#include "tangle/scenes/io.h"
#include "tangle/scenes/leao2022.h"
#include "tangle/scenes/scene_spec.h"
#include "tangle/sim/physics.h"
#include "tangle/sim/physics_diagnostics.h"
#include "tangle/sim/tube_generator.h"

namespace {

/// The creep test's hold time [s]: a settled pile left alone for 2 s (docs/physics.md).
constexpr double kHold_s = 2.0;

using tangle::bench::Median;
using tangle::bench::ThreadCpuSeconds;

double Max(const std::vector<double>& v) {
  return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end());
}

struct Options {
  int seeds = 10;
  int first_seed = 1;
  std::string leao = TANGLE_SOURCE_DIR "/../shared/datasets/leao2022";
  bool creep = true;
  bool restart = false;
  double hold_s = kHold_s;
  tangle::PhysicsParams physics;
};

Options Parse(int argc, char** argv) {
  Options o;
  std::string fields;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--seeds" && i + 1 < argc) {
      o.seeds = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--first-seed" && i + 1 < argc) {
      o.first_seed = std::atoi(argv[++i]);
    } else if (a == "--leao" && i + 1 < argc) {
      o.leao = argv[++i];
    } else if (a == "--no-leao") {
      o.leao.clear();
    } else if (a == "--hold" && i + 1 < argc) {
      o.hold_s = std::atof(argv[++i]);
    } else if (a == "--restart") {
      o.restart = true;
    } else if (a == "--no-creep") {
      o.creep = false;
    } else if (const auto eq = a.find('='); eq != std::string::npos) {
      fields += (fields.empty() ? "" : ", ") + std::string("\"") + a.substr(0, eq) +
                "\": " + a.substr(eq + 1);
    } else {
      throw tangle::InputError("rest_bench: unknown argument " + a);
    }
  }
  o.physics =
      tangle::SceneSpecFromJsonText("{\"physics\": {" + fields + "}}", "command line").physics;
  return o;
}

/// Deepest overlap [m] of the true tube surfaces of a settled pile (the generator's
/// centrelines, not the physics compound): between two tubes, and into the floor.
double TrueOverlap(const std::vector<tangle::TubeGeometry>& tubes,
                   const std::vector<tangle::Pose>& poses) {
  double deepest = 0.0;
  std::vector<std::vector<tangle::Vec3>> nodes(tubes.size());
  for (std::size_t i = 0; i < tubes.size(); ++i) {
    nodes[i] = tubes[i].NodesIn(poses[i]);
    for (const tangle::Vec3& q : nodes[i]) deepest = std::max(deepest, tubes[i].radius_m - q.z());
  }
  for (std::size_t i = 0; i < tubes.size(); ++i) {
    for (std::size_t j = i + 1; j < tubes.size(); ++j) {
      for (const auto& a : tubes[i].segments) {
        for (const auto& b : tubes[j].segments) {
          const double d = tangle::SegmentSegmentDistance(nodes[i][a[0]], nodes[i][a[1]],
                                                          nodes[j][b[0]], nodes[j][b[1]]);
          deepest = std::max(deepest, tubes[i].radius_m + tubes[j].radius_m - d);
        }
      }
    }
  }
  return deepest;
}

/// The spec of a bench row: `count` bent tubes in a paper bin `bin_height_m` deep.
tangle::SceneSpec RowSpec(const Options& o, int count, double bin_height_m) {
  tangle::SceneSpec spec;
  spec.physics = o.physics;
  spec.tubes.count = count;
  spec.bin.height_m = bin_height_m;
  return spec;
}

/// The --restart rows: one line per 30-tube seed (farthest node in mm, speeds in mm/s and
/// rad/s), then median and max over the seeds of each column.
void RestartRows(const Options& o) {
  using tangle::RestartContacts;
  const tangle::SceneSpec spec = RowSpec(o, 30, 0.30);
  std::printf("restart creep of 30-tube piles over %g s, farthest node [mm]\n", o.hold_s);
  std::printf("%6s %10s %10s %10s %10s %10s %10s %10s\n", "seed", "last_mm", "last_v", "last_w",
              "kept", "no_impulse", "cleared", "new_world");
  std::vector<std::vector<double>> cols(7);
  for (int s = o.first_seed; s < o.first_seed + o.seeds; ++s) {
    const auto seed = static_cast<std::uint64_t>(s);
    const auto tubes = tangle::GenerateTubes(spec.tubes, seed);
    std::vector<double> row;
    std::vector<tangle::Pose> settled;
    for (const RestartContacts c : {RestartContacts::kKept, RestartContacts::kImpulsesCleared,
                                    RestartContacts::kManifoldsCleared}) {
      const auto d = tangle::DiagnoseRestart(tubes, spec.bin, spec.physics, seed, c, o.hold_s);
      if (row.empty()) {
        row = {Max(d.window_node_motion_m) * 1e3, d.window_max_speed_m_s * 1e3,
               d.window_max_angular_rad_s};
        settled = d.settle.T_world_tube;
      }
      row.push_back(Max(d.woken_node_motion_m) * 1e3);
    }
    const auto held = tangle::HoldPile(tubes, settled, spec.bin, spec.physics, o.hold_s);
    row.push_back(Max(held.max_node_displacement_m) * 1e3);
    std::printf("%6d %10.3f %10.3f %10.4f %10.3f %10.3f %10.3f %10.3f\n", s, row[0], row[1], row[2],
                row[3], row[4], row[5], row[6]);
    for (std::size_t k = 0; k < cols.size(); ++k) cols[k].push_back(row[k]);
  }
  for (const bool median : {true, false}) {
    std::printf("%6s", median ? "median" : "max");
    for (std::size_t k = 0; k < cols.size(); ++k) {
      std::printf(k == 2 ? " %10.4f" : " %10.3f", median ? Median(cols[k]) : Max(cols[k]));
    }
    std::printf("\n");
  }
}

void SettleRows(const Options& o) {
  std::printf("%6s %6s %8s %8s %8s %8s %8s %9s %9s %9s %9s %10s\n", "tubes", "bin_m", "cpu_med",
              "cpu_max", "sim_med", "sim_max", "redrops", "unsettled", "creep_med", "creep_max",
              "tube_max", "overlap_mm");
  struct Row {
    int count;
    double bin_height_m;
  };
  for (const Row row : {Row{10, 0.20}, Row{30, 0.30}}) {
    const tangle::SceneSpec spec = RowSpec(o, row.count, row.bin_height_m);
    std::vector<double> cpu, sim, creep, tube_creep;
    double overlap = 0.0;
    int redrops = 0, unsettled = 0;
    for (int s = o.first_seed; s < o.first_seed + o.seeds; ++s) {
      const auto seed = static_cast<std::uint64_t>(s);
      const auto tubes = tangle::GenerateTubes(spec.tubes, seed);
      const double cpu0 = ThreadCpuSeconds();
      const auto r = tangle::SettleTubes(tubes, spec.bin, spec.physics, seed);
      cpu.push_back(ThreadCpuSeconds() - cpu0);
      sim.push_back(r.report.simulated_time_s);
      redrops += r.report.retries;
      unsettled += r.report.settled ? 0 : 1;
      if (!r.report.settled || r.report.retries > 0) {
        std::printf("  %d tubes, seed %d: %s after %.2f s, %d re-drops%s%s\n", row.count, s,
                    r.report.settled ? "at rest" : "not at rest", r.report.simulated_time_s,
                    r.report.retries, r.report.note.empty() ? "" : ": ", r.report.note.c_str());
      }
      overlap = std::max(overlap, TrueOverlap(tubes, r.T_world_tube));
      if (o.creep && row.count == 30) {
        const auto held = tangle::HoldPile(tubes, r.T_world_tube, spec.bin, spec.physics, o.hold_s);
        creep.push_back(Max(held.max_node_displacement_m));
        tube_creep.push_back(tangle::SummarizeMotion(held.max_node_displacement_m).median_m);
      }
    }
    std::printf("%6d %6.2f %8.3f %8.3f %8.2f %8.2f %8d %9d %9.2f %9.2f %9.2f %10.3f\n", row.count,
                row.bin_height_m, Median(cpu), Max(cpu), Median(sim), Max(sim), redrops, unsettled,
                Median(creep) * 1e3, Max(creep) * 1e3, Max(tube_creep) * 1e3, overlap * 1e3);
  }
}

/// The upstream contacts of one imported pile, before any simulation: the deepest overlap
/// between two tube surfaces and between a tube and the bin's floor or inner walls (nodes
/// below the rim only) [m], and how many tubes touch nothing within kTouch_m (floating: they
/// must fall under any physics).
struct UpstreamContacts {
  double tube_tube_m = 0.0;
  double tube_bin_m = 0.0;
  int floating = 0;
};

constexpr double kTouch_m = 0.001;

UpstreamContacts CheckUpstream(const tangle::GroundTruth& truth) {
  UpstreamContacts c;
  const std::size_t n = truth.tubes.size();
  std::vector<double> nearest(n, 1e9);
  std::vector<std::vector<tangle::Vec3>> nodes(n);
  for (std::size_t i = 0; i < n; ++i) nodes[i] = truth.tubes[i].NodesWorld();
  const tangle::Bin& bin = truth.bin;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = truth.tubes[i].geometry.radius_m;
    for (const tangle::Vec3& q : nodes[i]) {
      // Floor and the four inner wall faces (a node's capsule end is the nearest point);
      // a node above the rim may lie over a wall.
      std::vector<double> gaps = {q.z() - r};
      if (q.z() < bin.height_m) {
        gaps.push_back(0.5 * bin.length_m - std::abs(q.x()) - r);
        gaps.push_back(0.5 * bin.width_m - std::abs(q.y()) - r);
      }
      for (double gap : gaps) {
        nearest[i] = std::min(nearest[i], gap);
        c.tube_bin_m = std::max(c.tube_bin_m, -gap);
      }
    }
    for (std::size_t j = i + 1; j < n; ++j) {
      const double rj = truth.tubes[j].geometry.radius_m;
      for (const auto& a : truth.tubes[i].geometry.segments) {
        for (const auto& b : truth.tubes[j].geometry.segments) {
          const double gap = tangle::SegmentSegmentDistance(nodes[i][a[0]], nodes[i][a[1]],
                                                            nodes[j][b[0]], nodes[j][b[1]]) -
                             r - rj;
          nearest[i] = std::min(nearest[i], gap);
          nearest[j] = std::min(nearest[j], gap);
          c.tube_tube_m = std::max(c.tube_tube_m, -gap);
        }
      }
    }
  }
  for (double g : nearest) c.floating += g > kTouch_m ? 1 : 0;
  return c;
}

void LeaoRows(const Options& o) {
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  for (const auto& set : fs::directory_iterator(o.leao)) {
    if (!set.is_directory()) continue;
    for (const auto& f : fs::directory_iterator(set.path())) {
      if (f.path().extension() == ".txt") files.push_back(f.path());
    }
  }
  std::sort(files.begin(), files.end());
  std::vector<double> all;
  int at_rest = 0;
  std::printf("%-10s %6s %9s %9s %9s %8s %7s %9s %10s %8s\n", "leao", "tubes", "median_mm",
              "p90_mm", "max_mm", "sim_s", "at_rest", "pen_tt_mm", "pen_bin_mm", "floating");
  for (const fs::path& f : files) {
    const tangle::GroundTruth truth = tangle::ReadLeaoScene(f);
    std::vector<tangle::TubeGeometry> tubes;
    std::vector<tangle::Pose> poses;
    for (const auto& t : truth.tubes) {
      tubes.push_back(t.geometry);
      poses.push_back(t.T_world_tube);
    }
    const auto r = tangle::Resettle(tubes, poses, truth.bin, o.physics);
    const auto rep = tangle::SummarizeMotion(r.max_node_displacement_m);
    all.insert(all.end(), r.max_node_displacement_m.begin(), r.max_node_displacement_m.end());
    at_rest += r.report.settled ? 1 : 0;
    const std::string name = f.parent_path().filename().string() + "/" + f.filename().string();
    const UpstreamContacts up = CheckUpstream(truth);
    std::printf("%-10s %6zu %9.1f %9.1f %9.1f %8.2f %7s %9.2f %10.2f %8d\n", name.c_str(),
                tubes.size(), rep.median_m * 1e3, rep.p90_m * 1e3, rep.max_m * 1e3,
                r.report.simulated_time_s, r.report.settled ? "yes" : "no", up.tube_tube_m * 1e3,
                up.tube_bin_m * 1e3, up.floating);
  }
  const auto rep = tangle::SummarizeMotion(all);
  std::printf("%-10s %6zu %9.1f %9.1f %9.1f %8s %4d/%zu\n", "all", all.size(), rep.median_m * 1e3,
              rep.p90_m * 1e3, rep.max_m * 1e3, "", at_rest, files.size());
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Options o = Parse(argc, argv);
    std::printf(
        "rest_bench: seeds %d..%d, %g Hz, %d iterations (CPU in s; creep median/max mm "
        "over %g s)\n",
        o.first_seed, o.first_seed + o.seeds - 1, o.physics.rate_hz, o.physics.solver_iterations,
        o.hold_s);
    SettleRows(o);
    if (o.restart) RestartRows(o);
    if (!o.leao.empty()) LeaoRows(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rest_bench: %s\n", e.what());
    return 2;
  }
  return 0;
}
