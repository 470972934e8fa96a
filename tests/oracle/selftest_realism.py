"""Checks of the oracle's MODEL 3b (friction-limited contact), 6b (the
controller's model) and 6c (sampled-data control, delay, sensor noise).

Run: /usr/bin/python3 selftest_realism.py   (one line per check, exits 1 on a failure;
about a minute on two cores)
"""

import math
import sys
import time

import numpy as np
from scipy.integrate import Radau, solve_ivp

import oracle
from oracle import ClosedLoop

FAILED = []
RESULTS = {}

# A light robot on a circle, fast enough that a low friction coefficient saturates.
LIGHT = {"robot.m": 20.0, "robot.Ic": 0.8, "robot.Iw": 0.02}
CIRCLE = {"path.kind": "circle", "path.radius": 1.5, "controller.R": 1.2}
MOVING = {"controller.v_star": 0.5, "initial.d0": 0.15, "initial.alpha0": 0.2}


def report(name, value, limit, fmt=".3e"):
    ok = value <= limit
    print(f"{'ok  ' if ok else 'FAIL'} {name}: {value:{fmt}} (limit {limit:.0e})")
    RESULTS[name] = value
    if not ok:
        FAILED.append(name)


def check(name, ok, detail=""):
    print(f"{'ok  ' if ok else 'FAIL'} {name}{': ' + detail if detail else ''}")
    if not ok:
        FAILED.append(name)


def pose_diff(a, b):
    n = min(len(a["t"]), len(b["t"]))
    return max(float(np.max(np.abs(a[c][:n] - b[c][:n]))) for c in ("x1", "x2", "theta"))


# -------------------------------------------------------------------------
# (a) MODEL 3b: the laws' shape
# -------------------------------------------------------------------------
def check_contact_laws():
    Fmax, C = 1.0, 1.9
    for model in ("tanh", "magic"):
        g = lambda z: -float(oracle.contact_law(np.array([z]), model, np.array([Fmax]), C)[0])
        h = 1e-6
        slope = (g(h) - g(-h)) / (2 * h)
        report(f"{model}: slope at x = 0 minus 1", abs(slope - 1.0), 1e-9)
        # Third order: (g(z) - z)/z^3 tends to a constant (tanh -1/3, magic -(1/(3C^2) + 1/6)).
        c3 = -1.0 / 3.0 if model == "tanh" else -(1.0 / (3 * C * C) + 1.0 / 6.0)
        worst = 0.0
        for z in (1e-1, 3e-2, 1e-2, 3e-3):
            worst = max(worst, abs((g(z) - z) / z ** 3 - c3) / z ** 2)
        report(f"{model}: (law(z) - z)/z^3 -> {c3:.4f}, error / z^2", worst, 1.0)
        # Dissipative: x F <= 0 for every x; odd.
        zs = np.linspace(-50, 50, 20001)
        F = oracle.contact_law(zs, model, np.full_like(zs, Fmax), C)
        F_neg = oracle.contact_law(-zs, model, np.full_like(zs, Fmax), C)
        check(f"{model}: x F(x) <= 0 and F(-x) = -F(x) on [-50, 50]",
              bool(np.all(zs * F <= 0) and np.array_equal(F_neg, -F)))
    # Magic: peak F_max at x = C tan(pi/(2C)) F_max (2.06 F_max at C = 1.9), tail F_max sin(C pi/2).
    xp = oracle.magic_peak(C)
    g = lambda z: -float(oracle.contact_law(np.array([z]), "magic", np.array([1.0]), C)[0])
    report("magic: peak at x = C tan(pi/2C) F_max has F = F_max", abs(g(xp) - 1.0), 1e-15)
    report("magic: peak position 2.06 F_max at C = 1.9", abs(xp - 2.06), 5e-3)
    check("magic: F falls past the peak", g(xp * 1.01) < g(xp) and g(xp * 0.99) < g(xp))
    report("magic: F(1e9 F_max) -> F_max sin(C pi/2) = 0.156", abs(g(1e9) - math.sin(C * math.pi / 2)), 1e-8)
    # F_max = mu lambda m g (1, 1/2, 1/2).
    r = oracle.Robot(oracle.make_params({"contact.model": "tanh", "contact.eps": 1e-3, "contact.mu": 0.3,
                                         "contact.axle_load": 0.8, "robot.m": 20.0}))
    report("F_max = mu lambda m g (1, 1/2, 1/2)",
           float(np.max(np.abs(r.Fmax - 0.3 * 0.8 * 20.0 * 9.81 * np.array([1, 0.5, 0.5])))), 1e-12)


