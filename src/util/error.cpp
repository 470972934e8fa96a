#include "slipbench/util/error.hpp"

#include <cstdio>

namespace slipbench {

std::string one_line_message(const std::string& m) {
  std::string o;
  o.reserve(m.size());
  for (const char ch : m) {
    const auto c = static_cast<unsigned char>(ch);
    if (c < 0x20 || c == 0x7f) {
      char b[8];
      std::snprintf(b, sizeof b, "\\x%02x", c);
      o += b;
    } else {
      o += ch;
    }
  }
  if (o.size() > 1000)
    o = o.substr(0, 400) + " ... (" + std::to_string(o.size() - 800) + " bytes elided) ... " +
        o.substr(o.size() - 400);
  return o;
}

}  // namespace slipbench
