#include "slipbench/study/scenario.hpp"

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <sstream>

#include "util/text.hpp"

namespace slipbench {

namespace {

enum class Check {
  kAny,
  kPositive,
  kNonNegative,
  kUnitInterval,
  kAtLeast1,
  kAtLeast3,
  kPlusMinus1,
  kMagicShape,  // (1, 2]
  kShare        // (0, 1]
};

struct KeyDef {
  KeyInfo info;
  Check check;
  std::vector<std::string> words;  // allowed words for kWord keys (empty: any identifier)
  std::function<void(Scenario&, double)> set_num;
  std::function<double(const Scenario&)> get_num;
  std::function<void(Scenario&, const std::string&)> set_text;
  std::function<std::string(const Scenario&)> get_text;
};

std::string allowed_text(Check c, KeyType t) {
  const char* kind = t == KeyType::kInt ? "an integer" : "a finite number";
  switch (c) {
    case Check::kAny:
      return std::string(kind);
    case Check::kPositive:
      return std::string(kind) + " > 0";
    case Check::kNonNegative:
      return std::string(kind) + " >= 0";
    case Check::kUnitInterval:
      return std::string(kind) + " in [0, 1)";
    case Check::kAtLeast1:
      return std::string(kind) + " >= 1";
    case Check::kAtLeast3:
      return std::string(kind) + " >= 3";
    case Check::kPlusMinus1:
      return std::string(kind) + " in [-1, 1]";
    case Check::kMagicShape:
      return std::string(kind) + " in (1, 2]";
    case Check::kShare:
      return std::string(kind) + " in (0, 1]";
  }
  return kind;
}

// A default as a user would write it: the shortest text that reads back as
// the same double (std::to_chars), integers in full, exponents without '+'
// or leading zeros (1e5, 1e-6).
std::string number_text(double v, KeyType t) {
  if (t == KeyType::kBool) return v != 0 ? "true" : "false";
  if (t == KeyType::kInt) return std::to_string(static_cast<long long>(v));
  char b[64];
  const auto r = std::to_chars(b, b + sizeof b, v);
  std::string s(b, r.ptr);
  const auto e = s.find('e');
  if (e == std::string::npos) return s;
  std::string x = s.substr(e + 1);
  const bool neg = x[0] == '-';
  if (x[0] == '+' || x[0] == '-') x.erase(0, 1);
  x.erase(0, std::min(x.find_first_not_of('0'), x.size() - 1));
  return s.substr(0, e) + "e" + (neg ? "-" : "") + x;
}

struct KeyDef;
std::string default_text(const KeyDef& d, const Scenario& s0);

#define NUM(key, check, field)                                                           \
  KeyDef {                                                                               \
    {key, KeyType::kReal, {}, allowed_text(check, KeyType::kReal)}, check, {},           \
        [](Scenario& s, double v) { s.field = v; },                                      \
        [](const Scenario& s) { return static_cast<double>(s.field); }, nullptr, nullptr \
  }
#define INT(key, check, field)                                                           \
  KeyDef {                                                                               \
    {key, KeyType::kInt, {}, allowed_text(check, KeyType::kInt)}, check, {},             \
        [](Scenario& s, double v) { s.field = static_cast<decltype(s.field)>(v); },      \
        [](const Scenario& s) { return static_cast<double>(s.field); }, nullptr, nullptr \
  }

/// sim.integrator's allowed words: every integrator's name, in kIntegrators'
/// order (scenario.hpp), so that a new integrator is a value of the key.
std::vector<std::string> integrator_words() {
  std::vector<std::string> w;
  for (Integrator k : kIntegrators) w.push_back(integrator_name(k));
  return w;
}

/// "one of: a, b, c" for a word key's message.
std::string one_of(const std::vector<std::string>& words) {
  std::string s = "one of: ";
  for (std::size_t i = 0; i < words.size(); ++i) s += (i ? ", " : "") + words[i];
  return s;
}

const std::vector<KeyDef>& defs() {
  static const std::vector<KeyDef> d = [] {
    std::vector<KeyDef> v;
    // study.* keys are read by the study layer; they are listed here so that
    // one table validates every key of a file. Their defaults are
    // study_defaults' (Study's members start from them too).
    v.push_back(
        {{"study.runs", KeyType::kInt, std::to_string(study_defaults::kRuns), "an integer >= 1"},
         Check::kAtLeast1,
         {},
         [](Scenario&, double) {},
         [](const Scenario&) { return NAN; },
         nullptr,
         nullptr});
    v.push_back(
        {{"study.seed", KeyType::kInt, std::to_string(study_defaults::kSeed), "an integer >= 0"},
         Check::kNonNegative,
         {},
         [](Scenario&, double) {},
         [](const Scenario&) { return NAN; },
         nullptr,
         nullptr});
    v.push_back({{"study.sampler", KeyType::kWord, study_defaults::kSampler,
                  "one of: random, sobol, lhs, grid"},
                 Check::kAny,
                 {"random", "sobol", "lhs", "grid"},
                 nullptr,
                 nullptr,
                 [](Scenario&, const std::string&) {},
                 [](const Scenario&) { return ""; }});
    v.push_back({{"study.grid_sampler", KeyType::kWord, study_defaults::kGridSampler,
                  "one of: random, sobol, lhs"},
                 Check::kAny,
                 {"random", "sobol", "lhs"},
                 nullptr,
                 nullptr,
                 [](Scenario&, const std::string&) {},
                 [](const Scenario&) { return ""; }});
    v.push_back({{"study.trajectories", KeyType::kInt,
                  std::to_string(study_defaults::kTrajectories), "an integer >= 0"},
                 Check::kNonNegative,
                 {},
                 [](Scenario&, double) {},
                 [](const Scenario&) { return NAN; },
                 nullptr,
                 nullptr});
    v.push_back({{"study.name", KeyType::kWord, study_defaults::kName,
                  "up to 200 letters, digits, '_', '-' and '.', starting with a letter, digit or "
                  "'_', no '..'"},
                 Check::kAny,
                 {},
                 nullptr,
                 nullptr,
                 [](Scenario& s, const std::string& t) { s.name = t; },
                 [](const Scenario& s) { return s.name; }});
    v.push_back(NUM("robot.m", Check::kPositive, robot.m));
    v.push_back(NUM("robot.Ic", Check::kPositive, robot.Ic));
    v.push_back(NUM("robot.Iw", Check::kPositive, robot.Iw));
    v.push_back(NUM("robot.b", Check::kPositive, robot.b));
    v.push_back(NUM("robot.r", Check::kPositive, robot.r));
    v.push_back(NUM("robot.L", Check::kNonNegative, robot.L));
    v.push_back(NUM("contact.eps", Check::kNonNegative, contact.eps));
    v.push_back(NUM("contact.D0", Check::kPositive, contact.D0));
    v.push_back(NUM("contact.G0", Check::kPositive, contact.G0));
    v.push_back(NUM("contact.D", Check::kPositive, D));
    v.push_back(NUM("contact.G", Check::kPositive, G));
    v.push_back(NUM("contact.delta", Check::kPositive, contact.delta));
    // docs/MODEL.md 3b: the friction-limited laws.
    v.push_back(
        {{"contact.model", KeyType::kWord, {}, "one of: linear, tanh, magic"},
         Check::kAny,
         contact_model_names(),
         nullptr,
         nullptr,
         [](Scenario& s, const std::string& t) {
           for (int m = 0; m < static_cast<int>(contact_model_names().size()); ++m)
             if (t == contact_model_names()[static_cast<std::size_t>(m)])
               s.contact.model = static_cast<ContactModel>(m);
         },
         [](const Scenario& s) { return std::string(contact_model_name(s.contact.model)); }});
    v.push_back(NUM("contact.mu", Check::kPositive, contact.mu));
    v.push_back(NUM("contact.C", Check::kMagicShape, contact.C));
    v.push_back(NUM("contact.axle_load", Check::kShare, contact.axle_load));
    v.push_back(NUM("controller.v_star", Check::kPositive, controller.v_star));
    v.push_back(NUM("controller.k2", Check::kPositive, controller.k2));
    v.push_back(NUM("controller.k3", Check::kPositive, controller.k3));
    v.push_back(NUM("controller.delta1", Check::kPositive, controller.delta1));
    v.push_back(NUM("controller.R", Check::kPositive, controller.R));
    v.push_back(NUM("controller.xi", Check::kNonNegative, controller.xi));
    v.push_back(NUM("controller.kv", Check::kNonNegative, controller.kv));
    v.push_back(NUM("controller.vn_max", Check::kPositive, controller.vn_max));
    v.push_back(NUM("controller.omega_max", Check::kPositive, controller.omega_max));
    v.push_back({{"controller.rho_uses_slip", KeyType::kBool, {}, "true or false"},
                 Check::kAny,
                 {},
                 [](Scenario& s, double x) { s.controller.rho_uses_slip = x != 0; },
                 [](const Scenario& s) { return s.controller.rho_uses_slip ? 1.0 : 0.0; },
                 nullptr,
                 nullptr});
    // The registered laws (law.hpp); the allowed list is read when a value
    // is refused, so that a law registered by a test is listed too.
    v.push_back({{"controller.law", KeyType::kWord, {}, "one of the registered laws"},
                 Check::kAny,
                 {},
                 nullptr,
                 nullptr,
                 [](Scenario& s, const std::string& t) { s.controller.law = find_law(t); },
                 [](const Scenario& s) { return std::string(law(s.controller.law).name()); }});
    v.push_back(NUM("controller.k_d", Check::kPositive, controller.k_d));
    v.push_back(NUM("controller.k_alpha", Check::kPositive, controller.k_alpha));
    v.push_back(NUM("controller.k_x", Check::kPositive, controller.k_x));
    v.push_back(NUM("controller.k_y", Check::kPositive, controller.k_y));
    v.push_back(NUM("controller.k_psi", Check::kPositive, controller.k_psi));
    // docs/MODEL.md 6b and 6c.
    v.push_back(NUM("controller.m_hat", Check::kPositive, controller.m_hat));
    v.push_back(NUM("controller.Ic_hat", Check::kPositive, controller.Ic_hat));
    v.push_back(NUM("controller.Iw_hat", Check::kPositive, controller.Iw_hat));
    v.push_back(NUM("controller.rate", Check::kPositive, controller.rate));
    // `inf` is continuous control, the limit f → ∞ (docs/MODEL.md 6c), so that
    // a grid or a choice can hold it beside finite rates.
    v.back().info.allowed = "a finite number > 0, or inf (continuous control)";
    v.push_back(INT("controller.delay", Check::kNonNegative, controller.delay));
    v.push_back({{"path.kind", KeyType::kWord, {}, "one of: rhombus, circle, spline, line"},
                 Check::kAny,
                 {"rhombus", "circle", "spline", "line"},
                 nullptr,
                 nullptr,
                 [](Scenario& s, const std::string& t) {
                   for (PathKind k :
                        {PathKind::kRhombus, PathKind::kCircle, PathKind::kSpline, PathKind::kLine})
                     if (t == path_kind_name(k)) s.path.kind = k;
                 },
                 [](const Scenario& s) { return std::string(path_kind_name(s.path.kind)); }});
    v.push_back(NUM("path.diag1", Check::kPositive, path.diag1));
    v.push_back(NUM("path.diag2", Check::kPositive, path.diag2));
    v.push_back(NUM("path.fillet", Check::kNonNegative, path.fillet));
    v.push_back(NUM("path.radius", Check::kPositive, path.radius));
    v.push_back({{"path.waypoints", KeyType::kWord, {}, "\"x y; x y; ...\" (at least 3 points)"},
                 Check::kAny,
                 {},
                 nullptr,
                 nullptr,
                 [](Scenario& s, const std::string& t) {
                   // Set once per study (a fixed key, in Study::base): parsed
                   // here, never again per run (apply_key checked it).
                   s.path.waypoints = t;
                   s.path.points = t.empty() ? std::vector<std::pair<double, double>>{}
                                             : parse_waypoints(t, "");
                 },
                 [](const Scenario& s) { return s.path.waypoints; }});
    v.push_back(INT("path.spline_points", Check::kAtLeast3, path.spline_points));
    v.push_back(NUM("path.spline_radius", Check::kPositive, path.spline_radius));
    v.push_back(NUM("path.spline_jitter", Check::kUnitInterval, path.spline_jitter));
    v.push_back(NUM("path.kappa_max", Check::kPositive, path.kappa_max));
    for (int k = 0; k < kSearchableWaypoints; ++k)
      v.push_back({{"path.w" + std::to_string(k + 1),
                    KeyType::kReal,
                    {},
                    allowed_text(Check::kPlusMinus1, KeyType::kReal)},
                   Check::kPlusMinus1,
                   {},
                   [k](Scenario& s, double x) { s.path.w[k] = x; },
                   [k](const Scenario& s) { return s.path.w[k]; },
                   nullptr,
                   nullptr});
    v.push_back(NUM("initial.d0", Check::kAny, initial.d0));
    v.push_back(NUM("initial.alpha0", Check::kAny, initial.alpha0));
    v.push_back(NUM("sensor.position_sigma", Check::kNonNegative, sensor.position_sigma));
    v.push_back(NUM("sensor.heading_sigma", Check::kNonNegative, sensor.heading_sigma));
    v.push_back(NUM("sim.t_end", Check::kPositive, sim.t_end));
    v.push_back(NUM("sim.laps", Check::kNonNegative, sim.laps));
    v.push_back({{"sim.integrator", KeyType::kWord, {}, one_of(integrator_words())},
                 Check::kAny,
                 integrator_words(),
                 nullptr,
                 nullptr,
                 [](Scenario& s, const std::string& t) {
                   // t is one of the allowed words (checked before), each an integrator's name.
                   for (Integrator k : kIntegrators)
                     if (t == integrator_name(k)) s.sim.integrator = k;
                 },
                 [](const Scenario& s) { return std::string(integrator_name(s.sim.integrator)); }});
    v.push_back(
        {{"sim.jacobian", KeyType::kWord, {}, "one of: exact, fd"},
         Check::kAny,
         {"exact", "fd"},
         nullptr,
         nullptr,
         [](Scenario& s, const std::string& t) {
           s.sim.jacobian = t == "exact" ? JacobianKind::kExact : JacobianKind::kFiniteDifference;
         },
         [](const Scenario& s) { return std::string(jacobian_kind_name(s.sim.jacobian)); }});
    v.push_back({{"sim.rigid_hold", KeyType::kWord, {}, "one of: exact, integrate"},
                 Check::kAny,
                 {"exact", "integrate"},
                 nullptr,
                 nullptr,
                 [](Scenario& s, const std::string& t) {
                   s.sim.rigid_hold = t == "exact" ? RigidHold::kExact : RigidHold::kIntegrate;
                 },
                 [](const Scenario& s) { return std::string(rigid_hold_name(s.sim.rigid_hold)); }});
    v.push_back({{"sim.error_test", KeyType::kWord, {}, "one of: auto, all, differential"},
                 Check::kAny,
                 {"auto", "all", "differential"},
                 nullptr,
                 nullptr,
                 [](Scenario& s, const std::string& t) {
                   // t is one of the allowed words (checked before), each a setting's name.
                   for (ErrorTest k : {ErrorTest::kAuto, ErrorTest::kAll, ErrorTest::kDifferential})
                     if (t == error_test_name(k)) s.sim.error_test = k;
                 },
                 [](const Scenario& s) { return std::string(error_test_name(s.sim.error_test)); }});
    v.push_back(NUM("sim.rtol", Check::kPositive, sim.rtol));
    v.push_back(NUM("sim.atol", Check::kPositive, sim.atol));
    v.push_back(NUM("sim.output_dt", Check::kPositive, sim.output_dt));
    v.push_back(INT("sim.max_steps", Check::kAtLeast1, sim.max_steps));
    v.push_back(NUM("sim.max_cpu_seconds", Check::kPositive, sim.max_cpu_seconds));
    v.push_back(NUM("sim.ult_fraction", Check::kUnitInterval, sim.ult_fraction));
    v.push_back(NUM("sim.d_limit", Check::kPositive, sim.d_limit));
    v.push_back(NUM("sim.corner_window", Check::kPositive, sim.corner_window));
    v.push_back(NUM("sim.projection_window", Check::kPositive, sim.projection_window));
    // The scenario keys' defaults as text, from a default-constructed
    // Scenario (never a second copy here).
    const Scenario s0{};
    for (KeyDef& d : v)
      if (d.info.name.rfind("study.", 0) != 0) d.info.def = default_text(d, s0);
    return v;
  }();
  return d;
}

std::string default_text(const KeyDef& d, const Scenario& s0) {
  if (d.get_text) return d.get_text(s0);  // "" (path.waypoints): unset
  const double v = d.get_num(s0);
  // NaN: the key has no default value (contact.D/G, controller.vn_max,
  // path.wK); docs/INTERFACE.md says what holds when it is unset.
  return std::isnan(v) ? "" : number_text(v, d.info.type);
}

const KeyDef* find_def(const std::string& name) {
  for (const auto& d : defs())
    if (d.info.name == name) return &d;
  return nullptr;
}

}  // namespace

const char* rigid_hold_name(RigidHold k) {
  return k == RigidHold::kExact ? "exact" : "integrate";
}

const char* error_test_name(ErrorTest k) {
  switch (k) {
    case ErrorTest::kAll:
      return "all";
    case ErrorTest::kDifferential:
      return "differential";
    case ErrorTest::kAuto:
      break;
  }
  return "auto";
}

const char* integrator_name(Integrator i) {
  switch (i) {
    case Integrator::kSundials:
      return "sundials";
    case Integrator::kRos34pw2:
      return "ros34pw2";
    case Integrator::kRodas5p:
      return "rodas5p";
    case Integrator::kRosenbrock:
      break;
  }
  return "rosenbrock";
}

const char* jacobian_kind_name(JacobianKind k) {
  return k == JacobianKind::kExact ? "exact" : "fd";
}

namespace {

const auto& prefix = text::where_prefix;

[[noreturn]] void bad(const std::string& where, const std::string& key, const std::string& text,
                      const std::string& allowed) {
  throw InputError(prefix(where) + "key '" + key + "' = '" + text + "': expected " + allowed);
}

}  // namespace

bool parse_finite_number(const std::string& text, double& out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || errno == ERANGE) return false;
  while (*end == ' ' || *end == '\t') ++end;
  return *end == '\0' && std::isfinite(out);
}

