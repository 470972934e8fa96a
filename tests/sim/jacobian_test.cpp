// The exact closed-loop Jacobian (Plant::jacobian, Controller::jacobian,
// ClosedLoop::jacobian and time_derivative) against finite differences.
//
// Independent reference: fourth-order central differences (Richardson
// extrapolation of two central differences) of the right-hand side itself,
// which share no code with the analytic partials or the DualJet gradient;
// their truncation error is O(h⁴) and their rounding error O(ε_mach/h), far
// below the tolerances here, while a missing or wrong term of the Jacobian
// is an O(1) relative error of some entry.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "../test_util.hpp"
#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/scenario.hpp"

using namespace slipbench;
using slipbench::test::contact_at;

namespace {

using Mat = ClosedLoop::Mat;

/// Richardson-extrapolated central difference of g at x along unit e_j.
template <class G>
State central(G&& g, const State& x, int j, double h) {
  auto cd = [&](double hh) {
    State xp = x, xm = x, fp, fm;
    xp[j] += hh;
    xm[j] -= hh;
    g(xp, fp);
    g(xm, fm);
    return State((fp - fm) / (2 * hh));
  };
  return (4.0 * cd(h / 2) - cd(h)) / 3.0;
}

/// Largest |A − B| entry relative to the scale of its row of B (and 1e-300).
double worst_relative(const Mat& A, const Mat& B, int* wi = nullptr, int* wj = nullptr) {
  double worst = 0;
  for (int i = 0; i < 10; ++i) {
    const double scale = B.row(i).cwiseAbs().maxCoeff() + 1e-300;
    for (int j = 0; j < 10; ++j) {
      const double r = std::abs(A(i, j) - B(i, j)) / scale;
      if (r > worst) {
        worst = r;
        if (wi) *wi = i;
        if (wj) *wj = j;
      }
    }
  }
  return worst;
}

// Typical magnitudes of the state's components for the increments.
const double kScale[10] = {1, 1, 1, 1, 1, 1e-2, 1e-2, 1e-3, 1e-3, 1e-3};

std::vector<std::pair<std::string, Path>> test_paths() {
  return {
      {"line", Path::line()},
      {"circle", Path::circle(2.5)},
      {"rhombus_fillet", Path::rhombus(6.28, 6.28, 0.5)},
      {"rhombus_sharp", Path::rhombus(6.28, 6.28, 0.0)},
      {"spline",
       Path::spline({{2.5, 0}, {0.8, 2.1}, {-1.9, 1.7}, {-2.4, -0.6}, {-0.5, -2.3}, {1.9, -1.6}})}};
}

/// A state near the path at arc length s with random offsets.
State near_path(const Path& path, double s, std::mt19937& rng, double eps) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const PathPoint a = path.at(s);
  State y;
  const double d = 0.1 * u(rng);
  y[kX1] = a.x - d * std::sin(a.gamma);
  y[kX2] = a.y + d * std::cos(a.gamma);
  y[kTheta] = a.gamma - kPi / 2 + 0.3 * u(rng);
  y[kPhi1] = 10 * u(rng);
  y[kPhi2] = 10 * u(rng);
  y[kVn] = 0.05 + 0.03 * u(rng);
  y[kOmega] = 0.05 * u(rng);
  for (int k = kMu1; k <= kMu3; ++k) y[k] = (eps > 0 ? 1e-3 : 1e-4) * u(rng);
  return y;
}

/// The tests' controller: law `lname`, v* = 0.05 m/s, R = 0.5 m.
ControllerParams test_controller(const std::string& lname) {
  ControllerParams ctl;
  ctl.law = find_law(lname);
  ctl.v_star = 0.05;
  ctl.R = 0.5;
  return ctl;
}

}  // namespace

