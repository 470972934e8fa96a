// Controller tests: the closed-form Lie derivatives against finite
// differences, the commanded error dynamics against (17)–(19), the AD rate of
// the command against finite differences, and conformance with the
// independent implementation's reference vectors.
#include "slipbench/model/controller.hpp"

#include <gtest/gtest.h>

#include "../test_util.hpp"
#include "slipbench/sim/simulation.hpp"

using namespace slipbench;

namespace {
// A synthetic path curvature κ(s) = k0 + k1 s, so that ∂c/∂s = −κ' d ≠ 0.
struct Curv {
  double k0 = 0.3, k1 = 0.05;
  double kappa(double s) const { return k0 + k1 * s; }
};

double h_of(const ControllerParams& p, const Curv& cv, double s, double d, double alpha) {
  return kinematic_law<double>(p, d, alpha, cv.kappa(s), cv.k1).e3;
}
double e2_of(const ControllerParams& p, double d) {
  return kinematic_law<double>(p, d, 0.0, 0.0, 0.0).e2;
}

ControllerParams test_params() {
  ControllerParams p;
  p.v_star = 0.05;
  p.R = 2.0;  // a small R makes e2 = tan(ad)/a visibly nonlinear
  p.xi = 0.002;
  return p;
}
}  // namespace

TEST(Controller, LieDerivativesEqualFiniteDifferences) {
  const ControllerParams p = test_params();
  const Curv cv;
  const double h = 1e-6;
  for (double s : {0.0, 1.3}) {
    for (double d : {-0.3, 0.0, 0.12}) {
      for (double al : {-0.4, 0.05, 0.6}) {
        const auto k = kinematic_law<double>(p, d, al, cv.kappa(s), cv.k1);
        const double hs = (h_of(p, cv, s + h, d, al) - h_of(p, cv, s - h, d, al)) / (2 * h);
        const double hd = (h_of(p, cv, s, d + h, al) - h_of(p, cv, s, d - h, al)) / (2 * h);
        const double ha = (h_of(p, cv, s, d, al + h) - h_of(p, cv, s, d, al - h)) / (2 * h);
        EXPECT_NEAR(k.dh_ds, hs, 1e-7);
        EXPECT_NEAR(k.dh_dd, hd, 1e-7 * (1 + std::abs(hd)));
        EXPECT_NEAR(k.dh_dalpha, ha, 1e-7 * (1 + std::abs(ha)));
        // L_g h = ∇h · g with the vector fields of docs/MODEL.md section 5.
        const double c = 1 - cv.kappa(s) * d, t = std::tan(al);
        EXPECT_NEAR(k.Lg1h, hs + hd * c * t - ha * cv.kappa(s), 1e-6);
        EXPECT_NEAR(k.Lg2h, ha, 1e-6);
        EXPECT_NEAR(k.Lg3h,
                    hs * std::sin(al) / c - hd * std::cos(al) - ha * cv.kappa(s) * std::sin(al) / c,
                    1e-6);
      }
    }
  }
}

// With (vn, ω) = (vn_c, ω_c) in the exact kinematics (12)–(14), the errors
// obey (17)–(19) with w1 = v*, w2 = η2, for any lateral slip σ1.
TEST(Controller, CommandedErrorRatesEqualPaperEquations) {
  const ControllerParams p = test_params();
  const Curv cv;
  const double tau = 1e-6;
  for (double sigma1 : {0.0, 0.0015, -0.002}) {
    for (double d : {-0.2, 0.07}) {
      for (double al : {-0.3, 0.2}) {
        const double s = 0.8;
        const auto k = kinematic_law<double>(p, d, al, cv.kappa(s), cv.k1);
        const double c = 1 - cv.kappa(s) * d;
        const double va = k.vn_c, wa = k.omega_c;
        const double sdot = (va * std::cos(al) + sigma1 * std::sin(al)) / c;
        const double ddot = va * std::sin(al) - sigma1 * std::cos(al);
        const double adot = wa - cv.kappa(s) * sdot;
        auto e2t = [&](double t) { return e2_of(p, d + t * ddot); };
        auto e3t = [&](double t) { return h_of(p, cv, s + t * sdot, d + t * ddot, al + t * adot); };
        const double e2dot = (e2t(tau) - e2t(-tau)) / (2 * tau);
        const double e3dot = (e3t(tau) - e3t(-tau)) / (2 * tau);
        const double w1 = p.v_star;
        const double e2p = 1 + std::pow(std::tan(kPi / (2 * p.R) * d), 2);
        const double phi1 = k.e3 - e2p * c * std::tan(al) - p.k2 * k.e2;  // φ1/v* · v*
        EXPECT_NEAR(sdot, w1 + sigma1 * std::sin(al) / c, 1e-14);         // (17)
        EXPECT_NEAR(e2dot, w1 * (k.e3 - k.e2 * p.k2) - w1 * phi1 + sigma1 * (-e2p * std::cos(al)),
                    1e-8);                                   // (18)
        EXPECT_NEAR(e3dot, k.eta2 + sigma1 * k.Lg3h, 1e-8);  // (19)
      }
    }
  }
}

