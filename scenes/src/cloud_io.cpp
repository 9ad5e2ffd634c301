// Point cloud files. PLY is read and written here (the reader must name the byte offset and
// element where a file is wrong, and reject truncated data or a lying vertex count, which
// PCL's PLY reader reports only as a console message); PCD goes through PCL's io.
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"

namespace tangle {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

enum class PlyFormat { kAscii, kBinaryLittle, kBinaryBig };

struct PlyProperty {
  std::string name;
  std::string type;
  int size = 0;      ///< bytes (binary)
  bool is_list = false;
};

struct PlyElement {
  std::string name;
  std::size_t count = 0;
  std::vector<PlyProperty> properties;
  int Stride() const {
    int s = 0;
    for (const auto& p : properties) s += p.size;
    return s;
  }
};

int TypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "int32" || t == "uint32" || t == "float" ||
      t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

bool HostIsLittleEndian() {
  const std::uint16_t x = 1;
  unsigned char c;
  std::memcpy(&c, &x, 1);
  return c == 1;
}

double ReadBinaryValue(const char* p, const std::string& type, bool swap) {
  char buf[8];
  const int n = TypeSize(type);
  std::memcpy(buf, p, n);
  if (swap) std::reverse(buf, buf + n);
  if (type == "float" || type == "float32") {
    float f;
    std::memcpy(&f, buf, 4);
    return f;
  }
  if (type == "double" || type == "float64") {
    double d;
    std::memcpy(&d, buf, 8);
    return d;
  }
  if (type == "char" || type == "int8") return static_cast<std::int8_t>(buf[0]);
  if (type == "uchar" || type == "uint8") return static_cast<std::uint8_t>(buf[0]);
  if (type == "short" || type == "int16") {
    std::int16_t v;
    std::memcpy(&v, buf, 2);
    return v;
  }
  if (type == "ushort" || type == "uint16") {
    std::uint16_t v;
    std::memcpy(&v, buf, 2);
    return v;
  }
  if (type == "int" || type == "int32") {
    std::int32_t v;
    std::memcpy(&v, buf, 4);
    return v;
  }
  std::uint32_t v;
  std::memcpy(&v, buf, 4);
  return v;
}

[[noreturn]] void PlyFail(const fs::path& path, const std::string& msg) {
  throw InputError(path.string() + ": " + msg);
}

// A label that is not an integer in the range of its type is an error: the cast of such a
// value is undefined behaviour (found by fuzzing; pixel indices go through PixelIndex).
template <typename Index>
Index IndexOrFail(const fs::path& path, std::size_t vertex, const char* what, double value) {
  constexpr double kMax = static_cast<double>(std::numeric_limits<Index>::max());
  if (!(value >= 0.0 && value <= kMax && value == std::floor(value))) {
    std::ostringstream os;
    os << "vertex " << vertex << ": " << what << " " << value << " is not an integer in [0, "
       << +std::numeric_limits<Index>::max() << "]";
    PlyFail(path, os.str());
  }
  return static_cast<Index>(value);
}

// PCL's PCDReader does not stop reading header lines at DATA (PCL 1.13, readHeader): it goes
// on while lines look like header lines, so binary data that starts with, say, "FIELDS ..."
// redefines the fields PCL then reads with (found by fuzzing: a heap-buffer-overflow in
// pcl::fromPCLPointCloud2). Such a file is rejected before PCL sees it.
void CheckPcdDataStart(const fs::path& path) {
  static const char* const kPclHeaderWords[] = {"#",     "VERSION", "FIELDS", "COLUMNS",
                                                "SIZE",  "TYPE",    "COUNT",  "WIDTH",
                                                "HEIGHT", "VIEWPOINT", "POINTS", "DATA"};
  std::ifstream in(path, std::ios::binary);
  std::string line;
  bool after_data = false;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;  // PCL skips empty lines
    const std::string word = line.substr(0, line.find_first_of("\t\r "));
    if (!after_data) {
      after_data = word.compare(0, 4, "DATA") == 0;
      continue;
    }
    for (const char* key : kPclHeaderWords) {
      if (word.compare(0, std::strlen(key), key) == 0) {
        throw InputError(path.string() + ": line " + std::to_string(line_no) +
                         ", after the DATA line, starts with \"" + key +
                         "\": PCL would read it as a header line");
      }
    }
    return;
  }
}

