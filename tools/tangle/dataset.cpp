#include "dataset.h"

#include <tbb/global_control.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <thread>

#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"
#include "tangle/scenes/random.h"

namespace tangle::cli {
namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

bool ParseNonNegativeInt(const std::string& text, int* value) {
  if (text.empty() || text.size() > 9) return false;
  for (char c : text) {
    if (c < '0' || c > '9') return false;
  }
  *value = std::stoi(text);
  return true;
}

SceneSpec SceneSpecFor(const SceneSpec& spec, int index) {
  SceneSpec s = spec;
  s.seed = SceneSeed(spec.seed, index);
  return s;
}

/// Complete on disk: spec.json is exactly the expected text and every output file exists.
bool SceneCompleteOnDisk(const fs::path& dir, const std::string& expected_spec_text,
                         const SceneOutputs& outputs) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return false;
  for (const std::string& f : SceneFiles(outputs)) {
    if (!fs::is_regular_file(dir / f, ec)) return false;
  }
  try {
    return ReadFile(dir / "spec.json") == expected_spec_text;
  } catch (const std::exception&) {
    return false;
  }
}

Json RecordToJson(const SceneRecord& r) {
  Json j;
  j["index"] = r.index;
  j["name"] = SceneName(r.index);
  j["seed"] = r.seed;
  j["status"] = r.status;
  if (r.status == "complete" && r.timed) {
    j["generate_s"] = r.generate_s;
    j["settle_s"] = r.settle_s;
    j["render_s"] = r.render_s;
    j["write_s"] = r.write_s;
    j["total_s"] = r.total_s;
    j["settled"] = r.settled;
    j["retries"] = r.retries;
  }
  if (!r.error.empty()) j["error"] = r.error;
  return j;
}

int RecordRank(const SceneRecord& r) {
  if (r.status == "complete") return r.timed ? 3 : 2;
  if (r.status == "failed") return 1;
  return 0;
}

/// Removes `.NNNNNN.partial.*` / `.NNNNNN.old.*` folders of scenes in `shard` (other shards
/// may be writing theirs right now on shared storage) and stale manifest temporaries.
int RemoveStaleTemporaries(const fs::path& out, const ShardSpec& shard) {
  static const std::regex kScenePattern(R"(^\.(\d{6,})\.(partial|old)\..*$)");
  const std::string manifest_tmp = "." + ManifestFileName(shard) + ".tmp.";
  int removed = 0;
  std::error_code ec;
  std::vector<fs::path> doomed;
  for (const auto& e : fs::directory_iterator(out, ec)) {
    const std::string name = e.path().filename().string();
    std::smatch m;
    if (std::regex_match(name, m, kScenePattern)) {
      int index = 0;
      if (ParseNonNegativeInt(m[1].str(), &index) && shard.Contains(index)) doomed.push_back(e.path());
    } else if (name.rfind(manifest_tmp, 0) == 0) {
      doomed.push_back(e.path());
    }
  }
  for (const auto& p : doomed) {
    fs::remove_all(p, ec);
    if (!ec) ++removed;
  }
  return removed;
}

std::string FormatDuration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = std::lround(s);
  char buf[32];
  if (t >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  } else if (t >= 60) {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%lds", t);
  }
  return buf;
}

}  // namespace

std::string ShardSpec::ToString() const {
  return std::to_string(index) + "/" + std::to_string(count);
}

ShardSpec ParseShard(const std::string& text, const std::string& flag) {
  const auto slash = text.find('/');
  ShardSpec s;
  const std::string why = " (expected i/n with 0 <= i < n, e.g. 0/4)";
  if (slash == std::string::npos ||
      !ParseNonNegativeInt(Trim(text.substr(0, slash)), &s.index) ||
      !ParseNonNegativeInt(Trim(text.substr(slash + 1)), &s.count)) {
    throw InputError(flag + " \"" + text + "\" is not a shard" + why);
  }
  if (s.count < 1 || s.count > 1000000) {
    throw InputError(flag + " \"" + text + "\": shard count " + std::to_string(s.count) +
                     " is out of range [1, 1000000]" + why);
  }
  if (s.index >= s.count) {
    throw InputError(flag + " \"" + text + "\": shard index " + std::to_string(s.index) +
                     " must be less than the shard count " + std::to_string(s.count) + why);
  }
  return s;
}

