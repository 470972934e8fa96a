// Forward-mode automatic differentiation: dual numbers, nestable.
//
// slipbench needs two kinds of derivative of the control law:
//  * its rate along the motion, d/dt v_c = grad(v_c) · q̇ (+ ∂v_c/∂t)
//    (docs/MODEL.md section 6), which every right-hand side evaluation needs:
//    `Dual` = DualT<double>, one tangent direction seeded with q̇;
//  * for the integrator's exact Jacobian (docs/MODEL.md 6; the speed issue), the
//    gradient of both v_c and that rate with respect to the pose and time:
//    `DualJet` = DualT<Jet<4>>, the same dual whose value and tangent are
//    themselves carried with their gradient over (x1, x2, θ, t). Its parts are
//    v_c, d/dt v_c, ∇v_c and ∇(d/dt v_c): mixed second derivatives of the law,
//    exactly (no truncation), without heap allocation (Eigen's
//    AutoDiffScalar with a dynamic derivative vector would allocate).
//
// Formulas are written once as templates over a scalar `T` and instantiated
// with `double`, `Dual` and `DualJet`. `value(x)` returns the real part of
// any of them, `tangent(x)` the real part of a Dual's tangent.
//
// Public because a control law is written over these types (law.hpp). They
// are plain values (no heap, no shared state): every operation is pure and
// thread-safe. Comparisons compare the real parts only.
#pragma once

#include <array>
#include <cmath>
#include <type_traits>

// The AD types' operations are tiny and called in long chains: GCC's inliner
// otherwise leaves the nested (DualJet) ones as calls, which tripled the
// Jacobian's cost (measured in BM_ClosedLoopJacobian).
#define SLIPBENCH_AD inline __attribute__((always_inline))

namespace slipbench {

// ---------------------------------------------------------------------------
// Jet<K>: a value and its gradient over K seeded inputs (ϵ_i ϵ_j = 0).

template <int K>
struct Jet {
  double v = 0.0;             ///< value
  std::array<double, K> g{};  ///< ∂/∂ input i

  constexpr Jet() = default;
  constexpr Jet(double value) : v(value) {}  // NOLINT implicit: constants
  /// The seeded input i with value `value`.
  static constexpr Jet variable(double value, int i) {
    Jet j(value);
    j.g[i] = 1.0;
    return j;
  }

