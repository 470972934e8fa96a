// controller.law = kanayama: trajectory tracking of Kanayama, Kimura,
// Miyazaki & Noguchi (ICRA 1990) of a reference point moving along the path
// at v*, docs/MODEL.md 5b. With p_r = P(s_r), ψ_r = γ(s_r), ω_r = v* κ(s_r):
//   e_x =  cos ψ (p_r − p)₁ + sin ψ (p_r − p)₂
//   e_y = −sin ψ (p_r − p)₁ + cos ψ (p_r − p)₂
//   e_ψ = wrap(ψ_r − ψ)
//   vn_c = v* cos e_ψ + k_x e_x,  ω_c = ω_r + v* (k_y e_y + k_psi sin e_ψ).
// Its kinematic loop has V = ½(e_x² + e_y²) + (1 − cos e_ψ)/k_y,
// V̇ = −k_x e_x² − v* k_psi sin² e_ψ / k_y (tests/model/law_test.cpp).
#include "slipbench/model/law.hpp"

namespace slipbench {

namespace {
struct Kanayama {
  static constexpr const char* kName = "kanayama";
  static constexpr bool kMovingReference = true;
  static constexpr bool kTimeDependent = true;
  template <class T>
  static Command<T> command(const ControllerParams& p, const LawInput<T>& in) {
    using std::cos;
    using std::sin;
    const T cp = cos(in.psi), sp = sin(in.psi);
    const T dx = in.ref.x - in.x1, dy = in.ref.y - in.x2;
    const T ex = cp * dx + sp * dy;
    const T ey = -sp * dx + cp * dy;
    // wrap() shifts by a multiple of 2π, a constant: the tangent is untouched.
    const T raw = in.ref.gamma - in.psi;
    const T epsi = raw + (wrap_angle(value(raw)) - value(raw));
    const T omega_r = p.v_star * in.ref.kappa;
    return {p.v_star * cos(epsi) + p.k_x * ex,
            omega_r + p.v_star * (p.k_y * ey + p.k_psi * sin(epsi))};
  }
};
}  // namespace

const TrackingLaw& kanayama_law() {
  static const LawAdapter<Kanayama> l;
  return l;
}

}  // namespace slipbench
