// Other libraries' integrators as Steppers (include/slipbench/sim/stepper.hpp),
// the peers of the work-precision benchmark (benchmarks/wp.cpp, `make
// bench-wp`, benchmarks/README.md "Work-precision"). Linked only into that
// benchmark and its test (tests/benchmarks/peers_test.cpp), never into the
// library: they are not sim.integrator values, because a study needs one
// integrator that handles every ε ≥ 0 and these three need ε > 0.
//
// Each drives the same closed loop (ClosedLoop::rhs, the exact Jacobian
// ClosedLoop::jacobian) through the same driver as ours (simulate() with a
// StepperFactory, simulation.hpp), so that the benchmark compares methods,
// not set-ups:
//   * CVODE: variable-order BDF (1–5), Newton with the SUNDIALS dense LU and
//     our Jacobian (CVODE decides when to re-evaluate it);
//   * ARKODE ARKStep, fully implicit, ESDIRK table
//     ARKODE_ESDIRK436L2SA_6_3_4 (Kennedy & Carpenter 2016: 6 stages, order 4,
//     embedded order 3, L-stable, stiffly accurate), Newton with the dense LU
//     and our Jacobian, Hermite dense output;
//   * Boost.Odeint rosenbrock4: RODAS4's coefficients (Hairer & Wanner, the
//     same as our rodas4_tableau: 6 stages, order 4, embedded order 3) on
//     the ODE form, with odeint's controller (rosenbrock4_controller, a
//     predictive step-size rule) and its order-3 dense output, our Jacobian
//     and ∂f/∂t: the nearest peer of our RODAS4P, so its line shows what the
//     rest (mass-matrix form, fixed-size Eigen, our controller) buys.
// All three take the ODE form ẏ = E⁻¹ f(t, y) (OdeForm), which exists only for
// ε > 0: at ε = 0 E is singular and the closed loop is an index-1 DAE (only
// IDA and our Rosenbrock methods take it). Their factories refuse ε = 0 with
// std::invalid_argument.
//
// Contract as Stepper's, with these peer-specific points:
//  * restart() forgets the step history (CVodeReInit, ARKStepReInit; odeint:
//    a new controller), as IDA's and our restarts do. Step sizes: CVODE and
//    ARKODE estimate their first step themselves; the odeint wrapper starts
//    from Hairer & Wanner's heuristic, and after an event from the larger of
//    it and half the step reached, as RosenbrockStepper does (the wrapper's
//    policy, not the method's: kept the same so that the lines compare the
//    methods).
//  * step(t_limit) takes one step, never past t_limit (SUNDIALS' stop time;
//    odeint: the trial step is cut to end at t_limit), with opt.h_max and
//    Rosenbrock's h_min = 1e-14 s.
//  * dense(t) on the last step [t0, t1]: CVodeGetDky / ARKStepGetDky (t
//    clamped into the step, as IdaStepper does), odeint's calc_state; after a
//    restart and before a step, y1().
//  * stats(): accepted steps and Jacobian evaluations counted by the
//    wrapper; rejected = error-test failures + failed nonlinear solves
//    (SUNDIALS' counters, summed over restarts; odeint: failed try_step and
//    non-finite trials); rhs_evals = every right-hand side the peer asked
//    for; decompositions = linear-solver setups (SUNDIALS), LU
//    factorizations (odeint: one per trial step).
//  * Failures: kStepLimit after opt.max_steps accepted steps; kNonFinite when
//    the right-hand side stayed non-finite; any other failure is
//    kStepTooSmall. An exception thrown by ClosedLoop::rhs propagates from
//    step() (caught inside the SUNDIALS callbacks and rethrown).
//  * They allocate on the heap inside a step (odeint's ublas temporaries,
//    SUNDIALS' internals are preallocated but not audited): unlike ours
//    (tests/sim/alloc_test.cpp), which is part of what the benchmark measures.
//
// Not thread-safe; one per run, like ClosedLoop, which must outlive them.
#pragma once

#include <memory>

#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/stepper.hpp"

namespace slipbench::peers {

/// The ODE form ẏ = g(t, y) = E⁻¹ f(t, y) of the closed loop (E diagonal,
/// every entry > 0, i.e. ε > 0), with its Jacobian ∂g/∂y = E⁻¹ ∂f/∂y and
/// ∂g/∂t = E⁻¹ ∂f/∂t from ClosedLoop's (exact by default: sim.jacobian).
/// Counts its evaluations. Keeps a reference to `sys`.
class OdeForm {
 public:
  /// Throws std::invalid_argument, naming `who`, if some E_i is not > 0.
  OdeForm(ClosedLoop& sys, const char* who);
  /// g(t, y).
  void rhs(double t, const State& y, State& g);
  /// ∂g/∂y at (t, y); g = g(t, y) (ClosedLoop's finite-difference method
  /// needs f = E g).
  void jacobian(double t, const State& y, const State& g, ClosedLoop::Mat& J);
  /// ∂g/∂t at (t, y), false (gt untouched) if g does not depend on t.
  bool time_derivative(double t, const State& y, const State& g, State& gt);
  const State& mass() const { return mass_; }
  long rhs_evals() const { return rhs_evals_; }
  long jac_evals() const { return jac_evals_; }

 private:
  ClosedLoop& sys_;
  State mass_, inv_mass_;
  State f_;  // scratch: f = E g
  long rhs_evals_ = 0, jac_evals_ = 0;
};

/// CVODE BDF on the ODE form. Throws std::invalid_argument at ε = 0 and
/// IntegratorError if SUNDIALS cannot be set up.
std::unique_ptr<Stepper> make_cvode_stepper(ClosedLoop& sys, const StepperOptions& opt);
/// ARKODE ARKStep ESDIRK436L2SA on the ODE form; throws as make_cvode_stepper.
std::unique_ptr<Stepper> make_arkode_stepper(ClosedLoop& sys, const StepperOptions& opt);
/// Boost.Odeint rosenbrock4 on the ODE form; throws std::invalid_argument at ε = 0.
std::unique_ptr<Stepper> make_odeint_stepper(ClosedLoop& sys, const StepperOptions& opt);

}  // namespace slipbench::peers
