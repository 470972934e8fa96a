#include "slipbench/report/report.hpp"

#include <algorithm>
#include <boost/math/special_functions/beta.hpp>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <ostream>
#include <set>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "io/row_schema_internal.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/sampling.hpp"
#include "slipbench/study/scenario.hpp"
#include "slipbench/study/study_file.hpp"
#include "stats/paired_stats.hpp"
#include "util/text.hpp"

namespace slipbench {

namespace {

using text::json_str;

constexpr std::size_t kWorst = 3;
constexpr int kMaxDistinct = 8;  // more distinct numbers than this: four bins
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const std::string kEpsDecade = "eps decade", kVstarBin = "v_star bin";

// ---------- formatting

// x with `digits` significant digits, "-" for NaN.
std::string gN(double x, int digits) {
  if (std::isnan(x)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.*g", digits, x);
  return b;
}
std::string g4(double x) {
  return gN(x, 4);
}

// Shortest text that reads back to the same double.
std::string shortest(double x) {
  char b[32];
  const auto r = std::to_chars(b, b + sizeof b, x);
  return std::string(b, r.ptr);
}

std::string json_num(double x) {
  return std::isfinite(x) ? shortest(x) : "null";
}

std::string pad(const std::string& s, std::size_t w) {
  return s.size() >= w ? s : s + std::string(w - s.size(), ' ');
}

// ---------- stratum keys

// One value of a stratum key. Ordered by number (NaN last), then label, so
// that decades and bins sort numerically and texts alphabetically.
struct Cell {
  double num;
  std::string label;
};
bool cell_less(const Cell& a, const Cell& b) {
  const bool an = std::isnan(a.num), bn = std::isnan(b.num);
  if (an != bn) return bn;
  if (!an && a.num != b.num) return a.num < b.num;
  return a.label < b.label;
}

enum class Mode { kText, kDecade, kBins, kAuto };

struct KeyColumn {
  std::string name;  // as given
  int field = -1;
  Mode mode = Mode::kAuto;
  std::vector<double> num;  // per run (numeric fields)
  std::vector<int> text;    // per run: id into texts (text fields)
  std::vector<std::string> texts;
  std::unordered_map<std::string, int> text_ids;
  // Filled by classify(): the key's cells in sorted order and each run's cell.
  std::vector<Cell> cells;
  std::vector<int> cell_of_run;
};

// ⌊log10 x⌋ for x > 0, exact at the decimal boundaries: 10^e is taken as
// the double nearest the literal "1eE" (what a user writes), which log10
// alone may misplace by one.
int decade_of(double x) {
  static const std::vector<double> pow10 = [] {
    std::vector<double> t;
    for (int e = -323; e <= 308; ++e)
      t.push_back(std::strtod(("1e" + std::to_string(e)).c_str(), nullptr));
    return t;
  }();
  auto p = [&](int e) { return pow10[static_cast<std::size_t>(e + 323)]; };
  int d = std::clamp(static_cast<int>(std::floor(std::log10(x))), -323, 308);
  if (d < 308 && x >= p(d + 1)) ++d;
  if (d > -323 && x < p(d)) --d;
  return d;
}

std::string decade_label(int d) {
  char b[16];
  std::snprintf(b, sizeof b, "1e%+03d", d);
  return b;
}

/// The label of a key's NaN value: what "unset" means for the keys of
/// docs/MODEL.md 6b, 6c (continuous control, the robot's own inertia).
std::string nan_label(const std::string& key) {
  if (key == "controller.rate") return "continuous";
  if (key == "controller.m_hat" || key == "controller.Ic_hat" || key == "controller.Iw_hat")
    return "exact";
  return "NaN";
}

std::string bin_label(double a, double b, bool last) {
  return "[" + g4(a) + ", " + g4(b) + (last ? "]" : ")");
}

// Assigns every run of `k` its cell and sorts the cells.
void classify(KeyColumn& k) {
  std::vector<Cell> cells;
  std::vector<int> of_run;
  const std::size_t n = k.mode == Mode::kText ? k.text.size() : k.num.size();
  of_run.resize(n);
  // A cell created on first use; `slot` holds its id.
  auto intern = [&](int& slot, Cell c) {
    if (slot < 0) {
      slot = static_cast<int>(cells.size());
      cells.push_back(std::move(c));
    }
    return slot;
  };
  int nan_cell = -1;
  auto nan_id = [&] { return intern(nan_cell, {kNaN, nan_label(k.name)}); };

  Mode mode = k.mode;
  std::set<double> distinct;
  if (mode == Mode::kAuto) {
    for (const double v : k.num) {
      if (!std::isnan(v)) distinct.insert(v);
      if (distinct.size() > kMaxDistinct) break;
    }
    mode = distinct.size() > kMaxDistinct ? Mode::kBins : Mode::kAuto;
  }

  if (mode == Mode::kText) {
    for (const std::string& t : k.texts) cells.push_back({0.0, t});
    for (std::size_t i = 0; i < n; ++i) of_run[i] = k.text[i];
  } else if (mode == Mode::kDecade) {
    std::map<int, int> by_decade;
    int rigid = -1, negative = -1;
    for (std::size_t i = 0; i < n; ++i) {
      const double v = k.num[i];
      if (std::isnan(v)) {
        of_run[i] = nan_id();
      } else if (v == 0) {
        of_run[i] = intern(rigid, {-HUGE_VAL, "rigid"});
      } else if (v < 0) {  // not a valid study value; shown rather than hidden
        of_run[i] = intern(negative, {-HUGE_VAL, "negative"});
      } else {
        const int d = decade_of(v);
        auto [it, fresh] = by_decade.try_emplace(d, static_cast<int>(cells.size()));
        if (fresh) cells.push_back({static_cast<double>(d), decade_label(d)});
        of_run[i] = it->second;
      }
    }
  } else if (mode == Mode::kBins) {
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    for (const double v : k.num)
      if (!std::isnan(v)) lo = std::min(lo, v), hi = std::max(hi, v);
    const double w = (hi - lo) / 4;
    // One cell when all values are equal: four bins of zero width say nothing.
    const int nbins = lo < hi ? 4 : (lo == hi ? 1 : 0);
    for (int b = 0; b < nbins; ++b) {
      const double a = lo + b * w, e = b == nbins - 1 ? hi : lo + (b + 1) * w;
      cells.push_back({a, bin_label(a, e, b == nbins - 1)});
    }
    for (std::size_t i = 0; i < n; ++i) {
      const double v = k.num[i];
      if (std::isnan(v)) {
        of_run[i] = nan_id();
        continue;
      }
      // The largest bin whose lower edge is ≤ v, edges computed as labelled.
      int b = nbins - 1;
      while (b > 0 && v < cells[b].num) --b;
      of_run[i] = b;
    }
  } else {  // a few distinct numbers: one cell each
    std::map<double, int> id;
    for (const double v : distinct) {
      id[v] = static_cast<int>(cells.size());
      cells.push_back({v, shortest(v)});
    }
    for (std::size_t i = 0; i < n; ++i)
      of_run[i] = std::isnan(k.num[i]) ? nan_id() : id.at(k.num[i]);
  }

  std::vector<int> order(cells.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return cell_less(cells[a], cells[b]); });
  std::vector<int> rank(cells.size());
  k.cells.clear();
  for (std::size_t r = 0; r < order.size(); ++r) {
    rank[order[r]] = static_cast<int>(r);
    k.cells.push_back(cells[order[r]]);
  }
  k.cell_of_run.resize(n);
  for (std::size_t i = 0; i < n; ++i) k.cell_of_run[i] = rank[of_run[i]];
}

// A short list of valid names for the error message: the fields of the
// section the name was meant for, or the sections and the metric fields.
std::string valid_names_hint(const RowSchema& s, const std::string& name) {
  const auto dot = name.find('.');
  std::string section_list, metrics, same_section;
  std::set<std::string> sections;
  for (const RowField& f : s.fields()) {
    const auto d = f.name.find('.');
    if (d == std::string::npos) {
      metrics += (metrics.empty() ? "" : ", ") + f.name;
    } else {
      sections.insert(f.name.substr(0, d));
      if (dot != std::string::npos && f.name.compare(0, d + 1, name, 0, dot + 1) == 0)
        same_section += (same_section.empty() ? "" : ", ") + f.name;
    }
  }
  const std::string special = "'" + kEpsDecade + "', '" + kVstarBin + "'";
  if (!same_section.empty()) return "fields of that section: " + same_section + "; or " + special;
  for (const std::string& sec : sections)
    section_list += (section_list.empty() ? "" : ", ") + sec + ".*";
  return "valid: " + special + ", a study key (" + section_list + ") or a metric (" + metrics + ")";
}

KeyColumn resolve_key(const RowSchema& s, std::string name) {
  // "a, b" splits leave blanks around names.
  const auto b = name.find_first_not_of(" \t"), e = name.find_last_not_of(" \t");
  name = b == std::string::npos ? "" : name.substr(b, e - b + 1);
  KeyColumn k;
  k.name = name;
  std::string field = name;
  if (name == kEpsDecade || name == "contact.eps") {
    field = "contact.eps";
    k.mode = Mode::kDecade;
  } else if (name == kVstarBin || name == "controller.v_star") {
    field = "controller.v_star";
    k.mode = Mode::kBins;
  }
  k.field = s.find(field);
  if (k.field < 0) {
    if (field != name)
      throw InputError("report: the results file has no field '" + field + "' for --by '" + name +
                       "'");
    throw InputError("report --by: unknown field '" + name + "'; " + valid_names_hint(s, name));
  }
  if (s.fields()[k.field].kind == RowField::Kind::kStr) {
    if (k.mode != Mode::kAuto)
      throw InputError("report: field '" + field + "' is text, a number was expected");
    k.mode = Mode::kText;
  }
  return k;
}

// Appends one row's value of the key to its column.
void add_value(KeyColumn& k, const RowSchema& s, const unsigned char* row) {
  if (k.mode == Mode::kText) {
    const std::string t = s.text(row, k.field);
    auto [ti, tf] = k.text_ids.try_emplace(t, static_cast<int>(k.texts.size()));
    if (tf) k.texts.push_back(t);
    k.text.push_back(ti->second);
  } else {
    k.num.push_back(s.number(row, k.field));
  }
}

// ---------- per-stratum figures

struct Run {
  long index;
  int outcome;  // id into the outcome table
  bool ok, a1;
  double bound_ratio, d_ult, envelope_ratio;
};

struct Stratum {
  std::vector<int> cells;  // per key
  long runs = 0, ok = 0, inside = 0, a1 = 0;
  long env_kept = 0;           // ok runs with envelope_ratio <= 1 (the compact text only)
  std::vector<long> outcomes;  // per outcome id
  std::vector<double> br, d_ult;
  std::vector<RunRank> worst;  // the kWorst worst so far, worst first
};

struct Figures {
  ClopperPearson ci;
  double inside_frac, p50, p95, p99, max, d_ult_p95, a1_frac;
};

Figures figures(const Stratum& s) {
  Figures f{};
  const double ok = static_cast<double>(s.ok);
  f.ci = clopper_pearson(s.inside, s.ok);
  f.inside_frac = s.ok ? s.inside / ok : kNaN;
  f.p50 = quantile(s.br, 0.50);
  f.p95 = quantile(s.br, 0.95);
  f.p99 = quantile(s.br, 0.99);
  f.max = quantile(s.br, 1.0);
  f.d_ult_p95 = quantile(s.d_ult, 0.95);
  f.a1_frac = s.ok ? s.a1 / ok : kNaN;
  return f;
}

void keep_worst(std::vector<RunRank>& w, const RunRank& r) {
  const auto at = std::upper_bound(w.begin(), w.end(), r, ranks_worse);
  if (static_cast<std::size_t>(at - w.begin()) >= kWorst) return;
  w.insert(at, r);
  if (w.size() > kWorst) w.pop_back();
}

/// The headline's path classes, from the path's own curvature class (the
/// /runs field path_smoothness, which Path::smoothness decides): κ
/// continuous (circles, lines, the periodic C² splines) enters the
/// headline; κ jumps (a filleted rhombus is C¹ only: ω_c jumps at every
/// tangent point and the velocity loop lags behind it, where every genuine
/// counter-example of docs/RESULTS.md lives) are counted apart; a sharp
/// corner breaks the law's hypotheses (p = V) and is left out.
enum class PathClass { kSmooth, kFilleted, kSharp };
PathClass path_class(Smoothness s) {
  switch (s) {
    case Smoothness::kSmooth:
      return PathClass::kSmooth;
    case Smoothness::kKappaJumps:
      return PathClass::kFilleted;
    case Smoothness::kSharp:
      return PathClass::kSharp;
  }
  return PathClass::kSharp;
}
/// Files written before path_smoothness (format 3 and older) knew only the
/// four built-in kinds, whose classes these are; an unknown kind in such a
/// file is left out of both counts, never guessed into the headline.
PathClass legacy_path_class(const std::string& kind, double fillet) {
  if (kind == "rhombus") return fillet > 0 ? PathClass::kFilleted : PathClass::kSharp;
  if (kind == "circle" || kind == "spline" || kind == "line") return PathClass::kSmooth;
  return PathClass::kSharp;
}

struct Report {
  std::vector<std::string> by;
  std::vector<KeyColumn> keys;
  std::vector<std::string> outcome_names;  // in display order
  std::vector<long> outcome_totals;        // per display position
  std::vector<int> outcome_pos;            // outcome id → display position
  long total = 0;
  long head_k = 0, head_n = 0;  // the headline (smooth paths): inside / tested
  long other_laws = 0;          // runs of laws for which Lemma 1 is no theorem (left out)
  // Runs outside Lemma 1's own setting for another reason (docs/MODEL.md 6c):
  // a friction-limited contact, a controller model unlike the robot, or
  // sampled-data control; a run may count under several.
  long friction_limited = 0, model_mismatch = 0, sampled = 0, left_out = 0;
  long fillet_k = 0, fillet_n = 0;  // the same on filleted rhombi
  // Lemma 1's envelope (envelope_ratio <= 1) on the same runs, and the runs
  // outside the ball whose envelope transient at the ultimate window's start
  // is above 1 % of the ball (unconverged: bound_ratio may not be ultimate).
  long head_env = 0, fillet_env = 0, unconverged = 0;
  bool has_transient = false;
  std::vector<Stratum> strata;  // sorted
};

Report build(const ResultsReader& in, const ReportOptions& opt) {
  const RowSchema& s = in.schema();
  auto need = [&](const std::string& name) {
    const int f = s.find(name);
    if (f < 0) throw InputError("report: the results file has no /runs field '" + name + "'");
    return f;
  };
  const int f_index = need("index"), f_outcome = need("outcome"), f_br = need("bound_ratio"),
            f_dult = need("d_ult"), f_a1 = need("assumption1_held"), f_kind = need("path.kind"),
            f_fillet = need("path.fillet"), f_env = need("envelope_ratio");
  const int f_smooth = in.has_field("path_smoothness") ? s.find("path_smoothness") : -1;
  const int f_tr = in.has_field("transient_ratio") ? s.find("transient_ratio") : -1;

  Report rep;
  rep.has_transient = f_tr >= 0;
  // Lemma 1 is a theorem for the paper's law only (docs/MODEL.md 5b): other laws'
  // runs are measured against the same ball by report --compare, not counted
  // in the headline. Files before format 4 hold the paper's law only.
  const int f_law = in.has_field("controller.law") ? s.find("controller.law") : -1;
  // Lemma 1's own setting (docs/MODEL.md 6c) also needs the linear contact
  // law, the exact model and continuous noise-free control; files before
  // 0.5 hold only such runs.
  auto field = [&](const char* name) { return in.has_field(name) ? s.find(name) : -1; };
  const int f_model = field("contact.model"), f_rate = field("controller.rate");
  const int f_hat[3] = {field("controller.m_hat"), field("controller.Ic_hat"),
                        field("controller.Iw_hat")};
  const int f_true[3] = {field("robot.m"), field("robot.Ic"), field("robot.Iw")};
  rep.by = opt.by;
  rep.by.erase(std::remove_if(rep.by.begin(), rep.by.end(),
                              [](const std::string& b) {
                                return b.find_first_not_of(" \t") == std::string::npos;
                              }),
               rep.by.end());
  if (rep.by.empty()) rep.by = {"path.kind", kEpsDecade, kVstarBin};
  for (std::string& b : rep.by) {
    rep.keys.push_back(resolve_key(s, b));
    b = rep.keys.back().name;
  }

  std::vector<std::string> outcome_of_id;
  std::unordered_map<std::string, int> outcome_id;
  std::vector<Run> runs;
  const long n = in.rows();
  // n comes from the file: reserve no more than a million up front.
  runs.reserve(static_cast<std::size_t>(std::min<long>(n, 1L << 20)));
  in.for_each_row([&](const unsigned char* row, long) {
    const std::string out = s.text(row, f_outcome);
    auto [it, fresh] = outcome_id.try_emplace(out, static_cast<int>(outcome_of_id.size()));
    if (fresh) outcome_of_id.push_back(out);
    Run run{static_cast<long>(s.number(row, f_index)),
            it->second,
            out == "ok",
            s.number(row, f_a1) != 0,
            s.number(row, f_br),
            s.number(row, f_dult),
            s.number(row, f_env)};
    runs.push_back(run);
    const bool paper_law = f_law < 0 || find_law(s.text(row, f_law)) == kPena2014;
    const bool linear = f_model < 0 || s.text(row, f_model) == "linear";
    bool exact = true;
    for (int h = 0; h < 3; ++h)
      if (f_hat[h] >= 0 && f_true[h] >= 0) {
        const double hat = s.number(row, f_hat[h]);
        exact = exact && (std::isnan(hat) || hat == s.number(row, f_true[h]));
      }
    const bool continuous = f_rate < 0 || std::isnan(s.number(row, f_rate));
    const bool theorem = paper_law && linear && exact && continuous;
    rep.other_laws += !paper_law;
    rep.friction_limited += !linear;
    rep.model_mismatch += !exact;
    rep.sampled += !continuous;
    rep.left_out += !theorem;
    if (run.ok && run.a1 && theorem) {
      const PathClass pc = f_smooth >= 0
                               ? path_class(smoothness_from_name(s.text(row, f_smooth)))
                               : legacy_path_class(s.text(row, f_kind), s.number(row, f_fillet));
      const bool env = s.number(row, f_env) <= 1;
      if (pc == PathClass::kSmooth) {
        ++rep.head_n;
        if (run.bound_ratio <= 1) ++rep.head_k;
        rep.head_env += env;
      } else if (pc == PathClass::kFilleted) {
        ++rep.fillet_n;
        if (run.bound_ratio <= 1) ++rep.fillet_k;
        rep.fillet_env += env;
      }
      if (pc != PathClass::kSharp && !(run.bound_ratio <= 1) && f_tr >= 0 &&
          s.number(row, f_tr) > 0.01)
        ++rep.unconverged;
    }
    for (KeyColumn& k : rep.keys) add_value(k, s, row);
  });
  rep.total = static_cast<long>(runs.size());

  // Outcomes in the simulator's order (ResultsReader::read refuses a row
  // whose outcome is not one of them).
  std::vector<int> ids(outcome_of_id.size());
  for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = static_cast<int>(i);
  const std::vector<std::string>& known = outcome_names();
  auto known_pos = [&](int id) {
    const auto p = std::find(known.begin(), known.end(), outcome_of_id[id]);
    return static_cast<long>(p - known.begin());
  };
  std::sort(ids.begin(), ids.end(), [&](int a, int b) { return known_pos(a) < known_pos(b); });
  rep.outcome_pos.resize(ids.size());
  for (std::size_t p = 0; p < ids.size(); ++p) {
    rep.outcome_pos[ids[p]] = static_cast<int>(p);
    rep.outcome_names.push_back(outcome_of_id[ids[p]]);
  }
  rep.outcome_totals.assign(ids.size(), 0);

  for (KeyColumn& k : rep.keys) classify(k);
  std::map<std::vector<int>, Stratum> strata;  // ordered by the sorted cells
  std::vector<int> cells(rep.keys.size());
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const Run& r = runs[i];
    for (std::size_t j = 0; j < rep.keys.size(); ++j) cells[j] = rep.keys[j].cell_of_run[i];
    Stratum& st = strata[cells];
    if (st.outcomes.empty()) st.cells = cells, st.outcomes.assign(ids.size(), 0);
    const int pos = rep.outcome_pos[r.outcome];
    ++st.runs;
    ++st.outcomes[pos];
    ++rep.outcome_totals[pos];
    if (r.ok) {
      ++st.ok;
      if (r.bound_ratio <= 1) ++st.inside;  // NaN: not inside
      if (r.envelope_ratio <= 1) ++st.env_kept;
      if (r.a1) ++st.a1;
      if (!std::isnan(r.bound_ratio)) st.br.push_back(r.bound_ratio);
      if (!std::isnan(r.d_ult)) st.d_ult.push_back(r.d_ult);
    }
    keep_worst(st.worst, {r.index, r.ok, r.bound_ratio});
  }
  for (auto& [c, st] : strata) rep.strata.push_back(std::move(st));
  return rep;
}

std::string outcome_list(const std::vector<std::string>& names, const std::vector<long>& counts) {
  std::string o;
  for (std::size_t i = 0; i < names.size(); ++i)
    if (counts[i]) o += (o.empty() ? "" : ", ") + names[i] + " " + std::to_string(counts[i]);
  return o.empty() ? "none" : o;
}

std::string worst_list(const std::vector<RunRank>& w, const char* sep) {
  std::string o;
  for (const RunRank& r : w) o += (o.empty() ? "" : sep) + std::to_string(r.index);
  return o;
}

std::string share(long k, long n) {
  std::string h = std::to_string(k) + " of " + std::to_string(n) + " runs";
  if (n == 0) return h;
  const ClopperPearson ci = clopper_pearson(k, n);
  const double p = 100.0 * static_cast<double>(k) / static_cast<double>(n);
  return h + " (" + g4(p) + "%, 95% CI [" + g4(100 * ci.lo) + "%, " + g4(100 * ci.hi) + "%])";
}

// ---------- text

constexpr std::size_t kWidth = 100;        // columns the text is made to fit (but --full's table)
constexpr std::size_t kTopPerRanking = 4;  // compact table: strata taken from each ranking
constexpr std::size_t kMinKeyWidth = 5;    // compact table: key columns are not cut below this
constexpr std::size_t kWorstRoom = 2 + 6;  // compact table: room kept for one 6-digit worst run
const std::string kFilePlaceholder = "RESULTS.h5";

// `s` cut to at most `w` bytes, ending in ".." when cut; never inside a
// UTF-8 character (a label from the file may hold any text).
std::string cut(const std::string& s, std::size_t w) {
  if (s.size() <= w) return s;
  if (w < 3) return s.substr(0, w);
  std::size_t n = w - 2;
  while (n > 0 && (static_cast<unsigned char>(s[n]) & 0xC0) == 0x80) --n;
  return s.substr(0, n) + "..";
}

// Writes `text` (lines separated by '\n') with every line broken at spaces
// (after a "; " if there is one late enough) into pieces of at most kWidth
// columns, each continuation indented two more than its line: numbers from
// a large study or a long preface must not push the text past a terminal's
// width. A word wider than that is cut.
void put_wrapped(std::ostream& os, const std::string& text) {
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t nl = text.find('\n', start);
    if (nl == std::string::npos) nl = text.size();
    std::string line = text.substr(start, nl - start);
    const std::size_t lead = line.find_first_not_of(' ');
    const std::string indent = std::string(lead == std::string::npos ? 0 : lead, ' ') + "  ";
    for (;;) {
      if (line.size() <= kWidth) {
        os << line << "\n";
        break;
      }
      // After a clause ("; ") if one ends in the line's second half, so
      // that a number stays with its words; otherwise at the last space.
      const std::size_t clause = line.rfind("; ", kWidth - 1);
      const std::size_t brk = clause != std::string::npos && clause >= kWidth / 2
                                  ? clause + 1
                                  : line.rfind(' ', kWidth);
      const std::size_t next = brk == std::string::npos ? brk : line.find_first_not_of(' ', brk);
      if (brk == std::string::npos || brk < indent.size() || next == std::string::npos) {
        os << cut(line, kWidth) << "\n";
        break;
      }
      std::string piece = line.substr(0, brk);
      piece.erase(piece.find_last_not_of(' ') + 1);
      os << piece << "\n";
      line = indent + line.substr(next);
    }
    start = nl + 1;
  }
}

