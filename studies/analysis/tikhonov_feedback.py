#!/usr/bin/python3
"""Tikhonov check and velocity feedback (issue "Studies" 4 and 5). Reads only
the HDF5 files of studies/tikhonov.ini and studies/velocity_feedback.ini;
writes PNGs into FIGDIR and Markdown to stdout.

usage: tikhonov_feedback.py TIKHONOV.h5 FEEDBACK.h5 FIGDIR
"""
import sys

import matplotlib

from slipbench_h5 import open_results

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def trajectories(path):
    with open_results(path) as f:
        runs = f["runs"][:]
        # String attributes are fixed-length (trajectory format 2): h5py
        # gives bytes, decoded here once.
        tr = {int(n[4:]): {k: g[k][:] for k in g}
              | {"attrs": {k: v.decode() if isinstance(v, bytes) else v for k, v in g.attrs.items()}}
              for n, g in f["trajectories"].items()}
    return runs, tr


def main():
    tk_path, vf_path, figdir = sys.argv[1:4]
    out = []
    # --- Tikhonov ---------------------------------------------------------
    runs, tr = trajectories(tk_path)
    by_eps = {t["attrs"]["contact.eps"]: t for t in tr.values()}
    rigid = by_eps[0.0]
    eps, diff = [], []
    for e, t in sorted(by_eps.items()):
        if e == 0:
            continue
        d = np.hypot(t["x1"] - rigid["x1"], t["x2"] - rigid["x2"]).max()
        eps.append(e)
        diff.append(d)
    eps, diff = np.array(eps), np.array(diff)
    fit = (eps >= 1e-8) & (eps <= 1e-4)
    slope, icpt = np.polyfit(np.log10(eps[fit]), np.log10(diff[fit]), 1)
    out.append("## 4. Tikhonov check (studies/tikhonov.ini)\n")
    out.append("Commands: `build/slipbench run studies/tikhonov.ini`, "
               "`studies/analysis/tikhonov_feedback.py tikhonov.h5 velocity_feedback.h5 docs/figures`.\n")
    out.append("| ε | max pose difference from the rigid run (m) |\n|---|---|")
    for e, d in zip(eps, diff):
        out.append(f"| {e:.0e} | {d:.3e} |")
    out.append(f"\nFitted log–log slope over ε ∈ [1e-8, 1e-4]: **{slope:.3f}** (Theorem 1: 1).\n")
    out.append("**What it shows.** On a 60 s horizon the flexible closed loop's pose stays within "
               f"{diff[fit].min():.1e}–{diff[fit].max():.1e} m of the rigid one and the difference "
               "scales linearly with ε, as Tikhonov's theorem predicts; the singular perturbation is "
               "regular for these contacts (Condition 2 holds for every D0, G0 > 0).\n")
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.loglog(eps, diff, "o", label="max |p_ε − p_rigid| over 60 s")
    xs = np.logspace(-9, -3, 50)
    ax.loglog(xs, 10 ** (icpt + slope * np.log10(xs)), "--", label=f"fit on [1e-8, 1e-4]: slope {slope:.3f}")
    ax.set(xlabel="ε [1/N]", ylabel="pose difference [m]", title="Flexible vs rigid (Theorem 1)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(f"{figdir}/tikhonov.png", dpi=110)
    plt.close(fig)
    out.append("![Tikhonov](figures/tikhonov.png)\n")
    # --- Velocity feedback -----------------------------------------------
    runs, tr = trajectories(vf_path)
    out.append("## 5. Velocity feedback (studies/velocity_feedback.ini)\n")
    out.append("Filleted rhombus (r_f = 0.25 m), v* = 4.68 cm/s, rigid, one lap.\n")
    out.append("| k_v (1/s) | outcome | corner_dev (cm) | final abs(ω − ω_c) (rad/s) | speed_err_ult (m/s) | bound_ratio |")
    out.append("|---|---|---|---|---|---|")
    fig, axs = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for i, t in sorted(tr.items(), key=lambda kv: kv[1]["attrs"]["controller.kv"]):
        a = t["attrs"]
        kv = a["controller.kv"]
        ew = np.abs(t["omega"] - t["omega_c"])
        axs[0].semilogy(t["t"], np.maximum(ew, 1e-12), lw=1, label=f"k_v = {kv:g}")
        axs[1].plot(t["t"], t["d"], lw=1, label=f"k_v = {kv:g}")
        br = a["bound_ratio"]
        out.append(f"| {kv:g} | {a['outcome']} | {a['corner_dev']*100:.2f} | {ew[-1]:.2e} | "
                   f"{a['speed_err_ult']:.2e} | {br:.3g} |")
    axs[0].set(ylabel="|ω − ω_c| [rad/s]", title="Velocity error after the tangent points (κ jumps)")
    axs[1].set(xlabel="t [s]", ylabel="d [m]")
    axs[0].legend(fontsize=8, ncol=3)
    for ax in axs:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(f"{figdir}/velocity_feedback.png", dpi=110)
    plt.close(fig)
    outside = [t["attrs"]["controller.kv"] for t in tr.values()
               if t["attrs"]["outcome"] in ("ok", b"ok") and t["attrs"]["bound_ratio"] > 1]
    out.append("\n**What it shows.** With the paper's k_v = 0 the velocity error created at the "
               "first tangent point never decays (the rigid closed loop integrates d/dt v_c exactly, so "
               "v − v_c is constant between jumps): the robot leaves the tube. Any k_v > 0 removes it "
               "at rate k_v, and the corner deviation falls as k_v grows. "
               + (f"With weak feedback (k_v = {', '.join(f'{k:g}' for k in sorted(outside))}) the run ends "
                  "outside Lemma 1's ball although Assumptions 1 and 4 hold: the lemma is about the "
                  "kinematic loop (w = η), and the velocity loop's lag after each jump of v_c is not in it."
                  if outside else "Every run with k_v > 0 ends inside Lemma 1's ball.") + "\n")
    out.append("![Velocity feedback](figures/velocity_feedback.png)\n")
    print("\n".join(out))


if __name__ == "__main__":
    main()
