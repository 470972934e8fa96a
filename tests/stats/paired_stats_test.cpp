// Exact paired-comparison statistics (src/stats/paired_stats.hpp).
//
// The expected values never come from the code under test (which uses
// Boost's incomplete beta function). They come from
//   - exact integer enumeration: binomial coefficients as 128-bit integers
//     (Pascal's triangle, exact for n <= 127), and for the median interval
//     the literal enumeration of all 2^n below/above patterns for n <= 20;
//   - two log-space summations of Binomial(n, 1/2) probabilities in long
//     double: one with lgammal for every term (n up to a few thousand), one
//     anchored at the largest term with Loader's saddle-point form and summed
//     by the ratio recurrence (accurate for n up to 1e11); both are first
//     checked against the exact values, and against each other;
//   - values worked out by hand in the comments;
//   - properties (symmetry, monotonicity) and a seeded Monte Carlo check of
//     the interval's coverage.
#include "stats/paired_stats.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <stdexcept>
#include <vector>

using namespace slipbench;

namespace {

constexpr double kNaN = NAN;
constexpr double kInf = INFINITY;
using u128 = unsigned __int128;

// ---------------------------------------------------------------------------
// Oracle 1: exact integers (n <= 127).

/// Row n of Pascal's triangle, exact: C(n, 0..n). All entries < 2^127.
std::vector<u128> pascal_row(int n) {
  std::vector<u128> row{1};
  for (int r = 1; r <= n; ++r) {
    std::vector<u128> next(r + 1, 1);
    for (int i = 1; i < r; ++i) next[i] = row[i - 1] + row[i];
    row.swap(next);
  }
  return row;
}

/// P[X <= j], X ~ Binomial(n, 1/2), as (sum of C(n, i), i <= j) / 2^n.
long double exact_cdf(int n, int j) {
  const auto row = pascal_row(n);
  u128 s = 0;
  for (int i = 0; i <= std::min(j, n); ++i) s += row[i];
  return std::ldexp(static_cast<long double>(s), -n);
}

// ---------------------------------------------------------------------------
// Oracle 2: lgammal for every term, log-sum-exp (n up to a few thousand).

long double lgamma_cdf(long n, long j) {
  const long double ln2 = std::log(2.0L);
  const long double lg_n = std::lgamma(static_cast<long double>(n) + 1);
  std::vector<long double> logt;
  for (long i = 0; i <= std::min(j, n); ++i)
    logt.push_back(lg_n - std::lgamma(static_cast<long double>(i) + 1) -
                   std::lgamma(static_cast<long double>(n - i) + 1) - n * ln2);
  const long double mx = *std::max_element(logt.begin(), logt.end());
  long double s = 0;
  for (long double l : logt) s += std::exp(l - mx);
  return std::exp(mx) * s;
}

// ---------------------------------------------------------------------------
// Oracle 3: Loader (2000), "Fast and accurate computation of binomial
// probabilities": log P[X = x] without cancelling large logarithms, then the
// lower tail by the recurrence P[X = i−1] / P[X = i] = i / (n − i + 1).

/// log(n!) − [(n + 1/2) log n − n + log sqrt(2π)].
long double stirlerr(long double n) {
  if (n <= 15) {
    return std::lgamma(n + 1) - (n + 0.5L) * std::log(n) + n -
           0.5L * std::log(2 * 3.141592653589793238462643383279502884L);
  }
  const long double s0 = 1.0L / 12, s1 = 1.0L / 360, s2 = 1.0L / 1260, s3 = 1.0L / 1680,
                    s4 = 1.0L / 1188, s5 = 691.0L / 360360, s6 = 1.0L / 156;
  const long double nn = n * n;
  return (s0 - (s1 - (s2 - (s3 - (s4 - (s5 - s6 / nn) / nn) / nn) / nn) / nn) / nn) / n;
}

/// x log(x / m) + m − x, by its series when x ≈ m.
long double bd0(long double x, long double m) {
  if (std::fabs(x - m) < 0.1L * (x + m)) {
    const long double v = (x - m) / (x + m);
    long double s = (x - m) * v, ej = 2 * x * v;
    for (int j = 1; j < 1000; ++j) {
      ej *= v * v;
      const long double s1 = s + ej / (2 * j + 1);
      if (s1 == s) return s1;
      s = s1;
    }
    return s;
  }
  return x * std::log(x / m) + m - x;
}

long double loader_log_pmf(long n, long x) {
  const long double ln2 = std::log(2.0L);
  if (x == 0 || x == n) return -n * ln2;
  const long double nd = n, xd = x, yd = n - x, half = nd / 2;
  return stirlerr(nd) - stirlerr(xd) - stirlerr(yd) - bd0(xd, half) - bd0(yd, half) +
         0.5L * std::log(nd / (2 * 3.141592653589793238462643383279502884L * xd * yd));
}

long double loader_cdf(long n, long j) {
  if (j >= n) return 1;
  long double term = 1, sum = 1;  // relative to P[X = j]
  for (long i = j; i > 0; --i) {
    term *= static_cast<long double>(i) / static_cast<long double>(n - i + 1);
    sum += term;
    if (term < 1e-24L * sum) break;
  }
  return std::exp(loader_log_pmf(n, j)) * sum;
}

/// The reference two-sided p-value, from the tail `cdf`.
template <class Cdf>
long double ref_p(long b, long c, Cdf cdf) {
  if (b + c == 0) return 1;
  return std::min<long double>(1, 2 * cdf(b + c, std::min(b, c)));
}

void expect_rel(double got, long double want, double rel, const char* what, long b, long c) {
  const long double err = std::fabs(static_cast<long double>(got) - want);
  EXPECT_LE(err, rel * std::fabs(want)) << what << " b=" << b << " c=" << c << " got " << got
                                        << " want " << static_cast<double>(want);
}

}  // namespace

