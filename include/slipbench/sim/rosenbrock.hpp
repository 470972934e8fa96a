// An adaptive, L-stable, stiffly accurate Rosenbrock integrator for
// E ẏ = f(y) with a constant diagonal mass matrix E (singular E allowed:
// index-1 DAEs).
//
// Method: the stiffly accurate RODAS family of Hairer & Wanner ("Solving
// ODEs II", 2nd ed., section VI.4, code RODAS) with an embedded solution and
// a continuous (dense) output; coefficient tables RODAS4 (Hairer & Wanner)
// and RODAS4P (Steinebach 1995, no order reduction on the Prothero–Robinson
// problem and index-1 DAEs), 6 stages of order 4 (embedded 3), and Rodas5P
// (Steinebach 2023), 8 stages of order 5 (embedded 4), in the transformed
// form
//   (E/(hγ) − J) u_i = f(t₀ + α_i h, y + Σ_j a_ij u_j) + E Σ_j (c_ij/h) u_j
//                      + γ_i h ∂f/∂t,
//   y₁ = y₀ + Σ_j m_j u_j,  err = u_s (s stages),
// with J the exact (or finite-difference) Jacobian at (t₀, y₀), and α_i, γ_i
// the row sums of the original form's α_ij and γ_ij (Hairer & Wanner (7.4'):
// the non-autonomous form equals the method applied to the system with t
// appended as a state). All three methods are
// L-stable and stiffly accurate, so the fast slip of the plant (eigenvalues
// ∝ −1/ε) is damped in one step whatever ε ≥ 0, and the cost does not grow
// as ε → 0.
//
// The stepper knows nothing of the system (Boost.Odeint's design): it is a
// template over a System with
//   static constexpr int N;
//   void rhs(const Vec& y, Vec& f);                         // f(y)
//   void jacobian(const Vec& y, const Vec& f, Mat& J);      // ∂f/∂y at y
//   const Vec& mass() const;                                // diagonal of E
// or, for a non-autonomous system, rhs(t, y, f), jacobian(t, y, f, J) and
//   bool time_derivative(double t, const Vec& y, const Vec& f, Vec& ft);
// (∂f/∂t at (t, y); false: f does not depend on t here, ft untouched). All storage is fixed-size
// Eigen: no heap allocation inside a step (tests/sim/alloc_test.cpp counts them).
//
// One call of `step` tries steps from (t, y) until one is accepted or the
// step size underflows, and leaves the accepted step's dense output; the
// caller decides how far to commit (it may truncate the step at an event).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>

#include "slipbench/sim/structured_lu.hpp"
#include "slipbench/util/defaults.hpp"

