"""Reference trajectories for MODEL 3b (friction-limited contact), 6b (the
controller's model) and 6c (sampled-data control, noise-free), made by the
oracle, for comparison with slipbench:

  tests/data/oracle/realism_trajectories.json

a dict name -> {keys, keys_used, output_dt, rtol, atol, t_end, t, x1, x2, theta,
u1, u2, [x1_meas, x2_meas, theta_meas for sampled runs], [friction_use_max],
[beyond_peak_fraction], summary, integration, accuracy}:

- keys: the study keys to give slipbench (`--set k=v` each), sim.t_end,
  sim.output_dt, sim.rtol and sim.atol included; everything else at the
  docs/INTERFACE.md defaults;
- keys_used: every key as the run used it (the /runs "study key as used"
  values: unset hats resolved to the robot's values, vn_max to 5 v*; null for
  unset keys, controller.rate null = continuous);
- friction_use_max, beyond_peak_fraction: only where defined (MODEL 3b);
- accuracy: the same run at rtol 1e-10 / atol 1e-12, its largest pose and
  torque differences from the stored samples.

Run: /usr/bin/python3 tests/oracle/make_realism_reference.py [--no-accuracy] [NAME ...]
"""

import json
import math
import os
import sys
import time

import numpy as np

import oracle

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "data", "oracle", "realism_trajectories.json")
RTOL, ATOL, OUTPUT_DT = 1e-9, 1e-11, 0.05
ACC_RTOL, ACC_ATOL = 1e-10, 1e-12

LIGHT = {"robot.m": 20.0, "robot.Ic": 0.8, "robot.Iw": 0.02}          # the heavy robot: the defaults
CIRCLE = {"path.kind": "circle", "path.radius": 1.5, "controller.R": 1.2}
RHOMBUS = {"path.kind": "rhombus", "path.diag1": 6.28, "path.diag2": 6.28, "path.fillet": 0.5,
           "controller.R": 0.45}


def cases():
    c = {}
    # MODEL 3b: saturating contact laws.
    c["light_tanh_circle_soft_pena2014"] = dict(LIGHT, **CIRCLE, **{
        "controller.law": "pena2014", "controller.v_star": 0.8, "initial.d0": 0.1, "initial.alpha0": 0.1,
        "contact.eps": 1e-2, "contact.model": "tanh", "contact.mu": 0.05, "sim.t_end": 5})
    c["light_magic_circle_stiff_samson_beyond_peak"] = dict(LIGHT, **CIRCLE, **{
        "controller.law": "samson", "controller.v_star": 0.8, "initial.d0": 0.3, "initial.alpha0": 0.4,
        "contact.eps": 1e-3, "contact.model": "magic", "contact.mu": 0.05, "sim.t_end": 5})
    c["heavy_tanh_rhombus_kanayama"] = dict(RHOMBUS, **{
        "controller.law": "kanayama", "controller.v_star": 0.5, "initial.d0": 0.05, "initial.alpha0": 0.05,
        "contact.eps": 1e-5, "contact.model": "tanh", "contact.mu": 0.1, "sim.t_end": 6})
    c["heavy_magic_circle_samson"] = dict(CIRCLE, **{
        "controller.law": "samson", "controller.v_star": 0.8, "initial.d0": 0.1, "initial.alpha0": 0.1,
        "contact.eps": 1e-4, "contact.model": "magic", "contact.mu": 0.05, "contact.C": 1.7,
        "contact.axle_load": 0.9, "sim.t_end": 5})
    # MODEL 6b: model mismatch.
    c["light_hats_plus30_circle_pena2014"] = dict(LIGHT, **CIRCLE, **{
        "controller.law": "pena2014", "controller.v_star": 0.5, "initial.d0": 0.15, "initial.alpha0": 0.2,
        "contact.eps": 1e-2, "controller.m_hat": 26.0, "controller.Ic_hat": 1.04, "controller.Iw_hat": 0.026,
        "sim.t_end": 4})
    c["heavy_mhat_minus30_rhombus_kanayama"] = dict(RHOMBUS, **{
        "controller.law": "kanayama", "controller.v_star": 0.5, "initial.d0": 0.05, "initial.alpha0": 0.05,
        "contact.eps": 1e-5, "controller.m_hat": 700.0, "sim.t_end": 6})
    # MODEL 6c: sampled-data control, noise-free.
    c["light_rate20_delay0_circle_rigid_samson"] = dict(LIGHT, **CIRCLE, **{
        "controller.law": "samson", "controller.v_star": 0.5, "initial.d0": 0.15, "initial.alpha0": 0.2,
        "contact.eps": 0.0, "controller.rate": 20.0, "controller.delay": 0, "sim.t_end": 4})
    c["light_rate20_delay1_rhombus_stiff_pena2014"] = dict(LIGHT, **RHOMBUS, **{
        "controller.law": "pena2014", "controller.v_star": 0.5, "initial.d0": 0.05, "initial.alpha0": 0.05,
        "contact.eps": 1e-3, "controller.rate": 20.0, "controller.delay": 1, "sim.t_end": 6})
    c["heavy_rate100_delay0_circle_rigid_kanayama"] = dict(CIRCLE, **{
        "controller.law": "kanayama", "controller.v_star": 0.5, "initial.d0": 0.15, "initial.alpha0": 0.2,
        "contact.eps": 0.0, "controller.rate": 100.0, "controller.delay": 0, "sim.t_end": 4})
    c["heavy_rate100_delay1_rhombus_soft_samson"] = dict(RHOMBUS, **{
        "controller.law": "samson", "controller.v_star": 0.5, "initial.d0": 0.05, "initial.alpha0": 0.05,
        "contact.eps": 1e-4, "controller.rate": 100.0, "controller.delay": 1, "sim.t_end": 5.5})
    # All three together.
    c["light_magic_rate20_delay1_mhat_circle_kanayama"] = dict(LIGHT, **CIRCLE, **{
        "controller.law": "kanayama", "controller.v_star": 0.8, "initial.d0": 0.1, "initial.alpha0": 0.1,
        "contact.eps": 1e-3, "contact.model": "magic", "contact.mu": 0.06, "controller.rate": 20.0,
        "controller.delay": 1, "controller.m_hat": 14.0, "sim.t_end": 4})
    for keys in c.values():
        keys.update({"sim.output_dt": OUTPUT_DT, "sim.rtol": RTOL, "sim.atol": ATOL})
    return c


