// The rigid plant's exact flow under a held torque (docs/MODEL.md 6a.4,
// include/slipbench/sim/rigid_hold.hpp). Its expected values come from
// elsewhere: the plant's own right-hand side (the flow must solve E ẏ = f
// with the algebraic rows satisfied), a composite Simpson rule 1024 times finer
// (the quadrature), and SUNDIALS IDA at tight tolerances on whole runs (the
// second implementation).
#include "slipbench/sim/rigid_hold.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "io/results_file_internal.hpp"
#include "run/runner_internal.hpp"
#include "slipbench/io/results_file.hpp"
#include "slipbench/run/replay.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/sampling.hpp"
#include "slipbench/study/scenario.hpp"
#include "slipbench/study/study_file.hpp"

using namespace slipbench;

namespace {

Plant paper_plant() {
  ContactParams c;
  c.eps = 0.0;
  return Plant(RobotParams{}, c);
}

// A random state (μ made consistent) and torque, at the paper robot's scale.
std::pair<State, Vec2> random_start(std::mt19937_64& g, const Plant& p) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  State y = State::Zero();
  y[kX1] = 5 * U(g);
  y[kX2] = 5 * U(g);
  y[kTheta] = 3 * U(g);
  y[kPhi1] = U(g);
  y[kPhi2] = U(g);
  y[kVn] = 0.2 * U(g);
  y[kOmega] = 0.3 * U(g);
  const Vec2 u(200 * U(g), 200 * U(g));
  y.segment<3>(kMu1) = p.quasi_steady_slip(y, u);
  return {y, u};
}

Scenario lap(const std::vector<std::pair<std::string, std::string>>& more) {
  Scenario sc;
  for (const auto& [k, v] :
       std::vector<std::pair<std::string, std::string>>{{"path.kind", "rhombus"},
                                                        {"path.fillet", "0.25"},
                                                        {"controller.v_star", "0.0936"},
                                                        {"controller.kv", "1"},
                                                        {"initial.d0", "0.1"},
                                                        {"contact.eps", "0"}})
    apply_key(sc, k, v, "test");
  for (const auto& [k, v] : more) apply_key(sc, k, v, "test");
  finalize_scenario(sc, "test");
  return sc;
}

}  // namespace

// The constant acceleration is the plant's v̇ at every consistent state under
// the same torque: Plant::rhs's rows 5–6 (computed from M⁻¹(Bu + AF) − θ̇ Ṡ v
// with the constraint force, no projection on S) agree to rounding. A wrong
// sign or a missing factor in (SᵀMS)⁻¹ SᵀB fails it.
TEST(RigidHold, AccelerationIsThePlantsOnTheConstraint) {
  const Plant p = paper_plant();
  RigidHoldFlow flow(p);
  std::mt19937_64 g(7);
  for (int i = 0; i < 200; ++i) {
    const auto [y, u] = random_start(g, p);
    flow.start(y, u);
    State f;
    p.rhs(y, u, f);
    for (int j = 0; j < 2; ++j)
      EXPECT_NEAR(flow.acceleration()[j], f[kVn + j], 1e-11 * (1 + std::abs(f[kVn + j]))) << i;
    EXPECT_LT(f.segment<3>(kMu1).norm(), 1e-9) << i;  // the start was consistent
  }
}

// The flow solves the DAE: central differences of y(τ) equal Plant::rhs's
// seven differential rows at y(τ), and y(τ) satisfies the algebraic rows,
// at τ up to 2 s (θ turns by up to ~1 rad: several quadrature panels).
TEST(RigidHold, FlowSolvesTheRigidDae) {
  const Plant p = paper_plant();
  RigidHoldFlow flow(p);
  std::mt19937_64 g(11);
  std::uniform_real_distribution<double> T(0.001, 2.0);
  for (int i = 0; i < 200; ++i) {
    const auto [y0, u] = random_start(g, p);
    flow.start(y0, u);
    const double tau = T(g), h = 1e-5;
    State y, yp, ym, f;
    flow.at(tau, y);
    flow.at(tau + h, yp);
    flow.at(tau - h, ym);
    p.rhs(y, u, f);
    for (int j = 0; j < 7; ++j) {
      const double d = (yp[j] - ym[j]) / (2 * h);
      EXPECT_NEAR(d, f[j], 1e-7 * (1 + std::abs(f[j]))) << i << " row " << j;
    }
    EXPECT_LT(f.segment<3>(kMu1).norm(), 1e-9) << i;
    State y00;
    flow.at(0.0, y00);
    EXPECT_LT((y00.head<7>() - y0.head<7>()).norm(), 1e-15) << i;
  }
}

