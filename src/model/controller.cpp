#include "slipbench/model/controller.hpp"

namespace slipbench {

namespace {
Dual apply_sat(const Dual& raw, double lim, signed char mode) {
  return mode == 0 ? raw : Dual(mode * lim, 0.0);
}
}  // namespace

ControlOutput Controller::evaluate(const State& y, const EvalPoint& at, const SatMode* frozen,
                                   bool metrics) const {
  ControlOutput out;
  const RobotParams& rb = plant_->robot();
  const double th = y[kTheta];
  const Eigen::Vector2d v = y.segment<2>(kVn);
  // The direction along which d/dt v_c is taken (32); time's own tangent is 1.
  const Mat52 S = matrix_S(th, rb);
  Vec5 qd = S * v;
  if (p_.rho_uses_slip && plant_->eps() != 0.0)
    qd += plant_->eps() * (matrix_A(th, rb) * y.segment<3>(kMu1));

  const Dual x1(y[kX1], qd[0]), x2(y[kX2], qd[1]), theta(th, qd[2]), t(at.t, 1.0);
  const Foot<Dual> f = path_->foot<Dual>(at.branch, x1, x2, at.s_hint);
  // α = wrap(ψ − γ), ψ = θ + π/2; wrapping shifts by a constant, so the
  // tangent part is untouched.
  const Dual psi = theta + 0.5 * kPi;
  const Dual raw = psi - f.gamma;
  const Dual alpha = raw + (wrap_angle(raw.v) - raw.v);
  LawInput<Dual> in{t, x1, x2, psi, f.s, f.d, alpha, f.kappa, f.dkappa};
  if (law_->moving_reference())
    in.ref = path_->point_on<Dual>(at.ref_branch, kRefS0 + p_.v_star * t);
  const Command<Dual> k = law_->command(p_, in);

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
    // The paper's errors for every law (MODEL.md 5b), from the same state.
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
  const Vec5 Sdot_v = v[1] * (matrix_dS(th) * v);
  const Eigen::Vector2d StMSdv = S.transpose() * plant_->M_diag().cwiseProduct(Sdot_v);
  const Eigen::Vector2d u = plant_->StB_inv() * (plant_->StMS() * rho + StMSdv);
  out.u1 = u[0];
  out.u2 = u[1];
  return out;
}

}  // namespace slipbench
