// Small text helpers shared by the study and run layers (internal: not part
// of the public API in include/slipbench).
#pragma once

#include <charconv>
#include <cmath>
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

/// `x` with `digits` significant digits ("%.*g"), "-" for NaN: the
/// report's number in a table or a sentence (src/report/report.cpp `gN`).
inline std::string gN(double x, int digits) {
  if (std::isnan(x)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.*g", digits, x);
  return b;
}

/// `x` with 4 significant digits ("%.4g"), "-" for NaN: the report's
/// shares, quantiles, bin edges and CI bounds (report.cpp `g4`).
inline std::string g4(double x) {
  return gN(x, 4);
}

/// The shortest text that reads back as the same double (std::to_chars,
/// fixed or scientific whichever is shorter, fixed on a tie; "inf", "-inf",
/// "nan", "-nan" as to_chars spells them): the report's labels of numeric
/// strata and --compare settings and its JSON numbers (report.cpp
/// `shortest`).
inline std::string shortest(double x) {
  char b[32];
  const auto r = std::to_chars(b, b + sizeof b, x);
  return std::string(b, r.ptr);
}

/// What a NaN (unset) value of the numeric field `key` means, as the report
/// labels it in a stratum or a --compare setting (docs/MODEL.md 6b, 6c):
/// "continuous" for controller.rate, "exact" for the controller's own
/// inertia estimates, else "NaN" (report.cpp `nan_label`).
inline std::string nan_label(const std::string& key) {
  if (key == "controller.rate") return "continuous";
  if (key == "controller.m_hat" || key == "controller.Ic_hat" || key == "controller.Iw_hat")
    return "exact";
  return "NaN";
}

/// A value `x` of the numeric field `key` as the report labels a --compare
/// setting: shortest(x), nan_label(key) for NaN (report.cpp write_compare's
/// `value_text`).
inline std::string value_label(const std::string& key, double x) {
  return std::isnan(x) ? nan_label(key) : shortest(x);
}

/// `k` of `n` as a percentage, g4(100 k / n) + "%"; "-" when n == 0.
inline std::string percent(long k, long n) {
  if (n == 0) return "-";
  return g4(100.0 * static_cast<double>(k) / static_cast<double>(n)) + "%";
}

/// "K of N runs (P%, 95% CI [LO%, HI%])" for a share `k` of `n` with its
/// 95% CI [lo, hi] as fractions (the report's headline, report.cpp
/// `share`); just "K of N runs" when n == 0.
inline std::string share(long k, long n, double lo, double hi) {
  std::string h = std::to_string(k) + " of " + std::to_string(n) + " runs";
  if (n == 0) return h;
  return h + " (" + percent(k, n) + ", 95% CI [" + g4(100 * lo) + "%, " + g4(100 * hi) + "%])";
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
