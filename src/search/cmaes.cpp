#include "search/cmaes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace slipbench {

double reflect_unit(double x) {
  if (!std::isfinite(x)) return 0.5;
  double u = std::fmod(x, 2.0);
  if (u < 0) u += 2.0;
  if (u > 1.0) u = 2.0 - u;
  // [0, 1): the quantile functions take u < 1.
  return std::min(u, 1.0 - 0x1.0p-53);
}

Cmaes::Cmaes(int n, std::uint64_t seed, const Options& opt) : n_(n), opt_(opt), rng_(seed) {
  lambda_ = opt.lambda0 > 0 ? opt.lambda0 : 4 + static_cast<int>(std::floor(3.0 * std::log(n)));
  start(false);
}

double Cmaes::normal() {
  // Box-Muller (both values used): reproducible on every standard library.
  if (have_spare_) {
    have_spare_ = false;
    return spare_;
  }
  double u1 = rng_.uniform();
  while (u1 <= 0) u1 = rng_.uniform();
  const double u2 = rng_.uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  spare_ = r * std::sin(2.0 * M_PI * u2);
  have_spare_ = true;
  return r * std::cos(2.0 * M_PI * u2);
}

void Cmaes::start(bool random_mean) {
  const double n = n_;
  // Tutorial, Table 1 (default strategy parameters).
  mu_ = lambda_ / 2;
  w_.resize(mu_);
  for (int i = 0; i < mu_; ++i) w_[i] = std::log((lambda_ + 1) / 2.0) - std::log(i + 1.0);
  w_ /= w_.sum();
  mueff_ = 1.0 / w_.squaredNorm();
  cs_ = (mueff_ + 2) / (n + mueff_ + 5);
  ds_ = 1 + 2 * std::max(0.0, std::sqrt((mueff_ - 1) / (n + 1)) - 1) + cs_;
  cc_ = (4 + mueff_ / n) / (n + 4 + 2 * mueff_ / n);
  c1_ = 2 / ((n + 1.3) * (n + 1.3) + mueff_);
  cmu_ = std::min(1 - c1_, 2 * (mueff_ - 2 + 1 / mueff_) / ((n + 2) * (n + 2) + mueff_));
  chin_ = std::sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n));
  mean_ = Eigen::VectorXd::Constant(n_, 0.5);
  if (!random_mean && static_cast<int>(opt_.mean0.size()) == n_)
    for (int i = 0; i < n_; ++i) mean_[i] = opt_.mean0[i];
  if (random_mean)
    for (int i = 0; i < n_; ++i) mean_[i] = rng_.uniform();
  sigma_ = opt_.sigma0;
  ps_ = Eigen::VectorXd::Zero(n_);
  pc_ = Eigen::VectorXd::Zero(n_);
  C_ = Eigen::MatrixXd::Identity(n_, n_);
  B_ = Eigen::MatrixXd::Identity(n_, n_);
  D_ = Eigen::VectorXd::Ones(n_);
  gen_ = 0;
  history_.clear();
  best_ever_ = std::numeric_limits<double>::infinity();
  best_gen_ = 0;
}

const std::vector<std::vector<double>>& Cmaes::ask() {
  y_.assign(lambda_, Eigen::VectorXd(n_));
  asked_.assign(lambda_, std::vector<double>(n_));
  Eigen::VectorXd z(n_);
  for (int k = 0; k < lambda_; ++k) {
    for (int i = 0; i < n_; ++i) z[i] = normal();
    y_[k] = B_ * D_.cwiseProduct(z);
    for (int i = 0; i < n_; ++i) asked_[k][i] = reflect_unit(mean_[i] + sigma_ * y_[k][i]);
  }
  return asked_;
}

