// The SUNDIALS IDA stepper (sim.integrator = sundials): variable-order BDF on
// the residual F(t, y, ẏ) = E∘ẏ − f(y) of the closed loop, the independent
// cross-check of RosenbrockStepper.
//
// Contract (stepper.hpp), mirrored from RosenbrockStepper:
//  * It shares only the residual with the default integrator: f comes from
//    ClosedLoop::rhs, the Newton matrix ∂F/∂y + c_j ∂F/∂ẏ is IDA's own
//    difference-quotient Jacobian (never ClosedLoop::jacobian), factored by the
//    SUNDIALS dense LU.
//  * restart(t, y) (re)initializes IDA at (t, y) with ẏ_i = f_i(y)/E_i on
//    differential rows and 0 on algebraic ones (E_i = 0, ε = 0); the caller
//    guarantees y is consistent. IDAReInit also forgets the step-size and
//    order history, as the Rosenbrock restart does.
//  * step(t_limit) takes one IDA step (IDA_ONE_STEP) with the stop time
//    t_limit, so t1() never passes it and equals it exactly when reached.
//    dense(t) is IDA's interpolant on the last step [t1 − h_last, t1] (t
//    outside is clamped into it).
//  * Failures: kStepLimit once opt.max_steps accepted steps (summed over
//    restarts) are used up (Rosenbrock counts rejected attempts too; IDA
//    retries inside one IDASolve, out of our reach); kNonFinite if the
//    solution or the residual stayed non-finite; every other IDA failure
//    (error-test or convergence failures, too much accuracy, an illegal
//    t_limit ≤ t1) is kStepTooSmall. IDA's messages are suppressed: the
//    status is the report.
//  * The step size has Rosenbrock's floor h_min (1e-14 s, IDASetMinStep): a
//    step that would need less fails. Without it IDA creeps on at 1e-15 s
//    steps toward a singularity (cos α → 0) or into a region where the
//    residual is non-finite, and burns all of sim.max_steps there
//    (tests/sim/fault_test.cpp).
//  * stats() sums IDA's counters over restarts: rejected = error-test
//    failures + nonlinear-solver step failures, rhs_evals = residual
//    evaluations outside the Jacobian (plus one per restart for ẏ),
//    decompositions = linear-solver setups (each one evaluates and factors J).
//
// Not thread-safe; one per run (like ClosedLoop). An exception thrown by the
// system inside the residual is caught there (it must not cross IDA's C
// frames) and rethrown from step().
#include <ida/ida.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "slipbench/sim/stepper.hpp"

namespace slipbench {

namespace {

static_assert(std::is_same_v<sunrealtype, double>, "SUNDIALS must be built in double precision");

constexpr int kN = ClosedLoop::N;

// IDA reports failures through its return flags; the messages would only
// spam stderr in a Monte Carlo run.
void silent_error_handler(int, const char*, const char*, char*, void*) {}

void copy_in(const State& v, N_Vector nv) {
  double* p = N_VGetArrayPointer(nv);
  for (int i = 0; i < kN; ++i) p[i] = v[i];
}

void copy_out(N_Vector nv, State& v) {
  const double* p = N_VGetArrayPointer(nv);
  for (int i = 0; i < kN; ++i) v[i] = p[i];
}

class IdaStepper final : public Stepper {
 public:
  IdaStepper(ClosedLoop& sys, const StepperOptions& opt) : sys_(sys), opt_(opt), mass_(sys.mass()) {
    try {
      create();
    } catch (...) {
      release();  // the destructor does not run for a throwing constructor
      throw;
    }
  }

  ~IdaStepper() override { release(); }

  IdaStepper(const IdaStepper&) = delete;
  IdaStepper& operator=(const IdaStepper&) = delete;

  void restart(double t, const State& y) override {
    State f;
    sys_.rhs(t, y, f);
    ++base_.rhs_evals;  // as Rosenbrock's initial_step counts its f(y0)
    State yp;
    for (int i = 0; i < kN; ++i) yp[i] = mass_[i] != 0.0 ? f[i] / mass_[i] : 0.0;
    copy_in(y, yy_);
    copy_in(yp, yp_);
    if (!initialized_) {
      check(IDAInit(mem_, residual, t, yy_, yp_), "IDAInit");
      initialized_ = true;  // before configure(): a second IDAInit would leak
      configure();
    } else {
      // IDAReInit zeroes IDA's counters: bank them first.
      base_ = add(base_, live_stats());
      check(IDAReInit(mem_, t, yy_, yp_), "IDAReInit");
    }
    // The linear solver's counters are only zeroed by the setup inside the
    // next IDASolve; until then they still hold the banked values.
    ls_counters_stale_ = true;
    has_step_ = false;
    t1_ = t;
    y1_ = y;
  }

