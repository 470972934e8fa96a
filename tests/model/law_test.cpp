// The tracking-law seam and the baseline laws of docs/MODEL.md 5b.
//
// Independent references: tests/data/oracle (a Python implementation of
// docs/MODEL.md written without our sources, tests/oracle/), each law's own
// Lyapunov function (a theorem for its rigid kinematic loop), finite
// differences for the AD rates, and a law defined only here.
#include "slipbench/model/law.hpp"

#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <utility>

#include "../test_util.hpp"
#include "slipbench/model/controller.hpp"
#include "slipbench/sim/simulation.hpp"
#include "slipbench/study/scenario.hpp"

using namespace slipbench;

namespace {

// A law that lives only in this test: proportional heading and lateral
// feedback on the path's own turning rate, ω_c = v*(κ − k_d d − k_α α),
// vn_c = v*(1 + t/1000) (time-dependent, without a moving reference, so that
// ∂v_c/∂t flows through the seam from a law the library does not know).
struct TestOnlyLaw {
  static constexpr const char* kName = "test_only_pd";
  static constexpr bool kMovingReference = false;
  static constexpr bool kTimeDependent = true;
  template <class T>
  static Command<T> command(const ControllerParams& p, const LawInput<T>& in) {
    return {p.v_star * (1.0 + in.t / 1000.0),
            p.v_star * (in.kappa - p.k_d * in.d - p.k_alpha * in.alpha)};
  }
};
SLIPBENCH_REGISTER_LAW(TestOnlyLaw);

Path path_of(const Scenario& sc) {
  std::string why;
  return *build_path(sc, why);
}

int col(const char* name) {
  return test::traj_col(name);
}

Scenario circle_loop(const char* law, double d0, double alpha0) {
  Scenario sc;
  apply_key(sc, "controller.law", law);
  apply_key(sc, "path.kind", "circle");
  apply_key(sc, "path.radius", "2.5");
  apply_key(sc, "controller.R", "2");
  apply_key(sc, "controller.v_star", "0.06");
  apply_key(sc, "controller.kv", "0");
  apply_key(sc, "initial.d0", std::to_string(d0));
  apply_key(sc, "initial.alpha0", std::to_string(alpha0));
  apply_key(sc, "sim.t_end", "120");
  apply_key(sc, "sim.rtol", "1e-10");
  apply_key(sc, "sim.atol", "1e-12");
  apply_key(sc, "sim.output_dt", "0.05");
  finalize_scenario(sc);
  return sc;
}

}  // namespace

TEST(Laws, RegistryHasTheBuiltinsInOrderAndTheTestLaw) {
  const auto names = law_names();
  ASSERT_GE(names.size(), 4u);
  EXPECT_EQ(names[0], "pena2014");
  EXPECT_EQ(names[1], "samson");
  EXPECT_EQ(names[2], "kanayama");
  EXPECT_GE(find_law("test_only_pd"), 3);
  EXPECT_EQ(find_law("nope"), -1);
  EXPECT_THROW(register_law(law(1)), std::logic_error);  // the name is taken
}

TEST(Laws, BadLawOrGainIsOneLineNamingKeyValueAndAllowed) {
  Scenario sc;
  try {
    apply_key(sc, "controller.law", "stanley", "s.ini:3");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              "s.ini:3: key 'controller.law' = 'stanley': expected one of: pena2014, samson, "
              "kanayama, test_only_pd");
  }
  for (const char* k : {"controller.k_d", "controller.k_alpha", "controller.k_x", "controller.k_y",
                        "controller.k_psi"})
    for (const char* v : {"0", "-1", "nan", "inf", "x"}) {
      try {
        apply_key(sc, k, v, "s.ini:4");
        ADD_FAILURE() << k << " = " << v << " accepted";
      } catch (const InputError& e) {
        EXPECT_EQ(std::string(e.what()).find("s.ini:4: key '" + std::string(k) + "' = '" + v +
                                             "': expected a finite number > 0"),
                  0u)
            << e.what();
      }
    }
  // Defaults as docs/MODEL.md 5b states them.
  const Scenario d;
  EXPECT_EQ(d.controller.law, find_law("pena2014"));
  EXPECT_EQ(d.controller.k_d, 1.0);
  EXPECT_EQ(d.controller.k_alpha, 2.0);
  EXPECT_EQ(d.controller.k_x, 1.0);
  EXPECT_EQ(d.controller.k_y, 1.0);
  EXPECT_EQ(d.controller.k_psi, 2.0);
}