SceneOutputs ParseOutputs(const std::string& text, const std::string& flag) {
  const std::string t = Trim(text);
  if (t == "all" || t.empty()) return SceneOutputs{};
  SceneOutputs o{false, false, false, false, {}};
  if (t == "none" || t == "truth") return o;
  std::stringstream ss(t);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item = Trim(item);
    if (item == "ply") {
      o.ply = true;
    } else if (item == "pcd") {
      o.pcd = true;
    } else if (item == "png" || item == "pngs") {
      o.pngs = true;
    } else if (item == "glb") {
      o.glb = true;
    } else {
      throw InputError(flag + " \"" + text + "\": unknown output \"" + item +
                       "\" (known: all, none, or a comma list of ply, pcd, png, glb)");
    }
  }
  return o;
}

std::string OutputsToString(const SceneOutputs& o) {
  std::string s;
  auto add = [&](bool on, const char* name) {
    if (!on) return;
    if (!s.empty()) s += ",";
    s += name;
  };
  add(o.ply, "ply");
  add(o.pcd, "pcd");
  add(o.pngs, "png");
  add(o.glb, "glb");
  return s.empty() ? "none" : s;
}

std::vector<std::string> SceneFiles(const SceneOutputs& o) {
  std::vector<std::string> files{"spec.json", "truth.json"};
  if (o.ply) files.push_back("cloud.ply");
  if (o.pcd) files.push_back("cloud.pcd");
  if (o.pngs) {
    files.push_back("depth.png");
    files.push_back("depth_exact.png");
    files.push_back("labels.png");
    files.push_back("gray.png");
  }
  if (o.glb) files.push_back("scene.glb");
  return files;
}

std::uint64_t Fnv1a64(const std::string& bytes) {
  std::uint64_t h = 14695981039346656037ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

std::string SpecHash(const SceneSpec& spec) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "fnv1a64:%016" PRIx64, Fnv1a64(SceneSpecToJsonText(spec)));
  return buf;
}

std::uint64_t SceneSeed(std::uint64_t master_seed, int index) {
  return SubSeed(master_seed, kSeedScene, static_cast<std::uint64_t>(index));
}

std::string SceneName(int index) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06d", index);
  return buf;
}

std::string ManifestFileName(const ShardSpec& shard) {
  if (shard.Whole()) return "manifest.json";
  return "manifest.shard-" + std::to_string(shard.index) + "-of-" + std::to_string(shard.count) +
         ".json";
}

int Manifest::CompleteCount() const {
  return static_cast<int>(std::count_if(scenes.begin(), scenes.end(),
                                        [](const SceneRecord& r) { return r.status == "complete"; }));
}

std::string ManifestToJson(const Manifest& m) {
  Json j;
  j["format"] = "tangle-dataset-manifest";
  j["format_version"] = Manifest::kFormatVersion;
  j["tangle_version"] = m.tangle_version;
  j["spec_name"] = m.spec_name;
  j["spec_hash"] = m.spec_hash;
  j["master_seed"] = m.master_seed;
  j["seed_rule"] = "scene i has seed SubSeed(master_seed, 4 /*kSeedScene*/, i)";
  j["count"] = m.count;
  j["shard"] = m.shard;
  j["shard_rule"] = "shard i/n holds the scenes with index % n == i";
  j["outputs"] = m.outputs;
  j["complete"] = m.CompleteCount();
  j["spec"] = m.spec_json.empty() ? Json::object() : Json::parse(m.spec_json);
  Json scenes = Json::array();
  for (const auto& r : m.scenes) scenes.push_back(RecordToJson(r));
  j["scenes"] = std::move(scenes);
  return j.dump(1) + "\n";
}