/// A vertex's `pixel` value (written as a signed int, read in any type) as an index: a
/// negative or fractional value is an error, not a wrapped-around index.
std::uint32_t PixelIndex(const fs::path& path, std::size_t vertex, double value) {
  if (!(value >= 0.0 && value <= 4294967295.0) || value != std::floor(value)) {
    std::ostringstream os;
    os << "vertex " << vertex << ": pixel index " << value << " is not a non-negative integer";
    PlyFail(path, os.str());
  }
  return static_cast<std::uint32_t>(value);
}

struct RawCloud {
  std::vector<Vec3f> points;
  std::vector<std::uint16_t> labels;
  std::vector<std::uint32_t> pixels;
  /// "comment tangle cloud, unit m, ..." as written by WritePly: the file declares metres.
  bool declares_metres = false;
  int organized_width = 0;
  int organized_height = 0;
};

RawCloud ParsePly(const fs::path& path, const std::string& data) {
  // ---- header ----
  if (data.compare(0, 4, "ply\n") != 0 && data.compare(0, 5, "ply\r\n") != 0) {
    PlyFail(path, "byte 0: not a PLY file (expected \"ply\" magic line)");
  }
  std::size_t pos = 0;
  PlyFormat format = PlyFormat::kAscii;
  bool have_format = false;
  std::vector<PlyElement> elements;
  RawCloud raw;
  int line_no = 0;
  bool ended = false;
  while (pos < data.size()) {
    const std::size_t eol = data.find('\n', pos);
    if (eol == std::string::npos) break;
    std::string line = data.substr(pos, eol - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t line_start = pos;
    pos = eol + 1;
    ++line_no;
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    auto where = [&] {
      return "header line " + std::to_string(line_no) + " (byte " + std::to_string(line_start) +
             ")";
    };
    if (line_no == 1) continue;  // "ply"
    if (word == "format") {
      std::string f, v;
      ls >> f >> v;
      if (f == "ascii") format = PlyFormat::kAscii;
      else if (f == "binary_little_endian") format = PlyFormat::kBinaryLittle;
      else if (f == "binary_big_endian") format = PlyFormat::kBinaryBig;
      else PlyFail(path, where() + ": unknown format \"" + f + "\"");
      have_format = true;
    } else if (word == "comment" || word == "obj_info") {
      std::string key;
      ls >> key;
      if (key == "tangle" && line.find("unit m,") != std::string::npos) raw.declares_metres = true;
      if (key == "organized") {
        ls >> raw.organized_width >> raw.organized_height;
        if (!ls || raw.organized_width <= 0 || raw.organized_height <= 0) {
          PlyFail(path, where() + ": expected \"comment organized WIDTH HEIGHT\"");
        }
      }
    } else if (word == "element") {
      PlyElement e;
      long long count = -1;
      ls >> e.name >> count;
      if (!ls || count < 0) PlyFail(path, where() + ": expected \"element NAME COUNT\"");
      e.count = static_cast<std::size_t>(count);
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) PlyFail(path, where() + ": property before any element");
      PlyProperty p;
      std::string type;
      ls >> type;
      if (type == "list") {
        std::string count_type, item_type;
        ls >> count_type >> item_type >> p.name;
        p.is_list = true;
        p.type = item_type;
      } else {
        ls >> p.name;
        p.type = type;
        p.size = TypeSize(type);
        if (p.size == 0) PlyFail(path, where() + ": unknown property type \"" + type + "\"");
      }
      elements.back().properties.push_back(p);
    } else if (word == "end_header") {
      ended = true;
      break;
    } else if (!word.empty()) {
      PlyFail(path, where() + ": unexpected header keyword \"" + word + "\"");
    }
  }
  if (!ended) PlyFail(path, "header has no end_header line (truncated file?)");
  if (!have_format) PlyFail(path, "header has no format line");
  const std::size_t header_end = pos;

  // ---- locate the vertex element; elements before it must have a fixed size ----
  std::size_t offset = header_end;
  const PlyElement* vertex = nullptr;
  std::size_t vertex_index = 0;
  for (std::size_t e = 0; e < elements.size(); ++e) {
    if (elements[e].name == "vertex") {
      vertex = &elements[e];
      vertex_index = e;
      break;
    }
    for (const auto& p : elements[e].properties) {
      if (p.is_list) {
        PlyFail(path, "element \"" + elements[e].name +
                          "\" with list properties before the vertex element is not supported");
      }
    }
    if (format == PlyFormat::kAscii) {
      PlyFail(path, "ascii PLY with elements before \"vertex\" is not supported");
    }
    offset += elements[e].count * elements[e].Stride();
  }
  if (!vertex) PlyFail(path, "no \"vertex\" element in the header");
  int ix = -1, iy = -1, iz = -1, ilabel = -1, ipixel = -1;
  for (std::size_t k = 0; k < vertex->properties.size(); ++k) {
    const auto& p = vertex->properties[k];
    if (p.is_list) PlyFail(path, "vertex property \"" + p.name + "\" is a list (unsupported)");
    const int idx = static_cast<int>(k);
    if (p.name == "x") ix = idx;
    else if (p.name == "y") iy = idx;
    else if (p.name == "z") iz = idx;
    else if (p.name == "label") ilabel = idx;
    else if (p.name == "pixel") ipixel = idx;
  }
  if (ix < 0 || iy < 0 || iz < 0) PlyFail(path, "vertex element lacks an x, y or z property");
  for (int k : {ix, iy, iz}) {
    const auto& t = vertex->properties[k].type;
    if (t != "float" && t != "float32" && t != "double" && t != "float64") {
      PlyFail(path, "vertex property \"" + vertex->properties[k].name + "\" has type " + t +
                        ", expected float or double");
    }
  }
  const std::size_t n = vertex->count;
  if (n == 0) PlyFail(path, "contains no points (element vertex 0)");
  raw.points.resize(n);
  if (ilabel >= 0) raw.labels.resize(n);
  if (ipixel >= 0) raw.pixels.resize(n);
  const bool last_element = vertex_index + 1 == elements.size();

  if (format != PlyFormat::kAscii) {
    const int stride = vertex->Stride();
    const std::size_t need = n * static_cast<std::size_t>(stride);
    const std::size_t have = data.size() > offset ? data.size() - offset : 0;
    if (have < need) {
      PlyFail(path, "truncated: the header declares " + std::to_string(n) + " vertices (" +
                        std::to_string(need) + " bytes from byte " + std::to_string(offset) +
                        "), but only " + std::to_string(have) + " bytes follow (vertex " +
                        std::to_string(have / stride) + " is incomplete)");
    }
    if (last_element && have > need) {
      PlyFail(path, "the header declares " + std::to_string(n) + " vertices, but " +
                        std::to_string(have - need) + " more bytes follow them (byte " +
                        std::to_string(offset + need) + "): the vertex count is wrong");
    }
    std::vector<int> prop_offset(vertex->properties.size());
    int acc = 0;
    for (std::size_t k = 0; k < vertex->properties.size(); ++k) {
      prop_offset[k] = acc;
      acc += vertex->properties[k].size;
    }
    const bool swap = (format == PlyFormat::kBinaryLittle) != HostIsLittleEndian();
    const auto& tx = vertex->properties[ix].type;
    const bool fast_float = !swap && (tx == "float" || tx == "float32") &&
                            vertex->properties[iy].type == tx && vertex->properties[iz].type == tx;
    const char* base = data.data() + offset;
    for (std::size_t i = 0; i < n; ++i) {
      const char* rec = base + i * stride;
      if (fast_float) {
        float x, y, z;
        std::memcpy(&x, rec + prop_offset[ix], 4);
        std::memcpy(&y, rec + prop_offset[iy], 4);
        std::memcpy(&z, rec + prop_offset[iz], 4);
        raw.points[i] = Vec3f(x, y, z);
      } else {
        raw.points[i] =
            Vec3f(static_cast<float>(ReadBinaryValue(rec + prop_offset[ix], tx, swap)),
                  static_cast<float>(
                      ReadBinaryValue(rec + prop_offset[iy], vertex->properties[iy].type, swap)),
                  static_cast<float>(
                      ReadBinaryValue(rec + prop_offset[iz], vertex->properties[iz].type, swap)));
      }
      if (ilabel >= 0) {
        raw.labels[i] = IndexOrFail<std::uint16_t>(
            path, i, "label",
            ReadBinaryValue(rec + prop_offset[ilabel], vertex->properties[ilabel].type, swap));
      }
      if (ipixel >= 0) {
        raw.pixels[i] = PixelIndex(
            path, i, ReadBinaryValue(rec + prop_offset[ipixel], vertex->properties[ipixel].type, swap));
      }
    }
  } else {
    // ascii: one vertex per line.
    std::size_t p = offset;
    const std::size_t np = vertex->properties.size();
    std::vector<double> values(np);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t eol = data.find('\n', p);
      if (p >= data.size()) {
        PlyFail(path, "truncated: the header declares " + std::to_string(n) +
                          " vertices, the data ends after " + std::to_string(i));
      }
      const std::string line = data.substr(p, eol == std::string::npos ? std::string::npos
                                                                          : eol - p);
      const char* c = line.c_str();
      for (std::size_t k = 0; k < np; ++k) {
        char* end = nullptr;
        values[k] = std::strtod(c, &end);
        if (end == c) {
          PlyFail(path, "vertex " + std::to_string(i) + " (byte " + std::to_string(p) +
                            "): expected " + std::to_string(np) + " numbers, got \"" + line +
                            "\"");
        }
        c = end;
      }
      raw.points[i] = Vec3f(static_cast<float>(values[ix]), static_cast<float>(values[iy]),
                            static_cast<float>(values[iz]));
      if (ilabel >= 0) raw.labels[i] = IndexOrFail<std::uint16_t>(path, i, "label", values[ilabel]);
      if (ipixel >= 0) raw.pixels[i] = PixelIndex(path, i, values[ipixel]);
      p = eol == std::string::npos ? data.size() : eol + 1;
    }
    if (last_element) {
      while (p < data.size() && std::isspace(static_cast<unsigned char>(data[p]))) ++p;
      if (p < data.size()) {
        PlyFail(path, "the header declares " + std::to_string(n) +
                          " vertices, but more data follows at byte " + std::to_string(p) +
                          ": the vertex count is wrong");
      }
    }
  }
  return raw;
}

