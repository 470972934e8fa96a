// The one-line and JSON summaries of the adaptive strategies, shared by the
// command line (falsify, estimate, report) and the Python bindings, so that
// both say the same thing in the same words (README "From Python").
#pragma once

#include <string>
#include <vector>

#include "slipbench/io/results_file.hpp"
#include "slipbench/report/report.hpp"
#include "slipbench/run/estimate.hpp"
#include "slipbench/run/falsify.hpp"
#include "slipbench/run/runner.hpp"

namespace slipbench {

/// printf-formats v ("%.6g" by default); "n/a" for NaN.
std::string fmt(double v, const char* f = "%.6g");

/// falsify's result in words: the best value, its run, the counter-examples.
std::string falsify_line(const FalsifySummary& f);

/// falsify's result as the JSON member `"falsify": {...}` (docs/INTERFACE.md
/// "falsify --json").
std::string falsify_json(const FalsifySummary& f);

/// estimate's result in words: the event's probability (or the bound, when
/// no sample reached it or the budget ran out), per stratum if several.
std::string estimate_words(const EstimateResult& r);

/// The JSON object of `estimate --json`: the event, p, CoV, bounds, strata,
/// the output and whether the estimation was interrupted.
std::string estimate_json(const EstimateResult& r, const RunSummary& sum, const std::string& out);

/// `runs` (e.g. the file's stored trajectories) in the order the file's
/// rule ranks them, worst (most important) first: rank_rule_for its
/// strategy (run/stored_runs.hpp; docs/INTERFACE.md 4.4): a falsification's
/// by its objective in its direction, an estimate's by its event's metric,
/// any other file's by Lemma 1 (ok runs outside the ball or envelope, then
/// runs not ok by outcome, then the other ok runs). Runs the file has no row
/// for are left out. Reads /runs.
std::vector<long> rank_runs(const ResultsReader& r, const std::vector<long>& runs);

/// The file's stored trajectories worst first: the order it records
/// (ResultsReader::trajectory_order), or for a file written before that,
/// rank_runs of them.
std::vector<long> stored_runs_worst_first(const ResultsReader& r);

/// Report options for the results file `r` (opened from `path`): the
/// result of a search or estimate first, as preface lines and a JSON member
/// (falsify's best run; estimate's p with its CoV and bound, recomputed from
/// the file by summarize_estimate, or why there is none), so the report says
/// what the file is before it counts its runs; plain options for a sample.
ReportOptions report_options_for(const ResultsReader& r, const std::string& path, bool json);

}  // namespace slipbench