// The line make(file), or make(kFilePlaceholder) when the file's name is
// unknown or too long for one line: a command the user copies must not wrap.
template <class Make>
std::string with_file(const std::string& file, Make make) {
  if (!file.empty()) {
    std::string l = make(file);
    if (l.size() <= kWidth) return l;
  }
  return make(kFilePlaceholder);
}

std::string headline(const Report& rep) {
  std::string h =
      "Lemma 1 holds in " + share(rep.head_k, rep.head_n) +
      " on smooth paths\n  (circle, spline, line) with Assumption 1 held and outcome ok";
  if (rep.head_n == 0) h += " (no such runs)";
  if (rep.fillet_n > 0)
    h += "\n  and in " + share(rep.fillet_k, rep.fillet_n) +
         " on filleted rhombi\n  (curvature jumps at the tangent points)";
  if (rep.left_out > 0 && rep.left_out == rep.other_laws) {
    h += "\n  (runs of controller.law = pena2014 only, whose theorem it is;\n  the " +
         std::to_string(rep.other_laws) + " runs of other laws: report --compare controller.law)";
  } else if (rep.left_out > 0) {
    // docs/MODEL.md 6c: the lemma's own setting only; say what is left out.
    std::string why;
    auto add = [&](long n, const char* what) {
      if (n > 0) why += (why.empty() ? "" : ", ") + std::to_string(n) + " " + what;
    };
    add(rep.other_laws, "of other laws");
    add(rep.friction_limited, "with friction-limited contact");
    add(rep.model_mismatch, "with a controller model unlike the robot");
    add(rep.sampled, "with sampled-data control");
    h += "\n  (Lemma 1's own setting only: pena2014, linear contact, exact model,\n  continuous "
         "noise-free control; " +
         std::to_string(rep.left_out) + " runs left out:\n  " + why +
         "; report --compare shows them)";
  }
  return h;
}