Manifest ManifestFromJson(const std::string& text, const std::string& source) {
  Json j;
  try {
    j = Json::parse(text);
  } catch (const std::exception& e) {
    throw InputError(source + ": not valid JSON: " + e.what());
  }
  auto need = [&](const char* key) -> const Json& {
    if (!j.is_object() || !j.contains(key)) {
      throw InputError(source + ": /" + key + " is missing (not a tangle dataset manifest?)");
    }
    return j.at(key);
  };
  Manifest m;
  try {
    if (need("format").get<std::string>() != "tangle-dataset-manifest") {
      throw InputError(source + ": /format is not \"tangle-dataset-manifest\"");
    }
    if (need("format_version").get<int>() != Manifest::kFormatVersion) {
      throw InputError(source + ": /format_version " + need("format_version").dump() +
                       " is not supported (expected 1)");
    }
    m.tangle_version = need("tangle_version").get<std::string>();
    m.spec_name = need("spec_name").get<std::string>();
    m.spec_hash = need("spec_hash").get<std::string>();
    m.master_seed = need("master_seed").get<std::uint64_t>();
    m.count = need("count").get<int>();
    m.shard = need("shard").get<std::string>();
    m.outputs = need("outputs").get<std::string>();
    m.spec_json = need("spec").dump();
    for (const auto& s : need("scenes")) {
      SceneRecord r;
      r.index = s.at("index").get<int>();
      r.seed = s.at("seed").get<std::uint64_t>();
      r.status = s.at("status").get<std::string>();
      if (s.contains("total_s")) {
        r.timed = true;
        r.generate_s = s.at("generate_s").get<double>();
        r.settle_s = s.at("settle_s").get<double>();
        r.render_s = s.at("render_s").get<double>();
        r.write_s = s.at("write_s").get<double>();
        r.total_s = s.at("total_s").get<double>();
        r.settled = s.at("settled").get<bool>();
        r.retries = s.at("retries").get<int>();
      }
      if (s.contains("error")) r.error = s.at("error").get<std::string>();
      m.scenes.push_back(r);
    }
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(source + ": malformed manifest: " + e.what());
  }
  return m;
}

