// `tangle clear SPEC -o DIR`: closed-loop bin clearing. The loop lives in the
// picking library (tangle/picking/clearing.h); this file parses flags and prints.
#include <tbb/global_control.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>

#include "cli_util.h"
#include "commands.h"
#include "tangle/picking/clear_bench.h"
#include "tangle/picking/clearing.h"
#include "tangle/report/report.h"
#include "tangle/scenes/data_dir.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"

namespace tangle::cli {

namespace {

std::string IdList(const std::vector<int>& ids) {
  std::string s;
  for (int id : ids) s += (s.empty() ? "" : ",") + std::to_string(id);
  return s.empty() ? "-" : s;
}

/// Per-cycle frames go to a hidden folder beside the output while the loop runs and are moved
/// to DIR/frames at the end, so an interrupted run leaves no half-written DIR.
class FrameWriter {
 public:
  explicit FrameWriter(const std::filesystem::path& out) {
    const std::filesystem::path abs = std::filesystem::absolute(out);
    tmp_ = abs.parent_path() /
           ("." + abs.filename().string() + ".frames.tmp-" + std::to_string(::getpid()));
    std::filesystem::remove_all(tmp_);
    std::filesystem::create_directories(tmp_);
  }
  ~FrameWriter() {
    std::error_code ec;
    if (!tmp_.empty()) std::filesystem::remove_all(tmp_, ec);
  }
  FrameWriter(const FrameWriter&) = delete;
  FrameWriter& operator=(const FrameWriter&) = delete;

  /// pick_NNN_depth.png (16-bit, 0.1 mm) and pick_NNN_cloud.ply (camera frame, m).
  void Write(const PickRow& row, const Capture& capture) const {
    char stem[32];
    std::snprintf(stem, sizeof stem, "pick_%03d", row.index);
    WriteDepthPng16(tmp_ / (std::string(stem) + "_depth.png"), capture.width, capture.height,
                    capture.depth_m);
    WritePly(tmp_ / (std::string(stem) + "_cloud.ply"), ViewOf(capture));
  }

  /// Moves the frames to `out`/frames (replacing an older one).
  void MoveInto(const std::filesystem::path& out) {
    const std::filesystem::path dest = out / "frames";
    std::filesystem::remove_all(dest);
    std::filesystem::rename(tmp_, dest);
    tmp_.clear();
  }

