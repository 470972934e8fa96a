#include <stdexcept>
#include <string>

#include "peers/peers.hpp"

namespace slipbench::peers {

OdeForm::OdeForm(ClosedLoop& sys, const char* who) : sys_(sys), mass_(sys.mass()) {
  for (int i = 0; i < ClosedLoop::N; ++i) {
    if (!(mass_[i] > 0.0)) {
      std::string msg(who);
      msg.append(
          " stepper: needs eps > 0 (it integrates the ODE form y' = E^-1 f; at eps = 0 E is "
          "singular and the closed loop is a DAE: use IDA or a Rosenbrock method)");
      throw std::invalid_argument(msg);
    }
  }
  inv_mass_ = mass_.cwiseInverse();
}

void OdeForm::rhs(double t, const State& y, State& g) {
  ++rhs_evals_;
  sys_.rhs(t, y, g);
  g = g.cwiseProduct(inv_mass_);
}

void OdeForm::jacobian(double t, const State& y, const State& g, ClosedLoop::Mat& J) {
  ++jac_evals_;
  f_ = g.cwiseProduct(mass_);
  sys_.jacobian(t, y, f_, J);
  J = inv_mass_.asDiagonal() * J;  // row i scaled by 1/E_i
}

bool OdeForm::time_derivative(double t, const State& y, const State& g, State& gt) {
  f_ = g.cwiseProduct(mass_);
  if (!sys_.time_derivative(t, y, f_, gt)) return false;
  gt = gt.cwiseProduct(inv_mass_);
  return true;
}

}  // namespace slipbench::peers
