// Integrator tests: the measured order of convergence, two classic stiff
// problems against the published references of the IVP Test Set (Mazzia &
// Magherini, Bari), the Robertson problem as an index-1 DAE, and the step
// limit.
#include "slipbench/sim/rosenbrock.hpp"

#include <gtest/gtest.h>

#include <initializer_list>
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

// Rodas5P: order 5 on the same non-stiff problem (its order conditions: a
// misplaced or mistyped leading digit of a coefficient breaks them and drops
// the fitted slope to 4 or below; a late digit is below what these step sizes
// resolve, so the transcription itself was checked against the published
// table digit by digit). Smaller steps than above: at 10–20 steps
// the error ratios are still 2^4.1–2^4.7 (pre-asymptotic); from 40 on
// 2^4.9–2^5.0.
TEST(Rosenbrock, Rodas5POrderOfConvergenceIsFive) {
  SmoothProblem sys;
  sys.lambda = -1.0;
  std::vector<double> hs, errs;
  for (int n : {40, 80, 160, 320}) {
    const auto y = fixed_steps(sys, SmoothProblem::exact(0), 2.0, n, &rodas5p_tableau());
    hs.push_back(2.0 / n);
    errs.push_back((y - SmoothProblem::exact(2.0)).cwiseAbs().maxCoeff());
  }
  EXPECT_NEAR(fitted_slope(hs, errs), 5.0, 0.3);
}

// On the stiff Prothero–Robinson component (hλ from −1e3 to −1e2) RODAS4P
// keeps order 3 in the stiff limit (Steinebach 1995 built it for that; it is
// why it was the default before Rodas5P), while RODAS4 drops to order 1.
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

// The fitted slope of the dense output's largest error inside one step of
// size 1/n (at θ = 0.2, 0.5, 0.7), for each n, from the exact solution;
// checks on the way that the interpolant starts and ends on the step's end
// points.
double dense_output_slope(const RodasTableau* tab, std::initializer_list<int> ns) {
  SmoothProblem sys;
  std::vector<double> hs, errs;
  for (int n : ns) {
    Rosenbrock<4>::Options o;
    o.rtol = o.atol = 1e6;
    o.tableau = tab;
    Rosenbrock<4> rb(o);
    SmoothProblem::Vec y = SmoothProblem::exact(0), out;
    const double h = 1.0 / n;
    EXPECT_EQ(rb.step_to(sys, 0.0, y, h, h), StepStatus::kAccepted);
    double e = 0;
    for (double th : {0.2, 0.5, 0.7}) {
      rb.dense(th * h, out);
      e = std::max(e, (out - SmoothProblem::exact(th * h)).cwiseAbs().maxCoeff());
    }
    rb.dense(h, out);
    EXPECT_EQ(out, rb.y1()) << tab->name;  // the interpolant ends on the solution
    rb.dense(0.0, out);
    EXPECT_EQ(out, y) << tab->name;
    hs.push_back(h);
    errs.push_back(e);
  }
  return fitted_slope(hs, errs);
}

TEST(Rosenbrock, DenseOutputIsThirdOrderAccurate) {
  // Local error of a third-order interpolant: O(h⁴).
  EXPECT_GT(dense_output_slope(&rodas4p_tableau(), {20, 40, 80}), 3.6);
}