 private:
  std::filesystem::path tmp_;
};

std::vector<std::string> SplitCommas(const std::string& text) {
  std::vector<std::string> parts;
  std::string cur;
  for (char c : text + ",") {
    if (c == ',') {
      if (!cur.empty()) parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  return parts;
}

/// OUT/clear_bench.png by tools/plot_clear_bench.sh (gnuplot); without gnuplot a message, the
/// CSV and markdown are written either way.
void PlotClearBench(const ClearBenchOptions& o, const std::string& out) {
  std::string specs, policies, pipelines;
  for (const auto& s : o.specs) specs += (specs.empty() ? "" : ",") + s.name;
  for (const auto& p : o.policies) policies += (policies.empty() ? "" : ",") + p;
  for (const auto& p : o.pipelines) pipelines += (pipelines.empty() ? "" : ",") + p;
  std::string motions;
  for (const auto& m : o.motions) motions += (motions.empty() ? "" : ",") + m;
  std::string caption = specs + ", seeds " + std::to_string(o.base_seed) + "-" +
                        std::to_string(o.base_seed + static_cast<std::uint64_t>(o.seeds) - 1) +
                        ", policies " + policies + ", pipelines " + pipelines + ", gripper " +
                        o.gripper + ", motions " + motions + "; " + MachineAndDate();
  caption.erase(std::remove(caption.begin(), caption.end(), '\''), caption.end());
  const std::filesystem::path script = DataDir() / "scripts" / "plot_clear_bench.sh";
  const std::string cmd = "sh '" + script.string() + "' '" + out + "' '" + caption + "'";
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "bench: no plot: %s failed (is gnuplot installed?)\n",
                 script.string().c_str());
  }
}

}  // namespace

void RunClearBenchCommand(const ClearBenchFlags& flags, const std::string& pipelines, int seeds,
                          std::uint64_t base_seed, const std::string& out) {
  ClearBenchOptions o;
  o.policies = SplitCommas(flags.policies);
  o.pipelines = SplitCommas(pipelines);
  o.motions = SplitCommas(flags.motions);
  if (o.motions.empty()) throw InputError("--motions: no motion given");
  for (const auto& m : o.motions) ParseLiftMotion(m, "--motions");
  o.seeds = seeds;
  o.base_seed = base_seed;
  if (seeds < 1) throw InputError("--scenes: must be >= 1, got " + std::to_string(seeds));
  if (o.policies.empty()) throw InputError("--policies: no policy given");
  if (o.pipelines.empty()) throw InputError("--pipelines: no pipeline given");
  for (const auto& name : SplitCommas(flags.specs)) {
    const std::filesystem::path path = ResolveSpecPath(name);
    SceneSpec spec = ReadSceneSpec(path);
    ApplyAndValidate(&spec, path, "", "");
    o.specs.push_back(spec);
  }
  if (o.specs.empty()) throw InputError("--clear-specs: no spec given");
  for (const auto& p : o.policies) ParseGraspPolicy(p, "--policies");
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) throw InputError("-o " + out + ": cannot create the folder: " + ec.message());
  const bool terminal = ::isatty(STDERR_FILENO) != 0;
  const auto rows = RunClearBench(o, [terminal](int done, int total) {
    if (terminal) std::fprintf(stderr, "\rclearings %d / %d", done, total);
  });
  if (terminal) std::fprintf(stderr, "\n");
  const std::string md = ClearBenchMarkdown(rows);
  WriteFileAtomic(std::filesystem::path(out) / "clear_bench.csv", ClearBenchCsv(rows));
  WriteFileAtomic(std::filesystem::path(out) / "clear_bench.md", md);
  PlotClearBench(o, out);
  std::printf("%s\nwrote %s/clear_bench.md, clear_bench.csv and clear_bench.png\n", md.c_str(),
              out.c_str());
}

