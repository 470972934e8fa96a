// Path tests: geometry against analytic values, the spline's arc-length
// parameterization against independent quadrature, and the projection
// against a brute-force nearest-point search.
#include "slipbench/model/path.hpp"

#include <gtest/gtest.h>

#include <boost/math/quadrature/gauss_kronrod.hpp>
#include <cmath>
#include <cstring>
#include <random>

using namespace slipbench;

namespace {
const std::vector<std::pair<double, double>> kWaypoints = {{2.5, 0},     {0.8, 2.1},   {-1.9, 1.7},
                                                           {-2.4, -0.6}, {-0.5, -2.3}, {1.9, -1.6}};

// Brute force: the nearest point of the path to (x, y) by dense sampling and
// golden-section refinement of the distance along s.
double brute_nearest_s(const Path& p, double x, double y, double s_lo, double s_hi, int samples) {
  auto dist2 = [&](double s) {
    const PathPoint a = p.at(s);
    return (a.x - x) * (a.x - x) + (a.y - y) * (a.y - y);
  };
  double best = s_lo, bd = 1e300;
  const double ds = (s_hi - s_lo) / samples;
  for (int i = 0; i <= samples; ++i) {
    const double s = s_lo + i * ds;
    const double d2 = dist2(s);
    if (d2 < bd) {
      bd = d2;
      best = s;
    }
  }
  double a = std::max(s_lo, best - ds), b = std::min(s_hi, best + ds);
  const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 200 && b - a > 1e-14; ++it) {
    const double c = b - gr * (b - a), d = a + gr * (b - a);
    if (dist2(c) < dist2(d))
      b = d;
    else
      a = c;
  }
  return 0.5 * (a + b);
}
}  // namespace

// wrap_angle skips fmod where the angle is in range already: the result is
// fmod's formula bit for bit, in range, at its ends, one turn out (exact
// subtraction instead of fmod), far outside and for NaN.
TEST(Path, WrapAngleEqualsItsFmodFormula) {
  auto by_fmod = [](double a) {
    a = std::fmod(a + kPi, 2.0 * kPi);
    if (a < 0) a += 2.0 * kPi;
    return a - kPi;
  };
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> xs = {0.0, -0.0, kPi, -kPi, std::nextafter(kPi, 0.0), -kPi + 1e-16, 3 * kPi,
                            -3 * kPi, 1e300, -1e300,
                            // the one-turn branches' ends
                            std::nextafter(3 * kPi, 0.0), std::nextafter(-3 * kPi, 0.0),
                            std::nextafter(kPi, 10.0), std::nextafter(-kPi, -10.0)};
  for (int i = 0; i < 20000; ++i) xs.push_back((i % 2 ? 4.0 : 40.0) * u(rng));
  for (int i = 0; i < 20000; ++i) xs.push_back(3 * kPi * u(rng));  // one turn out
  int in_range = 0, one_turn = 0;
  for (double a : xs) {
    const double w = wrap_angle(a), f = by_fmod(a);
    EXPECT_EQ(std::memcmp(&w, &f, sizeof w), 0) << a << ": " << w << " vs " << f;
    in_range += std::abs(a) < 3.0;
    one_turn += std::abs(a) > 3.5 && std::abs(a) < 9.0;
  }
  EXPECT_GT(in_range, 5000);  // every branch is taken
  EXPECT_GT(one_turn, 5000);
  EXPECT_TRUE(std::isnan(wrap_angle(NAN)));
}

TEST(Path, CircleLengthCurvatureAndStart) {
  const Path p = Path::circle(2.5);
  EXPECT_NEAR(p.length(), 2 * kPi * 2.5, 1e-14);
  for (double s : {0.0, 1.0, 7.3, 15.0, 30.0}) {
    const PathPoint a = p.at(s);
    EXPECT_NEAR(a.kappa, 0.4, 1e-15);
    EXPECT_NEAR(std::hypot(a.x, a.y), 2.5, 1e-14);
    EXPECT_NEAR(wrap_angle(a.gamma - (s / 2.5 + kPi / 2)), 0.0, 1e-12);
  }
  const PathPoint a0 = p.at(0);
  EXPECT_NEAR(a0.x, 2.5, 1e-15);
  EXPECT_NEAR(a0.y, 0.0, 1e-15);
}