namespace slipbench {

/// The most stages a RODAS-type tableau has here (Rodas5P).
inline constexpr int kMaxRodasStages = 8;

/// Coefficients of a stiffly accurate RODAS-type method (transformed form)
/// with s = `stages` stages: the last stage's argument is the embedded
/// solution and the solution adds its increment (y₁ = Y_s + u_s, err = u_s).
/// Rows and columns past `stages` are zero and never read.
struct RodasTableau {
  const char* name;
  int stages;       ///< s: 6 (RODAS4, RODAS4P) or 8 (Rodas5P)
  int order;        ///< p: the error estimate u_s is O(h^p), so h scales as err^(−1/p)
  int dense;        ///< interpolation vectors: 2 (rd1, rd2) or 3 (rd1, rd2, rd3)
  int dense_terms;  ///< how many u_j the interpolation vectors sum (5 or 8)
  double gamma;
  /// a_ij for stages 2..s (row i uses j < i); row s − 1 holds m for u₁..u_(s−1)
  double a[kMaxRodasStages][kMaxRodasStages - 1];
  double c[kMaxRodasStages][kMaxRodasStages - 1];  ///< c_ij
  /// dense output: rd_k = Σ_j h[k][j] u_j over j < dense_terms
  double h[3][kMaxRodasStages];
  double alpha[kMaxRodasStages];  ///< stage times t₀ + α_i h (row sums of the original α_ij)
  double
      gam[kMaxRodasStages];  ///< γ_i, the row sums of the original γ_ij (γ₁ = γ): the ∂f/∂t terms
};

/// RODAS4 (Hairer & Wanner, rodas.f).
inline const RodasTableau& rodas4_tableau() {
  static const RodasTableau t = {
      "rodas4",
      6,
      4,
      2,
      5,
      0.25,
      {{0, 0, 0, 0, 0},
       {1.544000000000000, 0, 0, 0, 0},
       {0.9466785280815826, 0.2557011698983284, 0, 0, 0},
       {3.314825187068521, 2.896124015972201, 0.9986419139977817, 0, 0},
       {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950, 0},
       {1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950, 1.0}},
      {{0, 0, 0, 0, 0},
       {-5.668800000000000, 0, 0, 0, 0},
       {-2.430093356833875, -0.2063599157091915, 0, 0, 0},
       {-0.1073529058151375, -9.594562251023355, -20.47028614809616, 0, 0},
       {7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160, 0},
       {8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136,
        -6.058818238834054}},
      {{10.12623508344586, -7.487995877610167, -34.80091861555747, -7.992771707568823,
        1.025137723295662},
       {-0.6762803392801253, 6.087714651680015, 16.43084320892478, 24.76722511418386,
        -6.594389125716872}},
      {0.0, 0.386, 0.21, 0.63, 1.0, 1.0},
      {0.25, -0.1043, 0.1035, -0.3620000000000023e-01, 0.0, 0.0}};
  return t;
}

/// RODAS4P (Steinebach 1995).
inline const RodasTableau& rodas4p_tableau() {
  static const RodasTableau t = {
      "rodas4p",
      6,
      4,
      2,
      5,
      0.25,
      {{0, 0, 0, 0, 0},
       {3.0, 0, 0, 0, 0},
       {1.831036793486759, 0.4955183967433795, 0, 0, 0},
       {2.304376582692669, -0.05249275245743001, -1.176798761832782, 0, 0},
       {-7.170454962423024, -4.741636671481785, -16.31002631330971, -1.062004044111401, 0},
       {-7.170454962423024, -4.741636671481785, -16.31002631330971, -1.062004044111401, 1.0}},
      {{0, 0, 0, 0, 0},
       {-12.0, 0, 0, 0, 0},
       {-8.791795173947035, -2.207865586973518, 0, 0, 0},
       {10.81793056857153, 6.780270611428266, 19.53485944642410, 0, 0},
       {34.19095006749676, 15.49671153725963, 54.74760875964130, 14.16005392148534, 0},
       {34.62605830930532, 15.30084976114473, 56.99955578662667, 18.40807009793095,
        -5.714285714285717}},
      {{25.09876703708589, 11.62013104361867, 28.49148307714626, -5.664021568594133, 0},
       {1.638054557396973, -0.7373619806678748, 8.477918219238990, 15.99253148779520,
        -1.882352941176471}},
      {0.0, 0.75, 0.21, 0.63, 1.0, 1.0},
      {0.25, -0.5, -0.023504, -0.0362, 0.0, 0.0}};
  return t;
}

/// Rodas5P (Steinebach 2023, "Construction of Rosenbrock–Wanner method
/// Rodas5P and numerical benchmarks within the Julia Differential Equations
/// package", BIT 63:27; the coefficients as OrdinaryDiffEq.jl tabulates
/// them): order 5 with an embedded order-4 solution and a fourth-order
/// interpolant, 8 stages, stiffly accurate (the last two stages' arguments
/// are the previous ones plus an increment: a₇ = (a₆, 1), a₈ = (a₆, 1, 1),
/// evaluated at t₀ + h), built like RODAS4P to avoid order reduction on the
/// Prothero–Robinson problem and index-1 DAEs.
inline const RodasTableau& rodas5p_tableau() {
  static const RodasTableau t = [] {
    RodasTableau r = {"rodas5p", 8, 5, 3, 8, 0.21193756319429014, {}, {}, {}, {}, {}};
    const double a[6][5] = {
        {0, 0, 0, 0, 0},
        {3.0, 0, 0, 0, 0},
        {2.849394379747939, 0.45842242204463923, 0, 0, 0},
        {-6.954028509809101, 2.489845061869568, -10.358996098473584, 0, 0},
        {2.8029986275628964, 0.5072464736228206, -0.3988312541770524, -0.04721187230404641, 0},
        {-7.502846399306121, 2.561846144803919, -11.627539656261098, -0.18268767659942256,
         0.030198172008377946}};
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 5; ++j) r.a[i][j] = a[i][j];
    for (int i = 6; i < 8; ++i) {
      for (int j = 0; j < 5; ++j) r.a[i][j] = a[5][j];
      for (int j = 5; j < i; ++j) r.a[i][j] = 1.0;
    }
    const double c[8][7] = {
        {0, 0, 0, 0, 0, 0, 0},
        {-14.155112264123755, 0, 0, 0, 0, 0, 0},
        {-17.97296035885952, -2.859693295451294, 0, 0, 0, 0, 0},
        {147.12150275711716, -1.41221402718213, 71.68940251302358, 0, 0, 0, 0},
        {165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306, 0, 0, 0},
        {24.854864614690072, -3.0009227002832186, 47.4931110020768, 5.5814197821558125,
         -0.6610691825249471, 0, 0},
        {30.91273214028599, -3.1208243349937974, 77.79954646070892, 34.28646028294783,
         -19.097331116725623, -28.087943162872662, 0},
        {37.80277123390563, -3.2571969029072276, 112.26918849496327, 66.9347231244047,
         -40.06618937091002, -54.66780262877968, -9.48861652309627}};
    for (int i = 0; i < 8; ++i)
      for (int j = 0; j < 7; ++j) r.c[i][j] = c[i][j];
    const double h[3][8] = {
        {25.948786856663858, -2.5579724845846235, 10.433815404888879, -2.3679251022685204,
         0.524948541321073, 1.1241088310450404, 0.4272876194431874, -0.17202221070155493},
        {-9.91568850695171, -0.9689944594115154, 3.0438037242978453, -24.495224566215796,
         20.176138334709044, 15.98066361424651, -6.789040303419874, -6.710236069923372},
        {11.419903575922262, 2.8879645146136994, 72.92137995996029, 80.12511834622643,
         -52.072871366152654, -59.78993625266729, -0.15582684282751913, 4.883087185713722}};
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < 8; ++j) r.h[k][j] = h[k][j];
    const double alpha[8] = {0,
                             0.6358126895828704,
                             0.4095798393397535,
                             0.9769306725060716,
                             0.4288403609558664,
                             1.0,
                             1.0,
                             1.0};
    const double gam[8] = {0.21193756319429014,
                           -0.42387512638858027,
                           -0.3384627126235924,
                           1.8046452872882734,
                           2.325825639765069,
                           0,
                           0,
                           0};
    for (int i = 0; i < 8; ++i) {
      r.alpha[i] = alpha[i];
      r.gam[i] = gam[i];
    }
    return r;
  }();
  return t;
}

