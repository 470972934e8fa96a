// How the runs of a results file are ranked: the rule that picks the
// trajectories a file stores (docs/INTERFACE.md 4.4), the order in which
// they are listed (Python's attrs["slipbench"]["trajectories"], the plot),
// and the report's per-stratum "worst runs". One rule per question a file
// asks: a sampled study's is Lemma 1 (is the error inside the ball and its
// envelope?), a falsification's its objective, an estimate's its event.
#pragma once

#include <string>

#include "slipbench/io/row_schema.hpp"
#include "slipbench/sim/simulation.hpp"

namespace slipbench {

/// A run as a ranking sees it: lower `group` first; within a group larger
/// `a` first, then larger `b` (NaN after every number in both), then the
/// lower index. Made by lemma1_rank or rank_key, compared by ranks_worse.
struct RunRank {
  long index;
  int group;
  double a, b;
};

/// The group of runs a rule never stores (a falsification's runs that broke
/// its requirements or have no value); they rank after every other group.
inline constexpr int kNeverStored = 1000;

/// Strict weak order "a ranks before b" (a is the worse run, the one more
/// worth storing): see RunRank.
bool ranks_worse(const RunRank& a, const RunRank& b);

/// The position of a failed outcome in the severity order (0 the most
/// severe): left_tube, diverged, nonfinite, singular_command, chattering,
/// integrator_failure, step_limit, time_limit, invalid_scenario. ok: -1.
int outcome_severity(Outcome o);

/// Lemma 1's ranking of a sampled study (the rule "lemma1"):
///  1. ok runs outside the ball (bound_ratio > 1, or NaN, as the report
///     counts) or outside the envelope (envelope_ratio > 1), by
///     envelope_ratio descending (NaN after the numbers: how far outside is
///     unknown), then bound_ratio descending (NaN last), then index;
///  2. runs not ok, by outcome_severity, then index;
///  3. the other ok runs (inside both), by bound_ratio descending.
RunRank lemma1_rank(long index, Outcome outcome, double bound_ratio, double envelope_ratio);

/// Lemma 1's requirements on a /runs row (outcome ok, Assumption 1 and 4
/// held, sat_fraction = 0). The fields are looked up at their positions in
/// RowSchema::standard(), so `s` must begin with standard()'s fields (as
/// with_columns() and ResultsReader::schema() do).
bool lemma1_requirements_held(const RowSchema& s, const unsigned char* row);

/// A ranking rule bound to a /runs schema.
struct RankRule {
  enum class Kind {
    kLemma1,     ///< lemma1_rank of the row
    kObjective,  ///< falsify: the objective in its direction; runs that broke
                 ///< the requirements (if required) or have no value: kNeverStored
    kEvent,      ///< estimate: the event's metric in its direction, runs that
                 ///< broke the requirements (if required) or have no value after
  };
  Kind kind = Kind::kLemma1;
  int field = -1;            ///< the objective or metric (kObjective, kEvent)
  bool larger_first = true;  ///< the direction: max / `>` events
  bool require_lemma1 = false;
  int f_br = -1, f_env = -1;  ///< bound_ratio, envelope_ratio (kLemma1)
  /// The name stored as /trajectories' `rule`: lemma1, objective, event.
  const char* name() const;
};

/// The rule "lemma1" for rows of `s`.
RankRule lemma1_rule(const RowSchema& s);

/// Run `row`'s place in `rule`'s ranking.
RunRank rank_key(const RankRule& rule, const RowSchema& s, const unsigned char* row);

}  // namespace slipbench