TEST(Path, FilletedRhombusLengthAndCurvature) {
  const double D = 6.28, rf = 0.25;
  const Path p = Path::rhombus(D, D, rf);
  const double side = std::hypot(D / 2, D / 2);
  // Square: four right-angle turns, tangent length rf·tan(45°) = rf.
  const double expected = 4 * (side - 2 * rf) + 2 * kPi * rf;
  EXPECT_NEAR(p.length(), expected, 1e-12);
  const double straight = side - 2 * rf;
  EXPECT_NEAR(p.first_corner_s(), straight / 2 + rf * kPi / 4, 1e-12);
  // Curvature: 0 on the straight parts, 1/rf on the arcs.
  EXPECT_NEAR(p.at(0.1).kappa, 0.0, 0);
  EXPECT_NEAR(p.at(straight / 2 + 0.1).kappa, 1 / rf, 1e-12);
  EXPECT_NEAR(p.at(straight / 2 + rf * kPi / 2 + 0.1).kappa, 0.0, 0);
  // s = 0 is the middle of the straight part of side V0→V1.
  const PathPoint a0 = p.at(0);
  EXPECT_NEAR(a0.x, D / 4, 1e-12);
  EXPECT_NEAR(a0.y, D / 4, 1e-12);
  EXPECT_NEAR(a0.gamma, 3 * kPi / 4, 1e-12);
  // The arc is tangent to both sides: the path is continuous at every joint.
  for (const Piece& pc : p.pieces()) {
    const PathPoint a = p.at(pc.s0 - 1e-9), b = p.at(pc.s0 + 1e-9);
    EXPECT_LT(std::hypot(a.x - b.x, a.y - b.y), 1e-8);
    EXPECT_NEAR(wrap_angle(a.gamma - b.gamma), 0.0, 1e-7);
  }
  // A non-square rhombus: turn angles 2·atan(D1/D2) and π − that.
  const double D1 = 8, D2 = 4, r2 = 0.3;
  const Path q = Path::rhombus(D1, D2, r2);
  const double side2 = std::hypot(D1 / 2, D2 / 2);
  const double turn1 = 2 * std::atan(D1 / D2);  // at V1 (top)
  const double turn0 = kPi - turn1;
  const double t0 = r2 * std::tan(turn0 / 2), t1 = r2 * std::tan(turn1 / 2);
  EXPECT_NEAR(q.length(), 4 * side2 - 4 * (t0 + t1) + 2 * r2 * (turn0 + turn1), 1e-12);
}

TEST(Path, SharpRhombusVertexIsZeroRadiusArc) {
  const double D = 6.28;
  const Path p = Path::rhombus(D, D, 0.0);
  EXPECT_NEAR(p.length(), 4 * std::hypot(D / 2, D / 2), 1e-12);
  const double sc = p.first_corner_s();
  EXPECT_NEAR(sc, std::hypot(D / 2, D / 2) / 2, 1e-12);
  // Outer wedge of V1 = (0, D/2): nearest point is the vertex, d = −|p − V|,
  // γ ⟂ p − V, κ = 0 for the controller.
  const double x = 0.1, y = D / 2 + 0.2;
  const Projection pr = p.project(x, y, sc - 0.1, 0, 1.0);
  EXPECT_NEAR(pr.s, sc, 1e-12);
  EXPECT_NEAR(pr.d, -std::hypot(x, y - D / 2), 1e-12);
  EXPECT_NEAR(std::cos(pr.gamma) * x + std::sin(pr.gamma) * (y - D / 2), 0.0, 1e-12);
  EXPECT_EQ(pr.kappa, 0.0);
  // Inside the corner the projection switches side at the bisector (x = 0).
  const Projection left = p.project(0.01, D / 2 - 0.5, sc - 0.3, 0, 1.0);
  const Projection right = p.project(-0.01, D / 2 - 0.5, sc - 0.3, 0, 1.0);
  EXPECT_LT(left.s, sc);
  EXPECT_GT(right.s, sc);
  EXPECT_NEAR(wrap_angle(right.gamma - left.gamma), kPi / 2, 1e-12);  // α jumps by the turn
}

TEST(Path, SplineInterpolatesPeriodicallyAndIsC2) {
  const Path p = Path::spline(kWaypoints);
  const auto& pcs = p.pieces();
  ASSERT_EQ(pcs.size(), kWaypoints.size());
  for (size_t k = 0; k < pcs.size(); ++k) {
    const PathPoint a = p.at(pcs[k].s0);
    EXPECT_NEAR(a.x, kWaypoints[k].first, 1e-12);
    EXPECT_NEAR(a.y, kWaypoints[k].second, 1e-12);
    // C²: tangent and curvature continuous at the waypoints.
    const PathPoint l = p.at(pcs[k].s0 - 1e-7), r = p.at(pcs[k].s0 + 1e-7);
    EXPECT_NEAR(wrap_angle(l.gamma - r.gamma), 0.0, 1e-6);
    EXPECT_NEAR(l.kappa, r.kappa, 1e-5);
  }
  // Chord-length parameter: piece k spans |P_{k+1} − P_k| in t.
  for (size_t k = 0; k < pcs.size(); ++k) {
    const auto& a = kWaypoints[k];
    const auto& b = kWaypoints[(k + 1) % kWaypoints.size()];
    EXPECT_NEAR(pcs[k].h, std::hypot(b.first - a.first, b.second - a.second), 1e-14);
  }
}

