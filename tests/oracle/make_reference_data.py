import os
"""Generate the reference data for the laws samson and kanayama in out/:

  out/law_vectors.json               single states (MODEL 5b, 6)
  out/trajectories.json + out/*.h5   closed-loop runs sampled every 0.5 s
  out/accuracy.json                  the same runs at rtol 1e-10: pose differences

  out/pena2014_trajectories.json + out/pena2014_*.h5
                                     the shared pena2014 cases p1-p3 as the oracle runs them
Run: python3 make_reference_data.py [vectors] [trajectories] [pena2014] [accuracy]
"""

import json
import math
import sys
import time

import h5py
import numpy as np

import oracle

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "oracle")
WAYPOINTS = "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6"
STATE_NAMES = ["x1", "x2", "theta", "phi1", "phi2", "vn", "omega", "mu1", "mu2", "mu3"]
RTOL, ATOL, OUTPUT_DT = 1e-9, 1e-11, 0.5

CIRCLE = {"path.kind": "circle", "path.radius": 2.5, "controller.R": 2.0}
RHOMBUS = {"path.kind": "rhombus", "path.diag1": 6.28, "path.diag2": 6.28, "path.fillet": 0.5,
           "controller.R": 0.45}
SPLINE = {"path.kind": "spline", "path.waypoints": WAYPOINTS, "controller.R": 0.5, "controller.xi": 0.002}


# -------------------------------------------------------------------------
# Single-state vectors
# -------------------------------------------------------------------------
# (law, path keys, other keys, t, s of the robot's foot, d, alpha, speed factor, omega, slip scale)
VECTOR_SPECS = {
    "samson": [
        (CIRCLE, {"contact.eps": 0, "controller.v_star": 0.06, "controller.kv": 0}, 0.0, 9.8, 0.12, 0.17, 1.0, None, 0),
        (CIRCLE, {"contact.eps": 0, "controller.v_star": 0.06, "controller.kv": 1}, 0.0, 4.2, -0.09, -0.21, 1.08, 0.01, 0),
        (CIRCLE, {"contact.eps": 1e-3, "contact.D0": 1.3, "contact.G0": 0.8, "controller.v_star": 0.05,
                  "controller.kv": 1}, 0.0, 12.8, 0.04, 0.29, 0.93, -0.02, 1e-3),
        (RHOMBUS, {"contact.eps": 0, "controller.v_star": 0.04, "controller.kv": 1}, 0.0, 0.95, 0.014, -0.11, 1.1, 0.005, 0),
        (RHOMBUS, {"contact.eps": 1e-5, "controller.v_star": 0.04, "controller.kv": 1}, 0.0, 2.05, 0.10, 0.12, 0.9, 0.03, 1e-3),
        (RHOMBUS, {"contact.eps": 1e-5, "controller.v_star": 0.04, "controller.kv": 1}, 0.0, 10.75, -0.06, 0.05, 1.02, 0.09, 8e-4),
        (SPLINE, {"contact.eps": 1e-4, "controller.v_star": 0.05, "controller.kv": 1}, 0.0, 5.41, 0.006, 0.16, 1.04, 0.02, 1e-3),
        (SPLINE, {"contact.eps": 0, "controller.v_star": 0.05, "controller.kv": 1}, 0.0, 12.34, -0.11, -0.05, 0.97, 0.0, 0),
        (CIRCLE, {"contact.eps": 1e-2, "controller.v_star": 0.08, "controller.kv": 0.5,
                  "controller.rho_uses_slip": "false", "controller.k_d": 2.0, "controller.k_alpha": 3.0},
         0.0, 3.3, -0.07, 0.27, 1.0, -0.04, 1e-3),
    ],
    "kanayama": [
        (CIRCLE, {"contact.eps": 0, "controller.v_star": 0.06, "controller.kv": 0}, 0.0, 0.0, -0.2, 0.15, 1.0, None, 0),
        (CIRCLE, {"contact.eps": 0, "controller.v_star": 0.06, "controller.kv": 1}, 40.0, 2.43, 0.08, -0.12, 1.05, 0.03, 0),
        (CIRCLE, {"contact.eps": 1e-3, "contact.D0": 1.3, "contact.G0": 0.8, "controller.v_star": 0.05,
                  "controller.kv": 1}, 130.0, 6.45, -0.05, 0.2, 0.95, 0.0, 1e-3),
        (CIRCLE, {"contact.eps": 1e-3, "controller.v_star": 0.05, "controller.kv": 1,
                  "controller.k_x": 0.7, "controller.k_y": 2.0, "controller.k_psi": 1.5},
         400.0, 20.0 - 15.707963267948966 - 0.04, 0.07, -0.1, 1.1, 0.02, 7e-4),
        (RHOMBUS, {"contact.eps": 0, "controller.v_star": 0.04, "controller.kv": 1}, 30.0, 1.23, 0.03, 0.08, 1.0, 0.0, 0),
        (RHOMBUS, {"contact.eps": 1e-5, "controller.v_star": 0.04, "controller.kv": 1}, 52.0, 2.05, 0.06, -0.15, 0.9, 0.05, 1e-3),
        (RHOMBUS, {"contact.eps": 1e-5, "controller.v_star": 0.04, "controller.kv": 1,
                   "controller.rho_uses_slip": "false"}, 100.0, 4.03, -0.04, 0.1, 1.05, -0.01, 9e-4),
        (SPLINE, {"contact.eps": 1e-4, "controller.v_star": 0.05, "controller.kv": 1}, 60.0, 3.05, 0.05, 0.1, 1.0, 0.01, 1e-3),
        (SPLINE, {"contact.eps": 0, "controller.v_star": 0.05, "controller.kv": 1}, 200.0, 9.96, -0.08, -0.2, 0.92, -0.03, 0),
    ],
}


