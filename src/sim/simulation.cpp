#include "slipbench/sim/simulation.hpp"

#include <time.h>

#include <algorithm>
#include <array>
#include <boost/math/special_functions/lambert_w.hpp>
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "sim/simulation_internal.hpp"
#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/rigid_hold.hpp"
#include "slipbench/sim/stepper.hpp"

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

namespace sim_detail {

namespace {
double clock_seconds(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
}  // namespace

double thread_cpu_seconds() {
  return clock_seconds(CLOCK_THREAD_CPUTIME_ID);
}

double wall_seconds() {
  return clock_seconds(CLOCK_MONOTONIC);
}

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

}  // namespace sim_detail

namespace {

using sim_detail::failed_step;
using sim_detail::first_time;
using sim_detail::kTune;
using sim_detail::Metrics;
using sim_detail::OutputGrid;
using sim_detail::SampledView;
using sim_detail::StepMonitors;
using sim_detail::Verdict;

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

/// The model of one run: the plant, the controller and their closed loop on
/// the path (docs/MODEL.md 3, 5, 6). Built in place: the controller and the
/// loop refer to the members before them.
struct Model {
  Model(const Scenario& sc, const Path& path, const RhsFault& fault)
      : plant(sc.robot, sc.contact),
        controller(sc.controller, plant, path),
        sys(plant, controller, path) {
    sys.set_jacobian_method(sc.sim.jacobian);
    sys.set_rhs_fault(fault);
  }
  const Plant plant;
  const Controller controller;
  ClosedLoop sys;
};

/// The record of a scenario that cannot run: the reason, and the CPU time.
RunRecord invalid_scenario(RunRecord rec, std::string why, double cpu0) {
  rec.outcome = Outcome::kInvalidScenario;
  rec.message = std::move(why);
  rec.cpu_seconds = sim_detail::thread_cpu_seconds() - cpu0;
  return rec;
}

/// The path's fields of the record.
void record_path(const Scenario& sc, const Path& path, RunRecord& rec) {
  // Assumption 4 (docs/MODEL.md 5): |κ| < 1/R on the whole path; a sharp vertex
  // (a zero-radius arc) breaks it.
  rec.path_kappa_max = path_max_kappa(sc, path);
  rec.assumption4_held = rec.path_kappa_max * sc.controller.R < 1.0;
  rec.path_smoothness = path.smoothness();
}

/// The horizon: sim.t_end, or sim.laps laps of a closed path at v*.
double horizon(const Scenario& sc, const Path& path) {
  double t_end = sc.sim.t_end;
  if (sc.sim.laps > 0 && path.closed()) t_end = sc.sim.laps * path.length() / sc.controller.v_star;
  return t_end;
}

/// The initial state (docs/MODEL.md 4, "Start"), consistent, with the
/// closed loop's modes set there; `pr` receives its projection. A NaN
/// command there marks the record (outcome singular_command).
State initial_state(const Scenario& sc, const Path& path, ClosedLoop& sys, Projection& pr,
                    RunRecord& rec) {
  const PathPoint p0 = path.at(0.0);
  State y = State::Zero();
  y[kX1] = p0.x - sc.initial.d0 * std::sin(p0.gamma);
  y[kX2] = p0.y + sc.initial.d0 * std::cos(p0.gamma);
  y[kTheta] = p0.gamma + sc.initial.alpha0 - 0.5 * kPi;
  pr = path.project(y[kX1], y[kX2], 0.0, 0, sc.sim.projection_window);
  sys.set_branch(pr.branch, pr.s);
  // The saturation mode at the start: as the raw commands call for.
  sys.set_sat_mode(sys.natural_mode(0.0, y, pr.branch, pr.s));
  const ControlOutput c = sys.control(0.0, y);
  y[kVn] = c.vn_c;
  y[kOmega] = c.omega_c;
  if (c.singular) {
    rec.outcome = Outcome::kSingularCommand;
    rec.message = "NaN command at the initial state";
  }
  return sys.consistent(0.0, y);
}

StepperOptions stepper_options(const Scenario& sc) {
  StepperOptions so;
  so.rtol = sc.sim.rtol;
  so.atol = sc.sim.atol;
  so.max_steps = sc.sim.max_steps;
  so.test_algebraic = sim_detail::tests_algebraic_rows(sc);
  // A step should not cross more than a fraction of a projection window,
  // so that a branch switch is never stepped over and back.
  so.h_max = std::max(kTune.h_max_window_fraction * sc.sim.projection_window / sc.controller.v_star,
                      sc.sim.output_dt);
  return so;
}

/// The closed loop under continuous control, from the stepper's start at
/// t = 0 to t_end. Event sources (docs/MODEL.md 6a, 5b): the state events
/// (projection branch, saturation mode) are located on the dense output;
/// the scheduled ones end a step. Leaving the tube is located like an
/// event; the monitors (docs/MODEL.md 9) judge each accepted point.
class ContinuousLoop {
 public:
  ContinuousLoop(const Scenario& sc, const Path& path, ClosedLoop& sys, Stepper& stepper,
                 OutputGrid& grid, ScheduledEvents& scheduled, double t_end, double cpu0)
      : sc_(sc),
        cp_(sc.controller),
        path_(path),
        sys_(sys),
        stepper_(stepper),
        grid_(grid),
        scheduled_(scheduled),
        t_end_(t_end),
        W_(sc.sim.projection_window),
        vn_lim_(cp_.vn_limit()),
        om_lim_(cp_.omega_max),
        zeno_(cp_.v_star),
        monitors_(cpu0, sc.sim.max_cpu_seconds, t_end),
        prepare_next_(stepper.starts_from_prepared()) {}

