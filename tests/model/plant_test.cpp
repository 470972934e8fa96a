// Plant tests: the algebra of docs/MODEL.md sections 2–3, checked independently of
// the code that uses it.
#include "slipbench/model/plant.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

using namespace slipbench;

namespace {
State random_state(std::mt19937& g, double mu_scale = 1e-3) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  State y;
  y << 3 * U(g), 3 * U(g), 3.2 * U(g), U(g), U(g), 0.1 * U(g), 0.1 * U(g), mu_scale * U(g),
      mu_scale * U(g), mu_scale * U(g);
  return y;
}
}  // namespace

TEST(Plant, AtransposeSIsZero) {
  RobotParams rb;
  for (double th : {0.0, 0.3, 1.7, -2.9, 4.1}) {
    const Eigen::Matrix<double, 3, 2> AtS = matrix_A(th, rb).transpose() * matrix_S(th, rb);
    EXPECT_LT(AtS.cwiseAbs().maxCoeff(), 1e-15) << "theta=" << th;
  }
}

TEST(Plant, InverseOfSAMatchesProperty1) {
  RobotParams rb;
  rb.b = 0.7;  // b ≠ 1 makes AᵀA non-diagonal: a stronger check
  for (double th : {0.0, 0.9, -2.2}) {
    const Mat52 S = matrix_S(th, rb);
    const Mat53 A = matrix_A(th, rb);
    Eigen::Matrix<double, 5, 5> SA;
    SA << S, A;
    Eigen::Matrix<double, 5, 5> formula;
    formula << (S.transpose() * S).inverse() * S.transpose(),
        (A.transpose() * A).inverse() * A.transpose();
    EXPECT_LT((formula - SA.inverse()).cwiseAbs().maxCoeff(), 1e-13);
    EXPECT_LT((formula * SA - Eigen::Matrix<double, 5, 5>::Identity()).cwiseAbs().maxCoeff(),
              1e-14);
  }
}

