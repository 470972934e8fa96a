// Numerical faults (issue 6, point 5): a run that leaves the tube, saturates
// for good, diverges, hits the step limit or goes non-finite ends quickly
// with that outcome and a sensible record, with both integrators. Each fault
// is provoked from study keys, except non-finiteness, which no legal
// parameter set produces mid-run: it is injected with the RhsFault seam
// (closed_loop.hpp), a plant whose right-hand side is NaN or ±∞ beyond
// x1 = 1 m.
#include <gtest/gtest.h>

#include <cmath>
#include <initializer_list>
#include <iterator>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "slipbench/sim/simulation.hpp"

using namespace slipbench;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
// Every integrator by name (scenario.hpp's kIntegrators): a new one is
// fault-tested without a line here.
const std::vector<const char*> kIntegratorNames = [] {
  std::vector<const char*> v;
  for (Integrator k : kIntegrators) v.push_back(integrator_name(k));
  return v;
}();

// Work (accepted + rejected steps) below which a run counts as ending
// quickly. Every case here needs well under 5000; an integrator creeping
// toward a singularity or a non-finite region burns all of sim.max_steps
// (2e6 by default) instead.
constexpr long kWorkBound = 20000;

using Keys = std::initializer_list<std::pair<const char*, const char*>>;

Scenario make(Keys keys, const char* integrator) {
  Scenario sc;
  for (const auto& [k, v] : keys) apply_key(sc, k, v, "fault_test");
  apply_key(sc, "sim.integrator", integrator, "fault_test");
  finalize_scenario(sc, "fault_test");
  return sc;
}

// The record of a run that stopped before t_end: metrics over the grid
// points it reached (t = 0 always), the ultimate-window metrics NaN exactly
// when it stopped before the window, and little work.
void expect_failed_record(const RunRecord& r, const Scenario& sc) {
  EXPECT_NE(r.outcome, Outcome::kOk);
  EXPECT_GE(r.t_reached, 0.0);
  EXPECT_LT(r.t_reached, r.t_end);
  EXPECT_GT(r.r_star, 0.0);
  EXPECT_TRUE(std::isfinite(r.d_max));
  EXPECT_TRUE(std::isfinite(r.u_max));
  EXPECT_GE(r.sat_fraction, 0.0);
  EXPECT_LE(r.sat_fraction, 1.0);
  EXPECT_LE(r.steps + r.rejected_steps, kWorkBound);
  const double t_ult = sc.sim.ult_fraction * r.t_end, dt = sc.sim.output_dt;
  if (r.t_reached < t_ult - dt) {
    EXPECT_TRUE(std::isnan(r.e_ult));
    EXPECT_TRUE(std::isnan(r.bound_ratio));
    EXPECT_TRUE(std::isnan(r.d_ult));
    EXPECT_TRUE(std::isnan(r.speed_err_ult));
  } else if (r.t_reached > t_ult + dt) {
    EXPECT_TRUE(std::isfinite(r.e_ult));
    EXPECT_TRUE(std::isfinite(r.d_ult));
  }
}

// Non-finite plant: f(y) replaced beyond x1 = 1 m, which the robot reaches
// at t = 20 s on the line at v* = 0.05 m/s (no error, so it drives straight
// along x1 at exactly v*).
constexpr double kFaultX1 = 1.0, kFaultVstar = 0.05, kFaultT = kFaultX1 / kFaultVstar;
const Keys kLineKeys = {{"path.kind", "line"}, {"controller.v_star", "0.05"}, {"sim.t_end", "60"}};

RhsFault fault_beyond_x1(void (*corrupt)(State&)) {
  return [corrupt](const State& y, State& f) {
    if (y[kX1] > kFaultX1) corrupt(f);
  };
}

}  // namespace

