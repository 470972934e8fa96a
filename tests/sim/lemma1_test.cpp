// Lemma 1 (docs/MODEL.md section 5) on the kinematic loop: the pose q = (x1, x2, θ)
// moves with the unsaturated kinematic commands applied exactly, plus a
// lateral slip σ1 along n(θ) = (cos θ, sin θ):
//   ẋ1 = −vn sin θ + σ1 cos θ,  ẋ2 = vn cos θ + σ1 sin θ,  θ̇ = ω,
// (vn, ω) = (vn_c, ω_c)(q). With |σ1| ≤ ξ the lemma gives, for
// V = ½(e2² + e3²),
//   V(t) ≤ V(0) e^(−2c₀t) + (ρδ1/c₀)(1 − e^(−2c₀t)),  c₀ = min(k2, k3) v*,
// and the ultimate ball ‖(e2, e3)‖ ≤ r* = sqrt(2ρδ1/c₀). The σ1 part of V̇ is
// σ1 (e2 L_g3 e2 + e3 φ2) with L_g3 e2 = −e2' cos α and φ2 = L_g3 h, so the
// worst slip within the bound is ξ sign(·); it is smoothed with tanh so that
// the ODE stays integrable. Other slips: ±ξ and ξ sin t.
//
// The pose is integrated with Rosenbrock<3> (Rosenbrock<4> with the time τ,
// τ̇ = 1, as a fourth state for the time-varying slip ξ sin t: the integrator
// is for autonomous systems) at rtol 1e-9 / atol 1e-12 over 8/c₀ seconds.
// The system keeps the projection branch frozen during a step and
// re-projects (Path::project, window 1 m) after each accepted step.
// The envelope is checked every 0.1 s on the dense output and at every step
// end (on the step's branch and again after re-projection).
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "slipbench/model/controller.hpp"
#include "slipbench/model/path.hpp"
#include "slipbench/model/plant.hpp"
#include "slipbench/sim/rosenbrock.hpp"
#include "slipbench/sim/simulation.hpp"

using namespace slipbench;

namespace {

const std::vector<std::pair<double, double>> kSplineWaypoints = {
    {2.5, 0}, {0.8, 2.1}, {-1.9, 1.7}, {-2.4, -0.6}, {-0.5, -2.3}, {1.9, -1.6}};

enum class Slip { kAdversarial, kPlus, kMinus, kSine };

const char* slip_name(Slip s) {
  switch (s) {
    case Slip::kAdversarial:
      return "adversarial";
    case Slip::kPlus:
      return "+xi";
    case Slip::kMinus:
      return "-xi";
    case Slip::kSine:
      return "xi*sin(t)";
  }
  return "?";
}

/// σ1 = bound·tanh(g / kAdvScale) for the adversarial slip, g the coefficient
/// of σ1 in V̇: a sign function smoothed over |g| ≲ 1e-5.
constexpr double kAdvScale = 1e-5;

/// Everything the loop computes at one pose on the frozen branch.
struct Eval {
  double d = 0, alpha = 0, e2 = 0, e3 = 0, V = 0;
  double vn_c = 0, omega_c = 0;  ///< unsaturated commands
  double g = 0;                  ///< e2 L_g3 e2 + e3 φ2: V̇ = … + σ1 g
  double sigma1 = 0;
};

/// The kinematic loop as a Rosenbrock system. N = 3: (x1, x2, θ); N = 4 adds
/// the time τ for the time-varying slip.
template <int N>
struct KinematicLoop {
  static_assert(N == 3 || N == 4);
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;

  const Path& path;
  ControllerParams p;
  Slip slip;
  double bound;  ///< |σ1| actually applied (the controller assumes p.xi)
  int branch = 0;
  double s_hint = 0;
  Vec E = Vec::Ones();

  KinematicLoop(const Path& pa, const ControllerParams& cp, Slip sl, double b)
      : path(pa), p(cp), slip(sl), bound(b) {}

