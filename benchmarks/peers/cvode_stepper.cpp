// CVODE (SUNDIALS 6.4) as a work-precision peer: variable-order BDF (1–5)
// on the ODE form ẏ = E⁻¹ f, Newton with the dense LU and the closed loop's
// exact Jacobian (peers.hpp has the contract). CVODE's defaults otherwise
// (Jacobian and Newton-matrix reuse, no stability-limit detection), except
// the Newton tolerance, which IdaStepper tightens for the same reason
// (src/sim/ida_stepper.cpp): with CVODE's 0.1 of the local error test, the
// Newton error in the stiff slip μ (ε = 1e-6) polluted the error estimate,
// and the paper-rhombus lap at rtol 1e-5 failed with seven error-test
// failures in a row at the first fillet (t = 23.7 s); at 0.033 it runs.
#include <cvode/cvode.h>
#include <cvode/cvode_ls.h>

#include <cmath>
#include <limits>

#include "peers/sundials_ode_stepper.hpp"
#include "slipbench/sim/rosenbrock.hpp"

namespace slipbench::peers {

namespace {

struct Cvode {
  static constexpr const char* kName = "cvode";
  static void* create(SUNContext ctx, CVRhsFn f, double t, N_Vector y) {
    void* mem = CVodeCreate(CV_BDF, ctx);
    if (mem && CVodeInit(mem, f, t, y) < 0) CVodeFree(&mem);
    return mem;
  }
  static int set_err_handler(void* mem, CVErrHandlerFn fn) {
    return CVodeSetErrHandlerFn(mem, fn, nullptr);
  }
  static void configure(void* mem, const StepperOptions& o, SUNLinearSolver LS, SUNMatrix A,
                        CVLsJacFn jac, void* user, void (*check)(int, const char*)) {
    check(CVodeSetUserData(mem, user), "CVodeSetUserData");
    check(CVodeSStolerances(mem, o.rtol, o.atol), "CVodeSStolerances");
    check(CVodeSetLinearSolver(mem, LS, A), "CVodeSetLinearSolver");
    check(CVodeSetJacFn(mem, jac), "CVodeSetJacFn");
    if (std::isfinite(o.h_max) && o.h_max > 0)
      check(CVodeSetMaxStep(mem, o.h_max), "CVodeSetMaxStep");
    // One call is one step (CV_ONE_STEP); the step limit is the wrapper's.
    check(CVodeSetMaxNumSteps(mem, std::numeric_limits<long>::max()), "CVodeSetMaxNumSteps");
    check(CVodeSetMinStep(mem, Rosenbrock<ClosedLoop::N>::Options().h_min), "CVodeSetMinStep");
    check(CVodeSetNonlinConvCoef(mem, 0.033), "CVodeSetNonlinConvCoef");  // see the top
  }
  static int reinit(void* mem, CVRhsFn, double t, N_Vector y) { return CVodeReInit(mem, t, y); }
  static int set_stop_time(void* mem, double t) { return CVodeSetStopTime(mem, t); }
  static int one_step(void* mem, double tout, N_Vector y, double* tret) {
    return CVode(mem, tout, y, tret, CV_ONE_STEP);
  }
  static int get_dky(void* mem, double t, N_Vector out) { return CVodeGetDky(mem, t, 0, out); }
  static double last_step(void* mem) {
    double h = 0;
    CVodeGetLastStep(mem, &h);
    return h;
  }
  static long rejected(void* mem) {
    long netf = 0, ncfn = 0;
    CVodeGetNumErrTestFails(mem, &netf);
    CVodeGetNumStepSolveFails(mem, &ncfn);  // steps abandoned because Newton failed
    return netf + ncfn;
  }
  static long setups(void* mem) {
    long n = 0;
    CVodeGetNumLinSolvSetups(mem, &n);
    return n;
  }
  static void destroy(void** mem) { CVodeFree(mem); }
};

}  // namespace

std::unique_ptr<Stepper> make_cvode_stepper(ClosedLoop& sys, const StepperOptions& opt) {
  return std::make_unique<SundialsOdeStepper<Cvode>>(sys, opt);
}

}  // namespace slipbench::peers
