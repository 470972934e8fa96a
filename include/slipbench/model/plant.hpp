// The singularly perturbed slip plant of docs/MODEL.md section 3, in (q, v, μ)
// coordinates, written once as E(ε) ẏ = f(y, u) for every ε ≥ 0.
//
// State layout y ∈ R^10:  q = (x1, x2, θ, φ1, φ2) at 0..4,  v = (vn, ω) at
// 5..6,  μ = (μ1, μ2, μ3) at 7..9.  E = diag(I₇, ε I₃): the first seven rows
// of f are the time derivatives of q and v, the last three are ε μ̇.  At
// ε = 0 those three rows are the algebraic condition (22)–(23) that fixes the
// quasi-steady slip μ̄ (an index-1 DAE); nothing else changes, so the rigid
// model goes through the same code.
//
// Thread-safety: a Plant is an immutable value; every method is const and
// reentrant. It copies its parameters and keeps no pointer or reference.
// Units: SI throughout (m, rad, s, kg, N, N·m; docs/MODEL.md sections 1-3).
#pragma once

#include <Eigen/Core>
#include <array>

#include "slipbench/model/contact_law.hpp"
#include "slipbench/model/robot.hpp"

namespace slipbench {

/// Contact parameters (docs/MODEL.md sections 3 and 3b). The model depends on
/// the stiffnesses D = D0/ε, G = G0/ε only; ε = 0 is the rigid model.
struct ContactParams {
  double eps = 0.0;     ///< ε, inverse contact stiffness scale [1/N]
  double D0 = 1.0;      ///< lateral stiffness times ε [-]
  double G0 = 1.0;      ///< longitudinal stiffness times ε [-]
  double delta = 1e-3;  ///< δ in F = −Kσ/(δ+V_w) [m/s]
  /// contact.model: the force law of section 3b (linear: (10), no limit).
  ContactModel model = ContactModel::kLinear;
  double mu = 1.0;         ///< friction coefficient μ_f, > 0 (saturating laws)
  double C = 1.9;          ///< Magic Formula shape factor, in (1, 2]
  double axle_load = 1.0;  ///< share λ of the weight on the driven axle, in (0, 1]
};

using State = Eigen::Matrix<double, 10, 1>;
using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;

/// Index names into State.
enum StateIndex : int { kX1 = 0, kX2, kTheta, kPhi1, kPhi2, kVn, kOmega, kMu1, kMu2, kMu3 };

/// What the controller and the plant both take from one state (docs/MODEL.md
/// 2): sin θ and cos θ, S(θ), A(θ) and the actual q̇ = S v + ε A μ (2).
/// Plant::kinematics computes them; the closed loop passes the same terms to
/// Controller::evaluate and Plant::rhs (and to both Jacobians), which each
/// built their own before: a sincos call, two matrices and q̇ per
/// right-hand side.
struct Kinematics {
  Trig tr;
  Mat52 S;
  Mat53 A;
  Vec5 qd;
};

/// The plant E(ε) ẏ = f(y, u) of docs/MODEL.md 3.1 for one robot and contact
/// (u: wheel torques [N·m]).
class Plant {
 public:
  /// Never throws. Preconditions, not checked here (the study keys check
  /// them, scenario.hpp): every RobotParams value but L > 0, ε ≥ 0, and D0,
  /// G0, δ > 0; for a saturating contact law also ε > 0, μ_f > 0, λ in
  /// (0, 1], C in (1, 2]. Outside them the right-hand side may be infinite
  /// or NaN.
  Plant(const RobotParams& robot, const ContactParams& contact);

  const RobotParams& robot() const { return robot_; }
  const ContactParams& contact() const { return contact_; }
  double eps() const { return contact_.eps; }

  /// The kinematic terms of y (Kinematics).
  Kinematics kinematics(const State& y) const;

  /// Actual generalized velocity q̇ = S(θ) v + ε A(θ) μ (2).
  Vec5 qdot(const State& y) const;

  /// Wheel-centre speed V_w = sqrt(ẋ1² + ẋ2² + θ̇²) from the actual q̇ (10).
  double wheel_speed(const State& y) const;