// Rodas5P's interpolant is of order 4 (Steinebach 2023): inside one step its
// error is O(h⁵). A wrong coefficient of its three vectors (h[k][j], or the
// third vector's place in the formula) leaves it at O(h²) or worse.
TEST(Rosenbrock, Rodas5PDenseOutputIsFourthOrderAccurate) {
  // Larger steps than RODAS4P's: at 80 steps its error nears rounding.
  EXPECT_GT(dense_output_slope(&rodas5p_tableau(), {10, 20, 40}), 4.6);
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
  for (const RodasTableau* tab : {&rodas4_tableau(), &rodas4p_tableau(), &rodas5p_tableau()}) {
    const int s = tab->stages;
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(s, s), Ginv = A;
    for (int i = 0; i < s; ++i) {
      Ginv(i, i) = 1.0 / tab->gamma;
      for (int j = 0; j < i; ++j) {
        A(i, j) = tab->a[i][j];
        Ginv(i, j) = -tab->c[i][j];
      }
    }
    const Eigen::MatrixXd G = Ginv.inverse();
    const Eigen::VectorXd alpha = (A * G).rowwise().sum(), gam = G.rowwise().sum();
    for (int i = 0; i < s; ++i) {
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
  for (const RodasTableau* tab : {&rodas4_tableau(), &rodas4p_tableau(), &rodas5p_tableau()}) {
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

// ---------------------------------------------------------------------------
// ROS34PW2, the Rosenbrock–W method (include/slipbench/sim/rosenbrock_w.hpp).

#include <Eigen/LU>
#include <random>

#include "slipbench/sim/rosenbrock_w.hpp"

namespace {

// SmoothProblem whose Jacobian can be made wrong on purpose: J_used =
// scale·J + shift·I (a W-method keeps its order with any matrix).
struct PerturbedJacobian : SmoothProblem {
  double scale = 1.0, shift = 0.0;
  void jacobian(const Vec& y, const Vec& f, Mat& J) {
    SmoothProblem::jacobian(y, f, J);
    J = scale * J + shift * Mat::Identity();
  }
};

template <class Sys>
typename Sys::Vec fixed_steps_w(Sys& sys, typename Sys::Vec y, double t_end, int n,
                                IntegratorStats* stats = nullptr, int max_age = 20) {
  typename RosenbrockW<Sys::N>::Options o;
  o.rtol = 1e6;
  o.atol = 1e6;
  o.h_max = t_end / n;
  o.jac_max_age = max_age;
  RosenbrockW<Sys::N> rb(o);
  double t = 0;
  for (int i = 0; i < n; ++i) {
    EXPECT_EQ(rb.step_to(sys, t, y, t_end / n, (i + 1) * t_end / n), StepStatus::kAccepted);
    t = rb.t1();
    y = rb.y1();
  }
  if (stats) *stats = rb.stats();
  return y;
}

template <class Sys>
typename Sys::Vec integrate_w(Sys& sys, typename Sys::Vec y, double t_end, double rtol, double atol,
                              IntegratorStats* stats = nullptr) {
  typename RosenbrockW<Sys::N>::Options o;
  o.rtol = rtol;
  o.atol = atol;
  RosenbrockW<Sys::N> rb(o);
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

}  // namespace

// The transformed coefficients give back the published original form of
// Rang & Angermann (2005, Table for ROS34PW2): Γ from C, A = aΓ, b = mΓ with
// m = (a₄ⱼ, 1), b̂ = (m − e)Γ; and the dense formula ends on the solution.
TEST(RosenbrockW, TransformedTableauGivesThePublishedMethod) {
  using T = Ros34pw2Tableau;
  Eigen::Matrix4d Ginv = Eigen::Matrix4d::Zero(), a = Ginv;
  for (int i = 0; i < 4; ++i) {
    Ginv(i, i) = 1.0 / T::gamma;
    for (int j = 0; j < i; ++j) {
      Ginv(i, j) = -T::c[i][j];
      a(i, j) = T::a[i][j];
    }
  }
  const Eigen::Matrix4d G = Ginv.inverse(), A = a * G;
  Eigen::RowVector4d m(T::a[3][0], T::a[3][1], T::a[3][2], 1.0),
      e(T::e[0], T::e[1], T::e[2], T::e[3]);
  const Eigen::RowVector4d b = m * G, bh = (m - e) * G;
  const double g21 = -8.7173304301691801e-01, g31 = -9.0338057013044082e-01,
               g32 = 5.4180672388095326e-02, g41 = 2.4212380706095346e-01,
               g42 = -1.2232505839045147e+00, g43 = 5.4526025533510214e-01;
  EXPECT_NEAR(G(1, 0), g21, 1e-14);
  EXPECT_NEAR(G(2, 0), g31, 1e-14);
  EXPECT_NEAR(G(2, 1), g32, 1e-14);
  EXPECT_NEAR(G(3, 0), g41, 1e-14);
  EXPECT_NEAR(G(3, 1), g42, 1e-14);
  EXPECT_NEAR(G(3, 2), g43, 1e-14);
  EXPECT_NEAR(A(1, 0), 8.7173304301691801e-01, 1e-14);
  EXPECT_NEAR(A(2, 0), 8.4457060015369423e-01, 1e-14);
  EXPECT_NEAR(A(2, 1), -1.1299064236484185e-01, 1e-14);
  EXPECT_NEAR(A(3, 0), 0.0, 1e-14);
  EXPECT_NEAR(A(3, 1), 0.0, 1e-14);
  EXPECT_NEAR(A(3, 2), 1.0, 1e-14);
  const double bp[4] = {2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00,
                        4.3586652150845900e-01};
  const double bhp[4] = {3.7810903145819369e-01, -9.6042292212423178e-02, 0.5,
                         2.1793326075422950e-01};
  for (int j = 0; j < 4; ++j) {
    EXPECT_NEAR(b[j], bp[j], 1e-14) << j;
    EXPECT_NEAR(bh[j], bhp[j], 1e-14) << j;
    EXPECT_NEAR(T::alpha[j], A.row(j).sum(), 1e-14) << j;
    EXPECT_NEAR(T::gam[j], G.row(j).sum(), 1e-14) << j;
    EXPECT_NEAR(T::d[0][j] + T::d[1][j] + T::d[2][j], m[j], 1e-13) << j;
  }
}

// StructuredLU (structured_lu.hpp) against Eigen's PartialPivLU on the full
// matrix: dense matrices (no decoupled column), and matrices with decoupled
// columns (zero off the diagonal, as the wheel angles' and, under a held
// torque, the position's columns of W), with and without pivoting.
TEST(StructuredLU, SolvesAsEigensFullLUDoes) {
  std::mt19937_64 gen(7);
  std::normal_distribution<double> z;
  for (int k = 0; k < 200; ++k) {
    Eigen::Matrix<double, 10, 10> a;
    Eigen::Matrix<double, 10, 1> b, x;
    for (int i = 0; i < 10; ++i) {
      b[i] = z(gen);
      for (int j = 0; j < 10; ++j) a(i, j) = z(gen);
    }
    if (k % 2) a.row(3) *= 1e-6;  // pivoting matters
    // k % 4 == 0, 1: dense; 2: φ-like (2 decoupled); 3: held-torque-like (4).
    int expect_core = 10;
    if (k % 4 >= 2) {
      const int cols[4] = {3, 4, 0, 1};
      const int nd = k % 4 == 2 ? 2 : 4;
      for (int m = 0; m < nd; ++m) {
        const double d = a(cols[m], cols[m]) + 5.0;
        a.col(cols[m]).setZero();
        a(cols[m], cols[m]) = d;
      }
      expect_core = 10 - nd;
    }
    StructuredLU<10> lu;
    lu.compute(a);
    EXPECT_EQ(lu.core_size(), expect_core) << k;
    lu.solve(b, x);
    const Eigen::Matrix<double, 10, 1> ref = a.partialPivLu().solve(b);
    EXPECT_LT((x - ref).norm(), 1e-9 * ref.norm()) << k;
    EXPECT_LT((a * x - b).norm(), 1e-10 * (a.norm() * x.norm() + b.norm())) << k;
    lu.solve(b, b);  // in place
    EXPECT_EQ(b, x);
  }
}

// The W property: order 3 with the exact Jacobian, with a wrong one, and with
// one kept for 20 steps. RODAS4P, not a W-method, loses its order with the
// wrong Jacobian (the contrast shows the test can fail).
TEST(RosenbrockW, OrderThreeWithAnyJacobian) {
  struct Case {
    double scale, shift;
    int max_age;
  };
  for (const Case c :
       {Case{1.0, 0.0, 1}, Case{0.5, 0.3, 1}, Case{0.0, 0.0, 1}, Case{1.0, 0.0, 20}}) {
    PerturbedJacobian sys;
    sys.lambda = -1.0;
    sys.scale = c.scale;
    sys.shift = c.shift;
    std::vector<double> hs, errs;
    for (int n : {20, 40, 80, 160}) {
      const auto y = fixed_steps_w(sys, SmoothProblem::exact(0), 2.0, n, nullptr, c.max_age);
      hs.push_back(2.0 / n);
      errs.push_back((y - SmoothProblem::exact(2.0)).cwiseAbs().maxCoeff());
    }
    EXPECT_NEAR(fitted_slope(hs, errs), 3.0, 0.3) << c.scale << " " << c.shift << " " << c.max_age;
  }
  PerturbedJacobian wrong;
  wrong.lambda = -1.0;
  wrong.scale = 0.5;
  wrong.shift = 0.3;
  std::vector<double> hs, errs;
  for (int n : {20, 40, 80, 160}) {
    const auto y = fixed_steps(wrong, SmoothProblem::exact(0), 2.0, n, &rodas4p_tableau());
    hs.push_back(2.0 / n);
    errs.push_back((y - SmoothProblem::exact(2.0)).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(fitted_slope(hs, errs), 2.5);
}

TEST(RosenbrockW, DenseOutputIsThirdOrderAccurate) {
  SmoothProblem sys;
  std::vector<double> hs, errs;
  for (int n : {40, 80, 160, 320}) {
    RosenbrockW<4>::Options o;
    o.rtol = o.atol = 1e6;
    RosenbrockW<4> rb(o);
    SmoothProblem::Vec y = SmoothProblem::exact(0), out;
    const double h = 1.0 / n;
    ASSERT_EQ(rb.step_to(sys, 0.0, y, h, h), StepStatus::kAccepted);
    double e = 0;
    for (double th : {0.2, 0.5, 0.7}) {
      rb.dense(th * h, out);
      e = std::max(e, (out - SmoothProblem::exact(th * h)).cwiseAbs().maxCoeff());
    }
    rb.dense(h, out);
    EXPECT_EQ(out, rb.y1());
    rb.dense(0.0, out);
    EXPECT_EQ(out, y);
    hs.push_back(h);
    errs.push_back(e);
  }
  EXPECT_GT(fitted_slope(hs, errs), 3.6);
}

// The IVP Test Set references, as for RODAS4P, with the Jacobian kept across
// steps for the ODEs (far fewer Jacobians than steps; W is factored again
// whenever h changes, w_ratio = 0) and evaluated at every step for the
// index-1 DAE (the policy: the W property does not cover algebraic rows).
TEST(RosenbrockW, TestSetReferencesWithJacobianReuse) {
  {
    VanDerPol sys;
    IntegratorStats st;
    const auto y = integrate_w(sys, VanDerPol::Vec(2.0, 0.0), 2000.0, 1e-9, 1e-9, &st);
    EXPECT_NEAR(y[0], 1.706167732170469, 1e-6);
    EXPECT_NEAR(y[1], -0.8928097010248125e-3, 1e-6);
    EXPECT_LT(st.steps, 60000);
  }
  for (bool dae : {false, true}) {
    Robertson sys(dae);
    IntegratorStats st;
    const auto y = integrate_w(sys, Robertson::Vec(1, 0, 0), 1e11, 1e-8, 1e-14, &st);
    EXPECT_NEAR(y[0], 0.2083340149701255e-7, 1e-5 * 0.2083340149701255e-7) << dae;
    EXPECT_NEAR(y[1], 0.8333360770334713e-13, 1e-5 * 0.8333360770334713e-13) << dae;
    EXPECT_NEAR(y[2], 0.9999999791665050, 1e-9) << dae;
    if (dae) {
      EXPECT_NEAR(y.sum(), 1.0, 1e-13);
    }
    if (dae)
      EXPECT_GE(st.jac_evals, st.steps);
    else
      EXPECT_LT(st.jac_evals, st.steps / 2);
    EXPECT_LE(st.decompositions, st.steps + st.rejected) << dae;
  }
}

TEST(RosenbrockW, NonFiniteRightHandSideFailsCleanly) {
  Blowup sys;
  RosenbrockW<1>::Options o;
  RosenbrockW<1> rb(o);
  EXPECT_EQ(rb.step_to(sys, 0.0, Blowup::Vec(1.0), 0.1, 1.0), StepStatus::kNonFinite);
}

// Non-autonomous form = the autonomized system (as for RODAS4P).
TEST(RosenbrockW, NonAutonomousFormEqualsTheAutonomizedSystem) {
  SmoothProblem aut;
  SmoothProblemNonAutonomous non;
  const SmoothProblem::Vec ya = fixed_steps_w(aut, SmoothProblem::exact(0), 2.0, 40, nullptr, 1);
  const SmoothProblemNonAutonomous::Vec yn =
      fixed_steps_w(non, SmoothProblemNonAutonomous::Vec(1, 1, 0), 2.0, 40, nullptr, 1);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(yn[i], ya[i], 1e-13) << i;
}