TEST(Jacobian, PlantPartialsMatchFiniteDifferences) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (double eps : {0.0, 1e-6, 1e-3}) {
    ContactParams cp;
    cp.eps = eps;
    const Plant plant(RobotParams{}, cp);
    for (int trial = 0; trial < 50; ++trial) {
      State y;
      for (int i = 0; i < 10; ++i) y[i] = kScale[i] * 3 * u(rng);
      const Vec2 uu(30 * u(rng), 30 * u(rng));
      Mat Jy;
      Eigen::Matrix<double, 10, 2> Ju;
      plant.jacobian(y, uu, Jy, Ju);
      Mat Jfd;
      for (int j = 0; j < 10; ++j)
        Jfd.col(j) =
            central([&](const State& x, State& f) { plant.rhs(x, uu, f); }, y, j, 1e-4 * kScale[j]);
      int wi = 0, wj = 0;
      EXPECT_LT(worst_relative(Jy, Jfd, &wi, &wj), 1e-7)
          << "eps=" << eps << " trial " << trial << " entry (" << wi << "," << wj << ")";
      for (int j = 0; j < 2; ++j) {
        State fp, fm;
        Vec2 up = uu, um = uu;
        up[j] += 1e-3;
        um[j] -= 1e-3;
        plant.rhs(y, up, fp);
        plant.rhs(y, um, fm);
        // f is affine in u: the central difference is exact to rounding.
        const State col = (fp - fm) / 2e-3;
        EXPECT_LT((Ju.col(j) - col).cwiseAbs().maxCoeff(), 1e-9 * (1 + col.cwiseAbs().maxCoeff()))
            << "eps=" << eps << " u" << j;
      }
    }
  }
}

// Every law, every path kind, ε ∈ {0, 1e-6, 1e-3}, both rate directions
// (ρ along S v or along the actual q̇), free and clamped commands.
TEST(Jacobian, ClosedLoopJacobianMatchesFiniteDifferences) {
  std::mt19937 rng(11);
  int cases = 0;
  double worst_all = 0;
  for (const auto& [pname, path] : test_paths()) {
    for (const std::string& lname : law_names()) {
      for (double eps : {0.0, 1e-6, 1e-3}) {
        for (bool slip_rate : {true, false}) {
          const Plant plant(RobotParams{}, contact_at(eps));
          ControllerParams ctl = test_controller(lname);
          ctl.rho_uses_slip = slip_rate;
          const Controller controller(ctl, plant, path);
          ClosedLoop sys(plant, controller, path);
          sys.set_jacobian_method(JacobianKind::kExact);
          for (int trial = 0; trial < 6; ++trial) {
            const double s = path.closed() ? path.length() * (trial + 0.37) / 6.0 : 0.7 * trial;
            State y = near_path(path, s, rng, eps);
            const Projection pr = path.project(y[kX1], y[kX2], s, path.branch_at(s), 1.0);
            sys.set_branch(pr.branch, pr.s);
            const double t = s / ctl.v_star;
            sys.set_ref_branch(path.branch_at(controller.ref_s(t)));
            // Trial 5 clamps both commands (their derivatives vanish).
            sys.set_sat_mode(trial == 5 ? SatMode{1, -1} : SatMode{});
            State f;
            sys.rhs(t, y, f);
            if (!f.allFinite()) continue;  // a law's singularity (e.g. cos α = 0)
            Mat J;
            sys.jacobian(t, y, f, J);
            {
              // The Rosenbrock step's one-call form: the same f and J, bit for
              // bit (its f comes from the Jacobian's jets, not from rhs()).
              State f1;
              Mat J1;
              sys.rhs_and_jacobian(t, y, f1, J1);
              EXPECT_EQ(0, std::memcmp(f1.data(), f.data(), sizeof(double) * 10))
                  << pname << " " << lname << " eps=" << eps << " trial " << trial << "\n"
                  << f1.transpose() << "\n"
                  << f.transpose();
              EXPECT_EQ(0, std::memcmp(J1.data(), J.data(), sizeof(double) * 100))
                  << pname << " " << lname << " eps=" << eps << " trial " << trial;
              sys.set_jacobian_method(JacobianKind::kFiniteDifference);
              sys.rhs_and_jacobian(t, y, f1, J1);
              EXPECT_EQ(0, std::memcmp(f1.data(), f.data(), sizeof(double) * 10));
              sys.set_jacobian_method(JacobianKind::kExact);
            }
            Mat Jfd;
            for (int j = 0; j < 10; ++j)
              Jfd.col(j) = central([&](const State& x, State& fx) { sys.rhs(t, x, fx); }, y, j,
                                   1e-4 * kScale[j]);
            int wi = 0, wj = 0;
            const double w = worst_relative(J, Jfd, &wi, &wj);
            worst_all = std::max(worst_all, w);
            EXPECT_LT(w, 1e-6) << pname << " " << lname << " eps=" << eps
                               << " slip_rate=" << slip_rate << " trial " << trial << " entry ("
                               << wi << "," << wj << "): " << J(wi, wj) << " vs " << Jfd(wi, wj);
            // ∂f/∂t for a moving-reference law; false for the others.
            State ft;
            const bool has_ft = sys.time_derivative(t, y, f, ft);
            EXPECT_EQ(has_ft, law(ctl.law).time_dependent());
            if (has_ft) {
              auto ft_at = [&](double hh) {
                State fp, fm;
                sys.rhs(t + hh, y, fp);
                sys.rhs(t - hh, y, fm);
                return State((fp - fm) / (2 * hh));
              };
              const State ftd = (4.0 * ft_at(0.05) - ft_at(0.1)) / 3.0;
              EXPECT_LT((ft - ftd).cwiseAbs().maxCoeff(), 1e-6 * (ftd.cwiseAbs().maxCoeff() + 1e-9))
                  << pname << " " << lname << " eps=" << eps << " trial " << trial;
              // Without the cached Jacobian (another point first) the same.
              State ft2;
              Mat J2;
              State y2 = y;
              y2[kX1] += 1e-3;
              sys.jacobian(t, y2, f, J2);
              ASSERT_TRUE(sys.time_derivative(t, y, f, ft2));
              EXPECT_LT((ft2 - ft).cwiseAbs().maxCoeff(), 1e-12 * (ft.cwiseAbs().maxCoeff() + 1));
            }
            ++cases;
          }
        }
      }
    }
  }
  EXPECT_GT(cases, 400);
  std::printf("[ closed-loop Jacobian: %d cases, worst relative difference %.2e ]\n", cases,
              worst_all);
}

