#include "tangle/perception/tubes_io.h"

#include <array>
#include <cmath>
#include <cstring>

#include <nlohmann/json.hpp>

#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"

namespace tangle {

namespace {

using Json = nlohmann::ordered_json;
constexpr double kUnitAxisTolerance = 1e-3;

Json VecJson(const Vec3& v) { return Json::array({v.x(), v.y(), v.z()}); }

class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}
  [[noreturn]] void Fail(const std::string& pointer, const std::string& value,
                         const std::string& why) const {
    throw InputError(source_ + ": " + pointer + " = " + value + ": " + why);
  }
  const nlohmann::json& Member(const nlohmann::json& obj, const std::string& ptr,
                               const std::string& key) const {
    if (!obj.is_object()) Fail(ptr, obj.dump().substr(0, 80), "expected an object");
    auto it = obj.find(key);
    if (it == obj.end()) Fail(ptr + "/" + key, "(missing)", "required");
    return *it;
  }
  double Number(const nlohmann::json& obj, const std::string& ptr, const std::string& key) const {
    const auto& j = Member(obj, ptr, key);
    if (!j.is_number() || !std::isfinite(j.get<double>())) Fail(ptr + "/" + key, j.dump(), "expected a finite number");
    return j.get<double>();
  }
  int Int(const nlohmann::json& obj, const std::string& ptr, const std::string& key, int min) const {
    const auto& j = Member(obj, ptr, key);
    if (!j.is_number_integer() || j.get<std::int64_t>() < min || j.get<std::int64_t>() > INT32_MAX) {
      Fail(ptr + "/" + key, j.dump(), "expected an integer >= " + std::to_string(min));
    }
    return j.get<int>();
  }
  Vec3 Vector(const nlohmann::json& obj, const std::string& ptr, const std::string& key) const {
    const auto& j = Member(obj, ptr, key);
    if (!j.is_array() || j.size() != 3) Fail(ptr + "/" + key, j.dump(), "expected [x, y, z]");
    Vec3 v;
    for (int i = 0; i < 3; ++i) {
      if (!j[i].is_number() || !std::isfinite(j[i].get<double>())) {
        Fail(ptr + "/" + key, j.dump(), "expected three finite numbers");
      }
      v[i] = j[i].get<double>();
    }
    return v;
  }
  std::vector<int> Indices(const nlohmann::json& j, const std::string& ptr) const {
    if (!j.is_array()) Fail(ptr, j.dump().substr(0, 80), "expected an array of indices");
    std::vector<int> out;
    out.reserve(j.size());
    for (std::size_t i = 0; i < j.size(); ++i) {
      if (!j[i].is_number_integer() || j[i].get<std::int64_t>() < 0 || j[i].get<std::int64_t>() > INT32_MAX) {
        Fail(ptr + "/" + std::to_string(i), j[i].dump(), "expected an index >= 0");
      }
      out.push_back(j[i].get<int>());
    }
    return out;
  }

 private:
  std::string source_;
};

// Distinct, saturated colours from the golden-angle hue sequence; deterministic.
std::array<std::uint8_t, 3> Colour(std::size_t k) {
  const double h = std::fmod(k * 0.618033988749895, 1.0) * 6.0;
  const double s = 0.85, v = 0.95;
  const int i = static_cast<int>(h) % 6;
  const double f = h - std::floor(h);
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = v, g = t, b = p;
  switch (i) {
    case 1: r = q; g = v; b = p; break;
    case 2: r = p; g = v; b = t; break;
    case 3: r = p; g = q; b = v; break;
    case 4: r = t; g = p; b = v; break;
    case 5: r = v; g = p; b = q; break;
    default: break;
  }
  return {static_cast<std::uint8_t>(255 * r), static_cast<std::uint8_t>(255 * g),
          static_cast<std::uint8_t>(255 * b)};
}

template <typename T>
void Append(std::string& out, const T& value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));  // little-endian hosts only (x86-64, arm64)
  out.append(bytes, sizeof(T));
}

}  // namespace

