// Boost.Odeint's rosenbrock4 with its rosenbrock4_controller behind a plain
// interface on arrays, for odeint_stepper.cpp. Its own translation unit
// (odeint_rodas4.cpp) is compiled as C++17: Boost 1.74's uBLAS, odeint's
// state type for its Rosenbrock steppers, calls std::allocator::construct,
// which C++20 removed, and the rest of slipbench needs C++20. So this
// header includes neither Boost nor slipbench. Internal to benchmarks/peers.
#pragma once

#include <memory>

namespace slipbench::peers {

class OdeintRodas4 {
 public:
  static constexpr int kN = 10;
  /// The system on arrays of kN doubles: g(t, x), and ∂g/∂x (row-major
  /// kN × kN) with ∂g/∂t.
  struct System {
    void* user;
    void (*deriv)(void* user, const double* x, double* g, double t);
    void (*jacobi)(void* user, const double* x, double* J, double t, double* gt);
  };

  OdeintRodas4(double atol, double rtol);
  ~OdeintRodas4();
  OdeintRodas4(const OdeintRodas4&) = delete;
  OdeintRodas4& operator=(const OdeintRodas4&) = delete;

  /// A new controller: forgets the error history (its predictive rule uses it).
  void reset();
  /// One trial of step size dt from (t, x) into xout (rosenbrock4_controller::
  /// try_step): true if accepted. dt becomes the controller's proposal for
  /// the next trial (smaller after a rejection). An exception from `sys`
  /// propagates.
  bool try_step(const System& sys, const double* x, double t, double* xout, double& dt);
  /// After an accepted try_step: its dense output's coefficients.
  void prepare_dense_output();
  /// The dense output of the step (t_old, x_old) → (t_new, x_new) just
  /// accepted, at t.
  void calc_state(double t, double* out, const double* x_old, double t_old, const double* x_new,
                  double t_new) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace slipbench::peers
