#include "slipbench/sim/simulation.hpp"

#include <time.h>

#include <algorithm>
#include <boost/math/special_functions/lambert_w.hpp>
#include <cmath>
#include <optional>

#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/stepper.hpp"
#include "slipbench/util/rng.hpp"

namespace slipbench {

Outcome outcome_from_name(const std::string& name) {
  const auto& names = outcome_names();
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<Outcome>(i);
  throw std::invalid_argument("unknown outcome '" + name + "'");
}

const std::vector<std::string>& outcome_names() {
  static const std::vector<std::string> n = {
      "ok",         "left_tube",        "diverged",         "nonfinite",  "integrator_failure",
      "step_limit", "singular_command", "invalid_scenario", "chattering", "time_limit"};
  return n;
}
const char* outcome_name(Outcome o) {
  return outcome_names()[static_cast<int>(o)].c_str();
}

double lemma1_rho() {
  static const double rho = boost::math::lambert_w0(1.0 / std::exp(1.0));
  return rho;
}

double lemma1_r_star(const ControllerParams& c) {
  return std::sqrt(2.0 * lemma1_rho() * c.delta1 / (std::min(c.k2, c.k3) * c.v_star));
}

std::optional<Path> build_path(const Scenario& sc, std::string& why) {
  return build_path(sc.path, sc.stream_seed, why);
}

double path_max_kappa(const Scenario& sc, const Path& path) {
  const PathSpec& p = sc.path;
  switch (p.kind) {
    case PathKind::kLine:
      return 0.0;
    case PathKind::kCircle:
      return 1.0 / p.radius;
    case PathKind::kRhombus:
      return p.fillet > 0 ? 1.0 / p.fillet : INFINITY;
    case PathKind::kSpline:
      break;
  }
  return path.max_abs_kappa(10000);
}

namespace {

double thread_cpu_seconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/// max over samples that keeps a NaN: a maximum over samples where the
/// paper's errors are undefined (docs/MODEL.md 5b: NaN under another law) is
/// undefined, not the maximum of the rest.
void max_keep_nan(double& acc, double x) {
  acc = (std::isnan(acc) || std::isnan(x)) ? NAN : std::max(acc, x);
}

/// Running metrics over the output grid.
class Metrics {
 public:
  Metrics(const Scenario& sc, const Plant& plant, const Path& path, double t_end)
      : sc_(sc),
        plant_(plant),
        t_end_(t_end),
        t_ult_(sc.sim.ult_fraction * t_end),
        s_corner_(path.first_corner_s()) {
    const ControllerParams& c = sc.controller;
    c0_ = std::min(c.k2, c.k3) * c.v_star;
    rho_delta_ = lemma1_rho() * c.delta1;
    saturating_ = plant.contact_law().saturates();
    for (int i = 0; i < 3; ++i) peak_[i] = plant.contact_law().peak(plant.contact_limit(i));
    has_peak_ = std::isfinite(peak_[0]);
  }