# -------------------------------------------------------------------------
# Refusals (MODEL 3b, 6c)
# -------------------------------------------------------------------------
def check_refusals():
    bad = [{"contact.model": "tanh"},                                 # eps = 0
           {"contact.model": "magic", "contact.eps": 1e-3, "contact.C": 2.5},
           {"contact.model": "coulomb", "contact.eps": 1e-3},
           {"sensor.position_sigma": 0.01},                          # no rate
           {"controller.delay": 1},
           {"controller.rate": 10, "controller.delay": 1.5},
           {"controller.m_hat": 0.0}]
    refused = 0
    for keys in bad:
        try:
            oracle.make_params(keys)
        except ValueError:
            refused += 1
    check("refusals: rigid friction-limited contact, bad C/model, sensor/delay without rate, bad delay/hat",
          refused == len(bad), f"{refused}/{len(bad)}")


# -------------------------------------------------------------------------
# (b) MODEL 3b: mu -> infinity is the linear law
# -------------------------------------------------------------------------
def check_large_mu():
    base = dict(LIGHT, **CIRCLE, **MOVING, **{"contact.eps": 1e-2, "sim.t_end": 3.0, "sim.output_dt": 0.05})
    lin, _ = ClosedLoop(base).simulate(rtol=1e-9, atol=1e-11)
    for model in ("tanh", "magic"):
        tr, s = ClosedLoop(dict(base, **{"contact.model": model, "contact.mu": 1e9})).simulate(rtol=1e-9, atol=1e-11)
        du = max(float(np.max(np.abs(tr["u1"] - lin["u1"]))), float(np.max(np.abs(tr["u2"] - lin["u2"]))))
        report(f"{model}, mu = 1e9 vs linear: max pose difference", pose_diff(tr, lin), 1e-9)
        report(f"{model}, mu = 1e9 vs linear: max torque difference", du, 1e-9)
        report(f"{model}, mu = 1e9: friction_use_max", s["friction_use_max"], 1e-6)
    # And a low mu does saturate (the laws differ from linear there).
    tr, s = ClosedLoop(dict(base, **{"contact.model": "tanh", "contact.mu": 0.02})).simulate(rtol=1e-8, atol=1e-10)
    check("tanh, mu = 0.02: saturates (friction_use_max > 0.8) and differs from linear",
          s["friction_use_max"] > 0.8 and pose_diff(tr, lin) > 1e-3,
          f"friction_use_max {s['friction_use_max']:.3f}, pose difference {pose_diff(tr, lin):.2e}")


# -------------------------------------------------------------------------
# (c) MODEL 3b: with u = 0 the kinetic energy never increases, for every law
# -------------------------------------------------------------------------
def kinetic(r, y):
    qd = r.qdot(y[2], y[5:7], y[7:10])
    return 0.5 * qd @ r.M @ qd


def check_energy():
    rng = np.random.default_rng(11)
    for model in ("linear", "tanh", "magic"):
        keys = dict(LIGHT, **{"contact.eps": 1e-2, "contact.model": model, "contact.mu": 0.05, "path.kind": "circle"})
        cl = ClosedLoop(keys)
        r = cl.robot
        # Instantaneous: q'^T M q'' <= 0 at random states, slips from tiny to far past the peak.
        worst, beyond = -1.0, 0
        for i in range(400):
            th = rng.uniform(-3, 3)
            v = rng.uniform(-1, 1, 2)
            mu = rng.uniform(-1, 1, 3) * 10.0 ** rng.uniform(-4, 1)
            S, A = r.S(th), r.A(th)
            vdot, mudot = r.accelerations(th, v, mu, np.zeros(2))
            qd = S @ v + r.eps * A @ mu
            qdd = r.dS(th) * qd[2] @ v + S @ vdot + r.eps * (r.dA(th) * qd[2] @ mu + A @ mudot)
            scale = abs(qd @ r.M @ (S @ vdot)) + abs(qd @ r.M @ (r.eps * A @ mudot)) + 1e-300
            worst = max(worst, float(qd @ r.M @ qdd) / scale)
            x, _ = r.contact_terms(th, v, mu)
            beyond += bool(np.any(np.abs(x) > oracle.magic_peak(r.C) * r.Fmax))
        report(f"{model}: u = 0, d/dt kinetic energy <= 0 at 400 states ({beyond} past the magic peak), "
               f"max relative value", max(worst, 0.0), 1e-13)
        # Along a motion: u = 0 from a fast, slipping start, KE at every step end non-increasing.
        cl.u_held = np.zeros(2)
        y = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 1.0, 0.8, 2.0, -3.0, 1.5])
        solver = Radau(cl.rhs_held, 0.0, y, 3.0, rtol=1e-10, atol=1e-12)
        ke = [kinetic(r, y)]
        while solver.status == "running":
            solver.step()
            ke.append(kinetic(r, solver.y))
        ke = np.array(ke)
        rise = float(np.max(np.diff(ke)) / ke[0])
        report(f"{model}: u = 0 run, largest KE rise per step / KE(0) (KE(3 s)/KE(0) = {ke[-1] / ke[0]:.3f})",
               max(rise, 0.0), 1e-10)


