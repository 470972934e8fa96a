// Sampling tests: value syntax errors, marginal distributions against their
// exact CDFs and moments, the stratification properties of the Sobol and
// Latin hypercube samplers, grid coverage, reproducibility of run i, and the
// Assumption 2 normalization of physical stiffnesses.
#include "slipbench/study/sampling.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <boost/random/sobol.hpp>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "slipbench/util/rng.hpp"

using namespace slipbench;

namespace {

Study study_from(const std::string& text) {
  return make_study(parse_study_text(text, "test.ini"));
}

double Phi(double z) {
  return 0.5 * std::erfc(-z / std::sqrt(2.0));
}
double phi(double z) {
  return std::exp(-0.5 * z * z) / std::sqrt(2.0 * M_PI);
}

// Kolmogorov–Smirnov statistic of a sample against a continuous CDF.
template <class F>
double ks_statistic(std::vector<double> x, F cdf) {
  std::sort(x.begin(), x.end());
  const double n = static_cast<double>(x.size());
  double d = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double f = cdf(x[i]);
    d = std::max({d, (static_cast<double>(i) + 1) / n - f, f - static_cast<double>(i) / n});
  }
  return d;
}

struct Moments {
  double mean, var, se_mean, se_var;
};
Moments moments(const std::vector<double>& x) {
  const double n = static_cast<double>(x.size());
  double m = 0;
  for (double v : x) m += v;
  m /= n;
  double m2 = 0, m4 = 0;
  for (double v : x) {
    const double d2 = (v - m) * (v - m);
    m2 += d2;
    m4 += d2 * d2;
  }
  m2 /= n;
  m4 /= n;
  return {m, m2, std::sqrt(m2 / n), std::sqrt((m4 - m2 * m2) / n)};
}

// Expects an InputError whose message names the key and the value text.
void expect_input_error(const std::string& study_text, const std::string& key,
                        const std::string& value) {
  try {
    (void)study_from(study_text);
    ADD_FAILURE() << "no InputError for " << key << " = " << value;
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("'" + key + "'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("'" + value + "'"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

std::string section_of(const std::string& key) {
  return key.substr(0, key.find('.'));
}
std::string name_of(const std::string& key) {
  return key.substr(key.find('.') + 1);
}

void expect_value_error(const std::string& key, const std::string& value,
                        const std::string& extra = "") {
  SCOPED_TRACE(key + " = " + value);
  expect_input_error(extra + "[" + section_of(key) + "]\n" + name_of(key) + " = " + value + "\n",
                     key, value);
}

}  // namespace

// ---------------------------------------------------------------- parse errors

TEST(SamplingParse, UnknownDistributionAndArity) {
  expect_value_error("controller.k2", "gauss(0, 1)");
  expect_value_error("controller.k2", "uniform(1)");
  expect_value_error("controller.k2", "uniform(1, 2, 3)");
  expect_value_error("controller.k2", "normal(1)");
  expect_value_error("controller.k2", "truncnormal(1, 1, 0)");
  expect_value_error("controller.k2", "uniform()");
  expect_value_error("controller.k2", "uniform(1, 2");
}

TEST(SamplingParse, BoundsAndScale) {
  expect_value_error("controller.k2", "uniform(2, 1)");
  expect_value_error("controller.k2", "uniform(1, 1)");
  expect_value_error("controller.k2", "loguniform(0, 1)");
  expect_value_error("controller.k2", "loguniform(-1, 1)");
  expect_value_error("controller.k2", "loguniform(2, 1)");
  expect_value_error("controller.k2", "normal(1, 0)");
  expect_value_error("controller.k2", "normal(1, -1)");
  expect_value_error("controller.k2", "truncnormal(1, 0, 0, 2)");
  expect_value_error("controller.k2", "truncnormal(1, 1, 2, 2)");
  expect_value_error("controller.k2", "truncnormal(1, 1, 3, 2)");
}

TEST(SamplingParse, NonNumericAndNonFiniteParameters) {
  expect_value_error("controller.k2", "uniform(a, 2)");
  expect_value_error("controller.k2", "uniform(1, nan)");
  expect_value_error("controller.k2", "uniform(1, inf)");
  expect_value_error("controller.k2", "normal(-inf, 1)");
  expect_value_error("controller.k2", "uniform(1, 1e999)");
  expect_value_error("controller.k2", "uniform(1, 2x)");
  expect_value_error("controller.k2", "uniform(1, )");
}

TEST(SamplingParse, ChoiceOptions) {
  expect_value_error("path.kind", "choice()");
  expect_value_error("path.kind", "choice(circle, hexagon)");
  expect_value_error("path.kind", "choice(circle, , line)");
  expect_value_error("controller.k2", "choice(1, -2)");  // k2 must be > 0
  expect_value_error("path.spline_points", "choice(8, 2)");
  // A continuous draw on an integer or word key can never be valid.
  expect_value_error("path.spline_points", "uniform(4, 10)");
  expect_value_error("path.kind", "uniform(0, 1)");
  // Accepted: words, numbers, whitespace anywhere.
  EXPECT_NO_THROW(study_from("[path]\nkind = choice(rhombus, circle, spline)\n"));
  EXPECT_NO_THROW(study_from("[path]\nspline_points = choice( 5 ,6,  12 )\n"));
  EXPECT_NO_THROW(study_from("[controller]\nk2 =  uniform ( 0.5 ,2 ) \n"));
}

TEST(SamplingParse, KeysThatTakeNoDistribution) {
  expect_value_error("study.runs", "uniform(1, 10)");
  expect_value_error("study.runs", "choice(10, 20)");
  expect_value_error("study.seed", "choice(1, 2)");
  expect_value_error("study.sampler", "choice(random, sobol)");
  expect_value_error("path.waypoints", "choice(1, 2)");
}

TEST(SamplingParse, FixedValuesAreValidated) {
  expect_value_error("contact.eps", "-1");
  expect_value_error("study.runs", "0");
  expect_value_error("study.runs", "2.5");
  expect_value_error("study.sampler", "halton");
  expect_value_error("path.kind", "hexagon");
}

TEST(SamplingParse, GridNeedsGridSamplerAndViceVersa) {
  expect_value_error("controller.k2", "grid(1, 2)");
  expect_value_error("controller.k2", "grid(1, 2)", "[study]\nsampler = sobol\n");
  expect_input_error("[study]\nsampler = grid\n[controller]\nk2 = choice(1, 2)\n", "study.sampler",
                     "grid");
  EXPECT_NO_THROW(study_from("[study]\nsampler = grid\n[controller]\nk2 = grid(1, 2)\n"));
}

TEST(SamplingParse, MessageFormat) {
  try {
    (void)study_from("[study]\nruns = 5\n\n[controller]\nk2 = uniform(3, 1)\n");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("test.ini:5: key 'controller.k2' = 'uniform(3, 1)': ", 0), 0u) << msg;
  }
  // parse_distribution directly, with its own `where`.
  try {
    (void)parse_distribution("path.kind", "choice(circle, hexagon)", "f.ini:9");
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("f.ini:9: key 'path.kind' = 'choice(circle, hexagon)': ", 0), 0u) << msg;
    EXPECT_NE(msg.find("hexagon"), std::string::npos);
  }
}