// Single states of the oracle (tests/data/oracle/law_vectors.json):
// projection, commands, their rates along the motion (with ∂/∂t for
// kanayama), torques and the paper's errors.
TEST(Laws, ReproduceTheOracleVectors) {
  const auto root = test::load_json("oracle/law_vectors.json");
  int n = 0;
  for (const auto& item : root.get_child("vectors")) {
    const auto& v = item.second;
    const Scenario sc = test::scenario_from_keys(v.get_child("keys"));
    const Path path = path_of(sc);
    const Plant plant(sc.robot, sc.contact);
    const Controller ctl(sc.controller, plant, path);
    State y;
    int i = 0;
    for (const auto& e : v.get_child("y")) y[i++] = e.second.get_value<double>();
    const double t = v.get<double>("t");
    const auto& ex = v.get_child("expected");
    const double s_exp = ex.get<double>("s");
    // The oracle reports s on [0, length); on a later lap the hint is the
    // reference's arc length there.
    const double hint = sc.controller.law == find_law("kanayama")
                            ? s_exp + path.length() * std::floor(ctl.ref_s(t) / path.length())
                            : s_exp;
    const Projection pr = path.project(y[kX1], y[kX2], hint, 0, 1.0);
    const EvalPoint at{t, pr.branch, pr.s, path.branch_at(ctl.ref_s(t))};
    const ControlOutput c = ctl.evaluate(y, at);
    const std::string tag = v.get<std::string>("law") + " #" + std::to_string(n++);
    auto near = [&](const char* key, double got, double tol) {
      const double e = ex.get<double>(key);
      EXPECT_NEAR(got, e, tol * std::max(1.0, std::abs(e))) << tag << " " << key;
    };
    near("d", c.d, 1e-10);
    near("alpha", c.alpha, 1e-10);
    near("kappa", c.kappa, 1e-10);
    near("e2", c.e2, 1e-10);
    near("e3", c.e3, 1e-9);
    near("vn_c", c.vn_c, 1e-12);
    near("omega_c", c.omega_c, 1e-12);
    near("dvn_c", c.dvn_c, 1e-9);
    near("domega_c", c.domega_c, 1e-9);
    near("u1", c.u1, 1e-8);
    near("u2", c.u2, 1e-8);
  }
  EXPECT_EQ(n, 18);
}