# -------------------------------------------------------------------------
# (d) MODEL 6b: hats equal to the true values give the default run exactly
# -------------------------------------------------------------------------
def check_hats():
    base = dict(LIGHT, **CIRCLE, **MOVING, **{"contact.eps": 1e-2, "sim.t_end": 3.0, "sim.output_dt": 0.05})
    a, _ = ClosedLoop(base).simulate(rtol=1e-8, atol=1e-10)
    hats = {"controller.m_hat": 20.0, "controller.Ic_hat": 0.8, "controller.Iw_hat": 0.02}
    b, _ = ClosedLoop(dict(base, **hats)).simulate(rtol=1e-8, atol=1e-10)
    same = all(np.array_equal(a[c], b[c]) for c in oracle.TRAJ_COLUMNS)
    check("hats = true values: continuous run identical bit for bit", same)
    fs = {"controller.rate": 20.0, "contact.eps": 0.0}
    a, _ = ClosedLoop(dict(base, **fs)).simulate(rtol=1e-8, atol=1e-10)
    b, _ = ClosedLoop(dict(base, **fs, **hats)).simulate(rtol=1e-8, atol=1e-10)
    check("hats = true values: sampled rigid run identical bit for bit",
          all(np.array_equal(a[c], b[c]) for c in oracle.TRAJ_COLUMNS))
    # A mismatch changes the torque by the mass ratio at t = 0 (u is linear in M-hat
    # with every hat scaled) and k_v absorbs it: the path error stays small.
    c, s = ClosedLoop(dict(base, **{k: 1.3 * v for k, v in hats.items()})).simulate(rtol=1e-8, atol=1e-10)
    a0, _ = ClosedLoop(base).simulate(rtol=1e-8, atol=1e-10)
    report("hats x1.3: u(0) = 1.3 u_true(0) (relative)",
           abs(c["u1"][0] - 1.3 * a0["u1"][0]) / abs(a0["u1"][0]), 1e-12)
    check("hats x1.3: run ok, differs from the exact model", s["outcome"] == "ok" and pose_diff(c, a0) > 1e-5,
          f"pose difference {pose_diff(c, a0):.2e} m, d_max {s['d_max']:.4f}")


# -------------------------------------------------------------------------
# (e) MODEL 6c: the sampled loop converges to the continuous one as 1/f
# -------------------------------------------------------------------------
def rate_convergence(keys, rates, rtol, atol, label):
    ref, _ = ClosedLoop(keys).simulate(rtol=rtol, atol=atol)
    errs = []
    for f in rates:
        tr, s = ClosedLoop(dict(keys, **{"controller.rate": f})).simulate(rtol=rtol, atol=atol)
        errs.append(float(np.max(np.hypot(tr["x1"] - ref["x1"], tr["x2"] - ref["x2"]))))
    slope = np.polyfit(np.log(rates), np.log(errs), 1)[0]
    print(f"     {label}: rates {rates} Hz, max position error " + ", ".join(f"{e:.3e}" for e in errs)
          + f"; fitted slope {slope:.4f}")
    report(f"{label}: fitted log-log slope of the error vs f, |slope + 1|", abs(slope + 1.0), 0.05)
    RESULTS[f"{label} slope"] = slope
    RESULTS[f"{label} errors"] = errs
    return slope


