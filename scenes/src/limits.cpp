#include "tangle/scenes/limits.h"

#include <cstdio>

namespace tangle {

std::string Printable(std::string_view bytes, std::size_t max_chars) {
  std::string out;
  const std::size_t n = bytes.size() < max_chars ? bytes.size() : max_chars;
  out.reserve(n + 8);
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = static_cast<unsigned char>(bytes[i]);
    if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c == '\t') {
      out += "\\t";
    } else if (c == '\\') {
      out += "\\\\";
    } else if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char buf[5];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  if (bytes.size() > n) out += "...";
  return out;
}

}  // namespace tangle