// The closed-loop runs of the oracle: each law on a rigid circle, a rigid
// filleted rhombus (kanayama's reference crosses 8 curvature jumps a lap:
// scheduled events), a soft spline and a soft circle. The oracle's own error
// is below 5e-10 m (its accuracy.json); the agreement asked is 1e-6 m.
TEST(Laws, ReproduceTheOracleTrajectories) {
  const auto root = test::load_json("oracle/trajectories.json");
  int cases = 0;
  for (const auto& kv : root) {
    Scenario sc = test::scenario_from_keys(kv.second.get_child("keys"));
    sc.sim.output_dt = kv.second.get<double>("output_dt");
    sc.sim.rtol = 1e-9;
    sc.sim.atol = 1e-11;
    Trajectory tr;
    const RunRecord r = simulate(sc, &tr);
    const auto ref = test::read_reference("oracle/" + kv.first + ".h5");
    ASSERT_EQ(tr.rows.size(), ref.at("t").size()) << kv.first;
    double pose = 0, cmd = 0;
    for (size_t i = 0; i < tr.rows.size(); ++i) {
      pose = std::max({pose, std::abs(tr.rows[i][col("x1")] - ref.at("x1")[i]),
                       std::abs(tr.rows[i][col("x2")] - ref.at("x2")[i]),
                       std::abs(tr.rows[i][col("theta")] - ref.at("theta")[i])});
      cmd = std::max({cmd, std::abs(tr.rows[i][col("omega_c")] - ref.at("omega_c")[i])});
    }
    EXPECT_LT(pose, 1e-6) << kv.first;
    EXPECT_LT(cmd, 1e-6) << kv.first;
    const auto& s = kv.second.get_child("summary");
    EXPECT_EQ(outcome_name(r.outcome), s.get<std::string>("outcome")) << kv.first;
    EXPECT_NEAR(r.d_star, s.get<double>("d_star"), 1e-12) << kv.first;
    EXPECT_NEAR(r.d_ult, s.get<double>("d_ult"), 1e-6 * s.get<double>("d_ult")) << kv.first;
    EXPECT_NEAR(r.d_bound_ratio, s.get<double>("d_bound_ratio"),
                1e-6 * s.get<double>("d_bound_ratio"))
        << kv.first;
    EXPECT_NEAR(r.bound_ratio, s.get<double>("bound_ratio"), 1e-6 * s.get<double>("bound_ratio"))
        << kv.first;
    if (kv.first.find("kanayama_rhombus") != std::string::npos) {
      EXPECT_GT(r.time_events, 0);
    }
    if (kv.first.find("samson") != std::string::npos) {
      EXPECT_EQ(r.time_events, 0);
    }
    ++cases;
  }
  EXPECT_EQ(cases, 8);
}

// Each law's own Lyapunov function in its rigid kinematic loop (k_v = 0,
// v(0) = v_c, circle: v = v_c exactly, docs/MODEL.md 6) never increases.
// samson: V_s = ½k_d d² + ½α², V̇_s = −k_α v* α² (docs/MODEL.md 5b).
// kanayama: V = ½(e_x² + e_y²) + (1 − cos e_ψ)/k_y, with the reference
// recomputed here from the path (p_r = P(v* t), ψ_r = γ).
TEST(Laws, OwnLyapunovFunctionNeverIncreasesInTheKinematicLoop) {
  for (const char* name : {"samson", "kanayama"})
    for (const auto& [d0, a0] :
         std::vector<std::pair<double, double>>{{0.2, 0.15}, {-0.3, -0.2}, {0.05, 0.6}}) {
      const Scenario sc = circle_loop(name, d0, a0);
      const Path path = path_of(sc);
      Trajectory tr;
      const RunRecord r = simulate(sc, &tr);
      ASSERT_EQ(r.outcome, Outcome::kOk) << name;
      ASSERT_EQ(r.sat_fraction, 0.0) << name << ": saturation breaks the loop's V̇";
      const bool kan = std::string(name) == "kanayama";
      double prev = INFINITY, worst_rise = -INFINITY, v_err = 0;
      for (const auto& row : tr.rows) {
        double V;
        if (kan) {
          const double t = row[0], psi = row[col("theta")] + 0.5 * kPi;
          const PathPoint ref = path.at(sc.controller.v_star * t);
          const double dx = ref.x - row[col("x1")], dy = ref.y - row[col("x2")];
          const double ex = std::cos(psi) * dx + std::sin(psi) * dy;
          const double ey = -std::sin(psi) * dx + std::cos(psi) * dy;
          const double ep = wrap_angle(ref.gamma - psi);
          V = 0.5 * (ex * ex + ey * ey) + (1 - std::cos(ep)) / sc.controller.k_y;
        } else {
          const double d = row[col("d")], al = row[col("alpha")];
          V = 0.5 * sc.controller.k_d * d * d + 0.5 * al * al;
        }
        worst_rise = std::max(worst_rise, V - prev);
        prev = V;
        v_err = std::max({v_err, std::abs(row[col("vn")] - row[col("vn_c")]),
                          std::abs(row[col("omega")] - row[col("omega_c")])});
      }
      // Rounding and the 1e-10 tolerance allow a rise of about 1e-12.
      EXPECT_LT(worst_rise, 1e-10) << name << " d0=" << d0 << " a0=" << a0;
      EXPECT_LT(v_err, 1e-8) << name;
      EXPECT_LT(prev, 1e-3) << name << ": converged";
    }
}

