// The integrator interface the simulation driver uses: one accepted step at
// a time, with dense output over it, and a restart after a discontinuity.
// Two implementations: RosenbrockStepper (the default, sim.integrator =
// rosenbrock) and IdaStepper (SUNDIALS IDA on the residual E ẏ − f(y),
// sim.integrator = sundials), the independent cross-check.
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
  double atol = defaults::kAtol;
  double h_max = 1e300;
  long max_steps = defaults::kMaxSteps;
};

class Stepper {
 public:
  virtual ~Stepper() = default;
  /// Starts (or restarts, after an event) at (t, y); y must be consistent.
  virtual void restart(double t, const State& y) = 0;
  /// Advances by one accepted step, never beyond t_limit. On kAccepted,
  /// t1()/y1() are the new point and dense() interpolates on [t0, t1].
  virtual StepStatus step(double t_limit) = 0;
  virtual double t1() const = 0;
  virtual const State& y1() const = 0;
  virtual void dense(double t, State& out) const = 0;
  /// Accepted steps, rejected steps, Jacobian evaluations.
  virtual IntegratorStats stats() const = 0;
  virtual std::string name() const = 0;
};

/// Makes the stepper `kind` for the closed loop `sys` (which must outlive it).
std::unique_ptr<Stepper> make_stepper(Integrator kind, ClosedLoop& sys, const StepperOptions& opt);

/// SUNDIALS IDA stepper (src/sim/ida_stepper.cpp).
std::unique_ptr<Stepper> make_ida_stepper(ClosedLoop& sys, const StepperOptions& opt);

}  // namespace slipbench
