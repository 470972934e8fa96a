// Realistic uncertainty (issue 22; docs/MODEL.md 3b, 6b, 6c): friction-limited
// contact, the controller's model of the robot, sampled-data control with
// sensor noise and delay.
//
// Independent references: the Python oracle's runs of these sections
// (tests/oracle, written from the model document alone, scipy's Radau;
// tests/data/oracle/realism_trajectories.json); the code before the issue
// (golden trajectory hashes of runs that must not change); central finite
// differences for the Jacobian; Boost's χ² distribution for the noise; the
// first-order convergence of sampled-data control as f → ∞ (a theorem:
// zero-order hold of a Lipschitz feedback).
#include <gtest/gtest.h>

#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <filesystem>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "../test_util.hpp"
#include "slipbench/io/results_file.hpp"
#include "slipbench/report/report.hpp"
#include "slipbench/run/boundary.hpp"
#include "slipbench/run/replay.hpp"
#include "slipbench/run/runner.hpp"
#include "slipbench/sim/closed_loop.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/sampling.hpp"
#include "slipbench/study/study_file.hpp"

using namespace slipbench;

namespace {

int col(const char* name) {
  return test::traj_col(name);
}

Scenario scenario(const std::vector<std::pair<std::string, std::string>>& keys) {
  Scenario sc;
  for (const auto& [k, v] : keys) apply_key(sc, k, v, "test");
  finalize_scenario(sc, "test");
  return sc;
}

std::uint64_t fnv_rows(const Trajectory& tr, std::size_t columns) {
  std::uint64_t h = 0xcbf29ce484222325ULL;
  for (const auto& row : tr.rows)
    for (std::size_t c = 0; c < columns; ++c) {
      unsigned char b[8];
      std::memcpy(b, &row[c], 8);
      for (unsigned char x : b) {
        h ^= x;
        h *= 0x100000001b3ULL;
      }
    }
  return h;
}

bool same_rows(const Trajectory& a, const Trajectory& b) {
  if (a.rows.size() != b.rows.size()) return false;
  for (std::size_t i = 0; i < a.rows.size(); ++i)
    if (std::memcmp(a.rows[i].data(), b.rows[i].data(), sizeof a.rows[i]) != 0) return false;
  return true;
}

// A light, fast robot (20 kg) on a circle, as the realism study's.
const std::vector<std::pair<std::string, std::string>> kLight = {{"robot.m", "20"},
                                                                 {"robot.Ic", "0.8"},
                                                                 {"robot.Iw", "0.02"},
                                                                 {"path.kind", "circle"},
                                                                 {"path.radius", "1.5"},
                                                                 {"controller.R", "1.2"},
                                                                 {"controller.v_star", "0.8"},
                                                                 {"initial.d0", "0.1"},
                                                                 {"initial.alpha0", "0.1"},
                                                                 {"contact.eps", "1e-3"},
                                                                 {"sim.t_end", "5"},
                                                                 {"sim.output_dt", "0.05"}};

// A run by its --set lines, with the number of its trajectory rows and
// their hash (fnv_rows) as an earlier build wrote them.
struct Golden {
  const char* name;
  std::vector<std::string> sets;
  std::size_t rows;
  std::uint64_t hash;
};

// The run of the default study with the --set lines `sets`, then `more`.
RunRecord simulate_sets(const std::vector<std::string>& sets, const std::vector<std::string>& more,
                        Trajectory& tr) {
  StudyFile f = parse_study_text("", "<test>");
  for (const auto& s : sets) apply_override(f, s);
  for (const auto& s : more) apply_override(f, s);
  return simulate(fixed_scenario(f), &tr);
}

std::vector<std::pair<std::string, std::string>> with(
    std::vector<std::pair<std::string, std::string>> keys,
    const std::vector<std::pair<std::string, std::string>>& more) {
  keys.insert(keys.end(), more.begin(), more.end());
  return keys;
}

}  // namespace