// The forward-difference Jacobian (the former default) is inexact at the
// level that breaks a Rosenbrock method's order at tight tolerances: the
// comparison above is not vacuous.
TEST(Jacobian, ForwardDifferencesAreOnlyApproximate) {
  const Path path = Path::circle(2.5);
  const Plant plant(RobotParams{}, ContactParams{});
  ControllerParams ctl;
  ctl.v_star = 0.05;
  ctl.R = 0.5;
  const Controller controller(ctl, plant, path);
  ClosedLoop sys(plant, controller, path);
  sys.set_jacobian_method(JacobianKind::kExact);
  std::mt19937 rng(3);
  State y = near_path(path, 1.0, rng, 0.0);
  const Projection pr = path.project(y[kX1], y[kX2], 1.0, 0, 1.0);
  sys.set_branch(pr.branch, pr.s);
  y = sys.consistent(0.0, y);
  State f;
  sys.rhs(0.0, y, f);
  Mat J, Jf;
  sys.jacobian(0.0, y, f, J);
  sys.jacobian_fd(0.0, y, f, Jf);
  const double w = worst_relative(Jf, J);
  EXPECT_GT(w, 1e-10);
  EXPECT_LT(w, 1e-4);
}

namespace {
// One lap of the paper rhombus with 0.25 m fillets (studies/paper_rhombus.ini
// with the speed issue's case), at tolerance rtol, atol = rtol/100.
RunRecord rhombus_lap(double eps, double rtol, const char* jacobian,
                      const char* integrator = "rosenbrock") {
  Scenario sc;
  for (const auto& [k, v] :
       std::vector<std::pair<std::string, std::string>>{{"path.kind", "rhombus"},
                                                        {"path.diag1", "6.28"},
                                                        {"path.diag2", "6.28"},
                                                        {"path.fillet", "0.25"},
                                                        {"controller.R", "1e5"},
                                                        {"controller.kv", "1"},
                                                        {"controller.v_star", "0.0702"},
                                                        {"sim.laps", "1"},
                                                        {"sim.output_dt", "0.5"},
                                                        {"sim.jacobian", jacobian},
                                                        {"sim.integrator", integrator}})
    apply_key(sc, k, v);
  sc.contact.eps = eps;
  sc.sim.rtol = rtol;
  sc.sim.atol = rtol / 100;
  return simulate(sc);
}
}  // namespace