void Cmaes::tell(const std::vector<double>& values) {
  const double n = n_;
  // Ranks (ties by ask order: deterministic).
  std::vector<int> order(lambda_);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const double fa = std::isnan(values[a]) ? std::numeric_limits<double>::infinity() : values[a];
    const double fb = std::isnan(values[b]) ? std::numeric_limits<double>::infinity() : values[b];
    return fa < fb;
  });
  // Selection and recombination: the mean moves in x-space (the reflection
  // is only how a point is read in the cube).
  Eigen::VectorXd yw = Eigen::VectorXd::Zero(n_);
  for (int i = 0; i < mu_; ++i) yw += w_[i] * y_[order[i]];
  mean_ += sigma_ * yw;
  // Step-size control: C^{-1/2} yw = B D^{-1} Bᵀ yw.
  const Eigen::VectorXd cinv_yw = B_ * (B_.transpose() * yw).cwiseQuotient(D_);
  ps_ = (1 - cs_) * ps_ + std::sqrt(cs_ * (2 - cs_) * mueff_) * cinv_yw;
  const double hs_norm = ps_.norm() / std::sqrt(1 - std::pow(1 - cs_, 2.0 * (gen_ + 1)));
  const bool hsig = hs_norm < (1.4 + 2 / (n + 1)) * chin_;
  pc_ = (1 - cc_) * pc_ + (hsig ? std::sqrt(cc_ * (2 - cc_) * mueff_) : 0.0) * yw;
  // Covariance matrix adaptation (rank-one and rank-μ).
  Eigen::MatrixXd rank_mu = Eigen::MatrixXd::Zero(n_, n_);
  for (int i = 0; i < mu_; ++i) rank_mu += w_[i] * y_[order[i]] * y_[order[i]].transpose();
  const double dh = hsig ? 0.0 : cc_ * (2 - cc_);
  C_ = (1 + c1_ * dh - c1_ - cmu_) * C_ + c1_ * pc_ * pc_.transpose() + cmu_ * rank_mu;
  sigma_ *= std::exp(std::min(1.0, (cs_ / ds_) * (ps_.norm() / chin_ - 1)));
  // Eigendecomposition C = B D² Bᵀ (n is small: every generation).
  C_ = 0.5 * (C_ + C_.transpose());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(C_);
  B_ = es.eigenvectors();
  D_ = es.eigenvalues().cwiseMax(1e-300).cwiseSqrt();
  ++gen_;

  // Stopping criteria of the restart scheme (Auger & Hansen 2005, §2).
  const double best = values[order[0]];
  history_.push_back(best);
  if (best < best_ever_) {
    best_ever_ = best;
    best_gen_ = gen_;
  }
  const long window = 10 + static_cast<long>(std::ceil(30.0 * n / lambda_));
  bool stop = false;
  const double span_x = sigma_ * std::sqrt(C_.diagonal().maxCoeff());
  if (span_x < opt_.tol_x) stop = true;  // TolX
  if (static_cast<long>(history_.size()) >= window) {
    const auto first = history_.end() - window;
    const auto [lo, hi] = std::minmax_element(first, history_.end());
    const double worst_now = values[order[lambda_ - 1]];
    if (std::isfinite(*lo) && std::isfinite(*hi) && *hi - *lo < opt_.tol_fun &&
        std::abs(worst_now - values[order[0]]) < opt_.tol_fun)
      stop = true;                                                               // TolFun
    if (gen_ - best_gen_ > window + static_cast<long>(0.2 * gen_)) stop = true;  // stagnation
  }
  if (D_.maxCoeff() > 1e7 * D_.minCoeff()) stop = true;  // ConditionCov (1e14)
  // NoEffectAxis: a step of 0.1σ along the principal axis changes nothing.
  if (!stop) {
    const int ax = static_cast<int>(gen_ % n_);
    const Eigen::VectorXd move = 0.1 * sigma_ * D_[ax] * B_.col(ax);
    if ((mean_ + move).cwiseEqual(mean_).all()) stop = true;
  }
  if (stop && restarts_ < opt_.max_restarts) {
    ++restarts_;
    lambda_ *= 2;
    start(true);
  }
}

}  // namespace slipbench
