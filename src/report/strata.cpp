// Stratum keys (report.hpp "Stratum keys"): a key resolved to its /runs
// field, its values collected run by run, then classified into sorted cells;
// key_strata and outside_counts, the strata and counts slipbench.plot draws.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "report/report_internal.hpp"
#include "slipbench/study/sampling.hpp"
#include "slipbench/study/study_file.hpp"
#include "slipbench/util/error.hpp"

namespace slipbench::report_detail {

namespace {

constexpr int kMaxDistinct = 8;  // more distinct numbers than this: four bins

// Cells are ordered by number (NaN last), then label, so that decades and
// bins sort numerically and texts alphabetically.
bool cell_less(const Cell& a, const Cell& b) {
  const bool an = std::isnan(a.num), bn = std::isnan(b.num);
  if (an != bn) return bn;
  if (!an && a.num != b.num) return a.num < b.num;
  return a.label < b.label;
}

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

std::string bin_label(double a, double b, bool last) {
  // Appended piece by piece: "[" + text, inlined here, makes GCC 12 warn
  // falsely (-Wrestrict).
  std::string l = "[";
  // Shortest: the edges are round (cells_of_bins), and 4 digits could give
  // two bins one label (1.000025 and 1.00005).
  l += shortest(a);
  l += ", ";
  l += shortest(b);
  l += last ? "]" : ")";
  return l;
}

// The cells of one key in the order they are first met, and each run's
// cell; classify() sorts them afterwards.
struct Unsorted {
  std::vector<Cell> cells;
  std::vector<int> of_run;
  int nan_cell = -1;

