#include "stats/paired_stats.hpp"

#include <algorithm>
#include <boost/math/special_functions/beta.hpp>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

namespace slipbench {

namespace {

/// P[X <= j] for X ~ Binomial(n, 1/2), 0 <= j, 1 <= n <= kMaxBinomialTrials:
/// the regularized incomplete beta I_{1/2}(n − j, j + 1).
double binom_half_cdf(long n, long j) {
  if (j >= n) return 1.0;
  return boost::math::ibeta(static_cast<double>(n - j), static_cast<double>(j + 1), 0.5);
}

double two_sided_binom_p(long b, long c, const char* who) {
  if (b < 0 || c < 0) throw std::invalid_argument(std::string(who) + ": negative count");
  if (b > kMaxBinomialTrials || c > kMaxBinomialTrials - b)
    throw std::invalid_argument(std::string(who) + ": more than 1e11 trials");
  // |b − c| <= 1 (b + c = 0 included): P[X <= min(b, c)] >= 1/2 exactly.
  if (b - c <= 1 && c - b <= 1) return 1.0;
  return std::min(1.0, 2.0 * binom_half_cdf(b + c, std::min(b, c)));
}

}  // namespace

double mcnemar_exact_p(long b, long c) {
  return two_sided_binom_p(b, c, "mcnemar_exact_p");
}

double sign_test_p(long n_pos, long n_neg) {
  return two_sided_binom_p(n_pos, n_neg, "sign_test_p");
}

MedianCI median_ci(std::vector<double> x, double conf) {
  if (!(conf > 0 && conf < 1)) throw std::invalid_argument("median_ci: need 0 < conf < 1");
  std::erase_if(x, [](double v) { return std::isnan(v); });
  MedianCI r;
  r.n = static_cast<long>(x.size());
  if (r.n == 0) return r;
  if (r.n > kMaxBinomialTrials) throw std::invalid_argument("median_ci: more than 1e11 values");
  std::sort(x.begin(), x.end());
  const long n = r.n;
  r.median = n % 2 == 1 ? x[n / 2] : std::midpoint(x[n / 2 - 1], x[n / 2]);

  // k is admissible iff the coverage 1 − 2·P[X <= k − 1] is >= conf. The
  // test is written so that no rounding enters beyond that of the tail F:
  // for conf >= 1/2, 1 − conf is exact (Sterbenz); for conf < 1/2 the
  // comparison only matters where 2F > 1/2, and there 1 − 2F is exact.
  // Only k <= n/2 gives a non-empty range k..n−k.
  const double half_alpha = (1 - conf) / 2;
  auto admissible = [&](long k) {
    const double f = binom_half_cdf(n, k - 1);
    return conf >= 0.5 ? f <= half_alpha : 1 - 2 * f >= conf;
  };
  long k = 1;
  if (n >= 2 && admissible(1)) {
    // Largest admissible k in [1, n/2]: P[X <= k − 1] increases with k.
    long lo = 1, hi = n / 2;
    while (lo < hi) {
      const long mid = lo + (hi - lo + 1) / 2;
      if (admissible(mid))
        lo = mid;
      else
        hi = mid - 1;
    }
    k = lo;
  }
  // Otherwise no interval reaches conf: the widest one, [x_(1), x_(n)].
  r.level = 1 - 2 * binom_half_cdf(n, k - 1);
  r.lo = x[k - 1];
  r.hi = x[n - k];
  return r;
}

}  // namespace slipbench
