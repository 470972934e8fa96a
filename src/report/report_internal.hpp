// The report's internals (the public part is include/slipbench/report/report.hpp),
// shared by its files, one concern each:
//   strata.cpp       stratum keys: the key columns, their cells, key_strata,
//                    outside_counts;
//   aggregate.cpp    the runs read into the headline counts and per-stratum
//                    aggregates (Report, build);
//   text_layout.cpp  number formatting, the text's line wrapping and tables;
//   json.cpp         the report as one JSON object;
//   compare.cpp      report --compare (write_compare, compare_pairs);
//   report.cpp       write_report.
// In namespace report_detail so that these short names (Report, Stratum, pad)
// cannot collide with the rest of the library now that they are no longer
// private to one file.
#pragma once

#include <cstddef>
#include <iosfwd>
#include <limits>
#include <map>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "io/row_schema_internal.hpp"
#include "io/run_ranking.hpp"
#include "slipbench/io/results_file.hpp"
#include "slipbench/report/report.hpp"
#include "slipbench/stats/statistics.hpp"
#include "util/text.hpp"

namespace slipbench::report_detail {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// The derived keys of report.hpp "Stratum keys" (contact.eps by decade,
/// controller.v_star in four bins), which --by also accepts by these names.
inline const std::string kEpsDecade = "eps decade", kVstarBin = "v_star bin";

// ---------- number formatting (text_layout.cpp)

// gN ("%.*g", "-" for NaN), g4 and shortest (std::to_chars) are the
// library's one set of number formatters (src/util/text.hpp), which the
// Python page binds too.
using text::g4;
using text::gN;
using text::shortest;
/// `s` padded with spaces to `w` bytes; never cut.
std::string pad(const std::string& s, std::size_t w);

// ---------- stratum keys (strata.cpp)

/// One value of a stratum key: its label, and the number it sorts by
/// (cell order: by number, NaN last, then by label).
struct Cell {
  double num;
  std::string label;
};

/// How a key's values become cells (report.hpp "Stratum keys"): text as is,
/// by decade, four equal-width bins, decided from the values (kAuto: one
/// cell per number if at most 8 distinct, otherwise bins), or one cell per
/// distinct number however many (kEach: a grid key's settings, never pooled).
enum class Mode { kText, kDecade, kBins, kAuto, kEach };

/// One stratum key's column over the runs, filled row by row by add_value,
/// then classify() assigns the cells.
struct KeyColumn {
  std::string name;  // as given
  int field = -1;
  Mode mode = Mode::kAuto;
  bool grid_added = false;  // a grid key the report added to --by (dropped if it has one cell)
  // The study's support of the field (NaN: unbounded or unknown): bins span it.
  double range_lo = kNaN, range_hi = kNaN;
  std::vector<double> num;  // per run (numeric fields)
  std::vector<int> text;    // per run: id into texts (text fields)
  std::vector<std::string> texts;
  std::unordered_map<std::string, int> text_ids;
  // Filled by classify(): the key's cells in sorted order and each run's cell.
  std::vector<Cell> cells;
  std::vector<int> cell_of_run;
};

/// The label of a key's NaN value ("continuous" for controller.rate, "exact"
/// for the controller's m_hat, Ic_hat, Iw_hat, otherwise "NaN"): text.hpp's.
using text::nan_label;

/// The key `name` (blanks around it ignored; "eps decade" and "v_star bin"
/// accepted) resolved against the /runs fields, its column still empty.
/// Throws InputError for an unknown field (with valid_names_hint) or a
/// decade/bin key whose field is text.
KeyColumn resolve_key(const RowSchema& s, std::string name);

/// A short list of valid names after an unknown `name`, for an error message.
std::string valid_names_hint(const RowSchema& s, const std::string& name);

/// What the stored study says of its keys (empty if its text does not
/// parse): the grid(...) keys that are /runs fields, in study order (their
/// settings are what a paired study compares, so no table pools them), and
/// each bounded distribution's support (uniform, loguniform, truncnormal),
/// from which a key's bins are cut (report.hpp "Stratum keys").
struct StudyKeys {
  std::vector<std::string> grid;
  std::map<std::string, std::pair<double, double>> range;
};
StudyKeys study_keys(const ResultsReader& in);
/// Sets each key's range_lo/range_hi from the study's support of its field.
void apply_ranges(std::vector<KeyColumn>& keys, const RowSchema& s, const StudyKeys& sk);
/// Puts the grid keys `grid` that `keys` lacks in front of `keys`, named as
/// the study names them (grid_added; numbers kEach, one cell per setting).
void add_grid_keys(std::vector<KeyColumn>& keys, const RowSchema& s,
                   const std::vector<std::string>& grid);
/// Removes the grid_added keys whose values are all one cell (classified):
/// a single setting mixes nothing.
void drop_single_grid_keys(std::vector<KeyColumn>& keys);
/// Appends the value of `k`'s field in `row` to its column.
void add_value(KeyColumn& k, const RowSchema& s, const unsigned char* row);

/// Fills k.cells (sorted) and k.cell_of_run (an index into k.cells per
/// value added) by k.mode. Only bins may hold no run: all four are cells.
void classify(KeyColumn& k);

// ---------- per-stratum aggregates (aggregate.cpp)

/// The counts of one stratum (one combination of cells).
struct Stratum {
  std::vector<int> cells;  // per key
  long runs = 0, ok = 0, inside = 0, a1 = 0;
  long env_kept = 0;           // ok runs with envelope_ratio <= 1 (the compact text only)
  std::vector<long> outcomes;  // per outcome display position
  std::vector<double> br, d_ult;
  std::vector<RunRank> worst;  // the kWorst worst so far, worst first
};

/// A stratum's figures among its ok runs (NaN where it has none).
struct Figures {
  ClopperPearson ci;
  double inside_frac, p50, p95, p99, max, d_ult_p95, a1_frac;
};
Figures figures(const Stratum& s);

/// Everything the report prints, text or JSON.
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
  // The runs are a sample of the study's distributions (strategy "sample"):
  // only then do shares and their intervals estimate something. A search's
  // or an estimate's runs were chosen (docs/INTERFACE.md "Report").
  bool sample = true;
  std::string method;  // the strategy's first word ("falsify", "estimate") when not a sample
  std::vector<Stratum> strata;  // sorted
};

/// Reads every row of `in` into the report (stratified by opt.by). Throws
/// InputError for a missing field or an unknown key, before anything is
/// written anywhere.
Report build(const ResultsReader& in, const ReportOptions& opt);

// ---------- output (text_layout.cpp, json.cpp)

/// The run indices of `w`, joined by `sep`.
std::string worst_list(const std::vector<RunRank>& w, const char* sep);

/// The report as text (opt.preface, opt.full, opt.file).
void write_text(std::ostream& os, const Report& rep, const ResultsMeta& meta,
                const ReportOptions& opt);

/// `x` as a JSON number, null for NaN and ±inf.
std::string json_num(double x);

/// The report as one JSON object; `json_extra` ("name": value) is added
/// after the headline members if not empty.
void write_json(std::ostream& os, const Report& rep, const ResultsMeta& meta,
                const std::string& json_extra);

}  // namespace slipbench::report_detail