TEST(Controller, SaturationSignAndFrozenModes) {
  EXPECT_EQ(saturation_sign(3.0, 2.0), 1);
  EXPECT_EQ(saturation_sign(-INFINITY, 2.0), -1);
  EXPECT_EQ(saturation_sign(1.0, 2.0), 0);
  EXPECT_EQ(saturation_sign(NAN, 2.0), 0);  // NaN is singular_command, not saturation
  // At a state whose raw ω command exceeds ω_max: the natural mode clamps it
  // with zero rate; a frozen "unsaturated" mode passes the raw value through.
  const Path path = Path::circle(2.5);
  ControllerParams cp;
  cp.v_star = 0.05;
  cp.omega_max = 1e-3;
  const Plant plant(RobotParams{}, ContactParams{});
  const Controller ctl(cp, plant, path);
  State y = State::Zero();
  y[kX1] = 2.4;
  y[kTheta] = 0.4;  // a heading error: a large turn command
  y[kVn] = 0.05;
  const Projection pr = path.project(y[kX1], y[kX2], 0.0, 0, 1.0);
  const ControlOutput nat = ctl.evaluate(y, pr.branch, pr.s);
  ASSERT_NE(nat.natural.w, 0);
  EXPECT_TRUE(nat.sat_omega);
  EXPECT_EQ(std::abs(nat.omega_c), cp.omega_max);
  EXPECT_EQ(nat.domega_c, 0.0);
  const SatMode free_mode{0, 0};
  const ControlOutput raw = ctl.evaluate(y, pr.branch, pr.s, &free_mode);
  EXPECT_FALSE(raw.sat_omega);
  EXPECT_GT(std::abs(raw.omega_c), cp.omega_max);
  EXPECT_NE(raw.domega_c, 0.0);
}

// d/dt v_c by AD equals the finite-difference rate of v_c along q̇.
TEST(Controller, ADRateEqualsFiniteDifferenceAlongMotion) {
  for (const char* kind : {"circle", "rhombus", "spline"}) {
    Scenario sc;
    apply_key(sc, "path.kind", kind);
    apply_key(sc, "path.fillet", "0.5");
    apply_key(sc, "path.waypoints", "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6");
    apply_key(sc, "contact.eps", "1e-3");
    apply_key(sc, "controller.v_star", "0.05");
    apply_key(sc, "controller.R", "0.4");
    const Path path = sc.path.kind == PathKind::kCircle ? Path::circle(3)
                      : sc.path.kind == PathKind::kRhombus
                          ? Path::rhombus(6.28, 6.28, 0.5)
                          : Path::spline(parse_waypoints(sc.path.waypoints, ""));
    const Plant plant(sc.robot, sc.contact);
    const Controller ctl(sc.controller, plant, path);
    const PathPoint a = path.at(1.1);
    State y = State::Zero();
    y[kX1] = a.x - 0.08 * std::sin(a.gamma);
    y[kX2] = a.y + 0.08 * std::cos(a.gamma);
    y[kTheta] = a.gamma + 0.2 - kPi / 2;
    y[kVn] = 0.048;
    y[kOmega] = 0.01;
    y.segment<3>(kMu1) << 3e-4, -2e-4, 5e-4;
    const Projection pr = path.project(y[kX1], y[kX2], 1.1, 0, 1.0);
    const ControlOutput c0 = ctl.evaluate(y, pr.branch, pr.s);
    const Vec5 qd = plant.qdot(y);
    const double h = 1e-5;
    State yp = y, ym = y;
    yp.head<5>() += h * qd;
    ym.head<5>() -= h * qd;
    const ControlOutput cp = ctl.evaluate(yp, pr.branch, pr.s);
    const ControlOutput cm = ctl.evaluate(ym, pr.branch, pr.s);
    EXPECT_NEAR(c0.dvn_c, (cp.vn_c - cm.vn_c) / (2 * h), 1e-9) << kind;
    EXPECT_NEAR(c0.domega_c, (cp.omega_c - cm.omega_c) / (2 * h), 1e-9) << kind;
  }
}