// The linear law is (10) bit for bit: runs that existed before the issue give
// the trajectories they gave then (hashes of the 23 columns of 0.4, written
// by the code of c612ce4's `slipbench simulate`), also with the new keys
// present at values that leave the model as it was. Not under the
// sanitizers, whose builds may round differently. The three Rosenbrock
// hashes were re-recorded when the stages' LU became StructuredLU (issue
// 26), which rounds differently: against the build before it the default
// and kanayama trajectories differ by at most 2e-13 in any column (u1, u2)
// and 6e-15 in the state, outcomes equal; IDA's hash is c612ce4's. The
// default's was re-recorded in 0.8, when the quasi-steady slip became a
// closed form (docs/MODEL.md 3.3): one bit differs, μ2 at t = 0 is −0.0
// where it was +0.0; every other value of the 601 rows is the same bit for
// bit (compared with the trajectory file of 446c276's `slipbench simulate`).
// In 0.9 the law takes tan α as sin α / cos α (controller.hpp) and a Jet's
// divisions round their values as a double's (dual.hpp): against 4000298's
// `slipbench simulate`, the default and kanayama trajectories are the same
// bit for bit, samson's differs in e3 (2.6e-23) and V only (the paper's
// errors, which kinematic_law gives for every law), IDA's circle by at most
// 1.5e-14 (u1) and 1.8e-15 in the state; both hashes re-recorded.
// In 0.11 Rodas5P became the default: the three RODAS4P hashes are kept
// (their cases now name sim.integrator = rosenbrock) and "default" is
// Rodas5P's, recorded then: against RODAS4P's default trajectory it differs
// by at most 3.9e-14 (φ2) and 9.8e-15 in the pose, outcomes equal.
// In 0.12 our methods left the algebraic rows out of the error test at
// ε = 0 (sim.error_test = auto): the two ε = 0 cases name sim.error_test =
// all and keep their hashes; "default_0.12" is the new default's, recorded
// by 0.12.0 (its accuracy is checked against a tight run in
// tests/sim/simulation_test.cpp, ErrorTest.*).
TEST(Realism, LinearContactAndExactModelAreTheOldRunsBitForBit) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "golden bits are of the release build";
#endif
  const std::vector<Golden> golden = {
      {"default_rodas4p",
       {"sim.integrator=rosenbrock", "sim.error_test=all"},
       601,
       0x80ede3b82de9c07fULL},
      {"default", {"sim.error_test=all"}, 601, 0x4a099dd5d770e3ddULL},
      {"default_0.12", {}, 601, 0x3a4f9e0185aac5c7ULL},
      {"kanayama_fillet_soft",
       {"controller.law=kanayama", "path.fillet=0.5", "contact.eps=1e-4", "sim.t_end=30",
        "sim.integrator=rosenbrock"},
       301,
       0x18e2575177d8ca48ULL},
      {"samson_spline_fd",
       {"controller.law=samson", "path.kind=spline",
        "path.waypoints=2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6",
        "contact.eps=1e-6", "sim.jacobian=fd", "sim.t_end=30", "sim.integrator=rosenbrock"},
       301,
       0x686e3c54b0609835ULL},
      {"pena_circle_ida",
       {"path.kind=circle", "sim.integrator=sundials", "contact.eps=1e-5", "initial.d0=0.2",
        "sim.t_end=30"},
       301,
       0xad6f52dee778f559ULL},
  };
  // Keys that must change nothing: the linear law ignores the friction
  // keys, and hats equal to the robot's values are the exact model.
  const std::vector<std::string> neutral = {"contact.model=linear",  "contact.mu=0.05",
                                            "contact.C=1.5",         "contact.axle_load=0.7",
                                            "controller.m_hat=1000", "controller.Ic_hat=500",
                                            "controller.Iw_hat=1.6"};
  for (const Golden& g : golden)
    for (bool extra : {false, true}) {
      Trajectory tr;
      const RunRecord r = simulate_sets(g.sets, extra ? neutral : std::vector<std::string>{}, tr);
      ASSERT_EQ(tr.rows.size(), g.rows) << g.name;
      EXPECT_EQ(fnv_rows(tr, kTrajectoryColumnsBefore05), g.hash)
          << g.name << (extra ? " +keys" : "");
      EXPECT_TRUE(std::isnan(r.friction_use_max)) << g.name;
      EXPECT_TRUE(std::isnan(r.beyond_peak_fraction)) << g.name;
      // Continuous control: the measurement columns are the true pose.
      for (const auto& row : tr.rows) {
        ASSERT_EQ(row[col("x1_meas")], row[col("x1")]);
        ASSERT_EQ(row[col("theta_meas")], row[col("theta")]);
      }
    }
}

