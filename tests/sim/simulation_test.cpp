// Whole-chain tests of the closed-loop simulation: conformance with the
// independent implementation's runs, the structural findings of docs/MODEL.md
// sections 5–6, the two integrators against each other, Tikhonov's O(ε),
// and energy dissipation of the plant.
#include "slipbench/sim/simulation.hpp"

#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <map>

#include "../../benchmarks/lap_scenario.hpp"
#include "../test_util.hpp"
#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/rosenbrock.hpp"

using namespace slipbench;

namespace {

int col(const char* name) {
  return test::traj_col(name);
}

Scenario base_scenario(const std::string& kind) {
  Scenario sc;
  apply_key(sc, "path.kind", kind);
  apply_key(sc, "path.radius", "2.5");
  apply_key(sc, "path.fillet", "0.5");
  apply_key(sc, "path.waypoints", "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6");
  apply_key(sc, "controller.v_star", "0.05");
  apply_key(sc, "controller.R", kind == "rhombus" ? "0.45" : "0.5");
  apply_key(sc, "controller.xi", "0.002");
  apply_key(sc, "initial.d0", "-0.1");
  apply_key(sc, "initial.alpha0", "0.1");
  finalize_scenario(sc);
  return sc;
}

}  // namespace

// Conformance: the three runs of trajectories.json (README: agreement in pose
// to well under 1e-4 m at a tight tolerance).
TEST(Simulation, ReproducesReferenceTrajectories) {
  const auto root = test::load_json("trajectories.json");
  for (const auto& kv : root) {
    Scenario sc = test::scenario_from_keys(kv.second.get_child("keys"));
    sc.sim.output_dt = kv.second.get<double>("output_dt");
    sc.sim.rtol = 1e-9;
    sc.sim.atol = 1e-11;
    Trajectory tr;
    const RunRecord r = simulate(sc, &tr);
    const auto ref = test::read_reference(kv.first + ".h5");
    ASSERT_EQ(tr.rows.size(), ref.at("t").size()) << kv.first;
    double pose = 0;
    for (size_t i = 0; i < tr.rows.size(); ++i) {
      EXPECT_DOUBLE_EQ(tr.rows[i][0], ref.at("t")[i]);
      pose = std::max({pose, std::abs(tr.rows[i][col("x1")] - ref.at("x1")[i]),
                       std::abs(tr.rows[i][col("x2")] - ref.at("x2")[i])});
    }
    EXPECT_LT(pose, 1e-4) << kv.first;
    const auto& s = kv.second.get_child("summary");
    EXPECT_EQ(outcome_name(r.outcome), s.get<std::string>("outcome")) << kv.first;
    EXPECT_NEAR(r.r_star, s.get<double>("r_star"), 1e-12);
    // The rigid runs agree to ~1e-9; the soft spline to ~1e-4 relative (the
    // reference leaks half of the t = 0 jump of ω_c into ω: see the note in
    // docs/MODEL.md 10.2).
    const double rel = sc.contact.eps == 0 ? 1e-6 : 2e-3;
    for (const char* key : {"e_ult", "bound_ratio", "envelope_ratio", "d_max"}) {
      const double got = key == std::string("e_ult")            ? r.e_ult
                         : key == std::string("bound_ratio")    ? r.bound_ratio
                         : key == std::string("envelope_ratio") ? r.envelope_ratio
                                                                : r.d_max;
      EXPECT_NEAR(got, s.get<double>(key), rel * std::abs(s.get<double>(key)))
          << kv.first << " " << key;
    }
    EXPECT_NEAR(r.slip_lat_max, s.get<double>("slip_lat_max"),
                2e-3 * s.get<double>("slip_lat_max") + 1e-15);
  }
}

