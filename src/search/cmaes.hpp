// CMA-ES with IPOP restarts on the unit cube, as an ask/tell batch searcher
// (issue "Adaptive studies" 2).
//
// Why not pagmo2: Debian 12's pagmo 2.18 evaluates a CMA-ES population one
// individual at a time (batch fitness evaluation for cmaes came in 2.19,
// esa/pagmo2 PR #520), and its evolve() owns the loop, so neither our
// journal replay nor an exact simulation budget fits. This is the algorithm
// of Hansen, "The CMA Evolution Strategy: A Tutorial" (arXiv:1604.00772,
// 2016), Table 1 and its default parameters, with the increasing-population
// restarts of Auger & Hansen, "A Restart CMA Evolution Strategy With
// Increasing Population Size" (CEC 2005). tests/search/cmaes_test.cpp checks
// it against pagmo2's cmaes on standard functions.
//
// The search runs in x ∈ R^n; a point of the cube is u = reflect(x) (mirror
// at 0 and 1, period 2), so every x is feasible and the distribution is not
// distorted inside the cube. Minimizes: a caller that maximizes passes the
// negated value. Only the ranking of a generation's values is used, so any
// totally ordered key works (an infeasible evaluation gets +inf).
//
// Determinism: every random number comes from one SplitMix64 stream
// (study/rng.hpp) with normals by the Box-Muller transform written out, so a
// search is the same on every machine and for any thread count.
// Not thread-safe; ask() and tell() alternate.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <vector>

#include "slipbench/util/rng.hpp"

namespace slipbench {

/// Mirrors x into [0, 1) (period 2): 1.2 → 0.8, −0.1 → 0.1.
double reflect_unit(double x);

class Cmaes {
 public:
  struct Options {
    double sigma0 = 0.3;        ///< initial step, in units of the cube's side
    int lambda0 = 0;            ///< first population size (0: 4 + ⌊3 ln n⌋)
    double tol_x = 1e-7;        ///< stop a run when σ·max√C_ii falls below (cube units)
    double tol_fun = 1e-12;     ///< ... or the generation's value range over 10 + 30n/λ
                                ///< generations falls below (absolute)
    int max_restarts = 1000;    ///< IPOP restarts, each doubling λ
    std::vector<double> mean0;  ///< first mean (a point of the cube); empty: the centre
  };

  /// n ≥ 1 dimensions; the first mean is Options::mean0 (then random).
  Cmaes(int n, std::uint64_t seed, const Options& opt);
  Cmaes(int n, std::uint64_t seed) : Cmaes(n, seed, Options{}) {}

  /// The next generation's points of the cube (λ of them).
  const std::vector<std::vector<double>>& ask();
  /// Their values (lower is better), in ask() order. Restarts when a
  /// stopping criterion holds.
  void tell(const std::vector<double>& values);

  int restarts() const { return restarts_; }
  long generation() const { return gen_; }  ///< within the current restart
  int lambda() const { return lambda_; }
  double sigma() const { return sigma_; }

 private:
  void start(bool random_mean);
  double normal();

  int n_;
  Options opt_;
  Stream rng_;
  bool have_spare_ = false;
  double spare_ = 0;
  int lambda_ = 0, mu_ = 0, restarts_ = 0;
  long gen_ = 0;
  double mueff_ = 0, cs_ = 0, ds_ = 0, cc_ = 0, c1_ = 0, cmu_ = 0, chin_ = 0, sigma_ = 0;
  Eigen::VectorXd w_, mean_, ps_, pc_, D_;
  Eigen::MatrixXd C_, B_;
  std::vector<Eigen::VectorXd> y_;  // the generation's steps B D z
  std::vector<std::vector<double>> asked_;
  std::vector<double> history_;  // best value of each recent generation
  double best_ever_ = 0;
  long best_gen_ = 0;
};

}  // namespace slipbench