Cloud AssembleCloud(const fs::path& path, RawCloud raw) {
  Cloud cloud;
  const std::size_t n = raw.points.size();
  const std::size_t W = raw.organized_width, H = raw.organized_height;
  // A Cloud is organized only with two rows or more (cloud.h): a one-row grid would come back
  // as an unorganized cloud holding the NaN of its missing pixels (found by fuzzing).
  if (W > 0 && H < 2) {
    PlyFail(path, "\"comment organized " + std::to_string(W) + " " + std::to_string(H) +
                      "\": an organized cloud needs at least 2 rows");
  }
  if (W > 0 && !raw.pixels.empty()) {
    cloud.width = static_cast<int>(W);
    cloud.height = static_cast<int>(H);
    cloud.points.assign(W * H, Vec3f(kNaN, kNaN, kNaN));
    if (!raw.labels.empty()) cloud.labels.assign(W * H, 0);
    for (std::size_t i = 0; i < n; ++i) {
      if (raw.pixels[i] >= W * H) {
        PlyFail(path, "vertex " + std::to_string(i) + ": pixel index " +
                          std::to_string(raw.pixels[i]) + " outside the organized " +
                          std::to_string(W) + " x " + std::to_string(H) + " grid");
      }
      cloud.points[raw.pixels[i]] = raw.points[i];
      if (!raw.labels.empty()) cloud.labels[raw.pixels[i]] = raw.labels[i];
    }
  } else if (W > 0 && W * H == n) {
    cloud.width = static_cast<int>(W);
    cloud.height = static_cast<int>(H);
    cloud.points = std::move(raw.points);
    cloud.labels = std::move(raw.labels);
  } else {
    cloud.width = static_cast<int>(n);
    cloud.height = 1;
    cloud.points = std::move(raw.points);
    cloud.labels = std::move(raw.labels);
    for (std::size_t i = 0; i < cloud.points.size(); ++i) {
      if (!cloud.points[i].allFinite()) {
        PlyFail(path, "vertex " + std::to_string(i) +
                          " has a non-finite coordinate (NaN/inf are allowed only in an "
                          "organized cloud)");
      }
    }
  }
  return cloud;
}

