// The work-precision benchmark (`make bench-wp`, build/slipbench_wp; issue
// 26): CPU time of one closed-loop lap against its final-pose error, for
// rtol = 1e-4, 1e-5, …, 1e-10 (atol = 1e-3·rtol, as BM_LapIdaTol), for our
// Rosenbrock methods and five peers, on six cases:
//   paths   the paper rhombus (6.28 m diagonals, 0.25 m fillets: benchmarks/
//           lap_scenario.hpp) and a closed random spline with its waypoint
//           offsets fixed (path.w1..w8 below, so the same spline on every
//           machine and release);
//   ε       0 (the rigid contact: a DAE, so only IDA and ours), 1e-6, 1e-3;
//   always  v* = 9.36 cm/s, k_v = 1, one lap (sim.laps = 1), at most 5 s
//           of CPU a lap (kLapCpuLimit), the rest the study defaults.
// Methods: ours = every sim.integrator value in kOurs that this build knows;
// IDA = sim.integrator = sundials (its own difference-quotient Jacobian, as
// in studies); CVODE, ARKODE and odeint = benchmarks/peers (our exact
// Jacobian, ε > 0 only). Every method runs the same driver (simulate(),
// the peers through its StepperFactory seam): the same events, restarts,
// output grid and right-hand side.
//
// Truth per case: IDA at rtol 1e-12, atol 1e-13 (computed once per case,
// untimed; kTruthAtol says why not 1e-14), except where IDA fails (see
// truth()); truth_by_ida says which. truth_gap is the distance between the
// truth and our first method at the same tolerances, with every row in its
// error test (sim.error_test = all): errors below it are not resolved.
// rodas5p_all (ε = 0 only) is the default method as before 0.12, the
// algebraic slip rows in its error test (docs/MODEL.md 6a.3).
//
// Per point: CPU time per lap (Google Benchmark's cpu_time; the lap records
// its trajectory, as BM_Lap's does), pose_err = the distance of the final
// (x1, x2) from the truth's, steps, rejected, rhs_evals, jac_evals, and
// failed = 1 if the outcome is not ok (pose_err is then NaN; the point is
// kept, its label holds the outcome's message).
// Names: wp/<path>/eps=<ε>/<method>/rtol=<rtol>; scripts/wp_diagram.py
// draws them.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "lap_scenario.hpp"
#include "peers/peers.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/sim/stepper.hpp"
#include "slipbench/study/scenario.hpp"
#include "slipbench/util/error.hpp"

using namespace slipbench;