// ---------------------------------------------------------------------------
// The oracles themselves, against each other and the exact integers.

TEST(PairedStatsOracle, LogSpaceOraclesMatchExactIntegers) {
  for (int n = 1; n <= 127; ++n)
    for (int j = 0; j <= n; ++j) {
      const long double e = exact_cdf(n, j);
      EXPECT_LE(std::fabs(loader_cdf(n, j) - e), 1e-15L * e) << "n=" << n << " j=" << j;
      EXPECT_LE(std::fabs(lgamma_cdf(n, j) - e), 1e-15L * e) << "n=" << n << " j=" << j;
    }
}

TEST(PairedStatsOracle, LoaderMatchesLgammaSumUpTo3000) {
  for (long n : {128L, 200L, 501L, 1000L, 2047L, 3000L})
    for (long j = 0; j <= n / 2; j += std::max(1L, n / 97)) {
      const long double a = loader_cdf(n, j), g = lgamma_cdf(n, j);
      EXPECT_LE(std::fabs(a - g), 1e-13L * g) << "n=" << n << " j=" << j;
    }
}

// ---------------------------------------------------------------------------
// McNemar / sign test.

TEST(McNemarExact, HandValues) {
  // b + c = 0: no discordant pairs, no evidence.
  EXPECT_EQ(mcnemar_exact_p(0, 0), 1.0);
  // b = c, and |b − c| = 1: the tail up to min(b, c) holds half the mass or more.
  EXPECT_EQ(mcnemar_exact_p(3, 3), 1.0);
  EXPECT_EQ(mcnemar_exact_p(0, 1), 1.0);
  EXPECT_EQ(mcnemar_exact_p(4, 5), 1.0);
  EXPECT_EQ(mcnemar_exact_p(500000, 500000), 1.0);
  // n = 5, all discordant pairs one way: 2 · (1/32).
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(0, 5), 0.0625);
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(5, 0), 0.0625);
  // n = 6: 2/64, the smallest n at which a 5 % two-sided test can reject.
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(6, 0), 0.03125);
  // n = 4, min 1: 2 · (1 + 4)/16.
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(1, 3), 0.625);
  // n = 10, min 1: 2 · (1 + 10)/1024.
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(1, 9), 22.0 / 1024);
  // n = 10, min 2: 2 · (1 + 10 + 45)/1024.
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(8, 2), 112.0 / 1024);
  // n = 7, min 3 (|b − c| = 1 handled above); min 2: 2 · (1 + 7 + 21)/128.
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(2, 5), 58.0 / 128);
  // Deep tail, still a normal double: 2 · 2^-1000.
  EXPECT_DOUBLE_EQ(mcnemar_exact_p(0, 1000), std::ldexp(1.0, -999));
  // Below the smallest subnormal (2^-2999): 0, not NaN or an exception.
  const double tiny = mcnemar_exact_p(3000, 0);
  EXPECT_GE(tiny, 0.0);
  EXPECT_LT(tiny, 1e-300);
}

