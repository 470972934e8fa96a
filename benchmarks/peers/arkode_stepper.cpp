// ARKODE ARKStep (SUNDIALS 6.4) as a work-precision peer: fully implicit,
// the ESDIRK table ARKODE_ESDIRK436L2SA_6_3_4 (Kennedy & Carpenter 2016: 6
// stages, order 4, embedded order 3, L-stable and stiffly accurate, so the
// stiff slip is damped in one step as by our RODAS4P) on the ODE form
// ẏ = E⁻¹ f, Newton with the dense LU and the closed loop's exact Jacobian
// (peers.hpp has the contract).
//
// The ODE form rather than ARKStep's mass-matrix support: with E diagonal
// the two are the same method (a mass matrix M = E only adds a mass solve
// per stage), and ARKStep needs M nonsingular anyway, so neither takes
// ε = 0. ARKODE's defaults otherwise (Hermite dense output of the highest
// degree the method allows, its step-size controller, Newton tolerance,
// Jacobian reuse). Tried on the paper-rhombus lap at ε = 1e-6 (rtol 1e-4,
// 1e-6, 1e-8) and not kept, none being better at every tolerance: a tighter
// Newton tolerance (ARKStepSetNonlinConvCoef 0.033, 0.01, 0.001: more
// rejected steps), ARKStepSetDeduceImplicitRhs, the maximum-order predictor,
// and the tables ARK436L2SA_DIRK_6_3_4, ESDIRK547L2SA_7_4_5, KVAERNO_5_3_4
// and SDIRK_5_3_4, which all failed (seven error-test failures in a row
// within the first 30 s).
#include <arkode/arkode_arkstep.h>

#include <cmath>
#include <limits>

#include "peers/sundials_ode_stepper.hpp"
#include "slipbench/sim/rosenbrock.hpp"

namespace slipbench::peers {

namespace {

struct Arkode {
  static constexpr const char* kName = "arkode";
  static void* create(SUNContext ctx, ARKRhsFn f, double t, N_Vector y) {
    return ARKStepCreate(nullptr, f, t, y, ctx);  // fe = null: fully implicit
  }
  static int set_err_handler(void* mem, ARKErrHandlerFn fn) {
    return ARKStepSetErrHandlerFn(mem, fn, nullptr);
  }
  static void configure(void* mem, const StepperOptions& o, SUNLinearSolver LS, SUNMatrix A,
                        ARKLsJacFn jac, void* user, void (*check)(int, const char*)) {
    check(ARKStepSetUserData(mem, user), "ARKStepSetUserData");
    check(ARKStepSetTableNum(mem, ARKODE_ESDIRK436L2SA_6_3_4, ARKODE_ERK_NONE),
          "ARKStepSetTableNum");
    check(ARKStepSStolerances(mem, o.rtol, o.atol), "ARKStepSStolerances");
    check(ARKStepSetLinearSolver(mem, LS, A), "ARKStepSetLinearSolver");
    check(ARKStepSetJacFn(mem, jac), "ARKStepSetJacFn");
    if (std::isfinite(o.h_max) && o.h_max > 0)
      check(ARKStepSetMaxStep(mem, o.h_max), "ARKStepSetMaxStep");
    check(ARKStepSetMaxNumSteps(mem, std::numeric_limits<long>::max()), "ARKStepSetMaxNumSteps");
    check(ARKStepSetMinStep(mem, Rosenbrock<ClosedLoop::N>::Options().h_min), "ARKStepSetMinStep");
  }
  // ARKStepReInit, which starts afresh as CVodeReInit and IDAReInit do
  // (the template banks the counters it zeroes). Not ARKStepReset: after
  // it the first step at the spline lap's first restart (ε = 1e-6,
  // rtol 1e-6, t = 26.9 s) failed seven error tests in a row, whatever its
  // size; ARKStepReset keeps state of the interval before the event, whose
  // right-hand side differs (the projection branch changed).
  static int reinit(void* mem, ARKRhsFn f, double t, N_Vector y) {
    return ARKStepReInit(mem, nullptr, f, t, y);
  }
  static int set_stop_time(void* mem, double t) { return ARKStepSetStopTime(mem, t); }
  static int one_step(void* mem, double tout, N_Vector y, double* tret) {
    return ARKStepEvolve(mem, tout, y, tret, ARK_ONE_STEP);
  }
  static int get_dky(void* mem, double t, N_Vector out) { return ARKStepGetDky(mem, t, 0, out); }
  static double last_step(void* mem) {
    double h = 0;
    ARKStepGetLastStep(mem, &h);
    return h;
  }
  static long rejected(void* mem) {
    long netf = 0, ncfn = 0;
    ARKStepGetNumErrTestFails(mem, &netf);
    ARKStepGetNumStepSolveFails(mem, &ncfn);
    return netf + ncfn;
  }
  static long setups(void* mem) {
    long n = 0;
    ARKStepGetNumLinSolvSetups(mem, &n);
    return n;
  }
  static void destroy(void** mem) { ARKStepFree(mem); }
};

}  // namespace

std::unique_ptr<Stepper> make_arkode_stepper(ClosedLoop& sys, const StepperOptions& opt) {
  return std::make_unique<SundialsOdeStepper<Arkode>>(sys, opt);
}

}  // namespace slipbench::peers