  StepStatus step(double t_limit) override {
    if (!initialized_) return StepStatus::kStepTooSmall;
    if (live_stats().steps + base_.steps >= opt_.max_steps) return StepStatus::kStepLimit;
    // An infinite limit must still replace the previous stop time.
    const double tstop = std::isfinite(t_limit) ? t_limit : std::numeric_limits<double>::max();
    // IDA rejects a stop time at or behind t1 as illegal input; Rosenbrock
    // reports the zero-length step as too small.
    if (!(tstop > t1_)) return StepStatus::kStepTooSmall;
    if (IDASetStopTime(mem_, tstop) != IDA_SUCCESS) return StepStatus::kStepTooSmall;
    last_res_nonfinite_ = false;
    double tret = t1_;
    const int flag = IDASolve(mem_, tstop, &tret, yy_, yp_, IDA_ONE_STEP);
    ls_counters_stale_ = false;
    if (pending_) {
      // The residual caught an exception; IDA has already unwound.
      std::exception_ptr e = pending_;
      pending_ = nullptr;
      std::rethrow_exception(e);
    }
    if (flag < 0) {
      // IDA_REP_RES_ERR: the residual stayed NaN however small the step.
      if (flag == IDA_REP_RES_ERR || last_res_nonfinite_) return StepStatus::kNonFinite;
      return StepStatus::kStepTooSmall;
    }
    State y;
    copy_out(yy_, y);
    if (!y.allFinite()) return StepStatus::kNonFinite;
    double hlast = 0;
    IDAGetLastStep(mem_, &hlast);
    t1_ = tret;
    y1_ = y;
    h_last_ = hlast;
    has_step_ = true;
    return StepStatus::kAccepted;
  }

  double t1() const override { return t1_; }
  const State& y1() const override { return y1_; }