def check_rate():
    rates = [10, 20, 40, 80, 160]
    rigid = dict(LIGHT, **CIRCLE, **MOVING, **{"contact.eps": 0.0, "sim.t_end": 3.0, "sim.output_dt": 0.05})
    rate_convergence(rigid, rates, 1e-10, 1e-12, "light robot, rigid")
    soft = dict(CIRCLE, **MOVING, **{"contact.eps": 1e-3, "sim.t_end": 2.0, "sim.output_dt": 0.05})
    rate_convergence(soft, [10, 20, 40, 80], 1e-9, 1e-11, "heavy robot, eps = 1e-3")


# -------------------------------------------------------------------------
# (f) MODEL 6c: delay, hold and the left limit at sample times
# -------------------------------------------------------------------------
def check_delay():
    f = 10.0
    base = dict(LIGHT, **CIRCLE, **MOVING, **{"contact.eps": 0.0, "sim.t_end": 1.0, "sim.output_dt": 0.05,
                                              "controller.rate": f})
    runs = {}
    for n in (0, 1, 2, 3):
        cl = ClosedLoop(dict(base, **{"controller.delay": n}))
        tr, s = cl.simulate(rtol=1e-10, atol=1e-12)
        lg = cl.sample_log
        runs[n] = (tr, lg)
        K = len(lg["t"])
        shift = all(np.array_equal(lg["u_applied"][k], lg["u"][max(k - n, 0)]) for k in range(K))
        check(f"delay {n}: applied u on [t_k, t_k+1) is u_(k-{n}) (u_0 while k < {n}), {K} samples", shift)
        # u1, u2 columns: inside (t_k, t_k+1) the applied u_k; at t_k (k >= 1) the left limit.
        ok = True
        for j, t in enumerate(tr["t"]):
            k_in = int(round(t * f))
            at_sample = abs(t * f - k_in) < 1e-9
            k = 0 if j == 0 else (k_in - 1 if at_sample else int(math.floor(t * f)))
            ok &= tr["u1"][j] == lg["u_applied"][k][0] and tr["u2"][j] == lg["u_applied"][k][1]
        check(f"delay {n}: u columns record the held torque, left limit at sample times", bool(ok))
        # The sample times are k/f exactly.
        check(f"delay {n}: t_k = k/f", all(lg["t"][k] == k / f for k in range(K)))
    # Runs with delays n < n' coincide on [0, t_(n+1)] and differ after.
    for n, n2 in ((0, 1), (1, 2), (2, 3)):
        a, b = runs[n][0], runs[n2][0]
        cut = (n + 1) / f
        same = np.all([np.array_equal(a[c][a["t"] <= cut + 1e-12], b[c][b["t"] <= cut + 1e-12])
                       for c in ("x1", "x2", "theta", "vn", "omega")])
        after = pose_diff({c: a[c][a["t"] > cut + 1e-12] for c in ("t", "x1", "x2", "theta")},
                          {c: b[c][b["t"] > cut + 1e-12] for c in ("t", "x1", "x2", "theta")})
        check(f"delays {n} and {n2}: identical up to t_{n + 1} = {cut:.1f} s, differ after",
              bool(same) and after > 0, f"difference after: {after:.2e}")
    # Independent hold check: the plant alone, driven by the logged applied torques
    # (solve_ivp per interval), reproduces the delay-2 trajectory.
    tr, lg = runs[2]
    cl = ClosedLoop(dict(base, **{"controller.delay": 2}))
    y = cl.initial_state()
    worst = 0.0
    for k in range(len(lg["t"])):
        t0, t1 = k / f, min((k + 1) / f, 1.0)
        u = lg["u_applied"][k]

        def rhs(t, yy, u=u):
            vdot, _ = cl.robot.accelerations(yy[2], yy[5:7], None, u)
            return np.concatenate([cl.robot.S(yy[2]) @ yy[5:7], vdot])
        sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=1e-12, atol=1e-13, dense_output=True)
        y = sol.y[:, -1]
        mask = (tr["t"] > t0 + 1e-12) & (tr["t"] <= t1 + 1e-12)
        for j in np.nonzero(mask)[0]:
            yj = sol.sol(tr["t"][j])
            worst = max(worst, abs(yj[0] - tr["x1"][j]), abs(yj[1] - tr["x2"][j]), abs(yj[2] - tr["theta"][j]))
    report("delay 2: plant driven by the logged held torques (DOP853) vs the run, max pose difference", worst, 1e-8)