// A start outside the tube (|d0| = 0.6 m beyond sim.d_limit = 0.5 m) is
// left_tube at the first accepted step; d_max is the starting offset (the
// law then steers toward the line).
TEST(Fault, StartOutsideTheTubeIsLeftTubeAtTheFirstStep) {
  for (const char* integ : kIntegratorNames) {
    SCOPED_TRACE(integ);
    const Scenario sc = make(
        {{"path.kind", "line"}, {"initial.d0", "0.6"}, {"sim.d_limit", "0.5"}, {"sim.t_end", "60"}},
        integ);
    const RunRecord r = simulate(sc);
    EXPECT_EQ(r.outcome, Outcome::kLeftTube) << outcome_name(r.outcome) << " " << r.message;
    expect_failed_record(r, sc);
    EXPECT_EQ(r.steps, 1);
    EXPECT_GT(r.t_reached, 0.0);
    EXPECT_NEAR(r.d_max, 0.6, 1e-12);
  }
}

// docs/MODEL.md 7: the sharp paper rhombus with k_v = 0 tracks the side exactly,
// then at the vertex α jumps, v_c saturates, nothing corrects v − v_c and the
// robot drives off until |d| ≥ sim.d_limit = 5 m.
TEST(Fault, SharpCornerWithoutVelocityFeedbackLeavesTheTube) {
  for (const char* integ : kIntegratorNames) {
    SCOPED_TRACE(integ);
    const Scenario sc = make({{"path.kind", "rhombus"},
                              {"controller.kv", "0"},
                              {"controller.v_star", "0.0936"},
                              {"sim.laps", "1"}},
                             integ);
    const RunRecord r = simulate(sc);
    EXPECT_EQ(r.outcome, Outcome::kLeftTube) << outcome_name(r.outcome) << " " << r.message;
    expect_failed_record(r, sc);
    // Not before the first vertex, an eighth of the lap from s = 0 (ṡ = v*
    // exactly while tracking).
    EXPECT_GT(r.t_reached, r.path_length / 8 / sc.controller.v_star);
    EXPECT_GE(r.branch_switches, 1);
    EXPECT_GT(r.sat_fraction, 0.0);
    EXPECT_GT(r.d_max, 1.0);  // metres off, not a tracking error
  }
}

// Saturation that can never be left, ω: with |ω_c| ≤ 1e-6 rad/s the robot
// cannot turn (≤ 6e-4 rad in 600 s), so on the circle (radius 3) it drives
// along the tangent at P(0), and the raw command (≈ v*κ = 0.017 rad/s and
// growing) is clamped at every grid point. It must end left_tube, at
// |d| = sqrt(3² + l²) − 3 ≥ 5, l = sqrt(55) m of travel, at a speed vn = vn_c
// (rigid, v(0) = v_c(0)) in [v*, 5v*] (c ≥ 1 outside the circle, saturation),
// plus at most one step h_max = 0.25 m / v* past the crossing.
TEST(Fault, OmegaSaturatedForeverLeavesTheTube) {
  for (const char* integ : kIntegratorNames) {
    SCOPED_TRACE(integ);
    const Scenario sc = make({{"path.kind", "circle"},
                              {"controller.v_star", "0.05"},
                              {"controller.omega_max", "1e-6"},
                              {"sim.t_end", "600"}},
                             integ);
    const RunRecord r = simulate(sc);
    EXPECT_EQ(r.outcome, Outcome::kLeftTube) << outcome_name(r.outcome) << " " << r.message;
    expect_failed_record(r, sc);
    EXPECT_EQ(r.sat_fraction, 1.0);
    const double l = std::sqrt(55.0), vs = 0.05;
    EXPECT_GT(r.t_reached, l / (5 * vs));
    EXPECT_LT(r.t_reached, l / vs + 0.25 / vs);
    EXPECT_EQ(r.branch_switches, 0);  // a circle is one branch
  }
}