TEST(McNemarExact, MatchesExactIntegerEnumerationUpTo127) {
  for (long n = 0; n <= 127; ++n)
    for (long b = 0; b <= n; ++b) {
      const long c = n - b;
      const long double want =
          ref_p(b, c, [](long nn, long j) { return exact_cdf(static_cast<int>(nn), j); });
      expect_rel(mcnemar_exact_p(b, c), want, 1e-12, "mcnemar", b, c);
    }
}

TEST(McNemarExact, MatchesLgammaSumUpTo3000) {
  for (long n : {128L, 255L, 256L, 999L, 1000L, 2001L, 3000L})
    for (long b = 0; b <= n / 2; b += std::max(1L, n / 150)) {
      const long double want = ref_p(b, n - b, lgamma_cdf);
      if (want < 1e-290L) continue;  // below doubles' normal range: next test
      expect_rel(mcnemar_exact_p(b, n - b), want, 1e-12, "mcnemar", b, n - b);
    }
}

TEST(McNemarExact, MatchesLoaderOracleUpTo1e11) {
  for (long n : {3001L, 10007L, 100000L, 1000001L, 10000000L, 1000000000L, 100000000000L}) {
    const double sd = std::sqrt(static_cast<double>(n)) / 2;
    // Points from the centre into the far tail, in standard deviations.
    for (double z : {0.0, 0.1, 0.5, 1.0, 1.96, 3.0, 5.0, 10.0, 20.0, 36.0}) {
      const long m = std::max(0L, static_cast<long>(n / 2 - z * sd) - 1);
      const long double want = ref_p(m, n - m, loader_cdf);
      if (want < 1e-290L) continue;
      // Loader's recurrence runs over ~1e7 terms at n = 1e11: allow for it.
      const double rel = n <= 10000000L ? 1e-12 : 1e-11;
      expect_rel(mcnemar_exact_p(m, n - m), want, rel, "mcnemar", m, n - m);
      expect_rel(mcnemar_exact_p(n - m, m), want, rel, "mcnemar", n - m, m);
    }
  }
}

TEST(McNemarExact, Symmetric) {
  std::mt19937_64 rng(20240611);
  std::uniform_int_distribution<long> small(0, 300), big(0, 20000000);
  for (int i = 0; i < 2000; ++i) {
    const long b = i % 2 ? small(rng) : big(rng), c = i % 2 ? small(rng) : big(rng);
    EXPECT_EQ(mcnemar_exact_p(b, c), mcnemar_exact_p(c, b)) << b << " " << c;
    EXPECT_EQ(sign_test_p(b, c), sign_test_p(c, b)) << b << " " << c;
  }
}

TEST(McNemarExact, MonotoneInImbalanceForFixedTotal) {
  // For fixed b + c = n, p falls as |b − c| grows; strictly until it is 1
  // (the tail P[X <= m] grows strictly with m).
  auto check = [](long n, long step) {
    double prev = -1;
    for (long m = 0; m <= n / 2; m += step) {  // m = min(b, c)
      const double p = mcnemar_exact_p(m, n - m);
      EXPECT_GE(p, 0.0);
      EXPECT_LE(p, 1.0);
      if (prev < 1 && p > 0) {
        EXPECT_GT(p, prev) << "n=" << n << " m=" << m;
      }
      EXPECT_GE(p, prev) << "n=" << n << " m=" << m;
      prev = p;
    }
    EXPECT_EQ(mcnemar_exact_p(n / 2, n - n / 2), 1.0) << "n=" << n;
    if (n >= 2) {
      EXPECT_LT(mcnemar_exact_p(0, n), 1.0) << "n=" << n;  // not all 1
    }
  };
  for (long n = 1; n <= 400; ++n) check(n, 1);
  check(10000000, 997);
}

