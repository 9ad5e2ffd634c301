// Grayscale (8 and 16 bit) and RGB PNG, in memory, then written atomically. The scene
// images (WritePng16, WritePng8, WriteDepthPng16) are encoded here with libdeflate (a whole
// image per call; faster than libpng's zlib at a smaller size, docs/performance.md): each row
// filtered with PNG filter 2 ("Up", the byte above; vectorizes, and the best of the five
// filters here but for gray.png, within 1 %), one IDAT chunk. RGB overlays and every reader
// go through libpng.
#include <libdeflate.h>
#include <png.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"

namespace tangle {
namespace {

void AppendData(png_structp png, png_bytep data, png_size_t length) {
  auto* out = static_cast<std::string*>(png_get_io_ptr(png));
  out->append(reinterpret_cast<const char*>(data), length);
}
void NoFlush(png_structp) {}

struct ReadState {
  const std::string* data;
  std::size_t pos;
};
void ReadData(png_structp png, png_bytep out, png_size_t length) {
  auto* s = static_cast<ReadState*>(png_get_io_ptr(png));
  if (s->pos + length > s->data->size()) png_error(png, "truncated PNG data");
  std::memcpy(out, s->data->data() + s->pos, length);
  s->pos += length;
}
void ErrorFn(png_structp png, png_const_charp msg) {
  *static_cast<std::string*>(png_get_error_ptr(png)) = msg;
  png_longjmp(png, 1);
}
void WarnFn(png_structp, png_const_charp) {}

// One PNG in memory: `fill_row(v, row)` writes row v's bytes (big-endian samples) into `row`.
// `what` names the image in an encoding error.
template <typename FillRow>
std::string EncodePng(const std::string& what, int width, int height, int bit_depth, int color_type,
                      int compression_level, FillRow fill_row) {
  const int channels = color_type == PNG_COLOR_TYPE_RGB ? 3 : 1;
  std::string bytes;
  std::string error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, ErrorFn, WarnFn);
  png_infop info = png_create_info_struct(png);
  std::vector<png_byte> row(static_cast<std::size_t>(width) * channels * (bit_depth / 8));
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw std::runtime_error(what + ": PNG encoding failed: " + error);
  }
  png_set_write_fn(png, &bytes, AppendData, NoFlush);
  png_set_IHDR(png, info, width, height, bit_depth, color_type, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, compression_level);
  png_write_info(png, info);
  for (int v = 0; v < height; ++v) {
    fill_row(v, row.data());
    png_write_row(png, row.data());
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return bytes;
}

// A depth in units of kDepthPngScale_m (0 = missing, saturating at 65535).
// std::round(d / kDepthPngScale_m), saturated, written as the truncation plus one where the
// fraction (x - trunc(x), exact for 0 < x < 65535) is at least one half, so that the row loop
// makes no libm call (std::round is one without SSE4.1).
inline std::uint16_t DepthToPngUnits(double d) {
  if (!(std::isfinite(d) && d > 0.0)) return 0;
  const double x = d / kDepthPngScale_m;
  if (x >= 65535.0) return 65535;
  const auto t = static_cast<std::int32_t>(x);
  const std::int32_t units = t + (x - t >= 0.5 ? 1 : 0);
  return units >= 65535 ? 65535 : static_cast<std::uint16_t>(units);
}

// Appends one PNG chunk: length, type, data, and the CRC-32 of type and data, as PNG (ISO 3309, the
// same as zlib's and gzip's).
void AppendChunk(std::string* out, const char type[4], const unsigned char* data,
                 std::size_t size) {
  auto put32 = [out](std::uint32_t v) {
    const char b[4] = {static_cast<char>(v >> 24), static_cast<char>(v >> 16),
                       static_cast<char>(v >> 8), static_cast<char>(v)};
    out->append(b, 4);
  };
  put32(static_cast<std::uint32_t>(size));
  const std::size_t start = out->size();
  out->append(type, 4);
  out->append(reinterpret_cast<const char*>(data), size);
  put32(static_cast<std::uint32_t>(libdeflate_crc32(0, out->data() + start, size + 4)));
}

// A grayscale PNG of `bit_depth` 8 or 16, level-1 libdeflate: `fill_row(v, row)` writes row
// v's samples (16-bit big-endian) into `row`. `what` names the image in an error.
template <typename FillRow>
std::string EncodeGrayPngFast(const std::string& what, int width, int height, int bit_depth,
                              FillRow fill_row) {
  constexpr int kLevel = 1;  // docs/performance.md: levels 2-6 save 2-8 % at 1.2-2.5x the time
  constexpr unsigned char kFilterUp = 2;
  const std::size_t row_bytes = static_cast<std::size_t>(width) * (bit_depth / 8);
  // Both big buffers are written before they are read, so they are left uninitialized: zeroing
  // them would fault in (and the bound leaves unused) ~2 x 4.6 MB per 16-bit image.
  const std::size_t filtered_size = (row_bytes + 1) * height;
  const std::unique_ptr<unsigned char[]> filtered(new unsigned char[filtered_size]);
  std::vector<unsigned char> rows[2] = {std::vector<unsigned char>(row_bytes, 0),
                                        std::vector<unsigned char>(row_bytes, 0)};
  for (int v = 0; v < height; ++v) {
    unsigned char* row = rows[v & 1].data();
    const unsigned char* above = rows[(v & 1) ^ 1].data();  // zeros above the first row
    fill_row(v, row);
    unsigned char* out = filtered.get() + (row_bytes + 1) * static_cast<std::size_t>(v);
    out[0] = kFilterUp;
    for (std::size_t x = 0; x < row_bytes; ++x) {
      out[1 + x] = static_cast<unsigned char>(row[x] - above[x]);
    }
  }
  libdeflate_compressor* compressor = libdeflate_alloc_compressor(kLevel);
  if (!compressor) throw std::runtime_error(what + ": cannot allocate a PNG compressor");
  const std::size_t idat_bound = libdeflate_zlib_compress_bound(compressor, filtered_size);
  const std::unique_ptr<unsigned char[]> idat(new unsigned char[idat_bound]);
  const std::size_t idat_size =
      libdeflate_zlib_compress(compressor, filtered.get(), filtered_size, idat.get(), idat_bound);
  libdeflate_free_compressor(compressor);
  if (idat_size == 0) throw std::runtime_error(what + ": PNG compression failed");
  std::string png("\x89PNG\r\n\x1a\n", 8);
  const auto w = static_cast<std::uint32_t>(width), h = static_cast<std::uint32_t>(height);
  const unsigned char ihdr[13] = {static_cast<unsigned char>(w >> 24),
                                  static_cast<unsigned char>(w >> 16),
                                  static_cast<unsigned char>(w >> 8),
                                  static_cast<unsigned char>(w),
                                  static_cast<unsigned char>(h >> 24),
                                  static_cast<unsigned char>(h >> 16),
                                  static_cast<unsigned char>(h >> 8),
                                  static_cast<unsigned char>(h),
                                  static_cast<unsigned char>(bit_depth),
                                  0,   // colour type: grayscale
                                  0,   // compression: deflate
                                  0,   // filter method: adaptive (per-row filter byte)
                                  0};  // no interlace
  png.reserve(8 + 25 + 12 + idat_size + 12);
  AppendChunk(&png, "IHDR", ihdr, sizeof ihdr);
  AppendChunk(&png, "IDAT", idat.get(), idat_size);
  AppendChunk(&png, "IEND", nullptr, 0);
  return png;
}

void CheckImageSize(const char* function, int width, int height, std::size_t values,
                    std::size_t channels) {
  if (width <= 0 || height <= 0 || values != static_cast<std::size_t>(width) * height * channels) {
    throw std::invalid_argument(std::string(function) + ": image size does not match pixel count");
  }
}

// The rows of a grayscale PNG of `bit_depth` bits as bytes (16-bit samples big-endian).
std::vector<png_byte> DecodePngGray(const fs::path& path, int bit_depth, int* width, int* height) {
  const std::string data = ReadFile(path);
  if (data.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(data.data()), 0, 8)) {
    throw InputError(path.string() + ": not a PNG file");
  }
  std::string error;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, ErrorFn, WarnFn);
  png_infop info = png_create_info_struct(png);
  ReadState state{&data, 0};
  std::vector<png_byte> bytes;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw InputError(path.string() + ": cannot decode PNG: " + error);
  }
  png_set_read_fn(png, &state, ReadData);
  png_read_info(png, info);
  const int w = static_cast<int>(png_get_image_width(png, info));
  const int h = static_cast<int>(png_get_image_height(png, info));
  if (png_get_bit_depth(png, info) != bit_depth ||
      png_get_color_type(png, info) != PNG_COLOR_TYPE_GRAY) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw InputError(path.string() + ": expected " + (bit_depth == 8 ? "an 8" : "a 16") +
                     "-bit grayscale PNG");
  }
  const std::size_t row_bytes = static_cast<std::size_t>(w) * (bit_depth / 8);
  bytes.resize(row_bytes * h);
  for (int v = 0; v < h; ++v) png_read_row(png, bytes.data() + row_bytes * v, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  *width = w;
  *height = h;
  return bytes;
}

}  // namespace

