// The forward-mode AD types of dual.hpp: the packed Jet against per-lane
// formulas, bit for bit.
//
// Independent reference: `LaneJet` below, a value and K partials held as
// separate doubles and combined one lane at a time by the chain rule (the
// form dual.hpp had before its lanes were packed in pairs). Jet promises the
// same IEEE operations on every lane in the same order, so the two must agree
// exactly, signed zeros included; NaN agrees with NaN. Random operands, with
// zeros of both signs mixed into the partials, and random chains of every
// operation and function a law may use (law.hpp).
#include "slipbench/model/dual.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <random>

using namespace slipbench;

namespace {

template <int K>
struct LaneJet {
  double v = 0.0;
  double g[K] = {};
};

template <int K>
LaneJet<K> chain(const LaneJet<K>& a, double fv, double dfdv) {
  LaneJet<K> r;
  r.v = fv;
  for (int i = 0; i < K; ++i) r.g[i] = dfdv * a.g[i];
  return r;
}
template <int K>
LaneJet<K> add(const LaneJet<K>& a, const LaneJet<K>& b) {
  LaneJet<K> r;
  r.v = a.v + b.v;
  for (int i = 0; i < K; ++i) r.g[i] = a.g[i] + b.g[i];
  return r;
}
template <int K>
LaneJet<K> sub(const LaneJet<K>& a, const LaneJet<K>& b) {
  LaneJet<K> r;
  r.v = a.v - b.v;
  for (int i = 0; i < K; ++i) r.g[i] = a.g[i] - b.g[i];
  return r;
}
template <int K>
LaneJet<K> mul(const LaneJet<K>& a, const LaneJet<K>& b) {
  LaneJet<K> r;
  for (int i = 0; i < K; ++i) r.g[i] = a.g[i] * b.v + a.v * b.g[i];
  r.v = a.v * b.v;
  return r;
}
template <int K>
LaneJet<K> div(const LaneJet<K>& a, const LaneJet<K>& b) {
  // The value a true division (a double's, bit for bit), the partials with
  // the reciprocal.
  const double inv = 1.0 / b.v;
  LaneJet<K> r;
  r.v = a.v / b.v;
  for (int i = 0; i < K; ++i) r.g[i] = (a.g[i] - r.v * b.g[i]) * inv;
  return r;
}
template <int K>
LaneJet<K> scale(LaneJet<K> a, double b) {
  a.v *= b;
  for (int i = 0; i < K; ++i) a.g[i] *= b;
  return a;
}

bool same_bits(double a, double b) {
  if (std::isnan(a) && std::isnan(b)) return true;
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

template <int K>
::testing::AssertionResult same(const Jet<K>& j, const LaneJet<K>& r) {
  if (!same_bits(j.val(), r.v))
    return ::testing::AssertionFailure() << "value " << j.val() << " vs " << r.v;
  for (int i = 0; i < K; ++i)
    if (!same_bits(j.grad(i), r.g[i]))
      return ::testing::AssertionFailure()
             << "partial " << i << ": " << j.grad(i) << " vs " << r.g[i];
  return ::testing::AssertionSuccess();
}

/// A random operand pair (Jet and its per-lane twin); about one partial in
/// four is a zero of either sign.
template <int K>
void random_operand(std::mt19937& rng, Jet<K>& j, LaneJet<K>& r) {
  std::normal_distribution<double> n(0.0, 1.5);
  std::uniform_int_distribution<int> pick(0, 7);
  r.v = n(rng);
  for (int i = 0; i < K; ++i) {
    const int p = pick(rng);
    r.g[i] = p == 0 ? 0.0 : (p == 1 ? -0.0 : n(rng));
  }
  j = Jet<K>(r.v);
  for (int i = 0; i < K; ++i) j.set_grad(i, r.g[i]);
}

template <int K>
void check_operations(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> op(0, 20);
  std::normal_distribution<double> n(0.0, 2.0);
  int checked = 0;
  for (int trial = 0; trial < 400; ++trial) {
    Jet<K> a, b;
    LaneJet<K> ra, rb;
    random_operand(rng, a, ra);
    // A chain of operations, each on the previous result and a fresh operand.
    for (int step = 0; step < 12; ++step) {
      random_operand(rng, b, rb);
      const double c = n(rng);
      const int o = op(rng);
      switch (o) {
        case 0:
          a = a + b;
          ra = add(ra, rb);
          break;
        case 1:
          a = a - b;
          ra = sub(ra, rb);
          break;
        case 2:
          a = a * b;
          ra = mul(ra, rb);
          break;
        case 3:
          a = a / b;
          ra = div(ra, rb);
          break;
        case 4:
          a = a + c;
          ra.v += c;
          break;
        case 5:
          a = c - a;
          ra = scale(ra, -1.0);
          ra.v += c;
          break;
        case 6:
          a = a - c;
          ra.v -= c;
          break;
        case 7:
          a = c * a;
          ra = scale(ra, c);
          break;
        case 8: {
          a = a / c;
          const double q = ra.v / c;  // the value divided, the partials scaled
          ra = scale(ra, 1.0 / c);
          ra.v = q;
          break;
        }
        case 9: {
          const double q = c / ra.v;
          a = c / a;
          ra = chain(ra, q, -q / ra.v);
          break;
        }
        case 10:
          a = -a;
          ra = scale(ra, -1.0);
          break;
        case 11:
          a = sin(a);
          ra = chain(ra, std::sin(ra.v), std::cos(ra.v));
          break;
        case 12:
          a = cos(a);
          ra = chain(ra, std::cos(ra.v), -std::sin(ra.v));
          break;
        case 13: {
          const double t = std::tan(ra.v);
          a = tan(a);
          ra = chain(ra, t, 1.0 + t * t);
          break;
        }
        case 14: {
          const double t = std::tanh(ra.v);
          a = tanh(a);
          ra = chain(ra, t, 1.0 - t * t);
          break;
        }
        case 15: {
          const double e = std::exp(ra.v);
          a = exp(a);
          ra = chain(ra, e, e);
          break;
        }
        case 16: {
          const double r = std::sqrt(ra.v);
          a = sqrt(a);
          ra = chain(ra, r, 0.5 / r);
          break;
        }
        case 17: {
          const double r2 = rb.v * rb.v + ra.v * ra.v;
          LaneJet<K> r;
          r.v = std::atan2(ra.v, rb.v);
          for (int i = 0; i < K; ++i) r.g[i] = (rb.v * ra.g[i] - ra.v * rb.g[i]) / r2;
          a = atan2(a, b);
          ra = r;
          break;
        }
        case 18: {
          const double h = std::hypot(ra.v, rb.v);
          LaneJet<K> r;
          r.v = h;
          for (int i = 0; i < K; ++i) r.g[i] = (ra.v * ra.g[i] + rb.v * rb.g[i]) / h;
          a = hypot(a, b);
          ra = r;
          break;
        }
        case 19: {
          Jet<K> s, co;
          sin_cos(a, s, co);
          ASSERT_TRUE(same(co, chain(ra, std::cos(ra.v), -std::sin(ra.v))))
              << "K=" << K << " trial " << trial << " step " << step << " sin_cos (cos)";
          a = s;
          ra = chain(ra, std::sin(ra.v), std::cos(ra.v));
          break;
        }
        default:
          a = a * 3.0 - b;
          ra = sub(scale(ra, 3.0), rb);
          break;
      }
      ASSERT_TRUE(same(a, ra)) << "K=" << K << " trial " << trial << " step " << step << " op "
                               << o;
      ++checked;
      // Restart a chain that left the finite numbers (it would only compare
      // NaN with NaN from there on).
      if (!std::isfinite(ra.v)) random_operand(rng, a, ra);
    }
  }
  EXPECT_EQ(checked, 400 * 12);
}

}  // namespace

TEST(Jet, PackedLanesEqualPerLaneFormulasBitForBit) {
  check_operations<1>(1);
  check_operations<2>(2);
  check_operations<3>(3);  // PoseJet's
  check_operations<4>(4);  // DualJet's (an odd count of doubles: a padding lane)
}

TEST(Jet, SeededInputsAndConstants) {
  const Jet<4> x = Jet<4>::variable(2.5, kJetTheta);
  EXPECT_EQ(x.val(), 2.5);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(x.grad(i), i == kJetTheta ? 1.0 : 0.0) << i;
  const Jet<3> c(-1.25);
  EXPECT_EQ(c.val(), -1.25);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(c.grad(i), 0.0);
  // The product rule through the nesting: d/dθ (θ²) = 2θ in the value's jet.
  const DualJet t(x, Jet<4>(1.0));
  const DualJet sq = t * t;
  EXPECT_EQ(sq.v.val(), 6.25);
  EXPECT_EQ(sq.v.grad(kJetTheta), 5.0);
  EXPECT_EQ(sq.d.val(), 5.0);            // the rate along θ̇ = 1
  EXPECT_EQ(sq.d.grad(kJetTheta), 2.0);  // its θ-derivative
  EXPECT_EQ(value(sq), 6.25);
  EXPECT_EQ(tangent(sq), 5.0);
}