  __attribute__((always_inline)) Jet& operator+=(const Jet& o) {
    v += o.v;
    for (int i = 0; i < K; ++i) g[i] += o.g[i];
    return *this;
  }
  __attribute__((always_inline)) Jet& operator-=(const Jet& o) {
    v -= o.v;
    for (int i = 0; i < K; ++i) g[i] -= o.g[i];
    return *this;
  }
  __attribute__((always_inline)) Jet& operator*=(const Jet& o) {
    for (int i = 0; i < K; ++i) g[i] = g[i] * o.v + v * o.g[i];
    v *= o.v;
    return *this;
  }
  __attribute__((always_inline)) Jet& operator/=(const Jet& o) {
    const double inv = 1.0 / o.v;
    v *= inv;
    for (int i = 0; i < K; ++i) g[i] = (g[i] - v * o.g[i]) * inv;
    return *this;
  }
  __attribute__((always_inline)) Jet& operator*=(double b) {
    v *= b;
    for (int i = 0; i < K; ++i) g[i] *= b;
    return *this;
  }
  __attribute__((always_inline)) Jet& operator/=(double b) { return *this *= (1.0 / b); }
  __attribute__((always_inline)) Jet& operator+=(double b) {
    v += b;
    return *this;
  }
  __attribute__((always_inline)) Jet& operator-=(double b) {
    v -= b;
    return *this;
  }
  /// f(v) with f'(v) = dfdv: the chain rule.
  __attribute__((always_inline)) Jet chain(double fv, double dfdv) const {
    Jet r(fv);
    for (int i = 0; i < K; ++i) r.g[i] = dfdv * g[i];
    return r;
  }
};

template <int K>
SLIPBENCH_AD Jet<K> operator-(Jet<K> a) {
  a *= -1.0;
  return a;
}
template <int K>
SLIPBENCH_AD Jet<K> operator+(Jet<K> a, const Jet<K>& b) {
  return a += b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator-(Jet<K> a, const Jet<K>& b) {
  return a -= b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator*(Jet<K> a, const Jet<K>& b) {
  return a *= b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator/(Jet<K> a, const Jet<K>& b) {
  return a /= b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator+(Jet<K> a, double b) {
  return a += b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator+(double b, Jet<K> a) {
  return a += b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator-(Jet<K> a, double b) {
  return a -= b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator-(double b, Jet<K> a) {
  a *= -1.0;
  return a += b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator*(Jet<K> a, double b) {
  return a *= b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator*(double b, Jet<K> a) {
  return a *= b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator/(Jet<K> a, double b) {
  return a /= b;
}
template <int K>
SLIPBENCH_AD Jet<K> operator/(double b, const Jet<K>& a) {
  const double q = b / a.v;
  return a.chain(q, -q / a.v);
}
template <int K>
SLIPBENCH_AD bool operator<(const Jet<K>& a, const Jet<K>& b) {
  return a.v < b.v;
}
template <int K>
SLIPBENCH_AD bool operator>(const Jet<K>& a, const Jet<K>& b) {
  return a.v > b.v;
}
template <int K>
SLIPBENCH_AD bool operator<(const Jet<K>& a, double b) {
  return a.v < b;
}
template <int K>
SLIPBENCH_AD bool operator>(const Jet<K>& a, double b) {
  return a.v > b;
}

/// sin and cos of one argument together (GCC turns the pair into one sincos
/// call; the dual rules below need both).
SLIPBENCH_AD void sin_cos(double x, double& s, double& c) {
  s = std::sin(x);
  c = std::cos(x);
}
template <int K>
SLIPBENCH_AD void sin_cos(const Jet<K>& x, Jet<K>& s, Jet<K>& c) {
  double sv, cv;
  sin_cos(x.v, sv, cv);
  s = x.chain(sv, cv);
  c = x.chain(cv, -sv);
}
template <int K>
SLIPBENCH_AD Jet<K> sin(const Jet<K>& a) {
  double s, c;
  sin_cos(a.v, s, c);
  return a.chain(s, c);
}
template <int K>
SLIPBENCH_AD Jet<K> cos(const Jet<K>& a) {
  double s, c;
  sin_cos(a.v, s, c);
  return a.chain(c, -s);
}
template <int K>
SLIPBENCH_AD Jet<K> tan(const Jet<K>& a) {
  const double t = std::tan(a.v);
  return a.chain(t, 1.0 + t * t);
}
template <int K>
SLIPBENCH_AD Jet<K> tanh(const Jet<K>& a) {
  const double t = std::tanh(a.v);
  return a.chain(t, 1.0 - t * t);
}
template <int K>
SLIPBENCH_AD Jet<K> exp(const Jet<K>& a) {
  const double e = std::exp(a.v);
  return a.chain(e, e);
}
template <int K>
SLIPBENCH_AD Jet<K> sqrt(const Jet<K>& a) {
  const double r = std::sqrt(a.v);
  return a.chain(r, 0.5 / r);
}
template <int K>
SLIPBENCH_AD Jet<K> atan2(const Jet<K>& y, const Jet<K>& x) {
  const double r2 = x.v * x.v + y.v * y.v;
  Jet<K> r(std::atan2(y.v, x.v));
  for (int i = 0; i < K; ++i) r.g[i] = (x.v * y.g[i] - y.v * x.g[i]) / r2;
  return r;
}
template <int K>
SLIPBENCH_AD Jet<K> hypot(const Jet<K>& x, const Jet<K>& y) {
  const double h = std::hypot(x.v, y.v);
  Jet<K> r(h);
  for (int i = 0; i < K; ++i) r.g[i] = (x.v * x.g[i] + y.v * y.g[i]) / h;
  return r;
}

// ---------------------------------------------------------------------------
// DualT<S>: `v + d·ϵ` with ϵ² = 0 over a scalar S (double or a Jet).

template <class S>
struct DualT {
  S v{};  ///< value
  S d{};  ///< directional derivative

  constexpr DualT() = default;
  constexpr DualT(double value) : v(value), d(0.0) {}  // NOLINT implicit: constants
  constexpr DualT(const S& value, const S& deriv) : v(value), d(deriv) {}
  template <class U = S>
  requires(!std::is_same_v<U, double>) constexpr DualT(const S& value)
      : v(value), d(0.0) {}  // NOLINT implicit

  __attribute__((always_inline)) DualT& operator+=(const DualT& o) {
    v += o.v;
    d += o.d;
    return *this;
  }
  __attribute__((always_inline)) DualT& operator-=(const DualT& o) {
    v -= o.v;
    d -= o.d;
    return *this;
  }
  __attribute__((always_inline)) DualT& operator*=(const DualT& o) {
    d = d * o.v + v * o.d;
    v *= o.v;
    return *this;
  }
  __attribute__((always_inline)) DualT& operator/=(const DualT& o) {
    const S inv = 1.0 / o.v;
    v *= inv;
    d = (d - v * o.d) * inv;
    return *this;
  }
};

/// One tangent direction over double: d/dt along the motion.
using Dual = DualT<double>;
/// The inputs a DualJet's gradient is taken over (ClosedLoop's Jacobian).
enum JetInput : int { kJetX1 = 0, kJetX2, kJetTheta, kJetT, kJetInputs };
/// The rate direction with its gradient over (x1, x2, θ, t).
using DualJet = DualT<Jet<kJetInputs>>;

template <class S>
SLIPBENCH_AD DualT<S> operator-(const DualT<S>& a) {
  return {-a.v, -a.d};
}
template <class S>
SLIPBENCH_AD DualT<S> operator+(DualT<S> a, const DualT<S>& b) {
  return a += b;
}
template <class S>
SLIPBENCH_AD DualT<S> operator-(DualT<S> a, const DualT<S>& b) {
  return a -= b;
}
template <class S>
SLIPBENCH_AD DualT<S> operator*(DualT<S> a, const DualT<S>& b) {
  return a *= b;
}
template <class S>
SLIPBENCH_AD DualT<S> operator/(DualT<S> a, const DualT<S>& b) {
  return a /= b;
}
template <class S>
SLIPBENCH_AD DualT<S> operator+(DualT<S> a, double b) {
  a.v += b;
  return a;
}
template <class S>
SLIPBENCH_AD DualT<S> operator+(double b, DualT<S> a) {
  a.v += b;
  return a;
}
template <class S>
SLIPBENCH_AD DualT<S> operator-(DualT<S> a, double b) {
  a.v -= b;
  return a;
}
template <class S>
SLIPBENCH_AD DualT<S> operator-(double b, const DualT<S>& a) {
  return {b - a.v, -a.d};
}
template <class S>
SLIPBENCH_AD DualT<S> operator*(DualT<S> a, double b) {
  a.v *= b;
  a.d *= b;
  return a;
}
template <class S>
SLIPBENCH_AD DualT<S> operator*(double b, DualT<S> a) {
  a.v *= b;
  a.d *= b;
  return a;
}
template <class S>
SLIPBENCH_AD DualT<S> operator/(DualT<S> a, double b) {
  a.v /= b;
  a.d /= b;
  return a;
}
template <class S>
SLIPBENCH_AD DualT<S> operator/(double b, const DualT<S>& a) {
  const S q = b / a.v;
  return {q, -q * a.d / a.v};
}
template <class S>
SLIPBENCH_AD bool operator<(const DualT<S>& a, const DualT<S>& b) {
  return a.v < b.v;
}
template <class S>
SLIPBENCH_AD bool operator>(const DualT<S>& a, const DualT<S>& b) {
  return a.v > b.v;
}
template <class S>
SLIPBENCH_AD bool operator<(const DualT<S>& a, double b) {
  return a.v < b;
}
template <class S>
SLIPBENCH_AD bool operator>(const DualT<S>& a, double b) {
  return a.v > b;
}

template <class S>
SLIPBENCH_AD DualT<S> sin(const DualT<S>& a) {
  S s, c;
  sin_cos(a.v, s, c);
  return {s, c * a.d};
}
template <class S>
SLIPBENCH_AD DualT<S> cos(const DualT<S>& a) {
  S s, c;
  sin_cos(a.v, s, c);
  return {c, -s * a.d};
}
template <class S>
SLIPBENCH_AD DualT<S> tan(const DualT<S>& a) {
  using std::tan;
  const S t = tan(a.v);
  return {t, (1.0 + t * t) * a.d};
}
template <class S>
SLIPBENCH_AD DualT<S> tanh(const DualT<S>& a) {
  using std::tanh;
  const S t = tanh(a.v);
  return {t, (1.0 - t * t) * a.d};
}
template <class S>
SLIPBENCH_AD DualT<S> exp(const DualT<S>& a) {
  using std::exp;
  const S e = exp(a.v);
  return {e, e * a.d};
}
template <class S>
SLIPBENCH_AD DualT<S> sqrt(const DualT<S>& a) {
  using std::sqrt;
  const S r = sqrt(a.v);
  return {r, a.d / (2.0 * r)};
}
template <class S>
SLIPBENCH_AD DualT<S> atan2(const DualT<S>& y, const DualT<S>& x) {
  using std::atan2;
  const S r2 = x.v * x.v + y.v * y.v;
  return {atan2(y.v, x.v), (x.v * y.d - y.v * x.d) / r2};
}
template <class S>
SLIPBENCH_AD DualT<S> hypot(const DualT<S>& x, const DualT<S>& y) {
  using std::hypot;
  const S r = hypot(x.v, y.v);
  return {r, (x.v * x.d + y.v * y.d) / r};
}

/// Real part of a scalar (identity for double).
inline double value(double x) {
  return x;
}
template <int K>
SLIPBENCH_AD double value(const Jet<K>& x) {
  return x.v;
}
template <class S>
SLIPBENCH_AD double value(const DualT<S>& x) {
  return value(x.v);
}
/// Real part of the tangent (0 for double).
inline double tangent(double) {
  return 0.0;
}
template <class S>
SLIPBENCH_AD double tangent(const DualT<S>& x) {
  return value(x.d);
}

/// True for the scalars that carry no derivative.
template <class T>
inline constexpr bool kIsPlain = std::is_same_v<T, double>;

}  // namespace slipbench
