#include "bop.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>

#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"
#include "tangle/sim/mesh.h"
#include "tangle/sim/sensor.h"

namespace tangle::cli {
namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

constexpr int kImagesPerBopScene = 1000;
constexpr double kMmPerM = 1000.0;
// bop_toolkit calc_gt_info.py: a pixel of the object's silhouette is visible when the
// measured distance is no more than 15 mm in front of the object's own, or missing.
constexpr double kVisibilityTolerance_mm = 15.0;
// calc_gt_info.py renders the object alone on a canvas three times the image in each
// direction (the image in the middle), so that px_count_all and bbox_obj count the part of the
// silhouette outside the image too.
constexpr int kCanvasImages = 3;
// BOP'19 test targets: instances with at least 10 % of their silhouette visible.
constexpr double kMinTargetVisibFract = 0.1;

std::string Id6(int id) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06d", id);
  return buf;
}

Json RotationRowMajor(const Eigen::Matrix3d& R) {
  Json a = Json::array();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) a.push_back(R(r, c));
  }
  return a;
}

Json TranslationMm(const Vec3& t) {
  return Json::array({t.x() * kMmPerM, t.y() * kMmPerM, t.z() * kMmPerM});
}

/// First entry t > 0 of the ray {s d} into the capsule [a, b] of radius r (squared radius r2),
/// +inf when the ray misses it: the smallest entry into the cylinder or the two end balls.
double RayCapsuleEntry(const Vec3& d, const Vec3& a, const Vec3& b, double r2) {
  double best = std::numeric_limits<double>::infinity();
  const Vec3 axis = b - a;
  const double len2 = axis.squaredNorm();
  const Vec3 oa = -a;  // ray origin (0) minus a
  if (len2 > 1e-24) {
    const double dw = d.dot(axis) / len2, ow = oa.dot(axis) / len2;
    const Vec3 dp = d - dw * axis, op = oa - ow * axis;
    const double A = dp.squaredNorm(), B = 2.0 * op.dot(dp), C = op.squaredNorm() - r2;
    const double disc = B * B - 4.0 * A * C;
    if (A > 0.0 && disc >= 0.0) {
      const double t = (-B - std::sqrt(disc)) / (2.0 * A);
      const double along = ow + t * dw;  // fraction along the axis
      if (t > 0.0 && along >= 0.0 && along <= 1.0) best = t;
    }
  }
  for (const Vec3* c : {&a, &b}) {
    const Vec3 oc = -*c;
    const double A = d.squaredNorm(), B = 2.0 * oc.dot(d), C = oc.squaredNorm() - r2;
    const double disc = B * B - 4.0 * A * C;
    if (disc < 0.0) continue;
    const double t = (-B - std::sqrt(disc)) / (2.0 * A);
    if (t > 0.0) best = std::min(best, t);
  }
  return best;
}

/// One tube rendered alone on the toolkit's large canvas (image pixels u in [-W, 2W),
/// v in [-H, 2H)), stored over the box of canvas pixels its capsules may cover. depth_m: z of
/// the first entry into the tube's capsules, 0 where the ray misses it (exact capsules, as
/// tangle renders them).
struct AloneRender {
  int u0 = 0, v0 = 0, width = 0, height = 0;  ///< stored box, image pixel coordinates
  std::vector<float> depth_m;
  float At(int u, int v) const {
    if (u < u0 || v < v0 || u >= u0 + width || v >= v0 + height) return 0.0f;
    return depth_m[static_cast<std::size_t>(v - v0) * width + (u - u0)];
  }
};

