// See odeint_rodas4.hpp (compiled as C++17).
#include "peers/odeint_rodas4.hpp"

#include <boost/numeric/odeint/stepper/controlled_step_result.hpp>
#include <boost/numeric/odeint/stepper/rosenbrock4.hpp>
#include <boost/numeric/odeint/stepper/rosenbrock4_controller.hpp>
#include <optional>
#include <utility>

namespace slipbench::peers {

namespace odeint = boost::numeric::odeint;

using Method = odeint::rosenbrock4<double>;
using Controller = odeint::rosenbrock4_controller<Method>;
using Vec = Method::state_type;   // boost::numeric::ublas::vector<double>
using Mat = Method::matrix_type;  // boost::numeric::ublas::matrix<double>

struct OdeintRodas4::Impl {
  double atol, rtol;
  // Not assignable (its coefficients are const members): reset() re-makes it.
  // Mutable: calc_state is a non-const member of odeint's stepper, which only
  // reads the last step's dense-output coefficients.
  mutable std::optional<Controller> ctl;
  Vec x{kN}, xout{kN};
  mutable Vec xa{kN}, xb{kN}, xd{kN};  // calc_state's operands
};

namespace {

// odeint's system concept for its Rosenbrock steppers: a pair of functors.
struct Deriv {
  const OdeintRodas4::System* s;
  void operator()(const Vec& x, Vec& dxdt, double t) const {
    s->deriv(s->user, &x[0], &dxdt[0], t);
  }
};
struct Jacobi {
  const OdeintRodas4::System* s;
  void operator()(const Vec& x, Mat& J, double t, Vec& dfdt) const {
    // uBLAS matrices are row-major by default, as the interface's J.
    s->jacobi(s->user, &x[0], &J.data()[0], t, &dfdt[0]);
  }
};

}  // namespace

OdeintRodas4::OdeintRodas4(double atol, double rtol) : impl_(std::make_unique<Impl>()) {
  impl_->atol = atol;
  impl_->rtol = rtol;
  reset();
}

OdeintRodas4::~OdeintRodas4() = default;

void OdeintRodas4::reset() {
  impl_->ctl.emplace(impl_->atol, impl_->rtol);
}

bool OdeintRodas4::try_step(const System& sys, const double* x, double t, double* xout,
                            double& dt) {
  Impl& m = *impl_;
  for (int i = 0; i < kN; ++i) m.x[i] = x[i];
  const odeint::controlled_step_result res =
      m.ctl->try_step(std::make_pair(Deriv{&sys}, Jacobi{&sys}), m.x, t, m.xout, dt);
  for (int i = 0; i < kN; ++i) xout[i] = m.xout[i];
  return res == odeint::success;
}

void OdeintRodas4::prepare_dense_output() {
  impl_->ctl->stepper().prepare_dense_output();
}

void OdeintRodas4::calc_state(double t, double* out, const double* x_old, double t_old,
                              const double* x_new, double t_new) const {
  Impl& m = *impl_;
  for (int i = 0; i < kN; ++i) {
    m.xa[i] = x_old[i];
    m.xb[i] = x_new[i];
  }
  m.ctl->stepper().calc_state(t, m.xd, m.xa, t_old, m.xb, t_new);
  for (int i = 0; i < kN; ++i) out[i] = m.xd[i];
}

}  // namespace slipbench::peers
