// The tracking-law seam (docs/MODEL.md 5b): the kinematic command (vn_c, ω_c)
// may come from any registered law; everything after it is shared by every
// law: saturation (docs/MODEL.md 5), the computed torque with the AD derivative
// d/dt v_c and k_v (docs/MODEL.md 6), the plant, the events and the metrics.
//
// A law is a struct with
//   static constexpr const char* kName;          // the controller.law value
//   static constexpr bool kMovingReference;      // see TrackingLaw
//   static constexpr bool kTimeDependent;        // the command reads LawInput::t
//   template <class T>
//   static Command<T> command(const ControllerParams&, const LawInput<T>&);
// over any scalar T (double; Dual, whose tangent is d/dt along the motion,
// docs/MODEL.md 6; DualJet and PoseJet, the same with gradients for the exact Jacobian: write
// the law with the overloaded operators and sin, cos, tan, tanh, exp, sqrt,
// atan2, hypot, and branch only on value(x)), and is registered once: built-in laws by one line in
// src/model/laws/registry.cpp, others (a test's own law) with
// SLIPBENCH_REGISTER_LAW(Law) at namespace scope. Adding a law is one file
// and that line.
//
// Laws are parsed once into a LawId (an index into the registry): nothing in
// the simulation compares law names.
//
// Contract of a law's command: a pure function of (params, input), with no
// state of its own. It is called concurrently by a study's worker threads,
// at every right-hand side evaluation and integrator stage, so hidden state
// would be a data race and would make runs depend on thread count and step
// sequence (sampling.hpp's reproducibility contract). Units: LawInput and
// Command are SI (m, rad, s; docs/MODEL.md 4, 5b).
//
// Thread-safety of the registry: register_law() appends to it without a
// lock, so it may run only during static initialization (built-in laws and
// SLIPBENCH_REGISTER_LAW); afterwards the registry is read-only and
// law_names(), law_list(), find_law() and law() are safe from any thread.
// The LawId of a law registered outside registry.cpp depends on the order
// of static initialization (link order); only names are stored in files.
#pragma once

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "slipbench/model/dual.hpp"
#include "slipbench/model/path.hpp"

namespace slipbench {

/// Index of a registered law (law_names() order; pena2014 is 0).
using LawId = int;
/// The paper's law (docs/MODEL.md 5), the default: its singularities (cos α → 0,
/// |d| → R) name a failed step's outcome (simulation.cpp).
inline constexpr LawId kPena2014 = 0;

/// Design parameters of the kinematic and dynamic controllers (docs/MODEL.md
/// sections 5, 5b and 6; paper values as defaults).
struct ControllerParams {
  LawId law = 0;           ///< controller.law (default pena2014)
  double v_star = 0.0234;  ///< desired speed v* [m/s], > 0
  double k2 = 1.0;         ///< lateral gain [1/m]
  double k3 = 1.0;         ///< heading gain [1/m]
  double delta1 = 0.01;    ///< robustness smoothing δ1
  double R = 1e5;          ///< |κ| < 1/R, |d| < R (Assumption 4) [m]
  double xi = 1e-3;        ///< bound ξ on the lateral slip |σ1| (Assumption 1) [m/s]
  double kv = 1.0;         ///< velocity-error feedback k_v [1/s]; the paper: 0
  double vn_max = std::numeric_limits<double>::quiet_NaN();  ///< |vn_c| limit; NaN: 5·v*
  double omega_max = 2.0;                                    ///< |ω_c| limit [rad/s]
  bool rho_uses_slip = true;  ///< d/dt v_c along the actual q̇ (true) or along S v (false)
  // samson (docs/MODEL.md 5b).
  double k_d = 1.0;      ///< lateral gain [1/m²]
  double k_alpha = 2.0;  ///< heading gain [1/m]
  // kanayama (docs/MODEL.md 5b).
  double k_x = 1.0;    ///< longitudinal gain [1/s]
  double k_y = 1.0;    ///< lateral gain [1/m²]
  double k_psi = 2.0;  ///< heading gain [1/m]
  // The controller's model of the robot (docs/MODEL.md 6b): the inertias the
  // computed torque (30) uses in M̂; NaN (unset): the robot's own.
  double m_hat = std::numeric_limits<double>::quiet_NaN();   ///< m̂ [kg]
  double Ic_hat = std::numeric_limits<double>::quiet_NaN();  ///< Îc [kg·m²]
  double Iw_hat = std::numeric_limits<double>::quiet_NaN();  ///< Îw [kg·m²]
  // Sampled-data control (docs/MODEL.md 6c), read by the simulation driver.
  double rate = std::numeric_limits<double>::quiet_NaN();  ///< f [Hz]; NaN: continuous
  long delay = 0;                                          ///< n samples of delay (rate set)

  bool sampled() const { return !std::isnan(rate); }