AloneRender RenderAlone(const TubeTruth& tube, const SensorSpec& sensor) {
  const CameraIntrinsics& K = sensor.intrinsics;
  const Pose T_camera_tube = sensor.T_world_camera.inverse() * tube.T_world_tube;
  const double r = tube.geometry.radius_m;
  const double r2 = r * r;
  std::vector<Vec3> nodes;
  for (const Vec3& n : tube.geometry.nodes) nodes.push_back(T_camera_tube * n);
  const int margin_images = (kCanvasImages - 1) / 2;
  const int u_lo = -margin_images * K.width, v_lo = -margin_images * K.height;
  const int u_hi = (margin_images + 1) * K.width - 1, v_hi = (margin_images + 1) * K.height - 1;
  // Per capsule, the canvas box of its axis-aligned bounding box (the whole canvas when it
  // reaches behind the camera or the lens distorts).
  std::vector<std::array<int, 4>> boxes;
  AloneRender out;
  int bu0 = u_hi + 1, bv0 = v_hi + 1, bu1 = u_lo - 1, bv1 = v_lo - 1;
  for (const auto& seg : tube.geometry.segments) {
    const Vec3& a = nodes[seg[0]];
    const Vec3& b = nodes[seg[1]];
    const Vec3 lo = a.cwiseMin(b).array() - r, hi = a.cwiseMax(b).array() + r;
    int u0 = u_lo, v0 = v_lo, u1 = u_hi, v1 = v_hi;
    if (lo.z() > 1e-6 && !K.HasDistortion()) {
      double umin = 1e30, vmin = 1e30, umax = -1e30, vmax = -1e30;
      for (int k = 0; k < 8; ++k) {
        const Vec3 p((k & 1) ? hi.x() : lo.x(), (k & 2) ? hi.y() : lo.y(),
                     (k & 4) ? hi.z() : lo.z());
        const double u = K.fx * p.x() / p.z() + K.cx, v = K.fy * p.y() / p.z() + K.cy;
        umin = std::min(umin, u), umax = std::max(umax, u);
        vmin = std::min(vmin, v), vmax = std::max(vmax, v);
      }
      constexpr double kMargin_px = 1.0;
      u0 = static_cast<int>(std::max<double>(u_lo, std::floor(umin - kMargin_px)));
      v0 = static_cast<int>(std::max<double>(v_lo, std::floor(vmin - kMargin_px)));
      u1 = static_cast<int>(std::min<double>(u_hi, std::ceil(umax + kMargin_px)));
      v1 = static_cast<int>(std::min<double>(v_hi, std::ceil(vmax + kMargin_px)));
    }
    boxes.push_back({u0, v0, u1, v1});
    bu0 = std::min(bu0, u0), bv0 = std::min(bv0, v0);
    bu1 = std::max(bu1, u1), bv1 = std::max(bv1, v1);
  }
  if (bu1 < bu0 || bv1 < bv0) return out;
  out.u0 = bu0, out.v0 = bv0, out.width = bu1 - bu0 + 1, out.height = bv1 - bv0 + 1;
  out.depth_m.assign(static_cast<std::size_t>(out.width) * out.height, 0.0f);
  for (std::size_t s = 0; s < boxes.size(); ++s) {
    const Vec3& a = nodes[tube.geometry.segments[s][0]];
    const Vec3& b = nodes[tube.geometry.segments[s][1]];
    const auto [u0, v0, u1, v1] = boxes[s];
    for (int v = v0; v <= v1; ++v) {
      for (int u = u0; u <= u1; ++u) {
        const Vec3 d = K.HasDistortion() ? PixelRay(K, u, v)
                                         : Vec3((u - K.cx) / K.fx, (v - K.cy) / K.fy, 1.0);
        const double t = RayCapsuleEntry(d, a, b, r2);
        if (!std::isfinite(t)) continue;
        float& z = out.depth_m[static_cast<std::size_t>(v - out.v0) * out.width + (u - out.u0)];
        const float zt = static_cast<float>(t * d.z());
        if (z == 0.0f || zt < z) z = zt;
      }
    }
  }
  return out;
}

/// The toolkit's calc_2d_bbox: [x_min, y_min, x_max - x_min, y_max - y_min] of the pixels,
/// [-1, -1, -1, -1] when there are none.
struct BoxCount {
  int umin = std::numeric_limits<int>::max(), vmin = std::numeric_limits<int>::max();
  int umax = std::numeric_limits<int>::min(), vmax = std::numeric_limits<int>::min();
  int n = 0;
  void Add(int u, int v) {
    ++n;
    umin = std::min(umin, u), umax = std::max(umax, u);
    vmin = std::min(vmin, v), vmax = std::max(vmax, v);
  }
  Json Box() const {
    if (n == 0) return Json::array({-1, -1, -1, -1});
    return Json::array({umin, vmin, umax - umin, vmax - vmin});
  }
};