// The tube exit is located on the dense output, not taken at the end of the
// step that crossed it: the same drive along the tangent (ω clamped to
// 1e-6) leaves |d| = 5 m after l = sqrt(55) m of travel, at one time
// whatever the integrator or tolerance, and no grid point beyond the exit
// is sampled (d_max ≤ d_limit; ≥ d_limit − 5v*·output_dt, the most one grid
// interval can travel). Before it was located, the last step (h up to
// 0.25 m / v* = 5 s) overshot the exit and the integrators disagreed by it.
TEST(Fault, TubeExitIsLocatedWhateverTheSteps) {
  std::vector<double> t_exit;
  for (const char* integ : kIntegratorNames)
    for (const char* rtol : {"1e-6", "1e-9"}) {
      SCOPED_TRACE(std::string(integ) + " rtol " + rtol);
      const Scenario sc = make({{"path.kind", "circle"},
                                {"controller.v_star", "0.05"},
                                {"controller.omega_max", "1e-6"},
                                {"sim.rtol", rtol},
                                {"sim.t_end", "600"}},
                               integ);
      const RunRecord r = simulate(sc);
      ASSERT_EQ(r.outcome, Outcome::kLeftTube) << outcome_name(r.outcome) << " " << r.message;
      EXPECT_LE(r.d_max, sc.sim.d_limit + 1e-9);
      EXPECT_GE(r.d_max, sc.sim.d_limit - 5 * 0.05 * sc.sim.output_dt);
      t_exit.push_back(r.t_reached);
    }
  for (double t : t_exit) EXPECT_NEAR(t, t_exit[1], 1e-5 * t_exit[1]);
}

// Saturation that can never be left, vn: vn_max = 0.01 < v* c / cos α
// (≥ 0.048 here) at every point, so the robot tracks the circle at vn =
// vn_max exactly (d/dt v_c = 0 while clamped and v(0) = v_c(0)). That is
// still tracking: a user expects ok, with sat_fraction = 1 saying the law
// never ran unclamped and speed_err_ult = v* − vn_max.
TEST(Fault, SpeedSaturatedForeverIsOkWithFullSaturation) {
  for (const char* integ : kIntegratorNames) {
    SCOPED_TRACE(integ);
    const Scenario sc = make({{"path.kind", "circle"},
                              {"controller.v_star", "0.05"},
                              {"controller.vn_max", "0.01"},
                              {"sim.t_end", "200"}},
                             integ);
    const RunRecord r = simulate(sc);
    EXPECT_EQ(r.outcome, Outcome::kOk) << outcome_name(r.outcome) << " " << r.message;
    EXPECT_EQ(r.t_reached, r.t_end);
    EXPECT_EQ(r.sat_fraction, 1.0);
    EXPECT_NEAR(r.speed_err_ult, 0.05 - 0.01, 1e-9);
    EXPECT_LT(r.d_max, 1.0);  // it stays near the path
    EXPECT_TRUE(std::isfinite(r.bound_ratio));
    EXPECT_LE(r.steps + r.rejected_steps, kWorkBound);
  }
}

// sim.max_steps bounds the work: Rosenbrock counts attempts (accepted +
// rejected), IDA accepted steps (one per call). t_reached ≤ 5 h_max = 25 s is
// before the ultimate window (300 s).
TEST(Fault, StepLimit) {
  for (const char* integ : kIntegratorNames) {
    SCOPED_TRACE(integ);
    const Scenario sc = make({{"path.kind", "circle"},
                              {"controller.v_star", "0.05"},
                              {"sim.max_steps", "5"},
                              {"sim.t_end", "600"}},
                             integ);
    const RunRecord r = simulate(sc);
    EXPECT_EQ(r.outcome, Outcome::kStepLimit) << outcome_name(r.outcome) << " " << r.message;
    EXPECT_EQ(r.message, "sim.max_steps reached");
    expect_failed_record(r, sc);
    if (std::string(integ) == "rosenbrock") {
      EXPECT_EQ(r.steps + r.rejected_steps, 5);
    } else {
      EXPECT_EQ(r.steps, 5);
    }
    EXPECT_GT(r.t_reached, 0.0);
    EXPECT_LE(r.t_reached, 5 * 0.25 / 0.05);
  }
}

// Soft contact (ε = 1e-2) at the sharp vertex: the slip takes off and vn
// passes 10·vn_limit within milliseconds of the vertex (both integrators
// agree; the default study has 15 such runs). The robot is still on the path
// (d_max = d0 = 0.05 m at t = 0) when it diverges.
TEST(Fault, SoftContactAtASharpVertexDiverges) {
  for (const char* integ : kIntegratorNames) {
    SCOPED_TRACE(integ);
    const Scenario sc = make({{"path.kind", "rhombus"},
                              {"contact.eps", "1e-2"},
                              {"controller.v_star", "0.09"},
                              {"initial.d0", "0.05"},
                              {"sim.laps", "1"}},
                             integ);
    const RunRecord r = simulate(sc);
    EXPECT_EQ(r.outcome, Outcome::kDiverged) << outcome_name(r.outcome) << " " << r.message;
    expect_failed_record(r, sc);
    const double t_vertex = r.path_length / 8 / sc.controller.v_star;
    EXPECT_NEAR(r.t_reached, t_vertex, 0.02 * t_vertex);
    EXPECT_GE(r.branch_switches, 1);
    EXPECT_NEAR(r.d_max, 0.05, 1e-9);
  }
}

