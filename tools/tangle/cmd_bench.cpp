// `tangle bench`: the paper's Table 1 (time per phase) and Table 2 (accuracy) regenerated on
// synthetic scenes of the paper's setup, tube counts 1-10, with the paper's numbers beside
// ours; several pipelines side by side on the same scenes, with their time ratio.
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <sstream>

#include "bench_common.h"
#include "cli_util.h"
#include "commands.h"
#include "external_pipeline.h"
#include "tangle/perception/evaluation.h"
#include "tangle/perception/params.h"
#include "tangle/perception/pipeline.h"
#include "tangle/report/report.h"
#include "tangle/scenes/data_dir.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"
#include "tangle/scenes/leao2022.h"
#include "tangle/scenes/random.h"
#include "tangle/sim/scene_generator.h"

namespace tangle::cli {

std::vector<std::string> SplitCommas(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

namespace {

std::string ReplaceNewlines(const std::string& s) {
  std::string out;
  for (const char c : s) out += c == '\n' ? std::string("\n  ") : std::string(1, c);
  while (!out.empty() && (out.back() == ' ' || out.back() == '\n')) out.pop_back();
  return out;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

// One row per scene, so that the failure cases behind a table's averages can be found and
// regenerated: `tangle run <spec> --seed <seed> --pipeline <name>`.
std::string SceneRowsToCsv(const std::vector<BenchScene>& scenes,
                           const std::vector<SceneMetrics>& metrics) {
  std::ostringstream csv;
  csv << "spec,seed,tube_count,visible,correct,partial,incorrect,missed,merged,insufficient,"
         "perceived,micro_recall,total_s,pickable,pickable_correct,top5,top5_correct,trees,"
         "trees_correct,branch_points_true,branch_points_found,false_branches\n";
  for (std::size_t i = 0; i < metrics.size(); ++i) {
    const SceneMetrics& m = metrics[i];
    char buf[96];
    std::snprintf(buf, sizeof buf, "%.4f,%.4f", m.micro_recall, m.timing.total_s);
    csv << m.scene_name << ',' << scenes[i].seed << ',' << m.true_tube_count << ','
        << m.visible_tube_count << ',' << m.correct_count << ',' << m.partial_count << ','
        << m.incorrect_count << ',' << m.missed_count << ',' << m.merged_count << ','
        << m.insufficient_count << ',' << m.perceived_tube_count << ',' << buf << ','
        << m.pickable_count << ',' << m.pickable_correct_count << ',' << m.top5_count << ','
        << m.top5_correct_count << ',' << m.tree_count << ',' << m.tree_correct_count << ','
        << m.branch_points_true << ',' << m.branch_points_found << ',' << m.false_branches << '\n';
  }
  return csv.str();
}

// "--counts 15,20,30": positive tube counts, each once, in the order given.
std::vector<int> ParseCounts(const std::string& text) {
  std::vector<int> out;
  for (const auto& item : SplitCommas(text)) {
    std::size_t used = 0;
    int n = 0;
    try {
      n = std::stoi(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != item.size() || n < 1) {
      throw InputError("--counts: expected a comma-separated list of tube counts >= 1, got '" +
                       item + "' in '" + text + "'");
    }
    if (std::find(out.begin(), out.end(), n) != out.end()) {
      throw InputError("--counts: tube count " + item + " given twice in '" + text + "'");
    }
    out.push_back(n);
  }
  if (out.empty())
    throw InputError("--counts: expected at least one tube count, got '" + text + "'");
  return out;
}

}  // namespace

constexpr const char* kBinSuffix = "+bin";

std::string BasePipelineName(const std::string& label) {
  const std::string suffix = kBinSuffix;
  if (label.size() > suffix.size() &&
      label.compare(label.size() - suffix.size(), suffix.size(), suffix) == 0) {
    return label.substr(0, label.size() - suffix.size());
  }
  return label;
}

/// Runs `pipeline` `repeats` times on the scene; metrics from the first run (the pipelines
/// are deterministic), each phase time the median over the repeats. With `bin_model` the
/// pipeline gets the scene's bin from its ground truth.
/// An external program that fails is logged in `log` and scored as an empty result; its output
/// is validated like any tubes.json, and a result that does not fit the scene (Evaluate's
/// InputError) is a failure of the program too.
SceneMetrics RunScene(const Pipeline& pipeline, const BenchScene& scene, int repeats,
                      bool bin_model, ExternalLog* log) {
  const auto* external = dynamic_cast<const ExternalPipeline*>(&pipeline);
  if (external && log) {
    const std::string where = scene.truth.scene_name + " seed " + std::to_string(scene.seed);
    try {
      std::vector<double> total;
      PerceptionResult first;
      for (int r = 0; r < repeats; ++r) {
        ExternalRun run = external->RunProgram(scene.cloud);
        if (!run.stderr_text.empty()) {
          log->stderr_log += "== " + where + "\n" + run.stderr_text + "\n";
        }
        total.push_back(run.result.summary.total_s);
        if (r == 0) first = std::move(run.result);
      }
      first.summary.total_s = Median(total);
      return Evaluate(scene.truth, scene.cloud, first);
    } catch (const ExternalProgramError& e) {
      log->failures.push_back({scene.truth.scene_name, scene.seed, e.what(), e.stderr_text});
      if (!e.stderr_text.empty()) log->stderr_log += "== " + where + "\n" + e.stderr_text + "\n";
    } catch (const InputError& e) {
      log->failures.push_back({scene.truth.scene_name, scene.seed, e.what(), ""});
    }
    PerceptionResult empty;
    empty.summary.pipeline = pipeline.Name();
    return Evaluate(scene.truth, scene.cloud, empty);
  }
  std::vector<double> filt, seg, fit, join, total;
  PerceptionResult first;
  const BinModel bin = BinModelFromTruth(scene.truth);
  for (int r = 0; r < repeats; ++r) {
    PerceptionResult result =
        bin_model ? pipeline.RunInBin(scene.cloud, bin) : pipeline.Run(scene.cloud);
    filt.push_back(result.summary.filtering_s);
    seg.push_back(result.summary.segmentation_s);
    fit.push_back(result.summary.fitting_s);
    join.push_back(result.summary.joining_s);
    total.push_back(result.summary.total_s);
    if (r == 0) first = std::move(result);
  }
  first.summary.filtering_s = Median(filt);
  first.summary.segmentation_s = Median(seg);
  first.summary.fitting_s = Median(fit);
  first.summary.joining_s = Median(join);
  first.summary.total_s = Median(total);
  return Evaluate(scene.truth, scene.cloud, first);
}

/// The failures section of a report and the stderr file of an external pipeline.
std::string FailuresMarkdown(const std::string& name, const ExternalLog& log, std::size_t scenes,
                             const std::filesystem::path& out) {
  WriteFileAtomic(out / ("bench_" + name + "_stderr.txt"), log.stderr_log);
  std::ostringstream md;
  md << "\n### Failures of `" << name << "`: " << log.failures.size() << " of " << scenes
     << " scenes (scored as empty results; stderr of every run in bench_" << name
     << "_stderr.txt)\n\n";
  for (const Failure& f : log.failures) {
    std::string tail = f.stderr_text;
    if (tail.size() > 400) tail = "..." + tail.substr(tail.size() - 400);
    md << "- " << f.scene << " seed " << f.seed << ": " << f.what << "\n";
    if (!tail.empty()) md << "\n  ```\n  " << ReplaceNewlines(tail) << "\n  ```\n";
  }
  return md.str();
}

// A pipeline for a camera `camera_height_m` above the bin floor. The paper pipeline's depth
// pass-through ([0.40, 0.95] m) is made for its 0.85 m sensor height; for other heights the
// window keeps up to 0.45 m above the floor and 0.10 m below it, as the default does.
std::unique_ptr<Pipeline> PipelineForHeight(const std::string& name, double camera_height_m,
                                            const std::string& params_file) {
  if (!params_file.empty()) return MakePipeline(name, params_file);
  if (name != "paper") return MakePipeline(name);
  PaperParams params;
  params.filter.min_depth_m = camera_height_m - 0.45;
  params.filter.max_depth_m = camera_height_m + 0.10;
  params.filter.window_floor_depth_m = 0;  // the window above, not moved again from the cloud
  const auto file = std::filesystem::temp_directory_path() /
                    ("tangle_bench_params_" + std::to_string(::getpid()) + ".json");
  WriteFileAtomic(file, PaperParamsToJsonText(params));
  auto pipeline = MakePipeline(name, file);
  std::filesystem::remove(file);
  return pipeline;
}

/// The built-in pipelines of --pipelines (NAME or NAME+bin), then the external programs of
/// --pipeline-cmd.
void MakeBenchPipelines(const BenchOptions& o, std::vector<std::string>* names,
                        std::vector<BenchPipeline>* pipelines) {
  *names = SplitCommas(o.pipelines);
  for (const auto& n : *names) {
    const std::string base = BasePipelineName(n);
    pipelines->push_back({n, MakePipeline(base, o.params), base != n});
  }
  for (const auto& text : o.pipeline_cmds) {
    auto external = std::make_unique<ExternalPipeline>(ParsePipelineCmd(text, o.cmd_timeout_s));
    if (std::find(names->begin(), names->end(), external->Name()) != names->end()) {
      throw InputError("--pipeline-cmd: the name '" + external->Name() + "' is taken");
    }
    names->push_back(external->Name());
    pipelines->push_back({external->Name(), std::move(external), false});
  }
  if (names->empty()) {
    throw InputError("--pipelines: expected a comma-separated list of names (or --pipeline-cmd)");
  }
}

// Reports of the scenes with the lowest micro-recall, for the index page: perceived again
// (the pipelines are deterministic), written to OUT/reports/<file_label>_<scene>_<seed>.html,
// linked from OUT/index.html. `rerun(i)` is the report's subtitle for scene i: how to get the
// scene again.
constexpr int kWorstReports = 3;

void WriteWorstReports(const Pipeline& pipeline, bool bin_model, const std::string& name,
                       const std::string& file_label, const std::vector<BenchScene>& scenes,
                       const std::vector<SceneMetrics>& metrics, const std::string& out,
                       const std::function<std::string(std::size_t)>& rerun,
                       std::vector<IndexLink>* links) {
  std::vector<double> recall;
  for (const SceneMetrics& m : metrics) recall.push_back(m.micro_recall);
  for (int i : WorstScenes(recall, kWorstReports)) {
    const BenchScene& s = scenes[i];
    PerceptionResult result;
    SceneMetrics m;
    try {
      result = bin_model ? pipeline.RunInBin(s.cloud, BinModelFromTruth(s.truth))
                         : pipeline.Run(s.cloud);
      m = Evaluate(s.truth, s.cloud, result);
    } catch (const std::exception& e) {
      // An external program that fails again: its failure is already in the tables.
      std::fprintf(stderr, "bench: no report of %s on %s seed %llu: %s\n", name.c_str(),
                   s.truth.scene_name.c_str(), static_cast<unsigned long long>(s.seed), e.what());
      continue;
    }
    const std::string seed = std::to_string(s.seed);
    const std::string href = "reports/" + file_label + "_" + m.scene_name + "_" + seed + ".html";
    ReportOptions ro;
    ro.title = m.scene_name + " seed " + seed + ", pipeline " + name;
    ro.subtitle = rerun(i);
    try {
      std::filesystem::create_directories(std::filesystem::path(out) / "reports");
      WriteReport(std::filesystem::path(out) / href, s.truth, s.cloud, result, m, ro);
    } catch (const InputError& e) {  // three.js missing: the tables are still complete
      std::fprintf(stderr, "bench: no scene reports: %s\n", e.what());
      return;
    }
    char note[160];
    std::snprintf(note, sizeof note,
                  "micro-recall %.3f, %d of %d visible tubes correct, %d partial", m.micro_recall,
                  m.correct_count, m.visible_tube_count, m.partial_count);
    links->push_back(
        {href + FirstFailureAnchor(m), name + ": " + m.scene_name + " seed " + seed, note});
  }
}

// A preset name or JSON path as part of a file name: letters, digits, '-', '_' and '.' kept.
std::string FileLabel(const std::string& text) {
  std::string out = text;
  for (char& c : out) {
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.') c = '_';
  }
  return out;
}

namespace {

// OUT/bench.png (tools/plot_bench.sh, gnuplot) and OUT/index.html with the tables, the plot
// and the worst scenes' reports.
void WriteBenchIndex(const BenchOptions& o, const std::vector<std::string>& names,
                     std::size_t scene_count, const std::string& markdown,
                     const std::vector<IndexLink>& worst) {
  namespace fs = std::filesystem;
  std::string pipelines;
  for (const auto& n : names) pipelines += (pipelines.empty() ? "" : ", ") + n;
  char scenes_text[256];
  std::snprintf(scenes_text, sizeof scenes_text,
                "%zu scenes (%s_N, N = %d-%d, %d per count, base seed %llu), pipelines %s, "
                "sensor %s, %d timed runs per scene",
                scene_count, o.family.c_str(), o.min_tubes, o.max_tubes, o.scenes,
                static_cast<unsigned long long>(o.seed), pipelines.c_str(),
                o.sensor.empty() ? "from the specs" : o.sensor.c_str(), o.repeats);
  const std::string caption = std::string(scenes_text) + "; " + MachineAndDate();
  WriteFileAtomic(fs::path(o.out) / "paper_reference.csv", AggregateToCsv(PaperTableRows()));
  const char* env = std::getenv("TANGLE_PLOT_BENCH_SCRIPT");
  const fs::path script = env && *env ? fs::path(env) : DataDir() / "scripts" / "plot_bench.sh";
  std::string csvs;
  for (const auto& n : names)
    csvs += " '" + (fs::path(o.out) / ("bench_" + n + ".csv")).string() + "'";
  std::string quoted_caption = caption;
  quoted_caption.erase(std::remove(quoted_caption.begin(), quoted_caption.end(), '\''),
                       quoted_caption.end());
  const std::string cmd =
      "sh '" + script.string() + "' '" + o.out + "' '" + quoted_caption + "'" + csvs;
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "bench: no plot: %s failed (is gnuplot installed?)\n",
                 script.string().c_str());
  }
  IndexPage page;
  page.title = "tangle bench";
  page.caption = caption;
  page.markdown = markdown;
  page.plots = {"bench.png"};
  page.worst = worst;
  WriteIndexHtml(fs::path(o.out) / "index.html", page);
}

void RunBench(const BenchOptions& o) {
  if (!o.leao.empty()) {
    if (o.repeats < 1)
      throw InputError("--repeats: expected >= 1, got " + std::to_string(o.repeats));
    RunLeaoBench(o);
    return;
  }
  if (o.scenes < 1) throw InputError("--scenes: expected >= 1, got " + std::to_string(o.scenes));
  if (o.repeats < 1) throw InputError("--repeats: expected >= 1, got " + std::to_string(o.repeats));
  std::vector<int> counts;
  if (!o.counts.empty()) {
    counts = ParseCounts(o.counts);
  } else {
    if (o.min_tubes < 1 || o.max_tubes < o.min_tubes) {
      throw InputError("--tubes: expected 1 <= MIN <= MAX, got " + std::to_string(o.min_tubes) +
                       "-" + std::to_string(o.max_tubes));
    }
    for (int n = o.min_tubes; n <= o.max_tubes; ++n) counts.push_back(n);
  }
  std::vector<std::string> names;
  std::vector<BenchPipeline> pipelines;
  MakeBenchPipelines(o, &names, &pipelines);

  // Scenes first (same scenes for every pipeline), kept in memory.
  std::vector<BenchScene> scenes;
  std::vector<std::string> labels;
  const auto t0 = std::chrono::steady_clock::now();
  std::string counts_text;
  for (const int n : counts) {
    counts_text += (counts_text.empty() ? "" : ",") + std::to_string(n);
    std::filesystem::path spec_dir;
    SceneSpec base = LoadSpec(o.family + "_" + std::to_string(n), &spec_dir);
    if (!o.sensor.empty()) base.sensor.preset = o.sensor;
    for (int s = 0; s < o.scenes; ++s) {
      SceneSpec spec = base;
      spec.seed = o.seed * 1000003ULL + static_cast<std::uint64_t>(n) * 1000 + s;
      GeneratedScene g = GenerateScene(spec, spec_dir);
      scenes.push_back({std::move(g.truth), CloudFromCapture(g.capture), spec.seed});
    }
    std::fprintf(stderr, "bench: generated %d scenes with %d tubes\n", o.scenes, n);
  }
  const double gen_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::error_code ec;
  std::filesystem::create_directories(o.out, ec);
  if (ec) throw InputError(o.out + ": cannot create output folder: " + ec.message());
  std::ostringstream md;
  md << "# tangle bench\n\n"
     << scenes.size() << " scenes (" << o.family << "_N, N = " << counts_text << ", " << o.scenes
     << " per count, sensor " << (o.sensor.empty() ? "from the specs" : o.sensor)
     << "), each perceived " << o.repeats
     << " times (median time per phase). Cells: ours (paper, 5 real clouds per count, "
        "i7-8750H). Scene generation took "
     << gen_s << " s.\n";
  if (!o.params.empty()) md << "\nParameters of every built-in pipeline: `" << o.params << "`.\n";
  std::vector<std::vector<TubeCountRow>> all_rows;
  std::vector<IndexLink> worst;
  for (std::size_t p = 0; p < pipelines.size(); ++p) {
    std::vector<SceneMetrics> metrics;
    metrics.reserve(scenes.size());
    ExternalLog log;
    for (std::size_t i = 0; i < scenes.size(); ++i) {
      metrics.push_back(
          RunScene(*pipelines[p].pipeline, scenes[i], o.repeats, pipelines[p].bin_model, &log));
    }
    std::fprintf(stderr, "bench: pipeline %s done\n", names[p].c_str());
    const auto rows = AggregateByTubeCount(metrics);
    all_rows.push_back(rows);
    md << "\n## Pipeline `" << names[p] << "`\n\n### Table 1: time per phase [s]\n\n"
       << ComparisonToMarkdown(rows, PaperTableRows(), /*timing=*/true)
       << "\n### Table 2: accuracy\n\n"
       << ComparisonToMarkdown(rows, PaperTableRows(), /*timing=*/false)
       << "\n### Picking: the pickable layer (visible fraction >= 0.5) and the top 5\n\n"
       << PickingToMarkdown(rows);
    md << "\n### Trees and branch points\n\n" << TreesToMarkdown(rows);
    if (dynamic_cast<const ExternalPipeline*>(pipelines[p].pipeline.get())) {
      md << FailuresMarkdown(names[p], log, scenes.size(), o.out);
    }
    WriteFileAtomic(std::filesystem::path(o.out) / ("bench_" + names[p] + ".csv"),
                    AggregateToCsv(rows));
    WriteFileAtomic(std::filesystem::path(o.out) / ("bench_" + names[p] + "_scenes.csv"),
                    SceneRowsToCsv(scenes, metrics));
    const std::string& label = pipelines[p].label;
    WriteWorstReports(
        *pipelines[p].pipeline, pipelines[p].bin_model, label, label, scenes, metrics, o.out,
        [&](std::size_t i) {
          const std::string& scene_name = scenes[i].truth.scene_name;
          return "from tangle bench; the scene again: tangle run " + scene_name + " --seed " +
                 std::to_string(scenes[i].seed) +
                 (o.sensor.empty() ? "" : " --sensor " + o.sensor) + " --pipeline " + label;
        },
        &worst);
  }
  if (pipelines.size() > 1) {
    md << "\n## Time ratio (median total time, " << names[0] << " / other)\n\n| tubes |";
    for (std::size_t p = 1; p < names.size(); ++p)
      md << " " << names[0] << " / " << names[p] << " |";
    md << "\n|---|";
    for (std::size_t p = 1; p < names.size(); ++p) md << "---|";
    md << "\n";
    for (std::size_t r = 0; r < all_rows[0].size(); ++r) {
      md << "| " << all_rows[0][r].tube_count << " |";
      for (std::size_t p = 1; p < names.size(); ++p) {
        char buf[32];
        std::snprintf(buf, sizeof buf, " %.2f |", all_rows[0][r].total_s / all_rows[p][r].total_s);
        md << buf;
      }
      md << "\n";
    }
  }
  const std::string text = md.str();
  WriteFileAtomic(std::filesystem::path(o.out) / "bench.md", text);
  WriteBenchIndex(o, names, scenes.size(), text, worst);
  std::printf("%s\nwrote %s/bench.md, bench_<pipeline>.csv and bench_<pipeline>_scenes.csv\n",
              text.c_str(), o.out.c_str());
  std::printf("index: %s/index.html\n", o.out.c_str());
}

}  // namespace

void AddBenchCommand(CLI::App& app) {
  auto o = std::make_shared<BenchOptions>();
  auto* cmd = app.add_subcommand(
      "bench", "Regenerate the paper's Tables 1 and 2 on synthetic scenes (or Leão 2022 scenes)");
  cmd->add_option("--pipelines", o->pipelines,
                  "comma-separated pipeline names (default: paper); NAME+bin gives the pipeline "
                  "the scene's bin model (pose and inside size from the ground truth)");
  cmd->add_option("--sensor", o->sensor,
                  "sensor preset for every scene (default: the specs'; with --leao a comma "
                  "list, default leao2022-gazebo,zivid-one-plus-l)");
  cmd->add_option("--family", o->family,
                  "spec family: built-in specs <family>_<N> for N tubes (default: paper_bin)");
  cmd->add_option("--scenes", o->scenes, "scenes per tube count (default 5, as the paper)");
  cmd->add_option("--repeats", o->repeats, "timed runs per scene (default 3)");
  cmd->add_option("--min-tubes", o->min_tubes, "smallest tube count (default 1)");
  cmd->add_option("--max-tubes", o->max_tubes, "largest tube count (default 10)");
  cmd->add_option("--counts", o->counts,
                  "comma-separated tube counts, e.g. 15,20,30,40 (instead of --min/--max-tubes)");
  cmd->add_option("--seed", o->seed, "base seed of the scenes (default 1)");
  cmd->add_option("-o,--out", o->out, "output folder for bench.md and CSV (default out/bench)");
  cmd->add_option("--leao", o->leao, "run the Leão 2022 scenes under this folder instead");
  cmd->add_option("--params", o->params,
                  "parameter file (JSON) for every built-in pipeline instead of its defaults "
                  "(with --leao also instead of the paper pipeline's height-adapted window)");
  cmd->add_option("--pipeline-cmd", o->pipeline_cmds,
                  "an external program to score: NAME='PROGRAM {cloud} {out}' (repeatable; "
                  "docs/external_pipelines.md)");
  cmd->add_option("--cmd-timeout", o->cmd_timeout_s,
                  "seconds before an external program is killed (default 300)");
  auto clear = std::make_shared<ClearBenchFlags>();
  cmd->add_flag("--clear", clear->enabled,
                "compare bin-clearing policies instead (docs/picking.md)");
  cmd->add_option("--policies", clear->policies, "with --clear: comma-separated grasp policies");
  cmd->add_option("--clear-specs", clear->specs, "with --clear: comma-separated specs");
  cmd->add_option("--motions", clear->motions,
                  "with --clear: comma-separated lift motions, straight and/or slow_start");
  cmd->callback([o, cmd, clear] {
    if (clear->enabled) {
      RunClearBenchCommand(*clear, cmd->count("--pipelines") ? o->pipelines : "organized",
                           cmd->count("--scenes") ? o->scenes : 10, o->seed, o->out);
      return;
    }
    // With only external programs named, do not also run the default built-in pipeline.
    if (cmd->count("--pipelines") == 0 && !o->pipeline_cmds.empty()) o->pipelines.clear();
    RunBench(*o);
  });
}

}  // namespace tangle::cli
