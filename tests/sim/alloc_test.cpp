// No heap allocation inside an integrator step: a counting global operator
// new around steps of the full closed loop (controller with AD, projection,
// plant, finite-difference Jacobian, LU) on every path kind.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "../test_util.hpp"
#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/rigid_hold.hpp"
#include "slipbench/sim/stepper.hpp"

namespace {
std::atomic<long> g_allocs{0};
}

void* operator new(std::size_t n) {
  ++g_allocs;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}

using namespace slipbench;

namespace {
/// The closed loop both tests step: the paper's robot at ε with a light
/// controller (v* = 5 cm/s, R = 0.5 m) on `path` (which must outlive it).
struct Loop {
  Loop(const Path& path, double eps)
      : plant(RobotParams{}, test::contact_at(eps)),
        controller(params(), plant, path),
        sys(plant, controller, path) {}
  static ControllerParams params() {
    ControllerParams ctl;
    ctl.v_star = 0.05;
    ctl.R = 0.5;
    return ctl;
  }
  const Plant plant;
  const Controller controller;
  ClosedLoop sys;
};
}  // namespace

TEST(Allocation, RosenbrockStepAllocatesNothing) {
  const std::vector<Path> paths = {
      Path::circle(2.5), Path::rhombus(6.28, 6.28, 0.5), Path::rhombus(6.28, 6.28, 0.0),
      Path::spline({{2.5, 0}, {0.8, 2.1}, {-1.9, 1.7}, {-2.4, -0.6}, {-0.5, -2.3}, {1.9, -1.6}})};
  for (Integrator integ : {Integrator::kRosenbrock, Integrator::kRodas5p, Integrator::kRos34pw2})
    for (double eps : {0.0, 1e-6}) {
      for (const Path& path : paths) {
        Loop loop(path, eps);
        ClosedLoop& sys = loop.sys;
        const PathPoint a = path.at(0.3);
        State y = State::Zero();
        y[kX1] = a.x - 0.05 * std::sin(a.gamma);
        y[kX2] = a.y + 0.05 * std::cos(a.gamma);
        y[kTheta] = a.gamma + 0.1 - kPi / 2;
        y[kVn] = 0.05;
        const Projection pr = path.project(y[kX1], y[kX2], 0.3, 0, 1.0);
        sys.set_branch(pr.branch, pr.s);
        y = sys.consistent(0.0, y);
        StepperOptions so;
        auto st = make_stepper(integ, sys, so);
        st->restart(0.0, y);
        ASSERT_EQ(st->step(100.0), StepStatus::kAccepted);  // warm-up
        State out;
        const long before = g_allocs.load();
        for (int i = 0; i < 20; ++i) {
          ASSERT_EQ(st->step(100.0), StepStatus::kAccepted);
          st->dense(st->t1(), out);
          (void)path.project(out[kX1], out[kX2], pr.s, pr.branch, 1.0);
        }
        EXPECT_EQ(g_allocs.load() - before, 0)
            << integrator_name(integ) << " " << path_kind_name(path.kind()) << " eps=" << eps;
      }
    }
}

// The rigid hold's exact flow (docs/MODEL.md 6a.4): restart at each sample
// (resume), one step per interval, dense output inside it.
TEST(Allocation, RigidHoldStepAllocatesNothing) {
  const Path path = Path::rhombus(6.28, 6.28, 0.5);
  Loop loop(path, 0.0);
  ClosedLoop& sys = loop.sys;
  State y = State::Zero();
  y[kVn] = 0.05;
  sys.hold_torque(Vec2(10.0, -5.0));
  y = sys.restart_state(0.0, y);
  StepperOptions so;
  so.h_max = 0.004;  // two steps per 5 ms interval
  auto st = make_rigid_hold_stepper(sys, so);
  st->restart(0.0, y);
  State out;
  const long before = g_allocs.load();
  for (int k = 1; k <= 50; ++k) {
    sys.hold_torque(Vec2(10.0 + k, -5.0));
    st->resume(st->t1(), st->y1());
    while (st->t1() < 0.005 * k) {
      ASSERT_EQ(st->step(0.005 * k), StepStatus::kAccepted);
      st->dense(st->t1() - 1e-4, out);
    }
  }
  EXPECT_EQ(g_allocs.load() - before, 0);
  EXPECT_EQ(st->stats().steps, 100);
}

TEST(Allocation, CounterWorks) {
  const long before = g_allocs.load();
  auto* p = new std::vector<int>(100);
  delete p;
  EXPECT_GE(g_allocs.load() - before, 2);  // the test can fail
}
