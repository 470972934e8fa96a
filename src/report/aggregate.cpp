// The runs of a results file read into the report's counts: the headline
// (Lemma 1 on the runs of its own setting), the outcome totals and the
// per-stratum aggregates. Rows are read in blocks; a few numbers per run
// are kept in memory.

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "report/report_internal.hpp"
#include "slipbench/model/law.hpp"
#include "slipbench/model/path.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/util/error.hpp"

namespace slipbench::report_detail {

namespace {

constexpr std::size_t kWorst = 3;

// What the strata need of one run.
struct Run {
  long index;
  int outcome;  // id into the outcome table
  bool ok, a1;
  double bound_ratio, d_ult, envelope_ratio;
};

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

// The /runs fields the report reads; -1 for the optional ones a file may
// lack (older formats).
struct Fields {
  int index, outcome, br, d_ult, a1, kind, fillet, env;
  int smooth, transient;
  // Lemma 1 is a theorem for the paper's law only (docs/MODEL.md 5b): other
  // laws' runs are measured against the same ball by report --compare, not
  // counted in the headline. Files before format 4 hold the paper's law only.
  int law;
  // Lemma 1's own setting (docs/MODEL.md 6c) also needs the linear contact
  // law, the exact model and continuous noise-free control; files before
  // 0.5 hold only such runs.
  int model, rate, hat[3], truth[3];
};

Fields find_fields(const ResultsReader& in) {
  const RowSchema& s = in.schema();
  auto need = [&](const std::string& name) {
    const int f = s.find(name);
    if (f < 0) throw InputError("report: the results file has no /runs field '" + name + "'");
    return f;
  };
  auto field = [&](const char* name) { return in.has_field(name) ? s.find(name) : -1; };
  Fields f;
  // In this order: the first missing one is the one the error names.
  f.index = need("index");
  f.outcome = need("outcome");
  f.br = need("bound_ratio");
  f.d_ult = need("d_ult");
  f.a1 = need("assumption1_held");
  f.kind = need("path.kind");
  f.fillet = need("path.fillet");
  f.env = need("envelope_ratio");
  f.smooth = field("path_smoothness");
  f.transient = field("transient_ratio");
  f.law = field("controller.law");
  f.model = field("contact.model");
  f.rate = field("controller.rate");
  const char* hat[3] = {"controller.m_hat", "controller.Ic_hat", "controller.Iw_hat"};
  const char* truth[3] = {"robot.m", "robot.Ic", "robot.Iw"};
  for (int h = 0; h < 3; ++h) f.hat[h] = field(hat[h]), f.truth[h] = field(truth[h]);
  return f;
}

// rep.by: the keys' names, as resolved (blanks trimmed) and as the grid
// keys were added or dropped.
void set_by_from_keys(Report& rep) {
  rep.by.clear();
  for (const KeyColumn& k : rep.keys) rep.by.push_back(k.name);
}

// opt.by without blank entries (the default three if none is left),
// resolved into the report's key columns, after the study's grid keys that
// --by lacks (report.hpp: a table never pools a grid key's settings).
void resolve_by(Report& rep, const RowSchema& s, const ReportOptions& opt,
                const std::vector<std::string>& grid) {
  rep.by = opt.by;
  rep.by.erase(std::remove_if(rep.by.begin(), rep.by.end(),
                              [](const std::string& b) {
                                return b.find_first_not_of(" \t") == std::string::npos;
                              }),
               rep.by.end());
  if (rep.by.empty()) rep.by = {"path.kind", kEpsDecade, kVstarBin};
  for (const std::string& b : rep.by) rep.keys.push_back(resolve_key(s, b));
  add_grid_keys(rep.keys, s, grid);
  set_by_from_keys(rep);
}

// Counts one row toward the headline and the left-out runs.
void count_headline(Report& rep, const RowSchema& s, const Fields& f, const unsigned char* row,
                    const Run& run) {
  const bool paper_law = f.law < 0 || find_law(s.text(row, f.law)) == kPena2014;
  const bool linear = f.model < 0 || s.text(row, f.model) == "linear";
  bool exact = true;
  for (int h = 0; h < 3; ++h)
    if (f.hat[h] >= 0 && f.truth[h] >= 0) {
      const double hat = s.number(row, f.hat[h]);
      exact = exact && (std::isnan(hat) || hat == s.number(row, f.truth[h]));
    }
  const bool continuous = f.rate < 0 || std::isnan(s.number(row, f.rate));
  const bool theorem = paper_law && linear && exact && continuous;
  rep.other_laws += !paper_law;
  rep.friction_limited += !linear;
  rep.model_mismatch += !exact;
  rep.sampled += !continuous;
  rep.left_out += !theorem;
  if (!(run.ok && run.a1 && theorem)) return;
  const PathClass pc = f.smooth >= 0
                           ? path_class(smoothness_from_name(s.text(row, f.smooth)))
                           : legacy_path_class(s.text(row, f.kind), s.number(row, f.fillet));
  const bool env = s.number(row, f.env) <= 1;
  if (pc == PathClass::kSmooth) {
    ++rep.head_n;
    if (run.bound_ratio <= 1) ++rep.head_k;
    rep.head_env += env;
  } else if (pc == PathClass::kFilleted) {
    ++rep.fillet_n;
    if (run.bound_ratio <= 1) ++rep.fillet_k;
    rep.fillet_env += env;
  }
  if (pc != PathClass::kSharp && !(run.bound_ratio <= 1) && f.transient >= 0 &&
      s.number(row, f.transient) > 0.01)
    ++rep.unconverged;
}

// Sets the outcomes' display order: the simulator's (ResultsReader::read
// refuses a row whose outcome is not one of them), not the order met.
void order_outcomes(Report& rep, const std::vector<std::string>& outcome_of_id) {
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
}

// Classifies the keys and gathers the runs into rep.strata, in cell order.
void fill_strata(Report& rep, const std::vector<Run>& runs) {
  for (KeyColumn& k : rep.keys) classify(k);
  drop_single_grid_keys(rep.keys);
  set_by_from_keys(rep);
  std::map<std::vector<int>, Stratum> strata;  // ordered by the sorted cells
  std::vector<Outcome> outcome_of;             // display position → outcome
  for (const std::string& n : rep.outcome_names) outcome_of.push_back(outcome_from_name(n));
  std::vector<int> cells(rep.keys.size());
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const Run& r = runs[i];
    for (std::size_t j = 0; j < rep.keys.size(); ++j) cells[j] = rep.keys[j].cell_of_run[i];
    Stratum& st = strata[cells];
    if (st.outcomes.empty()) st.cells = cells, st.outcomes.assign(rep.outcome_names.size(), 0);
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
    // The rule that picks a sampled study's stored runs (lemma1_rank), so
    // the "worst runs" a stratum names are the ones a reader finds stored.
    keep_worst(st.worst, lemma1_rank(r.index, outcome_of[pos], r.bound_ratio, r.envelope_ratio));
  }
  for (auto& [c, st] : strata) rep.strata.push_back(std::move(st));
}

}  // namespace

}  // namespace slipbench::report_detail

