// The run driver's internals (the public part is
// include/slipbench/sim/simulation.hpp), shared by its files, one concern
// each:
//   simulation.cpp  simulate: the model and path, the initial state, the
//                   continuous loop with its events (docs/MODEL.md 6a, 5b)
//                   and the integrator's monitors;
//   sampled.cpp     the loop under sampled-data control (docs/MODEL.md 6c)
//                   and its view of an output sample;
//   record.cpp      the running metrics over the output grid and the
//                   record assembled from them.
// In namespace sim_detail so that these short names (Metrics, Verdict) cannot
// collide with the rest of the library now that they are no longer private
// to one file.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <string>

#include "slipbench/model/controller.hpp"
#include "slipbench/model/path.hpp"
#include "slipbench/model/plant.hpp"
#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/sim/stepper.hpp"
#include "slipbench/study/scenario.hpp"

namespace slipbench::sim_detail {

/// This thread's CPU time [s] (simulation.cpp).
double thread_cpu_seconds();
/// A monotonic wall clock [s] (simulation.cpp): read without a system call,
/// where thread_cpu_seconds makes one (about 1 µs on a virtual machine).
double wall_seconds();

/// The driver's tuning (simulation.hpp says what each value does).
inline constexpr DriverTuning kTune{};

/// sim.error_test resolved (docs/MODEL.md 6a.3): whether the step-size
/// control tests the algebraic rows at ε = 0. `auto` leaves them out for
/// our one-step methods and keeps them for IDA, the cross-check.
inline bool tests_algebraic_rows(const Scenario& sc) {
  switch (sc.sim.error_test) {
    case ErrorTest::kAll:
      return true;
    case ErrorTest::kDifferential:
      return false;
    case ErrorTest::kAuto:
      break;
  }
  return sc.sim.integrator == Integrator::kSundials;
}

/// The monitors' verdict at an accepted point: the run's outcome if it
/// ends there.
struct Verdict {
  Outcome outcome = Outcome::kOk;
  std::string message;
  bool ends() const { return outcome != Outcome::kOk; }
};

/// The outcome of a failed step (a monitor of the integrator): a failure at
/// one of the law's singularities (docs/MODEL.md 5: cos α → 0, c = 1 − κd → 0,
/// |d| → R) is reported as such, not as a numerical one (simulation.cpp).
Verdict failed_step(StepStatus st, const ClosedLoop& sys, const Stepper& stepper,
                    const ControllerParams& cp, double t);

/// The monitors both driver loops run after every accepted step (DriverTuning):
///  * sim.max_cpu_seconds: checked every 32 accepted steps. A thread's CPU
///    time grows no faster than the wall clock, so the CPU clock (a system
///    call, a tenth of a Rosenbrock step but three exact hold steps,
///    rigid_hold.hpp) is read only once the wall time since its last read
///    could have spent the budget left; the monotonic clock gates it at
///    about 30 ns;
///  * stall: a run whose integrator advances by less than stall_progress ·
///    t_end in stall_window step attempts (accepted + rejected) has stopped
///    progressing: an exact-Jacobian Rosenbrock method approaching a
///    singularity of the law (|d| → R, cos α → 0), where the Jacobian grows
///    without bound, keeps its steps stable only at h ~ 1/‖J‖ and would
///    grind on to sim.max_steps. It is classified like a step-size
///    underflow (failed_step). Counted in attempts, so reproducible.
class StepMonitors {
 public:
  StepMonitors(double cpu0, double max_cpu, double t_end)
      : cpu0_(cpu0),
        max_cpu_(max_cpu),
        t_end_(t_end),
        // Both clocks read now, the wall clock first (the gate then errs
        // early, never late), so that the CPU spent since cpu0 (the run's
        // set-up) is in cpu_read_, not hidden from the gate.
        wall_read_(wall_seconds()),
        cpu_read_(thread_cpu_seconds()) {}
  /// Before a step: true once the CPU budget is spent.
  bool out_of_time() {
    if ((++cpu_checks_ & 31) != 0) return false;
    const double wall = wall_seconds();
    if (wall - wall_read_ < max_cpu_ - (cpu_read_ - cpu0_)) return false;
    wall_read_ = wall;  // read before the CPU clock, as in the constructor
    cpu_read_ = thread_cpu_seconds();
    return cpu_read_ - cpu0_ > max_cpu_;
  }
  /// After an accepted step: true if the run has stalled.
  bool stalled(const Stepper& st) {
    const IntegratorStats is = st.stats();
    if (is.steps + is.rejected - mark_ < kTune.stall_window) return false;
    if (st.t1() - t_ < kTune.stall_progress * t_end_) return true;
    mark_ = is.steps + is.rejected;
    t_ = st.t1();
    return false;
  }