/// Distance along the camera ray of pixel (u, v) per unit of depth z (the toolkit compares
/// distances, not depths: depth_im_to_dist_im).
double DistancePerDepth(const CameraIntrinsics& K, int u, int v) {
  const double x = (u - K.cx) / K.fx, y = (v - K.cy) / K.fy;
  return std::sqrt(x * x + y * y + 1.0);
}

/// Binary little-endian PLY of a tube's surface in its own frame, in millimetres, as BOP
/// object models are: float x y z nx ny nz, faces as "list uchar int vertex_indices".
std::string ModelPly(const TubeGeometry& tube, std::vector<Vec3>* vertices_mm) {
  const TriangleMesh mesh = TubeMesh(tube);
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment tangle tube model, unit mm\n"
                    "element vertex " + std::to_string(mesh.vertices.size()) +
                    "\nproperty float x\nproperty float y\nproperty float z\n"
                    "property float nx\nproperty float ny\nproperty float nz\n"
                    "element face " + std::to_string(mesh.triangles.size()) +
                    "\nproperty list uchar int vertex_indices\nend_header\n";
  vertices_mm->clear();
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3f p = mesh.vertices[i] * static_cast<float>(kMmPerM);
    vertices_mm->push_back(p.cast<double>());
    char rec[24];
    std::memcpy(rec, p.data(), 12);
    std::memcpy(rec + 12, mesh.normals[i].data(), 12);
    out.append(rec, 24);
  }
  for (const auto& t : mesh.triangles) {
    char rec[13];
    rec[0] = 3;
    for (int k = 0; k < 3; ++k) {
      const std::int32_t idx = static_cast<std::int32_t>(t[k]);
      std::memcpy(rec + 1 + 4 * k, &idx, 4);
    }
    out.append(rec, 13);
  }
  return out;
}

/// models_info.json entry: the toolkit's diameter (largest distance between two model
/// vertices), the box, and the symmetries of a tube. A bent tube has none; a straight one
/// (every node on one line) is symmetric about its axis (continuous) and under the half turn
/// about a perpendicular axis through its middle (discrete). Row-major 4 x 4, mm.
Json ModelInfo(const TubeGeometry& tube, const std::vector<Vec3>& v_mm) {
  double d2 = 0.0;
  Eigen::AlignedBox3d box;
  for (std::size_t i = 0; i < v_mm.size(); ++i) {
    box.extend(v_mm[i]);
    for (std::size_t j = i + 1; j < v_mm.size(); ++j) d2 = std::max(d2, (v_mm[i] - v_mm[j]).squaredNorm());
  }
  Json info = {{"diameter", std::sqrt(d2)},
               {"min_x", box.min().x()}, {"min_y", box.min().y()}, {"min_z", box.min().z()},
               {"size_x", box.sizes().x()}, {"size_y", box.sizes().y()},
               {"size_z", box.sizes().z()}};
  // Straight: the two farthest nodes span a line every node lies on.
  std::size_t ia = 0, ib = 0;
  double far2 = -1.0;
  for (std::size_t i = 0; i < tube.nodes.size(); ++i) {
    for (std::size_t j = i + 1; j < tube.nodes.size(); ++j) {
      const double q = (tube.nodes[i] - tube.nodes[j]).squaredNorm();
      if (q > far2) far2 = q, ia = i, ib = j;
    }
  }
  const Vec3 a = tube.nodes[ia], axis = (tube.nodes[ib] - a).normalized();
  constexpr double kStraight_m = 1e-9;
  bool straight = true;
  for (const Vec3& n : tube.nodes) {
    const Vec3 off = (n - a) - (n - a).dot(axis) * axis;
    straight = straight && off.norm() < kStraight_m;
  }
  if (straight) {
    const Vec3 mid = 0.5 * (a + tube.nodes[ib]) * kMmPerM;
    info["symmetries_continuous"] =
        Json::array({{{"axis", {axis.x(), axis.y(), axis.z()}}, {"offset", {mid.x(), mid.y(), mid.z()}}}});
    const Vec3 perp = (std::abs(axis.x()) < 0.9 ? axis.cross(Vec3::UnitX()) : axis.cross(Vec3::UnitY())).normalized();
    const Mat3 R = Eigen::AngleAxisd(3.14159265358979323846, perp).toRotationMatrix();
    const Vec3 t = mid - R * mid;
    Json m = Json::array();
    for (int row = 0; row < 3; ++row) {
      for (int c = 0; c < 3; ++c) m.push_back(R(row, c));
      m.push_back(t[row]);
    }
    for (double x : {0.0, 0.0, 0.0, 1.0}) m.push_back(x);
    info["symmetries_discrete"] = Json::array({m});
  }
  return info;
}