  /// One output sample: the true state y, the controller's view `c` of it
  /// (its u1, u2 and saturation as applied), and the controller's last pose
  /// measurement (nullptr: the true pose, continuous control).
  void add(double t, const State& y, const ControlOutput& c, Trajectory* traj,
           const double* meas = nullptr) {
    const double e = std::hypot(c.e2, c.e3);
    if (n_ == 0) V0_ = c.V;
    ++n_;
    d_max_ = std::max(d_max_, std::abs(c.d));
    if (t > 0) {
      // Lemma 1 envelope from t = 0: V0 e^(−2c0 t) + (ρδ1/c0)(1 − e^(−2c0 t)).
      const double ex = std::exp(-2.0 * c0_ * t);
      const double env = V0_ * ex + (rho_delta_ / c0_) * (1.0 - ex);
      max_keep_nan(env_ratio_, c.V / env);
    }
    if (t >= t_ult_ - 1e-9 * std::max(1.0, t_end_)) {
      ++n_ult_;
      max_keep_nan(e_ult_, e);
      d_ult_ = std::max(d_ult_, std::abs(c.d));
      alpha_ult_ = std::max(alpha_ult_, std::abs(c.alpha));
      speed_ult_ = std::max(speed_ult_, std::abs(y[kVn] - sc_.controller.v_star));
    }
    if (!std::isnan(s_corner_) && std::abs(c.s - s_corner_) <= sc_.sim.corner_window)
      corner_ = std::max(corner_, std::abs(c.d));
    if (plant_.eps() > 0) {
      const Vec3 sigma = plant_.slip_velocity(y);
      slip_lat_ = std::max(slip_lat_, std::abs(sigma[0]));
      slip_ = std::max(slip_, sigma.norm());
    }
    if (c.sat_v || c.sat_omega) ++n_sat_;
    u_max_ = std::max({u_max_, std::abs(c.u1), std::abs(c.u2)});
    if (saturating_) {
      // docs/MODEL.md 3b: the share of the friction limit used, and whether
      // a component is past the tyre curve's peak.
      const Vec3 x = plant_.contact_load(y);
      bool beyond = false;
      for (int i = 0; i < 3; ++i) {
        const ContactLimit& l = plant_.contact_limit(i);
        // |F_i| = |φ(x_i)|, as Plant::contact_force, without a second x.
        friction_use_ =
            std::max(friction_use_, std::abs(plant_.contact_law().force(x[i], l)) / l.fmax);
        beyond = beyond || std::abs(x[i]) > peak_[i];
      }
      n_beyond_ += beyond;
    }
    if (traj) {
      const double th = y[kTheta];
      const double L = sc_.robot.L;
      traj->rows.push_back({t,
                            y[0],
                            y[1],
                            y[2],
                            y[3],
                            y[4],
                            y[5],
                            y[6],
                            y[7],
                            y[8],
                            y[9],
                            c.s,
                            c.d,
                            c.alpha,
                            c.e2,
                            c.e3,
                            c.V,
                            c.vn_c,
                            c.omega_c,
                            c.u1,
                            c.u2,
                            y[0] - L * std::sin(th),
                            y[1] + L * std::cos(th),
                            meas ? meas[0] : y[0],
                            meas ? meas[1] : y[1],
                            meas ? meas[2] : y[2]});
    }
  }

  void finish(RunRecord& r) const {
    const ControllerParams& c = sc_.controller;
    r.r_star = lemma1_r_star(c);
    r.d_star = (2.0 * c.R / kPi) * std::atan(kPi * r.r_star / (2.0 * c.R));
    r.e_ult = n_ult_ ? e_ult_ : NAN;
    r.bound_ratio = r.e_ult / r.r_star;
    r.envelope_ratio = n_ > 1 ? env_ratio_ : NAN;
    r.d_max = n_ ? d_max_ : NAN;
    r.d_ult = n_ult_ ? d_ult_ : NAN;
    r.d_bound_ratio = r.d_ult / r.d_star;
    r.alpha_ult = n_ult_ ? alpha_ult_ : NAN;
    r.speed_err_ult = n_ult_ ? speed_ult_ : NAN;
    r.corner_dev = (!std::isnan(s_corner_) && corner_ >= 0) ? corner_ : NAN;
    r.slip_lat_max = slip_lat_;
    r.slip_max = slip_;
    r.assumption1_held = slip_lat_ <= c.xi;
    // The envelope's transient term at the start of the ultimate window, in
    // units of the ball ρδ1/c0: above 1 % the run's bound_ratio may be an
    // unfinished transient rather than the ultimate bound.
    r.transient_ratio = n_ ? V0_ * std::exp(-2.0 * c0_ * t_ult_) / (rho_delta_ / c0_) : NAN;
    r.sat_fraction = n_ ? static_cast<double>(n_sat_) / n_ : NAN;
    r.u_max = n_ ? u_max_ : NAN;
    r.friction_use_max = saturating_ && n_ ? friction_use_ : NAN;
    r.beyond_peak_fraction = has_peak_ && n_ ? static_cast<double>(n_beyond_) / n_ : NAN;
  }