// The lines above the strata, the same with and without --full.
void write_head(std::ostream& os, const Report& rep, const ResultsMeta& meta,
                const std::vector<std::string>& preface) {
  for (const std::string& l : preface) put_wrapped(os, l);
  put_wrapped(os, headline(rep));
  std::string counts = std::to_string(rep.total) + " runs";
  if (meta.runs_planned > 0 || !meta.shard.empty()) {
    counts += " (" + std::to_string(meta.runs_planned) + " planned";
    if (!meta.shard.empty()) counts += ", shard " + meta.shard;
    counts += std::string(meta.complete ? "" : ", incomplete") + ")";
  }
  put_wrapped(os, counts + ": " + outcome_list(rep.outcome_names, rep.outcome_totals));
  // The ball is the limit; the envelope is Lemma 1's statement at every t.
  if (rep.head_n + rep.fillet_n > 0) {
    std::string env = "Lemma 1's envelope (envelope_ratio <= 1) is kept in " +
                      share(rep.head_env, rep.head_n) + "\n  on smooth paths";
    if (rep.fillet_n > 0)
      env += ", and in " + share(rep.fillet_env, rep.fillet_n) + " on filleted rhombi";
    put_wrapped(os, env);
    if (rep.has_transient)
      put_wrapped(os, "Unconverged: " + std::to_string(rep.unconverged) +
                          " of the runs outside the ball (envelope transient > 1% of the ball at "
                          "t_ult)");
  }
}