/// What the BOP toolkit's dataset_params.py needs to know of an export (the model and split
/// parameters of a new dataset); docs/file_formats.md says where each value goes.
Json DatasetParams(int obj_count, const SensorSpec& sensor, const std::vector<int>& scene_ids,
                   const std::vector<int>& symmetric_obj_ids, const std::string& split) {
  Json obj_ids = Json::array();
  for (int i = 1; i <= obj_count; ++i) obj_ids.push_back(i);
  return {{"name", "tangle"},
          {"split", split},
          {"scene_ids", scene_ids},
          {"obj_ids", obj_ids},
          {"symmetric_obj_ids", symmetric_obj_ids},
          {"models_dir", "models"},
          {"im_size", {sensor.intrinsics.width, sensor.intrinsics.height}},
          {"depth_range", {sensor.min_range_m * kMmPerM, sensor.max_range_m * kMmPerM}},
          {"depth_scale", kDepthPngScale_m * kMmPerM},
          {"im_modalities", {"gray", "depth"}},
          {"im_exts", {{"gray", ".png"}, {"depth", ".png"}, {"mask", ".png"}}},
          {"sensor", sensor.name},
          {"visib_delta_mm", kVisibilityTolerance_mm},
          {"visib_mode", "bop19"}};
}

std::vector<std::pair<int, fs::path>> ListScenes(const fs::path& dir) {
  std::vector<std::pair<int, fs::path>> scenes;
  std::error_code ec;
  if (fs::exists(dir / "truth.json", ec)) {
    scenes.emplace_back(0, dir);
    return scenes;
  }
  static const std::regex kScene(R"(^\d{6,}$)");
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_directory() && std::regex_match(name, kScene) &&
        fs::exists(e.path() / "truth.json", ec)) {
      scenes.emplace_back(std::stoi(name), e.path());
    }
  }
  std::sort(scenes.begin(), scenes.end());
  return scenes;
}

}  // namespace