// RODAS4P is of order 4: ten times tighter should cost 10^(1/4) = 1.78 times
// the steps (Hairer & Wanner IV.8), which the exact Jacobian achieves at
// ε = 0 down to rtol 1e-11. For ε > 0 the singularly perturbed problem
// shows the known stiff order reduction of Rosenbrock methods (Hairer &
// Wanner VI.3: error terms O(ε h^q) of lower order), measured 1.96-2.13
// per decade; the bound allows order 3 (10^(1/3) = 2.15) with 5 % slack.
// With forward differences the count grows 5-9 times per decade below
// rtol 1e-9 (the Jacobian's 1e-8 relative error), which the last check
// shows, so the bounds can fail.
// Rodas5P (the default since 0.11) is held to its own order, 5, at ε = 0
// (10^(1/5) = 1.585 with 5 % slack; an index-1 DAE, for which it satisfies
// the order conditions): measured 1.57-1.58 per decade since 0.12, whose
// error test leaves out the algebraic slip rows (sim.error_test = auto,
// docs/MODEL.md 6a.3). With them in (`all`, as before 0.12) it was 1.71-1.73,
// order 4.2, above this bound: their error estimate, not the pose's, set
// the step. RODAS4P measures 1.77-1.78 either way. For
// ε > 0 its stiff order reduction is stronger than RODAS4P's (measured
// 1.89-2.28 per decade, order 2.8-3.6), so it is held only to order 2
// (10^(1/2) with 5 % slack), still below the 5-9 times of the
// finite-difference breakdown.
TEST(Jacobian, StepCountsFollowTheOrderDownToRtol1e11) {
  for (const char* integ : {"rosenbrock", "rodas5p"}) {
    const bool rodas5p = std::string(integ) == "rodas5p";
    for (double eps : {0.0, 1e-6, 1e-3}) {
      long prev = 0;
      for (double rtol : {1e-8, 1e-9, 1e-10, 1e-11}) {
        const RunRecord r = rhombus_lap(eps, rtol, "exact", integ);
        ASSERT_EQ(r.outcome, Outcome::kOk) << integ << " eps=" << eps << " rtol=" << rtol;
        EXPECT_LT(r.rejected_steps, 0.03 * r.steps) << integ << " eps=" << eps << " rtol=" << rtol;
        if (prev > 0) {
          const double ratio = static_cast<double>(r.steps) / prev;
          std::printf("[ %s eps=%g rtol=%g: %ld steps, %.3f x the previous decade ]\n", integ, eps,
                      rtol, r.steps, ratio);
          const double bound = eps == 0.0 ? 1.05 * std::pow(10.0, rodas5p ? 0.2 : 0.25)
                               : rodas5p  ? 1.05 * std::sqrt(10.0)
                                          : 1.05 * std::cbrt(10.0);
          EXPECT_LT(ratio, bound) << integ << " eps=" << eps << " rtol=" << rtol;
        }
        prev = r.steps;
      }
    }
  }
  const RunRecord a = rhombus_lap(1e-6, 1e-10, "fd");
  const RunRecord b = rhombus_lap(1e-6, 1e-11, "fd");
  std::printf("[ fd, eps=1e-6: %ld steps at rtol 1e-10, %ld at 1e-11 ]\n", a.steps, b.steps);
  EXPECT_GT(static_cast<double>(b.steps) / a.steps, 1.05 * std::cbrt(10.0));
}