const std::vector<KeyInfo>& study_keys() {
  static const std::vector<KeyInfo> k = [] {
    std::vector<KeyInfo> v;
    for (const auto& d : defs()) v.push_back(d.info);
    return v;
  }();
  return k;
}

const KeyInfo* find_key(const std::string& name) {
  const KeyDef* d = find_def(name);
  return d ? &d->info : nullptr;
}

std::string unknown_key(const std::string& key) {
  // What is allowed: the keys of the key's section, or the sections.
  const auto dot = key.find('.');
  const std::string section = dot == std::string::npos ? "" : key.substr(0, dot);
  std::string names, sections;
  for (const KeyInfo& k : study_keys()) {
    const std::string sec = k.name.substr(0, k.name.find('.'));
    if (sec == section) names += (names.empty() ? "" : ", ") + k.name.substr(dot + 1);
    if (sections.find("[" + sec + "]") == std::string::npos)
      sections += (sections.empty() ? "" : ", ") + ("[" + sec + "]");
  }
  return "unknown key '" + key + "' (" +
         (names.empty() ? "sections: " + sections : "[" + section + "] has: " + names) + ")";
}

namespace {

/// apply_key's parse of a numeric key's text (the checks of the value
/// itself are check_number's).
double key_number_of(const KeyDef& d, const std::string& text, const std::string& where) {
  const KeyInfo& k = d.info;
  if (k.type == KeyType::kBool) {
    if (text == "true" || text == "1" || text == "yes" || text == "on") return 1;
    if (text == "false" || text == "0" || text == "no" || text == "off") return 0;
    bad(where, k.name, text, k.allowed);
  }
  if (k.name == "controller.rate" && (text == "inf" || text == "+inf"))
    return NAN;  // continuous control, as when unset
  double v = 0;
  if (!parse_finite_number(text, v)) bad(where, k.name, text, k.allowed);
  return v;
}

/// The checks of a numeric key's value: finite (NaN only for an unset
/// controller.rate), 0 or 1 for a bool, an integer for an int, the range.
bool number_allowed(const KeyDef& d, double v) {
  const KeyInfo& k = d.info;
  if (std::isnan(v) && k.name == "controller.rate") return true;
  if (!std::isfinite(v)) return false;
  if (k.type == KeyType::kBool) return v == 0 || v == 1;
  if (k.type == KeyType::kInt && (v != std::floor(v) || std::abs(v) > 9.0e15)) return false;
  switch (d.check) {
    case Check::kAny:
      return true;
    case Check::kPositive:
      return v > 0;
    case Check::kNonNegative:
      return v >= 0;
    case Check::kUnitInterval:
      return v >= 0 && v < 1;
    case Check::kAtLeast1:
      return v >= 1;
    case Check::kAtLeast3:
      return v >= 3;
    case Check::kPlusMinus1:
      return v >= -1 && v <= 1;
    case Check::kMagicShape:
      return v > 1 && v <= 2;
    case Check::kShare:
      return v > 0 && v <= 1;
  }
  return false;
}

const KeyDef& def_of(KeyHandle h) {
  if (h.id < 0 || static_cast<std::size_t>(h.id) >= defs().size())
    throw std::logic_error("a key handle of no key (" + std::to_string(h.id) + ")");
  return defs()[static_cast<std::size_t>(h.id)];
}

}  // namespace

