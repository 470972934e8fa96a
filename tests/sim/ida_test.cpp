// IDA stepper tests: the SUNDIALS integrator against the Rosenbrock one on
// the closed loop (a circle, no events) at ε = 1e-3 and at ε = 0 (the
// index-1 DAE), its dense output against a tighter reference, the step
// limit, restarts, clean failure on a non-finite state, and a regression for
// an order-1 lock-in of IDA at stiff slip.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <iostream>
#include <limits>
#include <string>
#include <vector>

#include "../test_util.hpp"
#include "slipbench/sim/stepper.hpp"

using namespace slipbench;

namespace {

// The closed loop on Path::circle(2.5); members in construction order (each
// refers to the ones before it).
struct CircleLoop {
  RobotParams robot;
  ContactParams contact;
  Plant plant;
  Path path;
  ControllerParams cp;
  Controller controller;
  ClosedLoop sys;

  explicit CircleLoop(double eps, const ControllerParams& p = params())
      : contact(test::contact_at(eps)),
        plant(robot, contact),
        path(Path::circle(2.5)),
        cp(p),
        controller(cp, plant, path),
        sys(plant, controller, path) {
    sys.set_branch(0, 0.0);  // a full circle is one branch: no events
  }

  static ControllerParams params() {
    ControllerParams p;
    p.v_star = 0.06;
    p.R = 2.0;
    p.kv = 1.0;
    return p;
  }

