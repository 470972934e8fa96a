#include "slipbench/model/controller.hpp"

namespace slipbench {

namespace {
Dual apply_sat(const Dual& raw, double lim, signed char mode) {
  return mode == 0 ? raw : Dual(mode * lim, 0.0);
}

/// The rate direction of (32): q̇ = S v, or the actual S v + ε A μ if the
/// rate is taken along the actual motion (the plant's own q̇, in `k`).
Vec5 rate_direction(const State& y, const Kinematics& k, bool with_slip) {
  if (with_slip) return k.qd;
  return k.S * y.segment<2>(kVn);
}

// Controller::jacobian's terms, by concern: the commands and their rates
// from the law's DualJet numbers, and the computed torque's velocity term.
// They run once per integrator step: every matrix is fixed-size, on the
// stack, and the results are written through references (no allocation).

using Mat2y = Eigen::Matrix<double, 2, 10>;  // a derivative of 2 values in y

/// Per command (v_n, ω): v_c and its rate r = d/dt v_c along the motion,
/// with their derivatives in y and t.
struct CommandTerms {
  Eigen::Vector2d vc, r;
  Eigen::Vector2d dvc_dt, dr_dt;
  Mat2y dvc, dr;
  SatMode natural;  ///< from the raw commands, as evaluate() finds it
};

/// `c` from the law's command `k`, taken in nested dual numbers over
/// (x1, x2, θ) and, with K = 4 lanes, t (dual.hpp) with the rate seeded along
/// q̇. A command `frozen` clamps is the constant ±limit: its derivatives and
/// rate are zero. The rate's dependence on v (and μ, with slip) is through
/// q̇, linear: added here by the chain rule with S and A, which give q̇'s
/// pose rows. Without the t lane (a law that does not read t) the t
/// derivatives are zero.
template <int K>
void command_terms(const Command<DualT<Jet<K>>>& k, const SatMode& frozen, const double lim[2],
                   const Mat52& S, const Mat53& A, double eps, bool with_slip, CommandTerms& c) {
  c.dvc = Mat2y::Zero();
  c.dr = Mat2y::Zero();
  c.dvc_dt = Eigen::Vector2d::Zero();
  c.dr_dt = Eigen::Vector2d::Zero();
  const DualT<Jet<K>>* cmd[2] = {&k.vn, &k.omega};
  const signed char mode[2] = {frozen.v, frozen.w};
  c.natural = {saturation_sign(k.vn.v.val(), lim[0]), saturation_sign(k.omega.v.val(), lim[1])};
  for (int i = 0; i < 2; ++i) {
    const DualT<Jet<K>>& q = *cmd[i];
    if (mode[i] != 0) {
      c.vc[i] = mode[i] * lim[i];
      c.r[i] = 0.0;
      continue;
    }
    c.vc[i] = q.v.val();
    c.r[i] = q.d.val();
    const int pose[3] = {kX1, kX2, kTheta};
    const int jet_of[3] = {kJetX1, kJetX2, kJetTheta};
    Eigen::RowVector3d grad;  // ∂v_c/∂(x1, x2, θ)
    for (int j = 0; j < 3; ++j) {
      grad[j] = q.v.grad(jet_of[j]);
      c.dvc(i, pose[j]) = grad[j];
      c.dr(i, pose[j]) = q.d.grad(jet_of[j]);
    }
    if constexpr (K > kJetT) {
      c.dvc_dt[i] = q.v.grad(kJetT);
      c.dr_dt[i] = q.d.grad(kJetT);
    }
    // r = ∇_p v_c · q̇[0..2] + ∂v_c/∂t, q̇ linear in v (and μ).
    c.dr.block<1, 2>(i, kVn) = grad * S.topRows<3>();
    if (with_slip) c.dr.block<1, 3>(i, kMu1) = eps * (grad * A.topRows<3>());
  }
}

/// g = Sᵀ M̂ Ṡ v with Ṡ = ω ∂S/∂θ (30), and its derivatives in y: it depends
/// on θ and v only (columns kTheta, kVn, kOmega; the others are zero). M̂ is
/// the controller's model of the inertias (docs/MODEL.md 6b), not the plant's.
void velocity_term(const Trig& tr, const Mat52& S, const Mat52& dS, const Vec5& Md,
                   const Eigen::Vector2d& v, Eigen::Vector2d& g, Mat2y& dg) {
  const Vec5 a = dS * v;
  // Written as evaluate() writes it (Eigen folds the scalar into the
  // product), so that g is evaluate()'s bit for bit: rhs_and_jacobian's f
  // is rhs()'s (closed_loop.hpp).
  const Vec5 Sdot_v = v[1] * (dS * v);
  g = S.transpose() * Md.cwiseProduct(Sdot_v);
  const Mat52 ddS = matrix_ddS(tr);
  dg = Mat2y::Zero();
  dg.col(kTheta) =
      dS.transpose() * Md.cwiseProduct(Sdot_v) + S.transpose() * Md.cwiseProduct(v[1] * (ddS * v));
  dg.col(kVn) = S.transpose() * Md.cwiseProduct(v[1] * dS.col(0));
  dg.col(kOmega) = S.transpose() * Md.cwiseProduct(a + v[1] * dS.col(1));
}
}  // namespace

Controller::Controller(const ControllerParams& params, const Plant& plant, const Path& path)
    : p_(params), plant_(&plant), path_(&path), law_(&law(params.law)) {
  // docs/MODEL.md 6b. Without hats these are the plant's own bits (the same
  // products in the same order as Plant's constructor), so the default run
  // is unchanged.
  const RobotParams& rb = plant.robot();
  const auto or_true = [](double hat, double truth) { return std::isnan(hat) ? truth : hat; };
  const double m = or_true(params.m_hat, rb.m), Ic = or_true(params.Ic_hat, rb.Ic),
               Iw = or_true(params.Iw_hat, rb.Iw);
  Mhat_ << m, m, Ic, Iw, Iw;
  const Mat52 S = matrix_S(0.0, rb);
  StMShat_ = S.transpose() * Mhat_.asDiagonal() * S;
}

template <class T>
Command<T> Controller::command_at(const T& x1, const T& x2, const T& theta, const T& t,
                                  const EvalPoint& at, Foot<T>* foot, T* alpha_out) const {
  const Foot<T> f = path_->foot<T>(at.branch, x1, x2, at.s_hint);
  // α = wrap(ψ − γ), ψ = θ + π/2; wrapping shifts by a constant, so the
  // derivative parts are untouched.
  const T psi = theta + 0.5 * kPi;
  const T raw = psi - f.gamma;
  const T alpha = raw + (wrap_angle(value(raw)) - value(raw));
  LawInput<T> in{t, x1, x2, psi, f.s, f.d, alpha, f.kappa, f.dkappa};
  if (law_->moving_reference()) in.ref = path_->point_on<T>(at.ref_branch, kRefS0 + p_.v_star * t);
  if (foot) *foot = f;
  if (alpha_out) *alpha_out = alpha;
  return law_->command(p_, in);
}

ControlOutput Controller::evaluate(const State& y, const Kinematics& kin, const EvalPoint& at,
                                   const SatMode* frozen, bool metrics, const Vec5* rate) const {
  ControlOutput out;
  const Trig& tr = kin.tr;
  const double th = y[kTheta];
  const Eigen::Vector2d v = y.segment<2>(kVn);
  // The direction along which d/dt v_c is taken (32); time's own tangent is 1.
  const Mat52& S = kin.S;
  const Vec5 qd = rate ? *rate : rate_direction(y, kin, p_.rho_uses_slip && plant_->eps() != 0.0);

  const Dual x1(y[kX1], qd[0]), x2(y[kX2], qd[1]), theta(th, qd[2]), t(at.t, 1.0);
  Foot<Dual> f;
  Dual alpha;
  const Command<Dual> k = command_at<Dual>(x1, x2, theta, t, at, &f, &alpha);

  out.natural = {saturation_sign(k.vn.v, p_.vn_limit()), saturation_sign(k.omega.v, p_.omega_max)};
  const SatMode mode = frozen ? *frozen : out.natural;
  const Dual vn_c = apply_sat(k.vn, p_.vn_limit(), mode.v);
  const Dual om_c = apply_sat(k.omega, p_.omega_max, mode.w);
  out.sat_v = mode.v != 0;
  out.sat_omega = mode.w != 0;
  out.singular = std::isnan(vn_c.v) || std::isnan(om_c.v);

  out.s = f.s.v;
  out.d = f.d.v;
  out.alpha = alpha.v;
  out.kappa = f.kappa.v;
  if (metrics) {
    // The paper's errors for every law (docs/MODEL.md 5b), from the same state.
    const KinematicTerms<double> e =
        kinematic_law<double>(p_, f.d.v, alpha.v, f.kappa.v, f.dkappa.v);
    const double V = 0.5 * (e.e2 * e.e2 + e.e3 * e.e3);
    if (std::isfinite(e.e2) && std::isfinite(e.e3) && std::isfinite(V)) {
      out.e2 = e.e2;
      out.e3 = e.e3;
      out.V = V;
    }
  }
  out.vn_c = vn_c.v;
  out.omega_c = om_c.v;
  out.dvn_c = vn_c.d;
  out.domega_c = om_c.d;

  // ρ = d/dt v_c − k_v (v − v_c) (31); u = (SᵀB)⁻¹[SᵀMS ρ + SᵀMṠv] (30) with
  // Ṡ evaluated at θ̇ = ω.
  const Eigen::Vector2d vc(out.vn_c, out.omega_c);
  const Eigen::Vector2d rho = Eigen::Vector2d(out.dvn_c, out.domega_c) - p_.kv * (v - vc);
  const Vec5 Sdot_v = v[1] * (matrix_dS(tr) * v);
  const Eigen::Vector2d StMSdv = S.transpose() * Mhat_.cwiseProduct(Sdot_v);
  const Eigen::Vector2d u = plant_->StB_inv() * (StMShat_ * rho + StMSdv);
  out.u1 = u[0];
  out.u2 = u[1];
  return out;
}

template <int K>
Command<DualT<Jet<K>>> Controller::command_jets(const State& y, const EvalPoint& at, const Vec5& qd,
                                                const Vec5& dqd_dth) const {
  using JK = Jet<K>;
  using DJ = DualT<JK>;
  auto seeded = [](double val, int input, double rate, double drate_dth) {
    JK d(rate);
    d.set_grad(kJetTheta, drate_dth);
    return DJ(JK::variable(val, input), d);
  };
  const DJ x1 = seeded(y[kX1], kJetX1, qd[0], dqd_dth[0]);
  const DJ x2 = seeded(y[kX2], kJetX2, qd[1], dqd_dth[1]);
  const DJ theta = seeded(y[kTheta], kJetTheta, qd[2], dqd_dth[2]);
  // Time's tangent is 1 either way (the rate is evaluate()'s); its lane only
  // where the law reads t.
  JK tv(at.t);
  if constexpr (K > kJetT) tv.set_grad(kJetT, 1.0);
  const DJ t(tv, JK(1.0));
  return command_at<DJ>(x1, x2, theta, t, at, nullptr, nullptr);
}

ControlJacobian Controller::jacobian(const State& y, const Kinematics& kin, const EvalPoint& at,
                                     const SatMode& frozen) const {
  ControlJacobian out;
  const Trig& tr = kin.tr;
  const Eigen::Vector2d v = y.segment<2>(kVn);
  const bool with_slip = p_.rho_uses_slip && plant_->eps() != 0.0;
  const Mat52& S = kin.S;
  const Mat52 dS = matrix_dS(tr);
  const Mat53& A = kin.A;
  const Vec5 qd = rate_direction(y, kin, with_slip);
  // ∂q̇/∂θ at fixed v, μ: the rate direction's own θ-dependence, seeded into
  // the tangents' gradients so that the jets' ∂(rate)/∂θ includes it.
  Vec5 dqd_dth = dS * v;
  if (with_slip) dqd_dth += plant_->eps() * (matrix_dA(tr) * y.segment<3>(kMu1));

  // Per command: v_c and its rate r with their derivatives in y and t
  // (zero where clamped: the command is then a constant). A law that does
  // not read t needs no t lane: PoseJet's jets are two pairs of doubles
  // against DualJet's three (dual.hpp), the same numbers in the pose lanes.
  CommandTerms c;
  const double lim[2] = {p_.vn_limit(), p_.omega_max};
  if (law_->time_dependent())
    command_terms(command_jets<kJetInputs>(y, at, qd, dqd_dth), frozen, lim, S, A, plant_->eps(),
                  with_slip, c);
  else
    command_terms(command_jets<kJetT>(y, at, qd, dqd_dth), frozen, lim, S, A, plant_->eps(),
                  with_slip, c);
  out.natural = c.natural;
  out.value_singular = std::isnan(c.vc[0]) || std::isnan(c.vc[1]);
  out.singular = out.value_singular || std::isnan(c.r[0]) || std::isnan(c.r[1]);

  // ρ = r − k_v (v − v_c) (31).
  const Eigen::Vector2d rho = c.r - p_.kv * (v - c.vc);
  Mat2y drho = c.dr + p_.kv * c.dvc;
  drho(0, kVn) -= p_.kv;
  drho(1, kOmega) -= p_.kv;
  const Eigen::Vector2d drho_dt = c.dr_dt + p_.kv * c.dvc_dt;

  // g = Sᵀ M̂ Ṡ v (30) and its derivatives.
  Eigen::Vector2d g;
  Mat2y dg;
  velocity_term(tr, S, dS, Mhat_, v, g, dg);

  const Eigen::Matrix2d& Binv = plant_->StB_inv();
  const Eigen::Vector2d u = Binv * (StMShat_ * rho + g);
  out.u1 = u[0];
  out.u2 = u[1];
  out.du_dy = Binv * (StMShat_ * drho + dg);
  out.du_dt = Binv * (StMShat_ * drho_dt);
  return out;
}

}  // namespace slipbench