// PCL's PCDReader dereferences a malformed header (a segfault on a file of garbage, seen with
// PCL 1.13), so the header and the data size are checked here before PCL reads the file.
void CheckPcdHeader(const fs::path& path) {
  const std::string data = ReadFile(path);
  std::size_t pos = 0;
  int line_no = 0;
  std::size_t fields = 0, sizes = 0, types = 0, point_bytes = 0;
  long long width = -1, height = -1, points = -1;
  std::string format;
  std::vector<int> size_list, count_list;
  while (pos < data.size()) {
    const std::size_t eol = data.find('\n', pos);
    if (eol == std::string::npos) break;
    std::string line = data.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string key, tok;
    ls >> key;
    std::vector<std::string> toks;
    while (ls >> tok) toks.push_back(tok);
    if (key == "VERSION") {
    } else if (key == "FIELDS") {
      fields = toks.size();
    } else if (key == "SIZE") {
      sizes = toks.size();
      for (const auto& t : toks) size_list.push_back(std::atoi(t.c_str()));
    } else if (key == "TYPE") {
      types = toks.size();
    } else if (key == "COUNT") {
      for (const auto& t : toks) count_list.push_back(std::atoi(t.c_str()));
    } else if (key == "WIDTH" && toks.size() == 1) {
      width = std::atoll(toks[0].c_str());
    } else if (key == "HEIGHT" && toks.size() == 1) {
      height = std::atoll(toks[0].c_str());
    } else if (key == "VIEWPOINT") {
    } else if (key == "POINTS" && toks.size() == 1) {
      points = std::atoll(toks[0].c_str());
    } else if (key == "DATA" && toks.size() == 1) {
      format = toks[0];
      break;
    } else {
      throw InputError(path.string() + ": PCD header line " + std::to_string(line_no) +
                       ": unexpected \"" + line.substr(0, 40) + "\"");
    }
  }
  if (format.empty()) throw InputError(path.string() + ": not a PCD file (no DATA line)");
  if (fields == 0 || sizes != fields || types != fields ||
      (!count_list.empty() && count_list.size() != fields)) {
    throw InputError(path.string() + ": PCD header FIELDS, SIZE, TYPE and COUNT disagree");
  }
  if (width <= 0 || height <= 0 || points < 0 || width * height != points) {
    throw InputError(path.string() + ": PCD header WIDTH x HEIGHT (" + std::to_string(width) +
                     " x " + std::to_string(height) + ") disagrees with POINTS " +
                     std::to_string(points));
  }
  for (std::size_t i = 0; i < fields; ++i) {
    const int count = count_list.empty() ? 1 : count_list[i];
    point_bytes += static_cast<std::size_t>(size_list[i]) * count;
  }
  if (format == "binary") {
    const std::size_t need = point_bytes * static_cast<std::size_t>(points);
    if (data.size() - pos < need) {
      throw InputError(path.string() + ": truncated: the header declares " +
                       std::to_string(points) + " points (" + std::to_string(need) +
                       " bytes from byte " + std::to_string(pos) + "), only " +
                       std::to_string(data.size() - pos) + " bytes follow");
    }
  } else if (format != "ascii" && format != "binary_compressed") {
    throw InputError(path.string() + ": unknown PCD DATA format \"" + format + "\"");
  }
}