TEST(SamplingParse, FixedPartIsChecked) {
  // contact.D without contact.G fails finalize_scenario, even with other keys random.
  EXPECT_THROW(study_from("[contact]\nD = 1e4\n[controller]\nk2 = uniform(1, 2)\n"), InputError);
  // A fillet too large for the rhombus.
  EXPECT_THROW(study_from("[path]\nfillet = 10\n"), InputError);
}

// ------------------------------------------------------------ inverse CDF

TEST(SamplingAt, QuantilesFromTheory) {
  const auto num = [](const Distribution& d, double u) { return std::stod(d.at(u)); };
  const Distribution un = parse_distribution("controller.k2", "uniform(2, 6)", "t");
  EXPECT_DOUBLE_EQ(num(un, 0.0), 2.0);
  EXPECT_DOUBLE_EQ(num(un, 0.25), 3.0);
  const Distribution lu = parse_distribution("controller.k2", "loguniform(0.01, 100)", "t");
  EXPECT_NEAR(num(lu, 0.5), 1.0, 1e-14);
  EXPECT_NEAR(num(lu, 0.25), 0.1, 1e-15);
  const Distribution no = parse_distribution("initial.d0", "normal(1, 2)", "t");
  EXPECT_NEAR(num(no, 0.5), 1.0, 1e-14);
  EXPECT_NEAR(num(no, 0.975), 1.0 + 2.0 * 1.959963984540054, 1e-12);
  EXPECT_TRUE(std::isfinite(num(no, 0.0)));
  EXPECT_TRUE(std::isfinite(num(no, std::nextafter(1.0, 0.0))));
  // truncnormal(0, 1, 0, inf-ish) is the half-normal: median Φ^-1(0.75).
  const Distribution tn = parse_distribution("initial.d0", "truncnormal(0, 1, 0, 50)", "t");
  EXPECT_NEAR(num(tn, 0.5), 0.6744897501960817, 1e-12);
  EXPECT_GE(num(tn, 0.0), 0.0);
  // Far in the upper tail: the quantile stays inside [a, b] and is not degenerate.
  const Distribution tail = parse_distribution("initial.d0", "truncnormal(0, 1, 10, 11)", "t");
  const double t0 = num(tail, 0.0), t1 = num(tail, 0.5), t2 = num(tail, 0.999);
  EXPECT_GE(t0, 10.0);
  EXPECT_LT(t0, t1);
  EXPECT_LT(t1, t2);
  EXPECT_LE(t2, 11.0);
  // Exponential tail approximation: median of the excess over 10 ≈ ln 2 / 10.
  EXPECT_NEAR(t1 - 10.0, std::log(2.0) / 10.0, 0.01);
  const Distribution ch = parse_distribution("path.kind", "choice(rhombus, circle, line)", "t");
  EXPECT_EQ(ch.at(0.0), "rhombus");
  EXPECT_EQ(ch.at(0.34), "circle");
  EXPECT_EQ(ch.at(0.999), "line");
  // Round trip of %.17g text.
  const double x = std::stod(un.at(0.123456789));
  EXPECT_EQ(x, 2.0 + 4.0 * 0.123456789);
}

// ------------------------------------------------------------ marginals

