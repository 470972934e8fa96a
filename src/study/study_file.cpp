#include "slipbench/study/study_file.hpp"

#include <algorithm>
#include <boost/program_options/options_description.hpp>
#include <boost/program_options/parsers.hpp>
#include <fstream>
#include <map>
#include <sstream>

#include "io/file_safety.hpp"
#include "slipbench/study/rng.hpp"
#include "util/text.hpp"

namespace slipbench {

namespace po = boost::program_options;

namespace {
using text::trim;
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
  StudyFile f;
  f.source = source;
  // Line numbers for messages: Program_options reports none, so note the
  // line of each "section.key" as the text is scanned once.
  std::map<std::string, int> line_of;
  {
    std::istringstream is(text);
    std::string line, section;
    int n = 0;
    while (std::getline(is, line)) {
      ++n;
      const std::string t = trim(line);
      if (t.empty() || t[0] == '#' || t[0] == ';') continue;
      if (t[0] == '[') {
        if (t.back() != ']')
          throw InputError(source + ":" + std::to_string(n) + ": malformed section header '" + t +
                           "'");
        section = trim(t.substr(1, t.size() - 2));
        if (std::find(std::begin(kSections), std::end(kSections), section) == std::end(kSections))
          throw InputError(
              source + ":" + std::to_string(n) + ": unknown section [" + section +
              "]; allowed: study, robot, contact, controller, path, initial, sensor, sim");
        continue;
      }
      const auto eq = t.find('=');
      if (eq == std::string::npos)
        throw InputError(source + ":" + std::to_string(n) + ": expected 'key = value', got '" + t +
                         "'");
      if (section.empty())
        throw InputError(source + ":" + std::to_string(n) + ": key '" + trim(t.substr(0, eq)) +
                         "' outside any [section]");
      const std::string key = section + "." + trim(t.substr(0, eq));
      if (line_of.count(key))
        throw InputError(source + ":" + std::to_string(n) + ": duplicate key '" + key +
                         "' (first set on line " + std::to_string(line_of[key]) + ")");
      line_of[key] = n;
    }
  }
  std::istringstream is(text);
  po::options_description none;
  po::parsed_options parsed(&none);
  try {
    parsed = po::parse_config_file(is, none, /*allow_unregistered=*/true);
  } catch (const po::error& e) {
    throw InputError(source + ": " + e.what());
  }
  for (const auto& o : parsed.options) {
    const std::string where =
        source + ":" + std::to_string(line_of.count(o.string_key) ? line_of[o.string_key] : 0);
    if (!find_key(o.string_key)) throw InputError(where + ": " + unknown_key(o.string_key));
    const std::string v = o.value.empty() ? "" : unquote(trim(o.value.front()));
    if (v.empty()) throw InputError(where + ": key '" + o.string_key + "' has no value");
    f.entries.push_back({o.string_key, v, where});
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