 private:
  double cpu0_, max_cpu_, t_end_;
  double wall_read_, cpu_read_;  // the wall clock just before the CPU clock's last read, and it
  long cpu_checks_ = 0, mark_ = 0;
  double t_ = 0.0;
};

/// The first time in (lo, hi] at which holds(t, y) is true, y on the
/// stepper's dense output, by bisection down to a bracket of
/// event_rel_width · max(1, t) (DriverTuning); hi if none is found before.
template <class Holds>
double first_time(const Stepper& st, double lo, double hi, const Holds& holds) {
  State ym;
  for (int it = 0;
       it < kTune.event_bisections && hi - lo > kTune.event_rel_width * std::max(1.0, hi); ++it) {
    const double mid = 0.5 * (lo + hi);
    st.dense(mid, ym);
    if (holds(mid, ym))
      hi = mid;
    else
      lo = mid;
  }
  return hi;
}

/// Path::project over one window with its last call remembered. project is
/// a pure function of (x, y, s_prev, branch_prev, window), so a call whose
/// arguments equal the last call's bit for bit returns the remembered
/// Projection, which is bit for bit what project would compute again: the
/// memo changes no result, only the work. Under noise-free sampled-data
/// control with one step per hold interval (the rigid hold's exact flow,
/// sim.rigid_hold = exact) it hits at every sample but the first: the tube
/// monitor has just projected the sample's pose from the warm start the
/// controller's projection has too (both are the last sample's foot), so
/// the command does not project it a second time (issue 26, cheap
/// restarts; 18500 hits in the 18501 samples of the benchmark's 100 Hz
/// lap, also on a spline). Where an interval takes several steps (ε > 0,
/// sim.rigid_hold = integrate) the monitor's warm start is the interval's
/// previous step's, and it rarely hits (108 of 18501 at ε = 1e-3).
class LastProjection {
 public:
  LastProjection(const Path& path, double window) : path_(path), window_(window) {}
  Projection operator()(double x, double y, double s_prev, int branch_prev) {
    if (!(valid_ && same(x, x_) && same(y, y_) && same(s_prev, s_) && branch_prev == b_)) {
      p_ = path_.project(x, y, s_prev, branch_prev, window_);
      x_ = x;
      y_ = y;
      s_ = s_prev;
      b_ = branch_prev;
      valid_ = true;
    }
    return p_;
  }

 private:
  // Bitwise: −0.0 and +0.0 are different arguments (and a NaN the same one).
  static bool same(double a, double b) {
    return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
  }
  const Path& path_;
  double window_;
  bool valid_ = false;
  double x_ = 0, y_ = 0, s_ = 0;
  int b_ = 0;
  Projection p_;
};

/// Running metrics over the output grid (record.cpp).
class Metrics {
 public:
  Metrics(const Scenario& sc, const Plant& plant, const Path& path, double t_end);
  /// One output sample: the true state y, the controller's view `c` of it
  /// (its u1, u2 and saturation as applied), and the controller's last pose
  /// measurement (nullptr: the true pose, continuous control).
  void add(double t, const State& y, const ControlOutput& c, Trajectory* traj,
           const double* meas = nullptr);
  /// The metrics' fields of the record (docs/MODEL.md 8).
  void finish(RunRecord& r) const;

 private:
  /// The sample's trajectory row (docs/INTERFACE.md 5, the trajectory file).
  void add_row(double t, const State& y, const ControlOutput& c, Trajectory& traj,
               const double* meas) const;

  const Scenario& sc_;
  const Plant& plant_;
  double t_end_, t_ult_, s_corner_;
  double c0_ = 0, rho_delta_ = 0, V0_ = 0;
  long n_ = 0, n_ult_ = 0, n_sat_ = 0;
  double d_max_ = 0, env_ratio_ = 0, e_ult_ = 0, d_ult_ = 0, alpha_ult_ = 0, speed_ult_ = 0;
  double corner_ = -1, slip_lat_ = 0, slip_ = 0, u_max_ = 0;
  bool saturating_ = false, has_peak_ = false;
  double peak_[3] = {INFINITY, INFINITY, INFINITY};
  double friction_use_ = 0;
  long n_beyond_ = 0;
};

/// The run's end (record.cpp): the verdict at time t, the metrics, the
/// integrator's counts and the CPU time since cpu0.
void finish_record(RunRecord& rec, const Verdict& verdict, double t, const Metrics& metrics,
                   const Stepper& stepper, const ClosedLoop& sys, Integrator integrator,
                   double cpu0);

/// Sampled-data control's view of an output sample (docs/MODEL.md 6c): the
/// metrics are of the true state, projected afresh at each sample (warm
/// started at the last one: no state event steers the true projection
/// between control samples), saturation included (the commands vn_c, ω_c
/// shown are the true state's); u1, u2 are the torque applied, and the
/// pose columns the controller's last measurement.
class SampledView {
 public:
  SampledView(const Path& path, const Controller& ctl, double window, const Projection& p0)
      : path_(path), ctl_(ctl), window_(window), branch_(p0.branch), s_(p0.s) {}
  ControlOutput control(double t, const State& y);  // sampled.cpp
  /// The torque the plant receives from now on.
  void apply(const Vec2& u) { u_ = u; }
  void measured(const State& ym) {
    meas_[0] = ym[kX1];
    meas_[1] = ym[kX2];
    meas_[2] = ym[kTheta];
  }
  const double* meas() const { return meas_; }

