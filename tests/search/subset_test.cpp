// Subset simulation (search/subset.hpp) on analytic limit states with known
// failure probabilities, and against OpenTURNS' SubsetSampling (the library
// as an oracle, through python3-openturns).
#include "search/subset.hpp"

#include <gtest/gtest.h>

#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>
#include <string>

#include "slipbench/util/rng.hpp"

using namespace slipbench;

namespace {

using Fn = std::function<double(const std::vector<double>&)>;

SubsetSimulation::Result run(const Fn& g, int dim, double b, long n, std::uint64_t seed) {
  SubsetSimulation::Options o;
  o.n = n;
  o.threshold = b;
  SubsetSimulation ss(dim, seed, o);
  while (!ss.done()) {
    const auto& pts = ss.ask();
    if (ss.done()) break;
    std::vector<double> v;
    for (const auto& z : pts) v.push_back(g(z));
    ss.tell(v);
  }
  return ss.result();
}

// Linear: g = Σz/√n, P(g > β) = Φ(−β).
double linear(const std::vector<double>& z) {
  return std::accumulate(z.begin(), z.end(), 0.0) / std::sqrt(static_cast<double>(z.size()));
}
// The four-branch series system (Waarts 2000; Schueremans & Van Gemert
// 2005; Echard, Gayton & Lemaire 2011, k = 7: p = 2.233e-3 by 1e6 Monte
// Carlo samples). Failure is min(...) <= 0, so g = −min(...) > 0.
double four_branch(const std::vector<double>& x) {
  const double a = x[0], c = x[1], s = std::sqrt(2.0);
  const double g1 = 3 + 0.1 * (a - c) * (a - c) - (a + c) / s;
  const double g2 = 3 + 0.1 * (a - c) * (a - c) + (a + c) / s;
  const double g3 = (a - c) + 7 / s;
  const double g4 = (c - a) + 7 / s;
  return -std::min({g1, g2, g3, g4});
}

double phi_upper(double beta) {
  return boost::math::cdf(boost::math::complement(boost::math::normal(0, 1), beta));
}

/// Runs OpenTURNS' SubsetSampling on `formula` (x1, ..., xn standard
/// normal, event formula > b); returns {p, cov} or {NaN, NaN}.
std::pair<double, double> openturns(const std::string& formula, int dim, double b, long n,
                                    int seed) {
  std::string vars;
  for (int i = 1; i <= dim; ++i) {
    if (i > 1) vars += ',';
    vars += "'x";
    vars += std::to_string(i);
    vars += '\'';
  }
  const std::string py =
      "import openturns as ot\n"
      "ot.RandomGenerator.SetSeed(" +
      std::to_string(seed) +
      ")\n"
      "f = ot.SymbolicFunction([" +
      vars + "], ['" + formula +
      "'])\n"
      "Y = ot.CompositeRandomVector(f, ot.RandomVector(ot.Normal(" +
      std::to_string(dim) +
      ")))\n"
      "a = ot.SubsetSampling(ot.ThresholdEvent(Y, ot.Greater(), " +
      std::to_string(b) +
      "))\n"
      "a.setMaximumOuterSampling(" +
      std::to_string(n) +
      ")\n"
      "a.setConditionalProbability(0.1)\n"
      "a.run()\n"
      "r = a.getResult()\n"
      "print(repr(r.getProbabilityEstimate()), repr(r.getCoefficientOfVariation()))\n";
  const std::string file = testing::TempDir() + "/ot_subset.py";
  std::FILE* f = std::fopen(file.c_str(), "w");
  std::fputs(py.c_str(), f);
  std::fclose(f);
  std::FILE* p = popen(("/usr/bin/python3 " + file).c_str(), "r");
  double pr = NAN, cov = NAN;
  if (p) {
    if (std::fscanf(p, "%lf %lf", &pr, &cov) != 2) pr = cov = NAN;
    pclose(p);
  }
  return {pr, cov};
}

struct Stats {
  int within = 0;    // of all seeds
  int within10 = 0;  // of the first 10
  double mean_p = 0, sd_p = 0, mean_cov = 0, mean_sims = 0;
};

Stats over_seeds(const Fn& g, int dim, double b, long n, double truth, int seeds) {
  Stats st;
  std::vector<double> ps;
  for (int s = 1; s <= seeds; ++s) {
    const auto r = run(g, dim, b, n, static_cast<std::uint64_t>(s));
    EXPECT_TRUE(r.reached) << "seed " << s;
    ps.push_back(r.p);
    const bool in = std::abs(r.p - truth) <= 2 * r.cov * r.p;
    st.within += in;
    if (s <= 10) st.within10 += in;
    st.mean_cov += r.cov / seeds;
    st.mean_sims += static_cast<double>(r.simulations) / seeds;
  }
  for (double p : ps) st.mean_p += p / seeds;
  for (double p : ps) st.sd_p += (p - st.mean_p) * (p - st.mean_p) / (seeds - 1);
  st.sd_p = std::sqrt(st.sd_p);
  return st;
}

}  // namespace

