// The part the CVODE and ARKODE steppers share (peers.hpp states their
// contract): SUNDIALS' context, vectors, dense matrix and LU, the ODE form's
// callbacks, one step with a stop time, dense output, counters summed over
// restarts. Modelled on src/sim/ida_stepper.cpp. `Lib` supplies the package's
// calls as static functions (cvode_stepper.cpp, arkode_stepper.cpp):
//   kName; create(ctx, rhs, t, y) (the package's memory, initialized at
//   (t, y); null on failure); set_err_handler(mem, fn);
//   configure(mem, opt, LS, A, jac, user, check); reinit(mem, rhs, t, y);
//   set_stop_time(mem, t); one_step(mem, tout, y, &tret);
//   get_dky(mem, t, out); last_step(mem); rejected(mem); setups(mem);
//   destroy(&mem).
// Internal to benchmarks/peers.
#pragma once

#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <string>
#include <type_traits>

#include "peers/peers.hpp"

namespace slipbench::peers {

static_assert(std::is_same_v<sunrealtype, double>, "SUNDIALS must be built in double precision");

/// The messages would only spam stderr; the status is the report.
inline void silent_sundials_errors(int, const char*, const char*, char*, void*) {}

template <class Lib>
class SundialsOdeStepper final : public Stepper {
 public:
  static constexpr int kN = ClosedLoop::N;

  SundialsOdeStepper(ClosedLoop& sys, const StepperOptions& opt)
      : ode_(sys, Lib::kName), opt_(opt) {
    try {
      create();
    } catch (...) {
      release();  // the destructor does not run for a throwing constructor
      throw;
    }
  }
  ~SundialsOdeStepper() override { release(); }
  SundialsOdeStepper(const SundialsOdeStepper&) = delete;
  SundialsOdeStepper& operator=(const SundialsOdeStepper&) = delete;

  void restart(double t, const State& y) override {
    copy_in(y, yy_);
    if (!initialized_) {
      // Made here: ARKStepCreate needs the initial value.
      mem_ = Lib::create(ctx_, rhs_cb, t, yy_);
      if (!mem_) fail("Create");
      initialized_ = true;
      check(Lib::set_err_handler(mem_, silent_sundials_errors), "SetErrHandlerFn");
      Lib::configure(mem_, opt_, LS_, A_, jac_cb, this, check);
    } else {
      // The ReInits zero the package's counters: bank what the last
      // interval added (by difference, so a reinit that kept them would
      // count right too).
      bank_counters();
      check(Lib::reinit(mem_, rhs_cb, t, yy_), "ReInit");
    }
    mark_ = live();
    has_step_ = false;
    t1_ = t;
    y1_ = y;
  }

  StepStatus step(double t_limit) override {
    if (!initialized_) return StepStatus::kStepTooSmall;
    if (steps_ >= opt_.max_steps) return StepStatus::kStepLimit;
    const double tstop = std::isfinite(t_limit) ? t_limit : std::numeric_limits<double>::max();
    if (!(tstop > t1_)) return StepStatus::kStepTooSmall;  // as IdaStepper
    if (Lib::set_stop_time(mem_, tstop) < 0) return StepStatus::kStepTooSmall;
    last_rhs_nonfinite_ = false;
    double tret = t1_;
    const int flag = Lib::one_step(mem_, tstop, yy_, &tret);
    if (pending_) {
      // A callback caught an exception; the package has already unwound.
      std::exception_ptr e = pending_;
      pending_ = nullptr;
      std::rethrow_exception(e);
    }
    if (flag < 0) return last_rhs_nonfinite_ ? StepStatus::kNonFinite : StepStatus::kStepTooSmall;
    State y;
    copy_out(yy_, y);
    if (!y.allFinite()) return StepStatus::kNonFinite;
    ++steps_;
    h_last_ = Lib::last_step(mem_);
    t1_ = tret;
    y1_ = y;
    has_step_ = true;
    return StepStatus::kAccepted;
  }

  double t1() const override { return t1_; }
  const State& y1() const override { return y1_; }