TEST(SignTest, SameFormulaAsMcNemar) {
  // 8 differences above the null, 2 below (ties dropped): n = 10, 2·56/1024.
  EXPECT_DOUBLE_EQ(sign_test_p(8, 2), 0.109375);
  EXPECT_DOUBLE_EQ(sign_test_p(0, 5), 0.0625);
  EXPECT_EQ(sign_test_p(0, 0), 1.0);
  EXPECT_EQ(sign_test_p(7, 7), 1.0);
  for (long a = 0; a <= 40; ++a)
    for (long b = 0; b <= 40; ++b) EXPECT_EQ(sign_test_p(a, b), mcnemar_exact_p(a, b));
  EXPECT_EQ(sign_test_p(4999000, 5001000), mcnemar_exact_p(4999000, 5001000));
}

TEST(McNemarExact, BadCountsThrow) {
  EXPECT_THROW(mcnemar_exact_p(-1, 0), std::invalid_argument);
  EXPECT_THROW(mcnemar_exact_p(0, -1), std::invalid_argument);
  EXPECT_THROW(mcnemar_exact_p(LONG_MIN, 5), std::invalid_argument);
  EXPECT_THROW(sign_test_p(-3, 10), std::invalid_argument);
  EXPECT_THROW(sign_test_p(10, -3), std::invalid_argument);
  // Beyond the accuracy limit, and sums that would overflow a long.
  EXPECT_THROW(mcnemar_exact_p(kMaxBinomialTrials, 1), std::invalid_argument);
  EXPECT_THROW(mcnemar_exact_p(LONG_MAX, LONG_MAX), std::invalid_argument);
  EXPECT_THROW(sign_test_p(1, LONG_MAX), std::invalid_argument);
  EXPECT_NO_THROW(mcnemar_exact_p(kMaxBinomialTrials - 5, 5));
  EXPECT_NO_THROW(mcnemar_exact_p(0, kMaxBinomialTrials));
}

TEST(McNemarExact, LargeNIsFast) {
  // 10^4 p-values at b + c = 1e7 (a summation over terms would need ~1e11
  // operations). The bound is ~25x what an optimized build needs.
  const auto t0 = std::chrono::steady_clock::now();
  double s = 0;
  for (long i = 0; i < 10000; ++i) s += mcnemar_exact_p(5000000 - 3 * i, 5000000 + 3 * i);
  const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GT(s, 0.0);
  EXPECT_LT(sec, 5.0);
}

// ---------------------------------------------------------------------------
// median_ci.

namespace {

/// n values with known order statistics x_(i) = 10 i + 0.5 (1-based),
/// shuffled, with NaNs mixed in.
std::vector<double> known_sample(int n, std::mt19937_64& rng, int n_nan = 3) {
  std::vector<double> x;
  for (int i = 1; i <= n; ++i) x.push_back(10.0 * i + 0.5);
  for (int i = 0; i < n_nan; ++i) x.push_back(kNaN);
  std::shuffle(x.begin(), x.end(), rng);
  return x;
}
double order_stat(int i) {
  return 10.0 * i + 0.5;
}

/// Coverage of [x_(k), x_(n+1−k)] as an exact fraction of 2^n (Pascal row).
long double exact_coverage(int n, int k) {
  const auto row = pascal_row(n);
  u128 s = 0;
  for (int i = k; i <= n - k; ++i) s += row[i];
  return std::ldexp(static_cast<long double>(s), -n);
}

}  // namespace

