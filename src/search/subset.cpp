#include "search/subset.hpp"

#include <algorithm>
#include <boost/math/special_functions/beta.hpp>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "slipbench/util/rng.hpp"

namespace slipbench {

namespace {

constexpr double kNegInf = -std::numeric_limits<double>::infinity();

double clean(double g) {
  return std::isnan(g) ? kNegInf : g;
}

/// n standard normals from point k's own stream (Stream::normal_pair).
std::vector<double> normals(std::uint64_t seed, std::uint64_t salt, long k, int n) {
  Stream s(stream_seed(seed, static_cast<std::uint64_t>(k), salt));
  std::vector<double> z(n);
  for (int i = 0; i < n; i += 2) {
    double b = 0;
    s.normal_pair(z[i], b);
    if (i + 1 < n) z[i + 1] = b;
  }
  return z;
}

/// One-sided upper confidence bound of level 1 − alpha on a binomial
/// proportion with k successes in n trials (Clopper–Pearson; k and n may be
/// effective, non-integer counts).
double cp_upper(double k, double n, double alpha) {
  if (!(n > 0) || k >= n) return 1.0;
  if (k <= 0) return 1.0 - std::pow(alpha, 1.0 / n);
  return boost::math::ibeta_inv(k + 1.0, n - k, 1.0 - alpha);
}

}  // namespace

double SubsetSimulation::upper_bound() const {
  const double alpha = 0.05 / static_cast<double>(std::max<std::size_t>(1, levels_.size()));
  double u = 1.0;
  for (const Level& l : levels_) {
    const double n = static_cast<double>(opt_.n) / (1.0 + std::max(l.gamma, 0.0));
    u *= cp_upper(static_cast<double>(l.above) * n / static_cast<double>(opt_.n), n, alpha);
  }
  return u;
}

SubsetSimulation::SubsetSimulation(int dim, std::uint64_t seed, const Options& opt)
    : dim_(dim), seed_(seed), opt_(opt) {
  if (dim < 1) throw std::invalid_argument("SubsetSimulation: dim < 1");
  if (!(opt.p0 > 0 && opt.p0 <= 0.5))
    throw std::invalid_argument("SubsetSimulation: p0 outside (0, 0.5]");
  if (opt.n < 2 || opt.n * opt.p0 < 1) throw std::invalid_argument("SubsetSimulation: n·p0 < 1");
}

const std::vector<std::vector<double>>& SubsetSimulation::ask() {
  asked_.clear();
  asked_chain_.clear();
  while (!done_) {
    if (levels_.empty() && chains_.empty()) {
      // Level 0: N independent points.
      for (long k = 0; k < opt_.n; ++k) {
        asked_.push_back(normals(seed_, 1, k, dim_));
        asked_chain_.push_back(-1);
      }
      asked_count_ += opt_.n;
      return asked_;
    }
    // One step of every chain that still has states to make.
    candidates_.assign(chains_.size(), {});
    for (std::size_t c = 0; c < chains_.size(); ++c) {
      Chain& ch = chains_[c];
      if (ch.length <= step_) continue;
      // Modified Metropolis: coordinate by coordinate against φ.
      Stream s(stream_seed(
          seed_,
          static_cast<std::uint64_t>(levels_.size()) * 1000003ULL + static_cast<std::uint64_t>(c),
          static_cast<std::uint64_t>(step_) * 7 + 2));
      std::vector<double> xi = ch.z;
      bool moved = false;
      for (int i = 0; i < dim_; ++i) {
        const double cand = ch.z[i] + opt_.proposal * (2.0 * s.uniform() - 1.0);
        const double ratio = std::exp(0.5 * (ch.z[i] * ch.z[i] - cand * cand));
        if (s.uniform() < ratio) {
          xi[i] = cand;
          moved = moved || cand != ch.z[i];
        }
      }
      candidates_[c] = xi;
      if (moved) {
        asked_.push_back(xi);
        asked_chain_.push_back(static_cast<long>(c));
      }
    }
    if (!asked_.empty()) {
      asked_count_ += static_cast<long>(asked_.size());
      return asked_;
    }
    tell({});  // no chain moved: the step repeats every state
  }
  return asked_;
}

void SubsetSimulation::tell(const std::vector<double>& g) {
  if (done_) return;
  if (levels_.empty() && chains_.empty()) {
    if (static_cast<long>(g.size()) != opt_.n)
      throw std::invalid_argument("SubsetSimulation::tell: level 0 needs n values");
    zs_ = asked_;
    gs_.assign(g.begin(), g.end());
    for (double& x : gs_) x = clean(x);
    finish_level();
    return;
  }
  if (g.size() != asked_.size())
    throw std::invalid_argument("SubsetSimulation::tell: one value per asked point");
  const double b = levels_.back().threshold;
  std::size_t a = 0;
  long longest = 0;
  for (std::size_t c = 0; c < chains_.size(); ++c) {
    Chain& ch = chains_[c];
    longest = std::max(longest, ch.length);
    if (ch.length <= step_) continue;
    if (a < asked_chain_.size() && asked_chain_[a] == static_cast<long>(c)) {
      const double gc = clean(g[a]);
      ++a;
      if (gc > b) {
        ch.z = candidates_[c];
        ch.g = gc;
      }
    }
    ch.zs.push_back(ch.z);
    ch.states.push_back(ch.g);
  }
  ++step_;
  if (step_ >= longest) {
    gather_level();
    finish_level();
  }
}

void SubsetSimulation::gather_level() {
  // The level's N points: every chain's states, chain after chain.
  zs_.clear();
  gs_.clear();
  for (const Chain& ch : chains_) {
    zs_.insert(zs_.end(), ch.zs.begin(), ch.zs.end());
    gs_.insert(gs_.end(), ch.states.begin(), ch.states.end());
  }
}

void SubsetSimulation::finish_level() {
  const long n = static_cast<long>(gs_.size());
  const long nc = std::max<long>(1, std::lround(opt_.p0 * static_cast<double>(n)));
  std::vector<double> sorted = gs_;
  std::sort(sorted.begin(), sorted.end(), std::greater<double>());
  const double gn = sorted[static_cast<std::size_t>(nc - 1)];
  const double gn1 = nc < n ? sorted[static_cast<std::size_t>(nc)] : kNegInf;
  // The level's threshold: the event's b once N·p0 points exceed it, else
  // the midpoint below the N·p0-th largest value.
  double bj = (std::isfinite(gn) && std::isfinite(gn1) && gn > gn1) ? 0.5 * (gn + gn1) : gn;
  const bool last = gn > opt_.threshold || bj >= opt_.threshold;
  if (last) bj = opt_.threshold;
  long above = 0;
  for (double x : gs_) above += x > bj;
  const double pj = static_cast<double>(above) / static_cast<double>(n);
  // Chain correlation of the indicator g > b_j (Au & Beck eq. 29); level 0
  // is independent.
  double gamma = 0;
  if (!chains_.empty() && pj > 0 && pj < 1) {
    long longest = 0;
    for (const Chain& ch : chains_) longest = std::max(longest, ch.length);
    for (long tau = 1; tau < longest; ++tau) {
      double sum = 0;
      long pairs = 0;
      for (const Chain& ch : chains_)
        for (long l = 0; l + tau < static_cast<long>(ch.states.size()); ++l) {
          sum += (ch.states[l] > bj) && (ch.states[l + tau] > bj);
          ++pairs;
        }
      if (pairs == 0) break;
      const double rho = (sum / static_cast<double>(pairs) - pj * pj) / (pj * (1 - pj));
      gamma += 2.0 * static_cast<double>(pairs) / static_cast<double>(n) * rho;
    }
  }
  const double cov = pj > 0 ? std::sqrt((1 - pj) / (static_cast<double>(n) * pj) * (1 + gamma)) : 0;
  levels_.push_back({bj, pj, above, gamma, cov});
  for (double x : gs_) max_g_ = std::max(max_g_, x);
  // Thresholds that stall (two levels in a row rising by less than 1e-4 of
  // their size) close in on sup g below b: the event is not reached.
  const std::size_t L = levels_.size();
  const auto tiny = [&](double hi, double lo) {
    return hi - lo <= 1e-4 * std::max(1.0, std::abs(hi));
  };
  const bool stalled = !last && L >= 3 &&
                       tiny(levels_[L - 1].threshold, levels_[L - 2].threshold) &&
                       tiny(levels_[L - 2].threshold, levels_[L - 3].threshold);
  if (last || above == 0 || stalled || static_cast<int>(L) >= opt_.max_levels) {
    done_ = true;
    reached_ = last && above > 0;
    if (!reached_) {
      // The event lies inside the last level's region {g > b_j} (b_j < b),
      // or, with no point above b_j, its bound is that of 0 of N points.
      upper_ = upper_bound();
      stalled_ = stalled || (above == 0 && !last);  // ties at the top: no level above
    }
    return;
  }
  // Seeds: the points above b_j, in level order; their chains make N points.
  std::vector<Chain> next;
  for (long k = 0; k < n; ++k)
    if (gs_[k] > bj) next.push_back({zs_[k], gs_[k], 0, {gs_[k]}, {zs_[k]}});
  const long m = static_cast<long>(next.size());
  for (long c = 0; c < m; ++c) next[c].length = n / m + (c < n % m ? 1 : 0);
  chains_ = std::move(next);
  step_ = 1;
  // Chains of length 1 (every point above b_j): the level is already made.
  long longest = 0;
  for (const Chain& ch : chains_) longest = std::max(longest, ch.length);
  if (longest <= 1) {
    gather_level();
    finish_level();
  }
}

SubsetSimulation::Result SubsetSimulation::result() const {
  Result r;
  r.levels = levels_;
  r.simulations = asked_count_;
  r.reached = reached_;
  if (reached_) {
    r.p = 1;
    double var = 0;
    for (const Level& l : levels_) {
      r.p *= l.p;
      var += l.cov * l.cov;
    }
    r.cov = std::sqrt(var);
  }
  r.upper = upper_;
  r.stalled = stalled_;
  r.max_g = max_g_;
  return r;
}

}  // namespace slipbench