// β = 4.75 in 10 dimensions: p = Φ(−4.75) = 1.017e-6.
TEST(Subset, LinearLimitStateBeta475) {
  const double truth = phi_upper(4.75);
  EXPECT_NEAR(truth, 1.017e-6, 0.001e-6);
  const Stats st = over_seeds(linear, 10, 4.75, 4000, truth, 20);
  const double emp_cov = st.sd_p / st.mean_p;
  std::printf(
      "[figures] linear beta=4.75 (p=%.4g), N=4000/level, 20 seeds: mean p %.4g, %d/20 (%d of "
      "seeds 1-10) within 2 "
      "CoV, estimated CoV %.3f vs empirical %.3f, %.0f simulations (crude MC at that CoV: %.3g)\n",
      truth, st.mean_p, st.within, st.within10, st.mean_cov, emp_cov, st.mean_sims,
      (1 - truth) / (truth * st.mean_cov * st.mean_cov));
  EXPECT_GE(st.within10, 9);
  EXPECT_LT(st.mean_cov / emp_cov, 1.5);
  EXPECT_GT(st.mean_cov / emp_cov, 1 / 1.5);
}

// The four-branch system: the truth by 4e6 crude Monte Carlo samples here
// (CoV 1 %) and the published 2.233e-3.
TEST(Subset, FourBranchSeriesSystem) {
  Stream s(77);
  long hits = 0;
  const long m = 4000000;
  for (long k = 0; k < m; ++k) {
    double u1 = s.uniform();
    while (u1 <= 0) u1 = s.uniform();
    const double u2 = s.uniform(), r = std::sqrt(-2 * std::log(u1));
    hits += four_branch({r * std::cos(2 * M_PI * u2), r * std::sin(2 * M_PI * u2)}) > 0;
  }
  const double truth = static_cast<double>(hits) / m;
  EXPECT_NEAR(truth, 2.233e-3, 3 * std::sqrt(2.233e-3 / m));
  const Stats st = over_seeds(four_branch, 2, 0.0, 1000, truth, 20);
  const double emp_cov = st.sd_p / st.mean_p;
  std::printf(
      "[figures] four-branch (p=%.4g by %ld MC), N=1000/level, 20 seeds: mean p %.4g, %d/20 (%d of "
      "seeds 1-10) within 2 CoV, estimated CoV %.3f vs empirical %.3f, %.0f simulations\n",
      truth, m, st.mean_p, st.within, st.within10, st.mean_cov, emp_cov, st.mean_sims);
  EXPECT_GE(st.within10, 9);
  EXPECT_LT(st.mean_cov / emp_cov, 1.5);
  EXPECT_GT(st.mean_cov / emp_cov, 1 / 1.5);
}

