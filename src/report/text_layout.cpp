// The report as text (report.hpp "Text"): number formatting, lines broken
// to fit a terminal, the head, and the two stratum tables (--full's and
// the compact default).

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "report/report_internal.hpp"

namespace slipbench::report_detail {

// ---------- formatting

std::string pad(const std::string& s, std::size_t w) {
  return s.size() >= w ? s : s + std::string(w - s.size(), ' ');
}

std::string worst_list(const std::vector<RunRank>& w, const char* sep) {
  std::string o;
  for (const RunRank& r : w) o += (o.empty() ? "" : sep) + std::to_string(r.index);
  return o;
}

namespace {

constexpr std::size_t kWidth = 100;        // columns the text is made to fit (but --full's table)
constexpr std::size_t kTopPerRanking = 4;  // compact table: strata taken from each ranking
constexpr std::size_t kMinKeyWidth = 5;    // compact table: key columns are not cut below this
constexpr std::size_t kWorstRoom = 2 + 6;  // compact table: room kept for one 6-digit worst run
const std::string kFilePlaceholder = "RESULTS.h5";

std::string outcome_list(const std::vector<std::string>& names, const std::vector<long>& counts) {
  std::string o;
  for (std::size_t i = 0; i < names.size(); ++i)
    if (counts[i]) o += (o.empty() ? "" : ", ") + names[i] + " " + std::to_string(counts[i]);
  return o.empty() ? "none" : o;
}

// text::share with its Clopper–Pearson interval (NaN for n = 0, where
// text::share prints no interval).
std::string share(long k, long n) {
  const ClopperPearson ci = clopper_pearson(k, n);
  return text::share(k, n, ci.lo, ci.hi);
}

// ---------- line layout

// `s` cut to at most `w` bytes, ending in ".." when cut; never inside a
// UTF-8 character (a label from the file may hold any text).
std::string cut(const std::string& s, std::size_t w) {
  if (s.size() <= w) return s;
  if (w < 3) return s.substr(0, w);
  std::size_t n = w - 2;
  while (n > 0 && (static_cast<unsigned char>(s[n]) & 0xC0) == 0x80) --n;
  return s.substr(0, n) + "..";
}

// Writes one line (no '\n') as put_wrapped does.
void put_wrapped_line(std::ostream& os, std::string line) {
  const std::size_t lead = line.find_first_not_of(' ');
  const std::string indent = std::string(lead == std::string::npos ? 0 : lead, ' ') + "  ";
  for (;;) {
    if (line.size() <= kWidth) {
      os << line << "\n";
      return;
    }
    // After a clause ("; ") if one ends in the line's second half, so
    // that a number stays with its words; otherwise at the last space.
    const std::size_t clause = line.rfind("; ", kWidth - 1);
    const std::size_t brk =
        clause != std::string::npos && clause >= kWidth / 2 ? clause + 1 : line.rfind(' ', kWidth);
    const std::size_t next = brk == std::string::npos ? brk : line.find_first_not_of(' ', brk);
    if (brk == std::string::npos || brk < indent.size() || next == std::string::npos) {
      os << cut(line, kWidth) << "\n";
      return;
    }
    std::string piece = line.substr(0, brk);
    piece.erase(piece.find_last_not_of(' ') + 1);
    os << piece << "\n";
    line = indent + line.substr(next);
  }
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
    put_wrapped_line(os, text.substr(start, nl - start));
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

// ---------- the head

// The runs left out of the headline, when some are (docs/MODEL.md 6c: the
// lemma's own setting only; say what is left out), or "".
std::string left_out_note(const Report& rep) {
  if (rep.left_out == 0) return "";
  if (rep.left_out == rep.other_laws)
    return "\n  (runs of controller.law = pena2014 only, whose theorem it is;\n  the " +
           std::to_string(rep.other_laws) + " runs of other laws: report --compare controller.law)";
  std::string why;
  auto add = [&](long n, const char* what) {
    if (n > 0) why += (why.empty() ? "" : ", ") + std::to_string(n) + " " + what;
  };
  add(rep.other_laws, "of other laws");
  add(rep.friction_limited, "with friction-limited contact");
  add(rep.model_mismatch, "with a controller model unlike the robot");
  add(rep.sampled, "with sampled-data control");
  return "\n  (Lemma 1's own setting only: pena2014, linear contact, exact model,\n  continuous "
         "noise-free control; " +
         std::to_string(rep.left_out) + " runs left out:\n  " + why +
         "; report --compare shows them)";
}

// "k of n runs (p %, 95 % CI [..])" for a sample; the count alone for the
// runs a search or an estimate chose, of which a share estimates nothing.
std::string share_or_count(const Report& rep, long k, long n) {
  return rep.sample ? share(k, n) : std::to_string(k) + " of " + std::to_string(n) + " runs";
}

std::string headline(const Report& rep) {
  std::ostringstream os;  // (a chain of + here makes GCC 12 warn falsely, -Wrestrict)
  if (!rep.sample)
    os << "Not a sample: " << rep.method << " chose these " << rep.total
       << " runs, so they are counted,\n  and no share or interval of them estimates a "
          "probability (the file's result is above).\n";
  os << "Lemma 1 holds in " << share_or_count(rep, rep.head_k, rep.head_n)
     << " on smooth paths\n  (circle, spline, line) with Assumption 1 held and outcome ok";
  std::string h = os.str();
  if (rep.head_n == 0) h += " (no such runs)";
  if (rep.fillet_n > 0)
    h += "\n  and in " + share_or_count(rep, rep.fillet_k, rep.fillet_n) +
         " on filleted rhombi\n  (curvature jumps at the tangent points)";
  return h + left_out_note(rep);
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
                      share_or_count(rep, rep.head_env, rep.head_n) + "\n  on smooth paths";
    if (rep.fillet_n > 0)
      env +=
          ", and in " + share_or_count(rep, rep.fillet_env, rep.fillet_n) + " on filleted rhombi";
    put_wrapped(os, env);
    if (rep.has_transient)
      put_wrapped(os, "Unconverged: " + std::to_string(rep.unconverged) +
                          " of the runs outside the ball (envelope transient > 1% of the ball at "
                          "t_ult)");
  }
}

// The cell labels of stratum `st`, one per key.
std::vector<std::string> stratum_labels(const Report& rep, const Stratum& st) {
  std::vector<std::string> labels;
  for (std::size_t j = 0; j < rep.keys.size(); ++j)
    labels.push_back(rep.keys[j].cells[st.cells[j]].label);
  return labels;
}

// ---------- --full: every stratum, two lines each

void write_full_strata(std::ostream& os, const Report& rep) {
  if (rep.sample)
    os << "\nPer stratum, among ok runs: inside = share with bound_ratio <= 1 (95% "
          "Clopper-Pearson\n"
          "CI), br = bound_ratio quantiles, d_ult p95, A1 held = share with Assumption 1 held.\n\n";
  else
    os << "\nPer stratum, among ok runs: inside = the count with bound_ratio <= 1 (no interval:\n"
          "not a sample), br = bound_ratio quantiles, d_ult p95, A1 held = share with Assumption "
          "1\n"
          "held.\n\n";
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
    os << line1(stratum_labels(rep, st), std::to_string(st.runs), outs[i],
                worst_list(st.worst, ", "))
       << "\n";
    // Not a sample: the count inside, no interval (share_or_count).
    const std::string ci = st.ok && rep.sample ? "[" + g4(f.ci.lo) + ", " + g4(f.ci.hi) + "]" : "-";
    const std::string inside = rep.sample ? g4(f.inside_frac) : std::to_string(st.inside);
    os << line2({std::to_string(st.ok), inside, ci, g4(f.p50), g4(f.p95), g4(f.p99), g4(f.max),
                 g4(f.d_ult_p95), g4(f.a1_frac)})
       << "\n";
  }
}

// ---------- the compact default: the strata that fail most, one line each
// (report.hpp says which and why)

// The three counts each stratum is ranked by.
struct Counts {
  long out_ball, out_env, not_ok;
};

// The strata shown (indices into rep.strata), in row order.
std::vector<std::size_t> failing_rows(const Report& rep, const std::vector<Counts>& c) {
  const std::size_t n = rep.strata.size();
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
  return rows;
}

// The compact table's columns: the keys (cut to fit), the figures
// right-aligned, then as many of the stratum's worst runs as fit.
class CompactTable {
 public:
  CompactTable(const Report& rep, const std::vector<Counts>& c,
               const std::vector<std::size_t>& rows)
      : rep_(rep), nk_(rep.keys.size()), nw_(kHeads.size()), kw_(nk_) {
    for (std::size_t k = 0; k < kHeads.size(); ++k) nw_[k] = kHeads[k].size();
    for (const std::size_t i : rows) {
      const Stratum& st = rep.strata[i];
      vals_.push_back({std::to_string(st.runs), std::to_string(c[i].not_ok),
                       std::to_string(c[i].out_ball), std::to_string(c[i].out_env),
                       g4(figures(st).max)});
      for (std::size_t k = 0; k < kHeads.size(); ++k)
        nw_[k] = std::max(nw_[k], vals_.back()[k].size());
    }
    heads_ = rep.by;
    key_widths(rows);
    if (too_wide()) {
      // Short headers first ("law" for controller.law): a cut header names
      // nothing, and two keys of one section would read the same ("contro..").
      for (std::string& h : heads_) h = short_head(h);
      key_widths(rows);
    }
    fit_keys();
  }