void WritePng16(const fs::path& path, int width, int height, const std::vector<std::uint16_t>& px) {
  CheckImageSize("WritePng16", width, height, px.size(), 1);
  WriteFileAtomic(
      path, EncodeGrayPngFast(path.string(), width, height, 16, [&](int v, unsigned char* row) {
        const std::uint16_t* in = px.data() + static_cast<std::size_t>(v) * width;
        for (int u = 0; u < width; ++u) {
          row[2 * u] = static_cast<unsigned char>(in[u] >> 8);
          row[2 * u + 1] = static_cast<unsigned char>(in[u] & 0xff);
        }
      }));
}

void WriteDepthPng16(const fs::path& path, int width, int height,
                     const std::vector<float>& depth_m) {
  CheckImageSize("WriteDepthPng16", width, height, depth_m.size(), 1);
  WriteFileAtomic(
      path, EncodeGrayPngFast(path.string(), width, height, 16, [&](int v, unsigned char* row) {
        const float* in = depth_m.data() + static_cast<std::size_t>(v) * width;
        for (int u = 0; u < width; ++u) {
          const std::uint16_t value = DepthToPngUnits(in[u]);
          row[2 * u] = static_cast<unsigned char>(value >> 8);
          row[2 * u + 1] = static_cast<unsigned char>(value & 0xff);
        }
      }));
}