// docs/MODEL.md 6: rigid plant, k_v = 0, v(0) = v_c(q(0)) on a circle (v_c
// continuous): the closed loop is the kinematic loop, so v = v_c exactly and
// Lemma 1's envelope holds.
TEST(Simulation, RigidCircleWithoutFeedbackIsTheKinematicLoop) {
  for (double d0 : {-0.2, 0.3}) {
    Scenario sc = base_scenario("circle");
    sc.controller.kv = 0;
    sc.contact.eps = 0;
    sc.initial.d0 = d0;
    sc.sim.t_end = 150;
    sc.sim.rtol = 1e-10;
    sc.sim.atol = 1e-12;
    Trajectory tr;
    const RunRecord r = simulate(sc, &tr);
    ASSERT_EQ(r.outcome, Outcome::kOk);
    double dv = 0, dw = 0;
    for (const auto& row : tr.rows) {
      dv = std::max(dv, std::abs(row[col("vn")] - row[col("vn_c")]));
      dw = std::max(dw, std::abs(row[col("omega")] - row[col("omega_c")]));
    }
    EXPECT_LT(dv, 1e-9);
    EXPECT_LT(dw, 1e-9);
    EXPECT_LE(r.envelope_ratio, 1.0 + 1e-6);
    EXPECT_LT(r.bound_ratio, 1.0);
  }
}

// docs/MODEL.md 6 finding: on a filleted rhombus k_v = 0 leaves a permanent
// velocity error after the first tangent point (κ jumps, so v_c jumps and
// nothing corrects v − v_c); k_v = 1 removes it.
TEST(Simulation, VelocityFeedbackRemovesTheTangentPointError) {
  Scenario sc = base_scenario("rhombus");
  sc.contact.eps = 0;
  sc.controller.v_star = 0.04;
  sc.initial.d0 = 0.05;
  sc.initial.alpha0 = 0;
  sc.sim.t_end = 200;
  sc.sim.rtol = 1e-10;
  sc.sim.atol = 1e-12;
  const Path path = Path::rhombus(6.28, 6.28, 0.5);
  const double s_tangent = path.pieces()[1].s0;  // start of the first fillet
  double err_kv0 = 0, err_kv1_end = 0;
  Outcome out_kv0 = Outcome::kOk, out_kv1 = Outcome::kOk;
  for (double kv : {0.0, 1.0}) {
    sc.controller.kv = kv;
    Trajectory tr;
    const RunRecord r = simulate(sc, &tr);
    double before = 0, after_min = 1e9;
    for (const auto& row : tr.rows) {
      const double e = std::abs(row[col("omega")] - row[col("omega_c")]);
      if (row[col("s")] < s_tangent - 0.05) before = std::max(before, e);
      if (row[col("s")] > s_tangent + 0.2) after_min = std::min(after_min, e);
    }
    if (kv == 0) {
      EXPECT_LT(before, 1e-9);  // exact tracking of v_c before the first jump
      err_kv0 = after_min;      // never returns to zero afterwards
      out_kv0 = r.outcome;
    } else {
      err_kv1_end = std::abs(tr.rows.back()[col("omega")] - tr.rows.back()[col("omega_c")]);
      out_kv1 = r.outcome;
    }
  }
  EXPECT_GT(err_kv0, 1e-3);
  EXPECT_NE(out_kv0, Outcome::kOk);
  EXPECT_EQ(out_kv1, Outcome::kOk);
  EXPECT_LT(err_kv1_end, 1e-4);
}

namespace {

// Runs `sc` with `integ` and with IDA, in that order: both must end ok on
// the same output grid, their poses agree to `tol` (m) at every sampled time
// and they switch branches as often. `what` names the case in messages.
// Returns `integ`'s record in `out` (for the caller's own checks). Fatal
// failures return early: call it inside ASSERT_NO_FATAL_FAILURE.
void expect_agrees_with_ida(Scenario sc, Integrator integ, double tol, const std::string& what,
                            RunRecord& out) {
  Trajectory a, b;
  sc.sim.integrator = integ;
  const RunRecord ra = simulate(sc, &a);
  sc.sim.integrator = Integrator::kSundials;
  const RunRecord rb = simulate(sc, &b);
  ASSERT_EQ(ra.outcome, Outcome::kOk) << what << ": " << ra.message;
  ASSERT_EQ(rb.outcome, Outcome::kOk) << what;
  ASSERT_EQ(a.rows.size(), b.rows.size()) << what;
  double pose = 0;
  for (size_t i = 0; i < a.rows.size(); ++i)
    pose = std::max(
        {pose, std::abs(a.rows[i][1] - b.rows[i][1]), std::abs(a.rows[i][2] - b.rows[i][2])});
  EXPECT_LT(pose, tol) << what;
  EXPECT_EQ(ra.branch_switches, rb.branch_switches) << what;
  out = ra;
}

}  // namespace