// The test's own law runs through the whole chain: its command reaches the
// plant, and its AD rate (with ∂/∂t) equals a finite difference along the
// motion and in time.
TEST(Laws, ALawDefinedOnlyInATestRunsThroughTheSeam) {
  Scenario sc;
  apply_key(sc, "controller.law", "test_only_pd");
  apply_key(sc, "path.kind", "circle");
  apply_key(sc, "contact.eps", "1e-3");
  apply_key(sc, "controller.v_star", "0.05");
  apply_key(sc, "initial.d0", "0.1");
  apply_key(sc, "sim.t_end", "40");
  finalize_scenario(sc);
  Trajectory tr;
  const RunRecord r = simulate(sc, &tr);
  ASSERT_EQ(r.outcome, Outcome::kOk);
  EXPECT_LT(r.d_max, 0.2);
  // vn_c = v*(1 + t/1000) on the grid.
  for (const auto& row : tr.rows) ASSERT_NEAR(row[col("vn_c")], 0.05 * (1 + row[0] / 1000), 1e-15);
  const Path path = path_of(sc);
  const Plant plant(sc.robot, sc.contact);
  const Controller ctl(sc.controller, plant, path);
  State y = State::Zero();
  y << 2.9, 0.4, 0.1 + kPi / 2 - kPi / 2 + 0.2, 0, 0, 0.05, 0.01, 3e-4, -2e-4, 5e-4;
  const Projection pr = path.project(y[kX1], y[kX2], 0.4, 0, 1.0);
  const double t = 30, h = 1e-5;
  const ControlOutput c0 = ctl.evaluate(y, EvalPoint{t, pr.branch, pr.s, 0});
  const Vec5 qd = plant.qdot(y);
  State yp = y, ym = y;
  yp.head<5>() += h * qd;
  ym.head<5>() -= h * qd;
  const ControlOutput cp = ctl.evaluate(yp, EvalPoint{t + h, pr.branch, pr.s, 0});
  const ControlOutput cm = ctl.evaluate(ym, EvalPoint{t - h, pr.branch, pr.s, 0});
  EXPECT_NEAR(c0.dvn_c, (cp.vn_c - cm.vn_c) / (2 * h), 1e-10);
  EXPECT_NEAR(c0.dvn_c, 0.05 / 1000, 1e-15);
  EXPECT_NEAR(c0.domega_c, (cp.omega_c - cm.omega_c) / (2 * h), 1e-9);
}