BopSummary ExportBop(const fs::path& dataset_dir, const fs::path& bop_dir, int limit,
                     const std::string& split) {
  const auto t0 = std::chrono::steady_clock::now();
  std::error_code ec;
  if (!fs::is_directory(dataset_dir, ec)) {
    throw InputError(dataset_dir.string() + ": no such dataset or scene folder");
  }
  auto scenes = ListScenes(dataset_dir);
  if (scenes.empty()) {
    throw InputError(dataset_dir.string() + ": holds no complete scene (NNNNNN/truth.json)");
  }
  if (limit > 0 && static_cast<int>(scenes.size()) > limit) scenes.resize(limit);
  const fs::path split_dir = bop_dir / split;
  fs::create_directories(split_dir, ec);
  if (!fs::is_directory(split_dir)) {
    throw InputError(split_dir.string() + ": cannot create the BOP folder" +
                     (ec ? ": " + ec.message() : std::string()));
  }

  BopSummary summary;
  struct Chunk {
    Json camera = Json::object(), gt = Json::object(), info = Json::object();
  };
  std::map<int, Chunk> chunks;
  auto flush = [&](int bop_scene, Chunk& c) {
    const fs::path d = split_dir / Id6(bop_scene);
    WriteFileAtomic(d / "scene_camera.json", c.camera.dump(1) + "\n");
    WriteFileAtomic(d / "scene_gt.json", c.gt.dump(1) + "\n");
    WriteFileAtomic(d / "scene_gt_info.json", c.info.dump(1) + "\n");
    ++summary.bop_scenes;
  };

  fs::create_directories(bop_dir / "models", ec);
  Json models_info = Json::object();
  Json targets = Json::array();
  SensorSpec first_sensor;
  std::vector<int> scene_ids, symmetric_obj_ids;
  bool camera_written = false;
  int current = -1;
  for (const auto& [index, scene_dir] : scenes) {
    const int bop_scene = index / kImagesPerBopScene;
    const int im_id = index % kImagesPerBopScene;
    if (current >= 0 && bop_scene != current) {
      flush(current, chunks[current]);
      chunks.erase(current);
    }
    current = bop_scene;
    if (scene_ids.empty() || scene_ids.back() != bop_scene) scene_ids.push_back(bop_scene);
    const fs::path d = split_dir / Id6(bop_scene);
    for (const char* sub : {"depth", "mask", "mask_visib", "tangle"}) {
      fs::create_directories(d / sub, ec);
    }

    const std::string truth_text = ReadFile(scene_dir / "truth.json");
    const GroundTruth truth = GroundTruthFromJsonText(truth_text, (scene_dir / "truth.json").string());
    const SensorSpec& sensor = truth.sensor;
    const CameraIntrinsics& K = sensor.intrinsics;
    for (const char* f : {"depth.png", "labels.png"}) {
      if (!fs::exists(scene_dir / f, ec)) {
        throw InputError((scene_dir / f).string() +
                         ": missing (export-bop needs a dataset made with the png outputs)");
      }
    }
    int w = 0, h = 0, lw = 0, lh = 0;
    const std::vector<std::uint16_t> depth = ReadPng16(scene_dir / "depth.png", &w, &h);
    const std::vector<std::uint16_t> labels = ReadPng16(scene_dir / "labels.png", &lw, &lh);
    if (w != K.width || h != K.height || lw != w || lh != h) {
      throw InputError(scene_dir.string() + ": depth.png " + std::to_string(w) + "x" +
                       std::to_string(h) + " / labels.png " + std::to_string(lw) + "x" +
                       std::to_string(lh) + " do not match the truth's intrinsics " +
                       std::to_string(K.width) + "x" + std::to_string(K.height));
    }

    const std::string im = Id6(im_id);
    WriteFileAtomic(d / "depth" / (im + ".png"), ReadFile(scene_dir / "depth.png"));
    if (fs::exists(scene_dir / "gray.png", ec)) {
      fs::create_directories(d / "gray", ec);
      WriteFileAtomic(d / "gray" / (im + ".png"), ReadFile(scene_dir / "gray.png"));
    }
    WriteFileAtomic(d / "tangle" / (im + "_truth.json"), truth_text);

    const Json cam_K = Json::array({K.fx, 0.0, K.cx, 0.0, K.fy, K.cy, 0.0, 0.0, 1.0});
    const double depth_scale_mm = kDepthPngScale_m * kMmPerM;  // 0.1 mm per unit
    const Pose T_camera_world = sensor.T_world_camera.inverse();
    Chunk& chunk = chunks[bop_scene];
    chunk.camera[std::to_string(im_id)] = {{"cam_K", cam_K},
                                           {"depth_scale", depth_scale_mm},
                                           {"cam_R_w2c", RotationRowMajor(T_camera_world.linear())},
                                           {"cam_t_w2c", TranslationMm(T_camera_world.translation())}};
    if (!camera_written) {
      WriteFileAtomic(bop_dir / "camera.json",
                      Json{{"cx", K.cx}, {"cy", K.cy}, {"fx", K.fx}, {"fy", K.fy},
                           {"width", K.width}, {"height", K.height},
                           {"depth_scale", depth_scale_mm}}.dump(1) + "\n");
      camera_written = true;
      first_sensor = sensor;
    }

    Json gts = Json::array(), infos = Json::array();
    for (std::size_t k = 0; k < truth.tubes.size(); ++k) {
      const TubeTruth& tube = truth.tubes[k];
      const int obj_id = ++summary.instances;  // each tube its own object within the export
      std::vector<Vec3> vertices_mm;
      WriteFileAtomic(bop_dir / "models" / ("obj_" + Id6(obj_id) + ".ply"),
                      ModelPly(tube.geometry, &vertices_mm));
      Json info = ModelInfo(tube.geometry, vertices_mm);
      if (info.contains("symmetries_continuous")) symmetric_obj_ids.push_back(obj_id);
      models_info[std::to_string(obj_id)] = std::move(info);
      const Pose T_camera_tube = T_camera_world * tube.T_world_tube;
      gts.push_back({{"obj_id", obj_id},
                     {"cam_R_m2c", RotationRowMajor(T_camera_tube.linear())},
                     {"cam_t_m2c", TranslationMm(T_camera_tube.translation())}});
      // calc_gt_info.py's definitions, on tangle's exact capsules.
      const AloneRender alone = RenderAlone(tube, sensor);
      BoxCount all, visible;
      for (int v = alone.v0; v < alone.v0 + alone.height; ++v) {
        for (int u = alone.u0; u < alone.u0 + alone.width; ++u) {
          if (alone.At(u, v) > 0.0f) all.Add(u, v);
        }
      }
      std::vector<std::uint8_t> amodal(static_cast<std::size_t>(w) * h, 0);
      std::vector<std::uint8_t> visib(amodal.size(), 0);
      int valid = 0;
      for (int v = 0; v < h; ++v) {
        for (int u = 0; u < w; ++u) {
          const std::size_t i = static_cast<std::size_t>(v) * w + u;
          const double z_model_m = alone.At(u, v);
          if (z_model_m <= 0.0) continue;
          amodal[i] = 255;
          if (depth[i] > 0) ++valid;
          const double per_depth = DistancePerDepth(K, u, v);
          const double dist_model_mm = z_model_m * kMmPerM * per_depth;
          const double dist_test_mm = depth[i] * depth_scale_mm * per_depth;
          if (depth[i] == 0 || dist_model_mm - dist_test_mm <= kVisibilityTolerance_mm) {
            visib[i] = 255;
            visible.Add(u, v);
          }
        }
      }
      const double visib_fract = all.n > 0 ? static_cast<double>(visible.n) / all.n : 0.0;
      infos.push_back({{"bbox_obj", all.Box()},
                       {"bbox_visib", visible.Box()},
                       {"px_count_all", all.n},
                       {"px_count_valid", valid},
                       {"px_count_visib", visible.n},
                       {"visib_fract", visib_fract}});
      if (visib_fract >= kMinTargetVisibFract) {
        targets.push_back({{"im_id", im_id}, {"inst_count", 1}, {"obj_id", obj_id},
                           {"scene_id", bop_scene}});
      }
      const std::string gt = im + "_" + Id6(static_cast<int>(k));
      WritePng8(d / "mask" / (gt + ".png"), w, h, amodal);
      WritePng8(d / "mask_visib" / (gt + ".png"), w, h, visib);
    }
    chunk.gt[std::to_string(im_id)] = std::move(gts);
    chunk.info[std::to_string(im_id)] = std::move(infos);
    ++summary.scenes;
  }
  if (current >= 0) flush(current, chunks[current]);
  WriteFileAtomic(bop_dir / "models" / "models_info.json", models_info.dump(1) + "\n");
  WriteFileAtomic(bop_dir / (split + "_targets_bop19.json"), targets.dump(1) + "\n");
  WriteFileAtomic(bop_dir / "dataset_params.json",
                  DatasetParams(summary.instances, first_sensor, scene_ids, symmetric_obj_ids, split).dump(1) + "\n");
  summary.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

void PrintBopSummary(const fs::path& bop_dir, const BopSummary& s) {
  std::printf("export-bop %s: %d scene(s) as %d BOP scene folder(s), %d tube instances, "
              "%.1f s\n",
              bop_dir.string().c_str(), s.scenes, s.bop_scenes, s.instances, s.wall_s);
}

}  // namespace tangle::cli
