// The kinematic controller in curvilinear coordinates (docs/MODEL.md section 5,
// Lemma 1) and the computed-torque dynamic controller (docs/MODEL.md section 6).
//
// `kinematic_law<T>` is the closed-form law of section 5 over any scalar T:
// the command of controller.law = pena2014, and for every law the paper's
// errors e2, e3 and V that the metrics measure against Lemma 1's ball
// (docs/MODEL.md 5b). The command itself comes from the scenario's TrackingLaw
// (law.hpp); with T = Dual it also yields the exact rate of the command
// along the motion, which `Controller::evaluate` uses for d/dt v_c in
// (31)–(32).
// Thread-safety: Controller is immutable after construction; evaluate() and
// jacobian() are const and reentrant (the plant, the path and the law it
// points to are immutable too), so one Controller may serve several threads.
// Units: SI (m, rad, s, N·m; docs/MODEL.md 5 and 6).
#pragma once

#include <cmath>
#include <limits>

#include "slipbench/model/dual.hpp"
#include "slipbench/model/law.hpp"
#include "slipbench/model/path.hpp"
#include "slipbench/model/plant.hpp"

namespace slipbench {

/// The terms of the kinematic law at one point (before saturation).
template <class T>
struct KinematicTerms {
  T e2, e3;                   ///< transformed errors (e1 = s)
  T dh_ds, dh_dd, dh_dalpha;  ///< ∇h over (s, d, α)
  T Lg1h, Lg2h, Lg3h;         ///< Lie derivatives of h = e3 along g1, g2, g3
  T eta2;                     ///< η2
  T vn_c, omega_c;            ///< unsaturated commands (16), (20), (21)
};

/// docs/MODEL.md section 5 at (d, α, κ, κ'). Pure function; no saturation.
/// Needs R, v*, δ1 > 0 (ControllerParams); at its singularities (cos α = 0,
/// |d| → R, 1 − κd = 0: docs/MODEL.md 5.5) the terms are ±∞ or NaN, never
/// an exception.
template <class T>
KinematicTerms<T> kinematic_law(const ControllerParams& p, const T& d, const T& alpha,
                                const T& kappa, const T& dkappa) {
  using std::cos;
  using std::sin;
  using std::tan;
  using std::tanh;
  KinematicTerms<T> k;
  const double a = kPi / (2.0 * p.R);
  const double vs = p.v_star;
  const T c = 1.0 - kappa * d;
  const T sa = sin(alpha), ca = cos(alpha);
  const T t = sa / ca;  // tan α from the sincos the law needs anyway: no tan call
  const T e2 = tan(a * d) / a;
  const T e2p = 1.0 + (a * e2) * (a * e2);
  const T e2pp = 2.0 * a * a * e2 * e2p;
  const T z = p.xi * e2 * e2p / p.delta1;
  const T thz = tanh(z);
  const T phi1 = p.xi * e2p * thz;
  const T e3 = e2p * c * t + p.k2 * e2 + phi1 / vs;
  // ∂φ1/∂d = ξ e2'' tanh z + ξ e2' sech² z ∂z/∂d,  ∂z/∂d = ξ(e2'² + e2 e2'')/δ1.
  const T dz_dd = p.xi * (e2p * e2p + e2 * e2pp) / p.delta1;
  const T dphi1_dd = p.xi * e2pp * thz + p.xi * e2p * (1.0 - thz * thz) * dz_dd;
  const T one_t2 = 1.0 + t * t;
  k.dh_ds = e2p * t * (-(dkappa * d));
  k.dh_dd = e2pp * c * t - e2p * t * kappa + p.k2 * e2p + dphi1_dd / vs;
  k.dh_dalpha = e2p * c * one_t2;
  k.Lg1h = k.dh_ds + k.dh_dd * (c * t) - k.dh_dalpha * kappa;
  k.Lg2h = k.dh_dalpha;
  k.Lg3h = k.dh_ds * sa / c - k.dh_dd * ca - k.dh_dalpha * kappa * sa / c;
  const T phi2 = k.Lg3h;
  k.eta2 = -p.xi * phi2 * tanh(e3 * p.xi * phi2 / p.delta1) - p.k3 * e3 * vs - e2 * vs;
  k.vn_c = vs * c / ca;
  k.omega_c = (k.eta2 - vs * k.Lg1h) / k.Lg2h;
  k.e2 = e2;
  k.e3 = e3;
  return k;
}

/// +1 if raw > lim, −1 if raw < −lim, 0 otherwise (and for NaN, which the
/// caller classifies as singular_command); ±∞ saturates.
inline signed char saturation_sign(double raw, double lim) {
  if (std::isnan(raw)) return 0;
  return raw > lim ? 1 : (raw < -lim ? -1 : 0);
}

/// Which commands are clamped at their limits: −1 at −limit, +1 at +limit,
/// 0 not clamped. The onset or end of saturation is a jump of d/dt v_c (the
/// rate is 0 while clamped), so the simulator holds the mode fixed during a
/// step and restarts where it changes, as at a branch switch (docs/MODEL.md 6a).
struct SatMode {
  signed char v = 0, w = 0;
  bool operator==(const SatMode& o) const { return v == o.v && w == o.w; }
  bool operator!=(const SatMode& o) const { return !(*this == o); }
};

/// Everything the controller computes at one state, for the plant and for
/// the run metrics.
struct ControlOutput {
  double s = 0, d = 0, alpha = 0, kappa = 0;  ///< projection on the active branch
  /// The paper's errors and V = ½(e2²+e3²) (docs/MODEL.md 5) for every law; NaN
  /// where non-finite (e.g. cos α = 0 under samson), and NaN when the
  /// evaluation was asked for the plant only (metrics = false).
  double e2 = NAN, e3 = NAN, V = NAN;
  double vn_c = 0, omega_c = 0;           ///< saturated commands v_c
  double dvn_c = 0, domega_c = 0;         ///< d/dt v_c along the motion (+ ∂/∂t)
  double u1 = 0, u2 = 0;                  ///< wheel torques [N·m]
  bool sat_v = false, sat_omega = false;  ///< command saturated (as applied)
  SatMode natural;                        ///< the saturation the raw commands call for
  bool singular = false;                  ///< a command is NaN
};

/// Where and when the controller is evaluated: the modes a step holds fixed
/// (docs/MODEL.md 6a, 5b).
struct EvalPoint {
  double t = 0;        ///< time [s]
  int branch = 0;      ///< projection branch (Path::project)
  double s_hint = 0;   ///< the last accepted s (docs/MODEL.md 4)
  int ref_branch = 0;  ///< branch of the moving reference's interval (moving-reference laws)
};

/// The torques and their exact partial derivatives at one state on frozen
/// modes (Controller::jacobian): what the closed loop's Jacobian needs.
struct ControlJacobian {
  double u1 = 0, u2 = 0;               ///< wheel torques [N·m], as evaluate() gives them
  Eigen::Matrix<double, 2, 10> du_dy;  ///< ∂u/∂y
  Eigen::Vector2d du_dt;               ///< ∂u/∂t (0 unless the law is time-dependent)
  bool singular = false;               ///< a command or its rate is NaN
  /// A (saturated) command is NaN: ControlOutput::singular at the same point
  /// (the same values, dual.hpp).
  bool value_singular = false;
  /// The saturation the raw commands call for: ControlOutput::natural at
  /// the same point.
  SatMode natural;
};

/// The computed-torque law (30)–(32) on top of the scenario's kinematic law.
/// Lifetimes: keeps pointers to `plant` and `path` (not copies), which must
/// outlive it and every copy of it (a copy shares them); the law it points
/// to lives in the registry for the program's lifetime (law.hpp).
class Controller {
 public:
  /// Copies `params`. Throws std::out_of_range if params.law is not a
  /// registered law.
  Controller(const ControllerParams& params, const Plant& plant, const Path& path);

