// `slipbench falsify`: search the study's parameter space for the worst value
// of a /runs metric (issue "Adaptive studies" 2), as S-TaLiRo and Breach do
// for signal requirements.
//
// The search space is the unit cube of the study's random keys (the scenario
// map of sampling.hpp: each key's distribution gives its range and scale;
// choice keys are discrete dimensions). Methods:
//   cmaes   CMA-ES with IPOP restarts (src/search/cmaes.hpp), one generation per
//           batch of the evaluation engine;
//   random  uniform random search (the baseline), batches of 64.
// Evaluation k is run `index` k; the budget is the total number of
// simulations and is never exceeded (the last generation is cut).
//
// Ranking: with --require lemma1 an evaluation keeps Lemma 1's hypotheses if
// its outcome is ok, Assumption 1 held, sat_fraction = 0 and Assumption 4
// holds on its path (assumption4_held: |κ| < 1/R everywhere; a sharp vertex
// breaks it). One that breaks them ranks below every one that keeps them
// (CMA-ES sees +inf). A NaN value ranks last too.
//
// A counter-example: an evaluation that keeps the requirements with the
// objective beyond `threshold` (default: 1 for a maximized *_ratio metric:
// envelope_ratio > 1 contradicts Lemma 1's envelope). Its transient_ratio
// says whether a bound_ratio above 1 may be an unfinished transient.
//
// Output (results file, strategy "falsify ..."): every evaluation in /runs in
// evaluation order with columns restart and generation; /search, one row per
// evaluation: the best value so far (keeping the requirements), its run, the
// value and whether it kept them; the trajectories of the best runs.
// Reproducible (same study text and seed: the same search on any thread
// count) and resumable (the engine replays the journal). Blocking and
// thread-safe as run_study (runner.hpp). docs/INTERFACE.md 2.8, 4.5, 7.4.
#pragma once

#include <cmath>
#include <string>

#include "slipbench/io/results_file.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// The options of `slipbench falsify` (docs/INTERFACE.md 2.8), checked by
/// check_falsify.
struct FalsifyOptions {
  std::string objective = "envelope_ratio";  ///< a numeric /runs field
  bool minimize = false;
  bool require_lemma1 = true;  ///< --require lemma1 (else none)
  long budget = 300;           ///< simulations, in [1, 1e8]
  std::string method = "cmaes";
  double threshold = NAN;  ///< NaN: 1 for a maximized *_ratio, else none
};

/// --method, parsed once: the search dispatches on this, not on the word.
enum class FalsifyMethod { kCmaes, kRandom };
/// Throws InputError ("--method 'X': expected cmaes or random").
FalsifyMethod falsify_method(const std::string& word);

/// What a falsification found (also recomputed from a file by summarize).
struct FalsifySummary {
  std::string objective;
  bool minimize = false, require_lemma1 = true;
  std::string method;
  long budget = 0;
  double threshold = NAN;
  long evaluations = 0;
  long best_index = -1;  ///< best evaluation keeping the requirements; -1: none did
  double best_value = NAN;
  long kept = 0;                   ///< evaluations keeping the requirements
  long counterexamples = 0;        ///< of them beyond the threshold
  long first_counterexample = -1;  ///< its evaluation count (k + 1), -1: none
  long unconverged = 0;            ///< counter-examples with transient_ratio > 0.01
  bool best_unconverged = false;
};

/// The strategy text of a search (the file's `strategy` attribute); a
/// --resume with other options is refused by the engine.
std::string falsify_strategy(const FalsifyOptions& o);
/// Parses a strategy text; false if it is not a falsification's.
bool parse_falsify_strategy(const std::string& text, FalsifyOptions& o);

/// Checks the options against the study (objective a numeric /runs field,
/// budget > 0, a known method, at least one random key, no grid sampler).
/// Throws InputError naming the option.
void check_falsify(const Study& study, const FalsifyOptions& o);

/// Runs the search into ro.out (checking `o` first, as check_falsify;
/// shards are refused). Throws as run_study. `run_summary`, if given,
/// receives the engine's summary.
FalsifySummary falsify(const Study& study, const FalsifyOptions& o, const RunOptions& ro,
                       RunSummary* run_summary = nullptr);

/// The summary of a falsification's results file (InputError if the file is
/// not one).
FalsifySummary summarize_falsify(const ResultsReader& in);

/// The value of falsify's and estimate's `require` option: true for
/// "lemma1", false for "none"; InputError naming `option` (`--require`, or
/// `require` from Python) otherwise.
bool parse_require(const std::string& value, const std::string& option);
/// The `require` value parse_require reads as `lemma1`: "lemma1" or "none".
inline const char* require_name(bool lemma1) {
  return lemma1 ? "lemma1" : "none";
}

}  // namespace slipbench
