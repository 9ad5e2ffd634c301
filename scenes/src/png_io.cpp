// Grayscale (8 and 16 bit) and RGB PNG through libpng, in memory, then written atomically.
#include <png.h>

#include <cmath>
#include <cstring>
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
std::string EncodePng(const std::string& what, int width, int height, int bit_depth,
                      int color_type, int compression_level, FillRow fill_row) {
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

void CheckImageSize(const char* function, int width, int height, std::size_t values,
                    std::size_t channels) {
  if (width <= 0 || height <= 0 || values != static_cast<std::size_t>(width) * height * channels) {
    throw std::invalid_argument(std::string(function) + ": image size does not match pixel count");
  }
}

// The rows of a grayscale PNG of `bit_depth` bits as bytes (16-bit samples big-endian).
std::vector<png_byte> DecodePngGray(const fs::path& path, int bit_depth, int* width,
                                    int* height) {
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

void WritePng16(const fs::path& path, int width, int height,
                const std::vector<std::uint16_t>& px) {
  CheckImageSize("WritePng16", width, height, px.size(), 1);
  // Fast compression: depth images are written once per scene and compress well anyway.
  WriteFileAtomic(path, EncodePng(path.string(), width, height, 16, PNG_COLOR_TYPE_GRAY, 1,
                                  [&](int v, png_bytep row) {
                                    for (int u = 0; u < width; ++u) {
                                      const std::uint16_t value =
                                          px[static_cast<std::size_t>(v) * width + u];
                                      row[2 * u] = static_cast<png_byte>(value >> 8);
                                      row[2 * u + 1] = static_cast<png_byte>(value & 0xff);
                                    }
                                  }));
}

void WritePng8(const fs::path& path, int width, int height, const std::vector<std::uint8_t>& px) {
  CheckImageSize("WritePng8", width, height, px.size(), 1);
  WriteFileAtomic(path, EncodePng(path.string(), width, height, 8, PNG_COLOR_TYPE_GRAY, 1,
                                  [&](int v, png_bytep row) {
                                    std::memcpy(row, px.data() + static_cast<std::size_t>(v) * width,
                                                width);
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
  std::vector<std::uint16_t> out(depth_m.size(), 0);
  for (std::size_t i = 0; i < depth_m.size(); ++i) {
    const double d = depth_m[i];
    if (std::isfinite(d) && d > 0.0) {
      const double units = std::round(d / kDepthPngScale_m);
      out[i] = units >= 65535.0 ? 65535 : static_cast<std::uint16_t>(units);
    }
  }
  return out;
}

}  // namespace tangle
