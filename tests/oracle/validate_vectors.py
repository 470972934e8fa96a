import os
"""Check the oracle against the existing pena2014 reference vectors in
/work/shared/vectors (controller_vectors.json and the p1/p2/p3 trajectories)."""

import json
import sys
import time

import h5py
import numpy as np

import oracle

VEC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data")  # copies of ../shared/vectors


def check_controller_vectors():
    data = json.load(open(f"{VEC}/controller_vectors.json"))
    worst = {}
    names = {"d_dt_vn_c": "dvn_c", "d_dt_omega_c": "domega_c"}
    for i, vec in enumerate(data["vectors"]):
        got = oracle.evaluate_state(vec["keys"], vec["state"])
        for key, ref in vec["expected"].items():
            mine = got[names.get(key, key)]
            ref_a, mine_a = np.atleast_1d(ref), np.atleast_1d(mine)
            if key == "ydot":
                mine_a = mine_a[:len(ref_a)]
            if key == "alpha":
                diff = np.abs(oracle.wrap_float(float(mine_a[0] - ref_a[0])))
            else:
                diff = np.abs(mine_a - ref_a)
            rel = diff / np.maximum(np.abs(ref_a), 1e-300)
            # Mixed measure: absolute for tiny values, relative otherwise.
            err = float(np.max(diff / np.maximum(np.abs(ref_a), 1e-3)))
            w = worst.get(key, (0.0, None, 0.0))
            if err > w[0]:
                worst[key] = (err, i, float(np.max(diff)))
            if key not in worst:
                worst[key] = (err, i, float(np.max(diff)))
    print("controller_vectors.json: max |mine - ref| / max(|ref|, 1e-3) per field (vector index, max abs diff)")
    for key, (err, i, ad) in sorted(worst.items()):
        print(f"  {key:14s} {err:.3e}  (#{i}, abs {ad:.3e})")
    return worst


def check_trajectories(rtol=1e-9, atol=1e-11, which=None):
    meta = json.load(open(f"{VEC}/trajectories.json"))
    results = {}
    for name, case in meta.items():
        if which and name not in which:
            continue
        t0 = time.time()
        cl = oracle.ClosedLoop(case["keys"])
        tr, summ = cl.simulate(output_dt=case["output_dt"], rtol=rtol, atol=atol)
        ref = h5py.File(f"{VEC}/{name}.h5", "r")["trajectory"]
        n = min(len(ref["t"]), len(tr["t"]))
        assert np.allclose(ref["t"][:n], tr["t"][:n])
        dev = {}
        for col in ("x1", "x2", "theta", "s", "d", "alpha", "vn", "omega", "vn_c", "omega_c",
                    "u1", "u2", "mu1", "mu2", "mu3", "e2", "e3"):
            a, b = np.asarray(ref[col][:n]), tr[col][:n]
            diff = np.abs(a - b)
            if col in ("theta", "alpha"):
                diff = np.abs(np.vectorize(oracle.wrap_float)(a - b))
            dev[col] = float(np.max(diff))
        pose = max(dev["x1"], dev["x2"], dev["theta"])
        results[name] = {"pose": pose, "dev": dev, "summary": summ, "ref_summary": case["summary"],
                         "n": n, "n_ref": len(ref["t"]), "wall": time.time() - t0}
        print(f"{name}: samples {n}/{len(ref['t'])}, max pose dev {pose:.3e}  "
              f"({time.time() - t0:.1f} s, {summ['steps']} steps, {summ['branch_switches']} switches, "
              f"check mismatches {summ['projection_check_mismatches']})")
        print("   " + ", ".join(f"{k} {v:.2e}" for k, v in dev.items()))
        for k, v in case["summary"].items():
            mine = summ.get(k)
            print(f"   summary {k}: ref {v}  mine {mine}")
    return results


def p3_start_diagnosis():
    """p3 starts exactly on the spline waypoint P_0, where kappa' jumps: the
    command there differs by J between the last piece and piece 0. The shared
    trajectory behaves as if omega(0) were the mean of the two (its v(0) was
    taken on the last piece and its finite-difference d/dt v_c straddled the
    knot for the first instants, a kick of about J/2). Re-run the oracle with
    omega(0) shifted from piece 0's command by -J/2, -J (last piece), 0."""
    case = json.load(open(f"{VEC}/trajectories.json"))["p3_spline_soft"]
    ref = h5py.File(f"{VEC}/p3_spline_soft.h5", "r")["trajectory"]
    cl = oracle.ClosedLoop(case["keys"])
    y0 = cl.initial_state()
    J = {}
    for br in ((0, 0), (len(cl.path.pieces) - 1, -1)):
        cl.branch = br
        J[br] = cl.command(y0[:5], 0.0)[0][1]
    jump = J[(0, 0)] - J[(len(cl.path.pieces) - 1, -1)]
    print(f"p3: omega_c(0) piece 0 {J[(0, 0)]:.10f}, last piece {J[(len(cl.path.pieces) - 1, -1)]:.10f}, "
          f"shared reference omega(0) {ref['omega'][0]:.10f}")
    for frac in (0.0, -1.0, -0.5):
        run = oracle.ClosedLoop(case["keys"])
        init = run.initial_state

        def shifted():
            y = init()
            y[6] += frac * jump
            return y
        run.initial_state = shifted
        tr, _ = run.simulate(output_dt=0.5, rtol=1e-9, atol=1e-11)
        pose = max(float(np.max(np.abs(tr[c] - ref[c][:]))) for c in ("x1", "x2", "theta"))
        print(f"   omega(0) = omega_c(piece 0) {frac:+.1f} J: max pose dev vs shared p3 {pose:.2e}")


if __name__ == "__main__":
    what = sys.argv[1:] or ["vectors", "p1_circle_rigid", "p2_rhombus_fillet_rigid", "p3_spline_soft"]
    if "vectors" in what:
        check_controller_vectors()
    traj = [w for w in what if w.startswith("p")]
    if traj:
        check_trajectories(which=traj)
    if "p3_spline_soft" in traj:
        p3_start_diagnosis()