TEST(Path, SplineIsParameterizedByArcLength) {
  const Path p = Path::spline(kWaypoints);
  // Arc length of each piece against adaptive Gauss–Kronrod.
  for (const Piece& pc : p.pieces()) {
    auto speed = [&pc](double t) {
      const double dx = pc.ax[1] + 2 * pc.ax[2] * t + 3 * pc.ax[3] * t * t;
      const double dy = pc.ay[1] + 2 * pc.ay[2] * t + 3 * pc.ay[3] * t * t;
      return std::hypot(dx, dy);
    };
    using GK0 = boost::math::quadrature::gauss_kronrod<double, 61>;
    const double ref = GK0::integrate(speed, 0.0, pc.h, 15, 1e-15);
    EXPECT_NEAR(pc.len, ref, 1e-13 * ref);
    using GK = boost::math::quadrature::gauss_kronrod<double, 61>;
    // Inside the piece (the table plus one short panel: nodes, panel
    // boundaries and the ends included) and on its extension (the
    // whole-interval rule).
    for (double f : {0.0, 1e-9, 0.37, 0.5, 1.0 / 16, 3.0 / 16 + 1e-12, 0.999, 1.0, -0.2, 1.3}) {
      const double part = GK::integrate(speed, 0.0, f * pc.h, 15, 1e-15);
      EXPECT_NEAR(Path::cubic_arclength(pc, f * pc.h), part, 1e-13 * (1 + std::abs(part)))
          << "t/h = " << f;
    }
  }
  // |P'(s)| = 1: central differences of the position at(s).
  const double h = 1e-4;
  for (int i = 0; i < 400; ++i) {
    const double s = p.length() * (i + 0.5) / 400;
    const PathPoint a = p.at(s - h), b = p.at(s + h), c = p.at(s);
    const double speed = std::hypot(b.x - a.x, b.y - a.y) / (2 * h);
    // Central-difference truncation is κ²h²/6 < 1e-9 for κ < 2.
    EXPECT_NEAR(speed, 1.0, 1e-9) << "s=" << s;
    EXPECT_NEAR(std::atan2(b.y - a.y, b.x - a.x), wrap_angle(c.gamma), 1e-7);
  }
  EXPECT_NEAR(p.at(p.length()).x, kWaypoints[0].first, 1e-12);
}

// Projection against brute force on thousands of random points near each
// path, with the warm start within the window.
TEST(Path, ProjectionEqualsBruteForce) {
  std::mt19937 g(2024);
  std::uniform_real_distribution<double> U(0, 1);
  struct Case {
    Path path;
    double dmax;
    bool smooth;
  };
  std::vector<Case> cases = {{Path::circle(2.5), 1.0, true},
                             {Path::rhombus(6.28, 6.28, 0.5), 0.45, true},
                             {Path::rhombus(8, 4, 0.3), 0.25, true},
                             {Path::spline(kWaypoints), 0.3, true},
                             {Path::rhombus(6.28, 6.28, 0.0), 0.4, false}};
  for (const Case& c : cases) {
    const Path& p = c.path;
    int checked = 0;
    for (int i = 0; i < 1500; ++i) {
      const double s_true = p.length() * U(g);
      const PathPoint a = p.at(s_true);
      const double d = c.dmax * (2 * U(g) - 1);
      const double x = a.x - d * std::sin(a.gamma), y = a.y + d * std::cos(a.gamma);
      // The rule: the nearest point among those with |s − s_prev| ≤ 1 m.
      const double s_prev = s_true + 0.6 * (2 * U(g) - 1);
      const double s_bf = brute_nearest_s(p, x, y, s_prev - 1.0, s_prev + 1.0, 4000);
      if (std::abs(std::abs(s_bf - s_prev) - 1.0) < 1e-6) continue;  // optimum at the window edge
      const PathPoint b = p.at(s_bf);
      const double dist_bf = std::hypot(x - b.x, y - b.y);
      const Projection pr = p.project(x, y, s_prev, 0, 1.0);
      // Distance equals the brute-force minimum (to 1e-12 m on smooth paths).
      EXPECT_NEAR(std::abs(pr.d), dist_bf, c.smooth ? 1e-12 : 1e-10)
          << path_kind_name(p.kind()) << " i=" << i << " x=" << x << " y=" << y
          << " s_prev=" << s_prev << " s=" << pr.s << " s_bf=" << s_bf << " br=" << pr.branch
          << " fb=" << pr.fallback;
      // Unique nearest point: same s (the sharp rhombus's vertex wedge maps
      // a whole wedge to one s, so compare positions there).
      const PathPoint f = p.at(pr.s);
      EXPECT_LT(std::hypot(f.x - b.x, f.y - b.y), 1e-6) << path_kind_name(p.kind()) << " i=" << i;
      // d is signed: positive to the left of the direction of travel.
      EXPECT_NEAR(pr.d, (x - f.x) * -std::sin(f.gamma) + (y - f.y) * std::cos(f.gamma),
                  c.smooth ? 1e-9 : 1e-6);
      ++checked;
    }
    EXPECT_GT(checked, 1400);
  }
}