# -------------------------------------------------------------------------
# MODEL 6c: a given noise sequence
# -------------------------------------------------------------------------
def check_noise():
    f = 20.0
    base = dict(LIGHT, **CIRCLE, **MOVING, **{"contact.eps": 0.0, "sim.t_end": 1.0, "sim.output_dt": 1.0 / f,
                                              "controller.rate": f, "controller.rho_uses_slip": False})
    clean, _ = ClosedLoop(base).simulate(rtol=1e-10, atol=1e-12)
    noisy_keys = dict(base, **{"sensor.position_sigma": 0.01, "sensor.heading_sigma": 0.02})
    zeros, _ = ClosedLoop(noisy_keys).simulate(rtol=1e-10, atol=1e-12, zeta=np.zeros((100, 3)))
    check("zeta = 0 with sigmas > 0: the noise-free run bit for bit",
          all(np.array_equal(clean[c], zeros[c]) for c in oracle.TRAJ_COLUMNS + oracle.MEAS_COLUMNS))
    zeta = np.random.default_rng(5).standard_normal((100, 3))
    cl = ClosedLoop(noisy_keys)
    tr, s = cl.simulate(rtol=1e-10, atol=1e-12, zeta=zeta)
    lg = cl.sample_log
    sig = np.array([0.01, 0.01, 0.02])
    # Given n_k directly (callable) is the same run.
    cl2 = ClosedLoop(noisy_keys)
    tr2, _ = cl2.simulate(rtol=1e-10, atol=1e-12, noise=lambda k: sig * zeta[k])
    check("noise given as n_k (callable) = as zeta scaled by the sigmas, bit for bit",
          all(np.array_equal(tr[c], tr2[c]) for c in oracle.TRAJ_COLUMNS + oracle.MEAS_COLUMNS))
    # Measurement = true state at t_k + n_k; output at t_k holds the previous measurement.
    K = len(lg["t"])
    true_at = {int(round(t * f)): (tr["x1"][j], tr["x2"][j], tr["theta"][j]) for j, t in enumerate(tr["t"])}
    err_meas, err_col = 0.0, 0.0
    for k in range(K):
        n_k = lg["q_meas"][k][:3] - np.array(true_at[k])
        err_meas = max(err_meas, float(np.max(np.abs(n_k - sig * zeta[k]))))
    for j, t in enumerate(tr["t"]):
        k = max(int(round(t * f)) - 1, 0)
        err_col = max(err_col, abs(tr["x1_meas"][j] - lg["q_meas"][k][0]), abs(tr["x2_meas"][j] - lg["q_meas"][k][1]),
                      abs(tr["theta_meas"][j] - lg["q_meas"][k][2]))
    report("noise: q~_k - q(t_k) = (s_p z1, s_p z2, s_th z3)", err_meas, 1e-12)
    report("noise: x1_meas.. at t_k hold q~_(k-1) (left limit), at 0 q~_0", err_col, 0.0)
    # u_k is the computed torque at the measured pose: an independent single-state evaluation.
    cont = {k: v for k, v in noisy_keys.items() if not k.startswith(("sensor.", "controller.rate"))}
    worst = 0.0
    for k in range(0, K, 4):
        st = np.concatenate([lg["q_meas"][k], lg["v_meas"][k]])
        ev = oracle.evaluate_state(cont, st, t=lg["t"][k])
        worst = max(worst, abs(ev["u1"] - lg["u"][k][0]), abs(ev["u2"] - lg["u"][k][1]))
    report("noise: u_k = computed torque at (q~_k, v~_k) (single-state evaluation)", worst, 1e-10)
    check("noise: run ok and differs from the noise-free run", s["outcome"] == "ok" and pose_diff(tr, clean) > 1e-6,
          f"pose difference {pose_diff(tr, clean):.2e}")


if __name__ == "__main__":
    t_start = time.time()
    for fn in (check_contact_laws, check_refusals, check_large_mu, check_energy, check_hats,
               check_rate, check_delay, check_noise):
        t0 = time.time()
        fn()
        print(f"     [{fn.__name__}: {time.time() - t0:.1f} s]")
    print(f"total {time.time() - t_start:.1f} s")
    print("FAILED: " + ", ".join(FAILED) if FAILED else "all checks passed")
    sys.exit(1 if FAILED else 0)