// --full: every stratum, two lines each.
void write_full_strata(std::ostream& os, const Report& rep) {
  os << "\nPer stratum, among ok runs: inside = share with bound_ratio <= 1 (95% Clopper-Pearson\n"
        "CI), br = bound_ratio quantiles, d_ult p95, A1 held = share with Assumption 1 held.\n\n";
  // Line 1 of a stratum: its keys (aligned columns), runs, outcomes, worst.
  std::vector<std::size_t> kw(rep.keys.size());
  for (std::size_t j = 0; j < rep.keys.size(); ++j) {
    kw[j] = rep.keys[j].name.size();
    for (const Cell& c : rep.keys[j].cells) kw[j] = std::max(kw[j], c.label.size());
  }
  std::vector<std::string> outs;
  std::size_t ow = 8;
  for (const Stratum& st : rep.strata) {
    outs.push_back(outcome_list(rep.outcome_names, st.outcomes));
    ow = std::max(ow, outs.back().size());
  }
  char b[256];
  auto line1 = [&](const std::vector<std::string>& labels, const std::string& runs,
                   const std::string& out, const std::string& worst) {
    std::string l;
    for (std::size_t j = 0; j < labels.size(); ++j) l += pad(labels[j], kw[j] + 2);
    std::snprintf(b, sizeof b, "%6s  ", runs.c_str());
    return l + b + pad(out, ow + 2) + worst;
  };
  // Line 2: the figures among ok runs.
  auto line2 = [&](const std::vector<std::string>& v) {
    std::snprintf(b, sizeof b, "%6s%8s  %-19s%11s%11s%11s%11s%11s%9s", v[0].c_str(), v[1].c_str(),
                  v[2].c_str(), v[3].c_str(), v[4].c_str(), v[5].c_str(), v[6].c_str(),
                  v[7].c_str(), v[8].c_str());
    return std::string(b);
  };
  const std::string h1 = line1(rep.by, "runs", "outcomes", "worst runs");
  const std::string h2 = line2(
      {"ok", "inside", "95% CI", "br p50", "br p95", "br p99", "br max", "d_ult p95", "A1 held"});
  os << h1 << "\n" << h2 << "\n" << std::string(std::max(h1.size(), h2.size()), '-') << "\n";
  for (std::size_t i = 0; i < rep.strata.size(); ++i) {
    const Stratum& st = rep.strata[i];
    const Figures f = figures(st);
    std::vector<std::string> labels;
    for (std::size_t j = 0; j < rep.keys.size(); ++j)
      labels.push_back(rep.keys[j].cells[st.cells[j]].label);
    os << line1(labels, std::to_string(st.runs), outs[i], worst_list(st.worst, ", ")) << "\n";
    const std::string ci = st.ok ? "[" + g4(f.ci.lo) + ", " + g4(f.ci.hi) + "]" : "-";
    os << line2({std::to_string(st.ok), g4(f.inside_frac), ci, g4(f.p50), g4(f.p95), g4(f.p99),
                 g4(f.max), g4(f.d_ult_p95), g4(f.a1_frac)})
       << "\n";
  }
}