// The composite Gauss–Legendre rule against composite Simpson with 1024
// panels per Gauss panel (its error ~1e-20 of the distance here): the
// displacements agree to 2e-15 of the distance covered on intervals over
// which θ turns by up to tens of radians (the 4-point rule on the same
// panels failed it, by up to 1e-10 of the distance).
TEST(RigidHold, QuadratureAgreesWithAMuchFinerRule) {
  const Plant p = paper_plant();
  RigidHoldFlow flow(p);
  std::mt19937_64 g(13);
  std::uniform_real_distribution<double> T(0.01, 10.0);
  for (int i = 0; i < 50; ++i) {
    const auto [y0, u] = random_start(g, p);
    flow.start(y0, u);
    const double tau = T(g);
    State y;
    flow.at(tau, y);
    const Vec2 a = flow.acceleration();
    const double phase = std::abs(y0[kOmega]) * tau + std::abs(a[1]) * tau * tau;
    const long n = 2 * 512 * RigidHoldFlow::panels(phase);
    const double hs = tau / static_cast<double>(n);
    // Kahan sums: the 10^5–10^6 terms' rounding stays near one ulp of the sum.
    double ix = 0, iy = 0, cx = 0, cy = 0;
    auto add = [](double& sum, double& c, double term) {
      const double yk = term - c, t = sum + yk;
      c = (t - sum) - yk;
      sum = t;
    };
    for (long k = 0; k <= n; ++k) {
      const double s = hs * static_cast<double>(k);
      const double w = (k == 0 || k == n) ? 1.0 : (k % 2 ? 4.0 : 2.0);
      const double th = y0[kTheta] + y0[kOmega] * s + 0.5 * a[1] * s * s;
      const double vn = y0[kVn] + a[0] * s;
      add(ix, cx, -w * vn * std::sin(th));
      add(iy, cy, w * vn * std::cos(th));
    }
    // Relative to the distance covered, at most |vn0|τ + |a_n|τ²/2 (up to ~10 m).
    const double tol = 2e-15 * (1 + std::abs(y0[kVn]) * tau + 0.5 * std::abs(a[0]) * tau * tau);
    EXPECT_NEAR(y[kX1] - y0[kX1], ix * hs / 3, tol) << i << " phase " << phase;
    EXPECT_NEAR(y[kX2] - y0[kX2], iy * hs / 3, tol) << i << " phase " << phase;
  }
  EXPECT_EQ(RigidHoldFlow::panels(0.0), 1);
  EXPECT_EQ(RigidHoldFlow::panels(0.25), 3);
  EXPECT_EQ(RigidHoldFlow::panels(std::nan("")), 1);
  EXPECT_EQ(RigidHoldFlow::panels(1e300), RigidHoldFlow::kMaxPanels);
}

