// The stability-boundary bisection against a brute-force scan of the same
// criterion.
#include "slipbench/run/boundary.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "slipbench/run/replay.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/sim/simulation.hpp"

using namespace slipbench;

namespace {
StudyFile lap(double v_star) {
  StudyFile f = parse_study_text(
      "[controller]\nkv = 1\n[path]\nkind = rhombus\nfillet = 0.25\n[sim]\nlaps = 1\n", "test");
  f.set("controller.v_star", std::to_string(v_star), "test");
  return f;
}
bool inside_at(const StudyFile& base, double eps) {
  StudyFile f = base;
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", eps);
  f.set("contact.eps", b, "test");
  const RunRecord r = simulate(fixed_scenario(f));
  return r.outcome == Outcome::kOk && r.bound_ratio <= 1.0;
}
}  // namespace

TEST(Boundary, BisectionBracketsTheTransitionAndAgreesWithAScan) {
  const StudyFile f = lap(0.0468);
  BoundaryOptions o;
  o.key = "contact.eps";
  o.lo = 1e-6;
  o.hi = 1.0;
  o.inside = true;
  o.rel_tol = 0.01;
  const BoundaryResult r = find_boundary(f, o);
  ASSERT_TRUE(r.bracketed);
  EXPECT_LE(r.hi / r.lo - 1.0, 0.01 + 1e-12);
  EXPECT_TRUE(inside_at(f, r.lo));
  EXPECT_FALSE(inside_at(f, r.hi));
  // Brute force on 25 log-spaced points: the last passing point below the
  // bracket and the first failing point above it are consistent with it.
  double last_pass = 0, first_fail = INFINITY;
  for (int i = 0; i <= 24; ++i) {
    const double e = std::pow(10.0, -6.0 + 6.0 * i / 24.0);
    if (inside_at(f, e)) {
      if (e <= r.lo) last_pass = e;
    } else if (e >= r.hi && e < first_fail) {
      first_fail = e;
    }
  }
  EXPECT_GT(last_pass, 0);
  EXPECT_LT(first_fail, INFINITY);
  // Every scan point between the ends of the scan's own transition agrees.
  for (int i = 0; i <= 24; ++i) {
    const double e = std::pow(10.0, -6.0 + 6.0 * i / 24.0);
    if (e < r.lo / 1.3) {
      EXPECT_TRUE(inside_at(f, e)) << e;
    }
    if (e > r.hi * 1.3 && e <= 0.05) {
      EXPECT_FALSE(inside_at(f, e)) << e;
    }
  }
}

TEST(Boundary, ReportsNoTransitionAndRejectsBadRanges) {
  BoundaryOptions o;
  o.lo = 1e-6;
  o.hi = 1e-5;
  o.inside = true;
  EXPECT_FALSE(find_boundary(lap(0.0468), o).bracketed);  // inside at both ends
  o.lo = 1.0;
  o.hi = 0.1;
  EXPECT_THROW(find_boundary(lap(0.0468), o), InputError);
  o.key = "contact.nosuch";
  EXPECT_THROW(find_boundary(lap(0.0468), o), InputError);
}