def make_state(cl, s, d, alpha, speed, omega, slip, rng):
    """Robot at P(s) + d N(s), heading gamma(s) + alpha; v and mu as given."""
    path = cl.path
    br = path.locate(s)
    (Px, Py), g, _, _ = path.frame(s, br)
    x1, x2 = Px - d * math.sin(g), Py + d * math.cos(g)
    th = g + alpha - math.pi / 2
    vs = cl.p["controller.v_star"]
    mu = rng.uniform(-slip, slip, 3) if slip else np.zeros(3)
    if omega is None:            # v = v_c(q): the start condition of MODEL 4
        cl.branch, cl.anchor = path.project(x1, x2, s, br, 1.0)
        cl.ref_branch = br
        vc = cl.command(np.array([x1, x2, th, 0, 0]), 0.0)[0]
        v = vc
    else:
        v = np.array([vs * speed, omega])
    return np.array([x1, x2, th, 0.3, -0.2, v[0], v[1], *mu])


def make_vectors():
    rng = np.random.default_rng(20240917)
    out = {"about": (
        "Single-state reference values for controller.law = samson and kanayama (MODEL.md 5b) "
        "made by the Python oracle (tests/oracle). keys: study keys (others at INTERFACE.md "
        "defaults); t: time; y: (x1, x2, theta, phi1, phi2, vn, omega, mu1, mu2, mu3) (for "
        "contact.eps = 0 the mu entries are unused and ydot has the 7 entries (q', v')). "
        "Projection (s, d, alpha, kappa) by global nearest-point search with s in the first lap "
        "(metrics only for kanayama). dvn_c, domega_c: d/dt of the saturated command along the "
        "actual motion q' = S v + eps A mu (or S v with controller.rho_uses_slip = false), plus "
        "for kanayama the explicit time part; forward-mode AD, exact to rounding. Kanayama's "
        "reference uses s_r = v* t (s(0) = 0) on the piece containing s_r; x_r, y_r, psi_r, "
        "omega_r are that reference point. e2, e3: MODEL.md 5 from the projection. Expect "
        "agreement to ~1e-12 relative (ydot, u to ~1e-11)."),
        "vectors": []}
    for law, specs in VECTOR_SPECS.items():
        for path_keys, extra, t, s, d, alpha, speed, omega, slip in specs:
            keys = dict(path_keys, **extra, **{"controller.law": law})
            cl = oracle.ClosedLoop(keys)
            y = make_state(cl, s, d, alpha, speed, omega, slip, rng)
            if cl.eps == 0:
                y[7:] = 0.0
            res = oracle.evaluate_state(keys, y, t=t)
            raw_v, raw_w = res["vn_c_raw"], res["omega_c_raw"]
            assert abs(raw_v) < 5 * cl.p["controller.v_star"] and abs(raw_w) < 2, (law, keys, res)
            expected = {k: res[k] for k in ("s", "d", "alpha", "kappa", "vn_c", "omega_c", "dvn_c",
                                            "domega_c", "u1", "u2", "e2", "e3", "ydot")}
            if cl.eps == 0:
                expected["mu_bar"] = res["mu_bar"]
            if law == "kanayama":
                for k in ("e_x", "e_y", "e_psi", "s_r", "x_r", "y_r", "psi_r", "omega_r"):
                    expected[k] = res[k]
            out["vectors"].append({"law": law, "keys": keys, "t": t, "y": [float(v) for v in y],
                                   "state": dict(zip(STATE_NAMES, [float(v) for v in y])),
                                   "expected": expected})
    with open(f"{OUT}/law_vectors.json", "w") as f:
        json.dump(out, f, indent=1)
    print(f"wrote {len(out['vectors'])} vectors to {OUT}/law_vectors.json")