// Whole runs: the paper's rhombus at 100 Hz and 20 Hz with noise and a delay,
// the exact flow (default) against IDA at rtol 1e-11 (which integrates every
// interval; its distance to the flow falls with its tolerance, 2e-7 m at
// 1e-10, 2.4e-8 m at 1e-11; at 1e-12 it underflows): every output sample's
// pose within 1e-7 m, the outcome and the metrics equal to 1e-6 relative;
// and against RODAS4P at rtol 1e-11 (`sim.rigid_hold = integrate`) within
// 1e-10 m. The flow takes one step per interval (time_events) and no
// right-hand side.
TEST(RigidHold, RunsAgreeWithIdaAndTheRosenbrockIntegration) {
  for (const char* rate : {"100", "20"}) {
    const std::vector<std::pair<std::string, std::string>> keys = {
        {"controller.rate", rate},
        {"controller.delay", "1"},
        {"sensor.position_sigma", "0.002"},
        {"sensor.heading_sigma", "0.002"},
        {"sim.t_end", "40"}};
    Trajectory te, ti, tr;
    const RunRecord e = simulate(lap(keys), &te);
    auto ida_keys = keys;
    ida_keys.push_back({"sim.integrator", "sundials"});
    ida_keys.push_back({"sim.rtol", "1e-11"});
    ida_keys.push_back({"sim.atol", "1e-13"});
    const RunRecord i = simulate(lap(ida_keys), &ti);
    auto rb_keys = keys;
    rb_keys.push_back({"sim.rigid_hold", "integrate"});
    rb_keys.push_back({"sim.rtol", "1e-11"});
    rb_keys.push_back({"sim.atol", "1e-13"});
    const RunRecord r = simulate(lap(rb_keys), &tr);
    ASSERT_EQ(e.outcome, Outcome::kOk) << rate;
    ASSERT_EQ(i.outcome, Outcome::kOk) << rate << " Hz: " << i.message;
    ASSERT_EQ(r.outcome, Outcome::kOk) << rate;
    EXPECT_EQ(e.steps, e.time_events) << rate;
    EXPECT_EQ(e.rejected_steps, 0) << rate;
    EXPECT_EQ(e.rhs_evals, 0) << rate;
    EXPECT_EQ(e.jac_evals, 0) << rate;
    EXPECT_GT(r.rhs_evals, 0) << rate;  // the key switches the flow off
    ASSERT_EQ(te.rows.size(), ti.rows.size());
    ASSERT_EQ(te.rows.size(), tr.rows.size());
    double de = 0, dr = 0;
    for (std::size_t k = 0; k < te.rows.size(); ++k)
      for (int c : {1, 2}) {  // x1, x2 (column 0 is t)
        de = std::max(de, std::abs(te.rows[k][c] - ti.rows[k][c]));
        dr = std::max(dr, std::abs(te.rows[k][c] - tr.rows[k][c]));
      }
    std::printf(
        "[figures] %s Hz: exact flow's max |x - x_ref|: IDA(1e-11) %.2e m, RODAS4P(1e-11) %.2e m\n",
        rate, de, dr);
    EXPECT_LT(de, 1e-7) << rate;
    EXPECT_LT(dr, 1e-10) << rate;
    for (const auto& [name, a, b] : std::vector<std::tuple<const char*, double, double>>{
             {"bound_ratio", e.bound_ratio, i.bound_ratio},
             {"envelope_ratio", e.envelope_ratio, i.envelope_ratio},
             {"d_max", e.d_max, i.d_max},
             {"u_max", e.u_max, i.u_max}})
      EXPECT_NEAR(a, b, 1e-6 * std::abs(b)) << rate << " " << name;
  }
}

// sim.max_cpu_seconds holds under the exact hold, whose steps are so cheap
// (about 0.4 µs) that the CPU clock, read every 32 of them, would cost more
// than they do: it is read only when the wall clock since its last read
// could have spent the budget (StepMonitors). A run of 1e7 hold intervals
// (1 kHz for 1e4 s, the most samples a run may have; about 4 s) must stop
// at the budget, not at its end.
TEST(RigidHold, CpuBudgetEndsAnExactHoldRun) {
  const RunRecord r = simulate(lap({{"controller.rate", "1000"},
                                    {"sim.t_end", "10000"},
                                    {"sim.output_dt", "1"},
                                    {"sim.max_steps", "1000000000"},
                                    {"sim.max_cpu_seconds", "0.3"}}));
  ASSERT_EQ(r.outcome, Outcome::kTimeLimit) << r.message;
  EXPECT_GE(r.cpu_seconds, 0.3);
  EXPECT_LT(r.cpu_seconds, 1.5);
  EXPECT_GT(r.t_reached, 1.0);  // it ran (about 800 s in a release build)
  EXPECT_LT(r.t_reached, 1e4);
}