// Kanayama's AD rate includes ∂v_c/∂t: a finite difference along the
// motion and in time agrees, on a segment, an arc and a spline piece.
TEST(Laws, KanayamaRateIsTheTotalDerivativeAlongMotionAndTime) {
  for (const char* kind : {"rhombus", "spline"}) {
    Scenario sc;
    apply_key(sc, "controller.law", "kanayama");
    apply_key(sc, "path.kind", kind);
    apply_key(sc, "path.fillet", "0.5");
    apply_key(sc, "path.waypoints", "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6");
    apply_key(sc, "contact.eps", "1e-3");
    apply_key(sc, "controller.v_star", "0.05");
    finalize_scenario(sc);
    const Path path = path_of(sc);
    const Plant plant(sc.robot, sc.contact);
    const Controller ctl(sc.controller, plant, path);
    for (double t : {10.0, 41.0, 77.0, 123.0}) {
      const PathPoint a = path.at(ctl.ref_s(t) - 0.1);
      State y = State::Zero();
      y[kX1] = a.x - 0.08 * std::sin(a.gamma);
      y[kX2] = a.y + 0.08 * std::cos(a.gamma);
      y[kTheta] = a.gamma + 0.2 - kPi / 2;
      y[kVn] = 0.048;
      y[kOmega] = 0.01;
      y.segment<3>(kMu1) << 3e-4, -2e-4, 5e-4;
      const Projection pr = path.project(y[kX1], y[kX2], ctl.ref_s(t) - 0.1, 0, 1.0);
      const int rb = path.branch_at(ctl.ref_s(t));
      const double h = 1e-5;
      const ControlOutput c0 = ctl.evaluate(y, EvalPoint{t, pr.branch, pr.s, rb});
      const Vec5 qd = plant.qdot(y);
      State yp = y, ym = y;
      yp.head<5>() += h * qd;
      ym.head<5>() -= h * qd;
      const ControlOutput cp = ctl.evaluate(yp, EvalPoint{t + h, pr.branch, pr.s, rb});
      const ControlOutput cm = ctl.evaluate(ym, EvalPoint{t - h, pr.branch, pr.s, rb});
      EXPECT_NEAR(c0.dvn_c, (cp.vn_c - cm.vn_c) / (2 * h), 1e-9) << kind << " t=" << t;
      EXPECT_NEAR(c0.domega_c, (cp.omega_c - cm.omega_c) / (2 * h), 1e-9) << kind << " t=" << t;
    }
  }
}

// The scheduled events: on a filleted rhombus each lap of the reference
// crosses 8 piece starts (4 segments, 4 arcs); a run over 1.5 laps restarts
// at each crossing inside (0, t_end). samson has no moving reference.
TEST(Laws, KanayamaRestartsWhereItsReferenceCrossesAPieceStart) {
  Scenario sc;
  apply_key(sc, "controller.law", "kanayama");
  apply_key(sc, "path.kind", "rhombus");
  apply_key(sc, "path.fillet", "0.5");
  apply_key(sc, "controller.v_star", "0.1");
  apply_key(sc, "sim.laps", "1.5");
  finalize_scenario(sc);
  const Path path = path_of(sc);
  const double t_end = 1.5 * path.length() / 0.1;
  long expected = 0;
  for (int lap = 0; lap < 3; ++lap)
    for (double s0 : path.piece_starts()) {
      const double t = (s0 + lap * path.length()) / 0.1;
      expected += t > 0 && t < t_end;
    }
  const RunRecord r = simulate(sc);
  EXPECT_EQ(r.outcome, Outcome::kOk);
  EXPECT_EQ(r.time_events, expected);
  EXPECT_GE(expected, 10);  // 1.5 laps of 8 piece starts
  apply_key(sc, "controller.law", "samson");
  EXPECT_EQ(simulate(sc).time_events, 0);
}

namespace {

/// A law's input at a seeded pose and time as Controller::command_at builds
/// it (docs/MODEL.md 4, 5b), over any scalar.
template <class T>
LawInput<T> input_at(const Path& path, const ControllerParams& p, const Projection& pr,
                     int ref_branch, const T& x1, const T& x2, const T& theta, const T& t) {
  const Foot<T> f = path.foot<T>(pr.branch, x1, x2, pr.s);
  const T psi = theta + 0.5 * kPi;
  const T raw = psi - f.gamma;
  const T alpha = raw + (wrap_angle(value(raw)) - value(raw));
  LawInput<T> in{t, x1, x2, psi, f.s, f.d, alpha, f.kappa, f.dkappa};
  if (law(p.law).moving_reference())
    in.ref = path.point_on<T>(ref_branch, Controller::kRefS0 + p.v_star * t);
  return in;
}

/// The pose (and time) seeded as Controller::jacobian seeds them: lane i the
/// input, tangent the rate with a θ-derivative.
template <int K>
DualT<Jet<K>> seeded(double v, int lane, double rate, double drate_dth) {
  Jet<K> d(rate);
  d.set_grad(kJetTheta, drate_dth);
  Jet<K> x(v);
  if (lane < K) x.set_grad(lane, 1.0);
  return {x, d};
}

bool same_bits(double a, double b) {
  return std::isnan(a) ? std::isnan(b) : std::memcmp(&a, &b, sizeof a) == 0;
}

}  // namespace

