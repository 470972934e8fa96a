// The statistics the report and the rare-event estimate share, below both
// (an estimate needs a confidence interval, not a report): the exact
// binomial interval and the sample quantile. The paired tests of
// `report --compare` are in src/stats/paired_stats.hpp. All pure functions:
// thread-safe.
#pragma once

#include <vector>

namespace slipbench {

/// Exact (Clopper–Pearson) binomial confidence interval for k successes in
/// n trials: the Beta(k, n−k+1) quantile (1−conf)/2 and the Beta(k+1, n−k)
/// quantile (1+conf)/2, with lo = 0 for k = 0 and hi = 1 for k = n.
struct ClopperPearson {
  double lo, hi;
};
/// n ≤ 0 → {NaN, NaN}. Throws std::invalid_argument unless 0 ≤ k ≤ n and
/// 0 < conf < 1.
ClopperPearson clopper_pearson(long k, long n, double conf = 0.95);

/// Sample quantile by linear interpolation between order statistics
/// (Hyndman–Fan type 7, numpy's default): with x(0) ≤ … ≤ x(m−1) the sorted
/// values, h = (m−1)·p, j = ⌊h⌋:  Q(p) = x(j) + (h − j)·(x(j+1) − x(j))
/// (Q(1) = x(m−1)). NaN values are ignored; no values left → NaN. Throws
/// std::invalid_argument unless 0 ≤ p ≤ 1.
double quantile(std::vector<double> v, double p);

}  // namespace slipbench