# -------------------------------------------------------------------------
# Closed-loop trajectories
# -------------------------------------------------------------------------
def trajectory_cases():
    cases = {}
    for law in ("samson", "kanayama"):
        L = {"controller.law": law}
        cases[f"{law}_circle_rigid"] = dict(CIRCLE, **L, **{
            "contact.eps": 0, "controller.v_star": 0.06, "controller.kv": 1,
            "initial.d0": -0.2, "initial.alpha0": 0.15, "sim.t_end": 150})
        cases[f"{law}_rhombus_fillet_rigid"] = dict(RHOMBUS, **L, **{
            "contact.eps": 0, "controller.v_star": 0.04, "controller.kv": 1,
            "initial.d0": 0.05, "initial.alpha0": 0.1, "sim.t_end": 150})
        cases[f"{law}_spline_soft"] = dict(SPLINE, **L, **{
            "contact.eps": 1e-4, "controller.v_star": 0.05, "controller.kv": 1,
            "initial.d0": -0.1, "initial.alpha0": 0.1, "sim.t_end": 120})
        cases[f"{law}_circle_soft"] = dict(CIRCLE, **L, **{
            "contact.eps": 1e-3, "controller.v_star": 0.05, "controller.kv": 1,
            "initial.d0": 0.1, "initial.alpha0": -0.1, "sim.t_end": 100})
    return cases


EXTRA_COLUMNS = ["kappa", "dvn_c", "domega_c"]
KANAYAMA_COLUMNS = ["e_x", "e_y", "e_psi", "x_r", "y_r", "psi_r", "omega_r"]
SUMMARY_KEYS = ["outcome", "r_star", "d_star", "e_ult", "bound_ratio", "envelope_ratio", "d_max",
                "d_ult", "d_bound_ratio", "alpha_ult", "speed_err_ult", "slip_lat_max", "slip_max",
                "assumption1_held", "sat_fraction", "u_max", "corner_dev", "t_reached"]


def study_text(name, keys):
    """The keys as a slipbench study file (INI)."""
    sections = {}
    for k, v in keys.items():
        sec, key = k.split(".", 1)
        sections.setdefault(sec, []).append((key, v))
    lines = ["[study]", f"name = {name}"]
    for sec, items in sections.items():
        if sec == "study":
            continue
        lines.append(f"[{sec}]")
        for key, v in items:
            lines.append(f"{key} = {v}")
    return "\n".join(lines) + "\n"


