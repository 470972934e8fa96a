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
//    `PoseJet` = DualT<Jet<3>> drops the t lane for laws that do not read t.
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
//
// Stored as K + 1 doubles, value first, in pairs of GCC's vector extension
// (the width of an SSE2 register) and, for an odd count, one scalar after
// them: each operation is a few packed instructions on whole pairs, the
// value's lane computed with its pair's partial and overwritten by its own
// formula. Written per lane as separate `double v` and `double g[K]`, GCC
// mixed packed and scalar code with round trips through the stack, and a
// 3-lane jet cost more than the 4-lane one. Measured side by side in
// BM_ClosedLoopJacobian against that code: 0.83× its time with DualJet,
// 0.70× with PoseJet (with a zero padding lane in place of the scalar tail
// the 4-lane jet took 1.26×). Every lane still gets the same IEEE
// operations in the same order as that per-lane code, so the numbers are
// unchanged bit for bit (tests/model/dual_test.cpp).

template <int K>
struct Jet {
  using Pair = double __attribute__((vector_size(16)));
  static constexpr int kPairs = (K + 1) / 2;
  static constexpr bool kTail = (K + 1) % 2 != 0;
  struct NoTail {};
  Pair x[kPairs];  ///< flat index 0: the value; 1 + i: ∂/∂ input i
  [[no_unique_address]] std::conditional_t<kTail, double, NoTail> tail{};  ///< flat index K

  Jet() : x{} {}
  Jet(double value) : x{} { x[0] = Pair{value, 0.0}; }  // NOLINT implicit: constants
  /// The seeded input i with value `value`.
  static Jet variable(double value, int i) {
    Jet j(value);
    j.set_grad(i, 1.0);
    return j;
  }
  __attribute__((always_inline)) double val() const { return x[0][0]; }
  /// ∂/∂ input i.
  __attribute__((always_inline)) double grad(int i) const {
    if constexpr (kTail) {
      if (i + 1 == K) return tail;
    }
    return x[(i + 1) / 2][(i + 1) % 2];
  }
  __attribute__((always_inline)) void set_grad(int i, double gi) {
    if constexpr (kTail) {
      if (i + 1 == K) {
        tail = gi;
        return;
      }
    }
    x[(i + 1) / 2][(i + 1) % 2] = gi;
  }
  __attribute__((always_inline)) static Pair splat(double a) { return Pair{a, a}; }
  __attribute__((always_inline)) void set_val(double v) { x[0][0] = v; }