// A plant that goes non-finite at t = 20 s: the integrator shrinks its step
// toward the blow-up, then gives up; the run is nonfinite (not
// singular_command: the NaN commands at the non-finite trial states are not
// a singularity of the law), with the metrics of the 20 s before it.
TEST(Fault, NonFinitePlantIsNonFinite) {
  void (*const corruptions[])(State&) = {
      [](State& f) { f.setConstant(kNaN); }, [](State& f) { f.setConstant(kInf); },
      [](State& f) { f[kMu1] = kNaN; },  // the slip rows only (algebraic at ε = 0)
  };
  for (const char* integ : kIntegratorNames) {
    for (size_t c = 0; c < std::size(corruptions); ++c) {
      SCOPED_TRACE(std::string(integ) + " corruption " + std::to_string(c));
      const Scenario sc = make(kLineKeys, integ);
      const RunRecord r = simulate(sc, nullptr, fault_beyond_x1(corruptions[c]));
      EXPECT_EQ(r.outcome, Outcome::kNonFinite) << outcome_name(r.outcome) << " " << r.message;
      EXPECT_EQ(r.message, "non-finite solution at minimal step");
      expect_failed_record(r, sc);
      EXPECT_GT(r.t_reached, kFaultT - 0.1);  // it crept up to the blow-up
      EXPECT_LE(r.t_reached, kFaultT * (1 + 1e-6));
      EXPECT_NEAR(r.d_max, 0.0, 1e-9);
      EXPECT_EQ(r.sat_fraction, 0.0);  // vn_c = v*, ω_c = 0 on the line
    }
  }
}

// A plant with one infinite rate (vn) beyond x1 = 1 m: a numerical failure
// either way, nonfinite (IDA; Rosenbrock when the last rejected trial was
// non-finite) or integrator_failure (Rosenbrock: with an infinite Jacobian
// entry the trial steps stay finite but inaccurate down to h_min).
TEST(Fault, OneInfiniteRateIsANumericalFailure) {
  for (const char* integ : kIntegratorNames) {
    SCOPED_TRACE(integ);
    const Scenario sc = make(kLineKeys, integ);
    const RunRecord r = simulate(sc, nullptr, fault_beyond_x1([](State& f) { f[kVn] = kInf; }));
    EXPECT_TRUE(r.outcome == Outcome::kNonFinite || r.outcome == Outcome::kIntegratorFailure)
        << outcome_name(r.outcome) << " " << r.message;
    EXPECT_EQ(r.message, r.outcome == Outcome::kNonFinite ? "non-finite solution at minimal step"
                                                          : "step size underflow");
    expect_failed_record(r, sc);
    EXPECT_GT(r.t_reached, kFaultT - 0.1);
    EXPECT_LE(r.t_reached, kFaultT * (1 + 1e-6));
  }
}

