// The study report of docs/INTERFACE.md "Report" (`slipbench report`, the end of
// `slipbench run`).
//
// Contract of write_report:
//   - A headline: among runs on smooth paths (path.kind circle, spline or line,
//     or a rhombus with path.fillet > 0) that ended ok with Assumption 1 held,
//     how many stayed inside Lemma 1's ball (bound_ratio ≤ 1), with a 95%
//     Clopper–Pearson interval; then the total run count and outcome counts.
//   - Per stratum of ReportOptions::by (default: path.kind, "eps decade",
//     "v_star bin"), in the JSON and the full text: runs; counts per
//     outcome; among ok runs the fraction inside the ball (NaN bound_ratio
//     counts as outside) with its 95% Clopper–Pearson interval,
//     p50/p95/p99/max of bound_ratio and p95 of d_ult (NaN excluded), the
//     fraction with assumption1_held; and the three worst runs of the
//     stratum by the stored runs' rule "lemma1" (io/run_ranking.hpp,
//     docs/INTERFACE.md 4.4: ok runs outside the ball or the envelope by
//     envelope_ratio, then runs not ok by outcome, then the other ok runs by
//     bound_ratio; ties by lower index).
//   - Stratum keys: "contact.eps" / "eps decade" bin by decade ("rigid" for
//     ε = 0, "1e-06" for ε in [1e-6, 1e-5)); "controller.v_star" / "v_star
//     bin" are binned; any other /runs field: text as is, numbers with at
//     most 8 distinct values one stratum each, otherwise binned. Bins span
//     the study's distribution of the key where it is bounded (uniform,
//     loguniform, truncnormal), else the file's values, widened to edges at
//     multiples of a round width (a quarter of the range rounded up to 1, 2,
//     2.5 or 5 × 10^k; the last bin closed). NaN numbers form a stratum
//     "NaN" (sorted last). Strata are sorted by key, numerically for
//     numbers, bins and decades ("rigid" first).
//   - Grid keys: every grid(...) key of the stored study that `by` lacks is
//     put in front of it (one stratum per setting), unless the file holds a
//     single setting: no table pools the settings a paired study compares.
//     write_compare does the same with the grid keys it does not compare.
//   - Not a sample (the file's strategy chose its runs: falsify's CMA-ES,
//     estimate's subset simulation; not run's sample, falsify --method
//     random or estimate --method crude): a line says so and every share
//     and interval becomes a count (text), null (JSON).
//   - An unknown key throws InputError naming it; a file lacking a field the
//     report needs throws InputError.
//   - Then Lemma 1's envelope on the same runs: how many kept
//     envelope_ratio ≤ 1 (the lemma's statement at every t, where the ball is
//     only its limit), and how many runs outside the ball are unconverged
//     (transient_ratio > 0.01: the envelope's transient term was above 1 % of
//     the ball when the ultimate window began, so bound_ratio may not be
//     ultimate; n/a for files without transient_ratio).
//   - json = true prints the same as one JSON object (NaN and ±inf as null),
//     whatever `full` is: every stratum, in stratum order.
//   - Text: the preface, the headline, the outcome counts and the envelope
//     lines, broken at spaces so that no line is wider than 100 columns; then
//     the strata.
//       full = true: every stratum, two lines each, in stratum order (wide).
//       full = false, the default, sized for a terminal (at most about 40
//       lines of at most 100 columns on any study; the full table has two
//       lines of ~110 columns per stratum, 96 strata in the default study):
//       only the strata that fail most, one line each. Each of three counts
//       ranks the strata: the ok runs outside the ball (bound_ratio not
//       <= 1: NaN is outside, as in the headline), the ok runs outside the
//       envelope (envelope_ratio not <= 1) and the runs not ok. Ties go to
//       the larger failing share (of the ok runs; of all runs for not ok),
//       then to the stratum order. Shown: the union of the top four of each
//       ranking, leaving out strata whose count is 0, so at most 12 rows and
//       always the stratum with the most runs outside the ball. Counts rank,
//       not shares, because a share of a few runs says little (the full
//       table has the shares and their intervals). Rows are ordered by
//       (outside the ball, outside the envelope, not ok), most first, ties
//       in stratum order; if no stratum fails, one line says so. Each row:
//       the stratum's keys (labels cut to fit, ending in ".."), runs, the
//       three counts, the largest bound_ratio and as many of its three
//       worst runs as fit. Then a `slipbench replay` line for the first
//       row's worst run, and one line saying how many strata are not shown,
//       that --full lists them all, and `slipbench plot FILE OUTDIR` for
//       figures. `file` names the results file in those commands
//       ("RESULTS.h5" if it is empty or too long for the line).
// Rows are read in blocks; a few numbers per run are kept in memory.
// (The implementation: src/report/, one file per concern, listed in
// report_internal.hpp.)
//
// write_report and write_compare read every row (ResultsReader::read) before
// they write to `os`, so a damaged file throws InputError (results_file.hpp)
// with nothing written. Thread-safety: `in` is used as ResultsReader allows
// (not concurrently on one reader); clopper_pearson and quantile are pure.
// docs/INTERFACE.md 7.
#pragma once

