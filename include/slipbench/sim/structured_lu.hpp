// The LU factorization both Rosenbrock integrators solve their stages with:
// partial pivoting on the coupled block of W = E/(hγ) − J only.
//
// Why: a column j of W whose off-diagonal entries are all zero belongs to a
// state y_j that no equation depends on but its own (the closed loop's wheel
// angles φ1, φ2 always; under a held torque, docs/MODEL.md 6c, also the
// position x1, x2, since the plant's f depends on y only through
// (θ, vn, ω, μ)). Such a state is eliminated last, by one division, once
// the coupled ("core") states are known:
//   W_cc x_c = b_c,   x_j = (b_j − W_jc x_c) / W_jj.
// For the held-torque plant that is a 6×6 factorization instead of 10×10
// (about a fifth of the flops), for the continuous closed loop 8×8.
// Eigen's PartialPivLU of the full matrix gives the same solution (the
// pivots within the core are the same choices; a decoupled column offers
// no pivot below its diagonal), rounded differently.
//
// Contract: compute() then solve(); no heap allocation (fixed-size storage,
// runtime loops over the core's size). A singular core is not detected:
// its zero pivot makes the solution inf/NaN, which the integrators'
// finiteness checks reject as they did with Eigen's LU.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <utility>

namespace slipbench {

template <int N>
class StructuredLU {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;

  /// Factors w. Columns with zero off-diagonal entries and a nonzero
  /// diagonal are the decoupled ones (see the file comment).
  void compute(const Mat& w) {
    nc_ = 0;
    nd_ = 0;
    for (int j = 0; j < N; ++j) {
      bool decoupled = w(j, j) != 0.0;
      for (int i = 0; i < N && decoupled; ++i)
        if (i != j && w(i, j) != 0.0) decoupled = false;
      if (decoupled)
        dec_[nd_++] = j;
      else
        core_[nc_++] = j;
    }
    with_core_size([&]<int NC>() { factor<NC>(w); });
  }

  /// x = w⁻¹ b (x may alias b).
  void solve(const Vec& b, Vec& x) const {
    with_core_size([&]<int NC>() { solve_core<NC>(b, x); });
  }
  /// Returns w⁻¹ b.
  Vec solve(const Vec& b) const {
    Vec x;
    solve(b, x);
    return x;
  }

  /// The size of the coupled block last factored.
  int core_size() const { return nc_; }

 private:
  // The kernels take the core's size as a template argument, so that their
  // loops unroll as Eigen's fixed-size ones do (with runtime bounds the
  // 6×6 solve cost as much as Eigen's 10×10 one); with_core_size
  // dispatches on the size found by compute().
  template <class F, int NC = N>
  void with_core_size(F&& f) const {
    if constexpr (NC == 0) {
      f.template operator()<0>();
    } else {
      if (nc_ == NC) return f.template operator()<NC>();
      with_core_size<F, NC - 1>(std::forward<F>(f));
    }
  }

  template <int NC>
  void factor(const Mat& w) {
    for (int b = 0; b < NC; ++b)
      for (int a = 0; a < NC; ++a) lu_(a, b) = w(core_[a], core_[b]);
    int order[N > 0 ? N : 1];
    for (int a = 0; a < NC; ++a) order[a] = a;
    for (int k = 0; k < NC; ++k) {
      int p = k;
      double best = std::abs(lu_(k, k));
      for (int i = k + 1; i < NC; ++i)
        if (std::abs(lu_(i, k)) > best) {
          best = std::abs(lu_(i, k));
          p = i;
        }
      if (p != k) {
        for (int j = 0; j < NC; ++j) std::swap(lu_(k, j), lu_(p, j));
        std::swap(order[k], order[p]);
      }
      const double inv = 1.0 / lu_(k, k);
      pinv_[k] = inv;
      for (int i = k + 1; i < NC; ++i) lu_(i, k) *= inv;
      for (int j = k + 1; j < NC; ++j) {
        const double ukj = lu_(k, j);
        for (int i = k + 1; i < NC; ++i) lu_(i, j) -= lu_(i, k) * ukj;
      }
    }
    // The row permutation composed with the gather of the core's rows, so
    // that solve() reads b in pivot order directly.
    for (int a = 0; a < NC; ++a) src_[a] = core_[order[a]];
    for (int m = 0; m < nd_; ++m) {
      const int d = dec_[m];
      dinv_[m] = 1.0 / w(d, d);
      for (int b = 0; b < NC; ++b) wd_(m, b) = w(d, core_[b]);
    }
  }

  template <int NC>
  void solve_core(const Vec& b, Vec& x) const {
    double xc[N > 0 ? N : 1] = {};
    for (int a = 0; a < NC; ++a) xc[a] = b[src_[a]];
    for (int k = 0; k < NC; ++k) {
      const double xk = xc[k];
      for (int i = k + 1; i < NC; ++i) xc[i] -= lu_(i, k) * xk;
    }
    for (int k = NC - 1; k >= 0; --k) {
      xc[k] *= pinv_[k];
      const double xk = xc[k];
      for (int i = 0; i < k; ++i) xc[i] -= lu_(i, k) * xk;
    }
    // The decoupled states read b before x overwrites it (x may alias b).
    double xd[N > 0 ? N : 1] = {};
    for (int m = 0; m < nd_; ++m) {
      double s = b[dec_[m]];
      for (int a = 0; a < NC; ++a) s -= wd_(m, a) * xc[a];
      xd[m] = s * dinv_[m];
    }
    for (int a = 0; a < NC; ++a) x[core_[a]] = xc[a];
    for (int m = 0; m < nd_; ++m) x[dec_[m]] = xd[m];
  }

  Mat lu_, wd_;
  double pinv_[N] = {}, dinv_[N] = {};
  int core_[N] = {}, dec_[N] = {}, src_[N] = {};
  int nc_ = 0, nd_ = 0;
};

}  // namespace slipbench
