#include "slipbench/sim/stepper.hpp"

#include "slipbench/sim/rosenbrock_w.hpp"
#include "slipbench/study/scenario.hpp"

namespace slipbench {

namespace {

/// What the steppers of our two Rosenbrock-type integrators share: the
/// committed point, the integrator's own options from StepperOptions, the
/// restart and resume step-size rules, and the accessors. Each derived
/// stepper keeps its own policy (what a restart does to J, what it does to
/// an accepted point).
/// Method: Rosenbrock<10> or RosenbrockW<10>.
template <class Method>
class RosenbrockFamilyStepper : public Stepper {
 public:
  double t1() const override { return t_; }
  const State& y1() const override { return y_; }
  void dense(double t, State& out) const override { rb_.dense(t, out); }
  IntegratorStats stats() const override { return rb_.stats(); }

 protected:
  RosenbrockFamilyStepper(ClosedLoop& sys, const StepperOptions& o,
                          typename Method::Options mo = typename Method::Options())
      : sys_(sys), rb_(options(o, mo)), h_max_(o.h_max) {}

  /// Starts at (t, y). A restart follows a jump of the right-hand side. The
  /// jump is bounded (torques, curvature), and the L-stable method damps the
  /// slip's boundary layer in one step, so the step size reached so far is
  /// kept (capped by the heuristic's estimate from the new right-hand side):
  /// restarting from a tiny step at every switch makes sliding along a
  /// corner's switching surface cost tens of thousands of steps.
  void start_at(double t, const State& y) {
    t_ = t;
    y_ = y;
    const double h0 = rb_.initial_step(sys_, y_, h_max_, t_);
    h_ = h_ > 0 ? std::max(h0, 0.5 * h_) : h0;
    first_step_ = true;  // a sampled run's first interval seeds resume too
  }

  /// A resume at a sample (docs/MODEL.md 6c): each held-torque jump excites
  /// the same kind of slip transient, so the interval starts from the step
  /// size the error control proposed after the last interval's first step
  /// (its h·0.9·err^(−1/p), clamped to [0.2, 6]× that step, to at most 1×
  /// if the step was accepted after a rejection, and to h_max: taken where
  /// the same transient began), capped by the step size reached; not from the long
  /// step reached at the end of the interval, whose rejection would be
  /// certain. Before 0.13 the start was the last first step ×1.5 when it was
  /// accepted at once, which overshot: the first step of every second
  /// interval was rejected (10,347 rejections in Rodas5P's soft 100 Hz lap
  /// of 18,519 intervals; 31 with this rule, benchmarks/README.md).
  /// Before the first step (no step size yet) a resume is a restart. J is
  /// kept either way until the method's own policy renews it (RODAS: every
  /// step; ROS34PW2: the W-method keeps its order with any matrix, so the
  /// plant's J at the same state still serves after a held-torque jump, and
  /// W's LU while the step size is the same).
  void resume(double t, const State& y) override {
    if (!(h_ > 0)) return restart(t, y);
    t_ = t;
    y_ = y;
    if (h_resume_ > 0) h_ = std::min(h_, h_resume_);
    first_step_ = true;
  }

  /// Commits the step rb_ just accepted and takes its proposed next size
  /// (after the first step since a start or resume, also the next resume's
  /// start).
  void commit() {
    t_ = rb_.t1();
    y_ = rb_.y1();
    h_ = rb_.h_next();
    if (first_step_) {
      h_resume_ = h_;
      first_step_ = false;
    }
  }

  ClosedLoop& sys_;
  Method rb_;
  double t_ = 0, h_ = 0;
  State y_;
  double h_resume_ = 0;      ///< the next resume's first step size (0: none yet)
  bool first_step_ = false;  ///< the next accepted step is the first since a start