KeyHandle key_handle(const std::string& name) {
  const KeyDef* d = find_def(name);
  return KeyHandle{d ? static_cast<int>(d - defs().data()) : -1};
}

double key_number(KeyHandle h, const std::string& text, const std::string& where) {
  const KeyDef& d = def_of(h);
  const double v = key_number_of(d, text, where);
  if (!number_allowed(d, v)) bad(where, d.info.name, text, d.info.allowed);
  return v;
}

namespace {

/// Stores a checked number (contact.D and G mark the stiffness physical).
void store_number(Scenario& sc, KeyHandle h, double v) {
  const KeyDef& d = def_of(h);
  if (!d.set_num) throw std::logic_error("a number for the word key '" + d.info.name + "'");
  static const KeyHandle kD = key_handle("contact.D"), kG = key_handle("contact.G");
  if (h.id == kD.id || h.id == kG.id) sc.physical_stiffness = true;
  d.set_num(sc, v);
}

}  // namespace

void set_key_number(Scenario& sc, KeyHandle h, double v, const std::string& where) {
  const KeyDef& d = def_of(h);
  if (!number_allowed(d, v)) bad(where, d.info.name, text::exact(v), d.info.allowed);
  store_number(sc, h, v);
}

void set_key_word(Scenario& sc, KeyHandle h, const std::string& word) {
  const KeyDef& d = def_of(h);
  if (!d.set_text) throw std::logic_error("set_key_word: '" + d.info.name + "' is a numeric key");
  d.set_text(sc, word);
}