DatasetSummary RunDataset(const SceneSpec& spec, const fs::path& spec_dir,
                          const DatasetOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  if (opt.count < 1 || opt.count > 1000000) {
    throw InputError("--count " + std::to_string(opt.count) + " is out of range [1, 1000000]");
  }
  ValidateSceneSpec(spec);
  std::error_code ec;
  fs::create_directories(opt.out, ec);
  if (!fs::is_directory(opt.out)) {
    throw InputError(opt.out.string() + ": cannot create the output folder" +
                     (ec ? ": " + ec.message() : std::string()));
  }
  const fs::path manifest_path = opt.out / ManifestFileName(opt.shard);

  Manifest manifest;
  manifest.tangle_version = TANGLE_VERSION;
  manifest.spec_name = spec.name;
  manifest.spec_hash = SpecHash(spec);
  manifest.spec_json = SceneSpecToJsonText(spec);
  manifest.master_seed = spec.seed;
  manifest.count = opt.count;
  manifest.shard = opt.shard.Whole() ? "all" : opt.shard.ToString();
  manifest.outputs = OutputsToString(opt.outputs);

  // Refuse to mix datasets: every manifest already in the folder must be of this spec.
  std::map<int, SceneRecord> previous;
  for (const auto& e : fs::directory_iterator(opt.out, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("manifest", 0) != 0 || e.path().extension() != ".json") continue;
    const Manifest old = ManifestFromJson(ReadFile(e.path()), e.path().string());
    if (old.spec_hash != manifest.spec_hash) {
      throw InputError(e.path().string() + ": the folder holds a dataset of spec \"" +
                       old.spec_name + "\" (" + old.spec_hash + "), not of \"" + spec.name +
                       "\" (" + manifest.spec_hash + "); use another output folder");
    }
    if (old.outputs != manifest.outputs) {
      throw InputError(e.path().string() + ": the dataset was made with --outputs " +
                       old.outputs + ", this run asks for " + manifest.outputs);
    }
    if (e.path() == manifest_path) {
      for (const auto& r : old.scenes) previous[r.index] = r;
    }
  }

  DatasetSummary summary;
  summary.stale_removed = RemoveStaleTemporaries(opt.out, opt.shard);

  std::vector<int> todo;
  for (int i = 0; i < opt.count; ++i) {
    if (!opt.shard.Contains(i)) continue;
    ++summary.in_shard;
    SceneRecord r;
    r.index = i;
    r.seed = SceneSeed(spec.seed, i);
    const std::string expected = SceneSpecToJsonText(SceneSpecFor(spec, i));
    if (SceneCompleteOnDisk(opt.out / SceneName(i), expected, opt.outputs)) {
      auto it = previous.find(i);
      if (it != previous.end() && it->second.status == "complete" && it->second.seed == r.seed) {
        r = it->second;
      }
      r.status = "complete";
      r.error.clear();
      ++summary.skipped;
    } else {
      todo.push_back(i);
    }
    manifest.scenes.push_back(r);
  }
  std::map<int, std::size_t> slot;
  for (std::size_t k = 0; k < manifest.scenes.size(); ++k) slot[manifest.scenes[k].index] = k;

  // The first write also proves the folder is writable before any scene is simulated.
  WriteFileAtomic(manifest_path, ManifestToJson(manifest));

  const int hw = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads = std::max(1, std::min(opt.threads > 0 ? opt.threads : hw,
                                           std::max<int>(1, static_cast<int>(todo.size()))));
  tbb::global_control tbb_threads(tbb::global_control::max_allowed_parallelism,
                                  static_cast<std::size_t>(opt.threads > 0 ? opt.threads : hw));

  std::mutex mutex;
  std::atomic<std::size_t> next{0};
  std::atomic<bool> failed{false};
  int done_now = 0;
  const auto run_t0 = std::chrono::steady_clock::now();
  auto stopping = [&] { return failed.load() || (opt.stop && opt.stop->load()); };

  auto report = [&](const SceneRecord& r) {  // under mutex
    if (opt.quiet) return;
    const int done = summary.skipped + done_now;
    const double elapsed = SecondsSince(run_t0);
    const double rate = done_now > 0 ? done_now / elapsed : 0.0;
    const double eta = rate > 0 ? (summary.in_shard - done) / rate : NAN;
    if (opt.terminal_progress) {
      constexpr int kWidth = 30;
      const int filled = summary.in_shard > 0 ? kWidth * done / summary.in_shard : kWidth;
      std::fprintf(stderr, "\r[%s%s] %d/%d scenes  %.2f scenes/s  ETA %s   ",
                   std::string(filled, '#').c_str(), std::string(kWidth - filled, '.').c_str(),
                   done, summary.in_shard, rate, FormatDuration(eta).c_str());
    } else {
      std::fprintf(stderr, "dataset: %d/%d scenes, %s %s (%.2f s), %.2f scenes/s, ETA %s\n", done,
                   summary.in_shard, SceneName(r.index).c_str(), r.status.c_str(), r.total_s,
                   rate, FormatDuration(eta).c_str());
    }
    std::fflush(stderr);
  };

  // Records a finished (or failed) scene: manifest, summary, progress.
  auto finish = [&](const SceneRecord& r) {
    std::lock_guard<std::mutex> lock(mutex);
    manifest.scenes[slot[r.index]] = r;
    if (r.status == "complete") {
      ++summary.generated;
      ++done_now;
      summary.generate_s += r.generate_s;
      summary.settle_s += r.settle_s;
      summary.render_s += r.render_s;
      summary.write_s += r.write_s;
    } else {
      ++summary.failed;
      if (summary.first_error.empty()) {
        summary.first_error = "scene " + SceneName(r.index) + ": " + r.error;
      }
    }
    try {
      WriteFileAtomic(manifest_path, ManifestToJson(manifest));
    } catch (const std::exception& e) {
      failed = true;
      if (summary.first_error.empty()) summary.first_error = e.what();
    }
    report(r);
  };

  // Each worker simulates scene i + 1 while a writer thread of its own writes scene i (at
  // most one scene being written per worker, so at most two in memory).
  auto worker = [&] {
    std::future<void> writing;
    while (!stopping()) {
      const std::size_t k = next++;
      if (k >= todo.size()) break;
      const int index = todo[k];
      SceneRecord r = manifest.scenes[slot[index]];
      const auto ts = std::chrono::steady_clock::now();
      auto scene = std::make_shared<GeneratedScene>();
      try {
        *scene = GenerateScene(SceneSpecFor(spec, index), spec_dir);
        scene->truth.settle.wall_time_s = 0.0;  // reproducible bytes; the time is in the manifest
      } catch (const std::exception& e) {
        r.status = "failed";
        r.error = e.what();
        failed = true;
        finish(r);
        continue;
      }
      if (writing.valid()) writing.get();
      // A failed write stops the run: this scene, simulated meanwhile, stays pending.
      if (failed.load()) break;
      writing = std::async(std::launch::async, [&, scene, r, index, ts]() mutable {
        try {
          const auto tw = std::chrono::steady_clock::now();
          WriteSceneFolder(opt.out / SceneName(index), *scene, opt.outputs);
          r.status = "complete";
          r.timed = true;
          r.generate_s = scene->times.generate_s;
          r.settle_s = scene->times.settle_s;
          r.render_s = scene->times.render_s;
          r.write_s = SecondsSince(tw);
          r.total_s = SecondsSince(ts);
          r.settled = scene->truth.settle.settled;
          r.retries = scene->truth.settle.retries;
          r.error.clear();
        } catch (const std::exception& e) {
          r.status = "failed";
          r.error = e.what();
          failed = true;
        }
        scene.reset();  // free the frame before the next one is written
        finish(r);
      });
    }
    if (writing.valid()) writing.get();
  };

  if (threads == 1) {
    worker();
  } else {
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
  }
  if (opt.terminal_progress && !opt.quiet) std::fprintf(stderr, "\n");

  summary.pending = summary.in_shard - summary.skipped - summary.generated - summary.failed;
  summary.interrupted = opt.stop && opt.stop->load();
  summary.wall_s = SecondsSince(t0);
  return summary;
}

