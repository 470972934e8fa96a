#include "slipbench/study/study_file.hpp"

#include <algorithm>
#include <map>
#include <sstream>

#include "slipbench/util/rng.hpp"
#include "util/file_safety.hpp"
#include "util/text.hpp"

namespace slipbench {

namespace {
using text::trim;

bool blank(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n';  // text::trim's blanks
}

/// Where an inline comment starts in `s`: at a '#', or at a ';' after a
/// blank (a ';' inside a word, as in "2.5 0; 0.8 2.1", is text); npos if
/// none.
std::size_t comment_start(const std::string& s) {
  for (std::size_t i = 0; i < s.size(); ++i)
    if (s[i] == '#' || (s[i] == ';' && i > 0 && blank(s[i - 1]))) return i;
  return std::string::npos;
}

/// The value of `key` from `rest`, what follows its '=' on line `where`:
/// unquoted, up to an inline comment and trimmed; or quoted ("..." or
/// '...'), the text between the quotes as it is (it may hold '#' and ';'),
/// after which only a comment may follow. "" if there is none (the caller
/// refuses it).
std::string entry_value(const std::string& rest, const std::string& key, const std::string& where) {
  const std::string shown = "key '" + key + "' = '" + trim(rest) + "'";
  const auto b = rest.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const char q = rest[b];
  if (q == '"' || q == '\'') {
    const auto close = rest.find(q, b + 1);
    if (close == std::string::npos)
      throw InputError(where + ": " + shown + ": the quote " + q + " is not closed");
    const std::string after = trim(rest.substr(close + 1));
    if (!after.empty() && after[0] != '#' && after[0] != ';')
      throw InputError(where + ": " + shown + ": text after the closing quote " + q +
                       "; only a comment ('#' or ';') may follow it");
    return rest.substr(b + 1, close - b - 1);
  }
  // From the '=' on: "k = ; x" is a comment, "k =;x" is not.
  const auto c = comment_start(rest);
  // In path.waypoints ';' separates the points: "0 0 ; 3 0" would otherwise
  // end the value at a comment and silently drop the points after it.
  if (c != std::string::npos && rest[c] == ';' && key == "path.waypoints")
    throw InputError(where + ": " + shown +
                     ": ';' separates waypoints here, so it cannot start a comment after a "
                     "blank: quote the value (\"0 0; 3 0; 3 3\") or move the comment to a line of "
                     "its own");
  return trim(rest.substr(0, c));
}

std::string unquote(const std::string& s) {
  if (s.size() >= 2 &&
      ((s.front() == '"' && s.back() == '"') || (s.front() == '\'' && s.back() == '\'')))
    return s.substr(1, s.size() - 2);
  return s;
}
const char* kSections[] = {"study", "robot",   "contact", "controller",
                           "path",  "initial", "sensor",  "sim"};
}  // namespace

const StudyEntry* StudyFile::find(const std::string& key) const {
  for (const auto& e : entries)
    if (e.key == key) return &e;
  return nullptr;
}

void StudyFile::set(const std::string& key, const std::string& value, const std::string& where) {
  for (auto& e : entries)
    if (e.key == key) {
      e.value = value;
      e.where = where;
      return;
    }
  entries.push_back({key, value, where});
}

std::string StudyFile::canonical_text() const {
  std::ostringstream os;
  for (const char* sec : kSections) {
    bool header = false;
    for (const KeyInfo& k : study_keys()) {
      if (k.name.rfind(std::string(sec) + ".", 0) != 0) continue;
      const StudyEntry* e = find(k.name);
      if (!e) continue;
      if (!header) {
        os << (os.tellp() > 0 ? "\n" : "") << "[" << sec << "]\n";
        header = true;
      }
      os << k.name.substr(std::string(sec).size() + 1) << " = " << e->value << "\n";
    }
  }
  return os.str();
}

StudyFile parse_study_text(const std::string& text, const std::string& source) {
  // Our own line parser (docs/INTERFACE.md 3.1): Boost's parse_config_file,
  // used before, knew only '#' comments (a "; note = x" line became the key
  // "study.; note") and gave no line numbers. What it did that users rely on
  // is kept: '#' starts a comment anywhere outside a quoted value, a value is
  // everything after the first '=' (so it may hold '='), keys and values are
  // trimmed of blanks and a CR. Lines are split at '\n', numbered from 1.
  StudyFile f;
  f.source = source;
  std::map<std::string, int> line_of;  // duplicates name the first line
  std::istringstream is(text);
  std::string line, section;
  int n = 0;
  while (std::getline(is, line)) {
    ++n;
    const std::string where = source + ":" + std::to_string(n);
    std::string t = trim(line);
    if (t.empty() || t[0] == '#' || t[0] == ';') continue;
    if (t[0] == '[') {
      if (const auto c = comment_start(t); c != std::string::npos) t = trim(t.substr(0, c));
      if (t.back() != ']') throw InputError(where + ": malformed section header '" + t + "'");
      section = trim(t.substr(1, t.size() - 2));
      if (std::find(std::begin(kSections), std::end(kSections), section) == std::end(kSections))
        throw InputError(
            where + ": unknown section [" + section +
            "]; allowed: study, robot, contact, controller, path, initial, sensor, sim");
      continue;
    }
    // The key ends at the first '=', unless a comment starts before it.
    const auto eq = t.find('=');
    const auto c0 = comment_start(t);
    if (eq == std::string::npos || c0 < eq)
      throw InputError(where + ": expected 'key = value', got '" + t + "'");
    if (section.empty())
      throw InputError(where + ": key '" + trim(t.substr(0, eq)) + "' outside any [section]");
    const std::string key = section + "." + trim(t.substr(0, eq));
    if (line_of.count(key))
      throw InputError(where + ": duplicate key '" + key + "' (first set on line " +
                       std::to_string(line_of[key]) + ")");
    line_of[key] = n;
    if (!find_key(key)) throw InputError(where + ": " + unknown_key(key));
    const std::string value = entry_value(t.substr(eq + 1), key, where);
    if (value.empty()) throw InputError(where + ": key '" + key + "' has no value");
    f.entries.push_back({key, value, where});
  }
  return f;
}

StudyFile read_study_file(const std::string& path) {
  // A regular file of at most kMaxStudyFileBytes: a FIFO, a directory or
  // /dev/zero is refused at once instead of blocking, reading as an empty
  // study, or growing without limit.
  return parse_study_text(read_regular_file(path, kMaxStudyFileBytes, "study file"), path);
}

void apply_override(StudyFile& f, const std::string& a, const std::string& where) {
  const auto eq = a.find('=');
  if (eq == std::string::npos) throw InputError(where + " '" + a + "': expected section.key=value");
  const std::string key = trim(a.substr(0, eq));
  const std::string value = unquote(trim(a.substr(eq + 1)));
  if (!find_key(key)) throw InputError(where + ": " + unknown_key(key));
  if (value.empty()) throw InputError(where + ": key '" + key + "' has no value");
  // A value is one line of the study text (it becomes part of /study).
  for (const char c : value)
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f)
      throw InputError(where + ": key '" + key + "' = '" + value +
                       "': a value may not contain control characters (a newline?)");
  f.set(key, value, where);
}