// The two integrators agree (pose to 1e-6 m at the sampled times).
TEST(Simulation, RosenbrockAndIdaAgree) {
  // Under ASan (memory and undefined behaviour, not numerics) one ε per path
  // covers the same code at a third of the cost (this was CI's longest
  // sanitizer test); the release build checks all nine pairs.
#if defined(__SANITIZE_ADDRESS__)
  constexpr bool kAllPairs = false;
#else
  constexpr bool kAllPairs = true;
#endif
  int case_no = 0;
  for (const char* kind : {"circle", "rhombus", "spline"}) {
    for (double eps : {0.0, 1e-6, 1e-3}) {
      if (case_no++ % 4 != 0 && !kAllPairs) continue;  // the diagonal: 0, 4, 8
      Scenario sc = base_scenario(kind);
      sc.contact.eps = eps;
      sc.sim.t_end = 80;
      sc.sim.output_dt = 0.5;
      sc.sim.rtol = 1e-10;
      sc.sim.atol = 1e-12;
      RunRecord ra;
      ASSERT_NO_FATAL_FAILURE(
          expect_agrees_with_ida(sc, Integrator::kRosenbrock, 1e-6,
                                 std::string(kind) + " eps=" + testing::PrintToString(eps), ra));
    }
  }
}

// ROS34PW2 (sim.integrator = ros34pw2, the Rosenbrock–W method with its
// Jacobian kept across steps) and Rodas5P (sim.integrator = rodas5p, the
// order-5 tableau in the RODAS4P integrator) against IDA, continuous and at
// 20 Hz sampled control. For ROS34PW2 the rigid case exercises its
// projection onto the slip's constraint (without it the paper's rigid lap
// ended in a step-size underflow at t = 23.6 s), the soft ones the Jacobian
// reuse. The rigid cases run with both error tests (sim.error_test, since
// 0.12): without the projection only `all`, which tests the slip rows, fails
// (the residual of the constraint held the μ rows' error estimate up). At 20 Hz and ε = 0 the hold
// intervals are integrated (sim.rigid_hold = integrate), not taken by the exact flow, so that each
// method's resume is what is checked. rtol 1e-9 and 1e-5 m of pose
// (RosenbrockAndIdaAgree: 1e-10 and 1e-6, for the order-4 method); the
// check fails if a method's order, its interpolant (the output rows,
// events) or ROS34PW2's reuse policy is broken (a stale J at a stiff ε
// gives no convergence).
TEST(Simulation, RosenbrockWAndRodas5PAgreeWithIda) {
  for (Integrator integ : {Integrator::kRos34pw2, Integrator::kRodas5p}) {
    for (double rate : {0.0, 20.0}) {
      // (ε, every row in the error test)
      for (const auto& [eps, all_rows] : std::vector<std::pair<double, bool>>{
               {0.0, false}, {0.0, true}, {1e-6, false}, {1e-3, false}}) {
        Scenario sc = base_scenario("rhombus");
        sc.contact.eps = eps;
        if (all_rows) sc.sim.error_test = ErrorTest::kAll;
        if (rate > 0) sc.controller.rate = rate;
        sc.sim.rigid_hold = RigidHold::kIntegrate;
        sc.sim.t_end = 40;
        sc.sim.output_dt = 0.5;
        sc.sim.rtol = 1e-9;
        sc.sim.atol = 1e-11;
        RunRecord ra;
        ASSERT_NO_FATAL_FAILURE(expect_agrees_with_ida(
            sc, integ, 1e-5,
            std::string(integrator_name(integ)) + " eps=" + testing::PrintToString(eps) +
                " rate=" + testing::PrintToString(rate) + (all_rows ? " error_test=all" : ""),
            ra));
        if (integ == Integrator::kRos34pw2 && eps > 0 && rate == 0) {
          EXPECT_LT(ra.jac_evals, ra.steps) << eps;  // J was kept
        }
      }
    }
  }
}