  // The table's lines, the header first (no rule).
  std::vector<std::string> lines(const std::vector<std::size_t>& rows) const {
    std::vector<std::string> out = {row(heads_, kHeads, nullptr)};
    for (std::size_t r = 0; r < rows.size(); ++r) {
      const Stratum& st = rep_.strata[rows[r]];
      out.push_back(row(stratum_labels(rep_, st), vals_[r], &st.worst));
    }
    return out;
  }

 private:
  inline static const std::vector<std::string> kHeads = {"runs", "not ok", "out ball", "out env",
                                                         "br max"};

  // A key's header without its section ("controller.law" -> "law") and a
  // derived key's without its suffix ("eps decade" -> "eps").
  static std::string short_head(const std::string& h) {
    if (h == kEpsDecade) return "eps";
    if (h == kVstarBin) return "v_star";
    const auto dot = h.rfind('.');
    return dot == std::string::npos ? h : h.substr(dot + 1);
  }

  void key_widths(const std::vector<std::size_t>& rows) {
    for (std::size_t j = 0; j < nk_; ++j) {
      kw_[j] = heads_[j].size();
      for (const std::size_t i : rows)
        kw_[j] = std::max(kw_[j], rep_.keys[j].cells[rep_.strata[i].cells[j]].label.size());
    }
  }