namespace slipbench {

bool is_sample_strategy(const std::string& strategy) {
  // Independent draws from the study's distributions: `run`'s sample, and
  // the uniform points of falsify --method random and estimate --method
  // crude. CMA-ES and subset simulation choose their points from the runs
  // before them.
  return strategy.empty() || strategy.rfind("sample", 0) == 0 ||
         strategy.rfind("falsify method=random ", 0) == 0 ||
         strategy.rfind("estimate method=crude ", 0) == 0;
}

}  // namespace slipbench

namespace slipbench::report_detail {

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

Report build(const ResultsReader& in, const ReportOptions& opt) {
  const RowSchema& s = in.schema();
  const Fields f = find_fields(in);
  Report rep;
  rep.has_transient = f.transient >= 0;
  {
    const std::string& strategy = in.meta().strategy;
    rep.sample = is_sample_strategy(strategy);
    const auto method = strategy.find("method=");
    if (!rep.sample && method != std::string::npos)
      rep.method = strategy.substr(0, strategy.find(' ')) + " (" +
                   strategy.substr(method + 7, strategy.find(' ', method) - method - 7) + ")";
    else if (!rep.sample)
      rep.method = strategy.substr(0, strategy.find(' '));
  }
  const StudyKeys sk = study_keys(in);
  resolve_by(rep, s, opt, sk.grid);
  apply_ranges(rep.keys, s, sk);

  std::vector<std::string> outcome_of_id;
  std::unordered_map<std::string, int> outcome_id;
  std::vector<Run> runs;
  // in.rows() comes from the file: reserve no more than a million up front.
  runs.reserve(static_cast<std::size_t>(std::min<long>(in.rows(), 1L << 20)));
  in.for_each_row([&](const unsigned char* row, long) {
    const std::string out = s.text(row, f.outcome);
    auto [it, fresh] = outcome_id.try_emplace(out, static_cast<int>(outcome_of_id.size()));
    if (fresh) outcome_of_id.push_back(out);
    const Run run{static_cast<long>(s.number(row, f.index)),
                  it->second,
                  out == "ok",
                  s.number(row, f.a1) != 0,
                  s.number(row, f.br),
                  s.number(row, f.d_ult),
                  s.number(row, f.env)};
    runs.push_back(run);
    count_headline(rep, s, f, row, run);
    for (KeyColumn& k : rep.keys) add_value(k, s, row);
  });
  rep.total = static_cast<long>(runs.size());
  order_outcomes(rep, outcome_of_id);
  fill_strata(rep, runs);
  return rep;
}

}  // namespace slipbench::report_detail