Manifest MergeManifests(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir.string() + ": no such dataset folder");
  static const std::regex kName(R"(^manifest(\.shard-\d+-of-\d+)?\.json$)");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (std::regex_match(e.path().filename().string(), kName)) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    throw InputError(dir.string() + ": no manifest.json or manifest.shard-*-of-*.json to merge");
  }
  Manifest merged;
  std::map<int, SceneRecord> best;
  bool first = true;
  for (const auto& f : files) {
    const Manifest m = ManifestFromJson(ReadFile(f), f.string());
    if (first) {
      merged = m;
      merged.scenes.clear();
      merged.shard = "all";
      first = false;
    } else if (m.spec_hash != merged.spec_hash || m.master_seed != merged.master_seed ||
               m.outputs != merged.outputs) {
      throw InputError(f.string() + ": belongs to another dataset (spec " + m.spec_hash +
                       ", seed " + std::to_string(m.master_seed) + ", outputs " + m.outputs +
                       ") than " + files.front().string() + " (spec " + merged.spec_hash +
                       ", seed " + std::to_string(merged.master_seed) + ", outputs " +
                       merged.outputs + ")");
    }
    merged.count = std::max(merged.count, m.count);
    for (const auto& r : m.scenes) {
      auto it = best.find(r.index);
      if (it == best.end() || RecordRank(r) > RecordRank(it->second)) best[r.index] = r;
    }
  }
  const SceneSpec spec = SceneSpecFromJsonText(merged.spec_json, files.front().string() + ": /spec");
  const SceneOutputs outputs = ParseOutputs(merged.outputs, files.front().string() + ": /outputs");
  for (int i = 0; i < merged.count; ++i) {
    SceneRecord r;
    auto it = best.find(i);
    if (it != best.end()) r = it->second;
    r.index = i;
    r.seed = SceneSeed(spec.seed, i);
    const bool on_disk = SceneCompleteOnDisk(dir / SceneName(i),
                                             SceneSpecToJsonText(SceneSpecFor(spec, i)), outputs);
    if (on_disk && r.status != "complete") {
      r = SceneRecord{};
      r.index = i;
      r.seed = SceneSeed(spec.seed, i);
      r.status = "complete";
    } else if (!on_disk && r.status == "complete") {
      r = SceneRecord{};
      r.index = i;
      r.seed = SceneSeed(spec.seed, i);
      r.status = "pending";
    }
    merged.scenes.push_back(r);
  }
  WriteFileAtomic(dir / "manifest.json", ManifestToJson(merged));
  return merged;
}

void PrintDatasetSummary(const DatasetOptions& opt, const DatasetSummary& s) {
  std::printf("dataset %s: %d scenes in %s%s: %d generated, %d already complete, %d failed, "
              "%d not done%s\n",
              opt.out.string().c_str(), s.in_shard,
              opt.shard.Whole() ? "the whole dataset" : ("shard " + opt.shard.ToString()).c_str(),
              opt.shard.Whole() ? "" : " of the dataset", s.generated, s.skipped, s.failed,
              s.pending, s.interrupted ? " (interrupted)" : "");
  if (s.generated > 0) {
    const double n = s.generated;
    std::printf("time: %.1f s wall, %.2f scenes/s (outputs %s); per scene: generate %.3f s, "
                "settle %.3f s, render %.3f s, write %.3f s\n",
                s.wall_s, n / s.wall_s, OutputsToString(opt.outputs).c_str(), s.generate_s / n,
                s.settle_s / n, s.render_s / n, s.write_s / n);
  }
  if (s.stale_removed > 0) {
    std::printf("removed %d leftover temporary folder(s) of an earlier run\n", s.stale_removed);
  }
  if (!s.first_error.empty()) std::printf("first failure: %s\n", s.first_error.c_str());
  if (s.pending > 0 || s.failed > 0) {
    std::printf("the manifest lists only complete scenes as complete; rerun the same command "
                "to resume\n");
  }
}

}  // namespace tangle::cli