TEST(Plant, DerivativeMatricesMatchFiniteDifferences) {
  RobotParams rb;
  const double th = 0.77, h = 1e-6;
  const Mat52 dS = (matrix_S(th + h, rb) - matrix_S(th - h, rb)) / (2 * h);
  const Mat53 dA = (matrix_A(th + h, rb) - matrix_A(th - h, rb)) / (2 * h);
  EXPECT_LT((dS - matrix_dS(th)).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((dA - matrix_dA(th)).cwiseAbs().maxCoeff(), 1e-9);
}

// Reconstructs q̈ from (q̇, v̇, μ̇) and checks Newton's law M q̈ = B u + A F:
// the rhs is the Lagrange equations (3) rewritten, not something else.
TEST(Plant, RhsSatisfiesLagrangeEquations) {
  std::mt19937 g(7);
  for (double eps : {1e-3, 1e-6}) {
    ContactParams cp;
    cp.eps = eps;
    cp.D0 = 1.3;
    cp.G0 = 0.8;
    RobotParams rb;
    Plant plant(rb, cp);
    for (int i = 0; i < 50; ++i) {
      const State y = random_state(g);
      const Vec2 u(3 * (g() % 7) - 9.0, 2.0);
      State f;
      plant.rhs(y, u, f);
      const double th = y[kTheta];
      const double thdot = f[kTheta];
      const Vec5 qddot = thdot * matrix_dS(th) * y.segment<2>(kVn) +
                         matrix_S(th, rb) * f.segment<2>(kVn) +
                         eps * thdot * matrix_dA(th) * y.segment<3>(kMu1) +
                         matrix_A(th, rb) * f.segment<3>(kMu1);  // f_μ = ε μ̇
      Vec5 Bu = Vec5::Zero();
      Bu[3] = u[0];
      Bu[4] = u[1];
      const Vec5 rhs = Bu + matrix_A(th, rb) * plant.contact_force(y);
      const Vec5 lhs = plant.M_diag().cwiseProduct(qddot);
      EXPECT_LT((lhs - rhs).cwiseAbs().maxCoeff(), 1e-9 * (1 + rhs.cwiseAbs().maxCoeff()));
    }
  }
}

// With u = 0: d/dt ½q̇ᵀMq̇ = q̇ᵀ A F = −σᵀKσ/(δ+V_w) ≤ 0 at every state.
TEST(Plant, ContactForcesDissipateEnergyPointwise) {
  std::mt19937 g(11);
  for (double eps : {1e-3, 1e-6}) {
    ContactParams cp;
    cp.eps = eps;
    Plant plant(RobotParams{}, cp);
    const RobotParams& rb = plant.robot();
    for (int i = 0; i < 200; ++i) {
      const State y = random_state(g, 1.0);
      State f;
      plant.rhs(y, Vec2::Zero(), f);
      const double th = y[kTheta];
      const Vec5 qd = f.segment<5>(kX1);
      const Vec5 qddot = f[kTheta] * matrix_dS(th) * y.segment<2>(kVn) +
                         matrix_S(th, rb) * f.segment<2>(kVn) +
                         eps * f[kTheta] * matrix_dA(th) * y.segment<3>(kMu1) +
                         matrix_A(th, rb) * f.segment<3>(kMu1);
      const double power = qd.dot(plant.M_diag().cwiseProduct(qddot));
      const Vec3 sigma = plant.slip_velocity(y);
      const Eigen::Vector3d K(cp.D0 / eps, cp.G0 / eps, cp.G0 / eps);
      const double expected = -sigma.dot(K.cwiseProduct(sigma)) / (cp.delta + plant.wheel_speed(y));
      EXPECT_LE(power, 1e-12 * std::abs(expected));
      EXPECT_NEAR(power, expected, 1e-8 * std::abs(expected) + 1e-14);
    }
  }
}

// quasi_steady_slip's closed form (no θ in it) against the plant's own rows,
// for the paper's robot and one with every parameter changed (b ≠ 1, r, the
// inertias): a term that held only for the paper's numbers fails here.
TEST(Plant, QuasiSteadySlipSolvesAlgebraicCondition) {
  std::mt19937 g(3);
  ContactParams cp;  // ε = 0
  cp.D0 = 0.6;
  cp.G0 = 1.0;
  RobotParams other;
  other.m = 30;
  other.Ic = 3;
  other.Iw = 0.05;
  other.b = 0.7;
  other.r = 0.2;
  for (const RobotParams& rb : {RobotParams{}, other})
    for (int i = 0; i < 20; ++i) {
      Plant plant(rb, cp);
      State y = random_state(g);
      const Vec2 u(5.0 * i - 40.0, 17.0 - i);
      y.segment<3>(kMu1) = plant.quasi_steady_slip(y, u);
      State f;
      plant.rhs(y, u, f);
      EXPECT_LT(f.segment<3>(kMu1).cwiseAbs().maxCoeff(), 1e-12);
      // The constraint force then keeps the rigid model's v̇ = (SᵀMS)⁻¹(SᵀBu − SᵀMṠv).
      const Eigen::Vector2d vdot = plant.StMS().inverse() * (plant.StB_inv().inverse() * u);
      EXPECT_LT((f.segment<2>(kVn) - vdot).cwiseAbs().maxCoeff(), 1e-12);
    }
}

TEST(Plant, RigidModelHasNoSlipAndUnitMassOnSlowRows) {
  Plant plant(RobotParams{}, ContactParams{});
  State y = State::Zero();
  y[kVn] = 0.05;
  y[kMu1] = 0.3;
  EXPECT_EQ(plant.slip_velocity(y).norm(), 0.0);
  const State e = plant.mass_diagonal();
  EXPECT_EQ(e.head<7>(), (Eigen::Matrix<double, 7, 1>::Ones()));
  EXPECT_EQ(e.tail<3>().norm(), 0.0);
}