// ClosedLoop::prepare_step is the evaluation it saves: its natural mode and
// NaN flag are natural_mode()'s and control()'s at the same point and warm
// start; rhs_and_jacobian then returns a fresh evaluation's f and J bit for
// bit, counted once; and a change of any part of the key (t, a bit of y,
// the warm start, the saturation mode, the reference's branch) is a miss
// that evaluates afresh (against a second closed loop that never prepared).
TEST(Jacobian, PrepareStepIsTheEvaluationItSaves) {
  std::mt19937 rng(23);
  int cases = 0, clamped = 0;
  for (const auto& [pname, path] : test_paths()) {
    for (const std::string& lname : law_names()) {
      for (double eps : {0.0, 1e-3}) {
        const Plant plant(RobotParams{}, contact_at(eps));
        ControllerParams ctl = test_controller(lname);
        ctl.omega_max = 0.01;  // low enough that some states call for a clamp
        const Controller controller(ctl, plant, path);
        ClosedLoop sys(plant, controller, path), fresh(plant, controller, path);
        for (int trial = 0; trial < 5; ++trial) {
          const double s = path.closed() ? path.length() * (trial + 0.29) / 5.0 : 0.9 * trial;
          const State y = near_path(path, s, rng, eps);
          const Projection pr = path.project(y[kX1], y[kX2], s, path.branch_at(s), 1.0);
          const double t = s / ctl.v_star, hint = pr.s + 1e-3;  // not the current hint
          const int ref = path.branch_at(controller.ref_s(t));
          for (ClosedLoop* c : {&sys, &fresh}) {
            c->set_branch(pr.branch, pr.s);
            c->set_ref_branch(ref);
            c->set_sat_mode(SatMode{});
          }
          const ClosedLoop::Prepared pp = sys.prepare_step(t, y, hint);
          EXPECT_EQ(pp.natural, sys.natural_mode(t, y, pr.branch, hint)) << pname << " " << lname;
          clamped += pp.natural != SatMode{};
          // The step starts with the accepted point's hint (ContinuousLoop).
          for (ClosedLoop* c : {&sys, &fresh}) c->set_branch(pr.branch, hint);
          EXPECT_EQ(pp.singular, sys.control(t, y, false).singular);
          State f, f1;
          Mat J, J1;
          fresh.rhs(t, y, f);
          fresh.jacobian(t, y, f, J);
          const long n0 = sys.rhs_evals();
          sys.rhs_and_jacobian(t, y, f1, J1);
          EXPECT_EQ(sys.rhs_evals(), n0 + 1);
          EXPECT_EQ(0, std::memcmp(f1.data(), f.data(), sizeof(double) * 10)) << pname << lname;
          EXPECT_EQ(0, std::memcmp(J1.data(), J.data(), sizeof(double) * 100)) << pname << lname;
          // Misses: prepare, change one part of the key, take the step start.
          for (int change = 0; change < 5; ++change) {
            sys.prepare_step(t, y, hint);
            double t2 = t;
            State y2 = y;
            ClosedLoop* both[] = {&sys, &fresh};
            if (change == 0) t2 = std::nextafter(t, 1e9);
            if (change == 1) y2[kTheta] = std::nextafter(y[kTheta], 10.0);
            for (ClosedLoop* c : both) {
              if (change == 2) c->set_branch(pr.branch, hint + 1e-3);
              if (change == 3) c->set_sat_mode(SatMode{1, 0});
              if (change == 4) c->set_ref_branch(ref + 1);
            }
            State g, g1;
            Mat K, K1;
            fresh.rhs(t2, y2, g);
            fresh.jacobian(t2, y2, g, K);
            sys.rhs_and_jacobian(t2, y2, g1, K1);
            EXPECT_EQ(0, std::memcmp(g1.data(), g.data(), sizeof(double) * 10))
                << pname << " " << lname << " change " << change;
            EXPECT_EQ(0, std::memcmp(K1.data(), K.data(), sizeof(double) * 100))
                << pname << " " << lname << " change " << change;
            for (ClosedLoop* c : both) {
              c->set_branch(pr.branch, hint);
              c->set_sat_mode(SatMode{});
              c->set_ref_branch(ref);
            }
          }
          ++cases;
        }
      }
    }
  }
  EXPECT_EQ(cases, static_cast<int>(test_paths().size() * law_names().size()) * 2 * 5);
  EXPECT_GT(clamped, 0);  // the natural mode is not always "free"
}