namespace {

// Our methods, as sim.integrator values; the first is the default method
// (Rodas5P since 0.11; RODAS4P, "rosenbrock", before) the table compares
// against. A value this build does not know is skipped
// (with a note on stderr), so a new method is one line here.
const char* const kOurs[] = {"rodas5p", "rosenbrock", "ros34pw2"};

const double kRtols[] = {1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10};
const double kEps[] = {0.0, 1e-6, 1e-3};
const char* const kPaths[] = {"rhombus", "spline"};
// The spline: path.kind = spline's random family (8 waypoints at radius
// 3 m·(1 + 0.2 w_k)) with every offset fixed.
const char* const kSplineW[] = {"0.8", "-0.6", "0.3", "-0.9", "0.5", "0.9", "-0.4", "0.1"};

// Truth tolerances. atol 1e-14 fails: at ε = 0 IDA's step size underflows
// at the rhombus's first restart (t = 21.05 s), at rtol 1e-12 and 1e-11.
constexpr double kTruthRtol = 1e-12, kTruthAtol = 1e-13;
// sim.max_cpu_seconds of every lap here: IDA on the spline at ε = 0 took
// 13 s at rtol 1e-9 and 44 s at 1e-10 (and its truth run ran into
// sim.max_steps after about 50 s); capped, such a lap ends time_limit and
// is drawn as failed, and the sweep stays within a few minutes.
constexpr const char* kLapCpuLimit = "5";

struct Method {
  std::string name;
  std::string integrator;  // sim.integrator
  StepperFactory factory;  // empty: sim.integrator's stepper
  bool ode_only;           // needs ε > 0
  bool ours;
  std::string error_test = "auto";  // sim.error_test
  bool dae_only = false;            // ε = 0 only (sim.error_test changes nothing for ε > 0)
};

std::vector<Method> methods() {
  std::vector<Method> m;
  for (const char* v : kOurs) {
    Scenario probe;
    try {
      apply_key(probe, "sim.integrator", v);
    } catch (const InputError&) {
      std::cerr << "slipbench_wp: sim.integrator = " << v << " is not in this build: skipped\n";
      continue;
    }
    m.push_back({v, v, {}, false, true});
  }
  // The default method as it was before 0.12, with the algebraic slip rows
  // in its error test (docs/MODEL.md 6a.3).
  m.push_back({"rodas5p_all", "rodas5p", {}, false, true, "all", true});
  m.push_back({"ida", "sundials", {}, false, false});
  m.push_back({"cvode", "rosenbrock", peers::make_cvode_stepper, true, false});
  m.push_back({"arkode", "rosenbrock", peers::make_arkode_stepper, true, false});
  m.push_back({"odeint", "rosenbrock", peers::make_odeint_stepper, true, false});
  return m;
}

Scenario lap(const std::string& path, double eps, const std::string& integrator, double rtol,
             double atol, const std::string& error_test = "auto") {
  Scenario sc = bench::lap_keys(path, integrator, eps, rtol, atol);
  apply_key(sc, "sim.error_test", error_test);
  if (path != "rhombus")
    for (int k = 0; k < 8; ++k) apply_key(sc, "path.w" + std::to_string(k + 1), kSplineW[k]);
  apply_key(sc, "sim.max_cpu_seconds", kLapCpuLimit);
  finalize_scenario(sc);
  return sc;
}

struct Run {
  RunRecord rec;
  double x1 = NAN, x2 = NAN;
};

/// One lap with its trajectory (`tr`, cleared first: reused, as BM_Lap does).
Run run_with_pose(const Scenario& sc, const StepperFactory& f, Trajectory& tr) {
  Run r;
  tr.rows.clear();
  r.rec = f ? simulate(sc, &tr, f) : simulate(sc, &tr);
  if (!tr.rows.empty()) {
    r.x1 = tr.rows.back()[1];
    r.x2 = tr.rows.back()[2];
  }
  return r;
}

Run run_with_pose(const Scenario& sc, const StepperFactory& f) {
  Trajectory tr;
  return run_with_pose(sc, f, tr);
}

struct Truth {
  double x1, x2;
  double gap;  // see the top of this file
  bool by_ida;
};

/// The truth of a case, computed at its first use: IDA at kTruth*; where
/// IDA does not end ok (the spline at ε = 0: it rejects about every other
/// step there, see benchmarks/README.md), our first method at the same
/// tolerances, its gap then the distance from itself at rtol 1e-11 (its
/// own convergence, a weaker check).
const Truth& truth(const std::string& path, double eps, const std::string& ours) {
  static std::map<std::pair<std::string, double>, Truth> cache;
  const auto key = std::make_pair(path, eps);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  auto fail = [&](const char* who, const Run& r) {
    std::cerr << "slipbench_wp: the truth run (" << who << ", rtol 1e-12, atol 1e-13) of " << path
              << " eps=" << eps << " ended " << outcome_name(r.rec.outcome) << ": " << r.rec.message
              << "\n";
  };
  const Run ida = run_with_pose(lap(path, eps, "sundials", kTruthRtol, kTruthAtol), {});
  // Ours with every row in the error test (the truth of 0.11 and before):
  // the stricter control, and not the method under test at ε = 0.
  const Run mine = run_with_pose(lap(path, eps, ours, kTruthRtol, kTruthAtol, "all"), {});
  if (mine.rec.outcome != Outcome::kOk) fail(ours.c_str(), mine);
  if (ida.rec.outcome == Outcome::kOk) {
    const double gap = mine.rec.outcome == Outcome::kOk
                           ? std::hypot(mine.x1 - ida.x1, mine.x2 - ida.x2)
                           : std::numeric_limits<double>::quiet_NaN();
    return cache[key] = Truth{ida.x1, ida.x2, gap, true};
  }
  fail("IDA", ida);
  if (mine.rec.outcome != Outcome::kOk) std::exit(2);
  const Run looser = run_with_pose(lap(path, eps, ours, 10 * kTruthRtol, kTruthAtol, "all"), {});
  std::cerr << "slipbench_wp: " << path << " eps=" << eps << ": the truth is " << ours
            << " at rtol 1e-12 instead\n";
  return cache[key] =
             Truth{mine.x1, mine.x2, std::hypot(looser.x1 - mine.x1, looser.x2 - mine.x2), false};
}

void run_point(benchmark::State& st, const std::string& path, double eps, const Method& m,
               const std::string& ours, double rtol) {
  const Truth& tr = truth(path, eps, ours);
  const Scenario sc = lap(path, eps, m.integrator, rtol, 1e-3 * rtol, m.error_test);
  Run r;
  Trajectory traj;
  for (auto _ : st) {
    try {
      r = run_with_pose(sc, m.factory, traj);
    } catch (const std::exception& e) {
      // Not expected (the ODE peers are not registered at ε = 0); reported
      // as a benchmark error, which wp_diagram.py counts as failed.
      st.SkipWithError(e.what());
      return;
    }
    benchmark::DoNotOptimize(r);
  }
  const RunRecord& rec = r.rec;
  const bool ok = r.rec.outcome == Outcome::kOk;
  st.counters["pose_err"] = ok ? std::hypot(r.x1 - tr.x1, r.x2 - tr.x2) : NAN;
  st.counters["failed"] = ok ? 0 : 1;
  st.counters["steps"] = static_cast<double>(rec.steps);
  st.counters["rejected"] = static_cast<double>(rec.rejected_steps);
  st.counters["rhs_evals"] = static_cast<double>(rec.rhs_evals);
  st.counters["jac_evals"] = static_cast<double>(rec.jac_evals);
  st.counters["branch_switches"] = static_cast<double>(rec.branch_switches);
  st.counters["t_reached"] = rec.t_reached;
  st.counters["rtol"] = rtol;
  st.counters["eps"] = eps;
  st.counters["truth_gap"] = tr.gap;
  st.counters["truth_by_ida"] = tr.by_ida ? 1 : 0;
  st.counters["ours"] = m.ours ? 1 : 0;
  st.SetLabel(ok ? std::string(outcome_name(r.rec.outcome))
                 : std::string(outcome_name(r.rec.outcome)).append(": ").append(r.rec.message));
}

void register_all() {
  static const std::vector<Method> ms = methods();
  if (ms.empty() || !ms.front().ours) {
    std::cerr << "slipbench_wp: none of our methods is in this build\n";
    std::exit(2);
  }
  const std::string ours = ms.front().name;
  for (const char* path : kPaths) {
    for (double eps : kEps) {
      for (const Method& m : ms) {
        if (m.ode_only && !(eps > 0)) continue;
        if (m.dae_only && eps > 0) continue;
        for (double rtol : kRtols) {
          char name[128];
          std::snprintf(name, sizeof name, "wp/%s/eps=%g/%s/rtol=%g", path, eps, m.name.c_str(),
                        rtol);
          benchmark::RegisterBenchmark(
              name, [path = std::string(path), eps, &m, ours,
                     rtol](benchmark::State& st) { run_point(st, path, eps, m, ours, rtol); })
              ->Unit(benchmark::kMillisecond)
              // A lap takes 5 ms to 1 s: laps shorter than this are repeated,
              // longer ones run once.
              ->MinTime(0.1);
        }
      }
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
