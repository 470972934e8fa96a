// The closed loop: plant (docs/MODEL.md 3) driven by the computed-torque
// controller (docs/MODEL.md 6) on a *frozen* projection branch, as the system an
// integrator sees: E ẏ = f(t, y), y ∈ R^10 (t enters only through a
// moving-reference law, docs/MODEL.md 5b).
//
// The closed-loop right-hand side is only piecewise smooth (docs/MODEL.md 6a): it
// jumps where the projection changes branch. The branch is therefore a mode
// held fixed during a step (all stages use the same, smoothly extended
// piece); the simulation driver detects a change of branch after each
// accepted step, locates it on the dense output and restarts there. The
// moving reference's piece (ref_branch) is a mode of the same kind, switched
// at scheduled times.
//
// Not thread-safe (it counts evaluations and records flags, and caches the
// last exact ∂f/∂t): use one per run. Its const methods (control,
// natural_mode, consistent, restart_state, fast_time_constant) only read.
// Units: SI (t in s; the state as plant.hpp lays it out).
#pragma once

#include <Eigen/Core>
#include <array>
#include <functional>
#include <utility>

#include "slipbench/model/controller.hpp"
#include "slipbench/model/path.hpp"
#include "slipbench/model/plant.hpp"
#include "slipbench/study/scenario.hpp"

namespace slipbench {

/// Test seam for numerical faults that no study key can provoke (a plant
/// whose right-hand side goes non-finite): called on f after every
/// evaluation of ClosedLoop::rhs, which the Jacobian, both integrators and
/// IDA's residual all go through. tests/sim/fault_test.cpp uses it.
using RhsFault = std::function<void(const State& y, State& f)>;

/// The closed-loop system E ẏ = f(t, y) an integrator steps (the System of
/// rosenbrock.hpp), on frozen modes; see the top of this file.
class ClosedLoop {
 public:
  static constexpr int N = 10;
  using Vec = State;
  using Mat = Eigen::Matrix<double, 10, 10>;

  /// Lifetimes: keeps pointers to `plant`, `controller` and `path` (not
  /// copies); all three must outlive the ClosedLoop and every Stepper made
  /// for it (make_stepper). `plant` and `path` should be the ones
  /// `controller` was built with: rhs() integrates `plant` under the torque
  /// the controller computes from its own plant and path, and path() only
  /// reports `path`. E(ε) and whether the law is time-dependent are read once
  /// here. Never throws.
  ClosedLoop(const Plant& plant, const Controller& controller, const Path& path);

  /// Freezes the projection branch and the warm-start arc length.
  void set_branch(int branch, double s_hint) {
    branch_ = branch;
    s_hint_ = s_hint;
  }
  int branch() const { return branch_; }
  /// Freezes the saturation mode (see SatMode).
  void set_sat_mode(const SatMode& m) { sat_ = m; }
  const SatMode& sat_mode() const { return sat_; }
  double s_hint() const { return s_hint_; }
  /// Freezes the moving reference's branch (docs/MODEL.md 5b intervals).
  void set_ref_branch(int b) { ref_branch_ = b; }
  int ref_branch() const { return ref_branch_; }
  /// True if f depends on t (a moving-reference law, under continuous
  /// control).
  bool time_dependent() const { return time_dependent_ && !held_; }
  /// Sampled-data control (docs/MODEL.md 6c): holds the wheel torques at u
  /// between samples, so that f(t, y) = plant f(y, u) with ∂u/∂y = 0 and no
  /// t-dependence, and the slow manifold is the one of u (for the rest of
  /// the ClosedLoop's life: a run is sampled or continuous throughout).
  void hold_torque(const Vec2& u) {
    held_ = true;
    u_held_ = u;
    prep_.valid = false;
  }
  /// Whether hold_torque() was called, and the torque it holds.
  bool held() const { return held_; }
  const Vec2& held_torque() const { return u_held_; }