TEST(SamplingMarginals, RandomSamplerMatchesTheDistributions) {
  const long n = 10000;
  const Study st = study_from(
      "[study]\nruns = 10000\nseed = 42\n"
      "[controller]\nv_star = uniform(0.01, 0.05)\nk2 = loguniform(0.1, 10)\n"
      "[path]\nkind = choice(rhombus, circle, spline, line)\n"
      "[initial]\nd0 = normal(0.5, 2)\nalpha0 = truncnormal(0.2, 1, -0.5, 1.5)\n");
  ASSERT_EQ(st.total_runs(), n);
  std::vector<double> v, k2, d0, a0;
  std::map<std::string, long> kinds;
  for (long i = 0; i < n; ++i) {
    const Scenario sc = scenario_for(st, i);
    v.push_back(sc.controller.v_star);
    k2.push_back(sc.controller.k2);
    d0.push_back(sc.initial.d0);
    a0.push_back(sc.initial.alpha0);
    ++kinds[path_kind_name(sc.path.kind)];
  }
  const double d_crit = 1.95 / std::sqrt(static_cast<double>(n));  // α = 0.001
  EXPECT_LT(ks_statistic(v, [](double x) { return (x - 0.01) / 0.04; }), d_crit);
  EXPECT_LT(ks_statistic(k2, [](double x) { return (std::log10(x) + 1.0) / 2.0; }), d_crit);
  for (double x : v) ASSERT_TRUE(x >= 0.01 && x <= 0.05);
  for (double x : k2) ASSERT_TRUE(x >= 0.1 && x <= 10);

  const Moments md = moments(d0);
  EXPECT_NEAR(md.mean, 0.5, 4 * md.se_mean);
  EXPECT_NEAR(md.var, 4.0, 4 * md.se_var);
  EXPECT_LT(ks_statistic(d0, [](double x) { return Phi((x - 0.5) / 2.0); }), d_crit);

  // Truncated normal moments (Johnson, Kotz & Balakrishnan).
  const double mu = 0.2, s = 1, a = -0.5, b = 1.5;
  const double al = (a - mu) / s, be = (b - mu) / s, z = Phi(be) - Phi(al);
  const double lam = (phi(al) - phi(be)) / z;
  const double tmean = mu + s * lam;
  const double tvar = s * s * (1 + (al * phi(al) - be * phi(be)) / z - lam * lam);
  const Moments ma = moments(a0);
  EXPECT_NEAR(ma.mean, tmean, 4 * ma.se_mean);
  EXPECT_NEAR(ma.var, tvar, 4 * ma.se_var);
  for (double x : a0) ASSERT_TRUE(x >= a && x <= b) << x;
  EXPECT_LT(ks_statistic(a0, [&](double x) { return (Phi((x - mu) / s) - Phi(al)) / z; }), d_crit);

  ASSERT_EQ(kinds.size(), 4u);
  const double p = 0.25, sd = std::sqrt(p * (1 - p) / static_cast<double>(n));
  for (const auto& [kind, count] : kinds)
    EXPECT_NEAR(static_cast<double>(count) / static_cast<double>(n), p, 4 * sd) << kind;
}

TEST(SamplingMarginals, DrawsAreIndependentAcrossKeys) {
  // Two uniform keys: the correlation of 10k independent pairs is within 4/sqrt(n) of 0.
  const Study st =
      study_from("[study]\nruns = 10000\n[initial]\nd0 = uniform(0, 1)\nalpha0 = uniform(0, 1)\n");
  double sxy = 0;
  for (long i = 0; i < st.runs; ++i) {
    const Scenario sc = scenario_for(st, i);
    sxy += (sc.initial.d0 - 0.5) * (sc.initial.alpha0 - 0.5);
  }
  const double corr = sxy / static_cast<double>(st.runs) * 12.0;
  EXPECT_NEAR(corr, 0.0, 4.0 / std::sqrt(static_cast<double>(st.runs)));
}

// ------------------------------------------------------------ Sobol

// Run i of a sobol study is point i of the Sobol sequence (point 0 the origin)
// XORed with a digital shift per key; with uniform(0, 1) keys the value is the
// shifted point's top 53 bits. XOR with run 0 (the shift itself) recovers the
// unshifted point.
std::uint64_t top53(double x) {
  return static_cast<std::uint64_t>(std::ldexp(x, 53));
}

TEST(SamplingSobol, FirstPointsAreTheSobolSequence) {
  // The 2-D Sobol sequence (dimension 1: van der Corput in Gray-code order,
  // dimension 2: primitive polynomial x + 1, m1 = 1), points 0..7.
  const double expected[8][2] = {{0, 0},         {0.5, 0.5},     {0.75, 0.25},   {0.25, 0.75},
                                 {0.375, 0.375}, {0.875, 0.875}, {0.625, 0.125}, {0.125, 0.625}};
  const Study st = study_from(
      "[study]\nruns = 8\nsampler = sobol\n[initial]\nd0 = uniform(0, 1)\nalpha0 = uniform(0, "
      "1)\n");
  const Scenario s0 = scenario_for(st, 0);
  EXPECT_FALSE(s0.initial.d0 == 0 && s0.initial.alpha0 == 0);  // not at the origin
  for (long i = 0; i < 8; ++i) {
    const Scenario sc = scenario_for(st, i);
    EXPECT_EQ(top53(sc.initial.d0) ^ top53(s0.initial.d0), top53(expected[i][0])) << i;
    EXPECT_EQ(top53(sc.initial.alpha0) ^ top53(s0.initial.alpha0), top53(expected[i][1])) << i;
  }
  // Another seed: another shift, the same unshifted points.
  const Study other = study_from(
      "[study]\nruns = 8\nseed = 2\nsampler = sobol\n[initial]\nd0 = uniform(0, 1)\nalpha0 = "
      "uniform(0, 1)\n");
  const Scenario o0 = scenario_for(other, 0);
  EXPECT_NE(o0.initial.d0, s0.initial.d0);
  for (long i = 0; i < 8; ++i)
    EXPECT_EQ(top53(scenario_for(other, i).initial.d0) ^ top53(o0.initial.d0),
              top53(expected[i][0]));
}