// Sampled-data control's work per sample was cut in 0.11.1 (issue 26, cheap
// restarts) without a change of a bit: the controller reuses the tube
// monitor's projection when its arguments are the same (LastProjection in
// sim/simulation_internal.hpp), and its pose's kinematic terms for the rate;
// the exact hold skips restart_state's μ̄; the CPU clock is read only when
// the wall clock says the budget may be spent. The hashes (every trajectory
// column) were written by bf45bb1's code, before these changes: rigid and
// soft, with and without noise, delay, rho_uses_slip, sim.rigid_hold =
// integrate (with sim.error_test = all since 0.12, the error test of
// bf45bb1), splines and every law. Not under the sanitizers.
// In 0.13 a resume starts from the error control's proposal after the last
// interval's first step (src/sim/stepper.cpp, RosenbrockFamilyStepper::resume), not from that
// step ×1.5: the four runs with an integrated hold (soft_*,
// rigid_100hz_integrate) take other steps and were re-recorded by 0.13.0.
// Against 0.12.0's `slipbench simulate` (e5f9213) their trajectories differ
// by at most 8.3e-14 m in the pose, 9.3e-15 rad in θ, 1.8e-13 N·m in the
// torques and 1.7e-11 in μ (soft_100hz_samson_noise), outcomes equal; the
// three exact-hold runs keep bf45bb1's hashes.
TEST(Realism, SampledRunsAreTheRunsBeforeTheirSpeedUpBitForBit) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "golden bits are of the release build";
#endif
  const std::string fillet = "path.fillet=0.25";
  const std::vector<Golden> golden = {
      {"rigid_100hz", {fillet, "controller.rate=100", "sim.t_end=60"}, 601, 0xf9641fc124033f26ULL},
      {"soft_50hz_rate_along_sv",
       {fillet, "contact.eps=1e-4", "controller.rate=50", "controller.rho_uses_slip=false",
        "sim.t_end=30"},
       301,
       0x9eae26c77e6d3d0cULL},
      {"rigid_100hz_integrate",
       {fillet, "controller.rate=100", "sim.rigid_hold=integrate", "sim.error_test=all",
        "sim.t_end=30"},
       301,
       0xcd27e7746fe00f50ULL},
      {"rigid_50hz_noise_delay_spline",
       {"path.kind=spline", "path.waypoints=2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3",
        "controller.rate=50", "controller.delay=1", "sensor.position_sigma=0.002",
        "sensor.heading_sigma=0.003", "sim.t_end=40"},
       401,
       0x18e3ae73f5f9807cULL},
      {"rigid_100hz_spline",
       {"path.kind=spline", "path.waypoints=2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3",
        "controller.rate=100", "sim.t_end=40"},
       401,
       0x76159014e582a297ULL},
      {"soft_20hz_kanayama",
       {fillet, "controller.law=kanayama", "contact.eps=1e-3", "controller.rate=20",
        "sim.t_end=40"},
       401,
       0x93a1cec0d3a6ba36ULL},
      {"soft_100hz_samson_noise",
       {"path.kind=circle", "controller.law=samson", "contact.eps=1e-4", "controller.rate=100",
        "controller.delay=2", "sensor.position_sigma=0.001", "sim.t_end=20"},
       201,
       0x14bba3ab199bcbefULL},
  };
  for (const Golden& g : golden) {
    Trajectory tr;
    const RunRecord r = simulate_sets(g.sets, {}, tr);
    EXPECT_EQ(r.outcome, Outcome::kOk) << g.name;
    ASSERT_EQ(tr.rows.size(), g.rows) << g.name;
    EXPECT_EQ(fnv_rows(tr, tr.rows[0].size()), g.hash) << g.name;
  }
}

// MODEL 3b, 6b, 6c against the oracle: 11 noise-free runs (light and heavy
// robots, soft and stiff contact, tanh and magic past their limits and
// peaks, hats ±30 %, 20 and 100 Hz with delays 0 and 1, every law). The
// oracle's own error is below 3e-10 m (its tighter re-run); asked: 1e-7 m
// of pose, 1e-6 relative torque, and the friction metrics to 1e-6.
TEST(Realism, ReproduceTheOracle) {
  const auto root = test::load_json("oracle/realism_trajectories.json");
  int cases = 0;
  for (const auto& kv : root) {
    const Scenario sc = test::scenario_from_keys(kv.second.get_child("keys"));
    Trajectory tr;
    const RunRecord r = simulate(sc, &tr);
    std::vector<double> t, x1, x2, th, u1, u2;
    for (const auto& [vec, name] : std::vector<std::pair<std::vector<double>*, const char*>>{
             {&t, "t"}, {&x1, "x1"}, {&x2, "x2"}, {&th, "theta"}, {&u1, "u1"}, {&u2, "u2"}})
      for (const auto& v : kv.second.get_child(name)) vec->push_back(v.second.get_value<double>());
    ASSERT_EQ(tr.rows.size(), t.size()) << kv.first;
    double pose = 0, torque = 0, scale = 0;
    for (std::size_t i = 0; i < t.size(); ++i) {
      const auto& row = tr.rows[i];
      ASSERT_EQ(row[0], t[i]) << kv.first;
      pose = std::max({pose, std::abs(row[col("x1")] - x1[i]), std::abs(row[col("x2")] - x2[i]),
                       std::abs(row[col("theta")] - th[i])});
      torque =
          std::max({torque, std::abs(row[col("u1")] - u1[i]), std::abs(row[col("u2")] - u2[i])});
      scale = std::max({scale, std::abs(u1[i]), std::abs(u2[i])});
    }
    EXPECT_LT(pose, 1e-7) << kv.first;
    EXPECT_LT(torque, 1e-6 * scale) << kv.first;
    const auto& s = kv.second.get_child("summary");
    EXPECT_EQ(outcome_name(r.outcome), s.get<std::string>("outcome")) << kv.first;
    for (const char* m : {"friction_use_max", "beyond_peak_fraction"}) {
      const auto v = s.get_optional<std::string>(m);
      const double mine =
          std::string(m) == "friction_use_max" ? r.friction_use_max : r.beyond_peak_fraction;
      if (!v || *v == "null" || *v == "NaN" || *v == "nan")
        EXPECT_TRUE(std::isnan(mine)) << kv.first << " " << m;
      else
        EXPECT_NEAR(mine, std::stod(*v), 1e-6) << kv.first << " " << m;
    }
    ++cases;
  }
  EXPECT_EQ(cases, 11);
}

