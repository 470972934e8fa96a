#include "slipbench/stats/statistics.hpp"

#include <algorithm>
#include <boost/math/special_functions/beta.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace slipbench {

ClopperPearson clopper_pearson(long k, long n, double conf) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (n <= 0) return {kNaN, kNaN};
  if (k < 0 || k > n) throw std::invalid_argument("clopper_pearson: need 0 <= k <= n");
  if (!(conf > 0 && conf < 1)) throw std::invalid_argument("clopper_pearson: need 0 < conf < 1");
  const double a = (1 - conf) / 2;
  const double kd = static_cast<double>(k), nd = static_cast<double>(n);
  // The Beta parameters vanish at k = 0 and k = n, where the bound is exact.
  const double lo = k == 0 ? 0.0 : boost::math::ibeta_inv(kd, nd - kd + 1, a);
  const double hi = k == n ? 1.0 : boost::math::ibeta_inv(kd + 1, nd - kd, 1 - a);
  return {lo, hi};
}

double quantile(std::vector<double> v, double p) {
  if (!(p >= 0 && p <= 1)) throw std::invalid_argument("quantile: need 0 <= p <= 1");
  std::erase_if(v, [](double x) { return std::isnan(x); });
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const double h = static_cast<double>(v.size() - 1) * p;
  const auto j = static_cast<std::size_t>(std::floor(h));
  if (j + 1 >= v.size()) return v.back();
  return v[j] + (h - static_cast<double>(j)) * (v[j + 1] - v[j]);
}

}  // namespace slipbench