def clean(v):
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return None if not math.isfinite(v) else float(v)
    return v


def keys_used(cl):
    """Every study key as the run used it (docs/INTERFACE.md /runs "as used")."""
    return {k: clean(cl.p[k]) for k in oracle.DEFAULTS}


SUMMARY = ["outcome", "t_reached", "d_max", "d_ult", "corner_dev", "slip_lat_max", "slip_max",
           "assumption1_held", "sat_fraction", "u_max", "bound_ratio", "envelope_ratio",
           "friction_use_max", "beyond_peak_fraction", "controller.rate", "controller.delay",
           "sensor.position_sigma", "sensor.heading_sigma"]


def run(keys, rtol, atol):
    cl = oracle.ClosedLoop(keys)
    t0 = time.time()
    tr, s = cl.simulate(rtol=rtol, atol=atol)
    return cl, tr, s, time.time() - t0


def main(argv):
    accuracy = "--no-accuracy" not in argv
    names = [a for a in argv if not a.startswith("--")]
    all_cases = cases()
    data = {}
    if names and os.path.exists(OUT):
        data = json.load(open(OUT))
    t_all = time.time()
    for name, keys in all_cases.items():
        if names and name not in names:
            continue
        cl, tr, s, wall = run(keys, RTOL, ATOL)
        entry = {"keys": keys, "keys_used": keys_used(cl), "output_dt": OUTPUT_DT, "rtol": RTOL, "atol": ATOL,
                 "t_end": keys["sim.t_end"]}
        cols = ["t", "x1", "x2", "theta", "u1", "u2"] + (oracle.MEAS_COLUMNS if cl.sampled else [])
        for c in cols:
            entry[c] = [float(v) for v in tr[c]]
        for m in ("friction_use_max", "beyond_peak_fraction"):
            if not math.isnan(s[m]):
                entry[m] = s[m]
        entry["summary"] = {k: clean(s[k]) for k in SUMMARY}
        entry["integration"] = {k: clean(s[k]) for k in ("steps", "segments", "rhs_evals")}
        line = (f"{name}: {s['outcome']}, t_reached {s['t_reached']:.3g}, steps {s['steps']}, "
                f"segments {s['segments']}, d_max {s['d_max']:.4f}, u_max {s['u_max']:.4g}, "
                f"friction_use_max {s['friction_use_max']:.4g}, beyond_peak {s['beyond_peak_fraction']:.4g}, "
                f"{wall:.1f} s")
        if accuracy:
            _, tr2, s2, wall2 = run(keys, ACC_RTOL, ACC_ATOL)
            n = min(len(tr["t"]), len(tr2["t"]))
            dpos = max(float(np.max(np.abs(tr[c][:n] - tr2[c][:n]))) for c in ("x1", "x2"))
            dth = float(np.max(np.abs(tr["theta"][:n] - tr2["theta"][:n])))
            du = max(float(np.max(np.abs(tr[c][:n] - tr2[c][:n]))) for c in ("u1", "u2"))
            entry["accuracy"] = {"rtol": ACC_RTOL, "atol": ACC_ATOL, "max_position_diff_m": dpos,
                                 "max_theta_diff_rad": dth, "max_torque_diff_Nm": du,
                                 "friction_use_max": clean(s2["friction_use_max"]),
                                 "beyond_peak_fraction": clean(s2["beyond_peak_fraction"])}
            line += f"; at rtol {ACC_RTOL:g}: position {dpos:.1e} m, theta {dth:.1e}, u {du:.1e} ({wall2:.1f} s)"
        print(line, flush=True)
        data[name] = entry
    with open(OUT, "w") as f:
        json.dump(data, f, indent=None, separators=(",", ":"))
        f.write("\n")
    print(f"wrote {len(data)} cases to {os.path.relpath(OUT)} in {time.time() - t_all:.0f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