/// Outcome of one `step` call.
enum class StepStatus {
  kAccepted,      ///< a step was accepted
  kStepTooSmall,  ///< the step size fell below h_min (repeated rejections)
  kNonFinite,     ///< the solution stayed non-finite down to h_min
  kStepLimit,     ///< max_steps attempts (accepted + rejected) used up
};

/// Work counters.
struct IntegratorStats {
  long steps = 0;           ///< accepted steps
  long rejected = 0;        ///< rejected steps
  long rhs_evals = 0;       ///< f evaluations by the stages (the system counts its own too)
  long jac_evals = 0;       ///< Jacobian evaluations
  long decompositions = 0;  ///< LU decompositions
};

// What Rosenbrock and RosenbrockW (rosenbrock_w.hpp) share: the system
// interface's two rhs forms and the starting-step heuristic. One copy, so
// that both methods start from the same h for the same system.
namespace detail {

/// f = f(t, y) for a non-autonomous system (rhs(t, y, f)), else f(y).
template <class Sys, class Vec>
void eval_rhs(Sys& sys, double t, const Vec& y, Vec& f) {
  if constexpr (requires { sys.rhs(t, y, f); })
    sys.rhs(t, y, f);
  else
    sys.rhs(y, f);
}

/// J = ∂f/∂y at (t, y), f = f(t, y) (for a non-autonomous system
/// jacobian(t, y, f, J), else jacobian(y, f, J)), counted in `stats`; and
/// ft = ∂f/∂t if the system has time_derivative and says it depends on t.
/// Returns whether ft was set.
template <class Sys, class Vec, class Mat>
bool eval_jacobian(Sys& sys, double t, const Vec& y, const Vec& f, Mat& J, Vec& ft,
                   IntegratorStats& stats) {
  if constexpr (requires { sys.jacobian(t, y, f, J); })
    sys.jacobian(t, y, f, J);
  else
    sys.jacobian(y, f, J);
  ++stats.jac_evals;
  if constexpr (requires { sys.time_derivative(t, y, f, ft); })
    return sys.time_derivative(t, y, f, ft);
  return false;
}

/// f = f(t, y), J and (if the system has it and depends on t) ft, as
/// eval_rhs then eval_jacobian give them; in one call where the system has
/// rhs_and_jacobian (ClosedLoop: the exact Jacobian's jets carry f), so that
/// a step does not evaluate the law twice at its first point. Returns
/// whether ft was set.
template <class Sys, class Vec, class Mat>
bool eval_rhs_and_jacobian(Sys& sys, double t, const Vec& y, Vec& f, Mat& J, Vec& ft,
                           IntegratorStats& stats) {
  ++stats.rhs_evals;
  if constexpr (requires { sys.rhs_and_jacobian(t, y, f, J); }) {
    sys.rhs_and_jacobian(t, y, f, J);
    ++stats.jac_evals;
    if constexpr (requires { sys.time_derivative(t, y, f, ft); })
      return sys.time_derivative(t, y, f, ft);
    return false;
  } else {
    eval_rhs(sys, t, y, f);
    return eval_jacobian(sys, t, y, f, J, ft, stats);
  }
}

/// The step's error norm: the RMS over the tested components of the
/// embedded error e scaled by atol + rtol·max(|y0_i|, |y1_i|) (docs/MODEL.md
/// 6a.3). The tested components are all N, or with opt.test_algebraic =
/// false those of nonzero mass E_i only (IDA's IDASetSuppressAlg). +∞ if y1
/// or the norm is not finite (the caller then cuts the step; y1 is checked
/// in every component, tested or not).
template <class Vec, class Opts>
double error_norm(const Vec& e, const Vec& y0, const Vec& y1, const Vec& E, const Opts& opt) {
  constexpr int N = Vec::RowsAtCompileTime;
  if (!y1.allFinite()) return std::numeric_limits<double>::infinity();
  double err = 0;
  int n = 0;
  for (int i = 0; i < N; ++i) {
    if (!opt.test_algebraic && E[i] == 0) continue;
    const double sc = opt.atol + opt.rtol * std::max(std::abs(y0[i]), std::abs(y1[i]));
    err += (e[i] / sc) * (e[i] / sc);
    ++n;
  }
  err = std::sqrt(err / std::max(n, 1));
  return std::isfinite(err) ? err : std::numeric_limits<double>::infinity();
}

/// A starting step size for (t, y) and f(t, y) (Hairer & Wanner's
/// heuristic, with algebraic rows — zero mass — left out), clamped to
/// [opt.h_min, min(opt.h_max, span)]. Counts its f evaluation in `stats`.
/// Opts: any integrator Options with rtol, atol, h_min and h_max.
template <class Sys, class Vec, class Opts>
double initial_step(Sys& sys, const Vec& y, double span, double t, const Opts& opt,
                    IntegratorStats& stats) {
  constexpr int N = Vec::RowsAtCompileTime;
  Vec f;
  eval_rhs(sys, t, y, f);
  ++stats.rhs_evals;
  double d0 = 0, d1 = 0;
  int n = 0;
  for (int i = 0; i < N; ++i) {
    if (sys.mass()[i] == 0) continue;
    const double sc = opt.atol + opt.rtol * std::abs(y[i]);
    d0 += (y[i] / sc) * (y[i] / sc);
    d1 += (f[i] / sc) * (f[i] / sc);
    ++n;
  }
  d0 = std::sqrt(d0 / std::max(n, 1));
  d1 = std::sqrt(d1 / std::max(n, 1));
  double h = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  if (!std::isfinite(h)) h = 1e-6;
  return std::clamp(h, opt.h_min, std::min(opt.h_max, span));
}

}  // namespace detail