// MODEL 3b: every law is (10) for small slip, so a friction limit far above
// any force gives the linear run; both saturating laws keep x φ(x) ≥ 0 (the
// contact dissipates); the magic formula peaks at F_max where 3b says.
TEST(Realism, SaturatingLawsTendToLinearAndDissipate) {
  Trajectory lin;
  simulate(scenario(kLight), &lin);
  for (const char* m : {"tanh", "magic"}) {
    Trajectory tr;
    const RunRecord r =
        simulate(scenario(with(kLight, {{"contact.model", m}, {"contact.mu", "1e9"}})), &tr);
    ASSERT_EQ(tr.rows.size(), lin.rows.size());
    double dev = 0;
    for (std::size_t i = 0; i < tr.rows.size(); ++i)
      for (const char* c : {"x1", "x2", "theta"})
        dev = std::max(dev, std::abs(tr.rows[i][col(c)] - lin.rows[i][col(c)]));
    EXPECT_LT(dev, 1e-8) << m;
    EXPECT_LT(r.friction_use_max, 1e-6) << m;
  }
  // Dissipation, at random states of every regime (below, at and past the
  // peak): q̇ᵀ A F ≤ 0.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  for (ContactModel m : {ContactModel::kLinear, ContactModel::kTanh, ContactModel::kMagic}) {
    ContactParams cp;
    cp.eps = 1e-3;
    cp.model = m;
    cp.mu = 0.05;
    RobotParams rb;
    rb.m = 20;
    const Plant plant(rb, cp);
    int past_peak = 0;
    for (int trial = 0; trial < 400; ++trial) {
      State y;
      for (int i = 0; i < 10; ++i) y[i] = u(rng);
      y.segment<3>(kMu1) *= 2.0;
      const Vec3 F = plant.contact_force(y), x = plant.contact_load(y);
      const double power = plant.qdot(y).dot(matrix_A(y[kTheta], rb) * F);
      EXPECT_LE(power, 1e-12 * (1 + std::abs(power))) << contact_model_name(m);
      for (int i = 0; i < 3; ++i)
        past_peak += std::abs(x[i]) > plant.contact_law().peak(plant.contact_limit(i));
    }
    if (m == ContactModel::kMagic) {
      EXPECT_GT(past_peak, 20);
    }
  }
  const ContactLimit l{10.0, 1.9};
  const ContactLaw& magic = contact_law(ContactModel::kMagic);
  EXPECT_NEAR(magic.force(magic.peak(l), l), 10.0, 1e-12);
  EXPECT_NEAR(magic.slope(magic.peak(l), l), 0.0, 1e-12);
  EXPECT_NEAR(magic.peak(l) / 10.0, 2.06, 0.01);  // 3b: 2.06 F_max at C = 1.9
}