TEST(MedianCI, EnumeratedCoverageSmallN) {
  // For every n <= 20 enumerate all 2^n patterns of which observations fall
  // below the true median (each pattern has probability 2^-n for a
  // continuous distribution). [x_(k), x_(n+1−k)] covers the median iff the
  // number below is in k..n−k.
  std::mt19937_64 rng(7);
  for (int n = 1; n <= 20; ++n) {
    std::vector<std::uint64_t> covered(n / 2 + 2, 0);  // by k
    for (std::uint32_t mask = 0; mask < (1u << n); ++mask) {
      const int below = std::popcount(mask);
      for (int k = 1; k <= n / 2; ++k)
        if (k <= below && below <= n - k) ++covered[k];
    }
    const double total = std::ldexp(1.0, n);
    for (double conf : {0.3, 0.5, 0.75, 0.8, 0.9, 0.95, 0.99, 0.999}) {
      // Largest k with covered[k] / 2^n >= conf (exact: conf · 2^n is exact).
      int k = 0;
      for (int kk = 1; kk <= n / 2; ++kk)
        if (static_cast<double>(covered[kk]) >= conf * total) k = kk;
      // None: the widest interval, whose coverage is 1 − 2^(1−n).
      const double level = k ? covered[k] / total : 1 - std::ldexp(1.0, 1 - n);
      if (!k) k = 1;
      const MedianCI r = median_ci(known_sample(n, rng), conf);
      SCOPED_TRACE(testing::Message() << "n=" << n << " conf=" << conf);
      EXPECT_EQ(r.n, n);
      EXPECT_EQ(r.lo, order_stat(k));
      EXPECT_EQ(r.hi, order_stat(n + 1 - k));
      EXPECT_NEAR(r.level, level, 1e-14);
      const double med =
          n % 2 ? order_stat((n + 1) / 2) : (order_stat(n / 2) + order_stat(n / 2 + 1)) / 2;
      EXPECT_EQ(r.median, med);
    }
    // Exact ties: conf equal to a coverage (a dyadic fraction, exact in
    // double) admits that k; one ulp more does not.
    for (int k = 1; k <= n / 2; ++k) {
      const double cov = covered[k] / total;
      SCOPED_TRACE(testing::Message() << "n=" << n << " tie k=" << k << " cov=" << cov);
      MedianCI r = median_ci(known_sample(n, rng), cov);
      EXPECT_EQ(r.lo, order_stat(k));
      EXPECT_EQ(r.level, cov);
      const double above = std::nextafter(cov, 1.0);
      r = median_ci(known_sample(n, rng), above);
      const int k_above = std::max(k - 1, 1);  // k − 1, or the widest interval
      EXPECT_EQ(r.lo, order_stat(k_above));
      EXPECT_EQ(r.hi, order_stat(n + 1 - k_above));
      if (k > 1) {
        EXPECT_GE(r.level, above);
      }
    }
  }
}

TEST(MedianCI, OrderStatisticIndicesN10N20N100) {
  std::mt19937_64 rng(11);
  struct Case {
    int n;
    double conf;
    int k;  // expected: [x_(k), x_(n+1−k)]
  };
  // n = 10: P[X <= 1] = 11/1024 ≤ 0.025 < P[X <= 2] = 56/1024 → k = 2,
  //   coverage 1 − 22/1024 = 0.978515625.
  // n = 20: P[X <= 5] = 21700/2^20 ≤ 0.025 < P[X <= 6] = 60460/2^20 → k = 6,
  //   coverage 1 − 43400/2^20.
  // n = 100: k = 40, i.e. [x_(40), x_(61)] (the tabulated 95 % interval,
  //   n/2 − 1.96·√n/2 ≈ 40.2); at 99 %: k = 37 (50 − 2.576·5 ≈ 37.1).
  for (const Case& cs : {Case{10, 0.95, 2}, Case{20, 0.95, 6}, Case{100, 0.95, 40},
                         Case{100, 0.99, 37}, Case{10, 0.9, 2}, Case{20, 0.9, 6}}) {
    SCOPED_TRACE(testing::Message() << "n=" << cs.n << " conf=" << cs.conf);
    // The enumerated coverages confirm k is the largest admissible index.
    const long double cov_k = exact_coverage(cs.n, cs.k);
    EXPECT_GE(cov_k, cs.conf);
    EXPECT_LT(exact_coverage(cs.n, cs.k + 1), cs.conf);
    const MedianCI r = median_ci(known_sample(cs.n, rng), cs.conf);
    EXPECT_EQ(r.lo, order_stat(cs.k));
    EXPECT_EQ(r.hi, order_stat(cs.n + 1 - cs.k));
    EXPECT_NEAR(r.level, static_cast<double>(cov_k), 1e-14);
  }
  EXPECT_DOUBLE_EQ(median_ci(known_sample(10, rng), 0.95).level, 0.978515625);
  EXPECT_DOUBLE_EQ(median_ci(known_sample(20, rng), 0.95).level, 1 - 43400.0 / 1048576);
}

