// The driver loop under sampled-data control (docs/MODEL.md 6c), apart from
// simulation.cpp's continuous one; simulation_internal.hpp lists the
// driver's files.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "sim/simulation_internal.hpp"
#include "slipbench/util/rng.hpp"

namespace slipbench::sim_detail {

ControlOutput SampledView::control(double t, const State& y) {
  const Projection p = path_.project(y[kX1], y[kX2], s_, branch_, window_);
  branch_ = p.branch;
  s_ = p.s;
  const int ref = ctl_.tracking_law().moving_reference() ? path_.branch_at(ctl_.ref_s(t)) : 0;
  ControlOutput c = ctl_.evaluate(y, EvalPoint{t, p.branch, p.s, ref}, nullptr, true);
  c.u1 = u_[0];
  c.u2 = u_[1];
  return c;
}

namespace {

/// The closed loop under sampled-data control (docs/MODEL.md 6c), from (0, y)
/// to t_end: at each sample t_k = k/f the controller measures the pose with
/// noise, computes u_k by (30)–(32) at the measurement, and the plant gets
/// u_(k−n) (u_0 while k < n) held until t_(k+1); every sample is a
/// scheduled restart of the integrator (the plant alone is smooth between
/// samples: no state events). The monitors are the continuous loop's.
class SampledLoop {
 public:
  SampledLoop(const Scenario& sc, const Path& path, const Plant& plant,
              const Controller& controller, ClosedLoop& sys, Stepper& stepper, OutputGrid& grid,
              SampledView& view, double t_end, double cpu0, const State& y)
      : sc_(sc),
        cp_(sc.controller),
        path_(path),
        plant_(plant),
        controller_(controller),
        sys_(sys),
        stepper_(stepper),
        grid_(grid),
        view_(view),
        t_end_(t_end),
        W_(sc.sim.projection_window),
        f_(cp_.rate),
        n_(cp_.delay),
        noisy_(sc.sensor.noisy()),
        moving_(controller.tracking_law().moving_reference()),
        // u_k at k mod (n + 1): u_(k−n) is the oldest entry (one allocation
        // per run).
        history_(static_cast<std::size_t>(n_) + 1, Vec2::Zero()),
        noise_(sc.sensor_seed),
        project_(path, W_),
        // Warm starts: the measured pose's projection (the controller's) and
        // the true state's (the tube monitor's).
        pm_(project_(y[kX1], y[kX2], sys.s_hint(), sys.branch())),
        mon_branch_(pm_.branch),
        mon_s_(pm_.s),
        vn_lim_(cp_.vn_limit()),
        om_lim_(cp_.omega_max),
        monitors_(cpu0, sc.sim.max_cpu_seconds, t_end) {}

  /// From (0, y) to t_end; leaves t at the time reached.
  Verdict run(State y, double& t, RunRecord& rec);

 private:
  /// The hold interval [t_k, t_next): its end, the rounding within which a
  /// grid time is that end, and whether the end is a sample (not t_end).
  struct Interval {
    double t_next, tol_next;
    bool ends_at_sample;
  };
  State measure(const State& y);
  Verdict command(long k, double tk, double tol, const State& y, const State& ym);
  Verdict hold(const Interval& iv, double& t, State& y);
  Verdict step(const Interval& iv, double& t, State& y);
  bool outside(const Projection& p) const {
    return std::abs(p.d) >= cp_.R || std::abs(p.d) >= sc_.sim.d_limit;
  }

