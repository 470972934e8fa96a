// Subset simulation (Au & Beck, "Estimation of small failure probabilities
// in high dimensions by subset simulation", Prob. Eng. Mech. 16, 2001) as an
// ask/tell batch algorithm in standard normal space (issue "Adaptive
// studies" 3).
//
// Estimates p = P(g(Z) > b), Z ~ N(0, I_n), for a performance function g
// that the caller evaluates (NaN or −inf: outside every level):
//   level 0: N independent points;
//   level j: the intermediate threshold b_j is the midpoint of the N·p0-th
//     and next largest values (or that value where they tie), p_j the
//     fraction of the level's N points above it (p0 unless there are ties);
//     the m points above seed m Markov chains (modified Metropolis, Au &
//     Beck §3: each coordinate proposes z_i + U(−a, a) and keeps it with
//     probability min(1, φ(ξ_i)/φ(z_i)); the candidate is accepted if
//     g(ξ) > b_j, else the chain repeats its state) that together give the
//     next level's N points;
//   until at least N·p0 points exceed b (then the last p_j is their
//   fraction), or a level has no point above its threshold, or the
//   thresholds stall (two levels in a row rising by less than 1e-4 of their
//   size: they close in on the supremum of g, below b), or max_levels; in
//   those the event is not reached: result().reached = false, with an upper
//   bound on p (upper_bound(), below).
// p = Π p_j; its coefficient of variation is Au & Beck's (eqs. 26-29): per
// level δ_j² = (1 − p_j)/(N p_j)·(1 + γ_j), γ_j = 2 Σ_τ (n_τ/N) ρ_j(τ) from
// the chains' indicator autocorrelation ρ_j at lag τ (n_τ pairs), γ_0 = 0,
// and δ² = Σ δ_j² (levels taken as uncorrelated, as Au & Beck and
// OpenTURNS do).
//
// A candidate equal to its chain's state (no coordinate moved) is not asked
// again: its value is known. Every random number comes from SplitMix64
// streams (study/rng.hpp), so a run is the same on every machine.
// Not thread-safe; ask() and tell() alternate until done().
#pragma once

#include <cstdint>
#include <vector>

namespace slipbench {

class SubsetSimulation {
 public:
  struct Options {
    double p0 = 0.1;       ///< conditional probability of a level, in (0, 0.5]
    long n = 1000;         ///< points per level (N)
    double threshold = 0;  ///< the event is g > threshold
    int max_levels = 40;
    double proposal = 1.0;  ///< half-width a of the uniform proposal
  };
  struct Level {
    double threshold;  ///< b_j (the event's b for the last level)
    double p;          ///< conditional probability estimate p_j
    long above;        ///< points above b_j among the level's N
    double gamma;      ///< chain correlation factor γ_j
    double cov;        ///< δ_j
  };
  struct Result {
    bool reached = false;  ///< some point of the last level is in the event
    double p = 0;          ///< estimate (reached) — else 0
    double cov = 0;        ///< its coefficient of variation
    double upper = 0;      ///< not reached: approximate 95 % upper bound on p
    long simulations = 0;  ///< evaluations asked
    /// Not reached because the thresholds stalled (two levels in a row rose
    /// by less than 1e-4 of their size): they close in on sup g < b.
    bool stalled = false;
    double max_g = 0;  ///< the largest value seen
    std::vector<Level> levels;
  };

  SubsetSimulation(int dim, std::uint64_t seed, const Options& opt);

  bool done() const { return done_; }
  /// The points to evaluate next (standard normal coordinates).
  const std::vector<std::vector<double>>& ask();
  /// Their values g, in ask() order.
  void tell(const std::vector<double>& g);
  /// The level (0, 1, ...) and, per asked point, its chain (−1 at level 0).
  int level() const { return static_cast<int>(levels_.size()); }
  const std::vector<long>& asked_chains() const { return asked_chain_; }
  Result result() const;
  /// An approximate 95 % upper bound on P(g > b_L) for the last finished
  /// level L (so on p, whose event lies inside it), from the finished
  /// levels only: Π_j of the one-sided Clopper–Pearson bound on level j's
  /// p_j at confidence 1 − 0.05/L (Bonferroni over the L factors), each
  /// from the level's effective sample N/(1 + max(γ_j, 0)) (its chains are
  /// correlated). 1 before the first level. A bound of the levels' point
  /// estimates alone (Π p_j) is no bound: 161 simulations of 10 a level
  /// printed p < 1.4e-9 (issue 21, point 9); this one is ≈ 1e-3 there.
  double upper_bound() const;

 private:
  struct Chain {
    std::vector<double> z;  // current state
    double g;
    long length;                 // states this chain must produce (seed included)
    std::vector<double> states;  // g of each state so far (for the correlation)
    std::vector<std::vector<double>> zs;
  };
  void finish_level();
  void gather_level();

  int dim_;
  std::uint64_t seed_;
  Options opt_;
  bool done_ = false;
  long asked_count_ = 0;  // evaluations asked in total (the candidate streams' index)
  // The current level's N points (z and g), in chain order.
  std::vector<std::vector<double>> zs_;
  std::vector<double> gs_;
  // Previous level's chains (empty at level 0); the per-chain state values
  // give the correlation of the level's indicator.
  std::vector<Chain> chains_;
  long step_ = 0;  // chain step within the level
  std::vector<long> asked_chain_;
  std::vector<std::vector<double>> asked_;
  std::vector<std::vector<double>> candidates_;  // per chain (this step)
  std::vector<Level> levels_;
  bool reached_ = false, stalled_ = false;
  double upper_ = 0, max_g_ = -1e308;
};

}  // namespace slipbench