TEST(SamplingSobol, FirstPowerOfTwoPointsAreStratified) {
  const int m_max = 10;
  const long n = 1L << m_max;
  const Study st = study_from("[study]\nruns = " + std::to_string(n) +
                              "\nsampler = sobol\n[initial]\nd0 = uniform(0, 1)\nalpha0 = "
                              "uniform(0, 1)\n");
  std::vector<double> x(n), y(n);
  for (long i = 0; i < n; ++i) {
    const Scenario sc = scenario_for(st, i);
    x[i] = sc.initial.d0;
    y[i] = sc.initial.alpha0;
  }
  for (int m = 0; m <= m_max; ++m) {
    const long k = 1L << m;
    std::vector<int> cx(k, 0), cy(k, 0);
    for (long i = 0; i < k; ++i) {
      ++cx[static_cast<long>(x[i] * k)];
      ++cy[static_cast<long>(y[i] * k)];
    }
    for (long j = 0; j < k; ++j) {
      ASSERT_EQ(cx[j], 1) << "m = " << m << ", interval " << j;
      ASSERT_EQ(cy[j], 1) << "m = " << m << ", interval " << j;
    }
  }
  // The first two Sobol dimensions form a (0, m, 2)-net: every elementary box
  // of area 2^-m (2^a by 2^(m-a) cells) holds exactly one of the first 2^m points.
  for (int a = 0; a <= m_max; ++a) {
    std::set<std::pair<long, long>> cells;
    for (long i = 0; i < n; ++i)
      cells.insert(
          {static_cast<long>(x[i] * (1L << a)), static_cast<long>(y[i] * (1L << (m_max - a)))});
    EXPECT_EQ(static_cast<long>(cells.size()), n) << "a = " << a;
  }
}

TEST(SamplingSobol, PointAloneEqualsSequentialGeneration) {
  const int dim = 3;
  const Study st = study_from(
      "[study]\nruns = 600\nsampler = sobol\n"
      "[controller]\nk2 = uniform(0, 1)\n"
      "[initial]\nd0 = uniform(0, 1)\nalpha0 = uniform(0, 1)\n");
  const Scenario s0 = scenario_for(st, 0);
  const std::uint64_t shift[dim] = {top53(s0.controller.k2), top53(s0.initial.d0),
                                    top53(s0.initial.alpha0)};
  // Boost's engine starts at point 1 (it omits the origin): its k-th vector is point k + 1.
  boost::random::sobol seq(dim);
  for (long i = 1; i < 600; ++i) {
    std::uint64_t p[dim];
    for (int d = 0; d < dim; ++d) p[d] = seq() >> 11;
    if (i % 37 != 1 && i != 599) continue;
    const Scenario sc = scenario_for(st, i);  // computed alone, after nothing else
    EXPECT_EQ(top53(sc.controller.k2) ^ shift[0], p[0]) << i;
    EXPECT_EQ(top53(sc.initial.d0) ^ shift[1], p[1]) << i;
    EXPECT_EQ(top53(sc.initial.alpha0) ^ shift[2], p[2]) << i;
  }
  // Boost API facts scenario_for relies on: seed(k) skips to vector k, like
  // discard(k * dim) or k * dim sequential calls.
  boost::random::sobol a(dim), b(dim), c(dim);
  for (int k = 0; k < 500 * dim; ++k) (void)a();
  b.seed(500);
  c.discard(500 * dim);
  for (int d = 0; d < dim; ++d) {
    const auto x = a();
    EXPECT_EQ(x, b());
    EXPECT_EQ(x, c());
  }
  EXPECT_EQ(boost::random::sobol::max(), ~std::uint64_t{0});
}

// ------------------------------------------------------------ LHS

TEST(SamplingLhs, OneRunPerStratumPerKey) {
  const long n = 997;
  const Study st = study_from("[study]\nruns = " + std::to_string(n) +
                              "\nsampler = lhs\nseed = 9\n"
                              "[controller]\nk2 = loguniform(0.1, 10)\n"
                              "[initial]\nd0 = uniform(0, 1)\nalpha0 = normal(0, 0.3)\n");
  std::vector<int> c1(n, 0), c2(n, 0), c3(n, 0);
  std::vector<double> d0;
  for (long i = 0; i < n; ++i) {
    const Scenario sc = scenario_for(st, i);
    d0.push_back(sc.initial.d0);
    ++c1[static_cast<long>(std::floor((std::log10(sc.controller.k2) + 1) / 2 * n))];
    ++c2[static_cast<long>(std::floor(sc.initial.d0 * n))];
    ++c3[static_cast<long>(std::floor(Phi(sc.initial.alpha0 / 0.3) * n))];
  }
  for (long j = 0; j < n; ++j) {
    ASSERT_EQ(c1[j], 1) << "k2 stratum " << j;
    ASSERT_EQ(c2[j], 1) << "d0 stratum " << j;
    ASSERT_EQ(c3[j], 1) << "alpha0 stratum " << j;
  }
  // The strata are permuted, not in run order: runs 0..99 are not the lowest 100 strata.
  long low = 0;
  for (long i = 0; i < 100; ++i) low += d0[i] < 100.0 / n ? 1 : 0;
  EXPECT_LT(low, 50);
}