  const Scenario& sc_;
  const ControllerParams& cp_;
  const Path& path_;
  const Plant& plant_;
  const Controller& controller_;
  ClosedLoop& sys_;
  Stepper& stepper_;
  OutputGrid& grid_;
  SampledView& view_;
  const double t_end_, W_, f_;
  const long n_;
  const bool noisy_, moving_;
  std::vector<Vec2> history_;
  Stream noise_;
  // The controller's and the tube monitor's projections (memoized: without
  // noise the command's is the monitor's last, LastProjection).
  LastProjection project_;
  Projection pm_;
  int mon_branch_;
  double mon_s_;
  const double vn_lim_, om_lim_;
  StepMonitors monitors_;
};

Verdict SampledLoop::run(State y, double& t, RunRecord& rec) {
  t = 0.0;
  for (long k = 0;; ++k) {
    const double tk = static_cast<double>(k) / f_;  // k/f, not accumulated (6c)
    // A grid time within this of t_k is t_k (rounding of j·output_dt).
    const double tol = 1e-12 * std::max(1.0, tk);
    const State ym = measure(y);
    view_.measured(ym);
    // The run ends at t_end: its last output, at a sample time, records the
    // measurement there and the torque before it.
    if (tk >= t_end_ - tol) {
      grid_.sample_near(tk, tol, y);
      break;
    }
    if (Verdict v = command(k, tk, tol, y, ym); v.ends()) return v;
    const Vec2& u = k < n_ ? history_[0] : history_[static_cast<std::size_t>((k - n_) % (n_ + 1))];
    // An output time equal to t_k records the left limit of u (the torque
    // applied before the sample; u_0 at t = 0) with the new measurement.
    if (k == 0) view_.apply(u);
    grid_.sample_near(tk, tol, y);
    // 3. u_(k−n) held on [t_k, t_(k+1)).
    view_.apply(u);
    sys_.hold_torque(u);
    sys_.set_branch(mon_branch_, mon_s_);
    ++rec.time_events;
    const double t_sample = static_cast<double>(k + 1) / f_;
    // The last interval may end at t_end, not at a sample: its end point is
    // recorded here (a sample's is recorded by the sample, above).
    const bool ends_at_sample = t_sample <= t_end_ + 1e-12 * std::max(1.0, t_sample);
    const double t_next = std::min(t_sample, t_end_);
    const Interval iv{t_next, 1e-12 * std::max(1.0, t_next), ends_at_sample};
    // μ is the stepper's own start (the exact hold's) or restart_state's;
    // nothing else reads this y before the step replaces it.
    if (!stepper_.makes_start_consistent()) y = sys_.restart_state(tk, y);
    if (k == 0)
      stepper_.restart(tk, y);
    else
      stepper_.resume(tk, y);
    if (Verdict v = hold(iv, t, y); v.ends()) return v;
    if (!ends_at_sample) break;
  }
  return {};
}

/// 1. The measurement q̃_k = q(t_k) + n_k, ṽ_k = v(t_k).
State SampledLoop::measure(const State& y) {
  State ym = y;
  if (noisy_) {
    double z1, z2, z3, unused;
    noise_.normal_pair(z1, z2);
    noise_.normal_pair(z3, unused);
    ym[kX1] += sc_.sensor.position_sigma * z1;
    ym[kX2] += sc_.sensor.position_sigma * z2;
    ym[kTheta] += sc_.sensor.heading_sigma * z3;
  }
  return ym;
}

/// 2. u_k by (30)–(32) at (t_k, q̃_k, ṽ_k): the projection of the measured
/// pose, the law, d/dt v_c along the true q̇ (rho_uses_slip) or S(θ̃) ṽ;
/// stored at k mod (n + 1). A NaN command ends the run at t_k.
Verdict SampledLoop::command(long k, double tk, double tol, const State& y, const State& ym) {
  pm_ = project_(ym[kX1], ym[kX2], pm_.s, pm_.branch);
  const int ref = moving_ ? path_.branch_at(controller_.ref_s(tk)) : 0;
  // The measured pose's kinematic terms, once for the rate and the law;
  // without noise ym is y, and the true q̇ is kinematics(y)'s.
  const Kinematics km = plant_.kinematics(ym);
  const Vec5 rate = !cp_.rho_uses_slip ? Vec5(km.S * ym.segment<2>(kVn))
                    : noisy_           ? plant_.qdot(y)
                                       : km.qd;
  const ControlOutput c =
      controller_.evaluate(ym, km, EvalPoint{tk, pm_.branch, pm_.s, ref}, nullptr, false, &rate);
  if (c.singular) {
    grid_.sample_near(tk, tol, y);
    return {Outcome::kSingularCommand, "NaN command at control sample " + std::to_string(k)};
  }
  history_[static_cast<std::size_t>(k % (n_ + 1))] = Vec2(c.u1, c.u2);
  return {};
}

/// The plant under the held torque from the restart at t to t_next, step by
/// step; leaves (t, y) at the point reached.
Verdict SampledLoop::hold(const Interval& iv, double& t, State& y) {
  while (t < iv.t_next) {
    if (monitors_.out_of_time()) return {Outcome::kTimeLimit, "sim.max_cpu_seconds reached"};
    if (Verdict v = step(iv, t, y); v.ends()) return v;
  }
  return {};
}

/// One accepted step towards t_next, its monitors and its output samples.
Verdict SampledLoop::step(const Interval& iv, double& t, State& y) {
  const StepStatus st = stepper_.step(iv.t_next);
  if (st != StepStatus::kAccepted) return failed_step(st, sys_, stepper_, cp_, t);
  if (monitors_.stalled(stepper_)) {
    Verdict v = failed_step(StepStatus::kStepTooSmall, sys_, stepper_, cp_, t);
    v.message = "stalled: " + v.message;
    return v;
  }
  double t1 = stepper_.t1();
  State y1 = stepper_.y1();
  if (!y1.allFinite()) return {Outcome::kNonFinite, ""};
  Projection p1 = project_(y1[kX1], y1[kX2], mon_s_, mon_branch_);
  // Leaving the tube (docs/MODEL.md 9), located on the dense output as
  // in continuous control.
  const bool left = outside(p1);
  if (left) {
    const double hi = first_time(stepper_, t, t1, [&](double, const State& yb) {
      return outside(path_.project(yb[kX1], yb[kX2], mon_s_, mon_branch_, W_));
    });
    if (hi < t1) {
      t1 = hi;
      stepper_.dense(t1, y1);
    }
  }
  // Grid points up to t1; those within rounding of the next sample are
  // the sample's (its left limit, recorded there).
  if (left || t1 < iv.t_next || !iv.ends_at_sample)
    grid_.sample_until(t1, &stepper_, y1, true);
  else
    grid_.sample_until(iv.t_next - iv.tol_next, &stepper_, y1, false);
  t = t1;
  y = y1;
  if (left) return {Outcome::kLeftTube, ""};
  if (std::abs(y1[kVn]) > kTune.divergence_factor * vn_lim_ ||
      std::abs(y1[kOmega]) > kTune.divergence_factor * om_lim_)
    return {Outcome::kDiverged, "|vn| or |omega| beyond ten times its command limit"};
  mon_branch_ = p1.branch;
  mon_s_ = p1.s;
  sys_.set_branch(mon_branch_, mon_s_);
  return {};
}

}  // namespace

Verdict run_sampled(const Scenario& sc, const Path& path, const Plant& plant,
                    const Controller& controller, ClosedLoop& sys, Stepper& stepper,
                    OutputGrid& grid, SampledView& view, double t_end, double cpu0, State y,
                    double& t, RunRecord& rec) {
  SampledLoop loop(sc, path, plant, controller, sys, stepper, grid, view, t_end, cpu0, y);
  return loop.run(y, t, rec);
}

}  // namespace slipbench::sim_detail