/// The integrator. Not thread-safe (its work arrays are members): one per
/// run. It keeps no reference to the system, which every call takes, but
/// keeps a reference to its tableau (Options::tableau), which must outlive
/// it; rodas4_tableau(), rodas4p_tableau() and rodas5p_tableau() are static. Times in s.
template <int N>
class Rosenbrock {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;

  struct Options {
    double rtol = defaults::kRtol;
    double atol = defaults::kAtol;
    double h_max = std::numeric_limits<double>::infinity();
    double h_min = 1e-14;  ///< absolute floor on the step size [s]
    long max_steps = defaults::kMaxSteps;
    const RodasTableau* tableau = &rodas4p_tableau();
    bool test_algebraic = true;  ///< false: detail::error_norm skips E_i = 0
  };

  explicit Rosenbrock(const Options& o) : opt_(o), tab_(*o.tableau) {}

  const Options& options() const { return opt_; }
  const IntegratorStats& stats() const { return stats_; }

  /// A starting step size for (y, f(y)) (Hairer & Wanner's heuristic, with
  /// algebraic rows — zero mass — left out).
  template <class Sys>
  double initial_step(Sys& sys, const Vec& y, double span, double t = 0.0) {
    return detail::initial_step(sys, y, span, t, opt_, stats_);
  }

  /// Tries steps from (t, y), first with size h, never past t_limit, until
  /// one is accepted. On kAccepted: t1(), y1(), dense() describe the step and
  /// h_next() proposes the next size. On any other status they do not (see
  /// dense()); the caller keeps its own last accepted point.
  template <class Sys>
  StepStatus step(Sys& sys, double t, const Vec& y, double h) {
    return step_to(sys, t, y, h, std::numeric_limits<double>::infinity());
  }