TEST(SamplingLhs, KeysAreNotPermutedAlike) {
  const Study st = study_from(
      "[study]\nruns = 500\nsampler = lhs\n[initial]\nd0 = uniform(0, 1)\nalpha0 = uniform(0, "
      "1)\n");
  long same = 0;
  for (long i = 0; i < 500; ++i) {
    const Scenario sc = scenario_for(st, i);
    same += static_cast<long>(sc.initial.d0 * 500) == static_cast<long>(sc.initial.alpha0 * 500);
  }
  EXPECT_LT(same, 10);  // independent permutations: about 1 coincidence expected
}

// ------------------------------------------------------------ grid

TEST(SamplingGrid, EveryCombinationAppearsRunsTimes) {
  const Study st = study_from(
      "[study]\nruns = 3\nsampler = grid\n"
      "[controller]\nk2 = grid(1, 2, 3)\nk3 = uniform(1, 2)\n"
      "[path]\nkind = grid(rhombus, circle)\n");
  ASSERT_EQ(st.total_runs(), 3 * 3 * 2);
  std::map<std::pair<double, std::string>, int> count;
  std::set<double> k3;
  for (long i = 0; i < st.total_runs(); ++i) {
    const Scenario sc = scenario_for(st, i);
    ++count[{sc.controller.k2, path_kind_name(sc.path.kind)}];
    k3.insert(sc.controller.k3);
    EXPECT_TRUE(sc.controller.k3 >= 1 && sc.controller.k3 <= 2);
  }
  // Runs [p·runs, (p+1)·runs) share grid point p, decoded in mixed radix over
  // the grid keys in key order (controller.k2, then path.kind), the last fastest.
  const double k2s[3] = {1, 2, 3};
  const char* kinds[2] = {"rhombus", "circle"};
  for (long i = 0; i < st.total_runs(); ++i) {
    const Scenario sc = scenario_for(st, i);
    const long p = i / 3;
    EXPECT_EQ(sc.controller.k2, k2s[p / 2]) << i;
    EXPECT_STREQ(path_kind_name(sc.path.kind), kinds[p % 2]) << i;
  }
  ASSERT_EQ(count.size(), 6u);
  for (double k2 : {1.0, 2.0, 3.0})
    for (const char* kind : {"rhombus", "circle"}) EXPECT_EQ((count[{k2, kind}]), 3);
  EXPECT_EQ(k3.size(), 3u);  // one draw per replicate, shared by the 6 grid points
  EXPECT_THROW(scenario_for(st, st.total_runs()), std::out_of_range);
  // A single grid key with 4 options and runs = 1.
  const Study one = study_from("[study]\nruns = 1\nsampler = grid\n[sim]\nt_end = grid(1,2,3,4)\n");
  EXPECT_EQ(one.total_runs(), 4);
  std::set<double> t;
  for (long i = 0; i < 4; ++i) t.insert(scenario_for(one, i).sim.t_end);
  EXPECT_EQ(t, (std::set<double>{1, 2, 3, 4}));
}

// ------------------------------------------------------------ reproducibility

TEST(SamplingReproducibility, RunIIsAPureFunction) {
  for (const char* sampler : {"random", "sobol", "lhs", "grid"}) {
    SCOPED_TRACE(sampler);
    const std::string body =
        "[controller]\nv_star = uniform(0.01, 0.05)\nk2 = normal(1, 0.1)\n"
        "[path]\nkind = choice(rhombus, circle)\n"
        "[initial]\nd0 = " +
        std::string(std::string(sampler) == "grid" ? "grid(0, 0.1)" : "uniform(-1, 1)") + "\n";
    const std::string text =
        std::string("[study]\nruns = 50\nseed = 3\nsampler = ") + sampler + "\n" + body;
    const Study st = study_from(text);
    const long n = st.total_runs();
    std::vector<Scenario> forward;
    for (long i = 0; i < n; ++i) forward.push_back(scenario_for(st, i));
    const Study again = study_from(text);
    for (long i = n - 1; i >= 0; --i) {
      const Scenario sc = scenario_for(again, i);
      EXPECT_EQ(sc.controller.v_star, forward[i].controller.v_star) << i;
      EXPECT_EQ(sc.controller.k2, forward[i].controller.k2) << i;
      EXPECT_EQ(sc.initial.d0, forward[i].initial.d0) << i;
      EXPECT_EQ(sc.path.kind, forward[i].path.kind) << i;
      EXPECT_EQ(sc.stream_seed, forward[i].stream_seed) << i;
    }
    const Scenario only7 = scenario_for(study_from(text), 7);
    EXPECT_EQ(only7.controller.v_star, forward[7].controller.v_star);
    EXPECT_EQ(only7.controller.k2, forward[7].controller.k2);
    EXPECT_EQ(scenario_for(st, 7).controller.k2, only7.controller.k2);
    // Runs differ from each other.
    EXPECT_NE(forward[1].controller.v_star, forward[2].controller.v_star);
    EXPECT_NE(forward[1].stream_seed, forward[2].stream_seed);
  }
}

