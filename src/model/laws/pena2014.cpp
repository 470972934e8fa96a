// controller.law = pena2014 (the default): the paper's law, docs/MODEL.md
// section 5 (kinematic_law in controller.hpp, shared with the metrics).
#include "slipbench/model/controller.hpp"

namespace slipbench {

namespace {
struct Pena2014 {
  static constexpr const char* kName = "pena2014";
  static constexpr bool kMovingReference = false;
  static constexpr bool kTimeDependent = false;
  template <class T>
  static Command<T> command(const ControllerParams& p, const LawInput<T>& in) {
    const KinematicTerms<T> k = kinematic_law<T>(p, in.d, in.alpha, in.kappa, in.dkappa);
    return {k.vn_c, k.omega_c};
  }
};
}  // namespace

const TrackingLaw& pena2014_law() {
  static const LawAdapter<Pena2014> l;
  return l;
}

}  // namespace slipbench