  // A cell created on first use; `slot` holds its id.
  int intern(int& slot, Cell c) {
    if (slot < 0) {
      slot = static_cast<int>(cells.size());
      cells.push_back(std::move(c));
    }
    return slot;
  }
  int nan_id(const std::string& key) { return intern(nan_cell, {kNaN, nan_label(key)}); }
};

void cells_of_text(const KeyColumn& k, Unsorted& u) {
  for (const std::string& t : k.texts) u.cells.push_back({0.0, t});
  for (std::size_t i = 0; i < u.of_run.size(); ++i) u.of_run[i] = k.text[i];
}

void cells_of_decades(const KeyColumn& k, Unsorted& u) {
  std::map<int, int> by_decade;
  int rigid = -1, negative = -1;
  for (std::size_t i = 0; i < u.of_run.size(); ++i) {
    const double v = k.num[i];
    if (std::isnan(v)) {
      u.of_run[i] = u.nan_id(k.name);
    } else if (v == 0) {
      u.of_run[i] = u.intern(rigid, {-HUGE_VAL, "rigid"});
    } else if (v < 0) {  // not a valid study value; shown rather than hidden
      u.of_run[i] = u.intern(negative, {-HUGE_VAL, "negative"});
    } else {
      const int d = decade_of(v);
      auto [it, fresh] = by_decade.try_emplace(d, static_cast<int>(u.cells.size()));
      if (fresh) u.cells.push_back({static_cast<double>(d), decade_label(d)});
      u.of_run[i] = it->second;
    }
  }
}

// `x` with 12 significant digits: lo + b·step without its rounding noise
// (0.06 rather than 0.060000000000000005), so labels and edges agree.
double round12(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.12g", x);
  return std::strtod(b, nullptr);
}

// The bin width: the smallest 1, 2, 2.5 or 5 × 10^k not below a quarter of
// the range, so that edges are round numbers a reader can quote.
double nice_step(double range) {
  const double w = range / 4;
  const double m = std::pow(10.0, std::floor(std::log10(w)));
  for (const double f : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (f * m >= w * (1 - 1e-9)) return f * m;
  return 10 * m;
}

void cells_of_bins(const KeyColumn& k, Unsorted& u) {
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (const double v : k.num)
    if (!std::isnan(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  // The distribution's support when the study bounds it (every shard and a
  // short file get the same bins), widened to the values if they leave it.
  if (std::isfinite(k.range_lo) && std::isfinite(k.range_hi) && lo <= hi)
    lo = std::min(lo, k.range_lo), hi = std::max(hi, k.range_hi);
  // One cell when all values are equal: bins of zero width say nothing.
  if (!(lo <= hi)) return;
  std::vector<double> edges;
  if (lo < hi && std::isfinite(hi - lo)) {
    const double step = nice_step(hi - lo);
    const double start = round12(std::floor(lo / step + 1e-9) * step);
    edges.push_back(start);
    for (int b = 1; edges.back() < hi && b <= 8; ++b) edges.push_back(round12(start + b * step));
    edges.back() = std::max(edges.back(), hi);
  } else {
    edges = {lo, hi};
  }
  const int nbins = static_cast<int>(edges.size()) - 1;
  for (int b = 0; b < nbins; ++b)
    u.cells.push_back({edges[b], bin_label(edges[b], edges[b + 1], b == nbins - 1)});
  for (std::size_t i = 0; i < u.of_run.size(); ++i) {
    const double v = k.num[i];
    if (std::isnan(v)) {
      u.of_run[i] = u.nan_id(k.name);
      continue;
    }
    // The largest bin whose lower edge is ≤ v, edges computed as labelled.
    int b = nbins - 1;
    while (b > 0 && v < u.cells[b].num) --b;
    u.of_run[i] = b;
  }
}

// A few distinct numbers: one cell each.
void cells_of_values(const KeyColumn& k, const std::set<double>& distinct, Unsorted& u) {
  std::map<double, int> id;
  for (const double v : distinct) {
    id[v] = static_cast<int>(u.cells.size());
    u.cells.push_back({v, shortest(v)});
  }
  for (std::size_t i = 0; i < u.of_run.size(); ++i)
    u.of_run[i] = std::isnan(k.num[i]) ? u.nan_id(k.name) : id.at(k.num[i]);
}

// Moves u's cells into k in cell order and maps each run's cell to its rank.
void sort_cells(KeyColumn& k, const Unsorted& u) {
  std::vector<int> order(u.cells.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return cell_less(u.cells[a], u.cells[b]); });
  std::vector<int> rank(u.cells.size());
  k.cells.clear();
  for (std::size_t r = 0; r < order.size(); ++r) {
    rank[order[r]] = static_cast<int>(r);
    k.cells.push_back(u.cells[order[r]]);
  }
  k.cell_of_run.resize(u.of_run.size());
  for (std::size_t i = 0; i < u.of_run.size(); ++i) k.cell_of_run[i] = rank[u.of_run[i]];
}

}  // namespace

void classify(KeyColumn& k) {
  Unsorted u;
  u.of_run.resize(k.mode == Mode::kText ? k.text.size() : k.num.size());
  Mode mode = k.mode;
  std::set<double> distinct;
  if (mode == Mode::kAuto || mode == Mode::kEach) {
    for (const double v : k.num) {
      if (!std::isnan(v)) distinct.insert(v);
      if (mode == Mode::kAuto && distinct.size() > kMaxDistinct) break;
    }
    if (mode == Mode::kAuto && distinct.size() > kMaxDistinct) mode = Mode::kBins;
  }
  if (mode == Mode::kText)
    cells_of_text(k, u);
  else if (mode == Mode::kDecade)
    cells_of_decades(k, u);
  else if (mode == Mode::kBins)
    cells_of_bins(k, u);
  else
    cells_of_values(k, distinct, u);
  sort_cells(k, u);
}

// The fields of the section the name was meant for, or the sections and
// the metric fields: the whole list would be a screenful.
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

StudyKeys study_keys(const ResultsReader& in) {
  StudyKeys out;
  try {
    const Study st = make_study(parse_study_text(in.meta().study_text, "/study"));
    for (std::size_t j = 0; j < st.keys.size(); ++j) {
      const Distribution& d = st.dists[j];
      if (in.schema().find(st.keys[j]) < 0) continue;
      if (d.kind == Distribution::Kind::kGrid) out.grid.push_back(st.keys[j]);
      double lo = NAN, hi = NAN;
      if (d.kind == Distribution::Kind::kUniform || d.kind == Distribution::Kind::kLogUniform)
        lo = d.params[0], hi = d.params[1];
      else if (d.kind == Distribution::Kind::kTruncNormal)
        lo = d.params[2], hi = d.params[3];
      if (std::isfinite(lo) && std::isfinite(hi)) out.range[st.keys[j]] = {lo, hi};
    }
  } catch (const InputError&) {
    // A stored study that is no longer valid (slipbench.plot draws such a
    // file without it): no grid keys known, bins from the values alone.
  }
  return out;
}

void apply_ranges(std::vector<KeyColumn>& keys, const RowSchema& s, const StudyKeys& sk) {
  for (KeyColumn& k : keys) {
    const auto it = sk.range.find(s.fields()[k.field].name);
    if (it != sk.range.end()) k.range_lo = it->second.first, k.range_hi = it->second.second;
  }
}

void add_grid_keys(std::vector<KeyColumn>& keys, const RowSchema& s,
                   const std::vector<std::string>& grid) {
  std::vector<KeyColumn> gkeys;
  for (const std::string& g : grid) {
    KeyColumn k = resolve_key(s, g);
    bool given = false;
    for (const KeyColumn& b : keys) given = given || b.field == k.field;
    if (given) continue;
    k.name = g;  // not "eps decade": a grid's settings are its own cells
    if (k.mode != Mode::kText) k.mode = Mode::kEach;
    k.grid_added = true;
    gkeys.push_back(std::move(k));
  }
  keys.insert(keys.begin(), std::make_move_iterator(gkeys.begin()),
              std::make_move_iterator(gkeys.end()));
}

void drop_single_grid_keys(std::vector<KeyColumn>& keys) {
  std::erase_if(keys, [](const KeyColumn& k) { return k.grid_added && k.cells.size() < 2; });
}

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

}  // namespace slipbench::report_detail

namespace slipbench {

KeyStrata key_strata(const ResultsReader& in, const std::string& key) {
  const RowSchema& s = in.schema();
  std::vector<report_detail::KeyColumn> one{report_detail::resolve_key(s, key)};
  report_detail::apply_ranges(one, s, report_detail::study_keys(in));
  report_detail::KeyColumn& k = one[0];
  in.for_each_row([&](const unsigned char* row, long) { report_detail::add_value(k, s, row); });
  report_detail::classify(k);
  KeyStrata out;
  for (const report_detail::Cell& c : k.cells) out.labels.push_back(c.label);
  out.of_row.reserve(k.cell_of_run.size());
  for (const int c : k.cell_of_run) out.of_row.push_back(out.labels[static_cast<std::size_t>(c)]);
  return out;
}

OutsideCounts outside_counts(const ResultsReader& in, const std::string& field,
                             const std::vector<std::string>& keys) {
  const RowSchema& s = in.schema();
  const int f = s.find(field);
  if (f < 0 || s.fields()[f].kind == RowField::Kind::kStr)
    throw InputError("report: '" + field + "' is not a numeric /runs field");
  if (s.find("outcome") < 0)
    throw InputError("report: the results file has no /runs field 'outcome'");
  std::vector<report_detail::KeyColumn> cols;
  for (const std::string& key : keys) cols.push_back(report_detail::resolve_key(s, key));
  report_detail::apply_ranges(cols, s, report_detail::study_keys(in));
  std::vector<char> ok;
  std::vector<double> v;
  in.for_each_row([&](const unsigned char* row, long) {
    ok.push_back(s.ok(row));
    v.push_back(s.number(row, f));
    for (report_detail::KeyColumn& k : cols) report_detail::add_value(k, s, row);
  });
  OutsideCounts out;
  std::size_t cells = 1;
  for (report_detail::KeyColumn& k : cols) {
    report_detail::classify(k);
    std::vector<std::string> labels;
    for (const report_detail::Cell& c : k.cells) labels.push_back(c.label);
    cells *= labels.size();
    out.labels.push_back(std::move(labels));
  }
  out.ok.assign(cells, 0);
  out.outside.assign(cells, 0);
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!ok[i]) continue;
    std::size_t cell = 0;
    for (const report_detail::KeyColumn& k : cols)
      cell = cell * k.cells.size() + static_cast<std::size_t>(k.cell_of_run[i]);
    const bool outside = !(v[i] <= 1);  // NaN: outside
    ++out.ok[cell];
    out.outside[cell] += outside;
    ++out.total_ok;
    out.total_outside += outside;
    out.nan += std::isnan(v[i]);
    out.inf += v[i] == HUGE_VAL;
    out.nonpositive += v[i] <= 0;
  }
  return out;
}

}  // namespace slipbench
