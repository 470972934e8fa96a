// slipbench's Google Benchmark suite (`make bench`, build/slipbench_bench).
//
//  * control law per call: the kinematic command alone, and the full torque
//    law (branch foot point with dual numbers, AD d/dt v_c, computed torque),
//    on line, circle, filleted rhombus and spline; the projection rules alone;
//  * each tracking law (docs/MODEL.md 5b): its command with its AD derivative
//    alone (BM_LawCommand), and the controller with it as the plant calls it
//    (BM_LawController: foot point, reference point, law, saturation, torque);
//  * plant right-hand side, closed-loop Jacobian, one Rosenbrock step;
//  * one closed-loop lap of the paper rhombus (fillet 0.25 m, v* = 9.36 cm/s)
//    for ε from 0 to 1e-2 with both integrators, with steps, rhs evaluations
//    and the final-pose error against a tight-tolerance reference as counters;
//  * study throughput (runs/s) of a fixed 200-run study with 1 and 2 threads,
//    and the wall time of the default 2000-run study.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>
#include <map>

#include "lap_scenario.hpp"
#include "slipbench/model/controller.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/rigid_hold.hpp"
#include "slipbench/sim/rosenbrock_w.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/sim/stepper.hpp"
#include "slipbench/study/default_study.hpp"

using namespace slipbench;

