// Which runs' trajectories a results file stores, and in which order
// (docs/INTERFACE.md 4.4): the best-ranked runs by the file's own rule
// (io/run_ranking.hpp: lemma1 for a sampled study, the objective for a
// falsification, the event for an estimate), going down the ranking and
// skipping every run within kStoredRunTolerance of one already chosen, so
// that a converged search does not store one point five times. The choice
// uses only the rows and the study (never threads, shards or resume), so a
// merge of shards makes the unsharded run's choice.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "io/run_ranking.hpp"
#include "slipbench/study/sampling.hpp"

namespace slipbench {

/// Two runs are near-duplicates when every coordinate of their points u in
/// the unit cube differs by less than this (the max-norm distance), they
/// take the same option of every choice key and (sampler = grid) the same
/// grid point. 0.01 is a percentile of each random key's distribution
/// (u is the quantile, docs/INTERFACE.md 3.4): two such runs are the same
/// scenario to a reader, while a converged CMA-ES search stores points far
/// closer than that. A sampled study is untouched in practice: N random
/// points hold about N²/2 · 0.02^d such pairs (2000 runs, d = 11: 4e-13).
inline constexpr double kStoredRunTolerance = 0.01;

/// The rule of a file made by `strategy` (its `strategy` attribute):
/// "falsify ..." the objective in its direction, "estimate ..." the event's
/// metric in its direction, anything else (sample, a plug-in strategy)
/// lemma1. A falsify/estimate text whose metric `s` lacks ranks by lemma1.
RankRule rank_rule_for(const std::string& strategy, const RowSchema& s);

/// The near-duplicate test above, for a study's points.
class PointSpace {
 public:
  explicit PointSpace(const Study& study);
  bool near(long ia, const std::vector<double>& ua, long ib, const std::vector<double>& ub) const;

 private:
  std::vector<std::size_t> options_;  ///< per dimension: a choice's option count, else 0
  long grid_runs_ = 0;                ///< sampler = grid: study.runs (grid point i / runs)
};

/// The runs to store: `ranks` (one per run, any order) sorted by
/// ranks_worse, taken from the top while fewer than `count` are chosen,
/// skipping kNeverStored and every run near one chosen before (u_of gives a
/// run's point by its position in `ranks`). Returns positions into `ranks`,
/// worst first.
std::vector<std::size_t> choose_stored(const std::vector<RunRank>& ranks, long count,
                                       const PointSpace& space,
                                       const std::function<std::vector<double>(std::size_t)>& u_of);

}  // namespace slipbench
