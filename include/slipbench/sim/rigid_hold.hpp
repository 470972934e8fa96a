// The rigid plant's exact flow under a held torque (docs/MODEL.md 6a.4), and
// the Stepper that takes it (sim.rigid_hold = exact, the default, at ε = 0
// under sampled-data control).
//
// At ε = 0 the plant is the rigid model (docs/MODEL.md 3.3): q̇ = S(θ) v, μ =
// μ̄(y, u) fixed by the constraint rows, and, projecting M q̈ = B u + A F on
// the columns of S (Sᵀ A = 0),
//
//   SᵀMS v̇ = SᵀB u − θ̇ SᵀM (∂S/∂θ) v = SᵀB u,
//
// because SᵀM ∂S/∂θ = 0 for M = diag(m, m, Ic, Iw, Iw) (its only entry is
// m(sin θ cos θ − cos θ sin θ)). Under a held u the acceleration is therefore
// constant, and the flow from (q0, v0) is, with τ the time since its start,
//
//   v(τ)  = v0 + a τ,  a = (SᵀMS)⁻¹ SᵀB u
//   θ(τ)  = θ0 + ω0 τ + a_ω τ²/2,   φ1, φ2 quadratic likewise (rows 3–4 of S
//           do not depend on θ)
//   x(τ)  = x0 + ∫₀^τ vn(s) (−sin θ(s), cos θ(s)) ds
//   μ(τ)  = μ̄(y(τ), u)                           (Plant::quasi_steady_slip)
//
// The position integral is the only one not in closed form (a Fresnel
// integral); it is taken by composite 6-point Gauss–Legendre quadrature, with
// as many panels n as keep θ'·L and a_ω·L² (L = τ/n) within 0.1 rad on each.
// The rule is exact to degree 11; its error is (6!)⁴/(13·(12!)³) ≈ 1.9e-16
// times L¹³ times the integrand's 12th derivative, whose largest part,
// 10395 a_ω⁶ vn, makes it about 1e-16 of the distance covered at the panel
// limit: rounding. (The 4-point rule on the same panels erred by up to 1e-10
// of the distance, which tests/sim/rigid_hold_test.cpp detected against a
// 1024× finer composite Simpson rule; the test also checks the flow against
// Plant::rhs and IDA.)
//
// Thread-safety: like every Stepper, one per run; RigidHoldFlow is a value.
#pragma once

#include <memory>

#include "slipbench/model/plant.hpp"
#include "slipbench/sim/stepper.hpp"

namespace slipbench {

/// The flow above for one plant at ε = 0 and one held torque.
class RigidHoldFlow {
 public:
  /// `plant` must outlive the flow; its ε is not checked (the flow is the
  /// rigid model's whatever it is).
  explicit RigidHoldFlow(const Plant& plant);
  /// Starts the flow at y0 (its μ is ignored) under the torque u [N·m].
  void start(const State& y0, const Vec2& u);
  /// The state τ ≥ 0 seconds after the start, with μ = μ̄ (consistent). A
  /// non-finite start or τ gives a non-finite state, never a hang.
  void at(double tau, State& y) const;
  /// a = (SᵀMS)⁻¹ SᵀB u of the current start: (v̇n, ω̇).
  const Vec2& acceleration() const { return a_; }

  /// The composite rule's panels for a phase bound `phase` = |ω0|τ + |a_ω|τ²
  /// [rad]: ceil(phase / kMaxPanelPhase), at least 1 (kMaxPanels at most).
  static long panels(double phase);
  static constexpr double kMaxPanelPhase = 0.1;  ///< [rad] per panel
  static constexpr long kMaxPanels = 1L << 20;

 private:
  const Plant* plant_;
  Eigen::Matrix2d G_;  // (SᵀMS)⁻¹ SᵀB, constant for the robot
  State y0_;
  Vec2 u_ = Vec2::Zero(), a_ = Vec2::Zero();
};

/// The Stepper of the flow (docs/MODEL.md 6a.4): each step covers the rest of
/// the hold interval up to t_limit (at most opt.h_max, which keeps the
/// projection's warm start valid), never rejected; restart() and resume()
/// start the flow at (t, y) under sys.held_torque(). dense(t) is the flow at
/// any t of the current interval (exact, not an interpolant). stats():
/// steps taken, 0 rejected, 0 Jacobians and right-hand sides. kStepLimit
/// once opt.max_steps steps are taken. `sys` must have a held torque and
/// ε = 0 (make_stepper's caller, simulate, checks both).
std::unique_ptr<Stepper> make_rigid_hold_stepper(ClosedLoop& sys, const StepperOptions& opt);

}  // namespace slipbench
