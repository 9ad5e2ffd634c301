// Point cloud files. PLY is read and written here (the reader must name the byte offset and
// element where a file is wrong, and reject truncated data or a lying vertex count, which
// PCL's PLY reader reports only as a console message); PCD goes through PCL's io.
#include <pcl/common/io.h>
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"
#include "tangle/scenes/limits.h"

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

// A label or pixel index that is not an integer in the range of its type (negative,
// fractional, NaN, too large) is an error: the cast of such a value is undefined behaviour.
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
      if (have_format) PlyFail(path, where() + ": a second format line");
      std::string f, v, extra;
      ls >> f >> v >> extra;
      if (f == "ascii") format = PlyFormat::kAscii;
      else if (f == "binary_little_endian") format = PlyFormat::kBinaryLittle;
      else if (f == "binary_big_endian") format = PlyFormat::kBinaryBig;
      else PlyFail(path, where() + ": unknown format \"" + Printable(f) + "\"");
      if (v != "1.0" || !extra.empty()) {
        PlyFail(path, where() + ": expected PLY version 1.0, got \"" +
                          Printable(line.substr(std::min(line.size(), std::size_t{7}))) + "\"");
      }
      have_format = true;
    } else if (word == "comment" || word == "obj_info") {
      std::string key;
      ls >> key;
      if (key == "tangle" && line.find("unit m,") != std::string::npos) raw.declares_metres = true;
      if (key == "organized") {
        long long w = 0, h = 0;
        ls >> w >> h;
        if (!ls || w <= 0 || h <= 0) {
          PlyFail(path, where() + ": expected \"comment organized WIDTH HEIGHT\", got \"" +
                            Printable(line) + "\"");
        }
        if (w > kMaxImageSide_px || h > kMaxImageSide_px ||
            static_cast<unsigned long long>(w) * static_cast<unsigned long long>(h) >
                kMaxImagePixels) {
          PlyFail(path, where() + ": organized grid " + std::to_string(w) + " x " +
                            std::to_string(h) + " exceeds the limits (each side <= " +
                            std::to_string(kMaxImageSide_px) + " px, at most " +
                            std::to_string(kMaxImagePixels) + " pixels)");
        }
        raw.organized_width = static_cast<int>(w);
        raw.organized_height = static_cast<int>(h);
      }
    } else if (word == "element") {
      PlyElement e;
      long long count = -1;
      ls >> e.name >> count;
      if (!ls || count < 0) {
        PlyFail(path, where() + ": expected \"element NAME COUNT\", got \"" + Printable(line) +
                          "\"");
      }
      // Every element record takes at least one byte, so a count beyond the file size lies.
      const auto ucount = static_cast<unsigned long long>(count);
      if (e.name == "vertex" && ucount > kMaxCloudPoints) {
        PlyFail(path, where() + ": element vertex count " + std::to_string(count) +
                          " exceeds the " + std::to_string(kMaxCloudPoints) +
                          " points tangle reads (limits.h)");
      }
      if (ucount > data.size()) {
        PlyFail(path, where() + ": element " + Printable(e.name) + " count " +
                          std::to_string(count) + " exceeds the file size of " +
                          std::to_string(data.size()) + " bytes (truncated or lying header)");
      }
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
        if (p.size == 0) {
          PlyFail(path, where() + ": unknown property type \"" + Printable(type) + "\"");
        }
      }
      elements.back().properties.push_back(p);
    } else if (word == "end_header") {
      ended = true;
      break;
    } else if (!word.empty()) {
      PlyFail(path, where() + ": unexpected header keyword \"" + Printable(word) + "\"");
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
        PlyFail(path, "element \"" + Printable(elements[e].name) +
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
    if (p.is_list) {
      PlyFail(path, "vertex property \"" + Printable(p.name) + "\" is a list (unsupported)");
    }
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
      PlyFail(path, "vertex property \"" + vertex->properties[k].name + "\" has type " +
                        Printable(t) + ", expected float or double");
    }
  }
  const std::size_t n = vertex->count;
  if (n == 0) PlyFail(path, "contains no points (element vertex 0)");
  const bool last_element = vertex_index + 1 == elements.size();
  auto allocate = [&] {
    raw.points.resize(n);
    if (ilabel >= 0) raw.labels.resize(n);
    if (ipixel >= 0) raw.pixels.resize(n);
  };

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
    allocate();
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
        raw.pixels[i] = IndexOrFail<std::uint32_t>(
            path, i, "pixel index", ReadBinaryValue(rec + prop_offset[ipixel], vertex->properties[ipixel].type, swap));
      }
    }
  } else {
    // ascii: one vertex per line.
    std::size_t p = offset;
    const std::size_t np = vertex->properties.size();
    // A vertex line holds np numbers of at least one character, each followed by a blank.
    const std::size_t have = data.size() > offset ? data.size() - offset : 0;
    if (n > have / (2 * np)) {
      PlyFail(path, "truncated: the header declares " + std::to_string(n) + " vertices of " +
                        std::to_string(np) + " numbers, but only " + std::to_string(have) +
                        " bytes follow the header");
    }
    allocate();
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
                            "): expected " + std::to_string(np) + " numbers, got \"" +
                            Printable(line) + "\"");
        }
        c = end;
      }
      while (*c == ' ' || *c == '\t' || *c == '\r') ++c;
      if (*c != '\0') {
        PlyFail(path, "vertex " + std::to_string(i) + " (byte " + std::to_string(p) +
                          "): more than " + std::to_string(np) + " numbers, got \"" +
                          Printable(line) + "\"");
      }
      raw.points[i] = Vec3f(static_cast<float>(values[ix]), static_cast<float>(values[iy]),
                            static_cast<float>(values[iz]));
      if (ilabel >= 0) {
        raw.labels[i] = IndexOrFail<std::uint16_t>(path, i, "label", values[ilabel]);
      }
      if (ipixel >= 0) {
        raw.pixels[i] = IndexOrFail<std::uint32_t>(path, i, "pixel index", values[ipixel]);
      }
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
    std::vector<bool> seen(W * H, false);
    for (std::size_t i = 0; i < n; ++i) {
      if (raw.pixels[i] >= W * H) {
        PlyFail(path, "vertex " + std::to_string(i) + ": pixel index " +
                          std::to_string(raw.pixels[i]) + " outside the organized " +
                          std::to_string(W) + " x " + std::to_string(H) + " grid");
      }
      if (seen[raw.pixels[i]]) {
        PlyFail(path, "vertex " + std::to_string(i) + ": pixel index " +
                          std::to_string(raw.pixels[i]) + " appears a second time");
      }
      seen[raw.pixels[i]] = true;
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
// PCL 1.13), drops fields of an unknown TYPE and reads ASCII rows of the wrong length, so
// the header, the data size and every ASCII row are checked here before PCL reads the file.
void CheckPcdHeader(const fs::path& path) {
  const std::string data = ReadFile(path);
  const std::string file = path.string();
  std::size_t pos = 0;
  int line_no = 0;
  std::size_t point_bytes = 0;
  long long width = -1, height = -1, points = -1;
  std::string format;
  std::vector<std::string> field_list, type_list;
  std::vector<long long> size_list, count_list;
  bool have_sizes = false, have_types = false;
  auto fail = [&](const std::string& msg) {
    throw InputError(file + ": PCD header line " + std::to_string(line_no) + ": " + msg);
  };
  // A non-negative integer token (sizes, counts, WIDTH, HEIGHT, POINTS), at most `max`.
  auto integer = [&](const std::string& key, const std::string& tok, long long max) {
    long long v = 0;
    const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (r.ec != std::errc() || r.ptr != tok.data() + tok.size() || v < 0 || v > max) {
      fail(key + " \"" + Printable(tok) + "\": expected an integer in [0, " +
           std::to_string(max) + "]");
    }
    return v;
  };
  while (pos < data.size()) {
    const std::size_t eol = data.find('\n', pos);
    if (eol == std::string::npos) break;
    std::string line = data.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (line.empty()) continue;  // PCL skips only truly empty lines
    // PCL ends its header at a line that does not start with a keyword (a blank, a lone
    // carriage return) and then reads from the wrong place: a segfault found by fuzzing.
    if (std::isspace(static_cast<unsigned char>(line[0]))) {
      fail("starts with a blank \"" + Printable(line) + "\" (PCL would end the header here)");
    }
    if (line.back() == '\r') line.pop_back();
    if (line[0] == '#') continue;
    std::istringstream ls(line);
    std::string key, tok;
    ls >> key;
    std::vector<std::string> toks;
    while (ls >> tok) toks.push_back(tok);
    const long long kMaxPoints = static_cast<long long>(kMaxCloudPoints);
    if (key == "VERSION") {
    } else if (key == "FIELDS") {
      field_list = toks;
    } else if (key == "SIZE") {
      have_sizes = true;
      for (const auto& t : toks) {
        const long long v = integer("SIZE", t, 8);
        if (v != 1 && v != 2 && v != 4 && v != 8) fail("SIZE " + t + ": expected 1, 2, 4 or 8");
        size_list.push_back(v);
      }
    } else if (key == "TYPE") {
      have_types = true;
      for (const auto& t : toks) {
        if (t != "I" && t != "U" && t != "F") {
          fail("TYPE \"" + Printable(t) + "\" of field " + std::to_string(type_list.size()) +
               ": expected I, U or F");
        }
        type_list.push_back(t);
      }
    } else if (key == "COUNT") {
      for (const auto& t : toks) {
        const long long v = integer("COUNT", t, 1024);
        if (v < 1) fail("COUNT 0: expected >= 1");
        count_list.push_back(v);
      }
    } else if (key == "WIDTH" && toks.size() == 1) {
      width = integer("WIDTH", toks[0], kMaxPoints);
    } else if (key == "HEIGHT" && toks.size() == 1) {
      height = integer("HEIGHT", toks[0], kMaxPoints);
    } else if (key == "VIEWPOINT") {
    } else if (key == "POINTS" && toks.size() == 1) {
      points = integer("POINTS", toks[0], kMaxPoints);
    } else if (key == "DATA" && toks.size() == 1) {
      format = toks[0];
      break;
    } else {
      fail("unexpected \"" + Printable(line) + "\"");
    }
  }
  if (format.empty()) throw InputError(file + ": not a PCD file (no DATA line)");
  const std::size_t fields = field_list.size();
  if (fields == 0 || !have_sizes || !have_types || size_list.size() != fields ||
      type_list.size() != fields || (!count_list.empty() && count_list.size() != fields)) {
    throw InputError(file + ": PCD header FIELDS (" + std::to_string(fields) + "), SIZE (" +
                     std::to_string(size_list.size()) + "), TYPE (" +
                     std::to_string(type_list.size()) + ") and COUNT disagree");
  }
  for (std::size_t i = 0; i < fields; ++i) {
    if (type_list[i] == "F" && size_list[i] != 4 && size_list[i] != 8) {
      throw InputError(file + ": PCD field " + Printable(field_list[i]) + ": TYPE F with SIZE " +
                       std::to_string(size_list[i]) + " (expected 4 or 8)");
    }
  }
  // The fields tangle reads, each once with COUNT 1: x, y, z as floats and an optional
  // integer label. (PCL's point conversion matches a field by name and type, so an integer x
  // was read as 0 for every point and a float label as no label at all.)
  for (const std::string name : {"x", "y", "z", "label"}) {
    const auto n = std::count(field_list.begin(), field_list.end(), name);
    if (n > 1) {
      throw InputError(file + ": PCD header FIELDS names field " + name + " " +
                       std::to_string(n) + " times");
    }
  }
  for (std::size_t i = 0; i < fields; ++i) {
    const std::string& name = field_list[i];
    const bool coordinate = name == "x" || name == "y" || name == "z";
    if (!coordinate && name != "label") continue;
    const long long count = count_list.empty() ? 1 : count_list[i];
    const std::string what = file + ": PCD field " + name + ": ";
    if (count != 1) throw InputError(what + "COUNT " + std::to_string(count) + ": expected 1");
    if (coordinate && type_list[i] != "F") {
      throw InputError(what + "TYPE " + type_list[i] + " SIZE " + std::to_string(size_list[i]) +
                       ": expected TYPE F (coordinates are floats)");
    }
    if (!coordinate && type_list[i] == "F") {
      throw InputError(what + "TYPE F SIZE " + std::to_string(size_list[i]) +
                       ": expected TYPE U or I (a tube label is an integer)");
    }
  }
  if (width <= 0 || height <= 0 || points < 0 || width * height != points) {
    throw InputError(file + ": PCD header WIDTH x HEIGHT (" + std::to_string(width) + " x " +
                     std::to_string(height) + ") disagrees with POINTS " +
                     std::to_string(points));
  }
  if (height > 1 && (width > kMaxImageSide_px || height > kMaxImageSide_px)) {
    throw InputError(file + ": PCD organized grid " + std::to_string(width) + " x " +
                     std::to_string(height) + " exceeds " + std::to_string(kMaxImageSide_px) +
                     " px a side (limits.h)");
  }
  std::size_t values_per_point = 0;
  for (std::size_t i = 0; i < fields; ++i) {
    const long long count = count_list.empty() ? 1 : count_list[i];
    point_bytes += static_cast<std::size_t>(size_list[i]) * count;
    values_per_point += static_cast<std::size_t>(count);
  }
  if (format == "binary") {
    const std::size_t need = point_bytes * static_cast<std::size_t>(points);
    if (data.size() - pos < need) {
      throw InputError(file + ": truncated: the header declares " + std::to_string(points) +
                       " points (" + std::to_string(need) + " bytes from byte " +
                       std::to_string(pos) + "), only " + std::to_string(data.size() - pos) +
                       " bytes follow");
    }
  } else if (format == "ascii") {
    // One row per point with exactly values_per_point numbers (nan allowed).
    long long row = 0;
    while (pos < data.size()) {
      std::size_t eol = data.find('\n', pos);
      if (eol == std::string::npos) eol = data.size();
      std::string_view text(data.data() + pos, eol - pos);
      const std::size_t row_start = pos;
      pos = eol + 1;
      ++line_no;
      std::size_t k = 0, count = 0;
      bool blank = true;
      while (k < text.size()) {
        while (k < text.size() && std::isspace(static_cast<unsigned char>(text[k]))) ++k;
        if (k >= text.size()) break;
        std::size_t e = k;
        while (e < text.size() && !std::isspace(static_cast<unsigned char>(text[e]))) ++e;
        const std::string token(text.substr(k, e - k));
        char* end = nullptr;
        std::strtod(token.c_str(), &end);
        if (end != token.c_str() + token.size()) {
          throw InputError(file + ": line " + std::to_string(line_no) + " (byte " +
                           std::to_string(row_start) + "): \"" + Printable(token) +
                           "\" is not a number");
        }
        blank = false;
        ++count;
        k = e;
      }
      if (blank) continue;
      if (row >= points) {
        throw InputError(file + ": line " + std::to_string(line_no) + ": more than the " +
                         std::to_string(points) + " points of the header");
      }
      if (count != values_per_point) {
        throw InputError(file + ": line " + std::to_string(line_no) + " (point " +
                         std::to_string(row) + "): expected " +
                         std::to_string(values_per_point) + " values, got " +
                         std::to_string(count) + ": \"" + Printable(text) + "\"");
      }
      ++row;
    }
    if (row != points) {
      throw InputError(file + ": truncated: the header declares " + std::to_string(points) +
                       " points, the data has " + std::to_string(row) + " rows");
    }
  } else if (format != "binary_compressed") {
    throw InputError(file + ": unknown PCD DATA format \"" + Printable(format) + "\"");
  }
}

// One value of a PCD field of PCL datatype `datatype` (native byte order, as PCL stores it).
double PcdFieldValue(const std::uint8_t* p, std::uint8_t datatype) {
  const auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof v);
    return static_cast<double>(v);
  };
  switch (datatype) {
    case pcl::PCLPointField::INT8: return get(std::int8_t{});
    case pcl::PCLPointField::UINT8: return get(std::uint8_t{});
    case pcl::PCLPointField::INT16: return get(std::int16_t{});
    case pcl::PCLPointField::UINT16: return get(std::uint16_t{});
    case pcl::PCLPointField::INT32: return get(std::int32_t{});
    case pcl::PCLPointField::UINT32: return get(std::uint32_t{});
    case pcl::PCLPointField::INT64: return get(std::int64_t{});
    case pcl::PCLPointField::UINT64: return get(std::uint64_t{});
    case pcl::PCLPointField::FLOAT32: return get(float{});
    case pcl::PCLPointField::FLOAT64: return get(double{});
    default: return std::numeric_limits<double>::quiet_NaN();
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
  const pcl::PCLPointField* field_x = nullptr;
  const pcl::PCLPointField* field_y = nullptr;
  const pcl::PCLPointField* field_z = nullptr;
  const pcl::PCLPointField* field_label = nullptr;
  for (const auto& f : blob.fields) {
    if (f.name == "x") field_x = &f;
    if (f.name == "y") field_y = &f;
    if (f.name == "z") field_z = &f;
    if (f.name == "label") field_label = &f;
  }
  if (!field_x || !field_y || !field_z) {
    throw InputError(path.string() + ": PCD lacks x, y or z fields");
  }
  // Read the fields from PCL's blob directly (CheckPcdHeader has fixed their types), so that
  // double coordinates and labels of any integer size are read, not dropped.
  const std::size_t n = static_cast<std::size_t>(blob.width) * blob.height;
  if (blob.data.size() < n * blob.point_step) {
    throw InputError(path.string() + ": cannot parse PCD file (data shorter than the header)");
  }
  for (const pcl::PCLPointField* f : {field_x, field_y, field_z, field_label}) {
    if (f && f->offset + pcl::getFieldSize(f->datatype) > blob.point_step) {
      throw InputError(path.string() + ": PCD field " + f->name + " lies outside the point record");
    }
  }
  const auto value = [&](const pcl::PCLPointField& f, std::size_t i) -> double {
    const std::uint8_t* p = blob.data.data() + i * blob.point_step + f.offset;
    return PcdFieldValue(p, f.datatype);
  };
  Cloud cloud;
  cloud.points.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    cloud.points[i] = Vec3f(static_cast<float>(value(*field_x, i)),
                            static_cast<float>(value(*field_y, i)),
                            static_cast<float>(value(*field_z, i)));
  }
  if (field_label) {
    cloud.labels.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double label = value(*field_label, i);
      if (!(label >= 0 && label <= std::numeric_limits<std::uint16_t>::max())) {
        char text[32];
        std::snprintf(text, sizeof text, "%.17g", label);
        throw InputError(path.string() + ": point " + std::to_string(i) + ": label " + text +
                         " outside [0, 65535]");
      }
      cloud.labels[i] = static_cast<std::uint16_t>(label);
    }
  }
  cloud.width = static_cast<int>(blob.width);
  cloud.height = static_cast<int>(blob.height);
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