TEST(SamplingReproducibility, SeedsChangeTheDraws) {
  for (const char* sampler : {"random", "lhs"}) {
    SCOPED_TRACE(sampler);
    const auto text = [&](int seed) {
      return "[study]\nruns = 20\nsampler = " + std::string(sampler) +
             "\nseed = " + std::to_string(seed) + "\n[initial]\nd0 = uniform(0, 1)\n";
    };
    const Study a = study_from(text(1)), b = study_from(text(2));
    int differ = 0;
    for (long i = 0; i < 20; ++i)
      differ += scenario_for(a, i).initial.d0 != scenario_for(b, i).initial.d0;
    EXPECT_EQ(differ, 20);
    EXPECT_NE(scenario_for(a, 0).stream_seed, scenario_for(b, 0).stream_seed);
  }
}

TEST(SamplingReproducibility, StudyKeysAndText) {
  const Study st = study_from(
      "[study]\nname = my-study\nruns = 12\nseed = 77\ntrajectories = 3\n"
      "[path]\nradius = 2\nkind = circle\n");
  EXPECT_EQ(st.name, "my-study");
  EXPECT_EQ(st.runs, 12);
  EXPECT_EQ(st.seed, 77u);
  EXPECT_EQ(st.sampler, "random");
  EXPECT_EQ(st.trajectories, 3);
  // Keys in key-table order (path.kind precedes path.radius), study.* excluded.
  EXPECT_EQ(st.keys, (std::vector<std::string>{"path.kind", "path.radius"}));
  EXPECT_EQ(st.text, st.file.canonical_text());
  const Scenario sc = scenario_for(st, 5);
  EXPECT_EQ(sc.path.kind, PathKind::kCircle);
  EXPECT_EQ(sc.path.radius, 2.0);
  EXPECT_EQ(sc.controller.v_star, 0.0234);  // unset keys keep their defaults
  EXPECT_EQ(sc.name, "my-study");
  EXPECT_EQ(sc.stream_seed, stream_seed(77, 5, 3));
  const Study def = study_from("");
  EXPECT_EQ(def.runs, 1000);
  EXPECT_EQ(def.seed, 1u);
  EXPECT_EQ(def.total_runs(), 1000);
}

// ------------------------------------------------------------ physical stiffness

TEST(SamplingStiffness, DAndGGiveAssumption2Normalization) {
  const Study fixed = study_from("[contact]\nD = 1e4\nG = 5e3\n");
  const Scenario f = scenario_for(fixed, 0);
  EXPECT_DOUBLE_EQ(f.contact.eps, 1e-4);
  EXPECT_DOUBLE_EQ(f.contact.D0, 1.0);
  EXPECT_DOUBLE_EQ(f.contact.G0, 0.5);
  EXPECT_DOUBLE_EQ(scenario_number(f, "contact.eps"), 1e-4);

  const Study st =
      study_from("[study]\nruns = 200\n[contact]\nD = 2000\nG = loguniform(500, 8000)\n");
  int g_stiffer = 0;
  for (long i = 0; i < 200; ++i) {
    const Scenario sc = scenario_for(st, i);
    const double G = sc.G;
    ASSERT_TRUE(G >= 500 && G <= 8000);
    const double eps = std::min(1.0 / 2000.0, 1.0 / G);
    EXPECT_DOUBLE_EQ(sc.contact.eps, eps);
    EXPECT_DOUBLE_EQ(scenario_number(sc, "contact.eps"), eps);
    EXPECT_DOUBLE_EQ(sc.contact.D0, eps * 2000.0);
    EXPECT_DOUBLE_EQ(sc.contact.G0, eps * G);
    // The stiffer direction is normalized to 1, the other is below 1.
    EXPECT_DOUBLE_EQ(std::max(sc.contact.D0, sc.contact.G0), 1.0);
    g_stiffer += G > 2000;
  }
  EXPECT_GT(g_stiffer, 0);
  EXPECT_LT(g_stiffer, 200);
}

TEST(SamplingInvalidDraws, RejectedDrawThrowsInputErrorForThatRunOnly) {
  // normal(0.5, 1) on a key that must be > 0: the median is fine, about 31% of draws are not.
  const Study st = study_from("[study]\nruns = 400\n[controller]\nk2 = normal(0.5, 1)\n");
  int bad = 0;
  for (long i = 0; i < 400; ++i) {
    try {
      (void)scenario_for(st, i);
    } catch (const InputError& e) {
      ++bad;
      EXPECT_NE(std::string(e.what()).find("controller.k2"), std::string::npos);
    }
  }
  const double p = Phi(-0.5), sd = std::sqrt(p * (1 - p) / 400);
  EXPECT_NEAR(bad / 400.0, p, 4 * sd);
  // A distribution the key (almost) never accepts is a study error.
  EXPECT_THROW(study_from("[controller]\nk2 = normal(-10, 1)\n"), InputError);
}

// ------------------------------------------------------------ mixtures

