// controller.law = samson: path following of Micaelli & Samson (1993) with
// the forward speed held, docs/MODEL.md 5b:
//   vn_c = v*,  ω_c = v* (κ cos α / c − k_d d sinc α − k_α α),  c = 1 − κ d.
// With σ = 0 its kinematic loop has V_s = ½ k_d d² + ½ α², V̇_s = −k_α v* α²
// (tests/model/law_test.cpp). Defined at cos α = 0; singular only at c → 0.
#include "slipbench/model/law.hpp"

namespace slipbench {

namespace {
struct Samson {
  static constexpr const char* kName = "samson";
  static constexpr bool kMovingReference = false;
  static constexpr bool kTimeDependent = false;
  template <class T>
  static Command<T> command(const ControllerParams& p, const LawInput<T>& in) {
    using std::cos;
    const T c = 1.0 - in.kappa * in.d;
    const T omega = p.v_star * (in.kappa * cos(in.alpha) / c - p.k_d * in.d * sinc(in.alpha) -
                                p.k_alpha * in.alpha);
    return {T(p.v_star), omega};
  }
};
}  // namespace

const TrackingLaw& samson_law() {
  static const LawAdapter<Samson> l;
  return l;
}

}  // namespace slipbench