// The default: the strata that fail most, one line each (report.hpp says
// which and why).
void write_compact_strata(std::ostream& os, const Report& rep, const std::string& file) {
  const std::size_t n = rep.strata.size();
  struct Counts {
    long out_ball, out_env, not_ok;
  };
  std::vector<Counts> c(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Stratum& st = rep.strata[i];
    c[i] = {st.ok - st.inside, st.ok - st.env_kept, st.runs - st.ok};
  }
  std::vector<char> picked(n, 0);
  // One ranking's top kTopPerRanking, strata with a count of 0 left out.
  auto take = [&](long Counts::*count, bool of_ok) {
    std::vector<std::size_t> idx;
    for (std::size_t i = 0; i < n; ++i)
      if (c[i].*count > 0) idx.push_back(i);
    std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) {
      if (c[a].*count != c[b].*count) return c[a].*count > c[b].*count;
      // Equal counts: the larger failing share is the one of fewer runs.
      const Stratum &sa = rep.strata[a], &sb = rep.strata[b];
      return of_ok ? sa.ok < sb.ok : sa.runs < sb.runs;
    });
    for (std::size_t k = 0; k < std::min(kTopPerRanking, idx.size()); ++k) picked[idx[k]] = 1;
  };
  take(&Counts::out_ball, true);
  take(&Counts::out_env, true);
  take(&Counts::not_ok, false);
  std::vector<std::size_t> rows;
  for (std::size_t i = 0; i < n; ++i)
    if (picked[i]) rows.push_back(i);
  std::stable_sort(rows.begin(), rows.end(), [&](std::size_t a, std::size_t b) {
    if (c[a].out_ball != c[b].out_ball) return c[a].out_ball > c[b].out_ball;
    if (c[a].out_env != c[b].out_env) return c[a].out_env > c[b].out_env;
    return c[a].not_ok > c[b].not_ok;
  });

  os << "\n";
  auto strata = [](std::size_t k) { return std::to_string(k) + (k == 1 ? " stratum" : " strata"); };
  if (rows.empty()) {
    put_wrapped(os, "No stratum has runs not ok, or ok runs outside the ball or the envelope.");
  } else {
    put_wrapped(os, "Strata that fail most (" + std::to_string(rows.size()) + " of " +
                        std::to_string(n) + "): up to " + std::to_string(kTopPerRanking) +
                        " each with the most out ball, out env, not ok runs.");
    put_wrapped(os,
                "out ball, out env: ok runs whose bound_ratio, envelope_ratio is not <= 1 (NaN "
                "counts as out)");
    // Columns: the keys (cut to fit), the figures right-aligned, then as
    // many of the stratum's worst runs as fit.
    const std::vector<std::string> heads = {"runs", "not ok", "out ball", "out env", "br max"};
    std::vector<std::vector<std::string>> vals;
    std::vector<std::size_t> nw(heads.size());
    for (std::size_t k = 0; k < heads.size(); ++k) nw[k] = heads[k].size();
    for (const std::size_t i : rows) {
      const Stratum& st = rep.strata[i];
      vals.push_back({std::to_string(st.runs), std::to_string(c[i].not_ok),
                      std::to_string(c[i].out_ball), std::to_string(c[i].out_env),
                      g4(figures(st).max)});
      for (std::size_t k = 0; k < heads.size(); ++k) nw[k] = std::max(nw[k], vals.back()[k].size());
    }
    std::size_t figures_width = 0;
    for (const std::size_t w : nw) figures_width += 2 + w;
    const std::size_t nk = rep.keys.size();
    std::vector<std::size_t> kw(nk);
    for (std::size_t j = 0; j < nk; ++j) {
      kw[j] = rep.keys[j].name.size();
      for (const std::size_t i : rows)
        kw[j] = std::max(kw[j], rep.keys[j].cells[rep.strata[i].cells[j]].label.size());
    }
    auto keys_width = [&] {
      std::size_t w = 2 * (nk - 1);
      for (const std::size_t k : kw) w += k;
      return w;
    };
    // Too wide: narrow the widest key column, one column at a time.
    while (keys_width() + figures_width + kWorstRoom > kWidth) {
      const auto widest = std::max_element(kw.begin(), kw.end());
      if (*widest <= kMinKeyWidth) break;
      --*widest;
    }
    auto row = [&](const std::vector<std::string>& labels, const std::vector<std::string>& v,
                   const std::vector<RunRank>* worst) {
      std::string l;
      for (std::size_t j = 0; j < nk; ++j) l += (j ? "  " : "") + pad(cut(labels[j], kw[j]), kw[j]);
      for (std::size_t k = 0; k < v.size(); ++k)
        l += "  " + std::string(nw[k] - std::min(nw[k], v[k].size()), ' ') + v[k];
      std::string w;
      if (!worst) {
        w = "worst runs";
      } else {
        for (const RunRank& r : *worst) {
          const std::string next = (w.empty() ? "" : ", ") + std::to_string(r.index);
          if (l.size() + 2 + w.size() + next.size() > kWidth) break;
          w += next;
        }
      }
      return cut(w.empty() ? l : l + "  " + w, kWidth);
    };
    std::vector<std::string> lines = {row(rep.by, heads, nullptr)};
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const Stratum& st = rep.strata[rows[r]];
      std::vector<std::string> labels;
      for (std::size_t j = 0; j < nk; ++j) labels.push_back(rep.keys[j].cells[st.cells[j]].label);
      lines.push_back(row(labels, vals[r], &st.worst));
    }
    std::size_t rule = 0;
    for (const std::string& l : lines) rule = std::max(rule, l.size());
    os << lines[0] << "\n" << std::string(rule, '-') << "\n";
    for (std::size_t r = 1; r < lines.size(); ++r) os << lines[r] << "\n";
    const std::string run_k = std::to_string(rep.strata[rows[0]].worst.at(0).index);
    os << with_file(file, [&](const std::string& f) {
      return "Replay a worst run: slipbench replay " + f + " --run " + run_k + " --out run_" +
             run_k + ".h5";
    }) << "\n";
  }
  const std::size_t omitted = n - rows.size();
  os << with_file(file, [&](const std::string& f) {
    return (omitted ? strata(omitted) + " not shown (--full lists all " + std::to_string(n) + ")"
                    : "--full: every stratum's figures") +
           "; figures: slipbench plot " + f + " OUTDIR";
  }) << "\n";
}

void write_text(std::ostream& os, const Report& rep, const ResultsMeta& meta,
                const ReportOptions& opt) {
  write_head(os, rep, meta, opt.preface);
  if (rep.strata.empty()) return;
  if (opt.full)
    write_full_strata(os, rep);
  else
    write_compact_strata(os, rep, opt.file);
}

std::string json_outcomes(const Report& rep, const std::vector<long>& counts) {
  std::string o = "{";
  for (std::size_t i = 0; i < rep.outcome_names.size(); ++i)
    o += (i ? ", " : "") + json_str(rep.outcome_names[i]) + ": " + std::to_string(counts[i]);
  return o + "}";
}