void AddClearCommand(CLI::App& app) {
  struct Options {
    std::string spec = kDefaultSpec;
    std::string out;
    std::string seed;
    std::string motion = "straight";
    int threads = 0;
    bool frames = false;
    ClearOptions clear;
  };
  auto opt = std::make_shared<Options>();
  auto* cmd = app.add_subcommand(
      "clear", "Clear a bin in closed loop: render, perceive, grasp, pick, resettle, repeat");
  cmd->add_option("spec", opt->spec, "scene spec file or built-in name (default: paper_bin_10)");
  cmd->add_option("-o,--out", opt->out, "folder for clear.json and clear_times.json")->required();
  cmd->add_option("--policy", opt->clear.policy,
                  "grasp ranking: highest, least_occluded, longest_free_stretch, random, oracle, "
                  "centred, slide_out (default: highest)");
  cmd->add_option("--pipeline", opt->clear.pipeline, "perception pipeline (default: organized)");
  cmd->add_option("--gripper", opt->clear.gripper, "two_finger or suction (default: two_finger)");
  cmd->add_option("--max-picks", opt->clear.max_picks, "pick budget (default: 3 per tube)");
  cmd->add_option("--motion", opt->motion,
                  "how the gripper leaves the pile: straight or slow_start (default: straight)");
  cmd->add_option("--seed", opt->seed, "override the spec's seed");
  cmd->add_option("-j,--threads", opt->threads, "worker threads (default: all cores)");
  cmd->add_flag("--frames", opt->frames,
                "also write each cycle's frame: frames/pick_NNN_depth.png and _cloud.ply");
  cmd->callback([opt] {
    const std::filesystem::path spec_path = ResolveSpecPath(opt->spec);
    SceneSpec spec = ReadSceneSpec(spec_path);
    ApplyAndValidate(&spec, spec_path, opt->seed, "");
    opt->clear.pick.motion = ParseLiftMotion(opt->motion, "--motion");
    opt->clear.Validate();
    if (opt->threads < 0) {
      throw InputError("--threads: must be >= 0, got " + std::to_string(opt->threads));
    }
    const std::filesystem::path out = opt->out;
    std::error_code ec;
    if (std::filesystem::exists(out, ec) && !std::filesystem::is_directory(out, ec)) {
      throw InputError("-o " + out.string() + ": exists and is not a folder");
    }
    const std::filesystem::path parent = std::filesystem::absolute(out).parent_path();
    if (!std::filesystem::is_directory(parent, ec)) {
      throw InputError("-o " + out.string() + ": parent folder " + parent.string() +
                       " does not exist");
    }
    const int threads =
        opt->threads > 0 ? opt->threads : static_cast<int>(tbb::this_task_arena::max_concurrency());
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism,
                              static_cast<std::size_t>(threads));
    const bool terminal = ::isatty(STDERR_FILENO) != 0;
    std::printf("tangle clear: %s (seed %llu), %d tubes, policy %s, pipeline %s, gripper %s\n",
                spec.name.c_str(), static_cast<unsigned long long>(spec.seed), spec.tubes.count,
                opt->clear.policy.c_str(), opt->clear.pipeline.c_str(), opt->clear.gripper.c_str());
    std::fflush(stdout);
    std::unique_ptr<FrameWriter> frames;
    if (opt->frames) frames = std::make_unique<FrameWriter>(out);
    std::function<void(const PickRow&, const Capture&)> on_frame;
    if (frames) {
      on_frame = [&frames](const PickRow& row, const Capture& c) { frames->Write(row, c); };
    }
    const ClearResult r = RunClearing(
        spec, opt->clear,
        [terminal](const PickRow& row) {
          if (terminal) {
            std::fprintf(stderr, "\rpick %d: %-10s (%d tubes in the bin)   ", row.index,
                         row.outcome.c_str(), row.tubes_in_bin);
          }
        },
        on_frame);
    if (terminal) std::fprintf(stderr, "\r%60s\r", "");
    std::filesystem::create_directories(out, ec);
    if (ec) throw InputError("-o " + out.string() + ": cannot create the folder: " + ec.message());
    if (frames) frames->MoveInto(out);
    WriteFileAtomic(out / "clear.json", ClearResultToJson(r));
    WriteFileAtomic(out / "clear_times.json", ClearTimesToJson(r));

    std::printf(
        "\n  pick  in bin  perceived  outcome     target  lifted        force [N]  cycle [s]\n");
    for (const PickRow& row : r.rows) {
      std::printf("  %4d  %6d  %9d  %-10s  %6d  %-12s  %9.2f  %9.3f\n", row.index, row.tubes_in_bin,
                  row.perceived_tubes, row.outcome.c_str(), row.target_id,
                  IdList(row.lifted_ids).c_str(), row.peak_vertical_force_n, row.times.cycle_s);
    }
    std::printf(
        "\n  picks %d, successful %d, tubes removed %d of %d, entangled %d, dropped %d, "
        "missed %d; %s (%s)\n",
        r.picks, r.successful_picks, r.tubes_removed, r.tube_count, r.entangled_picks,
        r.dropped_picks, r.missed_grasps, r.cleared ? "cleared" : "not cleared",
        r.stop_reason.c_str());
    std::printf("  time: median cycle %.3f s, whole clearing %.2f s (initial drop %.2f s)\n",
                MedianCycleSeconds(r), r.total_s, r.settle_initial_s);
    std::printf("files in %s/: clear.json clear_times.json%s\n", out.string().c_str(),
                opt->frames ? " frames/" : "");
  });
}

}  // namespace tangle::cli