// Against OpenTURNS 1.20's SubsetSampling on both limit states: the two
// estimates agree within their combined CoVs (two standard deviations).
TEST(Subset, AgreesWithOpenTurns) {
  struct Case {
    Fn g;
    std::string formula;
    int dim;
    double b;
    long n;
  };
  const std::vector<Case> cases = {
      {linear, "(x1+x2+x3+x4+x5+x6+x7+x8+x9+x10)/sqrt(10)", 10, 4.75, 4000},
      {four_branch,
       "-min(min(3+0.1*(x1-x2)^2-(x1+x2)/sqrt(2), 3+0.1*(x1-x2)^2+(x1+x2)/sqrt(2)), "
       "min((x1-x2)+7/sqrt(2), (x2-x1)+7/sqrt(2)))",
       2, 0.0, 4000},
  };
  for (const Case& c : cases) {
    const auto [pot, cot] = openturns(c.formula, c.dim, c.b, c.n, 3);
    ASSERT_TRUE(std::isfinite(pot)) << "python3-openturns did not run";
    const auto r = run(c.g, c.dim, c.b, c.n, 3);
    const double sd = std::hypot(r.cov * r.p, cot * pot);
    std::printf("[figures] %s: ours %.4g (CoV %.3f), OpenTURNS %.4g (CoV %.3f)\n",
                c.formula.substr(0, 20).c_str(), r.p, r.cov, pot, cot);
    EXPECT_LE(std::abs(r.p - pot), 2 * sd) << c.formula;
  }
}

// An event no point reaches: not an estimate but a bound.
TEST(Subset, UnreachableEventGivesAnUpperBound) {
  // g ≤ 1 everywhere; the event g > 2 is impossible.
  const auto r = run([](const std::vector<double>& z) { return std::tanh(z[0]); }, 2, 2.0, 500, 1);
  EXPECT_FALSE(r.reached);
  EXPECT_EQ(r.p, 0);
  EXPECT_GT(r.upper, 0);
  EXPECT_LT(r.upper, 1e-3);
  EXPECT_TRUE(r.stalled);  // the thresholds close in on sup g = 1, below 2
  EXPECT_LT(r.levels.size(), 20u);
}

// The bound of an unfinished estimate must be one its simulations support
// (issue 21, point 9: 161 simulations printed p < 1.4e-9). Over many
// seeds, a search cut after at most 4 levels of 20 points bounds P(g > b_last),
// the probability of its last level's region (known exactly for a linear
// g), at least 95 % of the time. The levels' point estimate Π p_j, which
// the old bound was, covers it about half the time: this test fails on it.
TEST(Subset, UpperBoundOfACutSearchCoversItsRegion) {
  const int seeds = 400;
  int covered = 0, covered_by_estimate = 0;
  for (int seed = 1; seed <= seeds; ++seed) {
    SubsetSimulation::Options o;
    o.n = 20;
    o.p0 = 0.2;
    o.threshold = 8.0;  // out of reach in 4 levels
    o.max_levels = 4;
    SubsetSimulation ss(2, static_cast<std::uint64_t>(seed), o);
    while (!ss.done()) {
      const auto& pts = ss.ask();
      if (ss.done()) break;
      std::vector<double> v;
      for (const auto& z : pts) v.push_back(linear(z));
      ss.tell(v);
    }
    const auto r = ss.result();
    ASSERT_FALSE(r.reached);
    ASSERT_GE(r.levels.size(), 1u);  // 4, or fewer where ties end it (above = 0)
    const double truth = phi_upper(r.levels.back().threshold);
    double estimate = 1;
    for (const auto& l : r.levels) estimate *= l.p;
    covered += r.upper >= truth;
    covered_by_estimate += estimate >= truth;
    EXPECT_DOUBLE_EQ(r.upper, ss.upper_bound());
  }
  std::printf("[figures] cut search: bound covers %d of %d, the levels' estimate %d\n", covered,
              seeds, covered_by_estimate);
  EXPECT_GE(covered, static_cast<int>(0.95 * seeds));
  EXPECT_LT(covered_by_estimate, static_cast<int>(0.8 * seeds));
}
