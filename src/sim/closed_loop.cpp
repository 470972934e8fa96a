#include "slipbench/sim/closed_loop.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstring>

namespace slipbench {

ClosedLoop::ClosedLoop(const Plant& plant, const Controller& controller, const Path& path)
    : plant_(&plant),
      controller_(&controller),
      path_(&path),
      mass_(plant.mass_diagonal()),
      time_dependent_(controller.tracking_law().time_dependent()) {}

void ClosedLoop::rhs(double t, const State& y, State& f) {
  ++rhs_evals_;
  if (held_) {
    // Sampled-data control (docs/MODEL.md 6c): the plant alone between samples.
    plant_->rhs(y, u_held_, f);
    if (fault_) fault_(y, f);
    return;
  }
  // sin θ, cos θ, S, A and q̇ once for the controller and the plant (each
  // built its own).
  const Kinematics k = plant_->kinematics(y);
  const ControlOutput c = controller_->evaluate(y, k, at(t), &sat_, false);
  // A NaN command at a finite state is a singularity of the law; at a
  // non-finite stage state (the integrator trying a step on which the
  // solution blew up) it is only that non-finiteness passed on.
  if (c.singular && y.allFinite()) singular_ = true;
  plant_->rhs(y, k, Vec2(c.u1, c.u2), f);
  if (fault_) fault_(y, f);
}

void ClosedLoop::jacobian(double t, const State& y, const State& f, Mat& J) {
  if (jac_method_ == JacobianKind::kFiniteDifference) return jacobian_fd(t, y, f, J);
  if (held_) {
    // The held torque does not depend on y (docs/MODEL.md 6c).
    Eigen::Matrix<double, 10, 2> Ju;
    plant_->jacobian(y, u_held_, J, Ju);
    ft_cached_ = false;
    return;
  }
  ControlJacobian c;
  exact_jacobian(t, y, J, c);
  if (c.singular && y.allFinite()) singular_ = true;
}

Kinematics ClosedLoop::exact_jacobian(double t, const State& y, Mat& J, ControlJacobian& c) {
  // J = ∂f/∂y|_u + ∂f/∂u ∂u/∂y (docs/MODEL.md 3 and 6 on the frozen modes).
  const Kinematics k = plant_->kinematics(y);
  c = controller_->jacobian(y, k, at(t), sat_);
  Eigen::Matrix<double, 10, 2> Ju;
  plant_->jacobian(y, k, Vec2(c.u1, c.u2), J, Ju);
  J += Ju.lazyProduct(c.du_dy);  // coefficient-based: no GEMM kernel for 10×2×10
  ft_cached_ = time_dependent_;
  if (ft_cached_) {
    jac_t_ = t;
    jac_y_ = y;
    jac_modes_ = modes();
    ft_cache_ = Ju * c.du_dt;
  }
  return k;
}

void ClosedLoop::rhs_and_jacobian(double t, const State& y, State& f, Mat& J) {
  if (jac_method_ == JacobianKind::kFiniteDifference || held_) {
    rhs(t, y, f);
    jacobian(t, y, f, J);
    return;
  }
  if (prep_.valid) {
    prep_.valid = false;
    // Bitwise: −0.0 and +0.0 can round differently downstream (atan2).
    if (t == prep_.t && std::memcmp(y.data(), prep_.y.data(), sizeof(double) * N) == 0 &&
        modes() == prep_.modes) {
      ++rhs_evals_;  // counted where used (prepare_step's header)
      f = prep_.f;
      J = prep_.J;
      if (prep_.singular && y.allFinite()) singular_ = true;
      return;
    }
  }
  ++rhs_evals_;
  ControlJacobian c;
  evaluate_both(t, y, f, J, c);
  if (c.singular && y.allFinite()) singular_ = true;
}

ClosedLoop::Prepared ClosedLoop::prepare_step(double t, const State& y, double s_hint) {
  if (jac_method_ == JacobianKind::kFiniteDifference || held_) {
    prep_.valid = false;
    const ControlOutput c =
        controller_->evaluate(y, EvalPoint{t, branch_, s_hint, ref_branch_}, &sat_, false);
    return {c.natural, c.singular};
  }
  const double hint = s_hint_;
  s_hint_ = s_hint;
  ControlJacobian c;
  evaluate_both(t, y, prep_.f, prep_.J, c);
  prep_.modes = modes();  // with s_hint as the warm start
  s_hint_ = hint;
  prep_.valid = true;
  prep_.t = t;
  prep_.y = y;
  prep_.singular = c.singular;
  return {c.natural, c.value_singular};
}

void ClosedLoop::evaluate_both(double t, const State& y, State& f, Mat& J, ControlJacobian& c) {
  // jacobian() with rhs() folded in: the ControlJacobian's u is evaluate()'s
  // u (the value parts of the same operations), so f is the plant's rhs at
  // it, and the command is not evaluated a second time. Not counted here:
  // the callers count (rhs_and_jacobian, also on prepare_step's behalf).
  const Kinematics k = exact_jacobian(t, y, J, c);
  plant_->rhs(y, k, Vec2(c.u1, c.u2), f);
  if (fault_) fault_(y, f);
}

bool ClosedLoop::time_derivative(double t, const State& y, const State& f, State& ft) {
  if (!time_dependent()) return false;
  if (jac_method_ == JacobianKind::kFiniteDifference) return time_derivative_fd(t, y, f, ft);
  if (!ft_cache_is(t, y)) {
    Mat J;  // the same evaluation fills the cache
    jacobian(t, y, f, J);
  }
  ft = ft_cache_;
  return true;
}

void ClosedLoop::jacobian_fd(double t, const State& y, const State& f, Mat& J) {
  ytmp_ = y;
  for (int j = 0; j < N; ++j) {
    // Nothing depends on the wheel angles φ1, φ2 (docs/MODEL.md 3, 5): their
    // columns are exactly zero.
    if (j == kPhi1 || j == kPhi2) {
      J.col(j).setZero();
      continue;
    }
    const double h = kSqrtEps * std::max(std::abs(y[j]), kFdScale[static_cast<std::size_t>(j)]);
    ytmp_[j] = y[j] + h;
    const double hj = ytmp_[j] - y[j];  // the increment actually representable
    rhs(t, ytmp_, ftmp_);
    J.col(j) = (ftmp_ - f) / hj;
    ytmp_[j] = y[j];
  }
}

bool ClosedLoop::time_derivative_fd(double t, const State& y, const State& f, State& ft) {
  if (!time_dependent()) return false;
  // Time scales of the reference are path lengths / v*: seconds at least.
  const double t1 = t + kSqrtEps * std::max(std::abs(t), kFdTimeScale);
  rhs(t1, y, ftmp_);
  ft = (ftmp_ - f) / (t1 - t);
  return true;
}

ControlOutput ClosedLoop::control(double t, const State& y, bool metrics) const {
  return controller_->evaluate(y, at(t), &sat_, metrics);
}

SatMode ClosedLoop::natural_mode(double t, const State& y, int branch, double s_hint) const {
  return controller_->evaluate(y, EvalPoint{t, branch, s_hint, ref_branch_}, nullptr, false)
      .natural;
}

State ClosedLoop::on_slow_manifold(double t, const State& y) const {
  // μ̄ for the torque at y; at ε = 0 the command does not depend on μ
  // (q̇ = S v), so this is exact, and for ε > 0 it is the O(ε) slow manifold.
  State z = y;
  if (held_) {
    z.segment<3>(kMu1) = plant_->quasi_steady_slip(y, u_held_);
    return z;
  }
  const ControlOutput c = controller_->evaluate(y, at(t), &sat_, false);
  z.segment<3>(kMu1) = plant_->quasi_steady_slip(y, Vec2(c.u1, c.u2));
  return z;
}

State ClosedLoop::consistent(double t, const State& y) const {
  return plant_->eps() == 0.0 ? on_slow_manifold(t, y) : y;
}

}  // namespace slipbench

