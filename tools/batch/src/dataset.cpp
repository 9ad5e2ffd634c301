#include "tangle/batch/dataset.h"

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

#include "tangle/batch/worker_pool.h"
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
      if (ParseNonNegativeInt(m[1].str(), &index) && shard.Contains(index))
        doomed.push_back(e.path());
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

}  // namespace

std::string ShardSpec::ToString() const {
  return std::to_string(index) + "/" + std::to_string(count);
}

ShardSpec ParseShard(const std::string& text, const std::string& flag) {
  const auto slash = text.find('/');
  ShardSpec s;
  const std::string why = " (expected i/n with 0 <= i < n, e.g. 0/4)";
  if (slash == std::string::npos || !ParseNonNegativeInt(Trim(text.substr(0, slash)), &s.index) ||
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
    } else if (item == "pcd_compressed") {
      o.pcd = true;
      o.pcd_compressed = true;
    } else if (item == "png" || item == "pngs") {
      o.pngs = true;
    } else if (item == "glb") {
      o.glb = true;
    } else {
      throw InputError(
          flag + " \"" + text + "\": unknown output \"" + item +
          "\" (known: all, none, or a comma list of ply, pcd, pcd_compressed, png, glb)");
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
  add(o.pcd, o.pcd_compressed ? "pcd_compressed" : "pcd");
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
  return static_cast<int>(std::count_if(
      scenes.begin(), scenes.end(), [](const SceneRecord& r) { return r.status == "complete"; }));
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

namespace {

// The manifest of this run before any scene is made: spec, seed, shard and outputs.
Manifest NewManifest(const SceneSpec& spec, const DatasetOptions& opt) {
  Manifest manifest;
  manifest.tangle_version = TANGLE_VERSION;
  manifest.spec_name = spec.name;
  manifest.spec_hash = SpecHash(spec);
  manifest.spec_json = SceneSpecToJsonText(spec);
  manifest.master_seed = spec.seed;
  manifest.count = opt.count;
  manifest.shard = opt.shard.Whole() ? "all" : opt.shard.ToString();
  manifest.outputs = OutputsToString(opt.outputs);
  return manifest;
}

// The records an earlier run left in this run's manifest file. Refuses to mix datasets: every
// manifest already in the folder must be of this spec and these outputs.
std::map<int, SceneRecord> EarlierRecords(const fs::path& out, const fs::path& manifest_path,
                                          const Manifest& manifest) {
  std::map<int, SceneRecord> previous;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(out, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("manifest", 0) != 0 || e.path().extension() != ".json") continue;
    const Manifest old = ManifestFromJson(ReadFile(e.path()), e.path().string());
    if (old.spec_hash != manifest.spec_hash) {
      throw InputError(e.path().string() + ": the folder holds a dataset of spec \"" +
                       old.spec_name + "\" (" + old.spec_hash + "), not of \"" +
                       manifest.spec_name + "\" (" + manifest.spec_hash +
                       "); use another output folder");
    }
    if (old.outputs != manifest.outputs) {
      throw InputError(e.path().string() + ": the dataset was made with --outputs " + old.outputs +
                       ", this run asks for " + manifest.outputs);
    }
    if (e.path() == manifest_path) {
      for (const auto& r : old.scenes) previous[r.index] = r;
    }
  }
  return previous;
}

// One run over the scenes of a shard: the manifest, the summary and the progress, shared by
// the workers under one lock.
class DatasetRun {
 public:
  DatasetRun(const SceneSpec& spec, const fs::path& spec_dir, const DatasetOptions& opt)
      : spec_(spec),
        spec_dir_(spec_dir),
        opt_(opt),
        manifest_path_(opt.out / ManifestFileName(opt.shard)),
        manifest_(NewManifest(spec, opt)) {}

  // Lists the shard's scenes in the manifest, complete when found complete on disk; returns
  // the indices still to make. The manifest is written, which also proves the folder writable
  // before any scene is simulated.
  std::vector<int> Plan(DatasetSummary* summary) {
    const auto previous = EarlierRecords(opt_.out, manifest_path_, manifest_);
    summary->stale_removed = RemoveStaleTemporaries(opt_.out, opt_.shard);
    std::vector<int> todo;
    for (int i = 0; i < opt_.count; ++i) {
      if (!opt_.shard.Contains(i)) continue;
      ++summary->in_shard;
      SceneRecord r;
      r.index = i;
      r.seed = SceneSeed(spec_.seed, i);
      const std::string expected = SceneSpecToJsonText(SceneSpecFor(spec_, i));
      if (SceneCompleteOnDisk(opt_.out / SceneName(i), expected, opt_.outputs)) {
        auto it = previous.find(i);
        if (it != previous.end() && it->second.status == "complete" && it->second.seed == r.seed) {
          r = it->second;
        }
        r.status = "complete";
        r.error.clear();
        ++summary->skipped;
      } else {
        todo.push_back(i);
      }
      slot_[i] = manifest_.scenes.size();
      manifest_.scenes.push_back(r);
    }
    WriteFileAtomic(manifest_path_, ManifestToJson(manifest_));
    summary_ = summary;
    run_t0_ = std::chrono::steady_clock::now();
    return todo;
  }

  bool Stopping() const { return failed_.load() || (opt_.stop && opt_.stop->load()); }

  // Simulates scene `index`, then hands it to a writer thread of the calling worker (waiting
  // for the worker's previous write first), so that a worker simulates scene i + 1 while
  // scene i is written, with at most two scenes of a worker in memory.
  void Make(int index, std::future<void>* writing) {
    SceneRecord r = Record(index);
    const auto ts = std::chrono::steady_clock::now();
    auto scene = std::make_shared<GeneratedScene>();
    try {
      *scene =
          GenerateScene(SceneSpecFor(spec_, index), spec_dir_, [this] { return TakeCapture(); });
      scene->truth.settle.wall_time_s = 0.0;  // reproducible bytes; the time is in the manifest
    } catch (const std::exception& e) {
      r.status = "failed";
      r.error = e.what();
      failed_ = true;
      Finish(r);
      return;
    }
    if (writing->valid()) writing->get();
    // A failed write stops the run: this scene, simulated meanwhile, stays pending.
    if (failed_.load()) return;
    *writing = std::async(std::launch::async, [this, scene, r, index, ts]() mutable {
      Write(index, std::move(scene), ts, r);
    });
  }

 private:
  SceneRecord Record(int index) {
    std::lock_guard<std::mutex> lock(mutex_);
    return manifest_.scenes[slot_.at(index)];
  }

  void Write(int index, std::shared_ptr<GeneratedScene> scene,
             std::chrono::steady_clock::time_point ts, SceneRecord r) {
    try {
      const auto tw = std::chrono::steady_clock::now();
      WriteSceneFolder(opt_.out / SceneName(index), *scene, opt_.outputs);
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
      failed_ = true;
    }
    GiveCapture(std::move(scene->capture));  // its buffers go to the next scene simulated
    scene.reset();
    Finish(r);
  }

  // A written scene's capture, for the next frame to reuse (GenerateScene, once settled), or
  // none. A worker takes one per scene and its writer gives one back per scene, so no more wait
  // here than there are workers.
  Capture TakeCapture() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (spare_captures_.empty()) return {};
    Capture c = std::move(spare_captures_.back());
    spare_captures_.pop_back();
    return c;
  }
  void GiveCapture(Capture c) {
    std::lock_guard<std::mutex> lock(mutex_);
    spare_captures_.push_back(std::move(c));
  }

  // Records a finished (or failed) scene: manifest, summary, progress.
  void Finish(const SceneRecord& r) {
    std::lock_guard<std::mutex> lock(mutex_);
    manifest_.scenes[slot_.at(r.index)] = r;
    DatasetSummary& summary = *summary_;
    if (r.status == "complete") {
      ++summary.generated;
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
      WriteFileAtomic(manifest_path_, ManifestToJson(manifest_));
    } catch (const std::exception& e) {
      failed_ = true;
      if (summary.first_error.empty()) summary.first_error = e.what();
    }
    if (opt_.progress) {
      DatasetProgress p;
      p.scene = &r;
      p.generated_now = summary.generated;
      p.done = summary.skipped + summary.generated;
      p.in_shard = summary.in_shard;
      p.elapsed_s = SecondsSince(run_t0_);
      opt_.progress(p);
    }
  }

  const SceneSpec& spec_;
  const fs::path& spec_dir_;
  const DatasetOptions& opt_;
  const fs::path manifest_path_;
  Manifest manifest_;
  std::map<int, std::size_t> slot_;  // scene index -> position in manifest_.scenes
  DatasetSummary* summary_ = nullptr;
  std::chrono::steady_clock::time_point run_t0_;
  std::mutex mutex_;
  std::vector<Capture> spare_captures_;  // under mutex_
  std::atomic<bool> failed_{false};
};

}  // namespace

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
  DatasetSummary summary;
  DatasetRun run(spec, spec_dir, opt);
  const std::vector<int> todo = run.Plan(&summary);
  WorkerPool pool(opt.threads, todo.size());
  pool.RunWithState<std::future<void>>(
      todo.size(), [&](std::size_t k, std::future<void>& writing) { run.Make(todo[k], &writing); },
      [](std::future<void>& writing) {
        if (writing.valid()) writing.get();
      },
      [&] { return run.Stopping(); });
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
  const SceneSpec spec =
      SceneSpecFromJsonText(merged.spec_json, files.front().string() + ": /spec");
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

}  // namespace tangle::cli