  Eval eval(const Vec& y) const {
    Eval ev;
    const Foot<double> f = path.foot<double>(branch, y[0], y[1], s_hint);
    ev.d = f.d;
    ev.alpha = wrap_angle(y[2] + 0.5 * kPi - f.gamma);
    const KinematicTerms<double> k = kinematic_law<double>(p, f.d, ev.alpha, f.kappa, f.dkappa);
    ev.e2 = k.e2;
    ev.e3 = k.e3;
    ev.V = 0.5 * (k.e2 * k.e2 + k.e3 * k.e3);
    ev.vn_c = k.vn_c;
    ev.omega_c = k.omega_c;
    const double a = kPi / (2.0 * p.R);
    const double e2p = 1.0 + (a * k.e2) * (a * k.e2);
    const double Lg3e2 = -e2p * std::cos(ev.alpha);
    ev.g = k.e2 * Lg3e2 + k.e3 * k.Lg3h;
    switch (slip) {
      case Slip::kAdversarial:
        ev.sigma1 = bound * std::tanh(ev.g / kAdvScale);
        break;
      case Slip::kPlus:
        ev.sigma1 = bound;
        break;
      case Slip::kMinus:
        ev.sigma1 = -bound;
        break;
      case Slip::kSine:
        if constexpr (N == 4) ev.sigma1 = bound * std::sin(y[3]);
        break;
    }
    return ev;
  }

  void rhs(const Vec& y, Vec& f) {
    const Eval ev = eval(y);
    const double s = std::sin(y[2]), c = std::cos(y[2]);
    f[0] = -ev.vn_c * s + ev.sigma1 * c;
    f[1] = ev.vn_c * c + ev.sigma1 * s;
    f[2] = ev.omega_c;
    if constexpr (N == 4) f[3] = 1.0;
  }

  void jacobian(const Vec& y, const Vec& f, Mat& J) {
    Vec yp = y, fp;
    for (int j = 0; j < N; ++j) {
      const double h = 1e-8 * std::max(std::abs(y[j]), 1.0);
      yp[j] = y[j] + h;
      rhs(yp, fp);
      J.col(j) = (fp - f) / (yp[j] - y[j]);
      yp[j] = y[j];
    }
  }