def run_case(keys, rtol, atol):
    cl = oracle.ClosedLoop(keys)
    t0 = time.time()
    tr, summ = cl.simulate(output_dt=OUTPUT_DT, rtol=rtol, atol=atol)
    summ["wall_s"] = time.time() - t0
    return cl, tr, summ


def clean(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (float, np.floating)):
        return None if math.isnan(v) else float(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    return v


def pena2014_cases():
    """The shared pena2014 cases (/work/shared/vectors/trajectories.json), as the oracle computes them."""
    meta = json.load(open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "trajectories.json")))
    return {f"pena2014_{name}": case["keys"] for name, case in meta.items()}


def make_trajectories(cases=None, meta_name="trajectories.json"):
    meta = {}
    cases = trajectory_cases() if cases is None else cases
    for name, keys in cases.items():
        cl, tr, summ = run_case(keys, RTOL, ATOL)
        cols = oracle.TRAJ_COLUMNS + EXTRA_COLUMNS + (KANAYAMA_COLUMNS if "kanayama" in name else [])
        with h5py.File(f"{OUT}/{name}.h5", "w") as f:
            g = f.create_group("trajectory")
            for c in cols:
                g.create_dataset(c, data=np.asarray(tr[c], dtype=np.float64))
            for k in SUMMARY_KEYS:
                v = clean(summ[k])
                g.attrs[k] = v if v is not None else math.nan
            g.attrs["sat_fraction"] = summ["sat_fraction"]
            g.attrs["producer"] = "tests/oracle/oracle.py (Python, scipy Radau, forward AD)"
            f.create_dataset("study", data=study_text(name, keys))
        meta[name] = {"keys": keys, "output_dt": OUTPUT_DT, "rtol": RTOL, "atol": ATOL,
                      "summary": {k: clean(summ[k]) for k in SUMMARY_KEYS},
                      "integration": {k: clean(summ[k]) for k in ("steps", "segments", "branch_switches",
                                                                   "rhs_evals", "projection_check_mismatches")}}
        print(f"{name}: {summ['outcome']}, steps {summ['steps']}, segments {summ['segments']}, "
              f"switches {summ['branch_switches']}, d_max {summ['d_max']:.4f}, d_ult {summ['d_ult']:.2e}, "
              f"bound_ratio {summ['bound_ratio']:.3e}, sat {summ['sat_fraction']}, {summ['wall_s']:.1f} s")
    with open(f"{OUT}/{meta_name}", "w") as f:
        json.dump(meta, f, indent=1)


def make_accuracy():
    """Re-run every case at rtol 1e-10 / atol 1e-12 and compare with the stored data."""
    acc = {}
    for name, keys in {**trajectory_cases(), **pena2014_cases()}.items():
        _, tr, summ = run_case(keys, 1e-10, 1e-12)
        ref = h5py.File(f"{OUT}/{name}.h5", "r")["trajectory"]
        dpos = max(np.max(np.abs(tr["x1"] - ref["x1"][:])), np.max(np.abs(tr["x2"] - ref["x2"][:])))
        dth = np.max(np.abs(tr["theta"] - ref["theta"][:]))
        others = {c: float(np.max(np.abs(tr[c] - ref[c][:]))) for c in
                  ("d", "alpha", "vn", "omega", "u1", "u2", "mu1", "mu2", "mu3")}
        acc[name] = {"max_position_diff_m": float(dpos), "max_theta_diff_rad": float(dth), "other": others}
        print(f"{name}: rtol 1e-9 vs 1e-10: position {dpos:.2e} m, theta {dth:.2e} rad; "
              + ", ".join(f"{k} {v:.1e}" for k, v in others.items()))
    with open(f"{OUT}/accuracy.json", "w") as f:
        json.dump(acc, f, indent=1)


if __name__ == "__main__":
    what = sys.argv[1:] or ["vectors", "trajectories", "pena2014", "accuracy"]
    if "vectors" in what:
        make_vectors()
    if "trajectories" in what:
        make_trajectories()
    if "pena2014" in what:
        make_trajectories(pena2014_cases(), "pena2014_trajectories.json")
    if "accuracy" in what:
        make_accuracy()
