// Exact paired-comparison statistics for comparing two configurations run on
// the same scenarios: McNemar's test on paired pass/fail outcomes, the sign
// test on paired differences, and the distribution-free confidence interval
// for a median.
//
// All three reduce to tail probabilities of X ~ Binomial(n, 1/2), computed as
//   P[X <= j] = I_{1/2}(n - j, j + 1)   (0 <= j < n)
// with Boost.Math's regularized incomplete beta function (ibeta): O(1) time
// in n (no summation over terms, no factorials, hence no overflow). Against
// independent summations (tests/stats/paired_stats_test.cpp) the relative
// error is <= 4e-15 for n <= 1e7 and <= 5e-13 at n = 1e11. Beyond ~1e11
// Boost's ibeta loses accuracy (≈ 3e-8 relative at n = 2e12), so larger n is
// rejected (kMaxBinomialTrials below).
//
// References:
//   Q. McNemar (1947), "Note on the sampling error of the difference between
//     correlated proportions or percentages", Psychometrika 12(2), 153–157.
//     (The exact form used here conditions on the b + c discordant pairs,
//     under H0 b ~ Binomial(b + c, 1/2); see also M. W. Fagerland,
//     S. Lydersen, P. Laake (2013), BMC Medical Research Methodology 13:91.)
//   W. J. Conover (1999), Practical Nonparametric Statistics, 3rd ed., Wiley,
//     ch. 3: the sign test, McNemar's test as a variant of it, and the
//     confidence interval for a quantile from order statistics.
#pragma once

#include <cmath>
#include <vector>

namespace slipbench {

/// Largest number of binomial trials (b + c, n_pos + n_neg, or the sample
/// size of median_ci) accepted; above it std::invalid_argument is thrown
/// rather than returning a p-value of degraded accuracy.
inline constexpr long kMaxBinomialTrials = 100'000'000'000L;  // 1e11

/// Exact two-sided McNemar test on paired binary outcomes.
///   b: pairs where only A succeeded; c: pairs where only B succeeded
///   (concordant pairs carry no information and are not passed).
/// Returns p = min(1, 2 · P[X <= min(b, c)]) with X ~ Binomial(b + c, 1/2);
/// p = 1 when b + c = 0, and p = 1 exactly whenever |b − c| <= 1 (then
/// P[X <= min(b, c)] >= 1/2 by symmetry). Symmetric: p(b, c) = p(c, b).
/// Tail p-values below the double range underflow to 0 (never NaN).
/// Throws std::invalid_argument if b < 0 or c < 0, or if b + c exceeds
/// kMaxBinomialTrials.
double mcnemar_exact_p(long b, long c);

/// Two-sided exact sign test: n_pos paired differences (or values) above the
/// null value, n_neg below; ties (differences exactly at the null) must be
/// dropped by the caller before counting (Conover's convention). Same formula,
/// edge cases and exceptions as mcnemar_exact_p (with b = n_pos, c = n_neg).
double sign_test_p(long n_pos, long n_neg);

/// Result of median_ci. All NaN (and n = 0) when there is no data.
struct MedianCI {
  double median = NAN, lo = NAN, hi = NAN;
  double level = NAN;  ///< actual coverage P[lo <= true median <= hi]
  long n = 0;          ///< number of non-NaN values used
};

/// Sample median of x and the distribution-free confidence interval for the
/// population median from order statistics.
///   - NaN entries are dropped first; n is the number of values left. ±inf
///     are kept and ordered as usual (so the median may be ±inf, or NaN for
///     an even n whose two middle values are −inf and +inf).
///   - median: the middle order statistic for odd n, the midpoint of the two
///     middle ones for even n (computed with std::midpoint: no overflow).
///   - Interval: [x_(k), x_(n+1−k)] (1-based order statistics of the sorted
///     values) with the largest k such that the coverage
///       level = P[k <= Binomial(n, 1/2) <= n − k] = 1 − 2 · P[X <= k − 1]
///     is >= conf, decided without rounding beyond that of the tail
///     probability, so exact ties (e.g. n = 4, conf = 0.375 → k = 2, while
///     conf = 0.375 + 1 ulp → k = 1) resolve as in exact arithmetic (tested
///     for every tie with n <= 20). The coverage is exact for a
///     continuous distribution and conservative (at least `level`) when the
///     distribution has atoms (ties in x).
///   - If no interval reaches conf (small n: 1 − 2^(1−n) < conf), the widest
///     one is returned: lo = min, hi = max, level = 1 − 2^(1−n) (< conf; 0
///     for n = 1). Callers should check level against conf.
///   - n = 0 (empty or all NaN): median, lo, hi, level are NaN, n = 0.
/// x is taken by value and sorted internally. O(n log n) time.
/// Throws std::invalid_argument unless 0 < conf < 1 (so also for NaN conf),
/// whatever x holds (empty x included); and if n exceeds kMaxBinomialTrials.
MedianCI median_ci(std::vector<double> x, double conf = 0.95);

// The exact Clopper–Pearson interval for a binomial proportion is
// clopper_pearson in slipbench/report/report.hpp.

}  // namespace slipbench