// The sharp rhombus at ε = 4e-11 (where a stiff solver without event handling
// breaks down at the corner): neither integrator fails. The run itself may
// leave the tube: at the vertex α jumps to −π/2 and the commands saturate
// (docs/MODEL.md 7); that is the model's outcome, not a numerical failure.
TEST(Simulation, SharpRhombusAtTinyEpsDoesNotBreakEitherIntegrator) {
  for (const char* integ : {"rodas5p", "rosenbrock", "sundials"}) {
    for (double kv : {0.0, 1.0}) {
      Scenario sc;
      apply_key(sc, "path.kind", "rhombus");
      apply_key(sc, "contact.eps", "4e-11");
      apply_key(sc, "controller.v_star", "0.0936");
      apply_key(sc, "controller.kv", kv == 0 ? "0" : "1");
      apply_key(sc, "sim.laps", "1");
      apply_key(sc, "sim.integrator", integ);
      finalize_scenario(sc);
      const RunRecord r = simulate(sc);
      // ok, left_tube or chattering (sliding on the corner's switching surface)
      // are outcomes of the model; integrator_failure, step_limit, nonfinite
      // would be numerical failures.
      EXPECT_TRUE(r.outcome == Outcome::kOk || r.outcome == Outcome::kLeftTube ||
                  r.outcome == Outcome::kChattering)
          << integ << " kv=" << kv << ": " << outcome_name(r.outcome) << " " << r.message;
      EXPECT_GE(r.branch_switches, 1) << integ;  // the corner was reached and passed
    }
  }
}

// Regression: at a tight tolerance and tiny ε the slip's boundary layer after
// a branch switch (≈1e-10 s) used to drive the step size to underflow
// (integrator_failure at the first fillet tangent point). Restarting on the
// slow manifold when the layer is shorter than 1 µs fixes it.
TEST(Simulation, TightToleranceTinyEpsSurvivesBranchSwitches) {
  for (double eps : {1e-16, 1e-12}) {
    Scenario sc;
    apply_key(sc, "path.kind", "rhombus");
    apply_key(sc, "path.fillet", "0.25");
    apply_key(sc, "controller.v_star", "0.0936");
    apply_key(sc, "sim.laps", "1");
    apply_key(sc, "sim.rtol", "1e-11");
    apply_key(sc, "sim.atol", "1e-13");
    sc.contact.eps = eps;
    finalize_scenario(sc);
    const RunRecord r = simulate(sc);
    EXPECT_EQ(r.outcome, Outcome::kOk) << "eps=" << eps << " " << r.message;
    EXPECT_EQ(r.branch_switches, 8);
  }
}