Cloud ReadPcd(const fs::path& path) {
  CheckPcdHeader(path);
  CheckPcdDataStart(path);
  pcl::PCLPointCloud2 blob;
  const auto level = pcl::console::getVerbosityLevel();
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);  // libraries never print
  pcl::PCDReader reader;
  const int rc = reader.read(path.string(), blob);
  pcl::console::setVerbosityLevel(level);
  if (rc < 0) throw InputError(path.string() + ": cannot parse PCD file (malformed or truncated)");
  bool has_x = false, has_y = false, has_z = false, has_label = false;
  for (const auto& f : blob.fields) {
    has_x |= f.name == "x";
    has_y |= f.name == "y";
    has_z |= f.name == "z";
    has_label |= f.name == "label";
  }
  if (!has_x || !has_y || !has_z) throw InputError(path.string() + ": PCD lacks x, y or z fields");
  Cloud cloud;
  pcl::PointCloud<pcl::PointXYZ> xyz;
  pcl::fromPCLPointCloud2(blob, xyz);
  cloud.points.resize(xyz.size());
  for (std::size_t i = 0; i < xyz.size(); ++i) {
    cloud.points[i] = Vec3f(xyz[i].x, xyz[i].y, xyz[i].z);
  }
  if (has_label) {
    pcl::PointCloud<pcl::PointXYZL> xyzl;
    pcl::fromPCLPointCloud2(blob, xyzl);
    cloud.labels.resize(xyzl.size());
    for (std::size_t i = 0; i < xyzl.size(); ++i) {
      cloud.labels[i] = static_cast<std::uint16_t>(xyzl[i].label);
    }
  }
  cloud.width = static_cast<int>(xyz.width);
  cloud.height = static_cast<int>(xyz.height);
  if (cloud.empty()) throw InputError(path.string() + ": contains no points");
  if (!cloud.IsOrganized()) {
    cloud.width = static_cast<int>(cloud.size());
    cloud.height = 1;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      if (!cloud.points[i].allFinite()) {
        throw InputError(path.string() + ": point " + std::to_string(i) +
                         " has a non-finite coordinate in an unorganized cloud");
      }
    }
  }
  return cloud;
}