 private:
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

/// Scheduled events (docs/MODEL.md 5b): for a law with a moving reference, the
/// times t = (s_k + n·length − s(0))/v* at which the reference crosses a
/// piece start s_k (every curvature jump is one), and the reference's branch
/// on each interval between two of them: the piece containing s_r at the
/// interval's midpoint, never at its ends, which rounding can put on the
/// neighbouring piece. Inactive (no events) for other laws.
class ScheduledEvents {
 public:
  ScheduledEvents(const Path& path, const Controller& ctl)
      : path_(path), ctl_(ctl), active_(ctl.tracking_law().moving_reference()) {
    if (!active_) return;
    starts_ = path.piece_starts();
    lap_ = path.closed() ? path.length() : INFINITY;
    // The first candidate after t = 0 ends the first interval.
    end_ = candidate_after(0.0);
    branch_ = interval_branch(0.0, end_);
  }
  bool active() const { return active_; }
  /// The end of the current interval (∞: none, or no moving reference).
  double next() const { return end_; }
  /// The reference's branch on the current interval.
  int ref_branch() const { return branch_; }
  /// Enters the interval that starts at next().
  void advance() {
    const double t0 = end_;
    end_ = candidate_after(t0);
    branch_ = interval_branch(t0, end_);
  }

 private:
  double time_of(long n, std::size_t k) const {
    return (starts_[k] + static_cast<double>(n) * lap_ - Controller::kRefS0) / ctl_.params().v_star;
  }
  /// The smallest candidate time > t; advances the cursor (candidates are
  /// visited in increasing order, so the cursor never goes back).
  double candidate_after(double t) {
    for (;;) {
      if (n_ > 0 && !std::isfinite(lap_)) return INFINITY;  // an open path: one pass
      const double tc = time_of(n_, k_);
      if (++k_ == starts_.size()) {
        k_ = 0;
        ++n_;
      }
      if (tc > t) return tc;
    }
  }
  int interval_branch(double t0, double t1) const {
    const double mid = std::isfinite(t1) ? 0.5 * (t0 + t1) : t0 + 1.0;
    return path_.branch_at(ctl_.ref_s(mid));
  }

  const Path& path_;
  const Controller& ctl_;
  bool active_;
  std::vector<double> starts_;
  double lap_ = INFINITY;
  long n_ = 0;
  std::size_t k_ = 0;
  double end_ = INFINITY;
  int branch_ = 0;
};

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
  ControlOutput control(double t, const State& y) {
    const Projection p = path_.project(y[kX1], y[kX2], s_, branch_, window_);
    branch_ = p.branch;
    s_ = p.s;
    const int ref = ctl_.tracking_law().moving_reference() ? path_.branch_at(ctl_.ref_s(t)) : 0;
    ControlOutput c = ctl_.evaluate(y, EvalPoint{t, p.branch, p.s, ref}, nullptr, true);
    c.u1 = u_[0];
    c.u2 = u_[1];
    return c;
  }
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
      if (view_)
        metrics_.add(tk, y, view_->control(tk, y), traj_, view_->meas());
      else
        metrics_.add(tk, y, sys_.control(tk, y), traj_);
      ++k_next_;
    }
  }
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
      if (view_)
        metrics_.add(tk, yk, view_->control(tk, yk), traj_, view_->meas());
      else
        metrics_.add(tk, yk, sys_.control(tk, yk), traj_);
      ++k_next_;
    }
  }

 private:
  double dt_, t_end_;
  long k_last_, k_next_ = 0;
  ClosedLoop& sys_;
  Metrics& metrics_;
  Trajectory* traj_;
  SampledView* view_;
};

/// The monitors' verdict at an accepted point: the run's outcome if it
/// ends there.
/// The driver's tuning (simulation.hpp says what each value does).
constexpr DriverTuning kTune{};

struct Verdict {
  Outcome outcome = Outcome::kOk;
  std::string message;
  bool ends() const { return outcome != Outcome::kOk; }
};