  const ControllerParams& params() const { return p_; }
  /// The controller's model of the inertias (docs/MODEL.md 6b): M̂ =
  /// diag(m̂, m̂, Îc, Îw, Îw), the robot's own where a hat is unset, and
  /// SᵀM̂S. The computed torque (30) uses these; the plant keeps its M.
  const Vec5& M_hat() const { return Mhat_; }
  const Eigen::Matrix2d& StMS_hat() const { return StMShat_; }
  const TrackingLaw& tracking_law() const { return *law_; }
  /// s(0) of a moving reference: the start point's arc length, 0 (docs/MODEL.md 5b).
  static constexpr double kRefS0 = 0.0;
  /// The moving reference's arc length s_r(t) = s(0) + v*·t.
  double ref_s(double t) const { return kRefS0 + p_.v_star * t; }

  /// Evaluates the controller at state y and the modes of `at`. The command
  /// rate is taken along the actual q̇ (slip included) if rho_uses_slip, else
  /// along S(θ) v, plus ∂/∂t for a time-dependent law. With `frozen`, the
  /// commands are clamped as that mode says (an unclamped command may pass
  /// its limit until the mode is switched); without it, as the raw values
  /// call for. `metrics` = false skips e2, e3, V (the plant needs only u).
  /// `rate`, if given, is the direction q̇ of d/dt v_c instead (sampled-data
  /// control, docs/MODEL.md 6c: the controller acts on a measured pose, the
  /// rate is the true q̇ or S(θ̃) ṽ).
  ControlOutput evaluate(const State& y, const EvalPoint& at, const SatMode* frozen = nullptr,
                         bool metrics = true, const Vec5* rate = nullptr) const {
    return evaluate(y, plant_->kinematics(y), at, frozen, metrics, rate);
  }
  /// The same with y's kinematic terms given: `k` must be the plant's
  /// kinematics(y) (the closed loop computes them once for the controller
  /// and the plant).
  ControlOutput evaluate(const State& y, const Kinematics& k, const EvalPoint& at,
                         const SatMode* frozen, bool metrics, const Vec5* rate = nullptr) const;
  /// u and its exact derivatives ∂u/∂y, ∂u/∂t at (y, at) with the commands
  /// clamped as `frozen` says (required: the Jacobian is taken on the frozen
  /// modes the integrator steps on). The law is evaluated once in DualJet
  /// numbers: the gradient over (x1, x2, θ, t) of v_c and of d/dt v_c (in
  /// PoseJet numbers, over the pose alone, for a law that is not
  /// time_dependent(): ∂u/∂t is then zero); the rate's dependence on v (and
  /// μ) through q̇ is linear and added by the chain rule. Equals evaluate()'s
  /// u to rounding.
  ControlJacobian jacobian(const State& y, const EvalPoint& at, const SatMode& frozen) const {
    return jacobian(y, plant_->kinematics(y), at, frozen);
  }
  /// The same with `k` = the plant's kinematics(y) given (as evaluate).
  ControlJacobian jacobian(const State& y, const Kinematics& k, const EvalPoint& at,
                           const SatMode& frozen) const;
  /// At t = 0 on `branch` (the reference on its start interval).
  ControlOutput evaluate(const State& y, int branch, double s_hint,
                         const SatMode* frozen = nullptr) const {
    return evaluate(y, EvalPoint{0.0, branch, s_hint, path_->branch_at(kRefS0)}, frozen);
  }

 private:
  /// The unsaturated command at pose (x1, x2, θ) and time t over any scalar.
  template <class T>
  Command<T> command_at(const T& x1, const T& x2, const T& theta, const T& t, const EvalPoint& at,
                        Foot<T>* foot, T* alpha) const;
  /// The command in nested dual numbers with K lanes (dual.hpp: DualJet's
  /// 4, or PoseJet's 3 without t), the pose seeded with the rate direction
  /// qd and its θ-derivative dqd_dth.
  template <int K>
  Command<DualT<Jet<K>>> command_jets(const State& y, const EvalPoint& at, const Vec5& qd,
                                      const Vec5& dqd_dth) const;

  ControllerParams p_;
  const Plant* plant_;
  const Path* path_;
  const TrackingLaw* law_;
  Vec5 Mhat_;
  Eigen::Matrix2d StMShat_;
};

}  // namespace slipbench