  const Vec& mass() const { return E; }
};

struct Case {
  std::string path_name;
  const Path* path;
  ControllerParams p;
  double d0, alpha0;
  Slip slip;
  double slip_factor = 1.0;  ///< |σ1| bound = slip_factor · ξ
};

struct Result {
  bool integrated = false;
  double t_end = 0;
  long samples = 0, violations = 0;
  double first_violation_t = NAN;
  double max_ratio = 0, t_max_ratio = 0;  ///< max V/envelope over t > 0
  double max_late_ratio = 0;              ///< max V/envelope over t ≥ 1/c₀
  double final_e = NAN, r_star = NAN;
  double max_vn_frac = 0, max_omega_frac = 0;  ///< max |command| / limit
  double max_abs_d = 0, max_abs_sigma = 0;
  bool finite = true;
  long steps = 0, rejected = 0, switches = 0;
  double init_cmd_mismatch = 0;  ///< vs Controller::evaluate at the start
};

ControllerParams params(double xi, double R) {
  ControllerParams p;
  p.v_star = 0.05;
  p.k2 = 1.0;
  p.k3 = 1.0;
  p.delta1 = 0.01;
  p.xi = xi;
  p.R = R;
  return p;
}

template <int N>
Result run_case(const Case& c) {
  using Sys = KinematicLoop<N>;
  using Vec = typename Sys::Vec;
  const Path& path = *c.path;
  const ControllerParams& p = c.p;
  Sys sys(path, p, c.slip, c.slip_factor * p.xi);
  Result r;

  // Start (docs/MODEL.md section 4): P(0) + d0 N(0), θ0 = γ(0) + α0 − π/2.
  const PathPoint p0 = path.at(0.0);
  Vec y = Vec::Zero();
  y[0] = p0.x - c.d0 * std::sin(p0.gamma);
  y[1] = p0.y + c.d0 * std::cos(p0.gamma);
  y[2] = p0.gamma + c.alpha0 - 0.5 * kPi;
  Projection pr = path.project(y[0], y[1], 0.0, 0, 1.0);
  sys.branch = pr.branch;
  sys.s_hint = pr.s;

  // The loop uses the same commands as the controller (q part of the state).
  {
    const Plant plant(RobotParams{}, ContactParams{});
    const Controller ctl(p, plant, path);
    State st = State::Zero();
    st[kX1] = y[0];
    st[kX2] = y[1];
    st[kTheta] = y[2];
    const ControlOutput co = ctl.evaluate(st, sys.branch, sys.s_hint);
    const Eval ev = sys.eval(y);
    r.init_cmd_mismatch = std::max({std::abs(co.vn_c - ev.vn_c), std::abs(co.omega_c - ev.omega_c),
                                    std::abs(co.e2 - ev.e2), std::abs(co.e3 - ev.e3)});
  }

  const double c0 = std::min(p.k2, p.k3) * p.v_star;
  const double rho_delta = lemma1_rho() * p.delta1;
  r.r_star = std::sqrt(2.0 * rho_delta / c0);
  // At least 8/c₀ (the envelope's transient is then e^−16) and one full lap.
  const double T = std::max(8.0 / c0, path.length() / p.v_star);
  r.t_end = T;
  const double V0 = sys.eval(y).V;

  auto check = [&](double t, const Vec& yk) {
    const Eval ev = sys.eval(yk);
    ++r.samples;
    r.finite =
        r.finite && std::isfinite(ev.V) && std::isfinite(ev.vn_c) && std::isfinite(ev.omega_c);
    r.max_vn_frac = std::max(r.max_vn_frac, std::abs(ev.vn_c) / p.vn_limit());
    r.max_omega_frac = std::max(r.max_omega_frac, std::abs(ev.omega_c) / p.omega_max);
    r.max_abs_d = std::max(r.max_abs_d, std::abs(ev.d));
    r.max_abs_sigma = std::max(r.max_abs_sigma, std::abs(ev.sigma1));
    if (t <= 0) return;
    const double ex = std::exp(-2.0 * c0 * t);
    const double env = V0 * ex + (rho_delta / c0) * (1.0 - ex);
    const double ratio = ev.V / env;
    if (!(ratio <= r.max_ratio)) {
      r.max_ratio = ratio;
      r.t_max_ratio = t;
    }
    if (t >= 1.0 / c0) r.max_late_ratio = std::max(r.max_late_ratio, ratio);
    if (!(ev.V <= env * (1.0 + 1e-6) + 1e-12)) {
      if (r.violations == 0) r.first_violation_t = t;
      ++r.violations;
    }
  };

  typename Rosenbrock<N>::Options o;
  o.rtol = 1e-9;
  o.atol = 1e-12;
  Rosenbrock<N> rb(o);
  const double dt = 0.1;
  long k_next = 1;
  double t = 0, h = rb.initial_step(sys, y, T);
  check(0.0, y);
  while (t < T) {
    if (rb.step_to(sys, t, y, h, T) != StepStatus::kAccepted) return r;
    // Grid points inside the step, on the step's (frozen) branch.
    Vec yk;
    while (k_next * dt < rb.t1()) {
      rb.dense(k_next * dt, yk);
      check(k_next * dt, yk);
      ++k_next;
    }
    t = rb.t1();
    y = rb.y1();
    h = rb.h_next();
    check(t, y);
    // Re-project from the last accepted s; the next step uses the new branch.
    pr = path.project(y[0], y[1], sys.s_hint, sys.branch, 1.0);
    if (pr.branch != sys.branch) {
      ++r.switches;
      sys.branch = pr.branch;
      sys.s_hint = pr.s;
      check(t, y);
    }
    sys.s_hint = pr.s;
  }
  const Eval fin = sys.eval(y);
  r.final_e = std::hypot(fin.e2, fin.e3);
  r.integrated = true;
  r.steps = rb.stats().steps;
  r.rejected = rb.stats().rejected;
  return r;
}

Result run(const Case& c) {
  return c.slip == Slip::kSine ? run_case<4>(c) : run_case<3>(c);
}

void report(const Case& c, const Result& r) {
  std::printf(
      "%-7s xi=%.3f d0=%+.2f a0=%+.2f slip=%-11s x%-4g: max V/env=%.7f (t=%.2g) "
      "late %.4f viol=%ld |e|_T/r*=%.4f vn/lim=%.3f om/lim=%.3f steps=%ld rej=%ld sw=%ld\n",
      c.path_name.c_str(), c.p.xi, c.d0, c.alpha0, slip_name(c.slip), c.slip_factor, r.max_ratio,
      r.t_max_ratio, r.max_late_ratio, r.violations, r.final_e / r.r_star, r.max_vn_frac,
      r.max_omega_frac, r.steps, r.rejected, r.switches);
}

void expect_lemma1_holds(const Case& c) {
  const Result r = run(c);
  report(c, r);
  SCOPED_TRACE(c.path_name + " xi=" + std::to_string(c.p.xi) + " d0=" + std::to_string(c.d0) +
               " alpha0=" + std::to_string(c.alpha0) + " slip=" + slip_name(c.slip));
  ASSERT_TRUE(r.integrated);
  EXPECT_TRUE(r.finite);
  EXPECT_LT(r.init_cmd_mismatch, 1e-12);
  EXPECT_GE(r.t_end, 8.0 / (std::min(c.p.k2, c.p.k3) * c.p.v_star));
  EXPECT_GT(r.samples, r.t_end / 0.1);
  // Lemma 1 is proved without saturation: the commands must stay inside.
  EXPECT_LT(r.max_vn_frac, 1.0);
  EXPECT_LT(r.max_omega_frac, 1.0);
  EXPECT_LT(r.max_abs_d, c.p.R);
  EXPECT_LE(r.max_abs_sigma, c.slip_factor * c.p.xi * (1 + 1e-15));
  EXPECT_EQ(r.violations, 0) << "first violation at t = " << r.first_violation_t
                             << ", max V/envelope = " << r.max_ratio;
  EXPECT_LE(r.final_e, r.r_star);
}

std::vector<Case> cases_on(const std::string& name, const Path& path, double R) {
  std::vector<Case> out;
  for (double xi : {0.002, 0.005})
    for (auto [d0, a0] :
         {std::pair{0.2, 0.2}, std::pair{-0.2, -0.2}, std::pair{0.2, -0.2}, std::pair{-0.2, 0.2}})
      for (Slip s : {Slip::kAdversarial, Slip::kPlus, Slip::kMinus, Slip::kSine})
        out.push_back({name, &path, params(xi, R), d0, a0, s, 1.0});
  return out;
}

}  // namespace