/// The outcome of a failed step (a monitor of the integrator): a failure at
/// one of the law's singularities (docs/MODEL.md 5: cos α → 0, c = 1 − κd → 0,
/// |d| → R) is reported as such, not as a numerical one.
Verdict failed_step(StepStatus st, const ClosedLoop& sys, const Stepper& stepper,
                    const ControllerParams& cp, double t) {
  const ControlOutput cl = sys.control(t, stepper.y1());
  // Another law is singular only where its command is NaN (singular_seen).
  const char* singular = cp.law != kPena2014 ? nullptr
                         : (sys.path().is_vertex(sys.branch()) && std::abs(cl.d) < kTune.vertex_d)
                             ? "p = V at a sharp vertex (gamma undefined)"
                         : std::abs(std::cos(cl.alpha)) < kTune.cos_alpha_min ? "cos(alpha) -> 0"
                         : (1.0 - cl.kappa * cl.d) < kTune.c_min  ? "c = 1 - kappa d -> 0"
                         : std::abs(cl.d) > kTune.d_over_R * cp.R ? "|d| -> R"
                                                                  : nullptr;
  Verdict v;
  if (sys.singular_seen() || (singular && st != StepStatus::kStepLimit))
    v.outcome = Outcome::kSingularCommand;
  else if (st == StepStatus::kStepLimit)
    v.outcome = Outcome::kStepLimit;
  else if (st == StepStatus::kNonFinite)
    v.outcome = Outcome::kNonFinite;
  else
    v.outcome = Outcome::kIntegratorFailure;
  v.message = st == StepStatus::kStepLimit   ? "sim.max_steps reached"
              : st == StepStatus::kNonFinite ? "non-finite solution at minimal step"
                                             : "step size underflow";
  if (v.outcome == Outcome::kSingularCommand && singular)
    v.message += std::string(" at the singularity ") + singular;
  return v;
}

/// Zeno detection (outcome chattering): the times of the last kZeno mode
/// switches; 50 within 20 cm of nominal travel is sliding on a switching
/// surface (DriverTuning).
class ZenoMonitor {
 public:
  explicit ZenoMonitor(double v_star) : span_(kTune.zeno_travel / v_star) {}
  /// Records a switch at t; true if it completes a Zeno burst.
  bool record(double t) {
    const double t_50_ago = times_[count_ % kZeno];
    times_[count_ % kZeno] = t;
    ++count_;
    return count_ > kZeno && t - t_50_ago < span_;
  }

 private:
  static constexpr int kZeno = DriverTuning::kZenoSwitches;
  std::array<double, kZeno> times_{};
  long count_ = 0;
  double span_;
};

