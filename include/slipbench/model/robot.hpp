// Robot geometry and inertia, and the constraint matrices S(θ), A(θ) of
// docs/MODEL.md sections 1 and 2.
//
// Plain values and pure inline functions: thread-safe. Angles in rad. The
// matrices divide by the wheel radius r, so RobotParams must have r > 0 (the
// study keys require every parameter but L to be > 0, L ≥ 0: scenario.hpp).
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace slipbench {

/// The differential-drive robot of docs/MODEL.md section 1 (paper values as
/// defaults). Units: kg, kg·m², m.
struct RobotParams {
  double m = 1000.0;  ///< mass [kg]
  double Ic = 500.0;  ///< body yaw inertia about the axle midpoint [kg·m²]
  double Iw = 1.6;    ///< wheel spin inertia [kg·m²]
  double b = 1.0;     ///< half track [m]
  double r = 0.35;    ///< wheel radius [m]
  double L = 1.0;     ///< distance of the output point ahead of the axle [m]
};

using Mat52 = Eigen::Matrix<double, 5, 2>;
using Mat53 = Eigen::Matrix<double, 5, 3>;
using Vec5 = Eigen::Matrix<double, 5, 1>;

/// sin θ and cos θ, computed once for the matrices of one evaluation (the
/// right-hand side needs S, A, ∂S/∂θ, ∂A/∂θ at the same θ: one sincos call
/// instead of four, measured in BM_PlantRhs).
struct Trig {
  double s, c;
  explicit Trig(double theta) : s(std::sin(theta)), c(std::cos(theta)) {}
};

/// S(θ): columns are the admissible motions (docs/MODEL.md section 2).
inline Mat52 matrix_S(const Trig& tr, const RobotParams& p) {
  const double s = tr.s, c = tr.c;
  Mat52 S;
  S << -s, 0.0, c, 0.0, 0.0, 1.0, -1.0 / p.r, -p.b / p.r, 1.0 / p.r, -p.b / p.r;
  return S;
}

inline Mat52 matrix_S(double theta, const RobotParams& p) {
  return matrix_S(Trig(theta), p);
}

/// ∂S/∂θ.
inline Mat52 matrix_dS(const Trig& tr) {
  const double s = tr.s, c = tr.c;
  Mat52 dS = Mat52::Zero();
  dS(0, 0) = -c;
  dS(1, 0) = -s;
  return dS;
}

inline Mat52 matrix_dS(double theta) {
  return matrix_dS(Trig(theta));
}

/// ∂²S/∂θ² (the exact Jacobian's).
inline Mat52 matrix_ddS(const Trig& tr) {
  Mat52 d = Mat52::Zero();
  d(0, 0) = tr.s;
  d(1, 0) = -tr.c;
  return d;
}

/// A(θ): columns are the constrained directions (docs/MODEL.md section 2).
inline Mat53 matrix_A(const Trig& tr, const RobotParams& p) {
  const double s = tr.s, c = tr.c;
  Mat53 A;
  A << c, -s, s, s, c, -c, 0.0, p.b, p.b, 0.0, p.r, 0.0, 0.0, 0.0, p.r;
  return A;
}

inline Mat53 matrix_A(double theta, const RobotParams& p) {
  return matrix_A(Trig(theta), p);
}

/// ∂A/∂θ.
inline Mat53 matrix_dA(const Trig& tr) {
  const double s = tr.s, c = tr.c;
  Mat53 dA = Mat53::Zero();
  dA << -s, -c, c, c, -s, s, 0, 0, 0, 0, 0, 0, 0, 0, 0;
  return dA;
}

inline Mat53 matrix_dA(double theta) {
  return matrix_dA(Trig(theta));
}

/// ∂²A/∂θ² (the exact Jacobian's).
inline Mat53 matrix_ddA(const Trig& tr) {
  const double s = tr.s, c = tr.c;
  Mat53 d = Mat53::Zero();
  d << -c, s, -s, -s, -c, c, 0, 0, 0, 0, 0, 0, 0, 0, 0;
  return d;
}

}  // namespace slipbench