 private:
  /// `r` with the tolerances and limits of `o` (its other fields, such as
  /// RODAS's tableau, as the caller set them).
  static typename Method::Options options(const StepperOptions& o, typename Method::Options r) {
    r.rtol = o.rtol;
    r.atol = o.atol;
    r.h_max = o.h_max;
    r.max_steps = o.max_steps;
    r.test_algebraic = o.test_algebraic;
    return r;
  }
  double h_max_;
};

/// The RODAS-type integrator (include/slipbench/sim/rosenbrock.hpp): RODAS4P
/// for kind = kRosenbrock (sim.integrator = rosenbrock, the default before
/// 0.11), Rodas5P's tableau for kind = kRodas5p (sim.integrator = rodas5p,
/// the default since; the same policies).
class RosenbrockStepper final : public RosenbrockFamilyStepper<Rosenbrock<10>> {
 public:
  RosenbrockStepper(ClosedLoop& sys, const StepperOptions& o,
                    Integrator kind = Integrator::kRosenbrock)
      : RosenbrockFamilyStepper(sys, o, with_tableau(kind)), kind_(kind) {}
  bool starts_from_prepared() const override {
    return sys_.jacobian_method() == JacobianKind::kExact;
  }

  void restart(double t, const State& y) override { start_at(t, y); }

  StepStatus step(double t_limit) override {
    const StepStatus st = rb_.step_to(sys_, t_, y_, h_, t_limit);
    if (st == StepStatus::kAccepted) commit();
    return st;
  }

  std::string name() const override { return integrator_name(kind_); }

 private:
  static Rosenbrock<10>::Options with_tableau(Integrator kind) {
    Rosenbrock<10>::Options r;
    r.tableau = kind == Integrator::kRodas5p ? &rodas5p_tableau() : &rodas4p_tableau();
    return r;
  }
  Integrator kind_;
};

/// ROS34PW2 with Jacobian and LU reuse (include/slipbench/sim/rosenbrock_w.hpp).
class RosenbrockWStepper final : public RosenbrockFamilyStepper<RosenbrockW<10>> {
 public:
  RosenbrockWStepper(ClosedLoop& sys, const StepperOptions& o)
      : RosenbrockFamilyStepper(sys, o), dae_((sys.mass().array() == 0.0).any()) {}

  void restart(double t, const State& y) override {
    // A state event: the right-hand side jumped, so J is evaluated afresh;
    // the step size is kept as RosenbrockStepper's is (start_at).
    rb_.invalidate();
    start_at(t, y);
  }

  // resume(): the family's (J kept; before 0.13 the step size reached was
  // kept too, and the first step of most intervals was rejected: 41,198
  // rejections in the soft 100 Hz lap, 61 now).

  StepStatus step(double t_limit) override {
    const StepStatus st = rb_.step_to(sys_, t_, y_, h_, t_limit);
    if (st == StepStatus::kAccepted) {
      commit();
      // At ε = 0 the accepted point is put back on the constraint (μ = μ̄,
      // ClosedLoop::consistent, exact at ε = 0). Without it, on the paper's
      // rigid lap, the residual of the slip's constraint after the first
      // corner stayed near 1e-6 step after step (even with J fresh at every
      // step), held the error estimate near 0.7 at any step size, and the run
      // ended in a step-size underflow at t = 23.6 s (with the slip rows in
      // the error test, sim.error_test = all; without them the run gets
      // through, but μ is then free to drift off the constraint). Projecting
      // onto the constraint is the standard remedy for index-1 DAEs (Hairer &
      // Wanner VII.2); the dense output over the step is left as computed.
      if (dae_) y_ = sys_.consistent(t_, y_);
    }
    return st;
  }

  std::string name() const override { return "ros34pw2"; }

 private:
  bool dae_;  ///< E singular (ε = 0): an index-1 DAE
};

}  // namespace

std::unique_ptr<Stepper> make_stepper(Integrator kind, ClosedLoop& sys, const StepperOptions& opt) {
  if (kind == Integrator::kSundials) return make_ida_stepper(sys, opt);
  if (kind == Integrator::kRos34pw2) return std::make_unique<RosenbrockWStepper>(sys, opt);
  return std::make_unique<RosenbrockStepper>(sys, opt, kind);
}

}  // namespace slipbench