TEST(Lemma1, EnvelopeAndBallHoldOnCircle) {
  const Path path = Path::circle(2.5);  // κ = 0.4 < 1/R
  for (const Case& c : cases_on("circle", path, 2.0)) expect_lemma1_holds(c);
}

TEST(Lemma1, EnvelopeAndBallHoldOnSpline) {
  const Path path = Path::spline(kSplineWaypoints);
  const double R = 0.5;
  ASSERT_LT(path.max_abs_kappa(), 1.0 / R);
  for (const Case& c : cases_on("spline", path, R)) expect_lemma1_holds(c);
}

// The check can fail: a worst-case slip 20 times the bound the controller
// assumes breaks the envelope or leaves the ball.
TEST(Lemma1, SlipBeyondTheBoundBreaksTheGuarantee) {
  const Path path = Path::circle(2.5);
  const Case c{"circle", &path, params(0.002, 2.0), 0.2, 0.2, Slip::kAdversarial, 20.0};
  const Result r = run(c);
  report(c, r);
  ASSERT_TRUE(r.integrated);
  EXPECT_TRUE(r.finite);
  EXPECT_TRUE(r.violations > 0 || r.final_e > r.r_star)
      << "max V/envelope = " << r.max_ratio << ", |e|(T)/r* = " << r.final_e / r.r_star;
}