TEST(Path, ProjectionUnwrapsArcLengthAcrossLaps) {
  const Path c = Path::circle(2.0);
  const Projection a = c.project(2.0, -0.01, c.length() - 0.005, 0, 1.0);
  EXPECT_NEAR(a.s, c.length() - 2.0 * std::atan2(0.01, 2.0), 1e-12);  // s = R·angle
  const Projection b = c.project(2.0, 0.01, c.length() - 0.005, a.branch, 1.0);
  EXPECT_NEAR(b.s, c.length() + 2.0 * std::atan2(0.01, 2.0), 1e-12);
  const Path r = Path::rhombus(6.28, 6.28, 0.25);
  const PathPoint p0 = r.at(0.02);
  const Projection lap1 = r.project(p0.x, p0.y, r.length() - 0.01, 7, 1.0);
  EXPECT_NEAR(lap1.s, r.length() + 0.02, 1e-12);
  EXPECT_EQ(lap1.branch, r.piece_count());  // piece 0 on lap 1
}

TEST(Path, ProjectionKeepsBranchOnTiesAndFallsBackOutsideWindow) {
  const Path p = Path::rhombus(6.28, 6.28, 0.0);
  const double sc = p.first_corner_s();
  const double D = 6.28;
  // Exactly on the inner bisector: tie between side 0 and side 1.
  const Projection a = p.project(0.0, D / 2 - 0.5, sc - 0.2, 0, 1.0);
  EXPECT_EQ(a.branch, 0);
  const Projection b = p.project(0.0, D / 2 - 0.5, sc + 0.2, 2, 1.0);
  EXPECT_EQ(b.branch, 2);
  // A warm start far away: global search, flagged.
  const PathPoint q = p.at(5.0);
  const Projection c = p.project(q.x, q.y, 0.0, 0, 1.0);
  EXPECT_TRUE(c.fallback);
  EXPECT_NEAR(c.s, 5.0, 1e-12);
}

TEST(Path, FootDualDerivativeMatchesFiniteDifference) {
  const Path p = Path::spline(kWaypoints);
  const double x = 0.9, y = 2.3, vx = 0.03, vy = -0.02, h = 1e-6;
  const Projection pr = p.project(x, y, 2.5, 0, 1.0);
  const Foot<Dual> f = p.foot<Dual>(pr.branch, Dual(x, vx), Dual(y, vy), pr.s);
  const Foot<double> fp = p.foot<double>(pr.branch, x + h * vx, y + h * vy, pr.s);
  const Foot<double> fm = p.foot<double>(pr.branch, x - h * vx, y - h * vy, pr.s);
  EXPECT_NEAR(f.s.d, (fp.s - fm.s) / (2 * h), 1e-9);
  EXPECT_NEAR(f.d.d, (fp.d - fm.d) / (2 * h), 1e-9);
  EXPECT_NEAR(f.gamma.d, (fp.gamma - fm.gamma) / (2 * h), 1e-9);
  EXPECT_NEAR(f.kappa.d, (fp.kappa - fm.kappa) / (2 * h), 1e-8);
  EXPECT_NEAR(f.dkappa.d, (fp.dkappa - fm.dkappa) / (2 * h), 1e-7);
}

