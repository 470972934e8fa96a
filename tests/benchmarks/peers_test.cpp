// The work-precision peers (benchmarks/peers/peers.hpp): CVODE, ARKODE and
// Boost.Odeint's rosenbrock4 as Steppers. A second implementation check of
// each: run through simulate()'s StepperFactory seam on the first 30 s of
// the paper rhombus (a fillet's tangent points included, so events are
// located on the peer's dense output and the peer is restarted), the final
// pose agrees with an IDA run at rtol 1e-12; plus the ODE form's Jacobian
// against central differences, the dense output at the step's ends, the step
// limit, an exception through SUNDIALS' C frames, and the refusal of ε = 0.
#include "peers/peers.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <iostream>
#include <memory>
#include <stdexcept>
#include <string>

#include "lap_scenario.hpp"
#include "slipbench/sim/simulation.hpp"

using namespace slipbench;

namespace {

struct Peer {
  const char* name;
  StepperFactory make;
};
const Peer kPeers[] = {{"cvode", peers::make_cvode_stepper},
                       {"arkode", peers::make_arkode_stepper},
                       {"odeint", peers::make_odeint_stepper}};

// The benchmark lap (benchmarks/lap_scenario.hpp) cut to its first 30 s:
// from P(0), the middle of a side, the robot reaches the first fillet's
// tangent point at about 21 s (half a side, 2.22 m, less the fillet's
// 0.25 m tangent length, at 9.36 cm/s).
Scenario rhombus(double eps, double rtol, double atol, const char* integrator = "rosenbrock") {
  Scenario sc = bench::lap_keys("rhombus", integrator, eps, rtol, atol);
  apply_key(sc, "sim.laps", "0");  // the horizon is sim.t_end, not the lap
  apply_key(sc, "sim.t_end", "30");
  finalize_scenario(sc);
  return sc;
}

struct Pose {
  RunRecord rec;
  double x1 = NAN, x2 = NAN;
};

Pose run(const Scenario& sc, const StepperFactory* f) {
  Pose p;
  Trajectory tr;
  p.rec = f ? simulate(sc, &tr, *f) : simulate(sc, &tr);
  if (!tr.rows.empty()) {
    p.x1 = tr.rows.back()[1];
    p.x2 = tr.rows.back()[2];
  }
  return p;
}

// The closed loop of `sc` at its start, with its modes set (as simulate()
// does), for the stepper-level tests.
struct Loop {
  Path path;
  Plant plant;
  Controller controller;
  ClosedLoop sys;
  State y0;
  explicit Loop(const Scenario& sc)
      : path(*[&] {
          std::string why;
          return build_path(sc, why);
        }()),
        plant(sc.robot, sc.contact),
        controller(sc.controller, plant, path),
        sys(plant, controller, path) {
    const PathPoint p = path.at(0.0);
    y0 = State::Zero();
    y0[kX1] = p.x + 0.02 * std::sin(p.gamma);  // 2 cm off the path, 0.05 rad off its heading
    y0[kX2] = p.y - 0.02 * std::cos(p.gamma);
    y0[kTheta] = p.gamma + 0.05 - 0.5 * kPi;
    const Projection pr = path.project(y0[kX1], y0[kX2], 0.0, 0, 1.0);
    sys.set_branch(pr.branch, pr.s);
    sys.set_sat_mode(sys.natural_mode(0.0, y0, pr.branch, pr.s));
    const ControlOutput c = sys.control(0.0, y0);
    y0[kVn] = c.vn_c;
    y0[kOmega] = c.omega_c;
    y0.segment<3>(kMu1) << 2e-4, -1e-4, 3e-4;  // off the slow manifold: a live boundary layer
  }
};

StepperOptions options(double rtol) {
  StepperOptions o;
  o.rtol = rtol;
  o.atol = 1e-3 * rtol;
  return o;
}

// Tolerance-proportional agreement. At rtol 1e-8 (atol 1e-11) every step's
// local error is held below ~1e-8 of the state (positions O(3 m)); the
// tracking loop damps errors across the path, and along it (a neutral
// direction: the law tracks the path, not a time schedule) they add up, so
// the global error of a method with tolerance proportionality (Hairer,
// Nørsett & Wanner I, II.4) is a small multiple of rtol per metre
// travelled. Bound: 10·rtol·(distance travelled, 2.8 m) = 2.8e-7 m, 10^5
// times IDA's truth error; the peers end 1e-12 to 6e-9 m off.
constexpr double kRtol = 1e-8;
constexpr double kTravel = 0.0936 * 30.0;  // [m]
constexpr double kPoseBound = 10 * kRtol * kTravel;
// Work: methods of order 3 to 5 at the same tolerance take step counts of
// the same order (their error constants differ: 0.8 to 3.8 times ours
// here); a wrong Jacobian makes a Newton-based peer fail to converge, a
// Rosenbrock peer lose its order, and costs 40 to 190 times (the sign of J
// flipped: 4e4 to 2e5 steps). Bound: attempts ≤ 10 × our steps.
constexpr double kWorkFactor = 10;

void agrees_with_ida(double eps) {
  const Pose truth = run(rhombus(eps, 1e-12, 1e-14, "sundials"), nullptr);
  ASSERT_EQ(truth.rec.outcome, Outcome::kOk) << truth.rec.message;
  ASSERT_GT(truth.rec.branch_switches, 0) << "the 30 s must reach a tangent point";
  // Our default method at the same tolerance, for scale in the log.
  const Pose ours = run(rhombus(eps, kRtol, 1e-3 * kRtol), nullptr);
  std::cout << "[ eps=" << eps << " ] rosenbrock err "
            << std::hypot(ours.x1 - truth.x1, ours.x2 - truth.x2) << " m, " << ours.rec.steps
            << " steps\n";
  for (const Peer& p : kPeers) {
    const Pose r = run(rhombus(eps, kRtol, 1e-3 * kRtol), &p.make);
    ASSERT_EQ(r.rec.outcome, Outcome::kOk) << p.name << ": " << r.rec.message;
    const double err = std::hypot(r.x1 - truth.x1, r.x2 - truth.x2);
    std::cout << "[ eps=" << eps << " ] " << p.name << " err " << err << " m, " << r.rec.steps
              << " steps (" << r.rec.rejected_steps << " rejected), " << r.rec.rhs_evals << " rhs, "
              << r.rec.jac_evals << " J, " << r.rec.branch_switches << " switches\n";
    EXPECT_LT(err, kPoseBound) << p.name;
    EXPECT_LE(r.rec.steps + r.rec.rejected_steps, kWorkFactor * ours.rec.steps) << p.name;
    EXPECT_EQ(r.rec.t_reached, r.rec.t_end) << p.name;
    EXPECT_EQ(r.rec.branch_switches, truth.rec.branch_switches) << p.name;
    // Honest counters: work was done and counted.
    EXPECT_GT(r.rec.steps, 10) << p.name;
    EXPECT_GT(r.rec.jac_evals, 0) << p.name;
    EXPECT_GT(r.rec.rhs_evals, r.rec.steps) << p.name;
    EXPECT_GE(r.rec.rejected_steps, 0) << p.name;
  }
}

TEST(Peers, AgreeWithIdaOnTheRhombusAtSoftContact) {
  agrees_with_ida(1e-3);
}

TEST(Peers, AgreeWithIdaOnTheRhombusAtStiffContact) {
  agrees_with_ida(1e-6);
}

// The ODE form's Jacobian E⁻¹ ∂f/∂y against central differences of E⁻¹ f,
// row by row relative to the row's size: the differences' error is about
// √(machine ε)² · |g'''| + machine ε · |g| / h ≈ 1e-10 relative with
// h = 1e-6 of the state's scale, so 1e-5 is loose, and a wrong sign, a
// missing E⁻¹ (rows ×1e3) or a transposed block is far outside it.
TEST(Peers, OdeFormJacobianMatchesDifferences) {
  Loop l(rhombus(1e-3, 1e-6, 1e-9));
  peers::OdeForm ode(l.sys, "test");
  State g;
  ode.rhs(0.0, l.y0, g);
  ClosedLoop::Mat J;
  ode.jacobian(0.0, l.y0, g, J);
  EXPECT_EQ(ode.rhs_evals(), 1);
  EXPECT_EQ(ode.jac_evals(), 1);
  ClosedLoop::Mat D;
  for (int j = 0; j < ClosedLoop::N; ++j) {
    const double h = 1e-6 * std::max(std::abs(l.y0[j]), ClosedLoop::kFdScale[j]);
    State yp = l.y0, ym = l.y0, gp, gm;
    yp[j] += h;
    ym[j] -= h;
    ode.rhs(0.0, yp, gp);
    ode.rhs(0.0, ym, gm);
    D.col(j) = (gp - gm) / (yp[j] - ym[j]);
  }
  for (int i = 0; i < ClosedLoop::N; ++i) {
    const double scale = std::max(1.0, D.row(i).cwiseAbs().maxCoeff());
    EXPECT_LT((J.row(i) - D.row(i)).cwiseAbs().maxCoeff(), 1e-5 * scale)
        << "row " << i << "\nJ: " << J.row(i) << "\nD: " << D.row(i);
  }
  // The μ rows carry 1/ε: the form is the ODE's, not the mass-matrix one's.
  EXPECT_GT((J.block<3, 3>(kMu1, kMu1).cwiseAbs().maxCoeff()), 1e2);
}

// Each accepted step's dense output passes through its ends, and the
// counters add up.
TEST(Peers, DenseOutputInterpolatesTheLastStep) {
  Loop l(rhombus(1e-3, 1e-6, 1e-9));
  for (const Peer& p : kPeers) {
    std::unique_ptr<Stepper> st = p.make(l.sys, options(1e-6));
    EXPECT_EQ(st->name(), p.name);
    st->restart(0.0, l.y0);
    State out;
    st->dense(0.0, out);  // before a step: the restart point
    EXPECT_EQ(out, l.y0) << p.name;
    double t0 = 0.0;
    State y0 = l.y0;
    for (int k = 0; k < 20; ++k) {
      ASSERT_EQ(st->step(1e3), StepStatus::kAccepted) << p.name << " step " << k;
      ASSERT_GT(st->t1(), t0);
      st->dense(st->t1(), out);
      EXPECT_LT((out - st->y1()).cwiseAbs().maxCoeff(), 1e-12 * (1 + st->y1().norm()))
          << p.name << " step " << k;
      st->dense(t0, out);
      EXPECT_LT((out - y0).cwiseAbs().maxCoeff(), 1e-9 * (1 + y0.norm()))
          << p.name << " step " << k;
      t0 = st->t1();
      y0 = st->y1();
    }
    // A stop time is honoured exactly.
    const double t_stop = t0 + 1e-3;
    while (st->t1() < t_stop) ASSERT_EQ(st->step(t_stop), StepStatus::kAccepted) << p.name;
    EXPECT_EQ(st->t1(), t_stop) << p.name;
    const IntegratorStats s = st->stats();
    EXPECT_GE(s.steps, 21) << p.name;
    EXPECT_GT(s.jac_evals, 0) << p.name;
    EXPECT_GT(s.rhs_evals, s.steps) << p.name;
    EXPECT_GT(s.decompositions, 0) << p.name;
  }
}

TEST(Peers, StepLimitCountsOverRestarts) {
  Loop l(rhombus(1e-3, 1e-6, 1e-9));
  for (const Peer& p : kPeers) {
    StepperOptions o = options(1e-6);
    o.max_steps = 5;
    std::unique_ptr<Stepper> st = p.make(l.sys, o);
    st->restart(0.0, l.y0);
    for (int k = 0; k < 3; ++k) ASSERT_EQ(st->step(1e3), StepStatus::kAccepted) << p.name;
    st->restart(st->t1(), st->y1());
    for (int k = 0; k < 2; ++k) ASSERT_EQ(st->step(1e3), StepStatus::kAccepted) << p.name;
    EXPECT_EQ(st->step(1e3), StepStatus::kStepLimit) << p.name;
    EXPECT_EQ(st->stats().steps, 5) << p.name;
  }
}

// An exception from the right-hand side (here the RhsFault seam) leaves
// step() as itself, also through SUNDIALS' C frames.
TEST(Peers, RhsExceptionPropagates) {
  Loop l(rhombus(1e-3, 1e-6, 1e-9));
  for (const Peer& p : kPeers) {
    std::unique_ptr<Stepper> st = p.make(l.sys, options(1e-6));
    st->restart(0.0, l.y0);
    ASSERT_EQ(st->step(1e3), StepStatus::kAccepted) << p.name;
    l.sys.set_rhs_fault([](const State&, State&) { throw std::logic_error("injected"); });
    EXPECT_THROW(st->step(1e3), std::logic_error) << p.name;
    l.sys.set_rhs_fault({});
  }
}

TEST(Peers, RefuseTheRigidContact) {
  Loop l(rhombus(0.0, 1e-6, 1e-9));
  for (const Peer& p : kPeers) {
    try {
      p.make(l.sys, options(1e-6));
      ADD_FAILURE() << p.name << " accepted eps = 0";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("needs eps > 0"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
