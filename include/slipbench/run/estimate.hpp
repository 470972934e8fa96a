// `slipbench estimate`: the probability of a rare event of a /runs metric
// (issue "Adaptive studies" 3).
//
//   p = P(METRIC > THRESHOLD and, with --require lemma1, Lemma 1's
//         requirements held)               (or METRIC < THRESHOLD)
// over the study's distributions.
//
// Methods:
//   subset  subset simulation (src/search/subset.hpp) in the standard normal
//           space of the study's random keys: u_d = Φ(z_d) is a key's
//           quantile (the scenario map of sampling.hpp). Choice keys are
//           strata: every combination of their options runs its own subset
//           simulation (a choice key's coordinate then draws inside its
//           option, e.g. the log-uniform of choice(0, loguniform(...))), and
//           p = Σ P(stratum)·p_stratum, Var = Σ P(stratum)²·Var_stratum.
//   crude   plain Monte Carlo: --per-level N uniform points; p = k/N with its
//           Clopper-Pearson interval.
// Where no sample reaches the event (a stratum, or all of it), or the budget
// runs out first, the result is an approximate 95 % upper bound that its
// simulations support (SubsetSimulation::upper_bound), never a number that
// looks like an estimate. An event that is not rare (at least N·p0 of the
// first N points) ends at level 0: that is crude Monte Carlo, said so
// (EstimateStratum::not_rare) with its Clopper–Pearson interval.
//
// Output (strategy "estimate ..."): every simulation in /runs with columns
// stratum, level, chain (−1: level 0) and weight, the probability a point of
// its level stands for (P(stratum)·Π_{i<level} p_i / N; a level's seeds are
// rows of the level before, so level 0's weights sum to 1); /levels: per stratum and level the
// threshold, the conditional probability, the points above it, γ and the level's CoV. Reproducible
// and resumable as every strategy (the engine, src/run/engine.hpp); blocking
// and thread-safe as run_study (runner.hpp). docs/INTERFACE.md 2.9, 4.6, 7.5.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "slipbench/io/results_file.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// --method, parsed once: the estimate dispatches on this, not on the word.
enum class EstimateMethod { kSubset, kCrude };
/// Throws InputError ("--method 'X': expected subset or crude").
EstimateMethod estimate_method(const std::string& word);

/// The options of `slipbench estimate` (docs/INTERFACE.md 2.9). check_estimate
/// fills metric, greater and threshold from `event` and checks the rest.
struct EstimateOptions {
  std::string event;  ///< as given: "METRIC > X" (also >=, <, <=)
  std::string metric;
  bool greater = true;
  double threshold = 0;
  bool require_lemma1 = true;
  std::string method = "subset";  ///< subset or crude
  double p0 = 0.1;                ///< conditional probability of a level, in (0, 0.5]
  long per_level =
      1000;  ///< points per level N: subset in [10, 1e6] with N·p0 ≥ 2; crude [10, 1e7]
  /// At most this many simulations in all (0: no limit). A subset estimate
  /// that runs out is reported as not estimated, with the bound its levels
  /// support; crude Monte Carlo takes min(per_level, budget) points.
  long budget = 0;
};

/// One stratum (a combination of the choice keys' options) of an estimate.
struct EstimateStratum {
  std::string label;  ///< e.g. "path.kind=circle, contact.eps=0"
  double weight = 1;  ///< its probability
  bool reached = false;
  double p = 0, cov = 0, upper = 0;
  long simulations = 0;
  int levels = 0;
  bool stalled = false;  ///< not reached: the thresholds stalled below the event's
  double max_value = 0;  ///< the largest metric value seen (event direction)
  /// The event is not rare here: at least N·p0 of level 0's points are in
  /// it, so the estimate is crude Monte Carlo on those N points, with its
  /// Clopper–Pearson 95 % interval ci_lo, ci_hi.
  bool not_rare = false;
  double ci_lo = 0, ci_hi = 0;
  bool finished = true;  ///< false: the budget ran out before this stratum ended
};

/// What an estimation found (the JSON of `estimate --json`, docs/INTERFACE.md
/// 7.5).
struct EstimateResult {
  EstimateOptions options;
  bool reached = false;  ///< every stratum reached the event
  double p = 0;          ///< Σ over reached strata
  double cov = 0;
  double upper = 0;             ///< approximate 95 % upper bound (strata not reached added)
  double ci_lo = 0, ci_hi = 0;  ///< crude (or one stratum not rare): Clopper-Pearson 95 %
  long simulations = 0;
  bool budget_exhausted = false;  ///< --budget ran out: not an estimate (see upper)
  bool not_rare = false;          ///< every stratum is not_rare
  std::vector<EstimateStratum> strata;
};

/// Parses --event into o.metric / o.greater / o.threshold and checks the
/// options against the study. Throws InputError naming the option.
void check_estimate(const Study& study, EstimateOptions& o);

/// The strategy text (the file's `strategy` attribute).
std::string estimate_strategy(const EstimateOptions& o);

/// Runs the estimation into ro.out (checking `o` first, as check_estimate;
/// shards are refused). Throws as run_study. `run_summary`, if given,
/// receives the engine's summary.
EstimateResult estimate(const Study& study, EstimateOptions o, const RunOptions& ro,
                        RunSummary* run_summary = nullptr);

/// The result a finished estimate file `path` holds, computed as the run
/// that wrote it did: its options read back from the file's strategy text
/// (estimate_strategy), its study from /study, its rows told back to the
/// strategy (retell_finished). nullopt for a file of another strategy or an
/// unfinished one (an interrupted estimate has no result yet). Throws
/// InputError for a damaged file.
std::optional<EstimateResult> summarize_estimate(const ResultsReader& r, const std::string& path);

}  // namespace slipbench