TEST(SamplingMixture, ChoiceOptionsMayBeContinuousDistributions) {
  // studies/default.ini: a quarter of the runs rigid, the rest log-uniform.
  const long n = 10000;
  const Study st = study_from(
      "[study]\nruns = 10000\nseed = 5\n[contact]\neps = choice(0, loguniform(1e-9, 1e-2), "
      "loguniform(1e-9, 1e-2), loguniform(1e-9, 1e-2))\n");
  std::vector<double> soft;
  long rigid = 0;
  for (long i = 0; i < n; ++i) {
    const double eps = scenario_for(st, i).contact.eps;
    if (eps == 0)
      ++rigid;
    else
      soft.push_back(eps);
  }
  const double p = 0.25, sd = std::sqrt(p * (1 - p) / static_cast<double>(n));
  EXPECT_NEAR(static_cast<double>(rigid) / static_cast<double>(n), p, 4 * sd);
  const double d_crit = 1.95 / std::sqrt(static_cast<double>(soft.size()));
  EXPECT_LT(ks_statistic(soft, [](double x) { return (std::log10(x) + 9.0) / 7.0; }), d_crit);

  // The chosen option's quantile is u's position within the option's stratum
  // [k/n, (k+1)/n), so with ordered, disjoint options at(u) is the mixture's
  // inverse CDF and lhs keeps one run per stratum of the mixture CDF.
  const long m = 300;
  const Study lhs = study_from("[study]\nruns = " + std::to_string(m) +
                               "\nsampler = lhs\n[initial]\nd0 = choice(0, uniform(1, 2), "
                               "uniform(2, 3))\n");
  std::vector<int> strata(m, 0);
  long zeros = 0;
  for (long i = 0; i < m; ++i) {
    const double x = scenario_for(lhs, i).initial.d0;
    if (x == 0) {
      ++zeros;
      continue;
    }
    const double F = x < 2 ? (1 + (x - 1)) / 3 : (2 + (x - 2)) / 3;
    ++strata[static_cast<long>(std::floor(F * m))];
  }
  EXPECT_EQ(zeros, m / 3);
  for (long j = m / 3; j < m; ++j) EXPECT_EQ(strata[j], 1) << j;
}

TEST(SamplingMixture, NestedErrors) {
  expect_value_error("contact.eps", "choice(0, loguniform(0, 1))");
  expect_value_error("contact.eps", "choice(0, gauss(0, 1))");
  expect_value_error("contact.eps", "choice(0, choice(1, 2))");
  expect_value_error("contact.eps", "choice(0, uniform(1, 2)");
  expect_value_error("contact.eps", "choice(0, uniform(1, 2)))");
  expect_value_error("contact.eps", "choice(0, uniform(1, 2, 3))");
  expect_value_error("path.spline_points", "choice(5, uniform(3, 9))");
  expect_value_error("controller.k2", "grid(1, uniform(1, 2))", "[study]\nsampler = grid\n");
  expect_value_error("controller.k2", "uniform(1, uniform(1, 2))");
  EXPECT_NO_THROW(study_from("[contact]\neps = choice(normal(-5, 1), 1e-6)\n"));
}

// Common random numbers (issue: paired studies): replicate j of every grid
// point sees the same values of every non-grid key and the same own stream
// (a random spline); the replicate is stored. A study read from a results
// file of format 3 or older keeps the old per-index draws.
TEST(SamplingGrid, ReplicatesArePairedAcrossGridPoints) {
  const Study st = study_from(
      "[study]\nruns = 5\nsampler = grid\n"
      "[controller]\nlaw = grid(pena2014, samson, kanayama)\nkv = grid(0, 1)\n"
      "v_star = uniform(0.02, 0.1)\n[contact]\neps = loguniform(1e-9, 1e-1)\n"
      "[path]\nkind = choice(circle, spline)\n");
  ASSERT_EQ(st.total_runs(), 30);
  for (long i = 0; i < st.total_runs(); ++i) {
    const Scenario sc = scenario_for(st, i), first = scenario_for(st, i % 5);
    EXPECT_EQ(sc.replicate, i % 5);
    EXPECT_EQ(sc.controller.v_star, first.controller.v_star) << i;
    EXPECT_EQ(sc.contact.eps, first.contact.eps) << i;
    EXPECT_EQ(sc.path.kind, first.path.kind) << i;
    EXPECT_EQ(sc.stream_seed, first.stream_seed) << i;
  }
  // The grid keys do vary: 6 settings, each once per replicate.
  std::set<std::pair<int, double>> settings;
  for (long i = 0; i < 6; ++i) {
    const Scenario sc = scenario_for(st, 5 * i);
    settings.insert({sc.controller.law, sc.controller.kv});
  }
  EXPECT_EQ(settings.size(), 6u);
  // Replicates differ from each other.
  EXPECT_NE(scenario_for(st, 0).controller.v_star, scenario_for(st, 1).controller.v_star);
  // A format-3 file's study: every run its own draws.
  Study old = st;
  old.paired_grid = false;
  std::set<double> v;
  for (long i = 0; i < old.total_runs(); ++i) {
    const Scenario sc = scenario_for(old, i);
    EXPECT_EQ(sc.replicate, i);
    v.insert(sc.controller.v_star);
  }
  EXPECT_EQ(v.size(), 30u);
  // Non-grid samplers: the replicate is the run index.
  const Study rnd = study_from("[study]\nruns = 4\n[controller]\nv_star = uniform(0.02, 0.1)\n");
  for (long i = 0; i < 4; ++i) EXPECT_EQ(scenario_for(rnd, i).replicate, i);
}