std::string TubesToJsonText(const PerceptionResult& result, const std::string& params_json_text) {
  const PerceptionSummary& s = result.summary;
  Json root;
  root["format_version"] = kTubesFormatVersion;
  root["units"] = "m";
  root["frame"] = "input cloud (camera frame for sensor clouds)";
  root["pipeline"] = s.pipeline;
  Json counts = Json::array();
  for (const auto& [name, n] : s.filter_counts) counts.push_back({{"step", name}, {"points", n}});
  root["summary"] = {{"timing_s",
                      {{"filtering", s.filtering_s},
                       {"segmentation", s.segmentation_s},
                       {"fitting", s.fitting_s},
                       {"joining", s.joining_s},
                       {"total", s.total_s}}},
                     {"input_points", s.input_points},
                     {"filtered_points", s.filtered_points},
                     {"segment_count", s.segment_count},
                     {"cylinder_count", s.cylinder_count},
                     {"tube_count", result.tubes.size()},
                     {"filter_counts", counts}};
  root["params"] = params_json_text.empty() ? Json::object() : Json::parse(params_json_text);
  Json tubes = Json::array();
  for (const PerceivedTube& t : result.tubes) {
    Json cyls = Json::array();
    for (const Cylinder& c : t.cylinders) {
      cyls.push_back({{"centre", VecJson(c.centre)},
                      {"axis", VecJson(c.axis)},
                      {"radius_m", c.radius_m},
                      {"length_m", c.length_m},
                      {"end0", VecJson(c.end0)},
                      {"end1", VecJson(c.end1)},
                      {"inlier_count", c.inlier_count}});
    }
    tubes.push_back({{"length_m", t.length_m}, {"cylinders", cyls}, {"point_indices", t.point_indices}});
  }
  root["tubes"] = tubes;
  root["segments"] = result.segments;
  return root.dump(1) + "\n";
}

void WriteTubesJson(const std::filesystem::path& path, const PerceptionResult& result,
                    const std::string& params_json_text) {
  WriteFileAtomic(path, TubesToJsonText(result, params_json_text));
}

PerceptionResult TubesFromJsonText(const std::string& text, const std::string& source_name) {
  nlohmann::json root;
  try {
    root = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(source_name + ": not valid JSON (byte " + std::to_string(e.byte) + ")");
  } catch (const nlohmann::json::out_of_range&) {
    // A number beyond double, such as 1e999 (found by fuzzing: it escaped as a raw exception).
    throw InputError(source_name + ": not valid JSON (a number out of the range of a double)");
  }
  const Reader r(source_name);
  const int version = r.Int(root, "", "format_version", 0);
  if (version != kTubesFormatVersion) {
    r.Fail("/format_version", std::to_string(version), "expected " + std::to_string(kTubesFormatVersion));
  }
  PerceptionResult out;
  if (root.contains("pipeline") && root["pipeline"].is_string()) {
    out.summary.pipeline = root["pipeline"].get<std::string>();
  }
  if (root.contains("summary")) {
    const auto& s = root["summary"];
    if (s.contains("timing_s")) {
      const auto& t = s["timing_s"];
      const std::string p = "/summary/timing_s";
      out.summary.filtering_s = r.Number(t, p, "filtering");
      out.summary.segmentation_s = r.Number(t, p, "segmentation");
      out.summary.fitting_s = r.Number(t, p, "fitting");
      out.summary.joining_s = r.Number(t, p, "joining");
      out.summary.total_s = r.Number(t, p, "total");
    }
    out.summary.input_points = r.Int(s, "/summary", "input_points", 0);
    out.summary.filtered_points = r.Int(s, "/summary", "filtered_points", 0);
    out.summary.segment_count = r.Int(s, "/summary", "segment_count", 0);
    out.summary.cylinder_count = r.Int(s, "/summary", "cylinder_count", 0);
    if (s.contains("filter_counts") && s["filter_counts"].is_array()) {
      for (std::size_t i = 0; i < s["filter_counts"].size(); ++i) {
        const auto& fc = s["filter_counts"][i];
        const std::string p = "/summary/filter_counts/" + std::to_string(i);
        const auto& step = r.Member(fc, p, "step");
        if (!step.is_string()) r.Fail(p + "/step", step.dump(), "expected a string");
        out.summary.filter_counts.emplace_back(step.get<std::string>(), r.Int(fc, p, "points", 0));
      }
    }
  }
  const auto& tubes = r.Member(root, "", "tubes");
  if (!tubes.is_array()) r.Fail("/tubes", tubes.dump().substr(0, 80), "expected an array");
  for (std::size_t ti = 0; ti < tubes.size(); ++ti) {
    const std::string tp = "/tubes/" + std::to_string(ti);
    const auto& tj = tubes[ti];
    PerceivedTube tube;
    tube.length_m = r.Number(tj, tp, "length_m");
    if (tube.length_m < 0) r.Fail(tp + "/length_m", std::to_string(tube.length_m), "must be >= 0");
    const auto& cyls = r.Member(tj, tp, "cylinders");
    if (!cyls.is_array()) r.Fail(tp + "/cylinders", cyls.dump().substr(0, 80), "expected an array");
    for (std::size_t ci = 0; ci < cyls.size(); ++ci) {
      const std::string cp = tp + "/cylinders/" + std::to_string(ci);
      const auto& cj = cyls[ci];
      Cylinder c;
      c.centre = r.Vector(cj, cp, "centre");
      c.axis = r.Vector(cj, cp, "axis");
      if (std::abs(c.axis.norm() - 1.0) > kUnitAxisTolerance) {
        r.Fail(cp + "/axis", cj["axis"].dump(), "expected a unit vector");
      }
      c.axis.normalize();
      c.radius_m = r.Number(cj, cp, "radius_m");
      if (!(c.radius_m > 0)) r.Fail(cp + "/radius_m", std::to_string(c.radius_m), "must be > 0");
      c.length_m = r.Number(cj, cp, "length_m");
      if (c.length_m < 0) r.Fail(cp + "/length_m", std::to_string(c.length_m), "must be >= 0");
      c.end0 = r.Vector(cj, cp, "end0");
      c.end1 = r.Vector(cj, cp, "end1");
      c.inlier_count = r.Int(cj, cp, "inlier_count", 0);
      tube.cylinders.push_back(c);
    }
    if (tj.contains("point_indices")) tube.point_indices = r.Indices(tj["point_indices"], tp + "/point_indices");
    out.tubes.push_back(std::move(tube));
  }
  if (root.contains("segments")) {
    const auto& segs = root["segments"];
    if (!segs.is_array()) r.Fail("/segments", segs.dump().substr(0, 80), "expected an array");
    for (std::size_t i = 0; i < segs.size(); ++i) {
      out.segments.push_back(r.Indices(segs[i], "/segments/" + std::to_string(i)));
    }
  }
  return out;
}

