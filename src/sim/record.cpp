// The run's metrics over the output grid and the record assembled from them
// (docs/MODEL.md 8); simulation_internal.hpp lists the driver's files.
#include <algorithm>
#include <cmath>

#include "sim/simulation_internal.hpp"

namespace slipbench::sim_detail {

namespace {

/// max over samples that keeps a NaN: a maximum over samples where the
/// paper's errors are undefined (docs/MODEL.md 5b: NaN under another law) is
/// undefined, not the maximum of the rest.
void max_keep_nan(double& acc, double x) {
  acc = (std::isnan(acc) || std::isnan(x)) ? NAN : std::max(acc, x);
}

}  // namespace

Metrics::Metrics(const Scenario& sc, const Plant& plant, const Path& path, double t_end)
    : sc_(sc),
      plant_(plant),
      t_end_(t_end),
      t_ult_(sc.sim.ult_fraction * t_end),
      s_corner_(path.first_corner_s()) {
  const ControllerParams& c = sc.controller;
  c0_ = std::min(c.k2, c.k3) * c.v_star;
  rho_delta_ = lemma1_rho() * c.delta1;
  saturating_ = plant.contact_law().saturates();
  for (int i = 0; i < 3; ++i) peak_[i] = plant.contact_law().peak(plant.contact_limit(i));
  has_peak_ = std::isfinite(peak_[0]);
}

void Metrics::add(double t, const State& y, const ControlOutput& c, Trajectory* traj,
                  const double* meas) {
  const double e = std::hypot(c.e2, c.e3);
  if (n_ == 0) V0_ = c.V;
  ++n_;
  d_max_ = std::max(d_max_, std::abs(c.d));
  if (t > 0) {
    // Lemma 1 envelope from t = 0: V0 e^(−2c0 t) + (ρδ1/c0)(1 − e^(−2c0 t)).
    const double ex = std::exp(-2.0 * c0_ * t);
    const double env = V0_ * ex + (rho_delta_ / c0_) * (1.0 - ex);
    max_keep_nan(env_ratio_, c.V / env);
  }
  if (t >= t_ult_ - 1e-9 * std::max(1.0, t_end_)) {
    ++n_ult_;
    max_keep_nan(e_ult_, e);
    d_ult_ = std::max(d_ult_, std::abs(c.d));
    alpha_ult_ = std::max(alpha_ult_, std::abs(c.alpha));
    speed_ult_ = std::max(speed_ult_, std::abs(y[kVn] - sc_.controller.v_star));
  }
  if (!std::isnan(s_corner_) && std::abs(c.s - s_corner_) <= sc_.sim.corner_window)
    corner_ = std::max(corner_, std::abs(c.d));
  if (plant_.eps() > 0) {
    const Vec3 sigma = plant_.slip_velocity(y);
    slip_lat_ = std::max(slip_lat_, std::abs(sigma[0]));
    slip_ = std::max(slip_, sigma.norm());
  }
  if (c.sat_v || c.sat_omega) ++n_sat_;
  u_max_ = std::max({u_max_, std::abs(c.u1), std::abs(c.u2)});
  if (saturating_) {
    // docs/MODEL.md 3b: the share of the friction limit used, and whether
    // a component is past the tyre curve's peak.
    const Vec3 x = plant_.contact_load(y);
    bool beyond = false;
    for (int i = 0; i < 3; ++i) {
      const ContactLimit& l = plant_.contact_limit(i);
      // |F_i| = |φ(x_i)|, as Plant::contact_force, without a second x.
      friction_use_ =
          std::max(friction_use_, std::abs(plant_.contact_law().force(x[i], l)) / l.fmax);
      beyond = beyond || std::abs(x[i]) > peak_[i];
    }
    n_beyond_ += beyond;
  }
  if (traj) add_row(t, y, c, *traj, meas);
}

void Metrics::add_row(double t, const State& y, const ControlOutput& c, Trajectory& traj,
                      const double* meas) const {
  const double th = y[kTheta];
  const double L = sc_.robot.L;
  traj.rows.push_back({t,
                       y[0],
                       y[1],
                       y[2],
                       y[3],
                       y[4],
                       y[5],
                       y[6],
                       y[7],
                       y[8],
                       y[9],
                       c.s,
                       c.d,
                       c.alpha,
                       c.e2,
                       c.e3,
                       c.V,
                       c.vn_c,
                       c.omega_c,
                       c.u1,
                       c.u2,
                       y[0] - L * std::sin(th),
                       y[1] + L * std::cos(th),
                       meas ? meas[0] : y[0],
                       meas ? meas[1] : y[1],
                       meas ? meas[2] : y[2]});
}

void Metrics::finish(RunRecord& r) const {
  const ControllerParams& c = sc_.controller;
  r.r_star = lemma1_r_star(c);
  r.d_star = (2.0 * c.R / kPi) * std::atan(kPi * r.r_star / (2.0 * c.R));
  r.e_ult = n_ult_ ? e_ult_ : NAN;
  r.bound_ratio = r.e_ult / r.r_star;
  r.envelope_ratio = n_ > 1 ? env_ratio_ : NAN;
  r.d_max = n_ ? d_max_ : NAN;
  r.d_ult = n_ult_ ? d_ult_ : NAN;
  r.d_bound_ratio = r.d_ult / r.d_star;
  r.alpha_ult = n_ult_ ? alpha_ult_ : NAN;
  r.speed_err_ult = n_ult_ ? speed_ult_ : NAN;
  r.corner_dev = (!std::isnan(s_corner_) && corner_ >= 0) ? corner_ : NAN;
  r.slip_lat_max = slip_lat_;
  r.slip_max = slip_;
  r.assumption1_held = slip_lat_ <= c.xi;
  // The envelope's transient term at the start of the ultimate window, in
  // units of the ball ρδ1/c0: above 1 % the run's bound_ratio may be an
  // unfinished transient rather than the ultimate bound.
  r.transient_ratio = n_ ? V0_ * std::exp(-2.0 * c0_ * t_ult_) / (rho_delta_ / c0_) : NAN;
  r.sat_fraction = n_ ? static_cast<double>(n_sat_) / n_ : NAN;
  r.u_max = n_ ? u_max_ : NAN;
  r.friction_use_max = saturating_ && n_ ? friction_use_ : NAN;
  r.beyond_peak_fraction = has_peak_ && n_ ? static_cast<double>(n_beyond_) / n_ : NAN;
}

void finish_record(RunRecord& rec, const Verdict& verdict, double t, const Metrics& metrics,
                   const Stepper& stepper, const ClosedLoop& sys, Integrator integrator,
                   double cpu0) {
  rec.outcome = verdict.outcome;
  rec.message = verdict.message;
  rec.t_reached = t;
  metrics.finish(rec);
  const IntegratorStats is = stepper.stats();
  rec.steps = is.steps;
  rec.rejected_steps = is.rejected;
  rec.jac_evals = is.jac_evals;
  rec.rhs_evals = integrator != Integrator::kSundials ? sys.rhs_evals() : is.rhs_evals;
  rec.cpu_seconds = thread_cpu_seconds() - cpu0;
}

}  // namespace slipbench::sim_detail
