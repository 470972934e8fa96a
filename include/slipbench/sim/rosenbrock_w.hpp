// An adaptive Rosenbrock–W integrator for E ẏ = f(t, y) with a constant
// diagonal mass matrix E (singular E allowed: index-1 DAEs) that keeps its
// Jacobian and the LU of its iteration matrix across steps.
//
// Method: ROS34PW2 of Rang & Angermann ("New Rosenbrock W-methods of order 3
// for partial differential algebraic equations of index 1", BIT 45, 2005):
// 4 stages, order 3 with an embedded order-2 solution, L-stable
// (R(∞) = 0), stiffly accurate, and a W-method: its order conditions hold for
// any matrix in place of the Jacobian J, so J (and W = E/(hγ) − J with its LU)
// may be kept from an earlier step. The dense output is the order-3 formula
// PETSc registers for this method (TSROSWRA34PW2's binterpt). The
// coefficients below are the published original form (Γ, A, b, b̂) moved to
// the transformed form of Hairer & Wanner VI.7 (a = AΓ⁻¹, C = diag(1/γ) − Γ⁻¹,
// m = bᵀΓ⁻¹) in 40-digit arithmetic; tests/sim/rosenbrock_test.cpp
// (RosenbrockW.*) recovers the original form from them and checks the order
// with exact, wrong and kept Jacobians.
//
// Why a W-method here: under sampled-data control (docs/MODEL.md 6c) a lap
// at 100 Hz is tens of thousands of short steps, one or a few per sample,
// each restarted after a held-torque jump. RODAS4P (rosenbrock.hpp) needs the
// exact Jacobian at every step and factors W every step; its 6 stages and
// the LU are most of a sampled step's cost. ROS34PW2 has 4 stages and,
// between Jacobian updates, only triangular solves. Measured, it does not
// pay here (docs/MODEL.md 6a.3, benchmarks/README.md): its order 3 takes
// more steps than RODAS4P's 4 (on the soft 100 Hz lap, 10.6 per interval
// against 5.6), and continuous laps at a stiff ε reject a kept J every
// second or third step. (Its sampled runs' rejections, 41,198 on that lap
// until 0.13, came from resuming with the step size reached, not from the
// kept J: 61 with the resume rule of stepper.cpp.) It is
// `sim.integrator = ros34pw2`, not the default.
//
// Reuse policy (documented in docs/MODEL.md 6a.3):
//  * J (and ∂f/∂t) is evaluated at the start of a step when there is none
//    yet, after invalidate() (a restart at a state event: the right-hand side
//    jumped), when the last attempt was rejected with a J from an earlier
//    step, or when J has served `jac_max_age` accepted steps. For a
//    singular E (an index-1 DAE) J is evaluated at every step: the W
//    property covers the differential rows only, and a kept ∂g/∂y leaves
//    the step off the constraint (the stepper also projects each accepted
//    point onto it, src/sim/stepper.cpp).
//  * W is factored again when J was evaluated or when the step size differs
//    from the one W was factored for by more than `w_ratio` (relative). A
//    step of size h solved with W(h_W) is the W-method with the approximate
//    Jacobian J − E(1/(hγ) − 1/(h_Wγ)): the algebraic rows (E = 0) keep the
//    exact ∂g/∂y, which index-1 DAEs need; the differential rows get a
//    diagonal shift of at most w_ratio/(hγ). The default w_ratio = 0
//    factors W whenever h changed: on the paper's soft laps the 0.2 first
//    tried cost a third more rejected steps.
//  * A rejection never keeps a stale J: the retry evaluates J afresh.
//
// System interface: as Rosenbrock (rosenbrock.hpp). All storage is
// fixed-size: no heap allocation inside a step.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

#include "slipbench/sim/rosenbrock.hpp"
#include "slipbench/sim/structured_lu.hpp"
#include "slipbench/util/defaults.hpp"

