// 16-bit grayscale PNG through libpng, in memory, then written atomically.
#include <png.h>

#include <cmath>
#include <cstring>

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

}  // namespace

void WritePng16(const fs::path& path, int width, int height,
                const std::vector<std::uint16_t>& px) {
  if (width <= 0 || height <= 0 || px.size() != static_cast<std::size_t>(width) * height) {
    throw std::invalid_argument("WritePng16: image size does not match pixel count");
  }
  std::string bytes;
  std::string error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, ErrorFn, WarnFn);
  png_infop info = png_create_info_struct(png);
  std::vector<png_byte> row(static_cast<std::size_t>(width) * 2);
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw std::runtime_error(path.string() + ": PNG encoding failed: " + error);
  }
  png_set_write_fn(png, &bytes, AppendData, NoFlush);
  png_set_IHDR(png, info, width, height, 16, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  // Fast compression: depth images are written once per scene and compress well anyway.
  png_set_compression_level(png, 1);
  png_write_info(png, info);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const std::uint16_t value = px[static_cast<std::size_t>(v) * width + u];
      row[2 * u] = static_cast<png_byte>(value >> 8);  // PNG is big-endian
      row[2 * u + 1] = static_cast<png_byte>(value & 0xff);
    }
    png_write_row(png, row.data());
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  WriteFileAtomic(path, bytes);
}

void WritePng8(const fs::path& path, int width, int height, const std::vector<std::uint8_t>& px) {
  if (width <= 0 || height <= 0 || px.size() != static_cast<std::size_t>(width) * height) {
    throw std::invalid_argument("WritePng8: image size does not match pixel count");
  }
  std::string bytes;
  std::string error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, ErrorFn, WarnFn);
  png_infop info = png_create_info_struct(png);
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw std::runtime_error(path.string() + ": PNG encoding failed: " + error);
  }
  png_set_write_fn(png, &bytes, AppendData, NoFlush);
  png_set_IHDR(png, info, width, height, 8, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 1);
  png_write_info(png, info);
  for (int v = 0; v < height; ++v) {
    png_write_row(png, const_cast<png_bytep>(px.data() + static_cast<std::size_t>(v) * width));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  WriteFileAtomic(path, bytes);
}

std::string EncodePngRgb8(int width, int height, const std::vector<std::uint8_t>& rgb) {
  if (width <= 0 || height <= 0 || rgb.size() != static_cast<std::size_t>(width) * height * 3) {
    throw std::invalid_argument("EncodePngRgb8: image size does not match pixel count");
  }
  std::string bytes;
  std::string error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, ErrorFn, WarnFn);
  png_infop info = png_create_info_struct(png);
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw std::runtime_error("EncodePngRgb8: PNG encoding failed: " + error);
  }
  png_set_write_fn(png, &bytes, AppendData, NoFlush);
  png_set_IHDR(png, info, width, height, 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 6);  // overlays are written once and embedded in pages
  png_write_info(png, info);
  for (int v = 0; v < height; ++v) {
    png_write_row(png, const_cast<png_bytep>(rgb.data() + static_cast<std::size_t>(v) * width * 3));
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return bytes;
}

std::vector<std::uint16_t> ReadPng16(const fs::path& path, int* width, int* height) {
  const std::string data = ReadFile(path);
  if (data.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(data.data()), 0, 8)) {
    throw InputError(path.string() + ": not a PNG file");
  }
  std::string error;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, ErrorFn, WarnFn);
  png_infop info = png_create_info_struct(png);
  ReadState state{&data, 0};
  std::vector<std::uint16_t> px;
  std::vector<png_byte> row;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw InputError(path.string() + ": cannot decode PNG: " + error);
  }
  png_set_read_fn(png, &state, ReadData);
  png_read_info(png, info);
  const int w = static_cast<int>(png_get_image_width(png, info));
  const int h = static_cast<int>(png_get_image_height(png, info));
  if (png_get_bit_depth(png, info) != 16 || png_get_color_type(png, info) != PNG_COLOR_TYPE_GRAY) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw InputError(path.string() + ": expected a 16-bit grayscale PNG");
  }
  px.resize(static_cast<std::size_t>(w) * h);
  row.resize(static_cast<std::size_t>(w) * 2);
  for (int v = 0; v < h; ++v) {
    png_read_row(png, row.data(), nullptr);
    for (int u = 0; u < w; ++u) {
      px[static_cast<std::size_t>(v) * w + u] =
          static_cast<std::uint16_t>((row[2 * u] << 8) | row[2 * u + 1]);
    }
  }
  png_destroy_read_struct(&png, &info, nullptr);
  *width = w;
  *height = h;
  return px;
}

std::vector<std::uint8_t> ReadPng8(const fs::path& path, int* width, int* height) {
  const std::string data = ReadFile(path);
  if (data.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(data.data()), 0, 8)) {
    throw InputError(path.string() + ": not a PNG file");
  }
  std::string error;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, ErrorFn, WarnFn);
  png_infop info = png_create_info_struct(png);
  ReadState state{&data, 0};
  std::vector<std::uint8_t> px;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw InputError(path.string() + ": cannot decode PNG: " + error);
  }
  png_set_read_fn(png, &state, ReadData);
  png_read_info(png, info);
  const int w = static_cast<int>(png_get_image_width(png, info));
  const int h = static_cast<int>(png_get_image_height(png, info));
  if (png_get_bit_depth(png, info) != 8 || png_get_color_type(png, info) != PNG_COLOR_TYPE_GRAY) {
    png_destroy_read_struct(&png, &info, nullptr);
    throw InputError(path.string() + ": expected an 8-bit grayscale PNG");
  }
  px.resize(static_cast<std::size_t>(w) * h);
  for (int v = 0; v < h; ++v) {
    png_read_row(png, px.data() + static_cast<std::size_t>(v) * w, nullptr);
  }
  png_destroy_read_struct(&png, &info, nullptr);
  *width = w;
  *height = h;
  return px;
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