fs::path TempPathFor(const fs::path& path) {
  static std::atomic<unsigned> counter{0};
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  return dir / ("." + path.filename().string() + ".tmp." + std::to_string(::getpid()) + "." +
                std::to_string(counter++) + path.extension().string());
}

}  // namespace

Units ParseUnits(const std::string& text, const std::string& flag) {
  if (text == "m") return Units::kMetres;
  if (text == "mm") return Units::kMillimetres;
  if (text == "auto") return Units::kAuto;
  throw InputError(flag + ": expected m, mm or auto, got \"" + text + "\"");
}

Cloud ReadCloud(const fs::path& path, const CloudReadOptions& options) {
  const std::string ext = path.extension().string();
  Cloud cloud;
  Units units = options.units;
  if (ext == ".ply" || ext == ".PLY") {
    const auto raw = ParsePly(path, ReadFile(path));
    if (units == Units::kAuto && raw.declares_metres) units = Units::kMetres;
    cloud = AssembleCloud(path, raw);
  } else if (ext == ".pcd" || ext == ".PCD") {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) throw InputError(path.string() + ": no such file");
    cloud = ReadPcd(path);
  } else {
    throw InputError(path.string() + ": unknown cloud format \"" + ext + "\" (expected .ply or .pcd)");
  }
  const std::size_t finite = cloud.CountFinite();
  if (finite == 0) throw InputError(path.string() + ": contains no finite points");
  if (units == Units::kAuto) {
    // A bin-picking sensor sees depths of 0.3–3 m; the same cloud in millimetres has depths
    // of 300–3000. The median |z| separates the two with a wide margin.
    std::vector<float> z;
    z.reserve(finite);
    for (const auto& p : cloud.points) {
      if (p.allFinite()) z.push_back(std::abs(p.z()));
    }
    std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
    const float median = z[z.size() / 2];
    constexpr float kMillimetreThreshold = 20.0f;  // [input units] no 20 m bin sensor exists
    units = median > kMillimetreThreshold ? Units::kMillimetres : Units::kMetres;
    if (options.warning) {
      std::ostringstream os;
      os << path.string() << ": units not declared; median depth " << median << " → assuming "
         << (units == Units::kMillimetres ? "millimetres" : "metres")
         << " (declare with --units m|mm)";
      *options.warning = os.str();
    }
  }
  if (units == Units::kMillimetres) {
    for (auto& p : cloud.points) p *= 0.001f;
  }
  return cloud;
}

