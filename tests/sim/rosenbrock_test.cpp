// Integrator tests: the measured order of convergence, two classic stiff
// problems against the published references of the IVP Test Set (Mazzia &
// Magherini, Bari), the Robertson problem as an index-1 DAE, and the step
// limit.
#include "slipbench/sim/rosenbrock.hpp"

#include <gtest/gtest.h>

#include <vector>

using namespace slipbench;

namespace {

// y1' = −y1², y2' = y1 y2, z' = λ(z − sin τ) + cos τ, τ' = 1: exact solution
// y1 = 1/(1+t), y2 = (1+t), z = sin t (Prothero–Robinson with λ = −50).
struct SmoothProblem {
  static constexpr int N = 4;
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  double lambda = -50;
  Vec E = Vec::Ones();
  void rhs(const Vec& y, Vec& f) {
    f << -y[0] * y[0], y[0] * y[1], lambda * (y[2] - std::sin(y[3])) + std::cos(y[3]), 1.0;
  }
  void jacobian(const Vec& y, const Vec&, Mat& J) {
    J.setZero();
    J(0, 0) = -2 * y[0];
    J(1, 0) = y[1];
    J(1, 1) = y[0];
    J(2, 2) = lambda;
    J(2, 3) = -lambda * std::cos(y[3]) - std::sin(y[3]);
  }
  const Vec& mass() const { return E; }
  static Vec exact(double t) { return Vec(1 / (1 + t), 1 + t, std::sin(t), t); }
};

// Van der Pol, test-set form: y1' = y2, y2' = μ(1 − y1²) y2 − y1, μ = 1000.
struct VanDerPol {
  static constexpr int N = 2;
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  double mu = 1000;
  Vec E = Vec::Ones();
  void rhs(const Vec& y, Vec& f) { f << y[1], mu * (1 - y[0] * y[0]) * y[1] - y[0]; }
  void jacobian(const Vec& y, const Vec&, Mat& J) {
    J << 0, 1, -2 * mu * y[0] * y[1] - 1, mu * (1 - y[0] * y[0]);
  }
  const Vec& mass() const { return E; }
};

// Robertson's chemical kinetics; with `dae` the third equation is the
// algebraic conservation law 0 = y1 + y2 + y3 − 1 (index 1).
struct Robertson {
  static constexpr int N = 3;
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  bool dae = false;
  Vec E = Vec::Ones();
  explicit Robertson(bool d) : dae(d) {
    if (dae) E[2] = 0;
  }
  void rhs(const Vec& y, Vec& f) {
    f[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
    f[1] = 0.04 * y[0] - 1e4 * y[1] * y[2] - 3e7 * y[1] * y[1];
    f[2] = dae ? y[0] + y[1] + y[2] - 1 : 3e7 * y[1] * y[1];
  }
  void jacobian(const Vec& y, const Vec&, Mat& J) {
    J << -0.04, 1e4 * y[2], 1e4 * y[1], 0.04, -1e4 * y[2] - 6e7 * y[1], -1e4 * y[1], 0, 6e7 * y[1],
        0;
    if (dae) J.row(2) << 1, 1, 1;
  }
  const Vec& mass() const { return E; }
};

template <class Sys>
typename Sys::Vec integrate(Sys& sys, typename Sys::Vec y, double t_end, double rtol, double atol,
                            IntegratorStats* stats = nullptr,
                            const RodasTableau* tab = &rodas4p_tableau()) {
  typename Rosenbrock<Sys::N>::Options o;
  o.rtol = rtol;
  o.atol = atol;
  o.tableau = tab;
  Rosenbrock<Sys::N> rb(o);
  double t = 0, h = rb.initial_step(sys, y, t_end);
  while (t < t_end) {
    const StepStatus st = rb.step_to(sys, t, y, h, t_end);
    EXPECT_EQ(st, StepStatus::kAccepted);
    if (st != StepStatus::kAccepted) break;
    t = rb.t1();
    y = rb.y1();
    h = rb.h_next();
  }
  if (stats) *stats = rb.stats();
  return y;
}

// Fixed steps: tolerances so loose that every step is accepted, h_max = h.
template <class Sys>
typename Sys::Vec fixed_steps(Sys& sys, typename Sys::Vec y, double t_end, int n,
                              const RodasTableau* tab) {
  typename Rosenbrock<Sys::N>::Options o;
  o.rtol = 1e6;
  o.atol = 1e6;
  o.h_max = t_end / n;
  o.tableau = tab;
  Rosenbrock<Sys::N> rb(o);
  double t = 0;
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(rb.step_to(sys, t, y, t_end / n, (i + 1) * t_end / n), StepStatus::kAccepted);
    t = rb.t1();
    y = rb.y1();
  }
  EXPECT_NEAR(t, t_end, 1e-12);
  return y;
}

double fitted_slope(const std::vector<double>& h, const std::vector<double>& e) {
  // Least squares of log e against log h.
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const int n = static_cast<int>(h.size());
  for (int i = 0; i < n; ++i) {
    const double x = std::log(h[i]), y = std::log(e[i]);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  return (n * sxy - sx * sy) / (n * sxx - sx * sx);
}

struct Blowup {
  static constexpr int N = 1;
  using Vec = Eigen::Matrix<double, 1, 1>;
  using Mat = Eigen::Matrix<double, 1, 1>;
  Vec E = Vec::Ones();
  void rhs(const Vec&, Vec& f) { f[0] = NAN; }
  void jacobian(const Vec&, const Vec&, Mat& J) { J(0, 0) = 0; }
  const Vec& mass() const { return E; }
};

}  // namespace

TEST(Rosenbrock, OrderOfConvergenceIsFour) {
  for (const RodasTableau* tab : {&rodas4_tableau(), &rodas4p_tableau()}) {
    SmoothProblem sys;
    sys.lambda = -1.0;  // non-stiff: the classical order
    std::vector<double> hs, errs;
    for (int n : {10, 20, 40, 80}) {
      const auto y = fixed_steps(sys, SmoothProblem::exact(0), 2.0, n, tab);
      hs.push_back(2.0 / n);
      errs.push_back((y - SmoothProblem::exact(2.0)).cwiseAbs().maxCoeff());
    }
    EXPECT_NEAR(fitted_slope(hs, errs), 4.0, 0.3) << tab->name;
  }
}

// On the stiff Prothero–Robinson component (hλ from −1e3 to −1e2) RODAS4P
// keeps order 3 in the stiff limit (Steinebach 1995 built it for that; it is
// why it is the default), while RODAS4 drops to order 1.
TEST(Rosenbrock, Rodas4PHasNoOrderReductionOnStiffProblem) {
  std::vector<double> hs, e4, e4p;
  for (int n : {20, 40, 80, 160}) {
    SmoothProblem sys;
    sys.lambda = -1e4;
    hs.push_back(2.0 / n);
    e4p.push_back(std::abs(
        fixed_steps(sys, SmoothProblem::exact(0), 2.0, n, &rodas4p_tableau())[2] - std::sin(2.0)));
    e4.push_back(std::abs(fixed_steps(sys, SmoothProblem::exact(0), 2.0, n, &rodas4_tableau())[2] -
                          std::sin(2.0)));
  }
  EXPECT_NEAR(fitted_slope(hs, e4p), 3.0, 0.3);
  EXPECT_LT(fitted_slope(hs, e4), 1.5);
}

TEST(Rosenbrock, DenseOutputIsThirdOrderAccurate) {
  SmoothProblem sys;
  std::vector<double> hs, errs;
  for (int n : {20, 40, 80}) {
    Rosenbrock<4>::Options o;
    o.rtol = o.atol = 1e6;
    Rosenbrock<4> rb(o);
    SmoothProblem::Vec y = SmoothProblem::exact(0), out;
    const double h = 1.0 / n;
    ASSERT_EQ(rb.step_to(sys, 0.0, y, h, h), StepStatus::kAccepted);
    double e = 0;
    for (double th : {0.2, 0.5, 0.7}) {
      rb.dense(th * h, out);
      e = std::max(e, (out - SmoothProblem::exact(th * h)).cwiseAbs().maxCoeff());
    }
    rb.dense(h, out);
    EXPECT_EQ(out, rb.y1());  // the interpolant ends on the solution
    hs.push_back(h);
    errs.push_back(e);
  }
  // Local error of a third-order interpolant: O(h⁴).
  EXPECT_GT(fitted_slope(hs, errs), 3.6);
}

// Test Set for IVP solvers, problem VDPOL: y(2000) = (1.706167732170469,
// −0.8928097010248125e−3).
TEST(Rosenbrock, VanDerPolMatchesTestSetReference) {
  VanDerPol sys;
  IntegratorStats st;
  const auto y = integrate(sys, VanDerPol::Vec(2.0, 0.0), 2000.0, 1e-9, 1e-9, &st);
  EXPECT_NEAR(y[0], 1.706167732170469, 1e-6);
  EXPECT_NEAR(y[1], -0.8928097010248125e-3, 1e-6);
  EXPECT_LT(st.steps, 20000);
}

// Test Set problem ROBER: y(1e11) = (0.2083340149701255e−7,
// 0.8333360770334713e−13, 0.9999999791665050); as an ODE and as the
// index-1 DAE with the conservation law as algebraic equation.
TEST(Rosenbrock, RobertsonOdeAndIndexOneDaeMatchReference) {
  for (bool dae : {false, true}) {
    Robertson sys(dae);
    const auto y = integrate(sys, Robertson::Vec(1, 0, 0), 1e11, 1e-8, 1e-14);
    EXPECT_NEAR(y[0], 0.2083340149701255e-7, 1e-5 * 0.2083340149701255e-7) << dae;
    EXPECT_NEAR(y[1], 0.8333360770334713e-13, 1e-5 * 0.8333360770334713e-13) << dae;
    EXPECT_NEAR(y[2], 0.9999999791665050, 1e-9) << dae;
    if (dae) {
      EXPECT_NEAR(y.sum(), 1.0, 1e-14);  // the algebraic equation holds
    }
  }
}

TEST(Rosenbrock, StepLimitIsAClassifiedFailure) {
  VanDerPol sys;
  Rosenbrock<2>::Options o;
  o.max_steps = 50;
  Rosenbrock<2> rb(o);
  VanDerPol::Vec y(2.0, 0.0);
  double t = 0, h = 1e-3;
  StepStatus st = StepStatus::kAccepted;
  int calls = 0;
  while (t < 2000 && st == StepStatus::kAccepted) {
    st = rb.step_to(sys, t, y, h, 2000.0);
    if (st == StepStatus::kAccepted) {
      t = rb.t1();
      y = rb.y1();
      h = rb.h_next();
    }
    ++calls;
  }
  EXPECT_EQ(st, StepStatus::kStepLimit);
  EXPECT_LE(rb.stats().steps + rb.stats().rejected, 50);
  EXPECT_LE(calls, 51);
}

TEST(Rosenbrock, NonFiniteRightHandSideFailsCleanly) {
  Blowup sys;
  Rosenbrock<1>::Options o;
  Rosenbrock<1> rb(o);
  EXPECT_EQ(rb.step_to(sys, 0.0, Blowup::Vec(1.0), 0.1, 1.0), StepStatus::kNonFinite);
}

namespace {
// SmoothProblem without its clock state: t enters f explicitly, with ∂f/∂t
// (Rosenbrock's non-autonomous form).
struct SmoothProblemNonAutonomous {
  static constexpr int N = 3;
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  double lambda = -50;
  bool give_ft = true;
  Vec E = Vec::Ones();
  void rhs(double t, const Vec& y, Vec& f) {
    f << -y[0] * y[0], y[0] * y[1], lambda * (y[2] - std::sin(t)) + std::cos(t);
  }
  void jacobian(double, const Vec& y, const Vec&, Mat& J) {
    J.setZero();
    J(0, 0) = -2 * y[0];
    J(1, 0) = y[1];
    J(1, 1) = y[0];
    J(2, 2) = lambda;
  }
  bool time_derivative(double t, const Vec&, const Vec&, Vec& ft) {
    if (!give_ft) return false;
    ft << 0, 0, -lambda * std::cos(t) - std::sin(t);
    return true;
  }
  const Vec& mass() const { return E; }
};
}  // namespace

// α_i and γ_i of the tableaux are the row sums of the original form's α_ij
// and γ_ij, recovered from the transformed coefficients: Γ⁻¹ = diag(1/γ) − C,
// α = A·Γ (Hairer & Wanner VI.7, (7.3)); for RODAS4 they are rodas.f's
// C2..C4, D1..D4.
TEST(Rosenbrock, StageTimesAndTimeDerivativeWeightsFollowFromTheTableau) {
  for (const RodasTableau* tab : {&rodas4_tableau(), &rodas4p_tableau()}) {
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero(), Ginv = A;
    for (int i = 0; i < 6; ++i) {
      Ginv(i, i) = 1.0 / tab->gamma;
      for (int j = 0; j < i; ++j) {
        A(i, j) = tab->a[i][j];
        Ginv(i, j) = -tab->c[i][j];
      }
    }
    const Eigen::Matrix<double, 6, 6> G = Ginv.inverse();
    const Eigen::Matrix<double, 6, 1> alpha = (A * G).rowwise().sum(), gam = G.rowwise().sum();
    for (int i = 0; i < 6; ++i) {
      EXPECT_NEAR(tab->alpha[i], alpha[i], 1e-12) << tab->name << " alpha " << i;
      EXPECT_NEAR(tab->gam[i], gam[i], 1e-12) << tab->name << " gamma " << i;
    }
  }
}

// The non-autonomous form is the method applied to the autonomized system
// (Hairer & Wanner (7.4')): with the same fixed steps it gives the same
// solution as SmoothProblem with its clock state, to rounding. Without ∂f/∂t
// it does not (an O(h) error per step in the stiff component).
TEST(Rosenbrock, NonAutonomousFormEqualsTheAutonomizedSystem) {
  for (const RodasTableau* tab : {&rodas4_tableau(), &rodas4p_tableau()}) {
    SmoothProblem aut;
    SmoothProblemNonAutonomous non;
    const SmoothProblem::Vec ya = fixed_steps(aut, SmoothProblem::exact(0), 2.0, 40, tab);
    const SmoothProblemNonAutonomous::Vec y0(1, 1, 0);
    const SmoothProblemNonAutonomous::Vec yn = fixed_steps(non, y0, 2.0, 40, tab);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(yn[i], ya[i], 1e-13) << tab->name << " " << i;
    non.give_ft = false;
    const SmoothProblemNonAutonomous::Vec yw = fixed_steps(non, y0, 2.0, 40, tab);
    EXPECT_GT(std::abs(yw[2] - ya[2]), 1e3 * std::abs(yn[2] - ya[2]) + 1e-9) << tab->name;
  }
}