  /// Contact force [N] (order one in ε): F = −K0 AᵀA μ / (δ + V_w) for the
  /// linear law, F_i = −φ(x_i) of docs/MODEL.md 3b otherwise.
  Vec3 contact_force(const State& y) const;

  /// The pseudo-slip force x = K0 AᵀA μ / (δ + V_w) [N]: the force (10)
  /// would give, the argument of the contact law (docs/MODEL.md 3b).
  Vec3 contact_load(const State& y) const;

  /// The contact law and each component's limit (F_max = μ_f λ m g (1, ½, ½)).
  const ContactLaw& contact_law() const { return *law_; }
  const ContactLimit& contact_limit(int i) const { return limit_[static_cast<std::size_t>(i)]; }

  /// Slip velocities σ = Aᵀ q̇ = ε AᵀA μ [m/s]: σ1 lateral, σ2, σ3 wheels.
  Vec3 slip_velocity(const State& y) const;

  /// The right-hand side f of E ẏ = f(y, u) (docs/MODEL.md section 3).
  void rhs(const State& y, const Vec2& u, State& f) const { rhs(y, kinematics(y), u, f); }
  /// The same with y's kinematic terms given: `k` must be kinematics(y).
  void rhs(const State& y, const Kinematics& k, const Vec2& u, State& f) const;

  /// The exact partial derivatives of rhs: Jy = ∂f/∂y at fixed u, Ju =
  /// ∂f/∂u (docs/MODEL.md section 3 differentiated by hand; tests/sim/jacobian_test
  /// checks them against finite differences). At V_w = 0, where |q̇| is not
  /// differentiable, the one-sided derivative along V_w's zero gradient is
  /// taken (the contact force's speed dependence is then dropped).
  void jacobian(const State& y, const Vec2& u, Eigen::Matrix<double, 10, 10>& Jy,
                Eigen::Matrix<double, 10, 2>& Ju) const {
    jacobian(y, kinematics(y), u, Jy, Ju);
  }
  /// The same with `k` = kinematics(y) given (as rhs).
  void jacobian(const State& y, const Kinematics& k, const Vec2& u,
                Eigen::Matrix<double, 10, 10>& Jy, Eigen::Matrix<double, 10, 2>& Ju) const;

  /// The quasi-steady slip μ̄(q, v, u) of the linear law: the root of the
  /// last three rows of f with V_w taken from the nominal q̇ = S v (the rigid
  /// model's constraint force expressed as slip). Exact at ε = 0, where it
  /// makes y consistent; a saturating law has no rigid limit (ε = 0 is
  /// refused for it) and is never put on this manifold (ClosedLoop).
  Vec3 quasi_steady_slip(const State& y, const Vec2& u) const;

  /// Diagonal of E(ε): seven ones and three ε.
  State mass_diagonal() const;

  /// Kinetic energy ½ q̇ᵀ M q̇ [J].
  double kinetic_energy(const State& y) const;

  /// ‖(SᵀB)⁻¹‖-style helpers for the computed-torque law (docs/MODEL.md section 6):
  /// SᵀMS (2×2, constant) and (SᵀB)⁻¹ (2×2, constant).
  const Eigen::Matrix2d& StMS() const { return StMS_; }
  const Eigen::Matrix2d& StB_inv() const { return StB_inv_; }
  const Eigen::Matrix<double, 5, 1>& M_diag() const { return Mdiag_; }

 private:
  RobotParams robot_;
  ContactParams contact_;
  // θ-independent products, precomputed once (they are constant for this
  // robot: see docs/MODEL.md section 2).
  Eigen::Matrix<double, 5, 1> Mdiag_, Minv_;
  Eigen::Matrix2d StS_inv_;
  Eigen::Matrix3d AtA_, AtA_inv_;
  Eigen::Matrix3d K0_;
  Eigen::Matrix2d StMS_, StB_inv_;
  Eigen::Matrix3d qss_inv_;  // ((AᵀM⁻¹A) K0 AᵀA)⁻¹ (quasi_steady_slip)
  const ContactLaw* law_;    // the registry's (program lifetime)
  bool saturating_;          // law_->saturates(): the linear law keeps (10)'s code bit for bit
  std::array<ContactLimit, 3> limit_;
};

}  // namespace slipbench