PerceptionResult ReadTubesJson(const std::filesystem::path& path) {
  return TubesFromJsonText(ReadFile(path), path.string());
}

void WriteSegmentsPly(const std::filesystem::path& path, const Cloud& cloud,
                      const PerceptionResult& result) {
  std::size_t n = 0;
  for (const auto& seg : result.segments) n += seg.size();
  std::string body;
  body.reserve(n * 15);
  for (std::size_t k = 0; k < result.segments.size(); ++k) {
    const auto rgb = Colour(k);
    for (const int i : result.segments[k]) {
      if (i < 0 || static_cast<std::size_t>(i) >= cloud.size()) {
        throw InputError("WriteSegmentsPly: segment " + std::to_string(k) + " has index " +
                         std::to_string(i) + " outside the cloud of " + std::to_string(cloud.size()));
      }
      const Vec3f& p = cloud.points[i];
      Append(body, p.x());
      Append(body, p.y());
      Append(body, p.z());
      body.append(reinterpret_cast<const char*>(rgb.data()), 3);
    }
  }
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment tangle segments (metres, input frame)\n"
      "element vertex " + std::to_string(n) +
      "\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  WriteFileAtomic(path, header + body);
}

void WriteCylindersPly(const std::filesystem::path& path, const PerceptionResult& result) {
  constexpr int kSides = 16;
  std::string verts, faces;
  std::size_t n_verts = 0, n_faces = 0;
  auto face = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    Append(faces, static_cast<std::uint8_t>(3));
    Append(faces, a);
    Append(faces, b);
    Append(faces, c);
    ++n_faces;
  };
  for (std::size_t t = 0; t < result.tubes.size(); ++t) {
    const auto rgb = Colour(t);
    for (const Cylinder& c : result.tubes[t].cylinders) {
      const Vec3 w = c.axis.normalized();
      const Vec3 u = w.unitOrthogonal();
      const Vec3 v = w.cross(u);
      const auto base = static_cast<std::uint32_t>(n_verts);
      // Ring vertices at both ends, then the two cap centres.
      for (int end = 0; end < 2; ++end) {
        const Vec3& e = end == 0 ? c.end0 : c.end1;
        for (int k = 0; k < kSides; ++k) {
          const double a = 2 * 3.14159265358979323846 * k / kSides;
          const Vec3 p = e + c.radius_m * (std::cos(a) * u + std::sin(a) * v);
          Append(verts, static_cast<float>(p.x()));
          Append(verts, static_cast<float>(p.y()));
          Append(verts, static_cast<float>(p.z()));
          verts.append(reinterpret_cast<const char*>(rgb.data()), 3);
        }
      }
      for (const Vec3* e : {&c.end0, &c.end1}) {
        Append(verts, static_cast<float>(e->x()));
        Append(verts, static_cast<float>(e->y()));
        Append(verts, static_cast<float>(e->z()));
        verts.append(reinterpret_cast<const char*>(rgb.data()), 3);
      }
      n_verts += 2 * kSides + 2;
      const std::uint32_t c0 = base + 2 * kSides, c1 = c0 + 1;
      for (int k = 0; k < kSides; ++k) {
        const std::uint32_t a0 = base + k, a1 = base + (k + 1) % kSides;
        const std::uint32_t b0 = a0 + kSides, b1 = a1 + kSides;
        face(a0, a1, b1);
        face(a0, b1, b0);
        face(c0, a1, a0);
        face(c1, b0, b1);
      }
    }
  }
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment tangle perceived cylinders (metres)\n"
      "element vertex " + std::to_string(n_verts) +
      "\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      "element face " + std::to_string(n_faces) +
      "\nproperty list uchar uint vertex_indices\nend_header\n";
  WriteFileAtomic(path, header + verts + faces);
}

}  // namespace tangle