  void dense(double t, State& out) const override {
    if (!has_step_) {  // no step since the restart: only the restart point is known
      out = y1_;
      return;
    }
    // IDAGetDky rejects t outside the last step (beyond a roundoff fuzz).
    const double tc = std::clamp(t, t1_ - h_last_, t1_);
    if (IDAGetDky(mem_, tc, 0, tmp_) != IDA_SUCCESS) {
      out.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    copy_out(tmp_, out);
  }

  IntegratorStats stats() const override { return add(base_, live_stats()); }
  std::string name() const override { return "sundials"; }

 private:
  [[noreturn]] static void fail(const char* what) {
    throw IntegratorError(std::string("IDA stepper: ") + what + " failed");
  }
  static void check(int flag, const char* what) {
    if (flag < 0) fail(what);
  }

  void create() {
    if (SUNContext_Create(nullptr, &ctx_) != 0) fail("SUNContext_Create");
    mem_ = IDACreate(ctx_);
    if (!mem_) fail("IDACreate");
    // Before anything else, so that setup errors are silent too.
    check(IDASetErrHandlerFn(mem_, silent_error_handler, nullptr), "IDASetErrHandlerFn");
    for (N_Vector* v : {&yy_, &yp_, &id_, &tmp_}) {
      *v = N_VNew_Serial(kN, ctx_);
      if (!*v) fail("N_VNew_Serial");
    }
    A_ = SUNDenseMatrix(kN, kN, ctx_);
    if (!A_) fail("SUNDenseMatrix");
    LS_ = SUNLinSol_Dense(yy_, A_, ctx_);
    if (!LS_) fail("SUNLinSol_Dense");
  }

  void configure() {
    check(IDASetUserData(mem_, this), "IDASetUserData");
    check(IDASStolerances(mem_, opt_.rtol, opt_.atol), "IDASStolerances");
    double* id = N_VGetArrayPointer(id_);
    for (int i = 0; i < kN; ++i) id[i] = mass_[i] != 0.0 ? 1.0 : 0.0;
    check(IDASetId(mem_, id_), "IDASetId");
    // sim.error_test = differential (docs/MODEL.md 6a.3). Not IDA's default,
    // nor ours for IDA: its documentation discourages it for index-1
    // systems, and on the rhombus lap at ε = 0 its error stops following
    // rtol (benchmarks/README.md).
    if (!opt_.test_algebraic) check(IDASetSuppressAlg(mem_, SUNTRUE), "IDASetSuppressAlg");
    // No IDASetJacFn: IDA's difference-quotient Jacobian, independent of
    // ClosedLoop::jacobian.
    check(IDASetLinearSolver(mem_, LS_, A_), "IDASetLinearSolver");
    if (std::isfinite(opt_.h_max) && opt_.h_max > 0)
      check(IDASetMaxStep(mem_, opt_.h_max), "IDASetMaxStep");
    // One IDASolve takes one step (IDA_ONE_STEP); the step limit is ours,
    // counted over restarts, so IDA's per-call limit must never bite.
    check(IDASetMaxNumSteps(mem_, std::numeric_limits<long>::max()), "IDASetMaxNumSteps");
    // Newton to 0.033 of the local error tolerance instead of IDA's 0.33:
    // with the looser default, Newton error in the stiff (ε small) or
    // algebraic (ε = 0) slip μ polluted the error estimate and locked IDA at
    // order 1 with one rejection per step (circle, 80 s, rtol 1e-10, ε = 1e-6
    // or 0: 1.8e5 steps instead of 1.1e3, μ off in the 4th digit).
    check(IDASetNonlinConvCoef(mem_, 0.033), "IDASetNonlinConvCoef");
    check(IDASetMinStep(mem_, Rosenbrock<kN>::Options().h_min), "IDASetMinStep");
  }

  static int residual(sunrealtype t, N_Vector yy, N_Vector yp, N_Vector rr, void* user_data) {
    auto* self = static_cast<IdaStepper*>(user_data);
    try {
      State y, f;
      copy_out(yy, y);
      self->sys_.rhs(t, y, f);
      const double* ypv = N_VGetArrayPointer(yp);
      double* r = N_VGetArrayPointer(rr);
      bool finite = true;
      for (int i = 0; i < kN; ++i) {
        // Algebraic rows (E_i = 0) ignore ẏ_i, which IDA leaves arbitrary.
        const double eyp = self->mass_[i] != 0.0 ? self->mass_[i] * ypv[i] : 0.0;
        r[i] = eyp - f[i];
        finite = finite && std::isfinite(r[i]);
      }
      self->last_res_nonfinite_ = !finite;
      // Recoverable: IDA retries with a smaller step (or reports
      // IDA_REP_RES_ERR), as Rosenbrock shrinks h on a non-finite stage.
      return finite ? 0 : 1;
    } catch (...) {
      self->pending_ = std::current_exception();
      return -1;  // unrecoverable: IDASolve returns IDA_RES_FAIL at once
    }
  }

  /// IDA's counters since the last (Re)Init.
  IntegratorStats live_stats() const {
    IntegratorStats s;
    if (!initialized_) return s;
    long v = 0;
    IDAGetNumSteps(mem_, &v);
    s.steps = v;
    IDAGetNumErrTestFails(mem_, &v);
    s.rejected = v;
    // Step attempts abandoned because Newton failed (IDA's ncfn; in 6.4
    // IDAGetNumNonlinSolvConvFails counts the solver's own failures instead).
    IDAGetNumStepSolveFails(mem_, &v);
    s.rejected += v;
    IDAGetNumResEvals(mem_, &v);
    s.rhs_evals = v;
    IDAGetNumLinSolvSetups(mem_, &v);
    s.decompositions = v;
    if (!ls_counters_stale_) {
      IDAGetNumJacEvals(mem_, &v);
      s.jac_evals = v;
    }
    return s;
  }

  static IntegratorStats add(const IntegratorStats& a, const IntegratorStats& b) {
    IntegratorStats s;
    s.steps = a.steps + b.steps;
    s.rejected = a.rejected + b.rejected;
    s.rhs_evals = a.rhs_evals + b.rhs_evals;
    s.jac_evals = a.jac_evals + b.jac_evals;
    s.decompositions = a.decompositions + b.decompositions;
    return s;
  }

  void release() {
    // IDA first: it refers to the linear solver, matrix and context.
    if (mem_) IDAFree(&mem_);
    if (LS_) SUNLinSolFree(LS_);
    if (A_) SUNMatDestroy(A_);
    for (N_Vector* v : {&yy_, &yp_, &id_, &tmp_}) {
      if (*v) N_VDestroy(*v);
      *v = nullptr;
    }
    if (ctx_) SUNContext_Free(&ctx_);
    LS_ = nullptr;
    A_ = nullptr;
    mem_ = nullptr;
    ctx_ = nullptr;
  }

  ClosedLoop& sys_;
  StepperOptions opt_;
  State mass_;  // diagonal of E; fixed for the life of the plant

  SUNContext ctx_ = nullptr;
  void* mem_ = nullptr;
  N_Vector yy_ = nullptr, yp_ = nullptr, id_ = nullptr;
  N_Vector tmp_ = nullptr;  // dense() output; written through in a const method
  SUNMatrix A_ = nullptr;
  SUNLinearSolver LS_ = nullptr;

  bool initialized_ = false;        // IDAInit done
  bool ls_counters_stale_ = false;  // see restart()
  bool has_step_ = false;           // a step accepted since the last restart
  bool last_res_nonfinite_ = false;
  std::exception_ptr pending_;

  IntegratorStats base_;  // counters banked at restarts
  double t1_ = 0, h_last_ = 0;
  State y1_ = State::Zero();
};

}  // namespace

std::unique_ptr<Stepper> make_ida_stepper(ClosedLoop& sys, const StepperOptions& opt) {
  return std::make_unique<IdaStepper>(sys, opt);
}

}  // namespace slipbench