  std::size_t keys_width() const {
    std::size_t w = 2 * (nk_ - 1);
    for (const std::size_t k : kw_) w += k;
    return w;
  }
  std::size_t figures_width() const {
    std::size_t w = 0;
    for (const std::size_t n : nw_) w += 2 + n;
    return w;
  }
  bool too_wide() const { return keys_width() + figures_width() + kWorstRoom > kWidth; }

  // Too wide: narrow the widest key column, one column at a time.
  void fit_keys() {
    while (too_wide()) {
      const auto widest = std::max_element(kw_.begin(), kw_.end());
      if (*widest <= kMinKeyWidth) break;
      --*widest;
    }
  }

  // One line: `worst` null for the header.
  std::string row(const std::vector<std::string>& labels, const std::vector<std::string>& v,
                  const std::vector<RunRank>* worst) const {
    std::string l;
    for (std::size_t j = 0; j < nk_; ++j)
      l += (j ? "  " : "") + pad(cut(labels[j], kw_[j]), kw_[j]);
    for (std::size_t k = 0; k < v.size(); ++k)
      l += "  " + std::string(nw_[k] - std::min(nw_[k], v[k].size()), ' ') + v[k];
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
  }

  const Report& rep_;
  std::vector<std::string> heads_;  // the key columns' headers
  std::size_t nk_;
  std::vector<std::vector<std::string>> vals_;  // per row: the figures
  std::vector<std::size_t> nw_, kw_;            // widths: figures, keys
};

void write_compact_strata(std::ostream& os, const Report& rep, const std::string& file) {
  const std::size_t n = rep.strata.size();
  std::vector<Counts> c(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Stratum& st = rep.strata[i];
    c[i] = {st.ok - st.inside, st.ok - st.env_kept, st.runs - st.ok};
  }
  const std::vector<std::size_t> rows = failing_rows(rep, c);
  os << "\n";
  if (rows.empty()) {
    put_wrapped(os, "No stratum has runs not ok, or ok runs outside the ball or the envelope.");
  } else {
    put_wrapped(os, "Strata that fail most (" + std::to_string(rows.size()) + " of " +
                        std::to_string(n) + "): up to " + std::to_string(kTopPerRanking) +
                        " each with the most out ball, out env, not ok runs.");
    put_wrapped(os,
                "out ball, out env: ok runs whose bound_ratio, envelope_ratio is not <= 1 (NaN "
                "counts as out)");
    const std::vector<std::string> lines = CompactTable(rep, c, rows).lines(rows);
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
  auto strata = [](std::size_t k) { return std::to_string(k) + (k == 1 ? " stratum" : " strata"); };
  const std::size_t omitted = n - rows.size();
  os << with_file(file, [&](const std::string& f) {
    return (omitted ? strata(omitted) + " not shown (--full lists all " + std::to_string(n) + ")"
                    : "--full: every stratum's figures") +
           "; figures: slipbench plot " + f + " OUTDIR";
  }) << "\n";
}

}  // namespace

void write_text(std::ostream& os, const Report& rep, const ResultsMeta& meta,
                const ReportOptions& opt) {
  write_head(os, rep, meta, opt.preface);
  if (rep.strata.empty()) return;
  if (opt.full)
    write_full_strata(os, rep);
  else
    write_compact_strata(os, rep, opt.file);
}

}  // namespace slipbench::report_detail