// MODEL 3b: the exact Jacobian covers the saturating laws, in every regime.
TEST(Realism, PlantJacobianOfSaturatingLawsMatchesFiniteDifferences) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  const double scale[10] = {1, 1, 1, 1, 1, 1e-1, 1e-1, 0.3, 0.3, 0.3};
  for (ContactModel m : {ContactModel::kTanh, ContactModel::kMagic})
    for (double eps : {1e-5, 1e-3}) {
      ContactParams cp;
      cp.eps = eps;
      cp.model = m;
      cp.mu = 0.05;
      cp.C = 1.7;
      RobotParams rb;
      rb.m = 20;
      rb.Ic = 0.8;
      rb.Iw = 0.02;
      const Plant plant(rb, cp);
      for (int trial = 0; trial < 40; ++trial) {
        State y;
        for (int i = 0; i < 10; ++i) y[i] = scale[i] * u(rng);
        const Vec2 uu(u(rng), u(rng));
        ClosedLoop::Mat Jy, Jfd;
        Eigen::Matrix<double, 10, 2> Ju;
        plant.jacobian(y, uu, Jy, Ju);
        for (int j = 0; j < 10; ++j) {
          const double h = 1e-5 * scale[j];
          auto cd = [&](double hh) {
            State yp = y, ym = y, fp, fm;
            yp[j] += hh;
            ym[j] -= hh;
            plant.rhs(yp, uu, fp);
            plant.rhs(ym, uu, fm);
            return State((fp - fm) / (2 * hh));
          };
          Jfd.col(j) = (4.0 * cd(h / 2) - cd(h)) / 3.0;
        }
        for (int i = 0; i < 10; ++i) {
          const double rs = Jfd.row(i).cwiseAbs().maxCoeff() + 1e-300;
          for (int j = 0; j < 10; ++j) {
            EXPECT_LT(std::abs(Jy(i, j) - Jfd(i, j)) / rs, 1e-6)
                << contact_model_name(m) << " eps " << eps << " trial " << trial << " (" << i << ","
                << j << ")";
          }
        }
      }
    }
}

// MODEL 3b: the fast subsystem loses its stiffness where a component
// saturates. The step control stays sound on both sides: few rejected steps
// at the transition into sliding, and no step-size collapse in sliding
// (no more steps than the linear law's run, which never slides, times 2).
TEST(Realism, StepControlStaysSoundIntoAndInSliding) {
  for (const char* m : {"tanh", "magic"}) {
    const auto keys = with(kLight, {{"contact.model", m},
                                    {"contact.mu", "0.05"},
                                    {"initial.d0", "0.3"},
                                    {"initial.alpha0", "0.4"},
                                    {"controller.law", "samson"}});
    const RunRecord r = simulate(scenario(keys));
    const RunRecord lin = simulate(scenario(with(keys, {{"contact.model", "linear"}})));
    ASSERT_EQ(r.outcome, Outcome::kOk) << m;
    EXPECT_GT(r.friction_use_max, 0.99) << m << ": the run must reach the limit";
    EXPECT_LT(r.rejected_steps, 0.05 * r.steps + 5) << m;
    EXPECT_LT(r.steps, 2 * lin.steps) << m << " vs linear " << lin.steps;
    std::printf("[figures] %s sliding: %ld steps (%ld rejected), linear %ld (%ld)\n", m, r.steps,
                r.rejected_steps, lin.steps, lin.rejected_steps);
  }
  // ε = 0 with a saturating law: refused with one line (no rigid limit).
  try {
    scenario({{"contact.model", "tanh"}, {"contact.eps", "0"}});
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("contact.model"), std::string::npos) << e.what();
  }
}

// MODEL 6b: hats scale the computed torque's inertia terms, and the plant
// keeps its M: at the start (v = v_c, no slip, circle) u is linear in M̂.
TEST(Realism, ControllerModelScalesOnlyTheComputedTorque) {
  const Scenario a = scenario(kLight);
  const Scenario b = scenario(with(
      kLight,
      {{"controller.m_hat", "26"}, {"controller.Ic_hat", "1.04"}, {"controller.Iw_hat", "0.026"}}));
  Trajectory ta, tb;
  simulate(a, &ta);
  simulate(b, &tb);
  EXPECT_NEAR(tb.rows[0][col("u1")], 1.3 * ta.rows[0][col("u1")],
              1e-12 * std::abs(ta.rows[0][col("u1")]));
  EXPECT_NEAR(tb.rows[0][col("u2")], 1.3 * ta.rows[0][col("u2")],
              1e-12 * std::abs(ta.rows[0][col("u2")]));
  EXPECT_EQ(tb.rows[0][col("x1")], ta.rows[0][col("x1")]);
  // And k_v absorbs the mismatch: the run still tracks.
  EXPECT_FALSE(same_rows(ta, tb));
}