  template <class Sys>
  StepStatus step_to(Sys& sys, double t, const Vec& y, double h, double t_limit) {
    const RodasTableau& tb = tab_;
    const bool has_ft = detail::eval_rhs_and_jacobian(sys, t, y, f0_, J_, ft_, stats_);
    const Vec& E = sys.mass();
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
      W_ = -J_;
      W_.diagonal() += E / (h * tb.gamma);
      lu_.compute(W_);
      ++stats_.decompositions;

      // Stage 1.
      if (has_ft) {
        ftmp_ = f0_ + (h * tb.gam[0]) * ft_;
        lu_.solve(ftmp_, u_[0]);
      } else {
        lu_.solve(f0_, u_[0]);
      }
      // Stages 2..s.
      const int ns = tb.stages;
      for (int i = 1; i < ns; ++i) {
        ytmp_ = y;
        ctmp_.setZero();
        for (int j = 0; j < i; ++j) {
          ytmp_ += tb.a[i][j] * u_[j];
          ctmp_ += (tb.c[i][j] / h) * u_[j];
        }
        detail::eval_rhs(sys, t + tb.alpha[i] * h, ytmp_, ftmp_);
        ++stats_.rhs_evals;
        ftmp_ += E.cwiseProduct(ctmp_);
        if (has_ft && tb.gam[i] != 0.0) ftmp_ += (h * tb.gam[i]) * ft_;
        lu_.solve(ftmp_, u_[i]);
      }
      // Stage-s argument (= embedded solution) + u_s is the solution.
      y1_ = ytmp_ + u_[ns - 1];
      const double err = detail::error_norm(u_[ns - 1], y, y1_, E, opt_);
      if (!std::isfinite(err)) {
        ++stats_.rejected;
        h *= 0.25;
        if (h < opt_.h_min) return StepStatus::kNonFinite;
        last_rejected = true;
        continue;
      }
      // Step-size factor (Hairer & Wanner, IV.8): h_new = h·clamp(0.9 err^(−1/p))
      // (−1/4 is −0.25 exactly: RODAS4P's factors are the 6-stage code's).
      double fac = 0.9 * std::pow(std::max(err, 1e-10), -1.0 / tb.order);
      fac = std::clamp(fac, 0.2, 6.0);
      if (err <= 1.0) {
        ++stats_.steps;
        t0_ = t;
        h_ = h;
        t1_ = clipped ? t_limit : t + h;
        y0_ = y;
        for (int k = 0; k < tb.dense; ++k) {
          rd_[k].setZero();
          for (int j = 0; j < tb.dense_terms; ++j) rd_[k] += tb.h[k][j] * u_[j];
        }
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

  /// Dense output on [t0, t1] of the last accepted step:
  /// y(t0 + θh) = (1−θ) y₀ + θ (y₁ + (1−θ)(rd1 + θ rd2)), and for Rodas5P
  /// (1−θ) y₀ + θ (y₁ + (1−θ)(rd1 + θ (rd2 + θ rd3))).
  /// Valid for t in [t0, t1] only. Nothing is checked: at any other t the
  /// same polynomial is evaluated (θ outside [0, 1]: extrapolation, with an
  /// error growing with the distance); before the first accepted step the
  /// values are indeterminate. Every attempt overwrites y1(), so after a
  /// step() or step_to() that did not return kAccepted, y1() is the last
  /// rejected trial's and dense() mixes it with the older step: neither may
  /// be used until the next accepted step.
  void dense(double t, Vec& out) const {
    const double th = (t - t0_) / h_;
    if (tab_.dense == 3)  // Rodas5P's fourth-order interpolant
      out = (1.0 - th) * y0_ + th * (y1_ + (1.0 - th) * (rd_[0] + th * (rd_[1] + th * rd_[2])));
    else
      out = (1.0 - th) * y0_ + th * (y1_ + (1.0 - th) * (rd_[0] + th * rd_[1]));
  }

 private:
  Options opt_;
  const RodasTableau& tab_;
  IntegratorStats stats_;
  // Work arrays, members so that a step allocates nothing.
  Vec f0_, ft_, ytmp_, ftmp_, ctmp_, y0_, y1_;
  Vec u_[kMaxRodasStages];
  Vec rd_[3];
  Mat J_, W_;
  StructuredLU<N> lu_;
  double t0_ = 0, t1_ = 0, h_ = 1, h_next_ = 0;
};

}  // namespace slipbench
