// Forward-mode automatic differentiation with one tangent direction.
//
// slipbench needs exactly one derivative of the kinematic command: its rate
// along the motion, d/dt v_c = grad(v_c) . qdot (MODEL.md section 6). Seeding
// the pose with its velocity and pushing a dual number through the projection
// and the formulas of section 5 gives that directional derivative exactly, at
// about twice the cost of the plain evaluation and without heap allocation
// (Eigen's AutoDiffScalar with a dynamic derivative vector would allocate).
//
// Every function here is templated code shared with `double`: write formulas
// once as templates over a scalar `T` and instantiate them with `double` and
// `Dual`. `value(x)` returns the real part of either.
#pragma once

#include <cmath>

namespace slipbench {

/// A dual number `v + d·ϵ` with `ϵ² = 0`: `d` is the derivative of `v` along
/// the seeded direction. Value type; all operations are exact (no truncation).
struct Dual {
  double v = 0.0;  ///< value
  double d = 0.0;  ///< directional derivative

  constexpr Dual() = default;
  constexpr Dual(double value, double deriv = 0.0) : v(value), d(deriv) {}  // NOLINT implicit

  Dual& operator+=(const Dual& o) {
    v += o.v;
    d += o.d;
    return *this;
  }
  Dual& operator-=(const Dual& o) {
    v -= o.v;
    d -= o.d;
    return *this;
  }
  Dual& operator*=(const Dual& o) {
    d = d * o.v + v * o.d;
    v *= o.v;
    return *this;
  }
  Dual& operator/=(const Dual& o) {
    const double inv = 1.0 / o.v;
    v *= inv;
    d = (d - v * o.d) * inv;
    return *this;
  }
};

inline Dual operator-(const Dual& a) {
  return {-a.v, -a.d};
}
inline Dual operator+(Dual a, const Dual& b) {
  return a += b;
}
inline Dual operator-(Dual a, const Dual& b) {
  return a -= b;
}
inline Dual operator*(Dual a, const Dual& b) {
  return a *= b;
}
inline Dual operator/(Dual a, const Dual& b) {
  return a /= b;
}
inline Dual operator+(Dual a, double b) {
  a.v += b;
  return a;
}
inline Dual operator+(double b, Dual a) {
  a.v += b;
  return a;
}
inline Dual operator-(Dual a, double b) {
  a.v -= b;
  return a;
}
inline Dual operator-(double b, const Dual& a) {
  return {b - a.v, -a.d};
}
inline Dual operator*(Dual a, double b) {
  a.v *= b;
  a.d *= b;
  return a;
}
inline Dual operator*(double b, Dual a) {
  a.v *= b;
  a.d *= b;
  return a;
}
inline Dual operator/(Dual a, double b) {
  a.v /= b;
  a.d /= b;
  return a;
}
inline Dual operator/(double b, const Dual& a) {
  const double q = b / a.v;
  return {q, -q * a.d / a.v};
}
inline bool operator<(const Dual& a, const Dual& b) {
  return a.v < b.v;
}
inline bool operator>(const Dual& a, const Dual& b) {
  return a.v > b.v;
}
inline bool operator<(const Dual& a, double b) {
  return a.v < b;
}
inline bool operator>(const Dual& a, double b) {
  return a.v > b;
}

inline Dual sin(const Dual& a) {
  return {std::sin(a.v), std::cos(a.v) * a.d};
}
inline Dual cos(const Dual& a) {
  return {std::cos(a.v), -std::sin(a.v) * a.d};
}
inline Dual tan(const Dual& a) {
  const double t = std::tan(a.v);
  return {t, (1.0 + t * t) * a.d};
}
inline Dual tanh(const Dual& a) {
  const double t = std::tanh(a.v);
  return {t, (1.0 - t * t) * a.d};
}
inline Dual exp(const Dual& a) {
  const double e = std::exp(a.v);
  return {e, e * a.d};
}
inline Dual sqrt(const Dual& a) {
  const double r = std::sqrt(a.v);
  return {r, a.d / (2.0 * r)};
}
inline Dual atan2(const Dual& y, const Dual& x) {
  const double r2 = x.v * x.v + y.v * y.v;
  return {std::atan2(y.v, x.v), (x.v * y.d - y.v * x.d) / r2};
}
inline Dual hypot(const Dual& x, const Dual& y) {
  const double r = std::hypot(x.v, y.v);
  return {r, (x.v * x.d + y.v * y.d) / r};
}

/// Real part of a scalar (identity for double).
inline double value(double x) {
  return x;
}
inline double value(const Dual& x) {
  return x.v;
}
/// Tangent part of a scalar (0 for double).
inline double tangent(double) {
  return 0.0;
}
inline double tangent(const Dual& x) {
  return x.d;
}

}  // namespace slipbench