// path.w1..w12 (issue "Adaptive studies" 2, "paths must be searchable"): a
// spline whose waypoint offsets are all keys is that spline for every run
// (no stream involved), equal to the explicit spline through the waypoints
// the offsets define; a partly given one keeps its given waypoints.
TEST(SearchableSpline, OffsetKeysFixTheWaypoints) {
  Scenario sc;
  sc.path.kind = PathKind::kSpline;
  sc.path.spline_points = 6;
  sc.path.spline_radius = 3;
  sc.path.spline_jitter = 0.2;
  const double w[6] = {0.5, -1, 0.25, 1, 0, -0.5};
  for (int k = 0; k < 6; ++k) sc.path.w[k] = w[k];
  std::vector<std::pair<double, double>> wp;
  for (int k = 0; k < 6; ++k) {
    const double ang = 2 * M_PI * k / 6, rad = 3 * (1 + 0.2 * w[k]);
    wp.push_back({rad * std::cos(ang), rad * std::sin(ang)});
  }
  const Path ref = Path::spline(wp);
  std::string why;
  for (std::uint64_t seed : {1ULL, 2ULL, 99ULL}) {
    sc.stream_seed = seed;
    const std::optional<Path> p = build_path(sc, why);
    ASSERT_TRUE(p) << why;
    EXPECT_DOUBLE_EQ(p->length(), ref.length());
    for (double s : {0.0, 1.0, 7.5, 13.0}) {
      EXPECT_DOUBLE_EQ(p->at(s).x, ref.at(s).x) << s;
      EXPECT_DOUBLE_EQ(p->at(s).y, ref.at(s).y) << s;
    }
  }
  // Only w1 given: other waypoints from the stream, the first one kept
  // (s = 0 is at the first waypoint, angle 0).
  Scenario part = sc;
  for (int k = 1; k < kSearchableWaypoints; ++k) part.path.w[k] = NAN;
  part.stream_seed = 1;
  const auto a = build_path(part, why);
  part.stream_seed = 2;
  const auto b = build_path(part, why);
  ASSERT_TRUE(a && b) << why;
  EXPECT_NE(a->length(), b->length());
  EXPECT_NEAR(a->at(0).x, 3 * (1 + 0.2 * 0.5), 1e-12);
  EXPECT_NEAR(b->at(0).x, 3 * (1 + 0.2 * 0.5), 1e-12);
  // Fully given and too curved for kappa_max: invalid, not redrawn.
  Scenario tight = sc;
  tight.path.kappa_max = 0.3;
  EXPECT_FALSE(build_path(tight, why));
  EXPECT_NE(why.find("path.w1..w6"), std::string::npos) << why;
}

// sim.error_test (docs/MODEL.md 6a.3). At ε = 0 our methods leave the three
// algebraic slip rows out of the error test by default (`auto`). What must
// hold, each against an independent run: the pose still follows the
// tolerance (a truth with every row tested, at rtol 1e-12), four decades of
// rtol give at least three decades of pose error (tolerance
// proportionality: if μ's untested error fed the pose, the error would stop
// following rtol), the trajectory's μ is the DAE's own μ̄ at each sample
// (to the truth's μ), and the lap is cheaper.
namespace {

// The benchmark lap (benchmarks/lap_scenario.hpp, the work-precision
// sweep's rhombus) at ε = 0, with atol = 1e-3·rtol as the sweep's.
Scenario rigid_lap(const std::string& error_test, double rtol) {
  Scenario sc = bench::lap_keys("rhombus", "rodas5p", 0.0, rtol, 1e-3 * rtol);
  apply_key(sc, "sim.error_test", error_test);
  finalize_scenario(sc);
  return sc;
}

double final_pose_gap(const Trajectory& a, const Trajectory& b) {
  const auto &ra = a.rows.back(), &rb = b.rows.back();
  return std::hypot(ra[col("x1")] - rb[col("x1")], ra[col("x2")] - rb[col("x2")]);
}

}  // namespace