TEST(MedianCI, LargeNAgainstLoaderOracle) {
  const long n = 1000000;
  std::vector<double> x(n);
  for (long i = 0; i < n; ++i) x[i] = static_cast<double>(n - 1 - i);  // x_(i) = i − 1
  for (double conf : {0.5, 0.95, 0.99, 0.999999}) {
    SCOPED_TRACE(testing::Message() << "conf=" << conf);
    const MedianCI r = median_ci(x, conf);
    const long k = static_cast<long>(r.lo) + 1;
    EXPECT_EQ(r.hi, static_cast<double>(n - k));  // x_(n+1−k)
    const long double cov_k = 1 - 2 * loader_cdf(n, k - 1);
    const long double cov_k1 = 1 - 2 * loader_cdf(n, k);
    EXPECT_GE(cov_k, conf - 1e-13);
    EXPECT_LT(cov_k1, conf);
    EXPECT_NEAR(r.level, static_cast<double>(cov_k), 1e-13);
    EXPECT_EQ(r.median, (n / 2 - 1 + n / 2) / 2.0);
  }
}

TEST(MedianCI, MonteCarloCoverage) {
  // 20000 samples of n = 25 from a skewed (exponential, median ln 2) and a
  // heavy-tailed (Cauchy, median 0) distribution: the empirical coverage is
  // at least the nominal level minus 3 standard errors, and within 3.5
  // standard errors of the reported exact level. By hand, with
  // C(25, 0..9) = 1, 25, 300, 2300, 12650, 53130, 177100, 480700, 1081575,
  // 2042975: at 95 %, P[X <= 7] = 726206/2^25 <= 0.025 < P[X <= 8], so k = 8
  // and level = 1 − 1452412/2^25 ≈ 0.9567 (k = 7 would cover 0.9856, k = 9
  // 0.8922); at 80 %, P[X <= 8] = 1807781/2^25 <= 0.1 < P[X <= 9], so k = 9
  // and level = 1 − 3615562/2^25.
  auto run = [](auto draw, double true_median, double conf, double want_level, std::uint64_t seed) {
    std::mt19937_64 rng(seed);
    const int reps = 20000, n = 25;
    int hits = 0;
    double level = kNaN;
    std::vector<double> x(n);
    for (int r = 0; r < reps; ++r) {
      for (double& v : x) v = draw(rng);
      const MedianCI ci = median_ci(x, conf);
      level = ci.level;
      hits += ci.lo <= true_median && true_median <= ci.hi;
    }
    const double emp = static_cast<double>(hits) / reps;
    const double se_nom = std::sqrt(conf * (1 - conf) / reps);
    const double se_lev = std::sqrt(level * (1 - level) / reps);
    SCOPED_TRACE(testing::Message() << "conf=" << conf << " level=" << level << " emp=" << emp);
    EXPECT_DOUBLE_EQ(level, want_level);
    EXPECT_GE(emp, conf - 3 * se_nom);
    EXPECT_NEAR(emp, level, 3.5 * se_lev);
  };
  std::exponential_distribution<double> expo(1.0);
  std::cauchy_distribution<double> cauchy(0.0, 1.0);
  const double two25 = 33554432;
  run(expo, std::log(2.0), 0.95, 1 - 1452412 / two25, 1);
  run(cauchy, 0.0, 0.95, 1 - 1452412 / two25, 2);
  run(expo, std::log(2.0), 0.8, 1 - 3615562 / two25, 3);
}