  // On the path at s = 0, offset by d0 sideways and α0 in heading; made
  // consistent at ε = 0.
  State start(double d0 = 0.05, double alpha0 = 0.1) const {
    const PathPoint a = path.at(0.0);
    State y = State::Zero();
    y[kX1] = a.x - d0 * std::sin(a.gamma);
    y[kX2] = a.y + d0 * std::cos(a.gamma);
    y[kTheta] = a.gamma + alpha0 - 0.5 * kPi;
    y[kVn] = 0.06;
    return sys.consistent(0.0, y);
  }
};

StepperOptions tight(double rtol = 1e-9, double atol = 1e-11) {
  StepperOptions o;
  o.rtol = rtol;
  o.atol = atol;
  return o;
}

// Steps until t_end (reached exactly: t_end is the step limit); returns the
// start of the last step.
double run_to(Stepper& st, double t_end) {
  double t_prev = st.t1();
  while (st.t1() < t_end) {
    t_prev = st.t1();
    const StepStatus s = st.step(t_end);
    EXPECT_EQ(s, StepStatus::kAccepted) << st.name() << " at t = " << st.t1();
    if (s != StepStatus::kAccepted) break;
  }
  EXPECT_EQ(st.t1(), t_end) << st.name();
  return t_prev;
}

double pose_error(const State& a, const State& b) {
  return (a.head<3>() - b.head<3>()).cwiseAbs().maxCoeff();
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Both integrators over 20 s from the same start; the final poses agree,
// and IDA's dense output inside its last step matches a tighter Rosenbrock
// reference.
void compare_integrators(double eps) {
  CircleLoop cl(eps);
  const State y0 = cl.start();
  const double t_end = 20.0;

  auto t0 = std::chrono::steady_clock::now();
  auto rb = make_stepper(Integrator::kRosenbrock, cl.sys, tight());
  rb->restart(0.0, y0);
  run_to(*rb, t_end);
  const double t_rb = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  auto ida = make_stepper(Integrator::kSundials, cl.sys, tight());
  EXPECT_EQ(ida->name(), "sundials");
  ida->restart(0.0, y0);
  const double t_last = run_to(*ida, t_end);  // IDA's last step is [t_last, t_end]
  const double t_ida = seconds_since(t0);

  const IntegratorStats srb = rb->stats(), sida = ida->stats();
  std::cout << "[ eps=" << eps << " ] rosenbrock " << srb.steps << " steps (" << srb.rejected
            << " rejected, " << srb.jac_evals << " J) " << t_rb * 1e3 << " ms;  sundials "
            << sida.steps << " steps (" << sida.rejected << " rejected, " << sida.jac_evals
            << " J, " << sida.rhs_evals << " F) " << t_ida * 1e3 << " ms\n";

  // The robot actually moved along the circle (so the comparison means
  // something) and both runs agree on where it ended.
  EXPECT_GT((ida->y1().head<2>() - y0.head<2>()).norm(), 0.5);
  EXPECT_LT(pose_error(ida->y1(), rb->y1()), 1e-6);
  EXPECT_LT((ida->y1() - rb->y1()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_GT(sida.steps, 0);
  EXPECT_GT(sida.jac_evals, 0);
  EXPECT_GT(sida.rhs_evals, sida.steps);

  // Dense output on IDA's last step [t_last, t_end], at its ends and inside,
  // against a Rosenbrock run at much tighter tolerances stopped exactly at
  // each sample time.
  ASSERT_LT(t_last, t_end);
  State out;
  ida->dense(t_end, out);
  EXPECT_LT((out - ida->y1()).cwiseAbs().maxCoeff(), 1e-12);
  auto ref = make_stepper(Integrator::kRosenbrock, cl.sys, tight(1e-12, 1e-14));
  ref->restart(0.0, y0);
  const IntegratorStats s_before = ida->stats();
  for (double th : {0.0, 0.25, 0.5, 0.75}) {
    const double t = t_last + th * (t_end - t_last);
    run_to(*ref, t);
    ida->dense(t, out);
    EXPECT_LT((out - ref->y1()).cwiseAbs().maxCoeff(), 1e-6) << "t = " << t;
    EXPECT_LT(pose_error(out, ref->y1()), 1e-7) << "t = " << t;
  }
  // dense() does not step.
  EXPECT_EQ(ida->stats().steps, s_before.steps);
}

}  // namespace

TEST(IdaStepper, AgreesWithRosenbrockOnCircleAtSoftContact) {
  compare_integrators(1e-3);
}

TEST(IdaStepper, AgreesWithRosenbrockOnCircleAsRigidDae) {
  compare_integrators(0.0);
  // The algebraic slip stays on its constraint: μ = μ̄(q, v) at the end.
  CircleLoop cl(0.0);
  auto ida = make_stepper(Integrator::kSundials, cl.sys, tight());
  ida->restart(0.0, cl.start());
  const double t_last = run_to(*ida, 20.0);
  const State y = ida->y1();
  const State z = cl.sys.consistent(0.0, y);
  const Vec3 mu = y.segment<3>(kMu1), mubar = z.segment<3>(kMu1);
  ASSERT_GT(mubar.norm(), 0.0);
  EXPECT_LT((mu - mubar).norm(), 1e-6 * mubar.norm())
      << mu.transpose() << " vs " << mubar.transpose();
  // And inside the last step the interpolated slip is consistent too.
  State out;
  ida->dense(0.5 * (t_last + 20.0), out);
  const State zo = cl.sys.consistent(0.0, out);
  EXPECT_LT((out.segment<3>(kMu1) - zo.segment<3>(kMu1)).norm(), 1e-5 * mubar.norm());
}

TEST(IdaStepper, StepLimitIsAClassifiedFailure) {
  CircleLoop cl(1e-3);
  StepperOptions o = tight();
  o.max_steps = 5;
  auto ida = make_stepper(Integrator::kSundials, cl.sys, o);
  ida->restart(0.0, cl.start());
  const auto t0 = std::chrono::steady_clock::now();
  StepStatus st = StepStatus::kAccepted;
  int calls = 0;
  while (st == StepStatus::kAccepted && calls < 100) {
    st = ida->step(20.0);
    ++calls;
  }
  EXPECT_EQ(st, StepStatus::kStepLimit);
  EXPECT_EQ(calls, 6);  // five accepted steps, then the limit
  EXPECT_EQ(ida->stats().steps, 5);
  EXPECT_LT(ida->t1(), 20.0);
  EXPECT_LT(seconds_since(t0), 1.0);
  // The limit counts over restarts: a restart does not renew it.
  ida->restart(ida->t1(), ida->y1());
  EXPECT_EQ(ida->step(20.0), StepStatus::kStepLimit);
  EXPECT_EQ(ida->stats().steps, 5);
}

TEST(IdaStepper, RestartMidwayGivesTheSameEndState) {
  for (double eps : {1e-3, 0.0}) {
    CircleLoop cl(eps);
    const State y0 = cl.start();
    auto whole = make_stepper(Integrator::kSundials, cl.sys, tight());
    whole->restart(0.0, y0);
    run_to(*whole, 20.0);

    auto split = make_stepper(Integrator::kSundials, cl.sys, tight());
    split->restart(0.0, y0);
    run_to(*split, 5.0);
    const IntegratorStats s5 = split->stats();
    split->restart(split->t1(), split->y1());
    // Before any step after a restart, dense() knows only the restart point.
    State out;
    split->dense(5.0, out);
    EXPECT_EQ(out, split->y1());
    run_to(*split, 20.0);
    const IntegratorStats s20 = split->stats();

    EXPECT_LT((split->y1() - whole->y1()).cwiseAbs().maxCoeff(), 1e-6) << "eps = " << eps;
    EXPECT_LT(pose_error(split->y1(), whole->y1()), 1e-6) << "eps = " << eps;
    // Counters accumulate over the restart instead of starting again.
    EXPECT_GT(s20.steps, s5.steps);
    EXPECT_GT(s20.jac_evals, s5.jac_evals);
    EXPECT_GT(s20.rhs_evals, s5.rhs_evals);
    EXPECT_GE(s20.rejected, s5.rejected);
    // A restart begins again from a small step (the history is forgotten),
    // so the split run needs at least as many steps as the whole one.
    EXPECT_GE(s20.steps, whole->stats().steps);
  }
}

TEST(IdaStepper, NonFiniteStateFailsQuietly) {
  CircleLoop cl(1e-3);
  State y = cl.start();
  y[kVn] = std::numeric_limits<double>::quiet_NaN();
  auto ida = make_stepper(Integrator::kSundials, cl.sys, tight());
  testing::internal::CaptureStderr();
  ida->restart(0.0, y);
  const StepStatus st = ida->step(1.0);
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_EQ(st, StepStatus::kNonFinite);
  EXPECT_EQ(err, "");  // IDA's error messages are suppressed
}

TEST(IdaStepper, StepLimitAtOrBehindT1IsTooSmall) {
  CircleLoop cl(1e-3);
  auto ida = make_stepper(Integrator::kSundials, cl.sys, tight());
  ida->restart(1.0, cl.start());
  EXPECT_EQ(ida->step(1.0), StepStatus::kStepTooSmall);
  EXPECT_EQ(ida->step(0.5), StepStatus::kStepTooSmall);
  // Still usable afterwards.
  EXPECT_EQ(ida->step(2.0), StepStatus::kAccepted);
  EXPECT_GT(ida->t1(), 1.0);
  EXPECT_LE(ida->t1(), 2.0);
}

// A regression: with IDA's default Newton tolerance the nearly algebraic slip
// at ε = 1e-6 (and the algebraic one at ε = 0) locked IDA at order 1 with a
// rejected step per accepted one after t ≈ 60 s (1.8e5 steps for 80 s).
TEST(IdaStepper, NoOrderOneLockAtStiffSlip) {
  ControllerParams p = CircleLoop::params();
  p.v_star = 0.05;
  p.R = 0.5;
  p.xi = 0.002;
  for (double eps : {1e-6, 0.0}) {
    CircleLoop cl(eps, p);
    const State y0 = cl.start(-0.1, 0.1);
    auto ida = make_stepper(Integrator::kSundials, cl.sys, tight(1e-10, 1e-12));
    ida->restart(0.0, y0);
    run_to(*ida, 80.0);
    auto rb = make_stepper(Integrator::kRosenbrock, cl.sys, tight(1e-10, 1e-12));
    rb->restart(0.0, y0);
    run_to(*rb, 80.0);
    EXPECT_LT(ida->stats().steps, 5000) << "eps = " << eps;
    EXPECT_LT(ida->stats().rejected, 500) << "eps = " << eps;
    EXPECT_LT(pose_error(ida->y1(), rb->y1()), 1e-6) << "eps = " << eps;
    const Vec3 dmu = ida->y1().segment<3>(kMu1) - rb->y1().segment<3>(kMu1);
    EXPECT_LT(dmu.cwiseAbs().maxCoeff(), 1e-8) << "eps = " << eps;
  }
}