void WritePly(const fs::path& path, const Cloud& cloud) {
  const bool organized = cloud.IsOrganized();
  const bool labelled = cloud.HasLabels();
  std::vector<std::uint32_t> keep;
  keep.reserve(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (cloud.points[i].allFinite()) keep.push_back(static_cast<std::uint32_t>(i));
  }
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\ncomment tangle cloud, unit m, camera frame\n";
  if (organized) header << "comment organized " << cloud.width << " " << cloud.height << "\n";
  header << "element vertex " << keep.size() << "\n"
         << "property float x\nproperty float y\nproperty float z\n";
  // Spellings every reader we checked keeps (Open3D's tensor reader drops ushort and uint;
  // PCL, pcl_ply2pcd and tangle read these too; docs/file_formats.md).
  if (labelled) header << "property uint16 label\n";
  if (organized) header << "property int pixel\n";
  header << "end_header\n";
  const std::string h = header.str();
  const std::size_t stride = 12 + (labelled ? 2 : 0) + (organized ? 4 : 0);
  std::string bytes(h.size() + keep.size() * stride, '\0');
  std::memcpy(bytes.data(), h.data(), h.size());
  char* out = bytes.data() + h.size();
  if (!HostIsLittleEndian()) throw std::runtime_error("WritePly: big-endian hosts unsupported");
  for (std::uint32_t i : keep) {
    std::memcpy(out, cloud.points[i].data(), 12);
    out += 12;
    if (labelled) {
      std::memcpy(out, &cloud.labels[i], 2);
      out += 2;
    }
    if (organized) {
      std::memcpy(out, &i, 4);
      out += 4;
    }
  }
  WriteFileAtomic(path, bytes);
}

void WritePcd(const fs::path& path, const Cloud& cloud) {
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw InputError(path.string() + ": folder " + dir.string() + " does not exist");
  }
  const fs::path tmp = TempPathFor(path);
  const auto level = pcl::console::getVerbosityLevel();
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  int rc = 0;
  const bool organized = cloud.IsOrganized();
  if (cloud.HasLabels()) {
    pcl::PointCloud<pcl::PointXYZL> pc;
    pc.resize(cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      pc[i].x = cloud.points[i].x();
      pc[i].y = cloud.points[i].y();
      pc[i].z = cloud.points[i].z();
      pc[i].label = cloud.labels[i];
    }
    pc.width = organized ? cloud.width : static_cast<std::uint32_t>(cloud.size());
    pc.height = organized ? cloud.height : 1;
    pc.is_dense = cloud.CountFinite() == cloud.size();
    rc = pcl::io::savePCDFileBinary(tmp.string(), pc);
  } else {
    pcl::PointCloud<pcl::PointXYZ> pc;
    pc.resize(cloud.size());
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      pc[i].x = cloud.points[i].x();
      pc[i].y = cloud.points[i].y();
      pc[i].z = cloud.points[i].z();
    }
    pc.width = organized ? cloud.width : static_cast<std::uint32_t>(cloud.size());
    pc.height = organized ? cloud.height : 1;
    pc.is_dense = cloud.CountFinite() == cloud.size();
    rc = pcl::io::savePCDFileBinary(tmp.string(), pc);
  }
  pcl::console::setVerbosityLevel(level);
  if (rc != 0) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": PCD write failed (disk full or not writable?)");
  }
  fs::rename(tmp, path, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw std::runtime_error(path.string() + ": cannot rename into place");
  }
}

Cloud CloudFromCapture(const Capture& capture) {
  Cloud cloud;
  cloud.width = capture.width;
  cloud.height = capture.height;
  cloud.points = capture.points;
  cloud.labels = capture.labels;
  return cloud;
}

}  // namespace tangle
