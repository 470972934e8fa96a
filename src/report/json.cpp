// The report as one JSON object (report.hpp: every stratum, NaN and ±inf
// as null).

#include <cmath>
#include <ostream>
#include <string>
#include <vector>

#include "report/report_internal.hpp"
#include "util/text.hpp"

namespace slipbench::report_detail {

using text::json_str;

std::string json_num(double x) {
  return std::isfinite(x) ? shortest(x) : "null";
}

namespace {

// "[lo, hi]" (appended piece by piece: a chain of + here makes GCC 12 warn
// falsely, -Wrestrict).
std::string json_pair(double lo, double hi) {
  std::string s = "[";
  s += json_num(lo);
  s += ", ";
  s += json_num(hi);
  s += "]";
  return s;
}

std::string json_outcomes(const Report& rep, const std::vector<long>& counts) {
  std::string o = "{";
  for (std::size_t i = 0; i < rep.outcome_names.size(); ++i)
    o += (i ? ", " : "") + json_str(rep.outcome_names[i]) + ": " + std::to_string(counts[i]);
  return o + "}";
}

// The members before "by": the run counts, the outcomes and the headlines.
void write_json_head(std::ostream& os, const Report& rep, const ResultsMeta& meta,
                     const std::string& json_extra) {
  // Not a sample: counts only, fraction and interval null (report.hpp).
  const double frac = rep.head_n && rep.sample
                          ? static_cast<double>(rep.head_k) / static_cast<double>(rep.head_n)
                          : kNaN;
  const ClopperPearson hci = clopper_pearson(rep.head_k, rep.head_n);
  const double ffrac = rep.fillet_n && rep.sample
                           ? static_cast<double>(rep.fillet_k) / static_cast<double>(rep.fillet_n)
                           : kNaN;
  auto ci = [&](const ClopperPearson& c) {
    return rep.sample ? json_pair(c.lo, c.hi) : std::string("null");
  };
  const ClopperPearson fci = clopper_pearson(rep.fillet_k, rep.fillet_n);
  os << "{\"runs\": " << rep.total << ", \"runs_planned\": " << meta.runs_planned
     << ", \"shard\": " << json_str(meta.shard)
     << ", \"complete\": " << (meta.complete ? "true" : "false")
     << ", \"sample\": " << (rep.sample ? "true" : "false")
     << ",\n \"outcomes\": " << json_outcomes(rep, rep.outcome_totals)
     << ",\n \"headline\": {\"inside\": " << rep.head_k << ", \"n\": " << rep.head_n
     << ", \"other_law_runs\": " << rep.other_laws << ", \"left_out\": {\"runs\": " << rep.left_out
     << ", \"other_laws\": " << rep.other_laws << ", \"friction_limited\": " << rep.friction_limited
     << ", \"model_mismatch\": " << rep.model_mismatch << ", \"sampled\": " << rep.sampled
     << "}, \"fraction\": " << json_num(frac) << ", \"ci\": " << ci(hci)
     << "},\n \"headline_filleted\": {\"inside\": " << rep.fillet_k << ", \"n\": " << rep.fillet_n
     << ", \"fraction\": " << json_num(ffrac) << ", \"ci\": " << ci(fci)
     << "},\n \"headline_envelope\": {\"kept\": " << rep.head_env << ", \"n\": " << rep.head_n
     << "}, \"headline_filleted_envelope\": {\"kept\": " << rep.fillet_env
     << ", \"n\": " << rep.fillet_n << "}, \"unconverged_outside\": "
     << (rep.has_transient ? std::to_string(rep.unconverged) : std::string("null"))
     << (json_extra.empty() ? "" : ",\n " + json_extra);
}

void write_json_stratum(std::ostream& os, const Report& rep, const Stratum& st) {
  const Figures f = figures(st);
  os << "{\"key\": {";
  for (std::size_t j = 0; j < rep.keys.size(); ++j)
    os << (j ? ", " : "") << json_str(rep.by[j]) << ": "
       << json_str(rep.keys[j].cells[st.cells[j]].label);
  os << "}, \"runs\": " << st.runs << ", \"outcomes\": " << json_outcomes(rep, st.outcomes)
     << ", \"ok\": " << st.ok << ", \"inside\": " << st.inside
     << ", \"inside_fraction\": " << json_num(rep.sample ? f.inside_frac : kNaN)
     << ", \"inside_ci\": " << (rep.sample ? json_pair(f.ci.lo, f.ci.hi) : std::string("null"))
     << ", \"bound_ratio\": {\"p50\": " << json_num(f.p50) << ", \"p95\": " << json_num(f.p95)
     << ", \"p99\": " << json_num(f.p99) << ", \"max\": " << json_num(f.max)
     << "}, \"d_ult_p95\": " << json_num(f.d_ult_p95)
     << ", \"assumption1_held_fraction\": " << json_num(f.a1_frac) << ", \"worst\": ["
     << worst_list(st.worst, ", ") << "]}";
}

}  // namespace

void write_json(std::ostream& os, const Report& rep, const ResultsMeta& meta,
                const std::string& json_extra) {
  write_json_head(os, rep, meta, json_extra);
  os << ",\n \"by\": [";
  for (std::size_t j = 0; j < rep.by.size(); ++j) os << (j ? ", " : "") << json_str(rep.by[j]);
  os << "],\n \"strata\": [";
  for (std::size_t i = 0; i < rep.strata.size(); ++i) {
    os << (i ? ",\n  " : "\n  ");
    write_json_stratum(os, rep, rep.strata[i]);
  }
  os << (rep.strata.empty() ? "]}\n" : "\n ]}\n");
}

}  // namespace slipbench::report_detail