  __attribute__((always_inline)) Jet& operator+=(const Jet& o) {
    for (int k = 0; k < kPairs; ++k) x[k] += o.x[k];
    if constexpr (kTail) tail += o.tail;
    return *this;
  }
  __attribute__((always_inline)) Jet& operator-=(const Jet& o) {
    for (int k = 0; k < kPairs; ++k) x[k] -= o.x[k];
    if constexpr (kTail) tail -= o.tail;
    return *this;
  }
  /// g ← g·b + a·g_b, v ← a·b.
  __attribute__((always_inline)) Jet& operator*=(const Jet& o) {
    const double a = val(), b = o.val();
    const Pair A = splat(a), B = splat(b);
    for (int k = 0; k < kPairs; ++k) x[k] = x[k] * B + A * o.x[k];
    if constexpr (kTail) tail = tail * b + a * o.tail;
    x[0][0] = a * b;
    return *this;
  }
  /// v ← a/b, g ← (g − v·g_b)/b (the gradient with the reciprocal). The
  /// value is a true division, as a double's: a Jet's value is then the
  /// double computation's bit for bit (ClosedLoop::rhs_and_jacobian).
  __attribute__((always_inline)) Jet& operator/=(const Jet& o) {
    const double inv = 1.0 / o.val();
    const double q = val() / o.val();
    const Pair Q = splat(q), I = splat(inv);
    for (int k = 0; k < kPairs; ++k) x[k] = (x[k] - Q * o.x[k]) * I;
    if constexpr (kTail) tail = (tail - q * o.tail) * inv;
    x[0][0] = q;
    return *this;
  }
  __attribute__((always_inline)) Jet& operator*=(double b) {
    const Pair B = splat(b);
    for (int k = 0; k < kPairs; ++k) x[k] *= B;
    if constexpr (kTail) tail *= b;
    return *this;
  }
  /// v ← a/b (a true division, as above), g ← g·(1/b).
  __attribute__((always_inline)) Jet& operator/=(double b) {
    const double q = val() / b;
    *this *= (1.0 / b);
    x[0][0] = q;
    return *this;
  }
  // ∂ + (−0) and ∂ − (+0) are ∂ exactly, signed zeros included.
  __attribute__((always_inline)) Jet& operator+=(double b) {
    x[0] += Pair{b, -0.0};
    return *this;
  }
  __attribute__((always_inline)) Jet& operator-=(double b) {
    x[0] -= Pair{b, 0.0};
    return *this;
  }
  /// f(v) with f'(v) = dfdv: the chain rule.
  __attribute__((always_inline)) Jet chain(double fv, double dfdv) const {
    Jet r;
    const Pair D = splat(dfdv);
    for (int k = 0; k < kPairs; ++k) r.x[k] = D * x[k];
    if constexpr (kTail) r.tail = dfdv * tail;
    r.x[0][0] = fv;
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
  const double q = b / a.val();
  return a.chain(q, -q / a.val());
}
template <int K>
SLIPBENCH_AD bool operator<(const Jet<K>& a, const Jet<K>& b) {
  return a.val() < b.val();
}
template <int K>
SLIPBENCH_AD bool operator>(const Jet<K>& a, const Jet<K>& b) {
  return a.val() > b.val();
}
template <int K>
SLIPBENCH_AD bool operator<(const Jet<K>& a, double b) {
  return a.val() < b;
}
template <int K>
SLIPBENCH_AD bool operator>(const Jet<K>& a, double b) {
  return a.val() > b;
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
  sin_cos(x.val(), sv, cv);
  s = x.chain(sv, cv);
  c = x.chain(cv, -sv);
}
template <int K>
SLIPBENCH_AD Jet<K> sin(const Jet<K>& a) {
  double s, c;
  sin_cos(a.val(), s, c);
  return a.chain(s, c);
}
template <int K>
SLIPBENCH_AD Jet<K> cos(const Jet<K>& a) {
  double s, c;
  sin_cos(a.val(), s, c);
  return a.chain(c, -s);
}
template <int K>
SLIPBENCH_AD Jet<K> tan(const Jet<K>& a) {
  const double t = std::tan(a.val());
  return a.chain(t, 1.0 + t * t);
}
template <int K>
SLIPBENCH_AD Jet<K> tanh(const Jet<K>& a) {
  const double t = std::tanh(a.val());
  return a.chain(t, 1.0 - t * t);
}
template <int K>
SLIPBENCH_AD Jet<K> exp(const Jet<K>& a) {
  const double e = std::exp(a.val());
  return a.chain(e, e);
}
template <int K>
SLIPBENCH_AD Jet<K> sqrt(const Jet<K>& a) {
  const double r = std::sqrt(a.val());
  return a.chain(r, 0.5 / r);
}
template <int K>
SLIPBENCH_AD Jet<K> atan2(const Jet<K>& y, const Jet<K>& x) {
  using Pair = typename Jet<K>::Pair;
  const double xv = x.val(), yv = y.val(), r2 = xv * xv + yv * yv;
  const Pair X = Jet<K>::splat(xv), Y = Jet<K>::splat(yv), R2 = Jet<K>::splat(r2);
  Jet<K> r;
  for (int k = 0; k < Jet<K>::kPairs; ++k) r.x[k] = (X * y.x[k] - Y * x.x[k]) / R2;
  if constexpr (Jet<K>::kTail) r.tail = (xv * y.tail - yv * x.tail) / r2;
  r.x[0][0] = std::atan2(yv, xv);
  return r;
}
template <int K>
SLIPBENCH_AD Jet<K> hypot(const Jet<K>& x, const Jet<K>& y) {
  using Pair = typename Jet<K>::Pair;
  const double xv = x.val(), yv = y.val();
  const double h = std::hypot(xv, yv);
  const Pair X = Jet<K>::splat(xv), Y = Jet<K>::splat(yv), H = Jet<K>::splat(h);
  Jet<K> r;
  for (int k = 0; k < Jet<K>::kPairs; ++k) r.x[k] = (X * x.x[k] + Y * y.x[k]) / H;
  if constexpr (Jet<K>::kTail) r.tail = (xv * x.tail + yv * y.tail) / h;
  r.x[0][0] = h;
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
/// The same over the pose (x1, x2, θ) alone: for a law whose command does
/// not depend on time (TrackingLaw::time_dependent() false), where DualJet's
/// t lane would only carry zeros through every operation. Its lanes are
/// DualJet's first three, computed by the same operations: the same numbers.
using PoseJet = DualT<Jet<kJetT>>;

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
  return x.val();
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

/// A correction whose value and rate are zero in exact arithmetic (a Newton
/// step at a root the value part already holds: docs/MODEL.md 4.3) keeps
/// only its gradients, so that the corrected number's value and rate are
/// the Dual computation's bit for bit (ClosedLoop::rhs_and_jacobian takes f
/// from the Jacobian's jets). A no-op for the other scalars.
template <class T>
SLIPBENCH_AD void drop_value_and_rate(T& c) {
  if constexpr (requires { c.v.set_val(0.0); }) {
    c.v.set_val(0.0);
    c.d.set_val(0.0);
  }
}
/// The same for the value alone.
template <class T>
SLIPBENCH_AD void drop_value(T& c) {
  if constexpr (requires { c.v.set_val(0.0); }) c.v.set_val(0.0);
}

/// True for the scalars that carry no derivative.
template <class T>
inline constexpr bool kIsPlain = std::is_same_v<T, double>;

}  // namespace slipbench
