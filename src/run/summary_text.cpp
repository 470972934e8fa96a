#include "run/summary_text.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "io/row_schema_internal.hpp"
#include "run/stored_runs.hpp"
#include "slipbench/run/estimate.hpp"
#include "util/text.hpp"

namespace slipbench {

std::string fmt(double v, const char* f) {
  if (std::isnan(v)) return "n/a";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string falsify_line(const FalsifySummary& f) {
  std::ostringstream os;
  const char* dir = f.minimize ? "min " : "max ";
  if (f.best_index < 0) {
    os << "no evaluation kept the requirements (" << (f.require_lemma1 ? "lemma1" : "none")
       << ") in " << f.evaluations << " evaluations: no " << dir << f.objective;
    return os.str();
  }
  os << dir << f.objective << " = " << fmt(f.best_value, "%.6g") << " at run " << f.best_index
     << " (replay it) after " << f.evaluations << " evaluations; "
     << (f.require_lemma1 ? "requirements held" : "no requirements");
  if (!std::isnan(f.threshold)) {
    os << "\n"
       << f.counterexamples << " counter-examples (" << f.objective << (f.minimize ? " < " : " > ")
       << fmt(f.threshold) << " with the requirements held)";
    if (f.first_counterexample > 0)
      os << ", the first after " << f.first_counterexample
         << (f.first_counterexample == 1 ? " evaluation" : " evaluations");
    if (f.counterexamples > 0)
      os << "; " << f.unconverged << " of them unconverged (envelope transient > 1% of the ball)";
  }
  if (f.best_unconverged) os << "\nthe best run is unconverged: its transient had not decayed";
  return os.str();
}

std::string falsify_json(const FalsifySummary& f) {
  auto num = [](double x) { return std::isfinite(x) ? text::exact(x) : std::string("null"); };
  std::ostringstream os;
  os << "\"falsify\": {\"objective\": \"" << f.objective << "\", \"direction\": \""
     << (f.minimize ? "min" : "max") << "\", \"require\": \""
     << (f.require_lemma1 ? "lemma1" : "none") << "\", \"method\": \"" << f.method
     << "\", \"budget\": " << f.budget << ", \"evaluations\": " << f.evaluations
     << ", \"best\": " << num(f.best_value)
     << ", \"run\": " << (f.best_index >= 0 ? std::to_string(f.best_index) : "null")
     << ", \"requirements_held\": " << (f.best_index >= 0 ? "true" : "false")
     << ", \"threshold\": " << num(f.threshold) << ", \"counterexamples\": " << f.counterexamples
     << ", \"first_counterexample\": "
     << (f.first_counterexample > 0 ? std::to_string(f.first_counterexample) : "null")
     << ", \"unconverged\": " << f.unconverged
     << ", \"best_unconverged\": " << (f.best_unconverged ? "true" : "false") << "}";
  return os.str();
}

std::vector<long> rank_runs(const ResultsReader& r, const std::vector<long>& runs) {
  const RowSchema& s = r.schema();
  const RankRule rule = rank_rule_for(r.meta().strategy, s);
  std::vector<RunRank> v;
  r.for_each_row([&](const unsigned char* row, long) {
    const long k = s.index(row);
    if (std::find(runs.begin(), runs.end(), k) != runs.end()) v.push_back(rank_key(rule, s, row));
  });
  std::sort(v.begin(), v.end(), ranks_worse);
  std::vector<long> out;
  for (const RunRank& x : v) out.push_back(x.index);
  return out;
}

std::vector<long> stored_runs_worst_first(const ResultsReader& r) {
  std::vector<long> order = r.trajectory_order();
  if (order.empty()) order = rank_runs(r, r.trajectory_indices());
  return order;
}

ReportOptions report_options_for(const ResultsReader& r, const std::string& path, bool json) {
  ReportOptions ro;
  ro.json = json;
  const std::string& strategy = r.meta().strategy;
  if (strategy.rfind("falsify", 0) == 0) {
    const FalsifySummary f = summarize_falsify(r);
    ro.preface.push_back("falsify (" + f.method + "): " + falsify_line(f));
    ro.json_extra = falsify_json(f);
  } else if (strategy.rfind("estimate ", 0) == 0) {
    const std::optional<EstimateResult> e = summarize_estimate(r, path);
    if (e) {
      std::string words = estimate_words(*e);
      while (!words.empty() && words.back() == '\n') words.pop_back();
      ro.preface.push_back("estimate (" + e->options.method + "): " + words);
      RunSummary sum;
      sum.written = e->simulations;
      ro.json_extra = "\"estimate\": " + estimate_json(*e, sum, path);
    } else {
      ro.preface.push_back(
          "estimate: the file is unfinished, so it holds no estimate yet (resume the estimate "
          "to finish it)");
    }
  }
  return ro;
}

std::string estimate_words(const EstimateResult& r) {
  std::ostringstream os;
  const bool subset = estimate_method(r.options.method) == EstimateMethod::kSubset;
  const std::string ev = "P(" + r.options.metric + (r.options.greater ? " > " : " < ") +
                         fmt(r.options.threshold) +
                         (r.options.require_lemma1 ? " and Lemma 1's requirements held)" : ")");
  if (r.budget_exhausted && subset) {
    os << ev << ": not estimated: the budget of " << r.options.budget
       << " simulations ran out; p < " << fmt(r.upper, "%.3g")
       << " (approximate 95% bound from the levels finished)\n";
  } else if (r.reached) {
    const bool crude = !subset || r.not_rare;
    os << ev << " = " << fmt(r.p, "%.4g") << ", CoV " << fmt(r.cov, "%.3f") << " ("
       << (crude ? "crude Monte Carlo" : "subset simulation");
    if (crude && (!subset || r.strata.size() == 1))
      os << ", 95% CI [" << fmt(r.ci_lo, "%.4g") << ", " << fmt(r.ci_hi, "%.4g") << "]";
    os << ")\n";
    if (!subset && r.budget_exhausted)
      os << "  from " << r.simulations << " points, the budget (not --per-level "
         << r.options.per_level << ")\n";
    if (r.not_rare)
      os << "  the event is not rare (p >= p0 = " << fmt(r.options.p0)
         << " at level 0): subset simulation is crude Monte Carlo here\n";
    if (subset && !r.not_rare && r.cov > 0)
      os << "  crude Monte Carlo would need (1 - p)/(p CoV^2) = "
         << fmt((1 - r.p) / (r.p * r.cov * r.cov), "%.3g") << " simulations for this CoV\n";
  } else if (r.p > 0) {
    os << ev << ": " << fmt(r.p, "%.4g")
       << " from the strata that reached the event; some did not, so p < " << fmt(r.upper, "%.3g")
       << " (approximate 95% bound)\n";
  } else {
    os << ev << ": no sample reached the event; p < " << fmt(r.upper, "%.3g")
       << " (approximate 95% bound), not an estimate\n";
    for (const EstimateStratum& stt : r.strata)
      if (stt.stalled)
        os << "  " << (r.strata.size() > 1 ? stt.label + ": " : "")
           << "the levels' thresholds stalled (largest " << r.options.metric << " seen "
           << fmt(stt.max_value) << "): the event looks out of reach\n";
  }
  if (r.strata.size() > 1)
    for (const EstimateStratum& stt : r.strata)
      os << "  " << stt.label << " (weight " << fmt(stt.weight, "%.3g") << "): "
         << (!stt.finished ? "not finished (budget), p < " + fmt(stt.upper, "%.3g")
             : stt.reached ? fmt(stt.p, "%.4g") + ", CoV " + fmt(stt.cov, "%.3f") +
                                 (stt.not_rare ? " (not rare: crude Monte Carlo)" : "")
                           : "not reached, p < " + fmt(stt.upper, "%.3g"))
         << ", " << stt.simulations << " simulations\n";
  std::string s = os.str();
  if (!s.empty() && s.back() == '\n') s.pop_back();
  return s;
}

std::string estimate_json(const EstimateResult& r, const RunSummary& sum, const std::string& out) {
  using text::json_str;
  auto num = [](double x) { return std::isfinite(x) ? text::exact(x) : std::string("null"); };
  auto flag = [](bool b) { return b ? "true" : "false"; };
  std::ostringstream os;
  // An interrupted estimation has no result yet: its counts only, so that a
  // script reading --json still reads JSON (issue 21, point 9).
  const bool result = !sum.interrupted;
  os << "{\"event\": "
     << json_str(r.options.metric + (r.options.greater ? " > " : " < ") +
                 text::exact(r.options.threshold))
     << ", \"require\": \"" << (r.options.require_lemma1 ? "lemma1" : "none")
     << "\", \"method\": \"" << r.options.method << "\", \"budget\": "
     << (r.options.budget > 0 ? std::to_string(r.options.budget) : std::string("null"))
     << ", \"reached\": " << flag(result && r.reached)
     << ", \"p\": " << (result && r.reached ? num(r.p) : std::string("null"))
     << ", \"cov\": " << (result && r.reached ? num(r.cov) : std::string("null"))
     << ", \"upper\": " << (result ? num(r.upper) : std::string("null"))
     << ", \"not_rare\": " << flag(result && r.not_rare)
     << ", \"budget_exhausted\": " << flag(result && r.budget_exhausted)
     << ", \"simulations\": " << (result ? r.simulations : sum.written);
  if (result && (r.options.method == "crude" || (r.not_rare && r.strata.size() == 1)))
    os << ", \"ci\": [" << num(r.ci_lo) << ", " << num(r.ci_hi) << "]";
  os << ", \"strata\": [";
  for (std::size_t i = 0; result && i < r.strata.size(); ++i) {
    const EstimateStratum& st = r.strata[i];
    os << (i ? ", " : "") << "{\"stratum\": " << json_str(st.label)
       << ", \"weight\": " << num(st.weight) << ", \"reached\": " << flag(st.reached)
       << ", \"p\": " << num(st.p) << ", \"cov\": " << num(st.cov)
       << ", \"upper\": " << num(st.upper) << ", \"levels\": " << st.levels
       << ", \"stalled\": " << flag(st.stalled) << ", \"not_rare\": " << flag(st.not_rare);
    if (st.not_rare) os << ", \"ci\": [" << num(st.ci_lo) << ", " << num(st.ci_hi) << "]";
    os << ", \"finished\": " << flag(st.finished) << ", \"simulations\": " << st.simulations << "}";
  }
  os << "], \"out\": " << json_str(out) << ", \"interrupted\": " << flag(sum.interrupted)
     << ", \"wall_seconds\": " << fmt(sum.wall_seconds, "%.3f") << "}";
  return os.str();
}

}  // namespace slipbench
