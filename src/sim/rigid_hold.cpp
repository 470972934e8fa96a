// The rigid plant's exact flow under a held torque and its Stepper
// (include/slipbench/sim/rigid_hold.hpp, docs/MODEL.md 6a.4).
#include "slipbench/sim/rigid_hold.hpp"

#include <Eigen/LU>
#include <cmath>

namespace slipbench {

namespace {

// 6-point Gauss–Legendre on [−1, 1] (Abramowitz & Stegun 25.4.30).
constexpr double kNode[3] = {0.2386191860831969086, 0.6612093864662645136, 0.9324695142031520278};
constexpr double kWeight[3] = {0.4679139345726910473, 0.3607615730481386076, 0.1713244923791703450};

}  // namespace

RigidHoldFlow::RigidHoldFlow(const Plant& plant) : plant_(&plant) {
  // SᵀB: B = [0₃ₓ₂ ; I₂] picks rows 3–4 of S, which do not depend on θ.
  const Mat52 S = matrix_S(0.0, plant.robot());
  const Eigen::Matrix2d StB = S.bottomRows<2>().transpose();
  G_ = plant.StMS().inverse() * StB;
}

long RigidHoldFlow::panels(double phase) {
  if (!(phase > kMaxPanelPhase)) return 1;  // also NaN: one panel, a NaN result
  const double n = std::ceil(phase / kMaxPanelPhase);
  return n < static_cast<double>(kMaxPanels) ? static_cast<long>(n) : kMaxPanels;
}

void RigidHoldFlow::start(const State& y0, const Vec2& u) {
  y0_ = y0;
  u_ = u;
  a_ = G_ * u;
}

void RigidHoldFlow::at(double tau, State& y) const {
  const double vn0 = y0_[kVn], w0 = y0_[kOmega], th0 = y0_[kTheta];
  const double an = a_[0], aw = a_[1];
  y = y0_;
  // v and the θ-independent rows of q̇ = S v (θ, φ1, φ2), integrated exactly.
  y[kVn] = vn0 + an * tau;
  y[kOmega] = w0 + aw * tau;
  const double int_vn = vn0 * tau + 0.5 * an * tau * tau;
  const double int_w = w0 * tau + 0.5 * aw * tau * tau;
  const RobotParams& rb = plant_->robot();
  y[kTheta] = th0 + int_w;
  y[kPhi1] += (-int_vn - rb.b * int_w) / rb.r;
  y[kPhi2] += (int_vn - rb.b * int_w) / rb.r;
  // x1, x2: ∫ vn(s) (−sin θ(s), cos θ(s)) ds by the composite rule, with
  // panels enough that on each, θ'·L and a_ω·L² (L its length) are at most
  // kMaxPanelPhase: |ω0|τ + |a_ω|τ² bounds both for n = 1.
  const long n = panels(std::abs(w0) * tau + std::abs(aw) * tau * tau);
  const double half = 0.5 * tau / static_cast<double>(n);
  double ix = 0.0, iy = 0.0;
  for (long k = 0; k < n; ++k) {
    // One sincos per panel, at its midpoint; at a node θ = θm + δ with
    // |δ| ≤ 0.06 rad, and sin δ, cos δ by their Taylor polynomials to δ⁹
    // and δ¹⁰ (next terms δ¹¹/11! ≈ 1e-21, δ¹²/12! ≈ 5e-24: below rounding).
    const double mid = (2.0 * static_cast<double>(k) + 1.0) * half;
    const Trig tm(th0 + w0 * mid + 0.5 * aw * mid * mid);
    const double wm = w0 + aw * mid;  // θ' at the midpoint
    double C = 0.0, Sn = 0.0;         // Σ weight·vn·(cos δ, sin δ)
    for (int j = 0; j < 3; ++j)
      for (const double sgn : {-1.0, 1.0}) {
        const double ds = sgn * kNode[j] * half;
        const double d = wm * ds + 0.5 * aw * ds * ds, d2 = d * d;
        const double sd = d * (1 - d2 / 6 * (1 - d2 / 20 * (1 - d2 / 42 * (1 - d2 / 72))));
        const double cd =
            1 - d2 / 2 * (1 - d2 / 12 * (1 - d2 / 30 * (1 - d2 / 56 * (1 - d2 / 90))));
        const double vn = kWeight[j] * (vn0 + an * (mid + ds));
        C += vn * cd;
        Sn += vn * sd;
      }
    ix -= tm.s * C + tm.c * Sn;  // −Σ vn sin(θm + δ)
    iy += tm.c * C - tm.s * Sn;  //  Σ vn cos(θm + δ)
  }
  y[kX1] += half * ix;
  y[kX2] += half * iy;
  y.segment<3>(kMu1) = plant_->quasi_steady_slip(y, u_);
}

namespace {

class RigidHoldStepper final : public Stepper {
 public:
  RigidHoldStepper(ClosedLoop& sys, const StepperOptions& o)
      : sys_(sys), flow_(sys.plant()), h_max_(o.h_max), max_steps_(o.max_steps) {}

  void restart(double t, const State& y) override {
    t_ = t_start_ = t;
    y_ = y;
    flow_.start(y, sys_.held_torque());
  }
  // A sample's new torque starts a new flow: nothing else is kept, and
  // nothing need be (no step size, no Jacobian).
  void resume(double t, const State& y) override { restart(t, y); }

  StepStatus step(double t_limit) override {
    if (!(t_limit > t_)) return StepStatus::kStepTooSmall;
    if (stats_.steps >= max_steps_) return StepStatus::kStepLimit;
    // The whole rest of the interval, within h_max (the tube monitor and the
    // projection's warm start see each step's end).
    const double t1 = t_limit - t_ <= h_max_ ? t_limit : t_ + h_max_;
    flow_.at(t1 - t_start_, y_);
    t_ = t1;
    ++stats_.steps;
    return StepStatus::kAccepted;
  }

  double t1() const override { return t_; }
  const State& y1() const override { return y_; }
  void dense(double t, State& out) const override { flow_.at(t - t_start_, out); }
  IntegratorStats stats() const override { return stats_; }
  bool makes_start_consistent() const override { return true; }  // flow_.start ignores μ
  std::string name() const override { return "rigid_hold"; }

 private:
  ClosedLoop& sys_;
  RigidHoldFlow flow_;
  double h_max_;
  long max_steps_;
  double t_ = 0, t_start_ = 0;
  State y_;
  IntegratorStats stats_;
};

}  // namespace

std::unique_ptr<Stepper> make_rigid_hold_stepper(ClosedLoop& sys, const StepperOptions& opt) {
  return std::make_unique<RigidHoldStepper>(sys, opt);
}

}  // namespace slipbench
