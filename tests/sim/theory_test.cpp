// Properties the theory predicts, checked on integrated trajectories:
// energy dissipation of the plant (docs/MODEL.md 3), Tikhonov's O(ε) closeness
// of flexible and rigid models (Theorem 1), and the AD command rate along a
// simulated trajectory against finite differences in time (docs/MODEL.md 6).
#include <gtest/gtest.h>

#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/rosenbrock.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/scenario.hpp"

using namespace slipbench;

namespace {

/// The plant alone with u = 0.
struct FreePlant {
  static constexpr int N = 10;
  using Vec = State;
  using Mat = Eigen::Matrix<double, 10, 10>;
  const Plant& plant;
  State E;
  explicit FreePlant(const Plant& p) : plant(p), E(p.mass_diagonal()) {}
  void rhs(const State& y, State& f) { plant.rhs(y, Vec2::Zero(), f); }
  void jacobian(const State& y, const State& f, Mat& J) {
    State yp = y, fp;
    for (int j = 0; j < N; ++j) {
      const double h = 1e-8 * std::max(std::abs(y[j]), 1e-3);
      yp[j] = y[j] + h;
      rhs(yp, fp);
      J.col(j) = (fp - f) / (yp[j] - y[j]);
      yp[j] = y[j];
    }
  }
  const State& mass() const { return E; }
};

int col(const char* name) {
  for (size_t i = 0; i < kTrajectoryColumns.size(); ++i)
    if (std::string(kTrajectoryColumns[i]) == name) return static_cast<int>(i);
  return -1;
}

}  // namespace

// With u = 0 the kinetic energy ½q̇ᵀMq̇ never increases (ε = 1e-6, 1e-3).
TEST(Theory, KineticEnergyNeverIncreasesWithoutInput) {
  for (double eps : {1e-6, 1e-3}) {
    ContactParams cp;
    cp.eps = eps;
    const Plant plant(RobotParams{}, cp);
    FreePlant sys(plant);
    State y;
    y << 0.3, -0.2, 0.4, 0, 0, 0.08, 0.05, 2e-3, -1e-3, 3e-3;  // a sliding start
    Rosenbrock<10>::Options o;
    o.rtol = 1e-10;
    o.atol = 1e-14;
    Rosenbrock<10> rb(o);
    double t = 0, h = rb.initial_step(sys, y, 1.0), E_prev = plant.kinetic_energy(y);
    const double E0 = E_prev;
    int steps = 0;
    while (t < 20.0) {
      ASSERT_EQ(rb.step_to(sys, t, y, h, 20.0), StepStatus::kAccepted);
      t = rb.t1();
      y = rb.y1();
      h = rb.h_next();
      const double E = plant.kinetic_energy(y);
      EXPECT_LE(E, E_prev * (1 + 1e-9) + 1e-18) << "eps=" << eps << " t=" << t;
      E_prev = E;
      ++steps;
    }
    EXPECT_LT(E_prev, E0);  // and it really dissipates
    EXPECT_GT(steps, 5);
  }
}