void WritePng8(const fs::path& path, int width, int height, const std::vector<std::uint8_t>& px) {
  CheckImageSize("WritePng8", width, height, px.size(), 1);
  WriteFileAtomic(
      path, EncodeGrayPngFast(path.string(), width, height, 8, [&](int v, unsigned char* row) {
        std::memcpy(row, px.data() + static_cast<std::size_t>(v) * width, width);
      }));
}

std::string EncodePngRgb8(int width, int height, const std::vector<std::uint8_t>& rgb) {
  CheckImageSize("EncodePngRgb8", width, height, rgb.size(), 3);
  // Overlays are written once and embedded in pages: a smaller file is worth the time.
  return EncodePng("EncodePngRgb8", width, height, 8, PNG_COLOR_TYPE_RGB, 6,
                   [&](int v, png_bytep row) {
                     std::memcpy(row, rgb.data() + static_cast<std::size_t>(v) * width * 3,
                                 static_cast<std::size_t>(width) * 3);
                   });
}

std::vector<std::uint16_t> ReadPng16(const fs::path& path, int* width, int* height) {
  const std::vector<png_byte> bytes = DecodePngGray(path, 16, width, height);
  std::vector<std::uint16_t> px(bytes.size() / 2);
  for (std::size_t i = 0; i < px.size(); ++i) {
    px[i] = static_cast<std::uint16_t>((bytes[2 * i] << 8) | bytes[2 * i + 1]);
  }
  return px;
}

std::vector<std::uint8_t> ReadPng8(const fs::path& path, int* width, int* height) {
  return DecodePngGray(path, 8, width, height);
}

std::vector<std::uint16_t> DepthToPng16(const std::vector<float>& depth_m) {
  std::vector<std::uint16_t> out(depth_m.size());
  for (std::size_t i = 0; i < depth_m.size(); ++i) out[i] = DepthToPngUnits(depth_m[i]);
  return out;
}

}  // namespace tangle