TEST(MedianCI, SmallSamplesAndExactTies) {
  // n = 1: median and both bounds the value; coverage of [x_(1), x_(1)] is 0.
  MedianCI r = median_ci({7.0});
  EXPECT_EQ(r.n, 1);
  EXPECT_EQ(r.median, 7.0);
  EXPECT_EQ(r.lo, 7.0);
  EXPECT_EQ(r.hi, 7.0);
  EXPECT_EQ(r.level, 0.0);
  EXPECT_EQ(median_ci({3, 1, 2}).median, 2.0);
  EXPECT_EQ(median_ci({4, 1, 3, 2}).median, 2.5);
  // n = 5 cannot reach 95 %: widest interval, coverage 1 − 2/32 < conf.
  r = median_ci({5, 4, 3, 2, 1}, 0.95);
  EXPECT_EQ(r.lo, 1.0);
  EXPECT_EQ(r.hi, 5.0);
  EXPECT_DOUBLE_EQ(r.level, 0.9375);
  // n = 6 can: [x_(1), x_(6)] at 1 − 2/64.
  r = median_ci({6, 5, 4, 3, 2, 1}, 0.95);
  EXPECT_EQ(r.lo, 1.0);
  EXPECT_EQ(r.hi, 6.0);
  EXPECT_DOUBLE_EQ(r.level, 0.96875);
  // An exact tie: n = 4, [x_(2), x_(3)] covers with probability 6/16 = 0.375.
  r = median_ci({4, 3, 2, 1}, 0.375);
  EXPECT_EQ(r.lo, 2.0);
  EXPECT_EQ(r.hi, 3.0);
  EXPECT_DOUBLE_EQ(r.level, 0.375);
  r = median_ci({4, 3, 2, 1}, std::nextafter(0.375, 1.0));
  EXPECT_EQ(r.lo, 1.0);
  EXPECT_EQ(r.hi, 4.0);
  EXPECT_DOUBLE_EQ(r.level, 0.875);
  // Ties in the data: order statistics as they are.
  r = median_ci(std::vector<double>(9, 1.5));
  EXPECT_EQ(r.median, 1.5);
  EXPECT_EQ(r.lo, 1.5);
  EXPECT_EQ(r.hi, 1.5);
}

TEST(MedianCI, NaNAndInfinities) {
  // Empty and all-NaN: no data.
  for (const std::vector<double>& x : {std::vector<double>{}, std::vector<double>(5, kNaN)}) {
    const MedianCI r = median_ci(x);
    EXPECT_EQ(r.n, 0);
    EXPECT_TRUE(std::isnan(r.median));
    EXPECT_TRUE(std::isnan(r.lo));
    EXPECT_TRUE(std::isnan(r.hi));
    EXPECT_TRUE(std::isnan(r.level));
  }
  // NaNs are dropped: the same result as without them.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g;
  std::vector<double> clean(37);
  for (double& v : clean) v = g(rng);
  std::vector<double> dirty = clean;
  dirty.insert(dirty.begin() + 3, kNaN);
  dirty.insert(dirty.begin(), kNaN);
  dirty.push_back(kNaN);
  const MedianCI a = median_ci(clean, 0.9), b = median_ci(dirty, 0.9);
  EXPECT_EQ(b.n, 37);
  EXPECT_EQ(a.median, b.median);
  EXPECT_EQ(a.lo, b.lo);
  EXPECT_EQ(a.hi, b.hi);
  EXPECT_EQ(a.level, b.level);
  // Infinities are ordinary order statistics.
  const MedianCI r = median_ci({kInf, 1, kNaN, 2, -kInf});
  EXPECT_EQ(r.n, 4);
  EXPECT_EQ(r.median, 1.5);
  EXPECT_EQ(r.lo, -kInf);
  EXPECT_EQ(r.hi, kInf);
  EXPECT_DOUBLE_EQ(r.level, 0.875);
  // Huge finite middle values: the midpoint does not overflow.
  EXPECT_DOUBLE_EQ(median_ci({1e308, 1.7e308}).median, 1.35e308);
}

TEST(MedianCI, BadConfThrows) {
  const std::vector<double> x{1, 2, 3, 4, 5, 6, 7, 8};
  for (double conf : {0.0, 1.0, -0.5, 1.5, kNaN, kInf, -kInf}) {
    EXPECT_THROW(median_ci(x, conf), std::invalid_argument) << conf;
    // Also without data: the contract does not depend on x.
    EXPECT_THROW(median_ci({}, conf), std::invalid_argument) << conf;
  }
  EXPECT_NO_THROW(median_ci(x, 1e-300));
  EXPECT_NO_THROW(median_ci(x, std::nextafter(1.0, 0.0)));
}