void write_json(std::ostream& os, const Report& rep, const ResultsMeta& meta,
                const std::string& opt_json_extra) {
  const double frac =
      rep.head_n ? static_cast<double>(rep.head_k) / static_cast<double>(rep.head_n) : kNaN;
  const ClopperPearson hci = clopper_pearson(rep.head_k, rep.head_n);
  const double ffrac =
      rep.fillet_n ? static_cast<double>(rep.fillet_k) / static_cast<double>(rep.fillet_n) : kNaN;
  const ClopperPearson fci = clopper_pearson(rep.fillet_k, rep.fillet_n);
  os << "{\"runs\": " << rep.total << ", \"runs_planned\": " << meta.runs_planned
     << ", \"shard\": " << json_str(meta.shard)
     << ", \"complete\": " << (meta.complete ? "true" : "false")
     << ",\n \"outcomes\": " << json_outcomes(rep, rep.outcome_totals)
     << ",\n \"headline\": {\"inside\": " << rep.head_k << ", \"n\": " << rep.head_n
     << ", \"other_law_runs\": " << rep.other_laws << ", \"left_out\": {\"runs\": " << rep.left_out
     << ", \"other_laws\": " << rep.other_laws << ", \"friction_limited\": " << rep.friction_limited
     << ", \"model_mismatch\": " << rep.model_mismatch << ", \"sampled\": " << rep.sampled
     << "}, \"fraction\": " << json_num(frac) << ", \"ci\": [" << json_num(hci.lo) << ", "
     << json_num(hci.hi) << "]},\n \"headline_filleted\": {\"inside\": " << rep.fillet_k
     << ", \"n\": " << rep.fillet_n << ", \"fraction\": " << json_num(ffrac) << ", \"ci\": ["
     << json_num(fci.lo) << ", " << json_num(fci.hi)
     << "]},\n \"headline_envelope\": {\"kept\": " << rep.head_env << ", \"n\": " << rep.head_n
     << "}, \"headline_filleted_envelope\": {\"kept\": " << rep.fillet_env
     << ", \"n\": " << rep.fillet_n << "}, \"unconverged_outside\": "
     << (rep.has_transient ? std::to_string(rep.unconverged) : std::string("null"))
     << (opt_json_extra.empty() ? "" : ",\n " + opt_json_extra) << ",\n \"by\": [";
  for (std::size_t j = 0; j < rep.by.size(); ++j) os << (j ? ", " : "") << json_str(rep.by[j]);
  os << "],\n \"strata\": [";
  for (std::size_t i = 0; i < rep.strata.size(); ++i) {
    const Stratum& st = rep.strata[i];
    const Figures f = figures(st);
    os << (i ? ",\n  " : "\n  ") << "{\"key\": {";
    for (std::size_t j = 0; j < rep.keys.size(); ++j)
      os << (j ? ", " : "") << json_str(rep.by[j]) << ": "
         << json_str(rep.keys[j].cells[st.cells[j]].label);
    os << "}, \"runs\": " << st.runs << ", \"outcomes\": " << json_outcomes(rep, st.outcomes)
       << ", \"ok\": " << st.ok << ", \"inside\": " << st.inside
       << ", \"inside_fraction\": " << json_num(f.inside_frac) << ", \"inside_ci\": ["
       << json_num(f.ci.lo) << ", " << json_num(f.ci.hi)
       << "], \"bound_ratio\": {\"p50\": " << json_num(f.p50) << ", \"p95\": " << json_num(f.p95)
       << ", \"p99\": " << json_num(f.p99) << ", \"max\": " << json_num(f.max)
       << "}, \"d_ult_p95\": " << json_num(f.d_ult_p95)
       << ", \"assumption1_held_fraction\": " << json_num(f.a1_frac) << ", \"worst\": ["
       << worst_list(st.worst, ", ") << "]}";
  }
  os << (rep.strata.empty() ? "]}\n" : "\n ]}\n");
}

}  // namespace

KeyStrata key_strata(const ResultsReader& in, const std::string& key) {
  const RowSchema& s = in.schema();
  KeyColumn k = resolve_key(s, key);
  in.for_each_row([&](const unsigned char* row, long) { add_value(k, s, row); });
  classify(k);
  KeyStrata out;
  for (const Cell& c : k.cells) out.labels.push_back(c.label);
  out.of_row.reserve(k.cell_of_run.size());
  for (const int c : k.cell_of_run) out.of_row.push_back(out.labels[static_cast<std::size_t>(c)]);
  return out;
}

void write_report(std::ostream& os, const ResultsReader& in, const ReportOptions& opt) {
  const Report rep = build(in, opt);
  if (opt.json)
    write_json(os, rep, in.meta(), opt.json_extra);
  else
    write_text(os, rep, in.meta(), opt);
}

// ---------- report --compare (paired comparison of the settings of keys)

namespace {

struct CmpRun {
  int setting = 0;    // id into the settings
  std::string group;  // replicate + the other grid keys' values
  bool ok = false, inside = false, env = false;
  double d_ult = kNaN, corner = kNaN, u_max = kNaN, sat = kNaN, cpu = kNaN;
};

struct SettingFigures {
  long runs = 0;
  double ok = kNaN, inside = kNaN, env = kNaN;
  double d_ult_p50 = kNaN, d_ult_p95 = kNaN, corner_p50 = kNaN, u_max_p50 = kNaN, sat_mean = kNaN,
         cpu_p50 = kNaN;
};

struct Binary {
  long b = 0, c = 0;  // pairs where only the baseline / only the setting succeeded
  double p = kNaN;
};

struct Paired {
  int setting = 0;
  long pairs = 0;
  Binary ok, inside;
  MedianCI ratio;  // d_ult(setting) / d_ult(baseline) over pairs with both finite, > 0
  long above = 0, below = 0;
  double sign_p = kNaN;
};

struct CmpStratum {
  std::vector<int> cells;  // per key; empty for the overall row
  long runs = 0;
  std::vector<SettingFigures> settings;
  std::vector<Paired> paired;
};

SettingFigures figures_of(const std::vector<const CmpRun*>& rs) {
  SettingFigures f;
  f.runs = static_cast<long>(rs.size());
  if (rs.empty()) return f;
  long ok = 0, inside = 0, env = 0;
  std::vector<double> d, corner, u, cpu;
  double sat = 0;
  long n_sat = 0;
  for (const CmpRun* r : rs) {
    ok += r->ok;
    inside += r->inside;
    env += r->env;
    cpu.push_back(r->cpu);
    if (!r->ok) continue;
    d.push_back(r->d_ult);
    corner.push_back(r->corner);
    u.push_back(r->u_max);
    if (!std::isnan(r->sat)) sat += r->sat, ++n_sat;
  }
  const double n = static_cast<double>(rs.size());
  f.ok = ok / n;
  f.inside = inside / n;
  f.env = env / n;
  f.d_ult_p50 = quantile(d, 0.5);
  f.d_ult_p95 = quantile(d, 0.95);
  f.corner_p50 = quantile(corner, 0.5);
  f.u_max_p50 = quantile(u, 0.5);
  f.sat_mean = n_sat ? sat / static_cast<double>(n_sat) : kNaN;
  f.cpu_p50 = quantile(cpu, 0.5);
  return f;
}

Paired paired_of(const std::vector<const CmpRun*>& rs, int base, int other) {
  // Groups holding both settings (a group holds one run per setting).
  std::map<std::string, std::pair<const CmpRun*, const CmpRun*>> g;
  for (const CmpRun* r : rs) {
    if (r->setting != base && r->setting != other) continue;
    auto& slot = r->setting == base ? g[r->group].first : g[r->group].second;
    if (slot)
      throw InputError(
          "report --compare: two runs of one setting share a replicate and the other grid keys "
          "(a grid with repeated values?): their pairs are ambiguous");
    slot = r;
  }
  Paired p;
  p.setting = other;
  std::vector<double> ratios;
  for (const auto& [key, ab] : g) {
    const CmpRun *a = ab.first, *b = ab.second;
    if (!a || !b) continue;
    ++p.pairs;
    p.ok.b += a->ok && !b->ok;
    p.ok.c += !a->ok && b->ok;
    p.inside.b += a->inside && !b->inside;
    p.inside.c += !a->inside && b->inside;
    // The ratio compares ultimate errors: both runs must have run their
    // course (a tube exit late in the window has a finite, meaningless d_ult).
    if (a->ok && b->ok && std::isfinite(a->d_ult) && std::isfinite(b->d_ult) && a->d_ult > 0) {
      const double q = b->d_ult / a->d_ult;
      ratios.push_back(q);
      p.above += q > 1;
      p.below += q < 1;
    }
  }
  p.ok.p = mcnemar_exact_p(p.ok.b, p.ok.c);
  p.inside.p = mcnemar_exact_p(p.inside.b, p.inside.c);
  p.ratio = median_ci(ratios, 0.95);
  p.sign_p = sign_test_p(p.above, p.below);
  return p;
}

std::string pct(double x) {
  if (std::isnan(x)) return "-";
  char b[16];
  std::snprintf(b, sizeof b, "%.1f%%", 100 * x);
  return b;
}

std::string pval(double p) {
  if (std::isnan(p)) return "-";
  char b[16];
  std::snprintf(b, sizeof b, p < 1e-3 ? "%.1e" : "%.3g", p);
  return b;
}

}  // namespace