#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

#include "slipbench/io/results_file.hpp"
#include "slipbench/stats/statistics.hpp"

namespace slipbench {

/// What write_report prints (the options of `slipbench report`).
struct ReportOptions {
  std::vector<std::string> by;  ///< stratum keys; empty: the default three
  bool json = false;
  /// Lines printed before the headline (a strategy's own result, e.g.
  /// falsify's best run), and a member `"name": value` added to the JSON.
  std::vector<std::string> preface;
  std::string json_extra;
  /// Text: every stratum instead of the compact table (the JSON always has all).
  bool full = false;
  /// The results file's name, for the replay and plot commands the text suggests.
  std::string file;
};

/// Whether the runs of a file of strategy `strategy` (its attribute) are a
/// sample of the study's distributions, so that shares of them estimate
/// probabilities (the contract's "Not a sample"; slipbench.plot asks the same
/// through _core.is_sample_strategy).
bool is_sample_strategy(const std::string& strategy);

/// Writes the report of `in` to `os` (see the contract above).
void write_report(std::ostream& os, const ResultsReader& in, const ReportOptions& opt);

/// The strata of one key by the rules above ("Stratum keys"), as the
/// report forms them: `labels` in the report's order, `of_row` each /runs
/// row's label in file order (slipbench.plot's heat map needs them per
/// run). Throws InputError for an unknown key, as the report does.
struct KeyStrata {
  std::vector<std::string> of_row, labels;
};
KeyStrata key_strata(const ResultsReader& in, const std::string& key);

/// The ok runs (outcome ok) outside `field` <= 1 (bound_ratio: the ball;
/// envelope_ratio: the envelope) as the report counts them: a NaN is
/// outside. Per cell of the stratum keys `keys` (any number, strata by the
/// rules above: `labels[k]` is key k's strata in the report's order), and
/// in all: `ok` and `outside` hold one count per cell, row-major (the last
/// key varies fastest; one cell if `keys` is empty). Of the ok runs, `nan`,
/// `inf` (+inf) and `nonpositive` (<= 0) count the values a log axis cannot
/// draw (slipbench.plot's histograms and heat map take their numbers from
/// here). Throws InputError for an unknown key, a `field` that is not a
/// numeric /runs field, or a file without outcome.
struct OutsideCounts {
  std::vector<std::vector<std::string>> labels;  ///< per key
  std::vector<long> ok, outside;                 ///< per cell
  long total_ok = 0, total_outside = 0, nan = 0, inf = 0, nonpositive = 0;
};
OutsideCounts outside_counts(const ResultsReader& in, const std::string& field,
                             const std::vector<std::string>& keys);

/// `report --compare KEY[,KEY...]`: the settings (value combinations) of the
/// compared keys, paired by the /runs field replicate and the other grid
/// keys (common random numbers, sampling.hpp). Per stratum (by; default
/// path.kind, path_smoothness) and over all runs: each setting's ok rate,
/// inside-d* rate (ok and d_bound_ratio <= 1), envelope-kept rate (ok and
/// envelope_ratio <= 1), d_ult p50/p95, corner_dev, u_max, sat_fraction and
/// CPU; then each setting against the baseline on its pairs: exact McNemar
/// tests on ok and inside-d*, and the median paired ratio of d_ult over the
/// pairs where both runs are ok, with its distribution-free 95 % CI (its
/// actual coverage when too few pairs reach 95 %) and the exact sign test
/// (src/stats/paired_stats.hpp). --by keys must be shared by the runs of a pair.
/// Throws InputError (one line) for an unknown key, a key the file does not
/// vary, an unknown baseline, runs without pairs, ambiguous pairs, or a --by
/// key that differs within a pair.
struct CompareOptions {
  std::vector<std::string> keys;  ///< the compared keys (a setting: their values)
  std::string baseline;           ///< the baseline setting's label; empty: the first setting
  std::vector<std::string> by;    ///< strata; empty: path.kind, path_smoothness
  bool json = false;
  std::string file;  ///< the results file's name, for the text header
};
void write_compare(std::ostream& os, const ResultsReader& in, const CompareOptions& opt);

/// The pairs write_compare's overall row tests (slipbench.plot's paired
/// scatter draws them), read and checked as write_compare does (the same
/// InputErrors): the baseline's label, every setting's label in order of
/// first appearance in /runs, and per setting other than the baseline (in
/// that order) its pairs as (the baseline run's /runs row, the setting's
/// run's row), rows counted from 0, in the baseline runs' row order.
struct ComparePairs {
  std::string baseline;
  std::vector<std::string> settings;
  std::vector<std::vector<std::pair<long, long>>> pairs;
};
ComparePairs compare_pairs(const ResultsReader& in, const CompareOptions& opt);

}  // namespace slipbench
