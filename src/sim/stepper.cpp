#include "slipbench/sim/stepper.hpp"

#include "slipbench/study/scenario.hpp"

namespace slipbench {

namespace {

/// The default integrator: RODAS4P (include/slipbench/sim/rosenbrock.hpp).
class RosenbrockStepper final : public Stepper {
 public:
  RosenbrockStepper(ClosedLoop& sys, const StepperOptions& o)
      : sys_(sys), rb_(options(o)), h_max_(o.h_max) {}

  void restart(double t, const State& y) override {
    t_ = t;
    y_ = y;
    // A restart follows a jump of the right-hand side. The jump is bounded
    // (torques, curvature), and the L-stable method damps the slip's boundary
    // layer in one step, so keep the step size reached so far (capped by the
    // heuristic's estimate from the new right-hand side): restarting from a
    // tiny step at every switch makes sliding along a corner's switching
    // surface cost tens of thousands of steps.
    const double h0 = rb_.initial_step(sys_, y_, h_max_, t_);
    h_ = h_ > 0 ? std::max(h0, 0.5 * h_) : h0;
  }

  void resume(double t, const State& y) override {
    if (!(h_ > 0)) return restart(t, y);
    t_ = t;
    y_ = y;
    // Each held-torque jump excites the same kind of slip layer (docs/MODEL.md
    // 6c): start from the step the last one allowed, not from the long step
    // reached at the end of the interval, whose rejection would be certain.
    if (h_resume_ > 0) h_ = std::min(h_, h_resume_);
    first_after_resume_ = true;
  }

  StepStatus step(double t_limit) override {
    const long rejected = rb_.stats().rejected;
    const double h_try = h_;
    const StepStatus st = rb_.step_to(sys_, t_, y_, h_, t_limit);
    if (st == StepStatus::kAccepted) {
      if (first_after_resume_) {
        // The first step after a resume: its size, grown by 1.5 when it was
        // accepted at once (so that the start can lengthen again once the
        // layer allows), is the next resume's start.
        const double h_acc = rb_.t1() - t_;
        h_resume_ = rb_.stats().rejected == rejected ? std::max(h_acc, h_try) * 1.5 : h_acc;
        first_after_resume_ = false;
      }
      t_ = rb_.t1();
      y_ = rb_.y1();
      h_ = rb_.h_next();
    }
    return st;
  }

  double t1() const override { return t_; }
  const State& y1() const override { return y_; }
  void dense(double t, State& out) const override { rb_.dense(t, out); }
  IntegratorStats stats() const override { return rb_.stats(); }
  std::string name() const override { return "rosenbrock"; }

 private:
  static Rosenbrock<10>::Options options(const StepperOptions& o) {
    Rosenbrock<10>::Options r;
    r.rtol = o.rtol;
    r.atol = o.atol;
    r.h_max = o.h_max;
    r.max_steps = o.max_steps;
    return r;
  }
  ClosedLoop& sys_;
  Rosenbrock<10> rb_;
  double h_max_;
  double t_ = 0, h_ = 0;
  double h_resume_ = 0;  ///< first step size after the next resume (0: none yet)
  bool first_after_resume_ = false;
  State y_;
};

}  // namespace

std::unique_ptr<Stepper> make_stepper(Integrator kind, ClosedLoop& sys, const StepperOptions& opt) {
  if (kind == Integrator::kSundials) return make_ida_stepper(sys, opt);
  return std::make_unique<RosenbrockStepper>(sys, opt);
}

}  // namespace slipbench