/// The monitors both driver loops run after every accepted step (DriverTuning):
///  * sim.max_cpu_seconds: this thread's CPU time, read every 32 accepted
///    steps (a clock read costs about a tenth of a step);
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
      : cpu0_(cpu0), max_cpu_(max_cpu), t_end_(t_end) {}
  /// Before a step: true once the CPU budget is spent.
  bool out_of_time() {
    return (++cpu_checks_ & 31) == 0 && thread_cpu_seconds() - cpu0_ > max_cpu_;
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

/// The closed loop under sampled-data control (docs/MODEL.md 6c), from (0, y)
/// to t_end: at each sample t_k = k/f the controller measures the pose with
/// noise, computes u_k by (30)–(32) at the measurement, and the plant gets
/// u_(k−n) (u_0 while k < n) held until t_(k+1); every sample is a
/// scheduled restart of the integrator (the plant alone is smooth between
/// samples: no state events). The monitors are the continuous loop's.
/// Leaves t at the time reached; returns the verdict.
Verdict run_sampled(const Scenario& sc, const Path& path, const Plant& plant,
                    const Controller& controller, ClosedLoop& sys, Stepper& stepper,
                    OutputGrid& grid, SampledView& view, double t_end, double cpu0, State y,
                    double& t, RunRecord& rec) {
  const ControllerParams& cp = sc.controller;
  const double W = sc.sim.projection_window;
  const double f = cp.rate;
  const long n = cp.delay;
  const bool noisy = sc.sensor.noisy();
  const bool moving = controller.tracking_law().moving_reference();
  // u_k at k mod (n + 1): u_(k−n) is the oldest entry (one allocation per run).
  std::vector<Vec2> history(static_cast<std::size_t>(n) + 1, Vec2::Zero());
  Stream noise(sc.sensor_seed);
  // Warm starts: the measured pose's projection (the controller's) and the
  // true state's (the tube monitor's).
  Projection pm = path.project(y[kX1], y[kX2], sys.s_hint(), sys.branch(), W);
  int mon_branch = pm.branch;
  double mon_s = pm.s;
  const double vn_lim = cp.vn_limit(), om_lim = cp.omega_max;
  StepMonitors monitors(cpu0, sc.sim.max_cpu_seconds, t_end);
  t = 0.0;
  for (long k = 0;; ++k) {
    const double tk = static_cast<double>(k) / f;  // k/f, not accumulated (6c)
    // A grid time within this of t_k is t_k (rounding of j·output_dt).
    const double tol = 1e-12 * std::max(1.0, tk);
    // 1. The measurement q̃_k = q(t_k) + n_k, ṽ_k = v(t_k).
    State ym = y;
    if (noisy) {
      double z1, z2, z3, unused;
      noise.normal_pair(z1, z2);
      noise.normal_pair(z3, unused);
      ym[kX1] += sc.sensor.position_sigma * z1;
      ym[kX2] += sc.sensor.position_sigma * z2;
      ym[kTheta] += sc.sensor.heading_sigma * z3;
    }
    view.measured(ym);
    // The run ends at t_end: its last output, at a sample time, records the
    // measurement there and the torque before it.
    if (tk >= t_end - tol) {
      grid.sample_near(tk, tol, y);
      break;
    }
    // 2. u_k by (30)–(32) at (t_k, q̃_k, ṽ_k): the projection of the measured
    // pose, the law, d/dt v_c along the true q̇ (rho_uses_slip) or S(θ̃) ṽ.
    pm = path.project(ym[kX1], ym[kX2], pm.s, pm.branch, W);
    const int ref = moving ? path.branch_at(controller.ref_s(tk)) : 0;
    const Vec5 rate = cp.rho_uses_slip
                          ? plant.qdot(y)
                          : Vec5(matrix_S(ym[kTheta], plant.robot()) * ym.segment<2>(kVn));
    const ControlOutput c =
        controller.evaluate(ym, EvalPoint{tk, pm.branch, pm.s, ref}, nullptr, false, &rate);
    if (c.singular) {
      grid.sample_near(tk, tol, y);
      return {Outcome::kSingularCommand, "NaN command at control sample " + std::to_string(k)};
    }
    history[static_cast<std::size_t>(k % (n + 1))] = Vec2(c.u1, c.u2);
    const Vec2& u = k < n ? history[0] : history[static_cast<std::size_t>((k - n) % (n + 1))];
    // An output time equal to t_k records the left limit of u (the torque
    // applied before the sample; u_0 at t = 0) with the new measurement.
    if (k == 0) view.apply(u);
    grid.sample_near(tk, tol, y);
    // 3. u_(k−n) held on [t_k, t_(k+1)).
    view.apply(u);
    sys.hold_torque(u);
    sys.set_branch(mon_branch, mon_s);
    ++rec.time_events;
    const double t_sample = static_cast<double>(k + 1) / f;
    // The last interval may end at t_end, not at a sample: its end point is
    // recorded here (a sample's is recorded by the sample, above).
    const bool ends_at_sample = t_sample <= t_end + 1e-12 * std::max(1.0, t_sample);
    const double t_next = std::min(t_sample, t_end);
    const double tol_next = 1e-12 * std::max(1.0, t_next);
    y = sys.restart_state(tk, y);
    if (k == 0)
      stepper.restart(tk, y);
    else
      stepper.resume(tk, y);
    while (t < t_next) {
      if (monitors.out_of_time()) return {Outcome::kTimeLimit, "sim.max_cpu_seconds reached"};
      const StepStatus st = stepper.step(t_next);
      if (st != StepStatus::kAccepted) return failed_step(st, sys, stepper, cp, t);
      if (monitors.stalled(stepper)) {
        Verdict v = failed_step(StepStatus::kStepTooSmall, sys, stepper, cp, t);
        v.message = "stalled: " + v.message;
        return v;
      }
      double t1 = stepper.t1();
      State y1 = stepper.y1();
      if (!y1.allFinite()) return {Outcome::kNonFinite, ""};
      Projection p1 = path.project(y1[kX1], y1[kX2], mon_s, mon_branch, W);
      // Leaving the tube (docs/MODEL.md 9), located on the dense output as
      // in continuous control.
      auto outside = [&](const Projection& pp) {
        return std::abs(pp.d) >= cp.R || std::abs(pp.d) >= sc.sim.d_limit;
      };
      const bool left = outside(p1);
      if (left) {
        const double hi = first_time(stepper, t, t1, [&](double, const State& yb) {
          return outside(path.project(yb[kX1], yb[kX2], mon_s, mon_branch, W));
        });
        if (hi < t1) {
          t1 = hi;
          stepper.dense(t1, y1);
        }
      }
      // Grid points up to t1; those within rounding of the next sample are
      // the sample's (its left limit, recorded there).
      if (left || t1 < t_next || !ends_at_sample)
        grid.sample_until(t1, &stepper, y1, true);
      else
        grid.sample_until(t_next - tol_next, &stepper, y1, false);
      t = t1;
      y = y1;
      if (left) return {Outcome::kLeftTube, ""};
      if (std::abs(y1[kVn]) > kTune.divergence_factor * vn_lim ||
          std::abs(y1[kOmega]) > kTune.divergence_factor * om_lim)
        return {Outcome::kDiverged, "|vn| or |omega| beyond ten times its command limit"};
      mon_branch = p1.branch;
      mon_s = p1.s;
      sys.set_branch(mon_branch, mon_s);
    }
    if (!ends_at_sample) break;
  }
  return {};
}

}  // namespace

