// Boost.Odeint's rosenbrock4 as a work-precision peer (peers.hpp has the
// contract): RODAS4's coefficients on the ODE form ẏ = g(t, y) = E⁻¹ f with
// the closed loop's exact Jacobian and ∂g/∂t, odeint's own step-size
// controller (rosenbrock4_controller: error norm with scale
// atol + rtol·max(|y0|, |y1|), a predictive rule after the first step) and
// its order-3 dense output (rosenbrock4::calc_state).
//
// The controller is driven one trial at a time (try_step) rather than
// through rosenbrock4_dense_output::do_step, because the Stepper contract
// needs what that loop does not give: a step cut to end exactly at
// t_limit, a count of rejections, a classified failure instead of its
// exception after 500 rejections, and a non-finite trial rejected (the
// controller accepts one: a NaN error is not > 1). odeint itself sits behind
// OdeintRodas4 (odeint_rodas4.hpp says why: C++17).
#include <algorithm>
#include <cmath>

#include "peers/odeint_rodas4.hpp"
#include "peers/peers.hpp"
#include "slipbench/sim/rosenbrock.hpp"

namespace slipbench::peers {

namespace {

class OdeintStepper final : public Stepper {
 public:
  static constexpr int kN = ClosedLoop::N;
  static_assert(kN == OdeintRodas4::kN);

  OdeintStepper(ClosedLoop& sys, const StepperOptions& opt)
      : ode_(sys, "odeint rosenbrock4"),
        opt_(opt),
        h_min_(Rosenbrock<kN>::Options().h_min),
        rodas4_(opt.atol, opt.rtol) {}

  void restart(double t, const State& y) override {
    t_ = t;
    y_ = y;
    // A new controller forgets the error history of the interval before
    // the event (its predictive rule would use it).
    rodas4_.reset();
    // As RosenbrockStepper::restart: keep half the step size reached, at
    // least the heuristic's estimate.
    const double h0 = initial_step(t, y);
    h_ = h_ > 0 ? std::max(h0, 0.5 * h_) : h0;
    has_step_ = false;
    started_ = true;
  }

  StepStatus step(double t_limit) override {
    if (!started_) return StepStatus::kStepTooSmall;  // no restart() yet
    if (steps_ >= opt_.max_steps) return StepStatus::kStepLimit;
    if (!(t_limit > t_)) return StepStatus::kStepTooSmall;
    const OdeintRodas4::System system{this, deriv, jacobi};
    bool nonfinite = false;
    for (;;) {
      double dt = std::min(h_, opt_.h_max);
      const bool to_limit = !(t_ + dt < t_limit);
      if (to_limit) dt = t_limit - t_;
      if (!to_limit && !(dt >= h_min_))
        return nonfinite ? StepStatus::kNonFinite : StepStatus::kStepTooSmall;
      double dt_io = dt;
      ++decompositions_;  // each trial factors its own I/(γh) − J
      const bool accepted = rodas4_.try_step(system, y_.data(), t_, y_new_.data(), dt_io);
      const bool finite = y_new_.allFinite();
      if (accepted && finite) {
        rodas4_.prepare_dense_output();  // from this trial's stages
        y_old_ = y_;
        y_ = y_new_;
        t_old_ = t_;
        t_ = to_limit ? t_limit : t_ + dt;
        h_ = dt_io;  // the controller's proposal for the next step
        ++steps_;
        has_step_ = true;
        return StepStatus::kAccepted;
      }
      ++rejected_;
      if (!finite) {
        nonfinite = true;
        h_ = 0.25 * dt;  // as our Rosenbrock shrinks on a non-finite trial
      } else {
        h_ = dt_io;  // the controller's smaller step
      }
    }
  }

  double t1() const override { return t_; }
  const State& y1() const override { return y_; }

  void dense(double t, State& out) const override {
    if (!has_step_) {
      out = y_;
      return;
    }
    rodas4_.calc_state(t, out.data(), y_old_.data(), t_old_, y_.data(), t_);
  }

  IntegratorStats stats() const override {
    IntegratorStats s;
    s.steps = steps_;
    s.rejected = rejected_;
    s.rhs_evals = ode_.rhs_evals();
    s.jac_evals = ode_.jac_evals();
    s.decompositions = decompositions_;
    return s;
  }
  std::string name() const override { return "odeint"; }

 private:
  static void deriv(void* user, const double* x, double* g, double t) {
    auto* s = static_cast<OdeintStepper*>(user);
    s->ys_ = Eigen::Map<const State>(x);
    s->ode_.rhs(t, s->ys_, s->g_);
    Eigen::Map<State> g_out(g);
    g_out = s->g_;
    // rosenbrock4 evaluates g(t, x) just before the Jacobian at the same
    // point: the Jacobian reuses it.
    s->g_t_ = t;
    s->g_y_ = s->ys_;
  }
  static void jacobi(void* user, const double* x, double* J, double t, double* gt) {
    auto* s = static_cast<OdeintStepper*>(user);
    s->ys_ = Eigen::Map<const State>(x);
    if (!(t == s->g_t_ && s->ys_ == s->g_y_)) {
      s->ode_.rhs(t, s->ys_, s->g_);
      s->g_t_ = t;
      s->g_y_ = s->ys_;
    }
    s->ode_.jacobian(t, s->ys_, s->g_, s->J_);
    Eigen::Map<Eigen::Matrix<double, kN, kN, Eigen::RowMajor>> J_out(J);
    J_out = s->J_;
    if (!s->ode_.time_derivative(t, s->ys_, s->g_, s->gt_)) s->gt_.setZero();
    Eigen::Map<State> gt_out(gt);
    gt_out = s->gt_;
  }

  /// Hairer & Wanner's starting step (as Rosenbrock::initial_step), on g.
  double initial_step(double t, const State& y) {
    State g;
    ode_.rhs(t, y, g);
    const State sc = (opt_.rtol * y.cwiseAbs()).array() + opt_.atol;
    const double d0 = std::sqrt(y.cwiseQuotient(sc).squaredNorm() / kN);
    const double d1 = std::sqrt(g.cwiseQuotient(sc).squaredNorm() / kN);
    double h = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    if (!std::isfinite(h)) h = 1e-6;
    return std::clamp(h, h_min_, std::max(h_min_, opt_.h_max));
  }

  OdeForm ode_;
  StepperOptions opt_;
  double h_min_;
  OdeintRodas4 rodas4_;
  double t_ = 0, t_old_ = 0, h_ = 0;
  State y_ = State::Zero(), y_old_ = State::Zero(), y_new_ = State::Zero();
  bool started_ = false, has_step_ = false;
  long steps_ = 0, rejected_ = 0, decompositions_ = 0;
  // The callbacks' scratch and the last g evaluated (for the Jacobian).
  State ys_, g_, g_y_, gt_;
  double g_t_ = std::nan("");
  ClosedLoop::Mat J_;
};

}  // namespace

std::unique_ptr<Stepper> make_odeint_stepper(ClosedLoop& sys, const StepperOptions& opt) {
  return std::make_unique<OdeintStepper>(sys, opt);
}

}  // namespace slipbench::peers