  double vn_limit() const { return std::isnan(vn_max) ? 5.0 * v_star : vn_max; }
};

/// What a law may read at one evaluation, all in the scalar T.
template <class T>
struct LawInput {
  T t;              ///< time [s]
  T x1, x2;         ///< axle midpoint p [m]
  T psi;            ///< heading ψ = θ + π/2 [rad] (not wrapped)
  T s, d, alpha;    ///< projection on the active branch (docs/MODEL.md 4), α = wrap(ψ − γ)
  T kappa, dkappa;  ///< κ, κ' there as the controller uses them (κ = 0 on a vertex)
  /// The moving reference P(s_r(t)), s_r = s(0) + v*·t, on its interval's
  /// piece (docs/MODEL.md 5b); set only for a law with kMovingReference.
  PathPointT<T> ref{};
};

/// The unsaturated kinematic command.
template <class T>
struct Command {
  T vn, omega;  ///< forward speed [m/s] and yaw rate [rad/s]
};

/// The run-time face of a registered law. Implementations are stateless and
/// immutable: command() is const and reentrant.
class TrackingLaw {
 public:
  virtual ~TrackingLaw() = default;
  virtual const char* name() const = 0;
  /// True if the law tracks a reference point moving along the path at v*
  /// from s(0): the controller then fills LawInput::ref, the command depends
  /// on time (d/dt v_c gains ∂v_c/∂t, the integrators ∂f/∂t), and the
  /// simulator restarts where the reference crosses a piece start (docs/MODEL.md
  /// 5b's scheduled events).
  virtual bool moving_reference() const = 0;
  /// True if the command depends on time explicitly (a moving reference
  /// implies it): the integrators then take ∂f/∂t into account.
  virtual bool time_dependent() const = 0;
  virtual Command<double> command(const ControllerParams& p, const LawInput<double>& in) const = 0;
  virtual Command<Dual> command(const ControllerParams& p, const LawInput<Dual>& in) const = 0;
  /// The same with the gradient over (x1, x2, θ, t) of the command and of its
  /// rate: the closed loop's exact Jacobian (ClosedLoop::jacobian).
  virtual Command<DualJet> command(const ControllerParams& p,
                                   const LawInput<DualJet>& in) const = 0;
  /// The same over (x1, x2, θ) only, for a law that is not time_dependent().
  virtual Command<PoseJet> command(const ControllerParams& p,
                                   const LawInput<PoseJet>& in) const = 0;
};

/// Wraps a law struct (see the top of this file) as a TrackingLaw.
template <class Law>
class LawAdapter final : public TrackingLaw {
 public:
  const char* name() const override { return Law::kName; }
  bool moving_reference() const override { return Law::kMovingReference; }
  bool time_dependent() const override { return Law::kTimeDependent || Law::kMovingReference; }
  Command<double> command(const ControllerParams& p, const LawInput<double>& in) const override {
    return Law::template command<double>(p, in);
  }
  Command<Dual> command(const ControllerParams& p, const LawInput<Dual>& in) const override {
    return Law::template command<Dual>(p, in);
  }
  Command<DualJet> command(const ControllerParams& p, const LawInput<DualJet>& in) const override {
    return Law::template command<DualJet>(p, in);
  }
  Command<PoseJet> command(const ControllerParams& p, const LawInput<PoseJet>& in) const override {
    return Law::template command<PoseJet>(p, in);
  }
};

/// The registered laws' names, in LawId order.
std::vector<std::string> law_names();
/// "pena2014, samson, kanayama" (for messages).
std::string law_list();
/// The LawId of a name, or −1.
LawId find_law(const std::string& name);
/// The law of an id; throws std::out_of_range for an unregistered id. The
/// reference stays valid for the program's lifetime (laws have static
/// storage).
const TrackingLaw& law(LawId id);
/// Registers a law (static initialization only, before any study runs: the
/// registry is not locked). Returns its id; throws std::logic_error if the
/// name is taken. Keeps a pointer to `law`, which must live until the last
/// use of the registry: give it static storage (SLIPBENCH_REGISTER_LAW does).
LawId register_law(const TrackingLaw& law);

/// sin α / α, with value 1 and derivative 0 at 0 (docs/MODEL.md 5b): the series
/// below |α| < 1e-4, whose truncation error (α⁶/5040) is below rounding.
template <class T>
T sinc(const T& a) {
  using std::sin;
  if (std::abs(value(a)) < 1e-4) {
    const T a2 = a * a;
    return 1.0 - a2 * (1.0 / 6.0) + a2 * a2 * (1.0 / 120.0);
  }
  return sin(a) / a;
}

}  // namespace slipbench

/// Registers the law struct `Law` at static initialization (for laws outside
/// the library, e.g. a test's own law). The law object has static storage
/// (not the heap: it outlives every use, and leak checkers see no leak).
#define SLIPBENCH_REGISTER_LAW(Law)                                         \
  static const ::slipbench::LawAdapter<Law> slipbench_law_##Law;            \
  static const ::slipbench::LawId slipbench_law_id_##Law [[maybe_unused]] = \
      ::slipbench::register_law(slipbench_law_##Law)