namespace slipbench {

/// ROS34PW2 in transformed form (see the file comment).
struct Ros34pw2Tableau {
  static constexpr double gamma = 0.435866521508459;
  static constexpr double a[4][3] = {
      {0, 0, 0},
      {2.0, 0, 0},
      {1.4192173174557647, -0.25923221167296971, 0},
      {4.1847604823191607, -0.28519201735549591, 2.2942803602790417}};
  static constexpr double c[4][3] = {
      {0, 0, 0},
      {-4.5885607205580835, 0, 0},
      {-4.1847604823191607, 0.28519201735549591, 0},
      {-6.3681792001283578, -6.7956209444668362, 2.8700986043310561}};
  /// Stiffly accurate: y₁ = (stage-4 argument) + u₄, i.e. m = (a₄ⱼ, 1).
  /// Error estimate y₁ − ŷ₁ = Σ e_j u_j, e = m − m̂.
  static constexpr double e[4] = {0.27774994764796811, -1.403239895175999, 1.7726301276675507, 0.5};
  /// Stage times t₀ + α_i h and ∂f/∂t weights γ_i (row sums of A and Γ).
  static constexpr double alpha[4] = {0.0, 0.87173304301691801, 0.73157995778885238, 1.0};
  static constexpr double gam[4] = {0.435866521508459, -0.43586652150845901, -0.41333337623388649,
                                    0.0};
  /// Dense output y(t₀ + θh) = y₀ + Σ_k θ^(k+1) Σ_j d[k][j] u_j.
  static constexpr double d[3][4] = {
      {0.83265902315438387, -1.4616213371246554, 1.869015404898761e-15, -2.398120075195581},
      {4.52078420052035, -4.7279543222840097, 9.7529396851681697, 5.5019597901121202},
      {-1.1686827413555689, 5.9043836420531741, -7.4586593248891327, -2.103839714916539}};
};

/// The integrator. Not thread-safe (work arrays are members): one per run.
/// Keeps no reference to the system, which every call takes. Times in s.
template <int N>
class RosenbrockW {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  using T = Ros34pw2Tableau;

  struct Options {
    double rtol = defaults::kRtol;
    double atol = defaults::kAtol;
    double h_max = std::numeric_limits<double>::infinity();
    double h_min = 1e-14;  ///< absolute floor on the step size [s]
    long max_steps = defaults::kMaxSteps;
    int jac_max_age = 20;        ///< accepted steps one Jacobian may serve
    double w_ratio = 0.0;        ///< |h/h_W − 1| up to which W's LU is kept
    bool test_algebraic = true;  ///< false: detail::error_norm skips E_i = 0
  };

  explicit RosenbrockW(const Options& o) : opt_(o) {}

  const Options& options() const { return opt_; }
  const IntegratorStats& stats() const { return stats_; }

  /// The next step evaluates J afresh (call after a jump of the right-hand
  /// side at a state event).
  void invalidate() { have_jac_ = false; }

  /// The starting-step heuristic of Rosenbrock::initial_step.
  template <class Sys>
  double initial_step(Sys& sys, const Vec& y, double span, double t = 0.0) {
    return detail::initial_step(sys, y, span, t, opt_, stats_);
  }