// Theorem 1: the flexible closed loop approaches the rigid one as O(ε) on a
// finite horizon: fitted log-log slope of the pose difference in [0.8, 1.2].
TEST(Theory, FlexibleMinusRigidShrinksLinearlyInEps) {
  auto run = [](double eps) {
    Scenario sc;
    apply_key(sc, "path.kind", "circle");
    apply_key(sc, "path.radius", "2.5");
    apply_key(sc, "controller.v_star", "0.06");
    apply_key(sc, "controller.R", "2");
    apply_key(sc, "initial.d0", "-0.2");
    apply_key(sc, "initial.alpha0", "0.15");
    apply_key(sc, "sim.t_end", "20");
    apply_key(sc, "sim.output_dt", "0.5");
    apply_key(sc, "sim.rtol", "1e-11");
    apply_key(sc, "sim.atol", "1e-14");
    sc.contact.eps = eps;
    Trajectory tr;
    EXPECT_EQ(simulate(sc, &tr).outcome, Outcome::kOk);
    return tr;
  };
  const Trajectory rigid = run(0.0);
  std::vector<double> xs, ys;
  for (double eps : {1e-8, 1e-7, 1e-6, 1e-5, 1e-4}) {
    const Trajectory flex = run(eps);
    double diff = 0;
    for (size_t i = 0; i < rigid.rows.size(); ++i)
      diff = std::max({diff, std::abs(flex.rows[i][1] - rigid.rows[i][1]),
                       std::abs(flex.rows[i][2] - rigid.rows[i][2]),
                       std::abs(flex.rows[i][3] - rigid.rows[i][3])});
    xs.push_back(std::log(eps));
    ys.push_back(std::log(diff));
  }
  const int n = static_cast<int>(xs.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (int i = 0; i < n; ++i) {
    sx += xs[i];
    sy += ys[i];
    sxx += xs[i] * xs[i];
    sxy += xs[i] * ys[i];
  }
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  std::printf("Tikhonov: fitted slope %.3f, diffs", slope);
  for (double v : ys) std::printf(" %.2e", std::exp(v));
  std::printf("\n");
  EXPECT_GE(slope, 0.8);
  EXPECT_LE(slope, 1.2);
}

// d/dt v_c by AD equals the time derivative of v_c along a simulated
// trajectory (central differences of the sampled command).
TEST(Theory, ADCommandRateMatchesTrajectoryFiniteDifference) {
  Scenario sc;
  apply_key(sc, "path.kind", "spline");
  apply_key(sc, "path.waypoints", "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6");
  apply_key(sc, "contact.eps", "1e-3");
  apply_key(sc, "controller.v_star", "0.05");
  apply_key(sc, "controller.R", "0.5");
  apply_key(sc, "controller.xi", "0.002");
  apply_key(sc, "initial.d0", "-0.1");
  apply_key(sc, "initial.alpha0", "0.2");
  apply_key(sc, "sim.t_end", "40");
  apply_key(sc, "sim.output_dt", "0.01");
  apply_key(sc, "sim.rtol", "1e-11");
  apply_key(sc, "sim.atol", "1e-13");
  finalize_scenario(sc);
  Trajectory tr;
  ASSERT_EQ(simulate(sc, &tr).outcome, Outcome::kOk);
  std::string why;
  const Path path = *build_path(sc, why);
  const Plant plant(sc.robot, sc.contact);
  const Controller ctl(sc.controller, plant, path);
  const double dt = sc.sim.output_dt;
  int checked = 0;
  int branch = 0;
  double s_prev = 0;
  for (size_t k = 1; k + 1 < tr.rows.size(); ++k) {
    const auto& r = tr.rows[k];
    State y;
    for (int i = 0; i < 10; ++i) y[i] = r[1 + i];
    const Projection pr = path.project(y[kX1], y[kX2], s_prev, branch, 1.0);
    const Projection pa = path.project(tr.rows[k - 1][1], tr.rows[k - 1][2], s_prev, branch, 1.0);
    const Projection pb = path.project(tr.rows[k + 1][1], tr.rows[k + 1][2], pr.s, pr.branch, 1.0);
    branch = pr.branch;
    s_prev = pr.s;
    if (pa.branch != pr.branch || pb.branch != pr.branch) continue;  // v_c jumps there
    const ControlOutput c = ctl.evaluate(y, pr.branch, pr.s);
    const double fd_v = (tr.rows[k + 1][col("vn_c")] - tr.rows[k - 1][col("vn_c")]) / (2 * dt);
    const double fd_w =
        (tr.rows[k + 1][col("omega_c")] - tr.rows[k - 1][col("omega_c")]) / (2 * dt);
    EXPECT_NEAR(c.dvn_c, fd_v, 2e-6 + 1e-3 * std::abs(fd_v)) << "t=" << r[0];
    EXPECT_NEAR(c.domega_c, fd_w, 2e-6 + 1e-3 * std::abs(fd_w)) << "t=" << r[0];
    ++checked;
  }
  EXPECT_GT(checked, 3000);
}