void write_compare(std::ostream& os, const ResultsReader& in, const CompareOptions& opt) {
  const RowSchema& s = in.schema();
  auto need = [&](const std::string& name) {
    const int f = s.find(name);
    if (f < 0)
      throw InputError("report --compare: the results file has no /runs field '" + name + "'");
    return f;
  };
  if (opt.keys.empty()) throw InputError("report --compare: give the key to compare");
  if (!in.has_field("replicate"))
    throw InputError(
        "report --compare: the results file has no /runs field 'replicate' (results format " +
        std::to_string(in.meta().format_version) +
        ", before paired studies): its runs have no pairs");
  need("outcome");
  const int f_rep = need("replicate"), f_dult = need("d_ult"), f_env = need("envelope_ratio"),
            f_cpu = need("cpu_seconds");
  const int f_dbr = in.has_field("d_bound_ratio") ? s.find("d_bound_ratio") : -1;
  const int f_corner = s.find("corner_dev"), f_umax = s.find("u_max"),
            f_sat = s.find("sat_fraction");

  // The compared keys and the other grid keys, which (with the replicate)
  // identify a pair group: runs that differ only in the compared keys.
  std::vector<KeyColumn> cmp;
  for (const std::string& k : opt.keys) {
    if (s.find(k) < 0)
      throw InputError("report --compare: unknown field '" + k + "'; " + valid_names_hint(s, k));
    KeyColumn c = resolve_key(s, k);
    c.mode = s.fields()[c.field].kind == RowField::Kind::kStr ? Mode::kText : Mode::kAuto;
    cmp.push_back(c);
  }
  std::vector<int> other_grid;
  {
    const Study st = make_study(parse_study_text(
        in.meta().study_text, (opt.file.empty() ? "" : opt.file + ":") + "/study"));
    for (std::size_t j = 0; j < st.keys.size(); ++j) {
      if (st.dists[j].kind != Distribution::Kind::kGrid) continue;
      bool compared = false;
      for (const KeyColumn& c : cmp) compared = compared || s.fields()[c.field].name == st.keys[j];
      const int f = s.find(st.keys[j]);
      if (!compared && f >= 0) other_grid.push_back(f);
    }
  }
  std::vector<std::string> by = opt.by;
  std::erase_if(
      by, [](const std::string& b) { return b.find_first_not_of(" \t") == std::string::npos; });
  const bool default_by = by.empty();
  if (default_by) by = {"path.kind", "path_smoothness"};
  std::vector<KeyColumn> keys;
  for (const std::string& b : by) {
    KeyColumn k = resolve_key(s, b);
    bool compared = false;
    for (const KeyColumn& c : cmp) compared = compared || c.field == k.field;
    if (compared && !default_by)
      throw InputError("report --compare: --by '" + b + "' is the compared key");
    if (!compared) keys.push_back(std::move(k));
  }

  auto value_text = [&](const unsigned char* row, int field) {
    if (s.fields()[field].kind == RowField::Kind::kStr) return s.text(row, field);
    const double v = s.number(row, field);
    return std::isnan(v) ? nan_label(s.fields()[field].name) : shortest(v);
  };
  std::vector<std::string> settings;
  std::map<std::string, int> setting_id;
  std::vector<CmpRun> runs;
  runs.reserve(static_cast<std::size_t>(std::min<long>(in.rows(), 1L << 20)));
  in.for_each_row([&](const unsigned char* row, long) {
    std::string label;
    for (const KeyColumn& c : cmp) label += (label.empty() ? "" : ", ") + value_text(row, c.field);
    auto [it, fresh] = setting_id.try_emplace(label, static_cast<int>(settings.size()));
    if (fresh) settings.push_back(label);
    CmpRun run;
    run.setting = it->second;
    run.group = shortest(s.number(row, f_rep));
    for (int f : other_grid) {
      run.group += '\x1f';  // (not "\x1f" + text: GCC 12 warns falsely, -Wrestrict)
      run.group += value_text(row, f);
    }
    run.ok = s.ok(row);
    run.d_ult = s.number(row, f_dult);
    const double dbr = f_dbr >= 0 ? s.number(row, f_dbr) : kNaN;
    run.inside = run.ok && dbr <= 1;
    run.env = run.ok && s.number(row, f_env) <= 1;
    run.corner = f_corner >= 0 ? s.number(row, f_corner) : kNaN;
    run.u_max = f_umax >= 0 ? s.number(row, f_umax) : kNaN;
    run.sat = f_sat >= 0 ? s.number(row, f_sat) : kNaN;
    run.cpu = s.number(row, f_cpu);
    runs.push_back(std::move(run));
    for (KeyColumn& k : keys) add_value(k, s, row);
  });
  std::string key_names;
  for (const std::string& k : opt.keys) key_names += (key_names.empty() ? "" : ",") + k;
  if (settings.size() < 2)
    throw InputError("report --compare: the results file does not vary '" + key_names + "' (" +
                     (settings.empty() ? "no runs" : "every run has " + settings[0]) + ")");
  int base = 0;
  if (!opt.baseline.empty()) {
    const auto it = setting_id.find(opt.baseline);
    if (it == setting_id.end()) {
      std::string list;
      for (const auto& t : settings) list += (list.empty() ? "" : ", ") + t;
      throw InputError("report --compare: --baseline '" + opt.baseline + "' is not a setting of '" +
                       key_names + "' (settings: " + list + ")");
    }
    base = it->second;
  }
  for (KeyColumn& k : keys) classify(k);
  // A stratum key must be the same for both runs of a pair (a study key, not
  // an outcome or a metric), or strata would split pairs and condition the
  // paired tests on their result.
  {
    std::map<std::string, std::vector<int>> cells_of_group;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      std::vector<int> cells;
      for (const KeyColumn& k : keys) cells.push_back(k.cell_of_run[i]);
      auto [it, fresh] = cells_of_group.try_emplace(runs[i].group, cells);
      if (!fresh && it->second != cells) {
        for (std::size_t k = 0; k < keys.size(); ++k)
          if (it->second[k] != cells[k])
            throw InputError("report --compare: --by '" + keys[k].name +
                             "' differs between the runs of a pair; stratify by keys the pairs "
                             "share (study keys other than the compared ones)");
      }
    }
  }

  // Strata, plus the overall row first.
  std::map<std::vector<int>, std::vector<const CmpRun*>> by_cells;
  std::vector<const CmpRun*> all;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    std::vector<int> cells;
    for (const KeyColumn& k : keys) cells.push_back(k.cell_of_run[i]);
    by_cells[cells].push_back(&runs[i]);
    all.push_back(&runs[i]);
  }
  auto stratum_of = [&](std::vector<int> cells, const std::vector<const CmpRun*>& rs) {
    CmpStratum st;
    st.cells = std::move(cells);
    st.runs = static_cast<long>(rs.size());
    for (std::size_t k = 0; k < settings.size(); ++k) {
      std::vector<const CmpRun*> mine;
      for (const CmpRun* r : rs)
        if (r->setting == static_cast<int>(k)) mine.push_back(r);
      st.settings.push_back(figures_of(mine));
      if (static_cast<int>(k) != base)
        st.paired.push_back(paired_of(rs, base, static_cast<int>(k)));
    }
    return st;
  };
  std::vector<CmpStratum> strata;
  strata.push_back(stratum_of({}, all));
  for (const auto& [cells, rs] : by_cells) strata.push_back(stratum_of(cells, rs));
  long pairs = 0;
  for (const Paired& p : strata.front().paired) pairs += p.pairs;
  if (pairs == 0)
    throw InputError("report --compare: no runs of '" + key_names +
                     "' form pairs (a pair: the same replicate and the same values of the other "
                     "grid keys; run the settings as grid(...) values of a study with sampler = "
                     "grid)");

  auto stratum_label = [&](const CmpStratum& st) {
    if (st.cells.empty()) return std::string("all runs");
    std::string l;
    for (std::size_t k = 0; k < keys.size(); ++k)
      l += (l.empty() ? "" : ", ") + keys[k].name + " = " + keys[k].cells[st.cells[k]].label;
    return l;
  };

  if (opt.json) {
    os << "{\"compare\": [";
    for (std::size_t k = 0; k < opt.keys.size(); ++k)
      os << (k ? ", " : "") << json_str(opt.keys[k]);
    os << "], \"baseline\": " << json_str(settings[base]) << ", \"settings\": [";
    for (std::size_t k = 0; k < settings.size(); ++k)
      os << (k ? ", " : "") << json_str(settings[k]);
    os << "], \"runs\": " << runs.size() << ", \"by\": [";
    for (std::size_t k = 0; k < keys.size(); ++k) os << (k ? ", " : "") << json_str(keys[k].name);
    os << "], \"strata\": [";
    for (std::size_t i = 0; i < strata.size(); ++i) {
      const CmpStratum& st = strata[i];
      os << (i ? ", " : "") << "\n  {\"key\": {";
      for (std::size_t k = 0; k < st.cells.size(); ++k)
        os << (k ? ", " : "") << json_str(keys[k].name) << ": "
           << json_str(keys[k].cells[st.cells[k]].label);
      os << "}, \"runs\": " << st.runs << ", \"settings\": [";
      for (std::size_t k = 0; k < st.settings.size(); ++k) {
        const SettingFigures& f = st.settings[k];
        os << (k ? ", " : "") << "\n    {\"setting\": " << json_str(settings[k])
           << ", \"runs\": " << f.runs << ", \"ok_rate\": " << json_num(f.ok)
           << ", \"inside_d_star_rate\": " << json_num(f.inside)
           << ", \"envelope_kept_rate\": " << json_num(f.env)
           << ", \"d_ult_p50\": " << json_num(f.d_ult_p50)
           << ", \"d_ult_p95\": " << json_num(f.d_ult_p95)
           << ", \"corner_dev_p50\": " << json_num(f.corner_p50)
           << ", \"u_max_p50\": " << json_num(f.u_max_p50)
           << ", \"sat_fraction_mean\": " << json_num(f.sat_mean)
           << ", \"cpu_seconds_p50\": " << json_num(f.cpu_p50) << "}";
      }
      os << "], \"paired\": [";
      for (std::size_t k = 0; k < st.paired.size(); ++k) {
        const Paired& p = st.paired[k];
        auto bin = [&](const Binary& b) {
          std::string o = "{\"baseline_only\": " + std::to_string(b.b) +
                          ", \"setting_only\": " + std::to_string(b.c) +
                          ", \"mcnemar_p\": " + json_num(b.p) + "}";
          return o;
        };
        os << (k ? ", " : "") << "\n    {\"setting\": " << json_str(settings[p.setting])
           << ", \"pairs\": " << p.pairs << ", \"ok\": " << bin(p.ok)
           << ", \"inside_d_star\": " << bin(p.inside) << ", \"d_ult_ratio\": {\"n\": " << p.ratio.n
           << ", \"median\": " << json_num(p.ratio.median)
           << ", \"ci_lo\": " << json_num(p.ratio.lo) << ", \"ci_hi\": " << json_num(p.ratio.hi)
           << ", \"ci_level\": " << json_num(p.ratio.level) << ", \"above\": " << p.above
           << ", \"below\": " << p.below << ", \"sign_test_p\": " << json_num(p.sign_p) << "}}";
      }
      os << "]}";
    }
    os << "]}\n";
    return;
  }

  os << "slipbench report --compare " << key_names << (opt.file.empty() ? "" : ": " + opt.file)
     << "\n";
  os << "  " << runs.size() << " runs, settings: ";
  for (std::size_t k = 0; k < settings.size(); ++k)
    os << (k ? ", " : "") << settings[k] << (static_cast<int>(k) == base ? " (baseline)" : "");
  os << "\n  pairs: the same replicate";
  if (!other_grid.empty()) os << " and the same values of the other grid keys";
  os << "; inside d* = ok with d_bound_ratio <= 1; envelope = ok with envelope_ratio <= 1\n";
  os << "  paired tests against the baseline: b/c = pairs where only the baseline / only the "
        "setting succeeded,\n  exact McNemar p; d_ult ratio = setting / baseline over the pairs "
        "where both are ok, median with its\n  order-statistic CI (95%, or the coverage shown "
        "where n is too small), exact sign-test p\n";
  std::size_t w = 8;
  for (const auto& t : settings) w = std::max(w, t.size() + 2);
  for (const CmpStratum& st : strata) {
    os << "\n" << stratum_label(st) << " (" << st.runs << " runs)\n";
    os << "  " << pad("setting", w) << pad("runs", 7) << pad("ok", 8) << pad("in d*", 8)
       << pad("envelope", 10) << pad("d_ult p50", 11) << pad("d_ult p95", 11)
       << pad("corner p50", 12) << pad("u_max p50", 11) << pad("sat", 8) << "cpu ms p50\n";
    for (std::size_t k = 0; k < st.settings.size(); ++k) {
      const SettingFigures& f = st.settings[k];
      os << "  " << pad(settings[k], w) << pad(std::to_string(f.runs), 7) << pad(pct(f.ok), 8)
         << pad(pct(f.inside), 8) << pad(pct(f.env), 10) << pad(g4(f.d_ult_p50), 11)
         << pad(g4(f.d_ult_p95), 11) << pad(g4(f.corner_p50), 12) << pad(g4(f.u_max_p50), 11)
         << pad(pct(f.sat_mean), 8) << g4(1e3 * f.cpu_p50) << "\n";
    }
    for (const Paired& p : st.paired) {
      os << "  " << settings[p.setting] << " vs " << settings[base] << ": " << p.pairs
         << " pairs;  ok b/c " << p.ok.b << "/" << p.ok.c << " p = " << pval(p.ok.p)
         << ";  in d* b/c " << p.inside.b << "/" << p.inside.c << " p = " << pval(p.inside.p)
         << ";  d_ult ratio " << gN(p.ratio.median, 6) << " [" << gN(p.ratio.lo, 6) << ", "
         << gN(p.ratio.hi, 6) << "]"
         << (p.ratio.level >= 0.95 || std::isnan(p.ratio.level)
                 ? std::string()
                 : " (coverage " + g4(100 * p.ratio.level) + "%)")
         << " (n = " << p.ratio.n << ", sign p = " << pval(p.sign_p) << ")\n";
    }
  }
}

}  // namespace slipbench