  /// f(t, y) of E ẏ = f(t, y) with u = controller(t, y) on the frozen modes.
  void rhs(double t, const State& y, State& f);
  /// Installs the test seam (empty: none, the default).
  void set_rhs_fault(RhsFault fault) {
    fault_ = std::move(fault);
    prep_.valid = false;
  }
  /// How jacobian() and time_derivative() are computed (sim.jacobian).
  void set_jacobian_method(JacobianKind m) {
    jac_method_ = m;
    prep_.valid = false;
  }
  JacobianKind jacobian_method() const { return jac_method_; }

  /// ∂f/∂y at (t, y) on the frozen modes; f = f(t, y) (used by the
  /// finite-difference method only).
  void jacobian(double t, const State& y, const State& f, Mat& J);
  /// f = f(t, y) and J = ∂f/∂y together, as rhs() then jacobian() would give
  /// them, bit for bit (tests/sim/jacobian_test.cpp). With the exact
  /// method under continuous control, one evaluation: the law's jets carry
  /// the commands' values and rates, so f costs the plant's rhs only; it is
  /// counted in rhs_evals() all the same (f is evaluated). The Rosenbrock
  /// methods call it at the start of each step.
  void rhs_and_jacobian(double t, const State& y, State& f, Mat& J);
  /// What prepare_step() tells of its point: the saturation the raw
  /// commands call for (natural_mode's) and whether a command is NaN
  /// (control(t, y, false).singular's), from the same values: the
  /// Jacobian's jets carry them bit for bit (dual.hpp).
  struct Prepared {
    SatMode natural;
    bool singular = false;
  };
  /// rhs_and_jacobian at (t, y) with the warm-start arc length `s_hint` on
  /// the current branch and modes, ahead of the step that will start there:
  /// kept for that call, which then costs two copies if it comes next with
  /// the same point, s_hint and modes, bit for bit (else it evaluates). The
  /// simulator's accepted point needs the natural mode and the NaN check,
  /// and the next RODAS-type step's f and J: one law evaluation for the three.
  /// rhs_evals() counts the evaluation where rhs_and_jacobian uses it, not
  /// here: one per step start, as without it.
  Prepared prepare_step(double t, const State& y, double s_hint);
  /// ∂f/∂t at (t, y) for a time-dependent law; false (ft untouched)
  /// otherwise. The Rosenbrock stages need it. After jacobian() at the same
  /// (t, y) the exact method reuses that evaluation.
  bool time_derivative(double t, const State& y, const State& f, State& ft);
  /// The forward-difference versions, whatever the method.
  void jacobian_fd(double t, const State& y, const State& f, Mat& J);
  bool time_derivative_fd(double t, const State& y, const State& f, State& ft);
  /// Diagonal of E(ε).
  const State& mass() const { return mass_; }

  /// The controller's view of (t, y) on the frozen modes; `metrics` = false
  /// skips the paper's e2, e3, V (Controller::evaluate).
  ControlOutput control(double t, const State& y, bool metrics = true) const;
  /// The same with the saturation the raw commands call for at (t, y) on
  /// another branch (the mode a restart there starts with).
  SatMode natural_mode(double t, const State& y, int branch, double s_hint) const;
  /// At ε = 0: y with μ replaced by the quasi-steady slip μ̄ (a consistent
  /// initial value of the DAE); otherwise y unchanged.
  State consistent(double t, const State& y) const;
  /// The state to restart from after a branch switch: consistent() at ε = 0,
  /// and also for ε > 0 when the slip's boundary layer is shorter than
  /// kLayerSnap seconds (see fast_time_constant): such a layer is invisible
  /// at any output resolution, jumping it changes the slow state by O(ε)
  /// (Tikhonov), and resolving it would force steps of its own length.
  /// Never for a saturating contact law (docs/MODEL.md 3b): its slip leaves
  /// the fast time scale where it saturates, and the linear law's manifold
  /// is not its own; the integrator resolves the layer.
  State restart_state(double t, const State& y) const;
  /// Slowest time constant of the boundary layer at y: 1/|λ| for the fast
  /// eigenvalue of least magnitude of −(AᵀM⁻¹A)K0(AᵀA)/(ε(δ+V_w)) (docs/MODEL.md 3,
  /// Condition 2). ∞ at ε = 0 is not used (the layer is then instantaneous).
  double fast_time_constant(const State& y) const;
  /// Forward differences (sim.jacobian = fd): the increment of y_j is
  /// kSqrtEps · max(|y_j|, kFdScale[j]), √(machine ε) for a first-order
  /// quotient, with the state's natural magnitudes as the floor: poses
  /// O(1 m, 1 rad), speeds O(0.01–0.1 m/s, rad/s), slips μ O(1e-3). The
  /// increment of t is kSqrtEps · max(|t|, kFdTimeScale) (the reference's
  /// time scales are path lengths / v*: seconds at least).
  static constexpr double kSqrtEps = 1.4901161193847656e-08;  ///< √(2^−52)
  static constexpr std::array<double, N> kFdScale = {1, 1, 1, 1, 1, 1e-2, 1e-2, 1e-3, 1e-3, 1e-3};
  static constexpr double kFdTimeScale = 1.0;  ///< [s]
  static constexpr double kLayerSnap = 1e-6;   ///< [s]