// MODEL 6c: as the rate grows, the sampled run approaches the continuous one
// at first order in 1/f (zero-order hold of a Lipschitz feedback).
TEST(Realism, SampledControlConvergesAtFirstOrderInThePeriod) {
  const auto base = with(kLight, {{"contact.eps", "0"}, {"sim.t_end", "3"}});
  Trajectory cont;
  simulate(scenario(base), &cont);
  std::vector<double> lf, le;
  for (double f : {10.0, 20.0, 40.0, 80.0, 160.0}) {
    Trajectory tr;
    char rate[32];
    std::snprintf(rate, sizeof rate, "%g", f);
    const RunRecord r = simulate(scenario(with(base, {{"controller.rate", rate}})), &tr);
    ASSERT_EQ(r.outcome, Outcome::kOk);
    ASSERT_EQ(tr.rows.size(), cont.rows.size());
    double e = 0;
    for (std::size_t i = 0; i < tr.rows.size(); ++i)
      e = std::max(e, std::hypot(tr.rows[i][col("x1")] - cont.rows[i][col("x1")],
                                 tr.rows[i][col("x2")] - cont.rows[i][col("x2")]));
    lf.push_back(std::log(f));
    le.push_back(std::log(e));
    EXPECT_EQ(r.time_events, static_cast<long>(std::ceil(3.0 * f - 1e-9))) << f;
  }
  // Least-squares slope of log error against log f.
  const double n = static_cast<double>(lf.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t i = 0; i < lf.size(); ++i) {
    sx += lf[i];
    sy += le[i];
    sxx += lf[i] * lf[i];
    sxy += lf[i] * le[i];
  }
  const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
  std::printf("[figures] sampled vs continuous: slope %.3f (10..160 Hz)\n", slope);
  EXPECT_NEAR(slope, -1.0, 0.1);
}

// MODEL 6c: noise of σ gives measurement residuals (x1_meas − x1, ... at the
// sample times) of standard deviation σ: Σ (r/σ)² is χ² with as many degrees
// of freedom as samples (two-sided test at 0.1 %).
TEST(Realism, SensorNoiseHasTheStatedStandardDeviation) {
  const double sp = 0.01, sth = 0.02;
  const Scenario sc = scenario(with(kLight, {{"controller.rate", "20"},
                                             {"sensor.position_sigma", "0.01"},
                                             {"sensor.heading_sigma", "0.02"},
                                             {"sim.t_end", "20"}}));
  Trajectory tr;
  ASSERT_EQ(simulate(sc, &tr).outcome, Outcome::kOk);
  // Every output time (0.05 s) is a sample time (20 Hz): each row holds the
  // measurement taken at its own time.
  double q1 = 0, q2 = 0, q3 = 0, cross = 0;
  const double k = static_cast<double>(tr.rows.size());
  for (const auto& row : tr.rows) {
    const double r1 = (row[col("x1_meas")] - row[col("x1")]) / sp;
    const double r2 = (row[col("x2_meas")] - row[col("x2")]) / sp;
    const double r3 = (row[col("theta_meas")] - row[col("theta")]) / sth;
    q1 += r1 * r1;
    q2 += r2 * r2;
    q3 += r3 * r3;
    cross += r1 * r2;
  }
  const boost::math::chi_squared chi(k);
  for (double q : {q1, q2, q3}) {
    const double p = boost::math::cdf(chi, q);
    EXPECT_GT(p, 0.0005) << q << " of " << k;
    EXPECT_LT(p, 0.9995) << q << " of " << k;
  }
  // Independent components: the correlation's standard error is 1/√k.
  EXPECT_LT(std::abs(cross / k), 4.0 / std::sqrt(k));
}

// MODEL 6c: the noise has a stream of its own (turning it on changes no other
// key's draw), and a noisy run is a pure function of the study and its index.
TEST(Realism, NoiseChangesNoOtherDrawAndReplaysBitForBit) {
  const std::string base =
      "[study]\nruns = 6\nseed = 9\n[robot]\nm = 20\nIc = 0.8\nIw = 0.02\n[path]\nkind = spline\n"
      "[controller]\nv_star = uniform(0.3, 0.8)\nR = 0.4\nrate = 20\n[initial]\nd0 = "
      "uniform(-0.1, 0.1)\n[contact]\neps = 1e-3\n[sim]\nt_end = 2\noutput_dt = 0.05\n";
  const Study quiet = make_study(parse_study_text(base, "<quiet>"));
  const Study noisy = make_study(parse_study_text(
      base + "[sensor]\nposition_sigma = 0.01\nheading_sigma = 0.01\n", "<noisy>"));
  for (long i = 0; i < 6; ++i) {
    const Scenario a = scenario_for(quiet, i), b = scenario_for(noisy, i);
    EXPECT_EQ(a.controller.v_star, b.controller.v_star);
    EXPECT_EQ(a.initial.d0, b.initial.d0);
    EXPECT_EQ(a.stream_seed, b.stream_seed);  // the random spline's
    EXPECT_EQ(a.sensor_seed, b.sensor_seed);
    Trajectory ta, tb, tb2;
    simulate(a, &ta);
    const RunRecord rb = simulate(b, &tb), rb2 = simulate(scenario_for(noisy, i), &tb2);
    // The same spline (the reference path is drawn from the run's stream).
    EXPECT_EQ(ta.rows[0][col("x1")], tb.rows[0][col("x1")]);
    EXPECT_FALSE(same_rows(ta, tb)) << i << ": the noise must act";
    EXPECT_TRUE(same_rows(tb, tb2)) << i;
    EXPECT_EQ(rb.outcome, rb2.outcome);
    EXPECT_EQ(rb.steps, rb2.steps);
  }
  // Without controller.rate, noise and delay are refused with one line.
  for (const char* k : {"sensor.position_sigma", "sensor.heading_sigma", "controller.delay"}) {
    try {
      scenario({{k, "1"}});
      ADD_FAILURE() << k << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("controller.rate"), std::string::npos) << e.what();
    }
  }
}