// study.grid_sampler draws the replicates by sobol or lhs: over the runs
// replicates of a grid point, each coordinate has one point per stratum
// [k/runs, (k+1)/runs) (lhs, and sobol for a power of 2), and every grid
// point has the same set. Without sampler = grid the key is refused.
TEST(SamplingGrid, ReplicatesMayBeDrawnBySobolOrLhs) {
  for (const char* gs : {"sobol", "lhs"}) {
    const Study st =
        study_from(std::string("[study]\nruns = 16\nsampler = grid\ngrid_sampler = ") + gs +
                   "\n[controller]\nkv = grid(0, 1, 2)\nv_star = uniform(0, 1)\n"
                   "k2 = uniform(0, 1)\n");
    for (int g = 0; g < 3; ++g) {
      std::set<long> sv, sk;
      for (long j = 0; j < 16; ++j) {
        const Scenario sc = scenario_for(st, g * 16 + j);
        sv.insert(static_cast<long>(std::floor(sc.controller.v_star * 16)));
        sk.insert(static_cast<long>(std::floor(sc.controller.k2 * 16)));
        EXPECT_EQ(sc.controller.v_star, scenario_for(st, j).controller.v_star) << gs;
      }
      EXPECT_EQ(sv.size(), 16u) << gs;
      EXPECT_EQ(sk.size(), 16u) << gs;
    }
  }
  try {
    study_from(
        "[study]\nruns = 4\ngrid_sampler = sobol\n[controller]\nv_star = uniform(0.02, 0.1)\n");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "key 'study.grid_sampler' = 'sobol': needs study.sampler = grid"),
              std::string::npos)
        << e.what();
  }
}

// Issue 15: the key table's defaults are derived from a default-constructed
// Scenario and study_defaults. Each default read back through apply_key is
// bit for bit the Scenario's own value, every key of a study file that sets
// nothing equals it too (the study path adds no default of its own), and
// the study.* defaults are the Study's.
TEST(Keys, TableDefaultsEqualADefaultConstructedScenario) {
  const Scenario s0{};
  int scenario_keys = 0, unset = 0;
  for (const KeyInfo& k : study_keys()) {
    if (k.name.rfind("study.", 0) == 0) continue;
    ++scenario_keys;
    if (k.def.empty()) {
      ++unset;
      // No default value: the Scenario leaves the key unset (NaN or empty).
      if (k.type == KeyType::kWord) {
        EXPECT_EQ(scenario_text(s0, k.name), "") << k.name;
      } else if (k.name == "controller.vn_max") {  // reported as its limit 5·v*
        EXPECT_TRUE(std::isnan(s0.controller.vn_max));
      } else if (k.name == "contact.D" || k.name == "contact.G") {  // reported from ε
        EXPECT_FALSE(s0.physical_stiffness);
        EXPECT_TRUE(std::isnan(k.name == "contact.D" ? s0.D : s0.G));
      } else {
        EXPECT_TRUE(std::isnan(scenario_number(s0, k.name))) << k.name;
      }
      continue;
    }
    Scenario s;
    apply_key(s, k.name, k.def, "test");
    for (const KeyInfo& other : study_keys()) {
      if (other.name.rfind("study.", 0) == 0) continue;
      EXPECT_EQ(scenario_text(s, other.name), scenario_text(s0, other.name))
          << "applying " << k.name << " = " << k.def << " changed " << other.name;
      if (other.type != KeyType::kWord) {
        const double a = scenario_number(s, other.name), b = scenario_number(s0, other.name);
        EXPECT_TRUE(std::memcmp(&a, &b, sizeof a) == 0) << k.name << " -> " << other.name;
      }
    }
  }
  EXPECT_GT(scenario_keys, 50);
  // D, G, vn_max, waypoints, w1..w12; the hats and controller.rate (0.5).
  EXPECT_EQ(unset, 4 + kSearchableWaypoints + 4);

  // A study that sets nothing: run 0 is the default Scenario, key for key.
  const Study st = study_from("");
  Scenario r = scenario_at(st, 0, sampler_point(st, 0));
  Scenario d = s0;
  finalize_scenario(d);
  for (const KeyInfo& k : study_keys()) {
    if (k.name.rfind("study.", 0) == 0) continue;
    const double a = scenario_number(r, k.name), b = scenario_number(d, k.name);
    EXPECT_EQ(scenario_text(r, k.name), scenario_text(d, k.name)) << k.name;
    EXPECT_TRUE(std::memcmp(&a, &b, sizeof a) == 0 || k.type == KeyType::kWord) << k.name;
  }
  // study.*: the table's text is the Study's value, and reads back as it.
  auto def = [](const char* name) { return find_key(name)->def; };
  EXPECT_EQ(def("study.runs"), std::to_string(st.runs));
  EXPECT_EQ(def("study.seed"), std::to_string(st.seed));
  EXPECT_EQ(def("study.sampler"), st.sampler);
  EXPECT_EQ(def("study.grid_sampler"), st.grid_sampler);
  EXPECT_EQ(def("study.trajectories"), std::to_string(st.trajectories));
  EXPECT_EQ(def("study.name"), st.name);
  const Study st2 = study_from(
      "[study]\nruns = " + def("study.runs") + "\nseed = " + def("study.seed") +
      "\ntrajectories = " + def("study.trajectories") + "\nname = " + def("study.name") + "\n");
  EXPECT_EQ(st2.runs, st.runs);
  EXPECT_EQ(st2.seed, st.seed);
  EXPECT_EQ(st2.trajectories, st.trajectories);
  EXPECT_EQ(st2.name, st.name);
}