  /// As Rosenbrock::step_to: tries steps from (t, y), first of size h,
  /// never past t_limit, until one is accepted.
  template <class Sys>
  StepStatus step_to(Sys& sys, double t, const Vec& y, double h, double t_limit) {
    const Vec& E = sys.mass();
    dae_ = (E.array() == 0.0).any();
    detail::eval_rhs(sys, t, y, f0_);
    ++stats_.rhs_evals;
    bool last_rejected = false;
    h = std::min(h, opt_.h_max);
    for (;;) {
      if (stats_.steps + stats_.rejected >= opt_.max_steps) return StepStatus::kStepLimit;
      bool clipped = false;
      if (t + h >= t_limit) {
        h = t_limit - t;
        clipped = true;
      }
      if (h < opt_.h_min) return StepStatus::kStepTooSmall;
      // A retry after a rejection re-evaluates J unless it was evaluated at
      // this very point (then the step size, not J, was the problem).
      const bool stale = jac_age_ > 0 || jac_t_ != t;
      bool fresh = false;
      // Singular E (an index-1 DAE, ε = 0): the W property does not extend
      // to the algebraic rows; a kept ∂g/∂y leaves y₁ off the constraint
      // g = 0 by O(‖ΔJ‖), the drift grows with J's age, and the next fresh J
      // meets an inconsistent start (step-size underflow, measured on the
      // paper's rigid lap). So J is never kept for a DAE.
      const int max_age = dae_ ? 1 : opt_.jac_max_age;
      if (!have_jac_ || jac_age_ >= max_age || (last_rejected && stale)) {
        evaluate_jacobian(sys, t, y);
        fresh = true;
      }
      if (fresh || !have_lu_ || std::abs(h / h_w_ - 1.0) > opt_.w_ratio) {
        W_ = -J_;
        W_.diagonal() += E / (h * T::gamma);
        lu_.compute(W_);
        ++stats_.decompositions;
        have_lu_ = true;
        h_w_ = h;
      }
      // Stage 1.
      if (has_ft_) {
        ftmp_ = f0_ + (h * T::gam[0]) * ft_;
        lu_.solve(ftmp_, u_[0]);
      } else {
        lu_.solve(f0_, u_[0]);
      }
      // Stages 2..4.
      for (int i = 1; i < 4; ++i) {
        ytmp_ = y;
        ctmp_.setZero();
        for (int j = 0; j < i; ++j) {
          ytmp_ += T::a[i][j] * u_[j];
          ctmp_ += (T::c[i][j] / h) * u_[j];
        }
        detail::eval_rhs(sys, t + T::alpha[i] * h, ytmp_, ftmp_);
        ++stats_.rhs_evals;
        ftmp_ += E.cwiseProduct(ctmp_);
        if (has_ft_ && T::gam[i] != 0.0) ftmp_ += (h * T::gam[i]) * ft_;
        lu_.solve(ftmp_, u_[i]);
      }
      y1_ = ytmp_ + u_[3];  // stiffly accurate
      // The embedded error, in the stage-argument buffer (free until the
      // next attempt).
      ctmp_ = T::e[0] * u_[0] + T::e[1] * u_[1] + T::e[2] * u_[2] + T::e[3] * u_[3];
      const double err = detail::error_norm(ctmp_, y, y1_, E, opt_);
      if (!std::isfinite(err)) {
        ++stats_.rejected;
        h *= 0.25;
        if (h < opt_.h_min) return StepStatus::kNonFinite;
        last_rejected = true;
        continue;
      }
      // Embedded order 2: h_new = h·clamp(0.9 err^(−1/3)).
      double fac = 0.9 * std::cbrt(1.0 / std::max(err, 1e-10));
      fac = std::clamp(fac, 0.2, 6.0);
      if (err <= 1.0) {
        ++stats_.steps;
        ++jac_age_;
        t0_ = t;
        h_ = h;
        t1_ = clipped ? t_limit : t + h;
        y0_ = y;
        for (int k = 0; k < 3; ++k)
          rd_[k] =
              T::d[k][0] * u_[0] + T::d[k][1] * u_[1] + T::d[k][2] * u_[2] + T::d[k][3] * u_[3];
        if (last_rejected) fac = std::min(fac, 1.0);
        h_next_ = std::min(h * fac, opt_.h_max);
        return StepStatus::kAccepted;
      }
      ++stats_.rejected;
      last_rejected = true;
      h *= std::min(fac, 0.9);
    }
  }

  double t0() const { return t0_; }
  double t1() const { return t1_; }
  const Vec& y1() const { return y1_; }
  double h_next() const { return h_next_; }

  /// Dense output of the last accepted step (same validity rules as
  /// Rosenbrock::dense). At θ = 1 it is y₁ up to rounding (Σ_k d[k] = m).
  void dense(double t, Vec& out) const {
    const double th = (t - t0_) / h_;
    if (th == 1.0) {
      out = y1_;
      return;
    }
    out = y0_ + th * (rd_[0] + th * (rd_[1] + th * rd_[2]));
  }

 private:
  template <class Sys>
  void evaluate_jacobian(Sys& sys, double t, const Vec& y) {
    has_ft_ = detail::eval_jacobian(sys, t, y, f0_, J_, ft_, stats_);
    have_jac_ = true;
    have_lu_ = false;
    jac_age_ = 0;
    jac_t_ = t;
  }

  Options opt_;
  IntegratorStats stats_;
  Vec f0_, ft_, ytmp_, ftmp_, ctmp_, y0_, y1_;
  Vec u_[4];
  Vec rd_[3];
  Mat J_, W_;
  StructuredLU<N> lu_;
  bool have_jac_ = false, have_lu_ = false, has_ft_ = false, dae_ = false;
  int jac_age_ = 0;
  double jac_t_ = std::numeric_limits<double>::quiet_NaN();
  double h_w_ = 1.0;
  double t0_ = 0, t1_ = 0, h_ = 1, h_next_ = 0;
};

}  // namespace slipbench
