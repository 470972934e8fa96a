import os
"""Each baseline law's own Lyapunov function along its rigid kinematic loop on
a circle (contact.eps = 0, controller.kv = 0, v(0) = v_c: then v = v_c at all
times, MODEL 6), sampled every 0.1 s:

  samson:   V_s = 1/2 k_d d^2 + 1/2 alpha^2,         V_s' = -k_alpha v* alpha^2
  kanayama: V   = 1/2 (e_x^2 + e_y^2) + (1 - cos e_psi)/k_y,
            V'  = -k_x e_x^2 - (v* k_psi / k_y) sin^2 e_psi

Reports the largest increase of V between samples (must be <= rounding) and
the largest gap between V(t_k+1) - V(t_k) and the Simpson integral of V'.
"""

import json

import numpy as np

import oracle

CASES = [
    {"initial.d0": 0.2, "initial.alpha0": 0.15, "controller.v_star": 0.06},
    {"initial.d0": -0.3, "initial.alpha0": -0.4, "controller.v_star": 0.05},
    {"initial.d0": 0.15, "initial.alpha0": 0.6, "controller.v_star": 0.04},
]
BASE = {"path.kind": "circle", "path.radius": 2.5, "controller.R": 2.0, "contact.eps": 0,
        "controller.kv": 0, "sim.t_end": 150}
DT = 0.1


def lyapunov(law, tr, p):
    vs = p["controller.v_star"]
    if law == "samson":
        kd, ka = p["controller.k_d"], p["controller.k_alpha"]
        V = 0.5 * kd * tr["d"] ** 2 + 0.5 * tr["alpha"] ** 2
        Vdot = -ka * vs * tr["alpha"] ** 2
    else:
        kx, ky, kpsi = p["controller.k_x"], p["controller.k_y"], p["controller.k_psi"]
        V = 0.5 * (tr["e_x"] ** 2 + tr["e_y"] ** 2) + (1 - np.cos(tr["e_psi"])) / ky
        Vdot = -kx * tr["e_x"] ** 2 - (vs * kpsi / ky) * np.sin(tr["e_psi"]) ** 2
    return V, Vdot


def main():
    results = {}
    for law in ("samson", "kanayama"):
        for i, case in enumerate(CASES):
            keys = dict(BASE, **case, **{"controller.law": law})
            cl = oracle.ClosedLoop(keys)
            tr, summ = cl.simulate(output_dt=DT, rtol=1e-10, atol=1e-12)
            V, Vdot = lyapunov(law, tr, cl.p)
            inc = np.diff(V)
            # Simpson on each sample interval needs the midpoint: use pairs of intervals.
            simpson = (DT / 3) * (Vdot[:-2:2] + 4 * Vdot[1:-1:2] + Vdot[2::2])
            gap = np.max(np.abs((V[2::2] - V[:-2:2]) - simpson))
            speed_err = float(np.max(np.abs(tr["vn"] - tr["vn_c"]) + np.abs(tr["omega"] - tr["omega_c"])))
            res = {"keys": keys, "V0": float(V[0]), "V_end": float(V[-1]),
                   "max_increase": float(np.max(inc)), "non_increasing": bool(np.max(inc) <= 1e-13),
                   "max_gap_vs_integral_of_Vdot": float(gap), "max_|v - v_c|": speed_err,
                   "sat_fraction": summ["sat_fraction"], "outcome": summ["outcome"]}
            results[f"{law}_{i}"] = res
            print(f"{law} case {i} {case}: V {V[0]:.4e} -> {V[-1]:.4e}, max increase {np.max(inc):.2e}, "
                  f"|dV - int V'| {gap:.1e}, |v - v_c| {speed_err:.1e}, sat {summ['sat_fraction']}, "
                  f"{'non-increasing' if res['non_increasing'] else 'INCREASES'}")
    with open(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "oracle", "lyapunov_check.json"), "w") as f:
        json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