// The law's own singularity is still reported as such: heading straight off
// the circle (α0 = −π/2, cos α0 = 6e-17) the commands are singular at once.
// IDA used to creep on at 1e-15 s steps for all of sim.max_steps here.
// Rodas5P is the exception, and not a wrong one: the start is 6e-17 off the
// singularity, the commands there are finite (vn_c clamped, ω_c ≈ 0.016),
// and its first stages step off it (ω ≠ 0 turns α away from −π/2), where
// RODAS4P's and IDA's first steps underflow on the Jacobian's 1e32 entries.
// It then runs the lap to the end. That it gets through is observed, not
// derived (the start is a rounding away from the singularity); what is
// checked is that it then moves well off it and ends ok, not that every
// method must. Since 0.12 (sim.error_test = auto: the algebraic slip rows out
// of our methods' error test, docs/MODEL.md 6a.3) RODAS4P and ROS34PW2 get
// through the same way: their first steps underflowed on the μ rows' error
// estimate. With sim.error_test = all they still stop at once, and that
// case keeps the singular-command check for them.
TEST(Fault, SingularStartIsSingularCommand) {
  std::vector<std::pair<const char*, const char*>> cases;
  for (const char* integ : kIntegratorNames) {
    cases.push_back({integ, "auto"});
    if (std::string(integ) == "rosenbrock" || std::string(integ) == "ros34pw2")
      cases.push_back({integ, "all"});
  }
  for (const auto& [integ, test] : cases) {
    SCOPED_TRACE(std::string(integ) + ", sim.error_test = " + test);
    const Scenario sc = make({{"path.kind", "circle"},
                              {"initial.alpha0", "-1.5707963267948966"},
                              {"sim.error_test", test}},
                             integ);
    if (std::string(integ) != "sundials" && std::string(test) == "auto") {
      Trajectory tr;
      const RunRecord r = simulate(sc, &tr);
      EXPECT_EQ(r.outcome, Outcome::kOk) << r.message;
      ASSERT_GE(tr.rows.size(), 2u);
      // α leaves the singularity: 0.1 s later it is more than 1e-4 rad off it
      // (the yaw rate ω_c ≈ 0.016 rad/s turns it by about 1.6e-3 rad).
      EXPECT_GT(std::abs(std::cos(tr.rows[1][13])), 1e-4);
      continue;
    }
    const RunRecord r = simulate(sc);
    EXPECT_EQ(r.outcome, Outcome::kSingularCommand) << outcome_name(r.outcome) << " " << r.message;
    EXPECT_NE(r.message.find("cos(alpha) -> 0"), std::string::npos) << r.message;
    expect_failed_record(r, sc);
    EXPECT_LT(r.t_reached, 1e-6);
  }
}

// No run hangs or burns the step limit: every case above, and a start just
// short of the singularity (α0 = 1.57, where Rosenbrock gets through and IDA,
// which used to take all 2e6 steps near t = 0.05 s, now stops at cos α → 0),
// ends within kWorkBound step attempts with the default sim.max_steps.
TEST(Fault, EveryFaultEndsQuickly) {
  const Keys cases[] = {
      {{"path.kind", "line"}, {"initial.d0", "0.6"}, {"sim.d_limit", "0.5"}},
      {{"path.kind", "rhombus"},
       {"controller.kv", "0"},
       {"controller.v_star", "0.0936"},
       {"sim.laps", "1"}},
      {{"path.kind", "circle"},
       {"controller.v_star", "0.05"},
       {"controller.omega_max", "1e-6"},
       {"sim.t_end", "600"}},
      {{"path.kind", "circle"},
       {"controller.v_star", "0.05"},
       {"controller.vn_max", "0.01"},
       {"sim.t_end", "200"}},
      {{"path.kind", "rhombus"},
       {"contact.eps", "1e-2"},
       {"controller.v_star", "0.09"},
       {"initial.d0", "0.05"},
       {"sim.laps", "1"}},
      {{"path.kind", "circle"}, {"initial.alpha0", "-1.5707963267948966"}},
      {{"path.kind", "circle"}, {"initial.alpha0", "1.57"}, {"sim.t_end", "600"}},
  };
  for (const char* integ : kIntegratorNames) {
    for (size_t i = 0; i < std::size(cases); ++i) {
      const Scenario sc = make(cases[i], integ);
      const RunRecord r = simulate(sc);
      EXPECT_NE(r.outcome, Outcome::kStepLimit) << integ << " case " << i;
      EXPECT_LE(r.steps + r.rejected_steps, kWorkBound) << integ << " case " << i;
      if (i + 1 == std::size(cases)) {
        EXPECT_TRUE(r.outcome == Outcome::kOk || r.outcome == Outcome::kSingularCommand)
            << integ << ": " << outcome_name(r.outcome) << " " << r.message;
      }
    }
    const Scenario sc = make(kLineKeys, integ);
    const RunRecord r =
        simulate(sc, nullptr, fault_beyond_x1([](State& f) { f.setConstant(kNaN); }));
    EXPECT_LE(r.steps + r.rejected_steps, kWorkBound) << integ << " non-finite plant";
  }
}
