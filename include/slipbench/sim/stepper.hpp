// The integrator interface the simulation driver uses: one accepted step at
// a time, with dense output over it, and a restart after a discontinuity.
// Four implementations: RosenbrockStepper (Rodas5P, sim.integrator =
// rodas5p, the default since 0.11; with RODAS4P's tableau sim.integrator =
// rosenbrock, the default before),
// RosenbrockWStepper (sim.integrator = ros34pw2), IdaStepper
// (SUNDIALS IDA on the residual E ẏ − f(y), sim.integrator = sundials), the
// independent cross-check (docs/MODEL.md 6a.3), and the rigid hold
// interval's exact flow (include/slipbench/sim/rigid_hold.hpp, docs/MODEL.md
// 6a.4).
//
// Thread-safety and lifetimes: a Stepper is not thread-safe, not even its
// const methods (IdaStepper's dense() writes a scratch vector of IDA's); use
// one per run, as its ClosedLoop. It keeps a reference to the ClosedLoop it
// was made for, which must outlive it. Times in s.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/rosenbrock.hpp"
#include "slipbench/study/scenario.hpp"

namespace slipbench {

/// An integrator's own failure that is not a step status (SUNDIALS refused
/// a call): the run's outcome is integrator_failure. Any other exception
/// from a simulation is a bug of ours and stops a study.
class IntegratorError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Tolerances and limits common to both integrators.
struct StepperOptions {
  double rtol = defaults::kRtol;
  double atol = defaults::kAtol;         ///< absolute, in the state's units
  double h_max = 1e300;                  ///< largest step [s]
  long max_steps = defaults::kMaxSteps;  ///< see StepStatus::kStepLimit
  /// false: the error test leaves out the algebraic rows (zero mass, ε = 0;
  /// sim.error_test = differential, docs/MODEL.md 6a.3); IDA's
  /// IDASetSuppressAlg. No effect when E has no zero entry.
  bool test_algebraic = true;
};

/// One accepted step at a time. A step runs from t0 (the t1() before the
/// call: the restart time or the previous step's end) to the new t1().
class Stepper {
 public:
  virtual ~Stepper() = default;
  /// Starts (or restarts, after an event) at (t, y); y must be consistent
  /// (at ε = 0, μ = μ̄: ClosedLoop::consistent / restart_state). Throws
  /// IntegratorError if SUNDIALS refuses the (re)initialization or a
  /// setting (IdaStepper); an exception from ClosedLoop::rhs propagates.
  virtual void restart(double t, const State& y) = 0;
  /// A restart after a bounded jump of a held input (a sampled-data
  /// controller's new torque, docs/MODEL.md 6c), tens of thousands of times
  /// a run: the same as restart() but for the start-up work a one-step
  /// method need not redo: the Rosenbrock steppers skip the starting-step
  /// heuristic's right-hand side and start from the step size their error
  /// control proposed after the previous interval's first step, capped by
  /// the step size reached (docs/MODEL.md 6c).
  virtual void resume(double t, const State& y) { restart(t, y); }
  /// Advances by one accepted step, never beyond t_limit, which must be
  /// > t1() (else kStepTooSmall). On kAccepted, t1()/y1() are the new point
  /// (t1() == t_limit exactly when the step reached it) and dense()
  /// interpolates on [t0, t1]; any other status leaves t1()/y1() as they
  /// were. An exception thrown by the system (ClosedLoop::rhs, e.g. its
  /// RhsFault seam) propagates.
  virtual StepStatus step(double t_limit) = 0;
  virtual double t1() const = 0;
  virtual const State& y1() const = 0;
  /// The dense output of the last accepted step at t. Valid only for t in
  /// that step, [t0, t1]: the simulation driver asks nowhere else (event
  /// location by bisection and the output grid, both inside the step just
  /// taken). Outside it the implementations differ, and neither reports it:
  ///  * IdaStepper clamps t into IDA's last step [t1 − h_last, t1]
  ///    (IDAGetDky refuses t outside it), so it returns the value at the
  ///    nearer end; after restart() and before the next accepted step it
  ///    returns the restart point y1() for every t; NaN in `out` if IDA's
  ///    interpolation fails.
  ///  * RosenbrockStepper evaluates the step's interpolating polynomial
  ///    (Rosenbrock::dense) at any t: it extrapolates, with an error that
  ///    grows with the distance from the step. After restart() and before
  ///    the next accepted step it still describes the step before the
  ///    restart (before the first step ever, indeterminate values).
  /// After a step() that did not return kAccepted, dense() is not defined
  /// (RosenbrockStepper's interpolant then holds the rejected trial's end
  /// point); y1() still is the last accepted point.
  virtual void dense(double t, State& out) const = 0;
  /// Accepted steps, rejected steps, Jacobian evaluations.
  virtual IntegratorStats stats() const = 0;
  /// True if every step() begins with ClosedLoop::rhs_and_jacobian at its
  /// start point (RosenbrockStepper with the exact Jacobian): the driver
  /// then takes that evaluation ahead at an accepted point, where it needs
  /// the same law values (ClosedLoop::prepare_step). False for the others,
  /// for which it would be a wasted evaluation.
  virtual bool starts_from_prepared() const { return false; }
  /// True if restart() and resume() ignore the start's slip μ and make it
  /// consistent themselves (the rigid hold's exact flow: μ = μ̄ at every
  /// point, rigid_hold.hpp): the driver then skips restart_state's μ̄ at
  /// each control sample, which would be computed for nothing. False for
  /// the integrators, which step from the μ given.
  virtual bool makes_start_consistent() const { return false; }
  virtual std::string name() const = 0;
};

/// Makes the stepper `kind` for the closed loop `sys` (which must outlive it).
/// Call restart() before the first step(). Throws IntegratorError if
/// SUNDIALS cannot be set up (kSundials).
std::unique_ptr<Stepper> make_stepper(Integrator kind, ClosedLoop& sys, const StepperOptions& opt);

/// SUNDIALS IDA stepper (src/sim/ida_stepper.cpp).
std::unique_ptr<Stepper> make_ida_stepper(ClosedLoop& sys, const StepperOptions& opt);

}  // namespace slipbench