 private:
  const Path& path_;
  const Controller& ctl_;
  double window_;
  int branch_;
  double s_;
  Vec2 u_ = Vec2::Zero();
  double meas_[3] = {0, 0, 0};
};

/// Samples the output grid t_k = k·output_dt into the metrics (and the
/// trajectory) as the run commits time.
class OutputGrid {
 public:
  OutputGrid(double dt, double t_end, ClosedLoop& sys, Metrics& metrics, Trajectory* traj,
             SampledView* view = nullptr)
      : dt_(dt),
        t_end_(t_end),
        k_last_(static_cast<long>(std::floor(t_end / dt + 1e-9))),
        sys_(sys),
        metrics_(metrics),
        traj_(traj),
        view_(view) {}
  /// The grid points within `tol` of t (not yet recorded), as the state y
  /// at t: a control sample's time t = k/f and a grid time j·output_dt that
  /// are equal in exact arithmetic differ by rounding (3·0.05 ≠ 3/20).
  void sample_near(double t, double tol, const State& y) {
    while (k_next_ <= k_last_) {
      const double tk = std::min(k_next_ * dt_, t_end_);
      if (tk > t + tol) break;
      add(tk, y);
      ++k_next_;
    }
  }
  /// From now on each sample's μ is μ̄(y, u) for the sample's torque u, not
  /// the integrated μ: at ε = 0 with the algebraic rows out of the error
  /// test (sim.error_test, docs/MODEL.md 6a.3) the integrated μ is not
  /// error-controlled (on the rhombus lap at rtol 1e-6: 1e-3 relative off),
  /// while μ̄ at the sample's pose and speeds is the DAE's own value there.
  void settle_slip(const Plant& plant) { settle_ = &plant; }
  /// The grid points t_k ≤ t_hi (< t_hi unless inclusive), interpolated on
  /// the stepper's last step (the point y_end itself at t_hi).
  void sample_until(double t_hi, const Stepper* st, const State& y_end, bool inclusive) {
    while (k_next_ <= k_last_) {
      const double tk = std::min(k_next_ * dt_, t_end_);
      if (tk > t_hi || (!inclusive && tk == t_hi)) break;
      State yk;
      if (st)
        st->dense(tk, yk);
      else
        yk = y_end;
      if (tk == t_hi) yk = y_end;
      add(tk, yk);
      ++k_next_;
    }
  }

 private:
  void add(double tk, const State& y) {
    const ControlOutput c = view_ ? view_->control(tk, y) : sys_.control(tk, y);
    const double* meas = view_ ? view_->meas() : nullptr;  // after control(): its sample's
    if (!settle_) {
      metrics_.add(tk, y, c, traj_, meas);
      return;
    }
    State z = y;
    z.segment<3>(kMu1) = settle_->quasi_steady_slip(y, Vec2(c.u1, c.u2));
    metrics_.add(tk, z, c, traj_, meas);
  }

  double dt_, t_end_;
  long k_last_, k_next_ = 0;
  ClosedLoop& sys_;
  Metrics& metrics_;
  Trajectory* traj_;
  SampledView* view_;
  const Plant* settle_ = nullptr;  ///< settle_slip
};

/// The closed loop under sampled-data control (docs/MODEL.md 6c), from (0, y)
/// to t_end (sampled.cpp). Leaves t at the time reached; returns the verdict.
Verdict run_sampled(const Scenario& sc, const Path& path, const Plant& plant,
                    const Controller& controller, ClosedLoop& sys, Stepper& stepper,
                    OutputGrid& grid, SampledView& view, double t_end, double cpu0, State y,
                    double& t, RunRecord& rec);

}  // namespace slipbench::sim_detail