namespace {

Path make_path(int kind) {
  switch (kind) {
    case 0:
      return Path::line();
    case 1:
      return Path::circle(2.5);
    case 2:
      return Path::rhombus(6.28, 6.28, 0.25);
    default:
      return Path::spline(
          {{2.5, 0}, {0.8, 2.1}, {-1.9, 1.7}, {-2.4, -0.6}, {-0.5, -2.3}, {1.9, -1.6}});
  }
}
const char* kKindNames[] = {"line", "circle", "rhombus_fillet", "spline"};

struct Fixture {
  Path path;
  Plant plant;
  ControllerParams cp;
  Controller ctl;
  State y;
  Projection pr;
  explicit Fixture(int kind, double eps = 1e-6)
      : path(make_path(kind)),
        plant(RobotParams{},
              [eps] {
                ContactParams c;
                c.eps = eps;
                return c;
              }()),
        cp([] {
          ControllerParams c;
          c.v_star = 0.05;
          c.R = 0.2;
          return c;
        }()),
        ctl(cp, plant, path) {
    const PathPoint a = path.at(0.7);
    y = State::Zero();
    y[kX1] = a.x - 0.05 * std::sin(a.gamma);
    y[kX2] = a.y + 0.05 * std::cos(a.gamma);
    y[kTheta] = a.gamma + 0.1 - kPi / 2;
    y[kVn] = 0.05;
    y[kOmega] = 0.01;
    y.segment<3>(kMu1) << 1e-4, -2e-4, 3e-4;
    pr = path.project(y[kX1], y[kX2], 0.7, 0, 1.0);
  }
};

void BM_KinematicCommand(benchmark::State& st) {
  Fixture f(static_cast<int>(st.range(0)));
  const double alpha = wrap_angle(f.y[kTheta] + kPi / 2 - f.pr.gamma);
  for (auto _ : st) {
    double d = f.pr.d;
    benchmark::DoNotOptimize(d);
    auto k = kinematic_law<double>(f.cp, d, alpha, f.pr.kappa, f.pr.dkappa);
    benchmark::DoNotOptimize(k);
  }
  st.SetLabel(kKindNames[st.range(0)]);
}
BENCHMARK(BM_KinematicCommand)->DenseRange(0, 3);

void BM_TorqueLaw(benchmark::State& st) {
  Fixture f(static_cast<int>(st.range(0)));
  for (auto _ : st) {
    State y = f.y;
    benchmark::DoNotOptimize(y);
    ControlOutput c = f.ctl.evaluate(y, f.pr.branch, f.pr.s);
    benchmark::DoNotOptimize(c);
  }
  st.SetLabel(kKindNames[st.range(0)]);
}
BENCHMARK(BM_TorqueLaw)->DenseRange(0, 3);

// The law's command in dual numbers (value and d/dt along the motion, with
// ∂/∂t for kanayama) from a prepared input: the law's own cost.
void BM_LawCommand(benchmark::State& st) {
  Fixture f(static_cast<int>(st.range(1)));
  ControllerParams cp = f.cp;
  cp.law = static_cast<LawId>(st.range(0));
  const TrackingLaw& lw = law(cp.law);
  const Dual x1(f.y[kX1], 0.04), x2(f.y[kX2], 0.02), th(f.y[kTheta], 0.01), t(30.0, 1.0);
  const Foot<Dual> ft = f.path.foot<Dual>(f.pr.branch, x1, x2, f.pr.s);
  const Dual psi = th + 0.5 * kPi;
  const Dual alpha = psi - ft.gamma;
  LawInput<Dual> in{t, x1, x2, psi, ft.s, ft.d, alpha, ft.kappa, ft.dkappa};
  in.ref = f.path.point_on<Dual>(f.pr.branch, Dual(f.pr.s + 0.01, cp.v_star));
  for (auto _ : st) {
    benchmark::DoNotOptimize(in);
    Command<Dual> c = lw.command(cp, in);
    benchmark::DoNotOptimize(c);
  }
  st.SetLabel(std::string(lw.name()) + " " + kKindNames[st.range(1)]);
}
BENCHMARK(BM_LawCommand)->ArgsProduct({{0, 1, 2}, {1, 2, 3}});

// The controller as the closed loop's right-hand side calls it (metrics off),
// with each law.
void BM_LawController(benchmark::State& st) {
  Fixture f(static_cast<int>(st.range(1)));
  ControllerParams cp = f.cp;
  cp.law = static_cast<LawId>(st.range(0));
  const Controller ctl(cp, f.plant, f.path);
  const EvalPoint at{30.0, f.pr.branch, f.pr.s, f.path.branch_at(ctl.ref_s(30.0))};
  const SatMode free_mode;
  for (auto _ : st) {
    State y = f.y;
    benchmark::DoNotOptimize(y);
    ControlOutput c = ctl.evaluate(y, at, &free_mode, false);
    benchmark::DoNotOptimize(c);
  }
  st.SetLabel(std::string(ctl.tracking_law().name()) + " " + kKindNames[st.range(1)]);
}
BENCHMARK(BM_LawController)->ArgsProduct({{0, 1, 2}, {1, 2, 3}});

void BM_ProjectionRules(benchmark::State& st) {
  Fixture f(static_cast<int>(st.range(0)));
  for (auto _ : st) {
    double x = f.y[kX1];
    benchmark::DoNotOptimize(x);
    Projection p = f.path.project(x, f.y[kX2], f.pr.s, f.pr.branch, 1.0);
    benchmark::DoNotOptimize(p);
  }
  st.SetLabel(kKindNames[st.range(0)]);
}
BENCHMARK(BM_ProjectionRules)->DenseRange(0, 3);

void BM_PlantRhs(benchmark::State& st) {
  Fixture f(2);
  State out;
  const Vec2 u(1.0, -0.5);
  for (auto _ : st) {
    State y = f.y;
    benchmark::DoNotOptimize(y);
    f.plant.rhs(y, u, out);
    benchmark::DoNotOptimize(out);
  }
}
BENCHMARK(BM_PlantRhs);

// Arg 0: forward differences (sim.jacobian = fd), 1: exact (= exact).
JacobianKind jac_method(int64_t a) {
  return a == 0 ? JacobianKind::kFiniteDifference : JacobianKind::kExact;
}

void BM_ClosedLoopJacobian(benchmark::State& st) {
  Fixture f(2);
  ClosedLoop sys(f.plant, f.ctl, f.path);
  sys.set_jacobian_method(jac_method(st.range(0)));
  st.SetLabel(st.range(0) == 0 ? "fd" : "exact");
  sys.set_branch(f.pr.branch, f.pr.s);
  State fy;
  sys.rhs(0.0, f.y, fy);
  ClosedLoop::Mat J;
  for (auto _ : st) {
    sys.jacobian(0.0, f.y, fy, J);
    benchmark::DoNotOptimize(J);
  }
}
BENCHMARK(BM_ClosedLoopJacobian)->Arg(0)->Arg(1);

// Arg 0: RODAS4P with forward differences, 1: RODAS4P exact, 2: Rodas5P
// exact (the default since 0.11: 8 stages where RODAS4P has 6, so a step
// costs more and a lap takes fewer; BM_Lap/3 against BM_Lap/2 is the net).
void BM_RosenbrockStep(benchmark::State& st) {
  Fixture f(2);
  ClosedLoop sys(f.plant, f.ctl, f.path);
  sys.set_jacobian_method(jac_method(st.range(0)));
  st.SetLabel(st.range(0) == 0 ? "fd" : st.range(0) == 1 ? "exact" : "rodas5p exact");
  sys.set_branch(f.pr.branch, f.pr.s);
  Rosenbrock<10>::Options o;
  if (st.range(0) == 2) o.tableau = &rodas5p_tableau();
  Rosenbrock<10> rb(o);
  // Start on the slow manifold with the step size the controller settles to.
  State y0 = sys.consistent(0.0, f.y);
  double t = 0, h = rb.initial_step(sys, y0, 1.0);
  for (int i = 0; i < 50; ++i) {
    rb.step(sys, t, y0, h);
    t = rb.t1();
    y0 = rb.y1();
    h = rb.h_next();
  }
  const long rej0 = rb.stats().rejected, n0 = rb.stats().steps;
  for (auto _ : st) {
    StepStatus s = rb.step(sys, t, y0, h);
    benchmark::DoNotOptimize(s);
  }
  st.counters["rejected_per_step"] =
      static_cast<double>(rb.stats().rejected - rej0) / std::max(1L, rb.stats().steps - n0);
  st.counters["h"] = h;
}
BENCHMARK(BM_RosenbrockStep)->Arg(0)->Arg(1)->Arg(2);

// The control intervals of BM_LapSampled's lap at 100 Hz (185 s: 18,519),
// as the rigid lap's run counts them (time_events, docs/MODEL.md 6c).
double lap_intervals() {
  static const double n = [] {
    Scenario sc = bench::lap_scenario(0.0, "rodas5p");
    sc.controller.rate = 100.0;
    return static_cast<double>(simulate(sc).time_events);
  }();
  return n;
}

/// The counter lap_s of the floor benchmarks: the time per iteration times
/// lap_intervals(), as kInvert of an iteration-invariant rate gives it
/// (time / (value · iterations)).
benchmark::Counter lap_seconds() {
  return benchmark::Counter(1.0 / lap_intervals(), benchmark::Counter::kIsIterationInvariantRate |
                                                       benchmark::Counter::kInvert);
}

// One step of the plant alone under a held torque (sampled-data control,
// docs/MODEL.md 6c) at ε = 1e-3, over a whole 100 Hz interval (h = 10 ms)
// from the slow manifold, where it is accepted at once: the least one
// control interval can cost with that method when the hold has no closed
// form (the soft contact) and the error control allows one step per
// interval. BM_HeldStep is RODAS4P's step (J and the LU every step);
// BM_HeldStepW is ROS34PW2's with J and the LU kept (the same h every
// iteration: triangular solves only, but for a fresh J and LU every 20th
// step, its reuse policy; its cheapest step on average). 18,519 of them
// (BM_LapSampled's 100 Hz lap of 185 s has as many intervals), with the
// command, are that lap's floor for the method (benchmarks/README.md,
// "Speed 2").
template <class Method>
void held_step(benchmark::State& st) {
  Fixture f(2, 1e-3);
  ClosedLoop sys(f.plant, f.ctl, f.path);
  sys.set_branch(f.pr.branch, f.pr.s);
  const ControlOutput c = sys.control(0.0, f.y, false);
  sys.hold_torque(Vec2(c.u1, c.u2));
  typename Method::Options o;
  o.max_steps = std::numeric_limits<long>::max();  // the timing loop's own count
  Method rb(o);
  // Half a second under the held torque first: the layer it excites has
  // decayed, so the interval's step is accepted at once.
  double t = 0, hs = 1e-4;
  State y0 = f.y;
  while (t < 0.5) {
    if (rb.step_to(sys, t, y0, hs, 0.5) != StepStatus::kAccepted) {
      st.SkipWithError("the warm-up under the held torque failed");
      return;
    }
    t = rb.t1();
    y0 = rb.y1();
    hs = rb.h_next();
  }
  const double h = 0.01;
  long attempts = 0, jacs = 0;
  for (auto _ : st) {
    const long before = rb.stats().steps + rb.stats().rejected, j0 = rb.stats().jac_evals;
    StepStatus s = rb.step_to(sys, t, y0, h, t + h);
    benchmark::DoNotOptimize(s);
    attempts += rb.stats().steps + rb.stats().rejected - before;
    jacs += rb.stats().jac_evals - j0;
  }
  const double n = static_cast<double>(std::max<benchmark::IterationCount>(1, st.iterations()));
  st.counters["attempts_per_step"] = static_cast<double>(attempts) / n;
  st.counters["jac_per_step"] = static_cast<double>(jacs) / n;
  st.counters["h"] = h;
  st.counters["lap_s"] = lap_seconds();
}
void BM_HeldStep(benchmark::State& st) {
  held_step<Rosenbrock<10>>(st);
}
BENCHMARK(BM_HeldStep);
void BM_HeldStepW(benchmark::State& st) {
  held_step<RosenbrockW<10>>(st);
}
BENCHMARK(BM_HeldStepW);

// The 100 Hz lap's floor, measured (benchmarks/README.md, "Speed 2"): the
// work no sampled-data interval can skip, as SampledLoop does it
// (src/sim/sampled.cpp, docs/MODEL.md 6c). BM_SampleCommand is one sample's
// command: the projection of the measured pose (warm-started; without noise
// the tube monitor's projection is the same call, so one per interval), its
// kinematic terms, and the controller with the rate along S v (ε = 0).
// BM_RigidHoldInterval is the exact flow over one 10 ms interval (start and
// end point, docs/MODEL.md 6a.4). The counter lap_s is the time per
// iteration times the lap's intervals (lap_intervals): command + interval is the
// rigid lap's floor, command + BM_HeldStep the soft lap's.
void BM_SampleCommand(benchmark::State& st) {
  Fixture f(2, 0.0);
  const Projection warm = f.pr;
  for (auto _ : st) {
    State y = f.y;
    benchmark::DoNotOptimize(y);
    const Projection p = f.path.project(y[kX1], y[kX2], warm.s, warm.branch, 1.0);
    const Kinematics km = f.plant.kinematics(y);
    const Vec5 rate = km.qd;
    ControlOutput c =
        f.ctl.evaluate(y, km, EvalPoint{30.0, p.branch, p.s, 0}, nullptr, false, &rate);
    benchmark::DoNotOptimize(c);
  }
  st.counters["lap_s"] = lap_seconds();
}
BENCHMARK(BM_SampleCommand);

void BM_RigidHoldInterval(benchmark::State& st) {
  Fixture f(2, 0.0);
  RigidHoldFlow flow(f.plant);
  const Vec2 u(0.02, -0.01);
  State y1;
  for (auto _ : st) {
    State y = f.y;
    benchmark::DoNotOptimize(y);
    flow.start(y, u);
    flow.at(0.01, y1);
    benchmark::DoNotOptimize(y1);
  }
  st.counters["lap_s"] = lap_seconds();
}
BENCHMARK(BM_RigidHoldInterval);

using bench::lap_scenario;  // benchmarks/lap_scenario.hpp

// Final pose of a tight-tolerance reference lap, per ε (computed once), by
// IDA: at rtol 1e-11 it is the cheaper of the two (BDF up to order 5).
std::pair<double, double> reference_pose(double eps) {
  static std::map<double, std::pair<double, double>> cache;
  auto it = cache.find(eps);
  if (it != cache.end()) return it->second;
  Scenario sc = lap_scenario(eps, "sundials");
  sc.sim.rtol = 1e-11;
  sc.sim.atol = 1e-13;
  Trajectory tr;
  simulate(sc, &tr);
  const auto p = std::make_pair(tr.rows.back()[1], tr.rows.back()[2]);
  cache[eps] = p;
  return p;
}

const double kEps[] = {0, 1e-16, 1e-12, 1e-9, 1e-6, 1e-3, 1e-2};

/// Times one lap of `sc` and reports steps, rhs evaluations, failure and the
/// final-pose error against the reference lap at the same ε.
void time_lap(benchmark::State& st, const Scenario& sc, bool show_rtol) {
  const auto ref = reference_pose(sc.contact.eps);
  RunRecord r;
  Trajectory tr;
  for (auto _ : st) {
    tr.rows.clear();
    r = simulate(sc, &tr);
    benchmark::DoNotOptimize(r);
  }
  st.counters["steps"] = static_cast<double>(r.steps);
  st.counters["rhs_evals"] = static_cast<double>(r.rhs_evals);
  st.counters["failed"] = r.outcome == Outcome::kOk ? 0 : 1;
  st.counters["pose_err"] =
      std::hypot(tr.rows.back()[1] - ref.first, tr.rows.back()[2] - ref.second);
  char label[80];
  if (show_rtol)
    std::snprintf(label, sizeof label, "%s rtol=%g eps=%g", integrator_name(sc.sim.integrator),
                  sc.sim.rtol, sc.contact.eps);
  else
    std::snprintf(label, sizeof label, "%s%s eps=%g", integrator_name(sc.sim.integrator),
                  sc.sim.integrator == Integrator::kSundials ? ""
                  : sc.sim.jacobian == JacobianKind::kExact  ? " exact"
                                                             : " fd",
                  sc.contact.eps);
  st.SetLabel(label);
}

// Integrator 0: RODAS4P with sim.jacobian = fd (the default before 0.4),
// 1: IDA, 2: RODAS4P with sim.jacobian = exact (the default before 0.11),
// 3: Rodas5P with the exact Jacobian (the default since 0.11).
void BM_Lap(benchmark::State& st) {
  const char* integ = st.range(0) == 1 ? "sundials" : st.range(0) == 3 ? "rodas5p" : "rosenbrock";
  Scenario sc = lap_scenario(kEps[st.range(1)], integ);
  if (st.range(0) != 1) apply_key(sc, "sim.jacobian", st.range(0) == 0 ? "fd" : "exact");
  time_lap(st, sc, false);
}
BENCHMARK(BM_Lap)
    ->ArgsProduct({{0, 1, 2, 3}, {0, 1, 2, 3, 4, 5, 6}})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(0.2);

// Work–precision: IDA at tighter tolerances, to compare the two integrators
// at equal final-pose error (the table script interpolates).
const double kIdaTol[] = {1e-6, 3e-7, 1e-7, 3e-8, 1e-8};
void BM_LapIdaTol(benchmark::State& st) {
  Scenario sc = lap_scenario(kEps[st.range(1)], "sundials");
  sc.sim.rtol = kIdaTol[st.range(0)];
  sc.sim.atol = 1e-3 * sc.sim.rtol;
  time_lap(st, sc, true);
}
BENCHMARK(BM_LapIdaTol)
    ->ArgsProduct({{0, 1, 2, 3, 4}, {0, 4, 5}})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(0.2);

// Tight tolerance, rtol 1e-9 (atol 1e-11): Rosenbrock fd (0), exact (2)
// and IDA (1) on the speed issue's case (fillet 0.25 m, v* = 7.02 cm/s,
// ε = 1e-6), where the finite-difference Jacobian broke the method down.
void BM_LapTight(benchmark::State& st) {
  Scenario sc = lap_scenario(1e-6, st.range(0) == 1 ? "sundials" : "rosenbrock");
  apply_key(sc, "controller.v_star", "0.0702");
  finalize_scenario(sc);
  if (st.range(0) != 1) apply_key(sc, "sim.jacobian", st.range(0) == 2 ? "exact" : "fd");
  sc.sim.rtol = 1e-9;
  sc.sim.atol = 1e-11;
  RunRecord r;
  for (auto _ : st) {
    r = simulate(sc);
    benchmark::DoNotOptimize(r);
  }
  st.counters["steps"] = static_cast<double>(r.steps);
  st.counters["rejected"] = static_cast<double>(r.rejected_steps);
  st.counters["failed"] = r.outcome == Outcome::kOk ? 0 : 1;
  st.SetLabel(std::string(st.range(0) == 1 ? "sundials" : "rosenbrock") +
              (st.range(0) == 2   ? " exact"
               : st.range(0) == 0 ? " fd"
                                  : "") +
              " rtol=1e-9");
}
BENCHMARK(BM_LapTight)->DenseRange(0, 2)->Unit(benchmark::kMillisecond)->MinTime(0.2);

// Sampled-data control (docs/MODEL.md 6c): the lap of BM_Lap (Rosenbrock,
// exact Jacobian) continuous (rate 0) and at 20 and 100 Hz, rigid and soft
// (ε = 1e-3). Issue 22 asks the 100 Hz lap to cost at most 3 continuous laps.
const double kRates[] = {0, 20, 100};
void BM_LapSampled(benchmark::State& st) {
  const double eps = st.range(1) == 0 ? 0.0 : 1e-3;
  // METHOD 0: RODAS4P, 1: ROS34PW2, 3: Rodas5P (the default since 0.11),
  // each with the exact flow on a hold interval at ε = 0 (docs/MODEL.md
  // 6a.4); 2: RODAS4P on the hold intervals too (sim.rigid_hold = integrate).
  const char* integ = st.range(2) == 1 ? "ros34pw2" : st.range(2) == 3 ? "rodas5p" : "rosenbrock";
  Scenario sc = lap_scenario(eps, integ);
  if (st.range(2) == 2) apply_key(sc, "sim.rigid_hold", "integrate");
  const double f = kRates[st.range(0)];
  if (f > 0) sc.controller.rate = f;
  RunRecord r;
  for (auto _ : st) {
    r = simulate(sc);
    benchmark::DoNotOptimize(r);
  }
  st.counters["steps"] = static_cast<double>(r.steps);
  st.counters["rejected"] = static_cast<double>(r.rejected_steps);
  st.counters["failed"] = r.outcome == Outcome::kOk ? 0 : 1;
  char label[64];
  std::snprintf(label, sizeof label, "%s eps=%g %s%s",
                f > 0 ? (std::to_string(static_cast<int>(f)) + " Hz").c_str() : "continuous", eps,
                integ, st.range(2) == 2 ? " integrate" : "");
  st.counters["jac"] = static_cast<double>(r.jac_evals);
  st.SetLabel(label);
}
BENCHMARK(BM_LapSampled)
    ->ArgsProduct({{0, 1, 2}, {0, 1}, {0, 1, 3}})
    ->Args({1, 0, 2})
    ->Args({2, 0, 2})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(0.2);

std::string tmp_out(const char* name) {
  return "/tmp/slipbench_bench_" + std::to_string(getpid()) + "_" + name + ".h5";
}

void run_default(benchmark::State& st, long runs) {
  StudyFile f = parse_study_text(default_study_text(), "<default study>");
  f.set("study.runs", std::to_string(runs), "bench");
  const Study study = make_study(f);
  RunOptions o;
  o.out = tmp_out("study");
  o.force = true;
  o.threads = static_cast<int>(st.range(0));
  long written = 0;
  for (auto _ : st) {
    const RunSummary s = run_study(study, o);
    written = s.written;
  }
  std::remove(o.out.c_str());
  st.counters["runs_per_s"] = benchmark::Counter(static_cast<double>(written) * st.iterations(),
                                                 benchmark::Counter::kIsRate);
  st.SetLabel(std::to_string(runs) + " runs, " + std::to_string(st.range(0)) + " threads");
}

void BM_StudyThroughput(benchmark::State& st) {
  run_default(st, 200);
}
BENCHMARK(BM_StudyThroughput)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(3);

void BM_DefaultStudy(benchmark::State& st) {
  run_default(st, 2000);
}
BENCHMARK(BM_DefaultStudy)->Arg(2)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