bool looks_like_distribution(const std::string& v) {
  const auto p = v.find('(');
  if (p == std::string::npos || p == 0) return false;
  for (size_t i = 0; i < p; ++i)
    if (!std::isalpha(static_cast<unsigned char>(v[i]))) return false;
  return true;
}

void check_stiffness_forms(const StudyFile& f) {
  // docs/MODEL.md 3 / docs/INTERFACE.md: (eps, D0, G0) or (D, G), never both.
  const StudyEntry* phys = f.find("contact.D") ? f.find("contact.D") : f.find("contact.G");
  if (!phys) return;
  for (const char* k : {"contact.eps", "contact.D0", "contact.G0"})
    if (const StudyEntry* e = f.find(k))
      throw InputError(e->where + ": key '" + k + "' = '" + e->value + "' together with '" +
                       phys->key + "' (" + phys->where +
                       "): give the stiffness either as eps, D0, G0 or as D, G, not both");
}

Scenario fixed_scenario(const StudyFile& f) {
  check_stiffness_forms(f);
  Scenario sc;
  for (const auto& e : f.entries) {
    if (looks_like_distribution(e.value))
      throw InputError(e.where + ": key '" + e.key + "' = '" + e.value +
                       "': simulate needs a fixed value (distributions are for `run`)");
    apply_key(sc, e.key, e.value, e.where);
  }
  // Sensor noise as run 0 of a study of these fixed values draws it
  // (sampling.cpp): from study.seed, replicate 0 (docs/MODEL.md 6c).
  double seed = study_defaults::kSeed;  // apply_key checked it: an integer >= 0
  if (const StudyEntry* e = f.find("study.seed")) parse_finite_number(e->value, seed);
  sc.sensor_seed = stream_seed(static_cast<std::uint64_t>(seed), 0, kSensorSalt);
  finalize_scenario(sc, f.source);
  return sc;
}

}  // namespace slipbench