// A torque step at every sample excites the soft contact's slip layer
// (docs/MODEL.md 6c). A resume that began each interval with the long step
// reached at the end of the last one had it rejected at most samples; until
// 0.13 the start was the last interval's first step ×1.5, which overshot
// every second interval (on this 30 s window, 600 and 3000 intervals at 20
// and 100 Hz: 89 and 386 rejections with Rodas5P, 88 and 384 with RODAS4P,
// 578 and 1396 with ROS34PW2). Since 0.13 it is the error control's own
// proposal after that first step (RosenbrockFamilyStepper::resume):
// 8–43 rejections in all, most of them before the first sample's layer is
// known. Bound: 60 + 1 % of the intervals (66 and 90), which every old
// count exceeds. That the steps saved cost no accuracy: each run's final
// pose is within rtol·1 m of the same method's run at rtol 1e-10 (they
// are within 2.7e-11 to 6.2e-9 m).
TEST(Realism, SampledSoftContactRestartsWithoutARejectionStorm) {
  const std::vector<std::pair<std::string, std::string>> base = {
      {"path.kind", "rhombus"}, {"path.fillet", "0.25"}, {"controller.v_star", "0.0936"},
      {"controller.kv", "1"},   {"contact.eps", "1e-3"}, {"sim.t_end", "30"}};
  for (const char* integ : {"rodas5p", "rosenbrock", "ros34pw2"})
    for (const char* rate : {"20", "100"}) {
      auto keys = base;
      keys.push_back({"controller.rate", rate});
      keys.push_back({"sim.integrator", integ});
      const std::string what = std::string(integ) + " " + rate + " Hz";
      Trajectory tr, tight;
      const Scenario sc = scenario(keys);
      const RunRecord r = simulate(sc, &tr);
      ASSERT_EQ(r.outcome, Outcome::kOk) << what;
      EXPECT_LE(static_cast<double>(r.rejected_steps),
                60 + 0.01 * static_cast<double>(r.time_events))
          << what << ": " << r.rejected_steps << " rejected, " << r.steps << " accepted, "
          << r.time_events << " samples";
      keys.push_back({"sim.rtol", "1e-10"});
      keys.push_back({"sim.atol", "1e-12"});
      ASSERT_EQ(simulate(scenario(keys), &tight).outcome, Outcome::kOk) << what;
      const auto& a = tr.rows.back();
      const auto& b = tight.rows.back();
      EXPECT_LE(std::hypot(a[col("x1")] - b[col("x1")], a[col("x2")] - b[col("x2")]), sc.sim.rtol)
          << what;
    }
}

// MODEL 6c: the plant receives u_(k−n), u_0 while k < n; a run with delay n
// equals one with delay n' until the first sample at which they differ.
TEST(Realism, DelayAppliesTheTorqueOfNSamplesBefore) {
  const auto base =
      with(kLight, {{"controller.rate", "10"}, {"sim.output_dt", "0.1"}, {"sim.t_end", "2"}});
  Trajectory d0, d2;
  simulate(scenario(base), &d0);
  simulate(scenario(with(base, {{"controller.delay", "2"}})), &d2);
  ASSERT_EQ(d0.rows.size(), d2.rows.size());
  // Row j is t = 0.1 j = sample j, recording the torque held before it (its
  // left limit; u_0 at t = 0). Delay 2: u_0 on [0, 0.3), then u_(k−2).
  for (int j = 0; j <= 3; ++j) EXPECT_EQ(d2.rows[j][col("u1")], d0.rows[0][col("u1")]) << j;
  EXPECT_NE(d2.rows[4][col("u1")], d2.rows[3][col("u1")]);
  // The poses agree while the torques applied did (up to t = 0.1).
  EXPECT_EQ(d2.rows[1][col("x1")], d0.rows[1][col("x1")]);
  EXPECT_NE(d2.rows[3][col("x1")], d0.rows[3][col("x1")]);
}