// Conformance: every state of controller_vectors.json.
TEST(Controller, ReproducesReferenceVectors) {
  const auto root = test::load_json("controller_vectors.json");
  int n = 0;
  for (const auto& item : root.get_child("vectors")) {
    const auto& v = item.second;
    Scenario sc = test::scenario_from_keys(v.get_child("keys"));
    std::string why;
    const Path path = *build_path(sc, why);
    const Plant plant(sc.robot, sc.contact);
    const Controller ctl(sc.controller, plant, path);
    State y;
    const char* names[] = {"x1", "x2", "theta", "phi1", "phi2", "vn", "omega", "mu1", "mu2", "mu3"};
    for (int i = 0; i < 10; ++i) y[i] = v.get_child("state").get<double>(names[i]);
    const auto& ex = v.get_child("expected");
    const double s_exp = ex.get<double>("s");
    const Projection pr = path.project(y[kX1], y[kX2], s_exp + 0.3, 0, 1.0);
    const ControlOutput c = ctl.evaluate(y, pr.branch, pr.s);
    const std::string tag = std::string(path_kind_name(sc.path.kind)) + " #" + std::to_string(n);
    auto near = [&](const char* key, double got, double rel) {
      const double e = ex.get<double>(key);
      EXPECT_NEAR(got, e, rel * std::max(1.0, std::abs(e))) << tag << " " << key;
    };
    near("s", pr.s, 1e-10);
    near("d", c.d, 1e-10);
    near("alpha", c.alpha, 1e-10);
    near("kappa", c.kappa, 1e-10);
    near("e2", c.e2, 1e-10);
    near("e3", c.e3, 1e-10);
    near("vn_c", c.vn_c, 1e-10);
    near("omega_c", c.omega_c, 1e-10);
    // Finite-difference values in the reference: relative 1e-7 plus a floor.
    auto near_fd = [&](const char* key, double got) {
      const double e = ex.get<double>(key);
      EXPECT_NEAR(got, e, 1e-7 * std::abs(e) + 1e-10) << tag << " " << key;
    };
    near_fd("d_dt_vn_c", c.dvn_c);
    near_fd("d_dt_omega_c", c.domega_c);
    near_fd("u1", c.u1);
    near_fd("u2", c.u2);
    // At ε = 0 the plant's slip rows are algebraic: the rigid model's (q', v')
    // hold with μ = μ̄, the slip the constraint force corresponds to.
    if (sc.contact.eps == 0) y.segment<3>(kMu1) = plant.quasi_steady_slip(y, Vec2(c.u1, c.u2));
    State f;
    plant.rhs(y, Vec2(c.u1, c.u2), f);
    int i = 0;
    for (const auto& e : ex.get_child("ydot")) {
      double got = f[i];
      if (i >= 7) got /= sc.contact.eps;  // f holds ε μ̇
      const double want = e.second.get_value<double>();
      EXPECT_NEAR(got, want, 1e-7 * std::abs(want) + 1e-10) << tag << " ydot[" << i << "]";
      ++i;
    }
    EXPECT_EQ(i, sc.contact.eps == 0 ? 7 : 10) << tag;
    ++n;
  }
  EXPECT_EQ(n, 20);
}