void apply_key(Scenario& sc, const std::string& key, const std::string& text,
               const std::string& where) {
  const KeyDef* d = find_def(key);
  if (!d) throw InputError(prefix(where) + unknown_key(key));
  const KeyInfo& k = d->info;
  if (k.type == KeyType::kWord) {
    if (!d->words.empty()) {
      bool ok = false;
      for (const auto& w : d->words) ok = ok || w == text;
      if (!ok) bad(where, key, text, k.allowed);
    } else if (key == "study.name") {
      // It names the default output file <name>.h5: no path, no hidden file,
      // nothing a shell or a file system treats specially.
      bool ok = !text.empty() && text.size() <= 200 &&
                (std::isalnum(static_cast<unsigned char>(text[0])) || text[0] == '_');
      for (char c : text)
        ok =
            ok && (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.');
      ok = ok && text.find("..") == std::string::npos;
      if (!ok) bad(where, key, text, k.allowed);
    } else if (key == "controller.law") {
      if (find_law(text) < 0) bad(where, key, text, "one of: " + law_list());
    } else if (key == "path.waypoints") {
      if (text.size() > kMaxWaypointsChars)
        throw InputError(prefix(where) + "key 'path.waypoints' = '" + text.substr(0, 60) +
                         "...' (" + std::to_string(text.size()) +
                         " characters): expected at most " + std::to_string(kMaxWaypointsChars) +
                         " characters, the /runs field's width (use fewer points or digits)");
      parse_waypoints(text, where);
    }
    d->set_text(sc, text);
    return;
  }
  // The text's number, checked in the user's words (the message quotes the
  // text as written), then stored.
  const KeyHandle h{static_cast<int>(d - defs().data())};
  store_number(sc, h, key_number(h, text, where));
}

void finalize_scenario(Scenario& sc, const std::string& where) {
  if (sc.physical_stiffness) {
    if (!(sc.D > 0) || !(sc.G > 0))
      throw InputError(prefix(where) +
                       "keys 'contact.D' and 'contact.G' must be given together (physical "
                       "stiffness, N)");
    // Assumption 2: ε = min(1/D, 1/G), D0 = εD, G0 = εG.
    sc.contact.eps = std::min(1.0 / sc.D, 1.0 / sc.G);
    sc.contact.D0 = sc.contact.eps * sc.D;
    sc.contact.G0 = sc.contact.eps * sc.G;
  }
  // docs/MODEL.md 3b: a friction-limited contact has no rigid limit in this
  // model (it is a stick–slip complementarity problem).
  if (contact_law(sc.contact.model).saturates() && sc.contact.eps == 0)
    throw InputError(prefix(where) + "key 'contact.model' = '" +
                     contact_model_name(sc.contact.model) +
                     "' with contact.eps = 0: a friction-limited contact needs a finite stiffness "
                     "(eps > 0, or contact.D and contact.G); the rigid limit is stick-slip, not "
                     "this model");
  // docs/MODEL.md 6c: noise and delay act on samples; continuous white noise
  // is not an ODE.
  if (!sc.controller.sampled()) {
    const char* key = sc.sensor.position_sigma > 0  ? "sensor.position_sigma"
                      : sc.sensor.heading_sigma > 0 ? "sensor.heading_sigma"
                      : sc.controller.delay > 0     ? "controller.delay"
                                                    : nullptr;
    if (key)
      throw InputError(prefix(where) + "key '" + key + "' = '" + scenario_text(sc, key) +
                       "' without controller.rate: sensor noise and delay need sampled-data "
                       "control (set controller.rate, Hz)");
  }
  // A sample period longer than the run is allowed (one sample, at t = 0);
  // more samples than output points is the user's choice. The count is
  // bounded like the output grid's.
  if (sc.controller.sampled() && sc.sim.laps == 0 &&
      !(sc.sim.t_end * sc.controller.rate <= SimSpec::kMaxSamples * 10)) {
    std::ostringstream os;
    os << prefix(where) << "keys 'sim.t_end' = '" << sc.sim.t_end << "' and 'controller.rate' = '"
       << sc.controller.rate << "': " << sc.sim.t_end * sc.controller.rate
       << " control samples; at most 1e7 allowed";
    throw InputError(os.str());
  }
  if (sc.sim.laps == 0 && !(sc.sim.t_end / sc.sim.output_dt <= SimSpec::kMaxSamples)) {
    std::ostringstream os;
    os << prefix(where) << "keys 'sim.t_end' = '" << sc.sim.t_end << "' and 'sim.output_dt' = '"
       << sc.sim.output_dt << "': " << sc.sim.t_end / sc.sim.output_dt
       << " output samples; at most " << SimSpec::kMaxSamples << " allowed";
    throw InputError(os.str());
  }
  if (sc.path.kind == PathKind::kLine && sc.sim.laps > 0)
    throw InputError(prefix(where) + "key 'sim.laps' = '" + std::to_string(sc.sim.laps) +
                     "': laps are not defined for path.kind = line");
  if (sc.path.kind == PathKind::kRhombus) {
    try {
      (void)Path::rhombus(sc.path.diag1, sc.path.diag2, sc.path.fillet);
    } catch (const std::invalid_argument&) {
      std::ostringstream os;
      os << sc.path.fillet;
      throw InputError(prefix(where) + "key 'path.fillet' = '" + os.str() +
                       "': too large for the rhombus sides (tangent points must fit on each side)");
    }
  }
}

double scenario_number(const Scenario& sc, KeyHandle h) {
  if (!h.valid()) return NAN;
  const KeyDef& d = def_of(h);
  if (!d.get_num) return NAN;
  static const KeyHandle kD = key_handle("contact.D"), kG = key_handle("contact.G"),
                         kVn = key_handle("controller.vn_max");
  if (h.id == kVn.id) return sc.controller.vn_limit();
  if ((h.id == kD.id || h.id == kG.id) && !sc.physical_stiffness)
    return h.id == kD.id ? (sc.contact.eps > 0 ? sc.contact.D0 / sc.contact.eps : INFINITY)
                         : (sc.contact.eps > 0 ? sc.contact.G0 / sc.contact.eps : INFINITY);
  return d.get_num(sc);
}

std::string scenario_text(const Scenario& sc, KeyHandle h) {
  if (!h.valid()) return "";
  const KeyDef& d = def_of(h);
  if (d.get_text) return d.get_text(sc);
  std::ostringstream os;
  os.precision(17);
  os << scenario_number(sc, h);
  return os.str();
}

double scenario_number(const Scenario& sc, const std::string& key) {
  return scenario_number(sc, key_handle(key));
}

std::string scenario_text(const Scenario& sc, const std::string& key) {
  return scenario_text(sc, key_handle(key));
}

std::vector<std::pair<double, double>> parse_waypoints(const std::string& text,
                                                       const std::string& where) {
  std::vector<std::pair<double, double>> pts;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ';')) {
    std::istringstream is(item);
    double x, y;
    std::string extra;
    if (item.find_first_not_of(" \t") == std::string::npos) continue;
    if (!(is >> x >> y) || (is >> extra) || !std::isfinite(x) || !std::isfinite(y))
      bad(where, "path.waypoints", text, "\"x y; x y; ...\" (at least 3 points)");
    pts.emplace_back(x, y);
  }
  if (pts.size() < 3) bad(where, "path.waypoints", text, "\"x y; x y; ...\" (at least 3 points)");
  return pts;
}

}  // namespace slipbench