  const Plant& plant() const { return *plant_; }
  const Path& path() const { return *path_; }

  long rhs_evals() const { return rhs_evals_; }
  /// True if some evaluation at a finite state since the last clear produced
  /// a NaN command.
  bool singular_seen() const { return singular_; }
  void clear_singular() { singular_ = false; }

 private:
  /// y with μ replaced by the quasi-steady slip μ̄ for the torque at (t, y).
  State on_slow_manifold(double t, const State& y) const;
  EvalPoint at(double t) const { return {t, branch_, s_hint_, ref_branch_}; }

  const Plant* plant_;
  const Controller* controller_;
  const Path* path_;
  State mass_;
  int branch_ = 0;
  double s_hint_ = 0;
  int ref_branch_ = 0;
  bool time_dependent_ = false;
  bool held_ = false;  // hold_torque(): sampled-data control
  Vec2 u_held_ = Vec2::Zero();
  SatMode sat_;
  long rhs_evals_ = 0;
  bool singular_ = false;
  RhsFault fault_;
  JacobianKind jac_method_ = JacobianKind::kExact;  // sim.jacobian's default
  // What an evaluation depends on besides (t, y): the frozen modes and the
  // foot's warm start. The key of both caches below.
  struct Modes {
    int branch = 0;
    double s_hint = 0;
    int ref_branch = 0;
    SatMode sat;
    bool operator==(const Modes&) const = default;
  };
  Modes modes() const { return {branch_, s_hint_, ref_branch_, sat_}; }
  // The exact method's ∂f/∂t from the last exact Jacobian, at (jac_t_, jac_y_)
  // on jac_modes_.
  bool ft_cached_ = false;
  double jac_t_ = 0;
  Modes jac_modes_;
  State jac_y_, ft_cache_;
  /// Whether ft_cache_ is for (t, y) on the current modes.
  bool ft_cache_is(double t, const State& y) const {
    return ft_cached_ && t == jac_t_ && y == jac_y_ && modes() == jac_modes_;
  }
  State ytmp_, ftmp_;
  // prepare_step()'s evaluation and the point and modes it is for.
  struct PreparedStep {
    bool valid = false;
    double t = 0;
    Modes modes;
    bool singular = false;  // c.singular, for singular_ on use
    State y, f;
    Mat J;
  } prep_;
  /// The exact J at (t, y) on the current modes, with the ControlJacobian
  /// `c` it came from, and the ∂f/∂t cache; returns the kinematics it took,
  /// for the plant's rhs at the same point (evaluate_both).
  Kinematics exact_jacobian(double t, const State& y, Mat& J, ControlJacobian& c);
  /// f and J at (t, y) (rhs_and_jacobian), with the ControlJacobian's flags.
  void evaluate_both(double t, const State& y, State& f, Mat& J, ControlJacobian& c);
};

}  // namespace slipbench