// The key's two words, and nothing else: refused with the allowed values.
TEST(RigidHold, KeyTakesExactOrIntegrate) {
  Scenario sc;
  apply_key(sc, "sim.rigid_hold", "integrate", "test");
  EXPECT_EQ(sc.sim.rigid_hold, RigidHold::kIntegrate);
  apply_key(sc, "sim.rigid_hold", "exact", "test");
  EXPECT_EQ(sc.sim.rigid_hold, RigidHold::kExact);
  try {
    apply_key(sc, "sim.rigid_hold", "rk4", "test");
    FAIL() << "rk4 accepted";
  } catch (const std::exception& ex) {
    const std::string m = ex.what();
    EXPECT_NE(m.find("sim.rigid_hold"), std::string::npos) << m;
    EXPECT_NE(m.find("exact, integrate"), std::string::npos) << m;
  }
}

namespace {
// Two runs of study `text` computed as `computed` says, written as a
// results file with the version attribute `version`, then replayed by
// study_from_results: the replayed study, the stored rows and the rows
// computed again from it.
struct ReplayedFile {
  Study replayed;
  std::vector<unsigned char> stored, again;
  RowSchema schema = RowSchema::standard();
  const unsigned char* stored_row(long i) const { return stored.data() + i * schema.row_size(); }
  const unsigned char* again_row(long i) const { return again.data() + i * schema.row_size(); }
  /// Whether run i replays bit for bit in every field but the timings.
  bool same(long i) const {
    bool s = true;
    for (const RowField& fd : schema.fields())
      if (!RowSchema::is_timing(fd.name))
        s = s && std::memcmp(stored_row(i) + fd.offset, again_row(i) + fd.offset, fd.size) == 0;
    return s;
  }
};
ReplayedFile write_and_replay(const std::string& text, const Study& computed,
                              const std::string& version, const std::string& name) {
  const RowSchema schema = RowSchema::standard();
  const std::size_t rs = schema.row_size();
  ReplayedFile out{computed, std::vector<unsigned char>(2 * rs),
                   std::vector<unsigned char>(2 * rs)};
  for (long i = 0; i < 2; ++i) compute_row(computed, i, schema, out.stored.data() + i * rs);
  const std::string path = testing::TempDir() + "/" + name + "_" + version + ".h5";
  ResultsMeta meta;
  meta.study_text = text;
  meta.seed = computed.seed;
  meta.runs_planned = 2;
  meta.complete = true;
  meta.version = version;
  {
    ResultsWriter w(path, meta, schema, true);
    w.append(out.stored.data(), 2);
    w.commit();
  }
  const ResultsReader r(path);
  EXPECT_EQ(r.meta().version, version);
  out.replayed = study_from_results(r, path);
  for (long i = 0; i < 2; ++i) compute_row(out.replayed, i, schema, out.again.data() + i * rs);
  return out;
}
}  // namespace

// A results file written before 0.8 holds sampled rigid runs computed by
// integration (its study text has no sim.rigid_hold): study_from_results
// replays it with `integrate`, so its rows reproduce bit for bit (but for
// cpu_seconds); a 0.8 file with the same text is replayed with the flow,
// whose rows differ (one step per sample). The file is written here with
// the version attribute of each.
TEST(RigidHold, FilesBefore08ReplayWithIntegration) {
  const std::string text =
      "[study]\nruns = 2\n[controller]\nrate = 50\nv_star = uniform(0.05, 0.1)\n"
      "[contact]\neps = 0\n[sim]\nt_end = 6\n";
  StudyFile integ = parse_study_text(text, "<test>");
  integ.set("sim.rigid_hold", "integrate", "<test>");
  // Both versions are before 0.11, so both replay with RODAS4P too, and
  // before 0.12, so with the algebraic rows in the error test.
  integ.set("sim.integrator", "rosenbrock", "<test>");
  integ.set("sim.error_test", "all", "<test>");
  const Study computed = make_study(integ);
  const RowSchema schema = RowSchema::standard();
  for (const char* version : {"0.7.0", "0.8.0"}) {
    const ReplayedFile f = write_and_replay(text, computed, version, "rigid_hold");
    const bool before = std::string(version) == "0.7.0";
    for (long i = 0; i < 2; ++i) {
      const unsigned char *stored = f.stored_row(i), *again = f.again_row(i);
      EXPECT_EQ(f.same(i), before) << version << " run " << i;
      EXPECT_EQ(schema.number(again, schema.find("steps")),
                before ? schema.number(stored, schema.find("steps"))
                       : schema.number(again, schema.find("time_events")))
          << version;
    }
  }
}