// The exact Jacobian takes a law that does not read t in PoseJet numbers,
// the pose lanes alone (Controller::jacobian). For every law, on a segment,
// an arc and a spline piece, those lanes are DualJet's first three bit for
// bit (the t lane never feeds another lane), and so are the value and the
// rate; for the time-dependent laws only the dropped lane differs.
TEST(Laws, PoseJetLanesAreDualJetsWithoutTheTimeLane) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int compared = 0;
  for (const char* kind : {"rhombus", "circle", "spline"}) {
    Scenario sc;
    apply_key(sc, "path.kind", kind);
    apply_key(sc, "path.fillet", "0.5");
    apply_key(sc, "path.waypoints", "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6");
    apply_key(sc, "controller.R", "0.5");
    finalize_scenario(sc);
    const Path path = path_of(sc);
    for (const std::string& name : law_names()) {
      ControllerParams p = sc.controller;
      p.law = find_law(name);
      const TrackingLaw& lw = law(p.law);
      for (int trial = 0; trial < 8; ++trial) {
        const double s = path.length() * (trial + 0.3) / 8.0;
        const PathPoint a = path.at(s);
        const double d = 0.1 * u(rng);
        const double x1 = a.x - d * std::sin(a.gamma), x2 = a.y + d * std::cos(a.gamma);
        const double th = a.gamma - kPi / 2 + 0.3 * u(rng), t = s / p.v_star;
        const Projection pr = path.project(x1, x2, s, path.branch_at(s), 1.0);
        const int rb = path.branch_at(Controller::kRefS0 + p.v_star * t);
        double qd[3], dq[3];
        for (int i = 0; i < 3; ++i) qd[i] = 0.05 * u(rng), dq[i] = 0.05 * u(rng);
        const LawInput<DualJet> in4 = input_at<DualJet>(
            path, p, pr, rb, seeded<4>(x1, kJetX1, qd[0], dq[0]),
            seeded<4>(x2, kJetX2, qd[1], dq[1]), seeded<4>(th, kJetTheta, qd[2], dq[2]),
            seeded<4>(t, kJetT, 1.0, 0.0));
        const LawInput<PoseJet> in3 = input_at<PoseJet>(
            path, p, pr, rb, seeded<3>(x1, kJetX1, qd[0], dq[0]),
            seeded<3>(x2, kJetX2, qd[1], dq[1]), seeded<3>(th, kJetTheta, qd[2], dq[2]),
            seeded<3>(t, kJetT, 1.0, 0.0));
        const Command<DualJet> c4 = lw.command(p, in4);
        const Command<PoseJet> c3 = lw.command(p, in3);
        const std::pair<const DualJet*, const PoseJet*> cmds[2] = {{&c4.vn, &c3.vn},
                                                                   {&c4.omega, &c3.omega}};
        for (const auto& [q4, q3] : cmds) {
          const std::string where = name + " " + kind + " trial " + std::to_string(trial);
          EXPECT_TRUE(same_bits(q4->v.val(), q3->v.val())) << where << " value";
          EXPECT_TRUE(same_bits(q4->d.val(), q3->d.val())) << where << " rate";
          for (int j = 0; j < 3; ++j) {
            EXPECT_TRUE(same_bits(q4->v.grad(j), q3->v.grad(j))) << where << " lane " << j;
            EXPECT_TRUE(same_bits(q4->d.grad(j), q3->d.grad(j))) << where << " rate lane " << j;
          }
          if (!lw.time_dependent()) {
            EXPECT_EQ(q4->v.grad(kJetT), 0.0) << where;
            EXPECT_EQ(q4->d.grad(kJetT), 0.0) << where;
          }
          compared += std::isfinite(q4->d.grad(kJetTheta));
        }
      }
    }
  }
  EXPECT_GT(compared, 150);
}