namespace slipbench {

double ClosedLoop::fast_time_constant(const State& y) const {
  const double eps = plant_->eps();
  if (eps == 0.0) return 0.0;
  const RobotParams& rb = plant_->robot();
  const Mat53 A = matrix_A(y[kTheta], rb);
  const Eigen::Matrix3d AtMinvA = A.transpose() * plant_->M_diag().cwiseInverse().asDiagonal() * A;
  const Eigen::Vector3d K0(plant_->contact().D0, plant_->contact().G0, plant_->contact().G0);
  // Similar to (AᵀM⁻¹A)K0 (docs/MODEL.md 3): real positive eigenvalues.
  const Eigen::Matrix3d Fm = AtMinvA * K0.asDiagonal();
  const auto ev = Fm.eigenvalues();
  double lmin = INFINITY;
  for (int i = 0; i < 3; ++i) lmin = std::min(lmin, std::abs(ev[i].real()));
  return eps * (plant_->contact().delta + plant_->wheel_speed(y)) / lmin;
}

State ClosedLoop::restart_state(double t, const State& y) const {
  if (plant_->contact_law().saturates()) return y;  // ε > 0 (docs/MODEL.md 3b)
  if (plant_->eps() == 0.0 || fast_time_constant(y) < kLayerSnap) return on_slow_manifold(t, y);
  return y;
}

}  // namespace slipbench