namespace {
/// A RODAS-type stepper (RODAS4P or Rodas5P) as make_stepper makes it, but
/// telling the driver not to prepare its step starts: the run without
/// ClosedLoop::prepare_step.
class Unprepared final : public Stepper {
 public:
  explicit Unprepared(std::unique_ptr<Stepper> s) : s_(std::move(s)) {}
  void restart(double t, const State& y) override { s_->restart(t, y); }
  void resume(double t, const State& y) override { s_->resume(t, y); }
  StepStatus step(double t_limit) override { return s_->step(t_limit); }
  double t1() const override { return s_->t1(); }
  const State& y1() const override { return s_->y1(); }
  void dense(double t, State& out) const override { s_->dense(t, out); }
  IntegratorStats stats() const override { return s_->stats(); }
  std::string name() const override { return s_->name(); }

 private:
  std::unique_ptr<Stepper> s_;
};
}  // namespace

// The prepared step starts change no bit of a run: the same trajectories,
// events and counts with and without them, on laps with branch switches
// (fillet tangent points), saturation switches, a spline's cubic feet and a
// moving reference.
TEST(Jacobian, PreparedStepStartsChangeNoBitOfARun) {
  for (Integrator integ : {Integrator::kRosenbrock, Integrator::kRodas5p}) {
    const StepperFactory unprepared = [integ](ClosedLoop& sys, const StepperOptions& o) {
      return std::unique_ptr<Stepper>(new Unprepared(make_stepper(integ, sys, o)));
    };
    const std::vector<std::vector<std::pair<std::string, std::string>>> runs = {
        {{"path.kind", "rhombus"},
         {"path.fillet", "0.25"},
         {"controller.v_star", "0.0936"},
         {"controller.kv", "1"},
         {"sim.t_end", "60"}},
        {{"path.kind", "rhombus"},
         {"path.fillet", "0.25"},
         {"controller.v_star", "0.0936"},
         {"controller.kv", "1"},
         {"contact.eps", "1e-3"},
         {"controller.omega_max", "0.05"},
         {"sim.t_end", "60"}},
        {{"path.kind", "spline"},
         {"path.waypoints", "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6"},
         {"contact.eps", "1e-6"},
         {"sim.t_end", "40"}},
        {{"controller.law", "kanayama"},
         {"path.kind", "circle"},
         {"contact.eps", "1e-4"},
         {"initial.d0", "0.2"},
         {"sim.t_end", "30"}},
    };
    for (const auto& keys : runs) {
      Scenario sc;
      for (const auto& [k, v] : keys) apply_key(sc, k, v);
      sc.sim.integrator = integ;
      finalize_scenario(sc);
      Trajectory a, b;
      const RunRecord ra = simulate(sc, &a);
      const RunRecord rb = simulate(sc, &b, unprepared);
      const std::string name =
          std::string(integrator_name(integ)) + " " + keys[0].second + " " + keys[1].second;
      ASSERT_EQ(ra.outcome, rb.outcome) << name;
      EXPECT_EQ(ra.steps, rb.steps) << name;
      EXPECT_EQ(ra.rhs_evals, rb.rhs_evals) << name;
      EXPECT_EQ(ra.branch_switches, rb.branch_switches) << name;
      ASSERT_EQ(a.rows.size(), b.rows.size()) << name;
      bool same = true;
      for (std::size_t i = 0; i < a.rows.size(); ++i)
        same = same && std::memcmp(a.rows[i].data(), b.rows[i].data(), sizeof a.rows[i]) == 0;
      EXPECT_TRUE(same) << name;
      std::printf("[ %s: %ld steps, %ld branch switches, sat_fraction %.3f ]\n", name.c_str(),
                  ra.steps, ra.branch_switches, ra.sat_fraction);
    }
  }
}
