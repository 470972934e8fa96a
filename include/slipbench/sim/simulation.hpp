// One closed-loop run: scenario → run record (+ optional trajectory).
//
// Algorithm (docs/MODEL.md 4–6a, 5b, docs/INTERFACE.md "/runs fields"):
//   build the path (random splines from the run's own stream);
//   start at P(0) + d0 N(0), ψ0 = γ(0) + alpha0, v(0) = v_c(q(0)),
//     μ(0) = 0 (ε > 0) or μ̄ (ε = 0);
//   repeat (the driver loop): one accepted integrator step on the frozen
//     modes, never past the next scheduled event;
//     event sources: if the projection branch or a saturation mode at the
//     step's end differs (state events), locate the first change on the
//     dense output by bisection and cut the step there; a step that ends at
//     a scheduled time (the moving reference of a law such as kanayama
//     crossing a piece start) ends its interval there; either way switch
//     the mode and restart the integrator (no step straddles a
//     discontinuity);
//     sample the output grid t_k = k·output_dt inside the committed part
//     from dense output;
//     monitors: tube exit (located like an event), divergence, singular
//     command, chattering, and the step and CPU budgets end the run;
//   until t_end or an outcome other than ok.
// Metrics are computed on the output grid only, so they do not depend on the
// integrator's step sequence.
//
// Thread-safety: simulate() is reentrant; each call owns all its state and
// only reads the law registry (law.hpp), so runs may go on in parallel (the
// study engine runs one per worker thread). Units: SI, as docs/MODEL.md 8
// and docs/INTERFACE.md 4.3 state for each metric.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "slipbench/model/path.hpp"
#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/stepper.hpp"
#include "slipbench/study/scenario.hpp"