  void dense(double t, State& out) const override {
    if (!has_step_) {
      out = y1_;
      return;
    }
    // GetDky refuses t outside the last step (beyond a roundoff fuzz).
    const double tc = std::clamp(t, t1_ - h_last_, t1_);
    if (Lib::get_dky(mem_, tc, tmp_) < 0) {
      out.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    copy_out(tmp_, out);
  }

  IntegratorStats stats() const override {
    IntegratorStats s;
    s.steps = steps_;
    s.rhs_evals = ode_.rhs_evals();
    s.jac_evals = ode_.jac_evals();
    const Counters c = live();
    s.rejected = banked_.rejected + c.rejected - mark_.rejected;
    s.decompositions = banked_.setups + c.setups - mark_.setups;
    return s;
  }
  std::string name() const override { return Lib::kName; }

 private:
  struct Counters {
    long rejected = 0, setups = 0;
  };

  [[noreturn]] static void fail(const char* what) {
    std::string msg(Lib::kName);
    msg.append(" stepper: ").append(what).append(" failed");
    throw IntegratorError(msg);
  }
  static void check(int flag, const char* what) {
    if (flag < 0) fail(what);
  }
  static void copy_in(const State& v, N_Vector nv) {
    double* p = N_VGetArrayPointer(nv);
    for (int i = 0; i < kN; ++i) p[i] = v[i];
  }
  static void copy_out(N_Vector nv, State& v) {
    const double* p = N_VGetArrayPointer(nv);
    for (int i = 0; i < kN; ++i) v[i] = p[i];
  }

  void create() {
    if (SUNContext_Create(nullptr, &ctx_) != 0) fail("SUNContext_Create");
    for (N_Vector* v : {&yy_, &tmp_}) {
      *v = N_VNew_Serial(kN, ctx_);
      if (!*v) fail("N_VNew_Serial");
    }
    A_ = SUNDenseMatrix(kN, kN, ctx_);
    if (!A_) fail("SUNDenseMatrix");
    LS_ = SUNLinSol_Dense(yy_, A_, ctx_);
    if (!LS_) fail("SUNLinSol_Dense");
  }

  Counters live() const {
    Counters c;
    if (initialized_) {
      c.rejected = Lib::rejected(mem_);
      c.setups = Lib::setups(mem_);
    }
    return c;
  }
  void bank_counters() {
    const Counters c = live();
    banked_.rejected += c.rejected - mark_.rejected;
    banked_.setups += c.setups - mark_.setups;
  }

  // 1 (recoverable: the package retries with a smaller step) for a
  // non-finite g, as IdaStepper's residual; -1 (unrecoverable) for an
  // exception, which must not cross the package's C frames.
  static int rhs_cb(double t, N_Vector y, N_Vector ydot, void* user) {
    auto* self = static_cast<SundialsOdeStepper*>(user);
    try {
      copy_out(y, self->ys_);
      self->ode_.rhs(t, self->ys_, self->gs_);
      copy_in(self->gs_, ydot);
      const bool finite = self->gs_.allFinite();
      self->last_rhs_nonfinite_ = !finite;
      return finite ? 0 : 1;
    } catch (...) {
      self->pending_ = std::current_exception();
      return -1;
    }
  }

  static int jac_cb(double t, N_Vector y, N_Vector fy, SUNMatrix J, void* user, N_Vector, N_Vector,
                    N_Vector) {
    auto* self = static_cast<SundialsOdeStepper*>(user);
    try {
      copy_out(y, self->ys_);
      copy_out(fy, self->gs_);
      self->ode_.jacobian(t, self->ys_, self->gs_, self->J_);
      // Both column-major (Eigen's default, SUNDIALS' dense matrix).
      std::copy(self->J_.data(), self->J_.data() + kN * kN, SUNDenseMatrix_Data(J));
      return self->J_.allFinite() ? 0 : 1;
    } catch (...) {
      self->pending_ = std::current_exception();
      return -1;
    }
  }

  void release() {
    // The integrator first: it refers to the solver, matrix and context.
    if (mem_) Lib::destroy(&mem_);
    if (LS_) SUNLinSolFree(LS_);
    if (A_) SUNMatDestroy(A_);
    for (N_Vector* v : {&yy_, &tmp_}) {
      if (*v) N_VDestroy(*v);
      *v = nullptr;
    }
    if (ctx_) SUNContext_Free(&ctx_);
    mem_ = nullptr;
    LS_ = nullptr;
    A_ = nullptr;
    ctx_ = nullptr;
  }

  OdeForm ode_;
  StepperOptions opt_;

  SUNContext ctx_ = nullptr;
  void* mem_ = nullptr;
  N_Vector yy_ = nullptr;
  N_Vector tmp_ = nullptr;  // dense() output; written through in a const method
  SUNMatrix A_ = nullptr;
  SUNLinearSolver LS_ = nullptr;

  bool initialized_ = false;  // mem_ made and configured (first restart)
  bool has_step_ = false;     // a step accepted since the last restart
  bool last_rhs_nonfinite_ = false;
  std::exception_ptr pending_;

  long steps_ = 0;   // accepted, over restarts
  Counters banked_;  // the package's counters up to the last restart
  Counters mark_;    // their values just after it
  double t1_ = 0, h_last_ = 0;
  State y1_ = State::Zero();
  State ys_, gs_;      // the callbacks' scratch
  ClosedLoop::Mat J_;  // the Jacobian callback's scratch
};

}  // namespace slipbench::peers
