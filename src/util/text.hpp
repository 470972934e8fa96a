// Small text helpers shared by the study and run layers (internal: not part
// of the public API in include/slipbench).
#pragma once

#include <cstdio>
#include <string>

namespace slipbench::text {

/// `x` with 17 significant digits ("%.17g"): the shortest printf form that
/// reads back as the same double, the one number formatter of study texts,
/// keys set from numbers and JSON numbers.
inline std::string exact(double x) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

/// `s` without leading and trailing blanks (space, tab, CR, LF).
inline std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

/// `s` for quoting in a message: whole if short, else its first `keep`
/// characters and how long it was (a 100 kB --event is not echoed whole).
inline std::string excerpt(const std::string& s, std::size_t keep = 60) {
  if (s.size() <= keep + 20) return s;
  return s.substr(0, keep) + "... (" + std::to_string(s.size()) + " bytes)";
}

/// "WHERE: " for an error message's source (file:line, --set), or "".
inline std::string where_prefix(const std::string& where) {
  return where.empty() ? "" : where + ": ";
}

/// `s` as a JSON string literal, quoted and escaped (control characters
/// as \u00XX).
inline std::string json_str(const std::string& s) {
  std::string o = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"':
        o += "\\\"";
        break;
      case '\\':
        o += "\\\\";
        break;
      case '\n':
        o += "\\n";
        break;
      case '\t':
        o += "\\t";
        break;
      case '\r':
        o += "\\r";
        break;
      default:
        if (c < 0x20) {
          char b[8];
          std::snprintf(b, sizeof b, "\\u%04x", c);
          o += b;
        } else {
          o += ch;
        }
    }
  }
  return o + "\"";
}

}  // namespace slipbench::text