TEST(Path, RejectsBadGeometry) {
  EXPECT_THROW(Path::circle(-1), std::invalid_argument);
  EXPECT_THROW(Path::rhombus(6.28, 6.28, 3.0), std::invalid_argument);
  EXPECT_THROW(Path::spline({{0, 0}, {1, 1}}), std::invalid_argument);
  EXPECT_THROW(Path::spline({{0, 0}, {0, 0}, {1, 1}}), std::invalid_argument);
}

// Path::smoothness comes from the pieces: κ continuous (circle, line, C²
// spline), κ jumping (fillet tangent points), a zero-radius corner.
TEST(PathSmoothness, ClassesFollowThePieces) {
  EXPECT_EQ(Path::circle(2).smoothness(), Smoothness::kSmooth);
  EXPECT_EQ(Path::line().smoothness(), Smoothness::kSmooth);
  EXPECT_EQ(
      Path::spline({{2.5, 0}, {0.8, 2.1}, {-1.9, 1.7}, {-2.4, -0.6}, {-0.5, -2.3}, {1.9, -1.6}})
          .smoothness(),
      Smoothness::kSmooth);
  EXPECT_EQ(Path::rhombus(6.28, 6.28, 0.5).smoothness(), Smoothness::kKappaJumps);
  EXPECT_EQ(Path::rhombus(6.28, 6.28, 0).smoothness(), Smoothness::kSharp);
  for (Smoothness s : {Smoothness::kSmooth, Smoothness::kKappaJumps, Smoothness::kSharp})
    EXPECT_EQ(smoothness_from_name(smoothness_name(s)), s);
  EXPECT_EQ(smoothness_from_name("hexagon"), Smoothness::kSharp);
}

// point_on: on its own piece it is Path::at; beyond the piece's ends it is
// the smooth extension (segment straight on, arc on its circle, cubic as the
// same polynomial), and its Dual tangent is the derivative along s.
TEST(PathPointOn, EqualsAtInsideExtendsSmoothlyAndDifferentiates) {
  const std::vector<Path> paths = {
      Path::rhombus(6.28, 6.28, 0.5), Path::circle(2.5),
      Path::spline({{2.5, 0}, {0.8, 2.1}, {-1.9, 1.7}, {-2.4, -0.6}, {-0.5, -2.3}, {1.9, -1.6}})};
  for (const Path& p : paths) {
    for (int i = 0; i < p.piece_count(); ++i) {
      const Piece& pc = p.pieces()[i];
      if (pc.len == 0) continue;
      for (double f : {0.1, 0.5, 0.9}) {
        const double s = pc.s0 + f * pc.len;
        const int b = p.branch_at(s);
        EXPECT_EQ(b, i) << path_kind_name(p.kind()) << " piece " << i;
        const PathPoint a = p.at(s);
        const PathPointT<double> q = p.point_on(b, s);
        EXPECT_NEAR(q.x, a.x, 1e-9);
        EXPECT_NEAR(q.y, a.y, 1e-9);
        EXPECT_NEAR(wrap_angle(q.gamma - a.gamma), 0.0, 1e-9);
        EXPECT_NEAR(q.kappa, a.kappa, 1e-9);
        // A later lap of the same piece is the same point.
        if (p.closed()) {
          const PathPointT<double> q2 = p.point_on(p.branch_at(s + p.length()), s + p.length());
          EXPECT_NEAR(q2.x, a.x, 1e-9);
          EXPECT_NEAR(q2.y, a.y, 1e-9);
        }
      }
      // 0.3 m beyond the end: still this piece's curve, |dP/ds| = 1, and the
      // Dual derivative equals a central difference.
      const double se = pc.s0 + (std::isinf(pc.len) ? 1.0 : pc.len) + 0.3;
      const PathPointT<Dual> q = p.point_on(i, Dual(se, 1.0));
      const double h = 1e-6;
      const PathPointT<double> qp = p.point_on(i, se + h), qm = p.point_on(i, se - h);
      EXPECT_NEAR(q.x.d, (qp.x - qm.x) / (2 * h), 1e-7);
      EXPECT_NEAR(q.y.d, (qp.y - qm.y) / (2 * h), 1e-7);
      EXPECT_NEAR(q.gamma.d, (qp.gamma - qm.gamma) / (2 * h), 1e-6);
      EXPECT_NEAR(q.kappa.d, (qp.kappa - qm.kappa) / (2 * h), 1e-5);
      EXPECT_NEAR(std::hypot(q.x.d, q.y.d), 1.0, 1e-9);
      EXPECT_NEAR(q.gamma.d, q.kappa.v, 1e-7);  // γ' = κ on the extension too
    }
  }
}
