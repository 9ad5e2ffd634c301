// `tangle bench --leao ROOT`: the Leão 2022 scenes under each sensor, every pipeline, a table
// row per set.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>

#include "bench_common.h"
#include "cli_util.h"
#include "tangle/scenes/error.h"
#include "tangle/scenes/leao2022.h"
#include "tangle/scenes/random.h"
#include "tangle/sim/scene_generator.h"

namespace tangle::cli {
namespace {

struct SetRow {
  std::string set;
  int scenes = 0;
  double micro_recall = 0;
  int correct = 0, partial = 0, incorrect = 0, missed = 0, merged = 0, insufficient = 0;
  double axis_sum_m = 0;
  int axis_n = 0;
  double total_s = 0;
  int trees = 0, trees_correct = 0, branch_true = 0, branch_found = 0, false_branches = 0;

  void Add(const SceneMetrics& m) {
    ++scenes;
    micro_recall += m.micro_recall;
    correct += m.correct_count;
    partial += m.partial_count;
    incorrect += m.incorrect_count;
    missed += m.missed_count;
    merged += m.merged_count;
    insufficient += m.insufficient_count;
    trees += m.tree_count;
    trees_correct += m.tree_correct_count;
    branch_true += m.branch_points_true;
    branch_found += m.branch_points_found;
    false_branches += m.false_branches;
    for (const auto& t : m.tubes) {
      if (std::isfinite(t.axis_error_mean_m)) {
        axis_sum_m += t.axis_error_mean_m;
        ++axis_n;
      }
    }
    total_s += m.timing.total_s;
  }
};

// Every ROOT/<SET>/<ID>.txt as (set, file), sorted.
std::vector<std::pair<std::string, std::filesystem::path>> LeaoFiles(const std::string& root) {
  namespace fs = std::filesystem;
  std::vector<std::pair<std::string, fs::path>> files;
  std::error_code ec;
  if (!fs::is_directory(root, ec)) throw InputError(root + ": --leao needs a folder");
  for (const auto& set : fs::directory_iterator(root)) {
    if (!set.is_directory()) continue;
    for (const auto& f : fs::directory_iterator(set.path())) {
      if (f.path().extension() == ".txt")
        files.emplace_back(set.path().filename().string(), f.path());
    }
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw InputError(root + ": no <SET>/<ID>.txt files found");
  return files;
}

// The Markdown table and CSV rows of one pipeline under one sensor, a row per set.
void AppendSetRows(const std::string& name, const std::string& preset,
                   const std::map<std::string, SetRow>& rows, std::ostringstream* md,
                   std::ostringstream* csv) {
  *md << "\n## Pipeline `" << name << "`, sensor `" << preset << "`\n\n"
      << "| set | scenes | micro-recall | correct | partial | incorrect (missed / merged / "
         "insufficient) | trees correct | branch points found | false branches | mean axis "
         "error [mm] | time [s] |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& [set, r] : rows) {
    char line[512];
    const double axis_mm = r.axis_n ? 1000.0 * r.axis_sum_m / r.axis_n : NAN;
    std::snprintf(line, sizeof line,
                  "| %s | %d | %.3f | %d | %d | %d (%d / %d / %d) | %d of %d | %d of %d | %d | "
                  "%.2f | %.2f |\n",
                  set.c_str(), r.scenes, r.micro_recall / r.scenes, r.correct, r.partial,
                  r.incorrect, r.missed, r.merged, r.insufficient, r.trees_correct, r.trees,
                  r.branch_found, r.branch_true, r.false_branches, axis_mm, r.total_s / r.scenes);
    *md << line;
    std::snprintf(line, sizeof line,
                  "%s,%s,%s,%d,%.6f,%d,%d,%d,%d,%d,%d,%.9g,%.6f,%d,%d,%d,%d,%d\n", name.c_str(),
                  preset.c_str(), set.c_str(), r.scenes, r.micro_recall / r.scenes, r.correct,
                  r.partial, r.incorrect, r.missed, r.merged, r.insufficient,
                  r.axis_n ? r.axis_sum_m / r.axis_n : NAN, r.total_s / r.scenes, r.trees,
                  r.trees_correct, r.branch_true, r.branch_found, r.false_branches);
    *csv << line;
  }
}

// Every Leão scene rendered under sensor preset `preset`, placed as the paper's set-up has it.
std::vector<BenchScene> RenderLeaoScenes(
    const std::vector<std::pair<std::string, std::filesystem::path>>& files,
    const SensorSpec& loaded, const SensorPlacement& placement, std::uint64_t seed) {
  std::vector<BenchScene> scenes;
  for (const auto& entry : files) {
    GroundTruth truth = ReadLeaoScene(entry.second);
    SensorSpec sensor = loaded;
    sensor.T_world_camera = LookAt(placement.position_m, placement.look_at_m, placement.up_hint);
    GeneratedScene g = RenderTruth(truth, sensor, SubSeed(seed, kSeedNoise));
    scenes.push_back({std::move(g.truth), CloudFromCapture(g.capture), seed});
  }
  return scenes;
}

// OUT/index.html of a --leao bench: the tables and the worst scenes' reports.
void WriteLeaoIndex(const BenchOptions& o,
                    const std::vector<std::pair<std::string, std::filesystem::path>>& files,
                    const std::vector<std::string>& names, const std::vector<std::string>& sensors,
                    const std::string& markdown, const std::vector<IndexLink>& worst) {
  std::string sets, pipelines, sensor_list;
  for (std::size_t i = 0; i < files.size(); ++i) {  // sorted by set
    if (i == 0 || files[i].first != files[i - 1].first) sets += (i ? ", " : "") + files[i].first;
  }
  for (const auto& n : names) pipelines += (pipelines.empty() ? "" : ", ") + n;
  for (const auto& preset : sensors) sensor_list += (sensor_list.empty() ? "" : ", ") + preset;
  IndexPage page;
  page.title = "tangle bench --leao";
  page.caption = std::to_string(files.size()) + " Leão 2022 scenes (sets " + sets +
                 "), pipelines " + pipelines + ", sensors " + sensor_list + ", noise seed " +
                 std::to_string(o.seed) + ", " + std::to_string(o.repeats) +
                 " timed runs per scene; " + MachineAndDate();
  page.markdown = markdown;
  page.worst = worst;
  WriteIndexHtml(std::filesystem::path(o.out) / "index.html", page);
}

}  // namespace

// Every ROOT/<SET>/<ID>.txt, each sensor, each pipeline.
void RunLeaoBench(const BenchOptions& o) {
  namespace fs = std::filesystem;
  const auto files = LeaoFiles(o.leao);
  std::vector<std::string> names;
  std::vector<BenchPipeline> given;
  MakeBenchPipelines(o, &names, &given);
  const auto sensors =
      SplitCommas(o.sensor.empty() ? "leao2022-gazebo,zivid-one-plus-l" : o.sensor);
  std::error_code ec;
  fs::create_directories(o.out, ec);
  if (ec) throw InputError(o.out + ": cannot create output folder: " + ec.message());
  std::ostringstream md, csv;
  std::vector<IndexLink> worst;
  md << "# tangle bench --leao\n\n"
     << files.size() << " Leão 2022 scenes (Robotics 11(2):46, BSD-3), each perceived " << o.repeats
     << " times (median total time). Counts are totals over the set's scenes.\n";
  if (!o.params.empty()) md << "\nParameters of every built-in pipeline: `" << o.params << "`.\n";
  csv << "pipeline,sensor,set,scenes,micro_recall,correct,partial,incorrect,missed,merged,"
         "insufficient,axis_error_mean_m,total_s,trees,trees_correct,branch_points_true,"
         "branch_points_found,false_branches\n";
  for (const auto& preset : sensors) {
    const SensorSpec loaded = LoadSensorPreset(preset);
    const SensorPlacement placement = LeaoSensorPlacement(loaded.name, loaded.intrinsics);
    const std::vector<BenchScene> scenes = RenderLeaoScenes(files, loaded, placement, o.seed);
    for (std::size_t p = 0; p < names.size(); ++p) {
      const std::string& name = names[p];
      const bool external =
          dynamic_cast<const ExternalPipeline*>(given[p].pipeline.get()) != nullptr;
      const auto height_pipeline =
          external ? nullptr
                   : PipelineForHeight(BasePipelineName(name), placement.position_m.z(), o.params);
      const Pipeline& pipeline = external ? *given[p].pipeline : *height_pipeline;
      std::map<std::string, SetRow> rows;
      ExternalLog log;
      std::vector<SceneMetrics> metrics;
      for (std::size_t i = 0; i < scenes.size(); ++i) {
        metrics.push_back(RunScene(pipeline, scenes[i], o.repeats, given[p].bin_model, &log));
        SetRow& r = rows[files[i].first];
        r.set = files[i].first;
        r.Add(metrics.back());
      }
      std::fprintf(stderr, "bench: %s on %s done\n", name.c_str(), preset.c_str());
      AppendSetRows(name, preset, rows, &md, &csv);
      if (external) md << FailuresMarkdown(name + "_" + preset, log, scenes.size(), o.out);
      WriteWorstReports(
          pipeline, given[p].bin_model, name + ", sensor " + preset, FileLabel(name + "_" + preset),
          scenes, metrics, o.out,
          [&](std::size_t i) {
            return "from tangle bench --leao: " + files[i].first + "/" +
                   files[i].second.filename().string() + " under sensor " + preset +
                   ", noise seed " + std::to_string(o.seed) + ", pipeline " + name;
          },
          &worst);
    }
  }
  WriteFileAtomic(fs::path(o.out) / "bench_leao.md", md.str());
  WriteFileAtomic(fs::path(o.out) / "bench_leao.csv", csv.str());
  WriteLeaoIndex(o, files, names, sensors, md.str(), worst);
  std::printf("%s\nwrote %s/bench_leao.md and bench_leao.csv\n", md.str().c_str(), o.out.c_str());
  std::printf("index: %s/index.html\n", o.out.c_str());
}

}  // namespace tangle::cli
