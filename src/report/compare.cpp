// report --compare (report.hpp, write_compare): the settings of the
// compared keys, paired by the replicate and the other grid keys, per
// stratum and over all runs. Everything is read and every error found
// (read_comparison) before anything is written.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "report/report_internal.hpp"
#include "slipbench/study/sampling.hpp"
#include "slipbench/study/study_file.hpp"
#include "slipbench/util/error.hpp"
#include "stats/paired_stats.hpp"
#include "util/text.hpp"

namespace slipbench::report_detail {

namespace {

using text::json_str;

struct CmpRun {
  long row = 0;       // the /runs row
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

// The /runs fields compare reads; -1 for the optional ones.
struct CmpFields {
  int rep, d_ult, env, cpu;
  int dbr, corner, u_max, sat;
};

// Everything the comparison prints, read and checked.
struct Comparison {
  std::string key_names;        // the compared keys, joined by ","
  std::vector<KeyColumn> cmp;   // the compared keys
  std::vector<int> other_grid;  // the fields of the other grid keys
  std::vector<KeyColumn> keys;  // the strata's keys
  std::vector<std::string> settings;
  std::map<std::string, int> setting_id;
  std::vector<CmpRun> runs;
  int base = 0;                    // the baseline setting
  std::vector<CmpStratum> strata;  // the overall row first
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

// The pair groups of `rs` for settings `base` and `other`: per group (the
// replicate and the other grid keys), its run of each setting, null where
// the group has none. Throws if a group holds two runs of one setting.
using PairGroups = std::map<std::string, std::pair<const CmpRun*, const CmpRun*>>;
PairGroups pair_groups(const std::vector<const CmpRun*>& rs, int base, int other) {
  PairGroups g;
  for (const CmpRun* r : rs) {
    if (r->setting != base && r->setting != other) continue;
    auto& slot = r->setting == base ? g[r->group].first : g[r->group].second;
    if (slot)
      throw InputError(
          "report --compare: two runs of one setting share a replicate and the other grid keys "
          "(a grid with repeated values?): their pairs are ambiguous");
    slot = r;
  }
  return g;
}

Paired paired_of(const std::vector<const CmpRun*>& rs, int base, int other) {
  // Groups holding both settings (a group holds one run per setting).
  const PairGroups g = pair_groups(rs, base, other);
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

// ---------- reading and checking

// Checks the options and the fields every comparison needs.
CmpFields compare_fields(const ResultsReader& in, const CompareOptions& opt) {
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
  CmpFields f;
  // In this order: the first missing one is the one the error names.
  f.rep = need("replicate");
  f.d_ult = need("d_ult");
  f.env = need("envelope_ratio");
  f.cpu = need("cpu_seconds");
  f.dbr = in.has_field("d_bound_ratio") ? s.find("d_bound_ratio") : -1;
  f.corner = s.find("corner_dev");
  f.u_max = s.find("u_max");
  f.sat = s.find("sat_fraction");
  return f;
}

// The compared keys, numbers as they are (no bins: a setting is a value).
std::vector<KeyColumn> compared_keys(const RowSchema& s, const CompareOptions& opt) {
  std::vector<KeyColumn> cmp;
  for (const std::string& k : opt.keys) {
    if (s.find(k) < 0)
      throw InputError("report --compare: unknown field '" + k + "'; " + valid_names_hint(s, k));
    KeyColumn c = resolve_key(s, k);
    c.mode = s.fields()[c.field].kind == RowField::Kind::kStr ? Mode::kText : Mode::kAuto;
    cmp.push_back(c);
  }
  return cmp;
}

// The fields of the study's grid keys other than the compared ones, which
// (with the replicate) identify a pair group: runs that differ only in the
// compared keys.
std::vector<int> other_grid_fields(const ResultsReader& in, const CompareOptions& opt,
                                   const std::vector<KeyColumn>& cmp) {
  const RowSchema& s = in.schema();
  const Study st = make_study(
      parse_study_text(in.meta().study_text, (opt.file.empty() ? "" : opt.file + ":") + "/study"));
  std::vector<int> other_grid;
  for (std::size_t j = 0; j < st.keys.size(); ++j) {
    if (st.dists[j].kind != Distribution::Kind::kGrid) continue;
    bool compared = false;
    for (const KeyColumn& c : cmp) compared = compared || s.fields()[c.field].name == st.keys[j];
    const int f = s.find(st.keys[j]);
    if (!compared && f >= 0) other_grid.push_back(f);
  }
  return other_grid;
}

// The strata's keys: opt.by without blanks (default path.kind,
// path_smoothness), less a compared key (refused when given explicitly).
std::vector<KeyColumn> stratum_keys(const RowSchema& s, const CompareOptions& opt,
                                    const std::vector<KeyColumn>& cmp) {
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
  return keys;
}

// A field's value as a setting's or group's text.
std::string value_text(const RowSchema& s, const unsigned char* row, int field) {
  if (s.fields()[field].kind == RowField::Kind::kStr) return s.text(row, field);
  const double v = s.number(row, field);
  return text::value_label(s.fields()[field].name, v);
}

// Reads every row into c.runs, c.settings and the stratum keys' columns.
void read_runs(const ResultsReader& in, const CmpFields& f, Comparison& c) {
  const RowSchema& s = in.schema();
  c.runs.reserve(static_cast<std::size_t>(std::min<long>(in.rows(), 1L << 20)));
  in.for_each_row([&](const unsigned char* row, long i) {
    std::string label;
    for (const KeyColumn& k : c.cmp)
      label += (label.empty() ? "" : ", ") + value_text(s, row, k.field);
    auto [it, fresh] = c.setting_id.try_emplace(label, static_cast<int>(c.settings.size()));
    if (fresh) c.settings.push_back(label);
    CmpRun run;
    run.row = i;
    run.setting = it->second;
    run.group = shortest(s.number(row, f.rep));
    for (int g : c.other_grid) {
      run.group += '\x1f';  // (not "\x1f" + text: GCC 12 warns falsely, -Wrestrict)
      run.group += value_text(s, row, g);
    }
    run.ok = s.ok(row);
    run.d_ult = s.number(row, f.d_ult);
    const double dbr = f.dbr >= 0 ? s.number(row, f.dbr) : kNaN;
    run.inside = run.ok && dbr <= 1;
    run.env = run.ok && s.number(row, f.env) <= 1;
    run.corner = f.corner >= 0 ? s.number(row, f.corner) : kNaN;
    run.u_max = f.u_max >= 0 ? s.number(row, f.u_max) : kNaN;
    run.sat = f.sat >= 0 ? s.number(row, f.sat) : kNaN;
    run.cpu = s.number(row, f.cpu);
    c.runs.push_back(std::move(run));
    for (KeyColumn& k : c.keys) add_value(k, s, row);
  });
}

// The baseline's setting id; throws unless the keys vary and the baseline
// is one of their settings.
int baseline_of(const Comparison& c, const CompareOptions& opt) {
  if (c.settings.size() < 2)
    throw InputError("report --compare: the results file does not vary '" + c.key_names + "' (" +
                     (c.settings.empty() ? "no runs" : "every run has " + c.settings[0]) + ")");
  if (opt.baseline.empty()) return 0;
  const auto it = c.setting_id.find(opt.baseline);
  if (it == c.setting_id.end()) {
    std::string list;
    for (const auto& t : c.settings) list += (list.empty() ? "" : ", ") + t;
    throw InputError("report --compare: --baseline '" + opt.baseline + "' is not a setting of '" +
                     c.key_names + "' (settings: " + list + ")");
  }
  return it->second;
}

// The stratum cells of run i, one per key.
std::vector<int> cells_of(const Comparison& c, std::size_t i) {
  std::vector<int> cells;
  for (const KeyColumn& k : c.keys) cells.push_back(k.cell_of_run[i]);
  return cells;
}

// A stratum key must be the same for both runs of a pair (a study key, not
// an outcome or a metric), or strata would split pairs and condition the
// paired tests on their result.
void check_pairs_share_keys(const Comparison& c) {
  std::map<std::string, std::vector<int>> cells_of_group;
  for (std::size_t i = 0; i < c.runs.size(); ++i) {
    const std::vector<int> cells = cells_of(c, i);
    auto [it, fresh] = cells_of_group.try_emplace(c.runs[i].group, cells);
    if (fresh || it->second == cells) continue;
    for (std::size_t k = 0; k < c.keys.size(); ++k)
      if (it->second[k] != cells[k])
        throw InputError("report --compare: --by '" + c.keys[k].name +
                         "' differs between the runs of a pair; stratify by keys the pairs "
                         "share (study keys other than the compared ones)");
  }
}

CmpStratum stratum_of(const Comparison& c, std::vector<int> cells,
                      const std::vector<const CmpRun*>& rs) {
  CmpStratum st;
  st.cells = std::move(cells);
  st.runs = static_cast<long>(rs.size());
  for (std::size_t k = 0; k < c.settings.size(); ++k) {
    std::vector<const CmpRun*> mine;
    for (const CmpRun* r : rs)
      if (r->setting == static_cast<int>(k)) mine.push_back(r);
    st.settings.push_back(figures_of(mine));
    if (static_cast<int>(k) != c.base)
      st.paired.push_back(paired_of(rs, c.base, static_cast<int>(k)));
  }
  return st;
}

// Fills c.strata: the overall row, then the strata in cell order. Throws
// if no runs form pairs.
void build_strata(Comparison& c) {
  std::map<std::vector<int>, std::vector<const CmpRun*>> by_cells;
  std::vector<const CmpRun*> all;
  for (std::size_t i = 0; i < c.runs.size(); ++i) {
    by_cells[cells_of(c, i)].push_back(&c.runs[i]);
    all.push_back(&c.runs[i]);
  }
  c.strata.push_back(stratum_of(c, {}, all));
  for (const auto& [cells, rs] : by_cells) c.strata.push_back(stratum_of(c, cells, rs));
  long pairs = 0;
  for (const Paired& p : c.strata.front().paired) pairs += p.pairs;
  if (pairs == 0)
    throw InputError("report --compare: no runs of '" + c.key_names +
                     "' form pairs (a pair: the same replicate and the same values of the other "
                     "grid keys; run the settings as grid(...) values of a study with sampler = "
                     "grid)");
}

// The comparison of `in`, every error thrown (InputError) before a line
// is written.
Comparison read_comparison(const ResultsReader& in, const CompareOptions& opt) {
  const RowSchema& s = in.schema();
  const CmpFields f = compare_fields(in, opt);
  Comparison c;
  c.cmp = compared_keys(s, opt);
  c.other_grid = other_grid_fields(in, opt, c.cmp);
  c.keys = stratum_keys(s, opt, c.cmp);
  {
    // The other grid keys stratify too: a setting's row never pools them.
    std::vector<std::string> grid;
    for (int g : c.other_grid) grid.push_back(s.fields()[g].name);
    add_grid_keys(c.keys, s, grid);
    apply_ranges(c.keys, s, study_keys(in));
  }
  read_runs(in, f, c);
  for (const std::string& k : opt.keys) c.key_names += (c.key_names.empty() ? "" : ",") + k;
  c.base = baseline_of(c, opt);
  for (KeyColumn& k : c.keys) classify(k);
  drop_single_grid_keys(c.keys);
  check_pairs_share_keys(c);
  build_strata(c);
  return c;
}

// ---------- JSON

void write_json_setting(std::ostream& os, const std::string& setting, const SettingFigures& f) {
  os << "\n    {\"setting\": " << json_str(setting) << ", \"runs\": " << f.runs
     << ", \"ok_rate\": " << json_num(f.ok) << ", \"inside_d_star_rate\": " << json_num(f.inside)
     << ", \"envelope_kept_rate\": " << json_num(f.env)
     << ", \"d_ult_p50\": " << json_num(f.d_ult_p50) << ", \"d_ult_p95\": " << json_num(f.d_ult_p95)
     << ", \"corner_dev_p50\": " << json_num(f.corner_p50)
     << ", \"u_max_p50\": " << json_num(f.u_max_p50)
     << ", \"sat_fraction_mean\": " << json_num(f.sat_mean)
     << ", \"cpu_seconds_p50\": " << json_num(f.cpu_p50) << "}";
}

std::string json_binary(const Binary& b) {
  return "{\"baseline_only\": " + std::to_string(b.b) +
         ", \"setting_only\": " + std::to_string(b.c) + ", \"mcnemar_p\": " + json_num(b.p) + "}";
}

void write_json_paired(std::ostream& os, const std::string& setting, const Paired& p) {
  os << "\n    {\"setting\": " << json_str(setting) << ", \"pairs\": " << p.pairs
     << ", \"ok\": " << json_binary(p.ok) << ", \"inside_d_star\": " << json_binary(p.inside)
     << ", \"d_ult_ratio\": {\"n\": " << p.ratio.n << ", \"median\": " << json_num(p.ratio.median)
     << ", \"ci_lo\": " << json_num(p.ratio.lo) << ", \"ci_hi\": " << json_num(p.ratio.hi)
     << ", \"ci_level\": " << json_num(p.ratio.level) << ", \"above\": " << p.above
     << ", \"below\": " << p.below << ", \"sign_test_p\": " << json_num(p.sign_p) << "}}";
}

void write_json_stratum(std::ostream& os, const Comparison& c, const CmpStratum& st) {
  os << "\n  {\"key\": {";
  for (std::size_t k = 0; k < st.cells.size(); ++k)
    os << (k ? ", " : "") << json_str(c.keys[k].name) << ": "
       << json_str(c.keys[k].cells[st.cells[k]].label);
  os << "}, \"runs\": " << st.runs << ", \"settings\": [";
  for (std::size_t k = 0; k < st.settings.size(); ++k) {
    os << (k ? ", " : "");
    write_json_setting(os, c.settings[k], st.settings[k]);
  }
  os << "], \"paired\": [";
  for (std::size_t k = 0; k < st.paired.size(); ++k) {
    os << (k ? ", " : "");
    write_json_paired(os, c.settings[st.paired[k].setting], st.paired[k]);
  }
  os << "]}";
}

void write_compare_json(std::ostream& os, const Comparison& c, const CompareOptions& opt) {
  os << "{\"compare\": [";
  for (std::size_t k = 0; k < opt.keys.size(); ++k) os << (k ? ", " : "") << json_str(opt.keys[k]);
  os << "], \"baseline\": " << json_str(c.settings[c.base]) << ", \"settings\": [";
  for (std::size_t k = 0; k < c.settings.size(); ++k)
    os << (k ? ", " : "") << json_str(c.settings[k]);
  os << "], \"runs\": " << c.runs.size() << ", \"by\": [";
  for (std::size_t k = 0; k < c.keys.size(); ++k) os << (k ? ", " : "") << json_str(c.keys[k].name);
  os << "], \"strata\": [";
  for (std::size_t i = 0; i < c.strata.size(); ++i) {
    os << (i ? ", " : "");
    write_json_stratum(os, c, c.strata[i]);
  }
  os << "]}\n";
}

// ---------- text

void write_text_head(std::ostream& os, const Comparison& c, const CompareOptions& opt) {
  os << "slipbench report --compare " << c.key_names << (opt.file.empty() ? "" : ": " + opt.file)
     << "\n";
  os << "  " << c.runs.size() << " runs, settings: ";
  for (std::size_t k = 0; k < c.settings.size(); ++k)
    os << (k ? ", " : "") << c.settings[k] << (static_cast<int>(k) == c.base ? " (baseline)" : "");
  os << "\n  pairs: the same replicate";
  if (!c.other_grid.empty()) os << " and the same values of the other grid keys";
  os << "; inside d* = ok with d_bound_ratio <= 1; envelope = ok with envelope_ratio <= 1\n";
  os << "  paired tests against the baseline: b/c = pairs where only the baseline / only the "
        "setting succeeded,\n  exact McNemar p; d_ult ratio = setting / baseline over the pairs "
        "where both are ok, median with its\n  order-statistic CI (95%, or the coverage shown "
        "where n is too small), exact sign-test p\n";
}

std::string stratum_label(const Comparison& c, const CmpStratum& st) {
  if (st.cells.empty()) return "all runs";
  std::string l;
  for (std::size_t k = 0; k < c.keys.size(); ++k)
    l += (l.empty() ? "" : ", ") + c.keys[k].name + " = " + c.keys[k].cells[st.cells[k]].label;
  return l;
}

// One stratum: a line per setting (width `w` for the setting's column),
// then a line per setting paired with the baseline.
void write_text_stratum(std::ostream& os, const Comparison& c, const CmpStratum& st,
                        std::size_t w) {
  os << "\n" << stratum_label(c, st) << " (" << st.runs << " runs)\n";
  os << "  " << pad("setting", w) << pad("runs", 7) << pad("ok", 8) << pad("in d*", 8)
     << pad("envelope", 10) << pad("d_ult p50", 11) << pad("d_ult p95", 11) << pad("corner p50", 12)
     << pad("u_max p50", 11) << pad("sat", 8) << "cpu ms p50\n";
  for (std::size_t k = 0; k < st.settings.size(); ++k) {
    const SettingFigures& f = st.settings[k];
    os << "  " << pad(c.settings[k], w) << pad(std::to_string(f.runs), 7) << pad(pct(f.ok), 8)
       << pad(pct(f.inside), 8) << pad(pct(f.env), 10) << pad(g4(f.d_ult_p50), 11)
       << pad(g4(f.d_ult_p95), 11) << pad(g4(f.corner_p50), 12) << pad(g4(f.u_max_p50), 11)
       << pad(pct(f.sat_mean), 8) << g4(1e3 * f.cpu_p50) << "\n";
  }
  for (const Paired& p : st.paired) {
    os << "  " << c.settings[p.setting] << " vs " << c.settings[c.base] << ": " << p.pairs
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

void write_compare_text(std::ostream& os, const Comparison& c, const CompareOptions& opt) {
  write_text_head(os, c, opt);
  std::size_t w = 8;
  for (const auto& t : c.settings) w = std::max(w, t.size() + 2);
  for (const CmpStratum& st : c.strata) write_text_stratum(os, c, st, w);
}

// The pairs of the overall row (pair_groups over every run), in the
// baseline runs' file order.
ComparePairs compare_pairs_of(const Comparison& c) {
  std::vector<const CmpRun*> all;
  for (const CmpRun& r : c.runs) all.push_back(&r);
  ComparePairs out;
  out.baseline = c.settings[static_cast<std::size_t>(c.base)];
  out.settings = c.settings;
  for (int k = 0; k < static_cast<int>(c.settings.size()); ++k) {
    if (k == c.base) continue;
    std::vector<std::pair<long, long>> pairs;
    for (const auto& [key, ab] : pair_groups(all, c.base, k))
      if (ab.first && ab.second) pairs.emplace_back(ab.first->row, ab.second->row);
    std::sort(pairs.begin(), pairs.end());
    out.pairs.push_back(std::move(pairs));
  }
  return out;
}

}  // namespace

}  // namespace slipbench::report_detail

namespace slipbench {

void write_compare(std::ostream& os, const ResultsReader& in, const CompareOptions& opt) {
  const report_detail::Comparison c = report_detail::read_comparison(in, opt);
  if (opt.json)
    report_detail::write_compare_json(os, c, opt);
  else
    report_detail::write_compare_text(os, c, opt);
}

ComparePairs compare_pairs(const ResultsReader& in, const CompareOptions& opt) {
  return report_detail::compare_pairs_of(report_detail::read_comparison(in, opt));
}

}  // namespace slipbench