namespace slipbench {

/// Outcomes of a run (docs/MODEL.md 9).
enum class Outcome {
  kOk,
  kLeftTube,
  kDiverged,
  kNonFinite,
  kIntegratorFailure,
  kStepLimit,
  kSingularCommand,
  kInvalidScenario,
  /// Sliding on a projection switching surface (a corner's bisector or wedge
  /// edge): the discontinuous closed loop has no classical solution there and
  /// an event-driven integrator would switch without end (Zeno). Declared
  /// when 50 branch switches fall within 20 cm of nominal travel.
  kChattering,
  /// The run used more than sim.max_cpu_seconds of its thread's CPU time (a
  /// runaway corner of a study, e.g. a huge gain making every step tiny).
  /// The one outcome that depends on the machine: such a run is stopped,
  /// recorded, and not reproducible by replay (sim.max_steps is the
  /// reproducible cap).
  kTimeLimit,
};
const char* outcome_name(Outcome o);
/// All outcome names in enum order.
const std::vector<std::string>& outcome_names();
/// The outcome of a name (outcome_names()); throws std::invalid_argument.
Outcome outcome_from_name(const std::string& name);

/// The metrics of one run (docs/MODEL.md 8; docs/INTERFACE.md "/runs fields"). NaN where
/// undefined.
struct RunRecord {
  Outcome outcome = Outcome::kOk;
  std::string message;  ///< detail of a failure (not stored in /runs)
  double r_star = NAN;  ///< Lemma 1 radius sqrt(2ρδ1/(min(k2,k3) v*))
  double d_star = NAN;  ///< (2R/π) atan(π r*/(2R)): |d| bound inside the ball
  double e_ult = NAN, bound_ratio = NAN, envelope_ratio = NAN;
  double d_max = NAN, d_ult = NAN, alpha_ult = NAN, speed_err_ult = NAN;
  /// d_ult / d_star (docs/MODEL.md 5b): the law-neutral lateral bound ratio.
  double d_bound_ratio = NAN;
  double corner_dev = NAN;
  double slip_lat_max = NAN, slip_max = NAN;
  bool assumption1_held = false;
  bool assumption4_held = false;  ///< |κ| < 1/R on the whole path (docs/MODEL.md 5)
  double path_kappa_max = NAN;    ///< max |κ| of the path (∞ with a sharp vertex)
  /// The path's curvature class (Path::smoothness): which Lemma 1 statistics
  /// the run enters in a report.
  Smoothness path_smoothness = Smoothness::kSmooth;
  /// V(0)e^(−2c0 t_ult) / (ρδ1/c0): the envelope's transient term at the start
  /// of the ultimate window, relative to the ball (> 0.01: unconverged).
  double transient_ratio = NAN;
  double sat_fraction = NAN, u_max = NAN;
  /// docs/MODEL.md 3b (NaN for the linear law): max over output samples of
  /// max_i |F_i| / F_max,i; and (magic only) the share of output samples at
  /// which some |x_i| is beyond the tyre curve's peak.
  double friction_use_max = NAN, beyond_peak_fraction = NAN;
  double t_end = NAN;  ///< the horizon actually used (from sim.laps if set)
  double path_length = NAN;
  double t_reached = 0;
  long steps = 0, rejected_steps = 0, rhs_evals = 0, jac_evals = 0;
  long branch_switches = 0;  ///< restarts at projection-branch changes
  long time_events = 0;      ///< restarts at scheduled times (docs/MODEL.md 5b reference pieces)
  double cpu_seconds = 0;
};

/// Columns of the trajectory (docs/INTERFACE.md "Trajectory file"). The last
/// three (docs/MODEL.md 6c) are the controller's last pose measurement: the
/// true pose under continuous control.
inline constexpr std::size_t kTrajectoryWidth = 26;
inline constexpr std::array<const char*, kTrajectoryWidth> kTrajectoryColumns = {
    "t",       "x1",  "x2", "theta", "phi1",  "phi2",    "vn",      "omega",     "mu1",
    "mu2",     "mu3", "s",  "d",     "alpha", "e2",      "e3",      "V",         "vn_c",
    "omega_c", "u1",  "u2", "y1",    "y2",    "x1_meas", "x2_meas", "theta_meas"};
/// The columns that trajectory files written before 0.5 lack (NaN when read).
inline constexpr std::size_t kTrajectoryColumnsBefore05 = 23;

/// Trajectory on the output grid, one row per grid point.
struct Trajectory {
  std::vector<std::array<double, kTrajectoryWidth>> rows;
};

/// Lemma 1's ρ = W₀(1/e) (Boost.Math), the root of ρ = e^−(ρ+1).
double lemma1_rho();

/// Lemma 1's radius r* = sqrt(2ρδ1 / c0), c0 = min(k2, k3)·v* (docs/MODEL.md 5.4).
double lemma1_r_star(const ControllerParams& c);

/// Builds the scenario's path. Random splines are drawn from the run's own
/// stream (Scenario::stream_seed); returns std::nullopt with `why` set when
/// no valid spline exists after 1000 draws, or when a path factory refuses
/// the parameters (outcome invalid_scenario). Never throws.
std::optional<Path> build_path(const Scenario& sc, std::string& why);

/// Max |κ| of the scenario's path: 1/radius, 1/fillet (∞ for a sharp
/// rhombus), 0 for a line, sampled for a spline.
double path_max_kappa(const Scenario& sc, const Path& path);

/// The simulation driver's fixed tuning (not study keys: changing one
/// changes outcomes, so they are part of the model of a run, MODEL.md 6–7).
/// Units as stated; all are the defaults simulate() uses.
struct DriverTuning {
  /// Largest step as a share of the time to cross one projection window
  /// (sim.projection_window / v*), so that a branch switch is never stepped
  /// over and back; never below sim.output_dt. [1]
  double h_max_window_fraction = 0.25;
  /// Chattering: kZenoSwitches mode switches within zeno_travel of nominal
  /// travel (zeno_travel / v* seconds) is sliding on a switching surface.
  static constexpr int kZenoSwitches = 50;
  double zeno_travel = 0.2;  ///< [m]
  /// Stall: less than stall_progress · t_end of progress in stall_window step
  /// attempts (accepted + rejected) ends the run like a step underflow.
  /// Counted in attempts, so reproducible.
  long stall_window = 20000;
  double stall_progress = 1e-7;  ///< [1] (a share of t_end)
  /// Diverged: |vn| or |ω| beyond this multiple of its command limit. [1]
  double divergence_factor = 10.0;
  /// Event location by bisection on the dense output: at most this many
  /// halvings, down to a bracket of event_rel_width · max(1, t). [1]
  int event_bisections = 200;
  double event_rel_width = 1e-13;
  /// A failed step of the pena2014 law is put on one of its singularities
  /// (outcome singular_command) when, at the failure: |d| < vertex_d at a
  /// sharp vertex [m]; |cos α| < cos_alpha_min; 1 − κd < c_min; or |d| >
  /// d_over_R · R. [1 unless stated]
  double vertex_d = 1e-6;
  double cos_alpha_min = 1e-3;
  double c_min = 1e-3;
  double d_over_R = 0.99;
};

/// Runs one closed-loop simulation of `sc`, which must have passed
/// finalize_scenario (scenario_at, scenario_for and fixed_scenario return
/// such scenarios). Never throws for numerical trouble: every failure
/// becomes the record's outcome. Throws IntegratorError if SUNDIALS refuses
/// a call (sim.integrator = sundials; a study records it as
/// integrator_failure) and std::out_of_range for an unregistered
/// controller.law id. `traj` (optional) receives the output-grid
/// trajectory: its rows are appended (pass an empty one).
RunRecord simulate(const Scenario& sc, Trajectory* traj = nullptr);
/// The same with the test seam `fault` installed on the closed loop
/// (closed_loop.hpp), for tests of the fault classification only. An
/// exception thrown by `fault` propagates.
RunRecord simulate(const Scenario& sc, Trajectory* traj, const RhsFault& fault);

/// Makes the integrator of a run (never null) for its closed loop, which
/// outlives the stepper, with the driver's options (tolerances from
/// sim.rtol/atol, the driver's h_max, sim.max_steps).
/// make_stepper(sc.sim.integrator, ...) is the one simulate() uses.
using StepperFactory =
    std::function<std::unique_ptr<Stepper>(ClosedLoop& sys, const StepperOptions& opt)>;
/// The same run with the integrator `factory` makes instead of
/// sc.sim.integrator's: a seam for benchmarks and tests only (the
/// work-precision benchmark, benchmarks/wp.cpp, drives other libraries'
/// steppers through it, so that every method runs the same driver, events
/// and right-hand side). Everything else is as simulate(sc, traj): the
/// record's rhs_evals still follows sc.sim.integrator's rule (rosenbrock:
/// every ClosedLoop::rhs call, which is also every call a stepper of
/// another library makes). An exception thrown by `factory` propagates.
RunRecord simulate(const Scenario& sc, Trajectory* traj, const StepperFactory& factory);

}  // namespace slipbench