  /// Leaves t at the time reached; returns the verdict.
  Verdict run(double& t, RunRecord& rec);

 private:
  /// An accepted step's end point, cut at its first event.
  struct End {
    double t1;
    State y1;
    Projection p1{};
    bool switched = false, left = false;
    /// ClosedLoop::prepare_step ran at (t1, y1) with hint p1.s: the NaN
    /// check it found (the step was not cut after it).
    bool prepared = false, prepared_singular = false;
  };
  Verdict advance(double t);
  void locate(double t, End& e);
  template <class Event>
  bool cut_at_first(double t, End& e, const Event& event);
  Verdict accept(End& e, bool scheduled_event, RunRecord& rec);
  void enter_interval(RunRecord& rec);
  void restart_at(End& e);
  /// Projections warm-started at the last accepted s.
  Projection project(const State& y) const {
    return path_.project(y[kX1], y[kX2], sys_.s_hint(), sys_.branch(), W_);
  }

  const Scenario& sc_;
  const ControllerParams& cp_;
  const Path& path_;
  ClosedLoop& sys_;
  Stepper& stepper_;
  OutputGrid& grid_;
  ScheduledEvents& scheduled_;
  const double t_end_, W_, vn_lim_, om_lim_;
  ZenoMonitor zeno_;
  StepMonitors monitors_;
  // The stepper takes f and J at every step's start (RODAS4P or Rodas5P with
  // the exact Jacobian): locate() prepares them (ClosedLoop::prepare_step). For any
  // other stepper, a factory's included, only a waste.
  bool prepare_next_;
};

Verdict ContinuousLoop::run(double& t, RunRecord& rec) {
  while (t < t_end_) {
    if (monitors_.out_of_time()) return {Outcome::kTimeLimit, "sim.max_cpu_seconds reached"};
    sys_.clear_singular();
    if (Verdict v = advance(t); v.ends()) return v;
    End e{stepper_.t1(), stepper_.y1()};
    if (!e.y1.allFinite()) return {Outcome::kNonFinite, ""};
    e.p1 = project(e.y1);
    locate(t, e);
    // A step that reached the scheduled time uncut ends its interval there.
    const bool scheduled_event =
        !e.switched && !e.left && e.t1 == scheduled_.next() && e.t1 < t_end_;
    // The grid point at a state switch belongs to the new mode; at a
    // scheduled time it records the left limit (docs/MODEL.md 5b).
    grid_.sample_until(e.t1, &stepper_, e.y1, !e.switched);
    t = e.t1;
    if (Verdict v = accept(e, scheduled_event, rec); v.ends()) return v;
  }
  return {};
}

/// One step towards the next scheduled time (or t_end), and the
/// integrator's monitors: a failed or a stalled step ends the run.
Verdict ContinuousLoop::advance(double t) {
  const double t_stop = std::min(t_end_, scheduled_.next());
  const StepStatus st = stepper_.step(t_stop);
  if (st != StepStatus::kAccepted) return failed_step(st, sys_, stepper_, cp_, t);
  if (monitors_.stalled(stepper_)) {
    Verdict v = failed_step(StepStatus::kStepTooSmall, sys_, stepper_, cp_, t);
    v.message = "stalled: " + v.message;
    return v;
  }
  return {};
}

/// Cuts the step (t, e.t1] at its first event: a mode switch, or leaving
/// the tube before it.
void ContinuousLoop::locate(double t, End& e) {
  // State events: the projection branch or the saturation of a command
  // changes (both jump the right-hand side, docs/MODEL.md 6a).
  // The law is evaluated with the point's own projection as the foot's
  // warm start (pp.s), as the step that starts there will be (accept(),
  // restart_at()).
  auto mode_changed = [&](double tt, const State& yy, const Projection& pp) {
    return pp.branch != sys_.branch() ||
           sys_.natural_mode(tt, yy, sys_.branch(), pp.s) != sys_.sat_mode();
  };
  // At the step's end on the same branch, the natural mode comes with the
  // next step's f and Jacobian (ClosedLoop::prepare_step), the same values,
  // which that step then starts from if nothing switches (not at the
  // horizon or a scheduled time: no step, or a restart, follows).
  bool changed;
  if (prepare_next_ && e.p1.branch == sys_.branch() && e.t1 < t_end_ && e.t1 != scheduled_.next()) {
    const ClosedLoop::Prepared pp = sys_.prepare_step(e.t1, e.y1, e.p1.s);
    changed = pp.natural != sys_.sat_mode();
    e.prepared = true;
    e.prepared_singular = pp.singular;
  } else {
    changed = mode_changed(e.t1, e.y1, e.p1);
  }
  if (changed) {
    e.prepared = false;
    cut_at_first(t, e, mode_changed);
    e.switched = mode_changed(e.t1, e.y1, e.p1);
  }
  // Monitor: leaving the tube (docs/MODEL.md 9: |d| >= R or >= sim.d_limit)
  // inside the step is located like an event: t_reached and the metrics
  // then do not depend on how long the last step was (a 10 s step far from
  // the path overshot d_limit by up to 0.8 m).
  auto outside = [&](double, const State&, const Projection& pp) {
    return std::abs(pp.d) >= cp_.R || std::abs(pp.d) >= sc_.sim.d_limit;
  };
  e.left = outside(e.t1, e.y1, e.p1);
  if (e.left && cut_at_first(t, e, outside)) {
    e.switched = false;  // the exit comes first
    e.prepared = false;
  }
}

/// The first time in (t, e.t1] at which `event` holds, by bisection on the
/// dense output; the step is cut there. Returns true if it cut.
template <class Event>
bool ContinuousLoop::cut_at_first(double t, End& e, const Event& event) {
  const double hi = first_time(
      stepper_, t, e.t1, [&](double tt, const State& ym) { return event(tt, ym, project(ym)); });
  if (hi >= e.t1) return false;
  e.t1 = hi;
  stepper_.dense(e.t1, e.y1);
  e.p1 = project(e.y1);
  return true;
}

/// The monitors at the accepted point (docs/MODEL.md 9), then the restart
/// that a state event or a scheduled time calls for.
Verdict ContinuousLoop::accept(End& e, bool scheduled_event, RunRecord& rec) {
  if (e.left) return {Outcome::kLeftTube, ""};
  if (std::abs(e.y1[kVn]) > kTune.divergence_factor * vn_lim_ ||
      std::abs(e.y1[kOmega]) > kTune.divergence_factor * om_lim_)
    return {Outcome::kDiverged, "|vn| or |omega| beyond ten times its command limit"};
  if (e.switched) {
    if (e.p1.branch != sys_.branch()) ++rec.branch_switches;
    if (zeno_.record(e.t1))
      return {Outcome::kChattering, "sliding mode: 50 mode switches within 20 cm of travel"};
    // A state event that the bisection cannot tell from a scheduled time
    // (within 1e-13 of it) is both: the new interval starts here too.
    if (e.t1 == scheduled_.next()) enter_interval(rec);
    restart_at(e);
    grid_.sample_until(e.t1, nullptr, e.y1, true);
  } else if (scheduled_event) {
    enter_interval(rec);
    restart_at(e);
  } else {
    sys_.set_branch(e.p1.branch, e.p1.s);
  }
  // Only the command's NaN matters here: no metrics at every step. Where
  // the next step starts here on the same modes (no restart: the restart
  // state and its first step differ), locate() has it from prepare_step.
  const bool singular = e.prepared && !e.switched && !scheduled_event
                            ? e.prepared_singular
                            : sys_.control(e.t1, e.y1, false).singular;
  if (singular) return {Outcome::kSingularCommand, ""};
  return {};
}

/// Enters the next scheduled interval (docs/MODEL.md 5b): the reference's
/// branch changes there.
void ContinuousLoop::enter_interval(RunRecord& rec) {
  ++rec.time_events;
  scheduled_.advance();
  sys_.set_ref_branch(scheduled_.ref_branch());
}

/// Switches to the modes at the end point and restarts the integrator there
/// (docs/MODEL.md 6a): the stepper never integrates across a jump of f.
void ContinuousLoop::restart_at(End& e) {
  sys_.set_branch(e.p1.branch, e.p1.s);
  sys_.set_sat_mode(sys_.natural_mode(e.t1, e.y1, e.p1.branch, e.p1.s));
  e.y1 = sys_.restart_state(e.t1, e.y1);
  stepper_.restart(e.t1, e.y1);
}

/// simulate() with its two seams: the fault (may be empty) and the stepper
/// factory (null: make_stepper for sc.sim.integrator).
RunRecord simulate_with(const Scenario& sc, Trajectory* traj, const RhsFault& fault,
                        const StepperFactory* factory) {
  const double cpu0 = sim_detail::thread_cpu_seconds();
  RunRecord rec;
  std::string why;
  const std::optional<Path> maybe_path = build_path(sc, why);
  const ControllerParams& cp = sc.controller;
  rec.r_star = lemma1_r_star(cp);
  if (!maybe_path) return invalid_scenario(std::move(rec), why, cpu0);
  const Path& path = *maybe_path;
  record_path(sc, path, rec);
  Model m(sc, path, fault);
  const double t_end = horizon(sc, path);
  rec.t_end = t_end;
  rec.path_length = path.length();
  if (!(t_end / sc.sim.output_dt <= SimSpec::kMaxSamples)) {
    // Laps set t_end; the study layer checks the t_end form (scenario.hpp).
    return invalid_scenario(std::move(rec),
                            "t_end / output_dt = " + std::to_string(t_end / sc.sim.output_dt) +
                                " output samples; at most 1e6 allowed",
                            cpu0);
  }
  // The scheduled events' first interval sets the reference branch that
  // the initial command sees.
  ScheduledEvents scheduled(path, m.controller);
  m.sys.set_ref_branch(scheduled.ref_branch());
  Projection pr;
  State y = initial_state(sc, path, m.sys, pr, rec);

  Metrics metrics(sc, m.plant, path, t_end);
  // Sampled-data control (docs/MODEL.md 6c) records its output samples
  // through its own view of the controller.
  std::optional<SampledView> view;
  if (cp.sampled()) view.emplace(path, m.controller, sc.sim.projection_window, pr);
  // At ε = 0 a hold interval has an exact flow (docs/MODEL.md 6a.4); IDA,
  // the cross-check, integrates it all the same, and a factory's stepper
  // replaces it.
  const bool exact_hold = !factory && cp.sampled() && sc.contact.eps == 0.0 &&
                          sc.sim.rigid_hold == RigidHold::kExact &&
                          sc.sim.integrator != Integrator::kSundials;
  OutputGrid grid(sc.sim.output_dt, t_end, m.sys, metrics, traj, view ? &*view : nullptr);
  // The exact hold's μ is μ̄ already; an integrator's (a factory's too: it
  // gets the same options) is error-controlled only if its error test covers
  // the algebraic rows.
  if (sc.contact.eps == 0.0 && !exact_hold && !sim_detail::tests_algebraic_rows(sc))
    grid.settle_slip(m.plant);
  if (!cp.sampled() || rec.outcome != Outcome::kOk) grid.sample_until(0.0, nullptr, y, true);
  if (rec.outcome != Outcome::kOk) {
    metrics.finish(rec);
    rec.cpu_seconds = sim_detail::thread_cpu_seconds() - cpu0;
    return rec;
  }

  std::unique_ptr<Stepper> stepper =
      factory      ? (*factory)(m.sys, stepper_options(sc))
      : exact_hold ? make_rigid_hold_stepper(m.sys, stepper_options(sc))
                   : make_stepper(sc.sim.integrator, m.sys, stepper_options(sc));
  stepper->restart(0.0, y);
  double t = 0.0;
  const Verdict verdict =
      cp.sampled()
          ? sim_detail::run_sampled(sc, path, m.plant, m.controller, m.sys, *stepper, grid, *view,
                                    t_end, cpu0, y, t, rec)
          : ContinuousLoop(sc, path, m.sys, *stepper, grid, scheduled, t_end, cpu0).run(t, rec);
  sim_detail::finish_record(rec, verdict, t, metrics, *stepper, m.sys, sc.sim.integrator, cpu0);
  return rec;
}

}  // namespace

RunRecord simulate(const Scenario& sc, Trajectory* traj) {
  return simulate_with(sc, traj, RhsFault(), nullptr);
}

RunRecord simulate(const Scenario& sc, Trajectory* traj, const RhsFault& fault) {
  return simulate_with(sc, traj, fault, nullptr);
}

RunRecord simulate(const Scenario& sc, Trajectory* traj, const StepperFactory& factory) {
  return simulate_with(sc, traj, RhsFault(), &factory);
}

}  // namespace slipbench