RunRecord simulate(const Scenario& sc, Trajectory* traj) {
  return simulate(sc, traj, RhsFault());
}

RunRecord simulate(const Scenario& sc, Trajectory* traj, const RhsFault& fault) {
  const double cpu0 = thread_cpu_seconds();
  RunRecord rec;
  std::string why;
  const std::optional<Path> maybe_path = build_path(sc, why);
  const ControllerParams& cp = sc.controller;
  rec.r_star = lemma1_r_star(cp);
  if (!maybe_path) {
    rec.outcome = Outcome::kInvalidScenario;
    rec.message = why;
    rec.cpu_seconds = thread_cpu_seconds() - cpu0;
    return rec;
  }
  const Path& path = *maybe_path;
  // Assumption 4 (docs/MODEL.md 5): |κ| < 1/R on the whole path; a sharp vertex
  // (a zero-radius arc) breaks it.
  rec.path_kappa_max = path_max_kappa(sc, path);
  rec.assumption4_held = rec.path_kappa_max * cp.R < 1.0;
  rec.path_smoothness = path.smoothness();
  const Plant plant(sc.robot, sc.contact);
  const Controller controller(cp, plant, path);
  ClosedLoop sys(plant, controller, path);
  sys.set_jacobian_method(sc.sim.jacobian);
  sys.set_rhs_fault(fault);

  double t_end = sc.sim.t_end;
  if (sc.sim.laps > 0 && path.closed()) t_end = sc.sim.laps * path.length() / cp.v_star;
  rec.t_end = t_end;
  rec.path_length = path.length();
  const double W = sc.sim.projection_window;
  if (!(t_end / sc.sim.output_dt <= SimSpec::kMaxSamples)) {
    // Laps set t_end; the study layer checks the t_end form (scenario.hpp).
    rec.outcome = Outcome::kInvalidScenario;
    rec.message = "t_end / output_dt = " + std::to_string(t_end / sc.sim.output_dt) +
                  " output samples; at most 1e6 allowed";
    rec.cpu_seconds = thread_cpu_seconds() - cpu0;
    return rec;
  }

  // Event sources (docs/MODEL.md 6a, 5b): the state events (projection branch,
  // saturation mode) are located on the dense output; the scheduled ones
  // end a step.
  ScheduledEvents scheduled(path, controller);
  sys.set_ref_branch(scheduled.ref_branch());

  // Initial state (docs/MODEL.md 4, "Start").
  const PathPoint p0 = path.at(0.0);
  State y = State::Zero();
  y[kX1] = p0.x - sc.initial.d0 * std::sin(p0.gamma);
  y[kX2] = p0.y + sc.initial.d0 * std::cos(p0.gamma);
  y[kTheta] = p0.gamma + sc.initial.alpha0 - 0.5 * kPi;
  Projection pr = path.project(y[kX1], y[kX2], 0.0, 0, W);
  sys.set_branch(pr.branch, pr.s);
  // The saturation mode at the start: as the raw commands call for.
  sys.set_sat_mode(sys.natural_mode(0.0, y, pr.branch, pr.s));
  {
    const ControlOutput c = sys.control(0.0, y);
    y[kVn] = c.vn_c;
    y[kOmega] = c.omega_c;
    if (c.singular) {
      rec.outcome = Outcome::kSingularCommand;
      rec.message = "NaN command at the initial state";
    }
  }
  y = sys.consistent(0.0, y);

  Metrics metrics(sc, plant, path, t_end);
  // Sampled-data control (docs/MODEL.md 6c) records its output samples
  // through its own view of the controller.
  std::optional<SampledView> view;
  if (cp.sampled()) view.emplace(path, controller, W, pr);
  OutputGrid grid(sc.sim.output_dt, t_end, sys, metrics, traj, view ? &*view : nullptr);
  if (!cp.sampled() || rec.outcome != Outcome::kOk) grid.sample_until(0.0, nullptr, y, true);
  if (rec.outcome != Outcome::kOk) {
    metrics.finish(rec);
    rec.cpu_seconds = thread_cpu_seconds() - cpu0;
    return rec;
  }

  StepperOptions so;
  so.rtol = sc.sim.rtol;
  so.atol = sc.sim.atol;
  so.max_steps = sc.sim.max_steps;
  // A step should not cross more than a fraction of a projection window,
  // so that a branch switch is never stepped over and back.
  so.h_max = std::max(kTune.h_max_window_fraction * W / cp.v_star, sc.sim.output_dt);
  std::unique_ptr<Stepper> stepper = make_stepper(sc.sim.integrator, sys, so);
  stepper->restart(0.0, y);

  // Switches to the modes at (t1, y1) and restarts the integrator there
  // (docs/MODEL.md 6a): the stepper never integrates across a jump of f.
  auto restart_at = [&](double t1, State& y1, const Projection& p1) {
    sys.set_branch(p1.branch, p1.s);
    sys.set_sat_mode(sys.natural_mode(t1, y1, p1.branch, p1.s));
    y1 = sys.restart_state(t1, y1);
    stepper->restart(t1, y1);
  };

  double t = 0.0;
  const double vn_lim = cp.vn_limit(), om_lim = cp.omega_max;
  ZenoMonitor zeno(cp.v_star);
  StepMonitors monitors(cpu0, sc.sim.max_cpu_seconds, t_end);
  Verdict verdict;
  if (cp.sampled())
    verdict = run_sampled(sc, path, plant, controller, sys, *stepper, grid, *view, t_end, cpu0, y,
                          t, rec);
  while (!cp.sampled() && t < t_end) {
    if (monitors.out_of_time()) {
      verdict = {Outcome::kTimeLimit, "sim.max_cpu_seconds reached"};
      break;
    }
    sys.clear_singular();
    const double t_stop = std::min(t_end, scheduled.next());
    const StepStatus st = stepper->step(t_stop);
    if (st != StepStatus::kAccepted) {
      verdict = failed_step(st, sys, *stepper, cp, t);
      break;
    }
    if (monitors.stalled(*stepper)) {
      verdict = failed_step(StepStatus::kStepTooSmall, sys, *stepper, cp, t);
      verdict.message = "stalled: " + verdict.message;
      break;
    }
    double t1 = stepper->t1();
    State y1 = stepper->y1();
    if (!y1.allFinite()) {
      verdict.outcome = Outcome::kNonFinite;
      break;
    }
    Projection p1 = path.project(y1[kX1], y1[kX2], sys.s_hint(), sys.branch(), W);
    // State events: the projection branch or the saturation of a command
    // changes (both jump the right-hand side, docs/MODEL.md 6a).
    auto mode_changed = [&](double tt, const State& yy, const Projection& pp) {
      return pp.branch != sys.branch() ||
             sys.natural_mode(tt, yy, sys.branch(), sys.s_hint()) != sys.sat_mode();
    };
    // The first time in (t, t1] at which `event` holds, by bisection on the
    // dense output (projections warm-started at the last accepted s); the
    // step is cut there. Returns true if it cut.
    auto cut_at_first = [&](const auto& event) {
      const double hi = first_time(*stepper, t, t1, [&](double tt, const State& ym) {
        return event(tt, ym, path.project(ym[kX1], ym[kX2], sys.s_hint(), sys.branch(), W));
      });
      if (hi >= t1) return false;
      t1 = hi;
      stepper->dense(t1, y1);
      p1 = path.project(y1[kX1], y1[kX2], sys.s_hint(), sys.branch(), W);
      return true;
    };
    bool switched = false;
    if (mode_changed(t1, y1, p1)) {
      cut_at_first(mode_changed);
      switched = mode_changed(t1, y1, p1);
    }
    // Monitor: leaving the tube (docs/MODEL.md 9: |d| >= R or >= sim.d_limit)
    // inside the step is located like an event: t_reached and the metrics
    // then do not depend on how long the last step was (a 10 s step far from
    // the path overshot d_limit by up to 0.8 m).
    auto outside = [&](double, const State&, const Projection& pp) {
      return std::abs(pp.d) >= cp.R || std::abs(pp.d) >= sc.sim.d_limit;
    };
    const bool left = outside(t1, y1, p1);
    if (left && cut_at_first(outside)) switched = false;  // the exit comes first
    // A step that reached the scheduled time uncut ends its interval there.
    const bool scheduled_event = !switched && !left && t1 == scheduled.next() && t1 < t_end;
    // The grid point at a state switch belongs to the new mode; at a
    // scheduled time it records the left limit (docs/MODEL.md 5b).
    grid.sample_until(t1, stepper.get(), y1, !switched);
    t = t1;
    // Monitors at the accepted point (docs/MODEL.md 9).
    if (left) {
      verdict.outcome = Outcome::kLeftTube;
      break;
    }
    if (std::abs(y1[kVn]) > kTune.divergence_factor * vn_lim ||
        std::abs(y1[kOmega]) > kTune.divergence_factor * om_lim) {
      verdict = {Outcome::kDiverged, "|vn| or |omega| beyond ten times its command limit"};
      break;
    }
    if (switched) {
      if (p1.branch != sys.branch()) ++rec.branch_switches;
      if (zeno.record(t1)) {
        verdict = {Outcome::kChattering, "sliding mode: 50 mode switches within 20 cm of travel"};
        break;
      }
      // A state event that the bisection cannot tell from a scheduled time
      // (within 1e-13 of it) is both: the new interval starts here too.
      if (t1 == scheduled.next()) {
        ++rec.time_events;
        scheduled.advance();
        sys.set_ref_branch(scheduled.ref_branch());
      }
      restart_at(t1, y1, p1);
      grid.sample_until(t1, nullptr, y1, true);
    } else if (scheduled_event) {
      ++rec.time_events;
      scheduled.advance();
      sys.set_ref_branch(scheduled.ref_branch());
      restart_at(t1, y1, p1);
    } else {
      sys.set_branch(p1.branch, p1.s);
    }
    // Only the command's NaN matters here: no metrics at every step.
    if (sys.control(t1, y1, false).singular) {
      verdict.outcome = Outcome::kSingularCommand;
      break;
    }
  }
  rec.outcome = verdict.outcome;
  rec.message = verdict.message;
  rec.t_reached = t;
  metrics.finish(rec);
  const IntegratorStats is = stepper->stats();
  rec.steps = is.steps;
  rec.rejected_steps = is.rejected;
  rec.jac_evals = is.jac_evals;
  rec.rhs_evals = sc.sim.integrator == Integrator::kRosenbrock ? sys.rhs_evals() : is.rhs_evals;
  rec.cpu_seconds = thread_cpu_seconds() - cpu0;
  return rec;
}

}  // namespace slipbench