// Issue 22 point 4: the new keys are sampleable and comparable like the
// others, and the report's Lemma 1 headline counts only runs in the lemma's
// own setting (docs/MODEL.md 6c), naming by reason the runs it leaves out
// (the counts recomputed here from /runs itself).
TEST(Realism, HeadlineCountsOnlyTheLemmasSettingAndCompareWorksOnNewKeys) {
  const std::string dir = testing::TempDir() + "/realism_report";
  std::filesystem::create_directories(dir);
  const std::string text =
      "[study]\nruns = 3\nseed = 4\nsampler = grid\n[robot]\nm = 20\nIc = 0.7\nIw = 0.01\n"
      "[contact]\neps = 3e-4\nmodel = grid(linear, tanh)\nmu = loguniform(0.05, 1)\n"
      "[controller]\nv_star = uniform(0.2, 0.6)\nR = 0.5\nrate = grid(inf, 20)\n"
      "m_hat = choice(20, 26)\n[path]\nkind = circle\nradius = 1.5\n[sim]\nt_end = 4\n";
  const Study st = make_study(parse_study_text(text, "<grid>"));
  RunOptions o;
  o.out = dir + "/g.h5";
  o.force = true;
  ASSERT_EQ(run_study(st, o).written, 12);
  const ResultsReader r(o.out);
  std::vector<unsigned char> rows;
  r.read(0, r.rows(), rows);
  const RowSchema& s = r.schema();
  long friction = 0, sampled = 0, mismatch = 0, left = 0;
  for (long i = 0; i < r.rows(); ++i) {
    const unsigned char* row = rows.data() + i * s.row_size();
    const bool f = s.text(row, s.find("contact.model")) != "linear";
    const bool sm = !std::isnan(s.number(row, s.find("controller.rate")));
    const bool mm = s.number(row, s.find("controller.m_hat")) != 20;
    friction += f;
    sampled += sm;
    mismatch += mm;
    left += f || sm || mm;
  }
  ASSERT_GT(left, 0);
  ASSERT_LT(left, 12);
  std::ostringstream js;
  ReportOptions ro;
  ro.json = true;
  write_report(js, r, ro);
  const std::string j = js.str();
  EXPECT_NE(j.find("\"left_out\": {\"runs\": " + std::to_string(left) +
                   ", \"other_laws\": 0, \"friction_limited\": " + std::to_string(friction) +
                   ", \"model_mismatch\": " + std::to_string(mismatch) +
                   ", \"sampled\": " + std::to_string(sampled) + "}"),
            std::string::npos)
      << j.substr(0, 600);
  // The headline's n: the rest, on this smooth path (if ok with A1 held).
  std::ostringstream txt;
  write_report(txt, r, ReportOptions{});
  EXPECT_NE(txt.str().find(std::to_string(left) + " runs left out"), std::string::npos)
      << txt.str();
  EXPECT_NE(txt.str().find("with friction-limited contact"), std::string::npos);
  // Paired comparisons of the new keys; continuous control is a setting.
  for (const char* key : {"controller.rate", "contact.model"}) {
    std::ostringstream cmp;
    CompareOptions co;
    co.keys = {key};
    write_compare(cmp, r, co);
    EXPECT_NE(
        cmp.str().find(std::string(key) == "controller.rate" ? "settings: continuous (baseline), 20"
                                                             : "settings: linear (baseline), tanh"),
        std::string::npos)
        << cmp.str();
  }
}

// MODEL 6c: a noisy, sampled, friction-limited run of a results file replays
// bit for bit through `replay` (its record compared field by field with the
// stored row, and its trajectory equal to a fresh simulation's).
TEST(Realism, ANoisyStudyRunReplaysBitForBit) {
  const std::string dir = testing::TempDir() + "/realism_replay";
  std::filesystem::create_directories(dir);
  const std::string text =
      "[study]\nruns = 4\nseed = 8\n[robot]\nm = 20\nIc = 0.7\nIw = 0.01\n[contact]\neps = "
      "3e-4\nmodel = magic\nmu = loguniform(0.05, 1)\n[controller]\nv_star = uniform(0.2, 0.8)\n"
      "R = 0.5\nrate = choice(20, 50)\ndelay = choice(0, 1)\nm_hat = uniform(14, 26)\n[sensor]\n"
      "position_sigma = uniform(0, 0.01)\nheading_sigma = 0.01\n[path]\nkind = circle\nradius = "
      "1.5\n[sim]\nt_end = 3\n";
  const Study st = make_study(parse_study_text(text, "<noisy>"));
  RunOptions o;
  o.out = dir + "/n.h5";
  o.force = true;
  ASSERT_EQ(run_study(st, o).written, 4);
  for (long k = 0; k < 4; ++k) {
    const ReplayResult rr = replay_run(o.out, k, dir + "/r.h5", true);
    EXPECT_TRUE(rr.stored);
    EXPECT_TRUE(rr.differing.empty()) << "run " << k << ": " << rr.differing.front();
  }
}