// A results file written before 0.11 holds runs computed by RODAS4P, then
// the default integrator (its study text has no sim.integrator):
// study_from_results replays it with `rosenbrock`, so its rows reproduce
// bit for bit (but for cpu_seconds); a 0.11 file with the same text is
// replayed with Rodas5P, the default since, whose rows differ (fewer
// steps, and the row's sim.integrator says rodas5p).
TEST(Replay, FilesBefore011ReplayWithRodas4p) {
  const std::string text =
      "[study]\nruns = 2\n[controller]\nv_star = uniform(0.05, 0.1)\n"
      "[contact]\neps = 1e-4\n[initial]\nd0 = 0.2\n[sim]\nt_end = 30\n";
  StudyFile named = parse_study_text(text, "<test>");
  named.set("sim.integrator", "rosenbrock", "<test>");
  named.set("sim.error_test", "all", "<test>");  // both versions are before 0.12
  const Study computed = make_study(named);
  const RowSchema schema = RowSchema::standard();
  for (const char* version : {"0.10.0", "0.11.0"}) {
    const ReplayedFile f = write_and_replay(text, computed, version, "integrator");
    const bool before = std::string(version) == "0.10.0";
    EXPECT_EQ(f.replayed.base.sim.integrator,
              before ? Integrator::kRosenbrock : Integrator::kRodas5p)
        << version;
    for (long i = 0; i < 2; ++i) {
      const unsigned char *stored = f.stored_row(i), *again = f.again_row(i);
      EXPECT_EQ(f.same(i), before) << version << " run " << i;
      EXPECT_EQ(schema.text(again, schema.find("sim.integrator")),
                before ? "rosenbrock" : "rodas5p")
          << version << " run " << i;
      if (!before) {
        EXPECT_LT(schema.number(again, schema.find("steps")),
                  schema.number(stored, schema.find("steps")))
            << version << " run " << i;
      }
    }
  }
}

// A results file written before 0.12 holds ε = 0 runs whose error test
// covered the algebraic slip rows (its study text has no sim.error_test):
// study_from_results replays it with `all`, so its rows reproduce bit for
// bit (but for cpu_seconds); a 0.12 file with the same text is replayed
// with `auto`, which leaves the rows out for Rodas5P: other, fewer steps,
// and the row's sim.error_test says auto.
TEST(Replay, FilesBefore012ReplayWithTheAlgebraicRowsTested) {
  const std::string text =
      "[study]\nruns = 2\n[controller]\nv_star = uniform(0.05, 0.1)\n"
      "[contact]\neps = 0\n[initial]\nd0 = 0.2\n[path]\nkind = rhombus\nfillet = 0.25\n"
      "[sim]\nt_end = 40\n";
  StudyFile named = parse_study_text(text, "<test>");
  named.set("sim.error_test", "all", "<test>");
  const Study computed = make_study(named);
  const RowSchema schema = RowSchema::standard();
  for (const char* version : {"0.11.1", "0.12.0"}) {
    const ReplayedFile f = write_and_replay(text, computed, version, "error_test");
    const bool before = std::string(version) == "0.11.1";
    EXPECT_EQ(f.replayed.base.sim.error_test, before ? ErrorTest::kAll : ErrorTest::kAuto)
        << version;
    for (long i = 0; i < 2; ++i) {
      const unsigned char *stored = f.stored_row(i), *again = f.again_row(i);
      EXPECT_EQ(f.same(i), before) << version << " run " << i;
      EXPECT_EQ(schema.text(again, schema.find("sim.error_test")), before ? "all" : "auto")
          << version << " run " << i;
      if (!before) {
        EXPECT_LT(schema.number(again, schema.find("steps")),
                  schema.number(stored, schema.find("steps")))
            << version << " run " << i;
      }
    }
  }
}
