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
  l += g4(a);
  l += ", ";
  l += g4(b);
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

void cells_of_bins(const KeyColumn& k, Unsorted& u) {
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (const double v : k.num)
    if (!std::isnan(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  const double w = (hi - lo) / 4;
  // One cell when all values are equal: four bins of zero width say nothing.
  const int nbins = lo < hi ? 4 : (lo == hi ? 1 : 0);
  for (int b = 0; b < nbins; ++b) {
    const double a = lo + b * w, e = b == nbins - 1 ? hi : lo + (b + 1) * w;
    u.cells.push_back({a, bin_label(a, e, b == nbins - 1)});
  }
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
  if (mode == Mode::kAuto) {
    for (const double v : k.num) {
      if (!std::isnan(v)) distinct.insert(v);
      if (distinct.size() > kMaxDistinct) break;
    }
    mode = distinct.size() > kMaxDistinct ? Mode::kBins : Mode::kAuto;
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
  report_detail::KeyColumn k = report_detail::resolve_key(s, key);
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