TEST(ErrorTest, AlgebraicRowsOutKeepThePoseToTheToleranceAndMuToTheTruth) {
  Trajectory truth;
  ASSERT_EQ(simulate(rigid_lap("all", 1e-12), &truth).outcome, Outcome::kOk);
  std::map<double, double> err;
  for (double rtol : {1e-5, 1e-7, 1e-9}) {
    SCOPED_TRACE(rtol);
    Trajectory tr;
    const RunRecord r = simulate(rigid_lap("auto", rtol), &tr);
    ASSERT_EQ(r.outcome, Outcome::kOk) << r.message;
    ASSERT_EQ(tr.rows.size(), truth.rows.size());
    err[rtol] = final_pose_gap(tr, truth);
    // The tolerance's meaning: a pose of metres to rtol (the lap's final
    // pose error is 0.1–0.13 rtol·m here).
    EXPECT_LT(err[rtol], rtol * 1.0);
    // μ at every sample: μ̄ at the sample's state, so as accurate as the
    // state; the integrated μ, untested, is about 1e-3 relative off at
    // rtol 1e-6 on this lap.
    double mu_gap = 0, mu_scale = 0;
    for (std::size_t i = 0; i < tr.rows.size(); ++i)
      for (const char* c : {"mu1", "mu2", "mu3"}) {
        mu_gap = std::max(mu_gap, std::abs(tr.rows[i][col(c)] - truth.rows[i][col(c)]));
        mu_scale = std::max(mu_scale, std::abs(truth.rows[i][col(c)]));
      }
    EXPECT_LT(mu_gap, 100 * rtol * mu_scale);
  }
  EXPECT_LT(err[1e-9], 1e-3 * err[1e-5]);
  // And the point of it: fewer steps than with every row tested.
  const RunRecord all = simulate(rigid_lap("all", 1e-6));
  const RunRecord aut = simulate(rigid_lap("auto", 1e-6));
  EXPECT_LT(aut.steps, all.steps / 2) << aut.steps << " against " << all.steps;
}

// `auto` is IDA's own default (every row tested) for sim.integrator =
// sundials, the cross-check: bit for bit `all`; `differential` sets
// IDASetSuppressAlg, which takes other steps. ε > 0 has no algebraic row:
// every setting is the same run.
TEST(ErrorTest, AutoKeepsIdaAsItWasAndNothingChangesForEpsAboveZero) {
  auto run = [](const std::string& integ, const std::string& test, const std::string& eps) {
    Scenario sc = rigid_lap(test, 1e-6);
    apply_key(sc, "sim.integrator", integ);
    apply_key(sc, "contact.eps", eps);
    apply_key(sc, "sim.laps", "0");
    apply_key(sc, "sim.t_end", "40");
    finalize_scenario(sc);
    Trajectory tr;
    const RunRecord r = simulate(sc, &tr);
    EXPECT_EQ(r.outcome, Outcome::kOk) << integ << " " << test << " " << eps;
    return std::make_pair(r.steps, tr.rows);
  };
  EXPECT_EQ(run("sundials", "auto", "0"), run("sundials", "all", "0"));
  EXPECT_NE(run("sundials", "differential", "0").first, run("sundials", "all", "0").first);
  EXPECT_EQ(run("rodas5p", "auto", "0"), run("rodas5p", "differential", "0"));
  EXPECT_NE(run("rodas5p", "auto", "0").first, run("rodas5p", "all", "0").first);
  for (const char* integ : {"rodas5p", "ros34pw2", "sundials"})
    EXPECT_EQ(run(integ, "differential", "1e-4"), run(integ, "all", "1e-4")) << integ;
}

// The μ rows' estimate made a high-gain run a runaway: controller.k3 = 1e6
// on a circle with the finite-difference Jacobian took 1.2e6 steps (0.7e6
// rejected; 7.7 s, 8.6 s on an earlier day) with every row tested (tests/run/hardening2_test.cpp,
// Runaway.*, keeps that case with sim.error_test = all); without the
// algebraic rows it is an ordinary run (181 steps).
TEST(ErrorTest, TheHighGainRunawayIsAnOrdinaryRun) {
  Scenario sc;
  for (const auto& [k, v] :
       std::vector<std::pair<std::string, std::string>>{{"controller.v_star", "0.05"},
                                                        {"controller.R", "2"},
                                                        {"controller.k3", "1e6"},
                                                        {"path.kind", "circle"},
                                                        {"path.radius", "2.5"},
                                                        {"initial.d0", "0.05"},
                                                        {"initial.alpha0", "0.1"},
                                                        {"sim.t_end", "120"},
                                                        {"sim.jacobian", "fd"},
                                                        {"sim.max_steps", "100000"}})
    apply_key(sc, k, v);
  finalize_scenario(sc);
  const RunRecord r = simulate(sc);
  EXPECT_EQ(r.outcome, Outcome::kOk) << r.message;
  EXPECT_LT(r.steps, 2000);
}
