// Our CMA-ES (search/cmaes.hpp) on analytic functions with known optima, and
// against pagmo2's cmaes (the library as an oracle) at the same budget.
#include "search/cmaes.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

#include "pagmo_oracle.hpp"

using namespace slipbench;

namespace {

using Fn = std::function<double(const std::vector<double>&)>;

/// Best value our CMA-ES finds within `budget` evaluations (minimizing).
double ours(const Fn& f, int n, long budget, std::uint64_t seed) {
  Cmaes es(n, seed);
  double best = std::numeric_limits<double>::infinity();
  long used = 0;
  while (used < budget) {
    const auto& pts = es.ask();
    std::vector<double> v;
    for (const auto& p : pts) {
      v.push_back(f(p));
      best = std::min(best, v.back());
      if (++used >= budget) break;
    }
    if (v.size() < pts.size()) break;
    es.tell(v);
  }
  return best;
}

/// Best value pagmo's cmaes finds within about `budget` evaluations
/// (pagmo_oracle.cpp: its own translation unit, see there).
double theirs(const Fn& f, int n, long budget, unsigned seed) {
  return pagmo_cmaes_best(f, n, budget, seed);
}

// Optima away from the cube's centre (where the first mean starts).
double sphere(const std::vector<double>& u) {
  double s = 0;
  for (std::size_t i = 0; i < u.size(); ++i) s += std::pow(u[i] - 0.3 - 0.05 * i, 2);
  return s;
}
double rosenbrock(const std::vector<double>& u) {
  // x = 4u − 1.5: the optimum x = 1 at u = 0.625.
  double s = 0;
  for (std::size_t i = 0; i + 1 < u.size(); ++i) {
    const double a = 4 * u[i] - 1.5, b = 4 * u[i + 1] - 1.5;
    s += 100 * std::pow(b - a * a, 2) + std::pow(1 - a, 2);
  }
  return s;
}
double rastrigin(const std::vector<double>& u) {
  // x = 10.24 (u − 0.3): optimum 0 at u = 0.3, about 10² local minima in 2-D.
  double s = 10.0 * u.size();
  for (double ui : u) {
    const double x = 10.24 * (ui - 0.3);
    s += x * x - 10 * std::cos(2 * M_PI * x);
  }
  return s;
}

}  // namespace

TEST(Reflect, MirrorsIntoTheCube) {
  EXPECT_DOUBLE_EQ(reflect_unit(0.25), 0.25);
  EXPECT_NEAR(reflect_unit(1.2), 0.8, 1e-15);
  EXPECT_NEAR(reflect_unit(-0.1), 0.1, 1e-15);
  EXPECT_NEAR(reflect_unit(2.3), 0.3, 1e-15);
  EXPECT_LT(reflect_unit(1.0), 1.0);
  EXPECT_EQ(reflect_unit(std::nan("")), 0.5);
}

TEST(Cmaes, SameSeedSameSearch) {
  Cmaes a(4, 7), b(4, 7);
  for (int g = 0; g < 30; ++g) {
    const auto pa = a.ask();
    const auto pb = b.ask();
    ASSERT_EQ(pa, pb);
    std::vector<double> v;
    for (const auto& p : pa) v.push_back(rosenbrock(p));
    a.tell(v);
    b.tell(v);
  }
}

// The sphere to f < 1e-12 (|u − u*| < 1e-6; tol_x = 1e-7 ends a run about
// there): the step size adapts geometrically, a fixed step could not.
TEST(Cmaes, SphereConvergesLinearly) {
  for (std::uint64_t seed = 1; seed <= 5; ++seed) EXPECT_LT(ours(sphere, 5, 3000, seed), 1e-12);
}

// Rosenbrock's curved valley: the covariance adapts.
TEST(Cmaes, RosenbrockValleyAgainstPagmo) {
  int ours_ok = 0, theirs_ok = 0;
  for (unsigned seed = 1; seed <= 10; ++seed) {
    ours_ok += ours(rosenbrock, 5, 6000, seed) < 1e-8;
    theirs_ok += theirs(rosenbrock, 5, 6000, seed) < 1e-8;
  }
  std::printf("[figures] Rosenbrock 5-D, 6000 evaluations, f < 1e-8: ours %d/10, pagmo %d/10\n",
              ours_ok, theirs_ok);
  EXPECT_GE(ours_ok, 9);
  EXPECT_GE(ours_ok, theirs_ok - 1);
}

// Multimodal: the restarts with growing populations find Rastrigin's global
// minimum in at least 9 of 10 seeds within 8000 evaluations (seeds 1-20 at
// budgets 2000, 4000, 6000, 10000: 9, 15, 18, 19 of 20), where one
// CMA-ES run without restarts (pagmo) and uniform random search mostly do not.
TEST(Cmaes, RastriginGlobalMinimumWithRestarts) {
  int ours_ok = 0, theirs_ok = 0, random_ok = 0;
  for (unsigned seed = 1; seed <= 10; ++seed) {
    ours_ok += ours(rastrigin, 2, 8000, seed) < 1e-6;
    theirs_ok += theirs(rastrigin, 2, 8000, seed) < 1e-6;
    Stream s(seed);
    double best = 1e300;
    for (int k = 0; k < 8000; ++k) best = std::min(best, rastrigin({s.uniform(), s.uniform()}));
    random_ok += best < 1e-6;
  }
  std::printf(
      "[figures] Rastrigin 2-D, 8000 evaluations, f < 1e-6: ours (IPOP) %d/10, pagmo (one run) "
      "%d/10, uniform random %d/10\n",
      ours_ok, theirs_ok, random_ok);
  EXPECT_GE(ours_ok, 9);
  EXPECT_GE(ours_ok, theirs_ok);
  EXPECT_EQ(random_ok, 0);
}
