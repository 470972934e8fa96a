// Small text helpers shared by the study and run layers (internal: not part
// of the public API in include/slipbench).
#pragma once

#include <string>

namespace slipbench::text {

/// `s` without leading and trailing blanks (space, tab, CR, LF).
inline std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

/// "WHERE: " for an error message's source (file:line, --set), or "".
inline std::string where_prefix(const std::string& where) {
  return where.empty() ? "" : where + ": ";
}

}  // namespace slipbench::text
