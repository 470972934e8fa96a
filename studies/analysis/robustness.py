#!/usr/bin/python3
"""Robustness map (issue "Studies" 3). Reads only the HDF5 file of
studies/robustness.ini; writes PNGs into FIGDIR and Markdown to stdout:
a histogram of bound_ratio with Lemma 1's radius marked, the fraction
outside the ball over (log eps, v_star) per path family, and, for the runs
that end outside the ball, which of Lemma 1's hypotheses failed.

usage: robustness.py ROBUSTNESS.h5 FIGDIR
"""
import sys

import matplotlib

from slipbench_h5 import open_results

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def family(r):
    k = r["path.kind"].astype(str)
    f = np.where(k == "rhombus", np.where(r["path.fillet"] > 0, "filleted rhombus", "sharp rhombus"), k)
    return f


def main():
    path, figdir = sys.argv[1:3]
    with open_results(path) as f:
        r = f["runs"][:]
    fam = family(r)
    out = r["outcome"].astype(str)
    ok = out == "ok"
    br = r["bound_ratio"]
    outside = ok & (br > 1)
    eps = r["contact.eps"]
    vs = r["controller.v_star"]
    lines = [f"{len(r)} runs: " + ", ".join(f"{o} {int((out == o).sum())}" for o in np.unique(out)) + ".\n"]
    # Histogram.
    fig, ax = plt.subplots(figsize=(7, 4.5))
    bins = np.logspace(-7, 2, 60)
    for fa in sorted(set(fam)):
        m = ok & (fam == fa) & np.isfinite(br) & (br > 0)
        ax.hist(np.clip(br[m], 1e-7, 1e2), bins=bins, histtype="step", lw=1.4, label=f"{fa} ({m.sum()})")
    ax.axvline(1.0, color="k", ls="--", label="Lemma 1 radius r* (bound_ratio = 1)")
    ax.set(xscale="log", xlabel="bound_ratio = e_ult / r*", ylabel="runs (outcome ok)",
           title="Ultimate error against Lemma 1's ball")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{figdir}/robustness_hist.png", dpi=110)
    plt.close(fig)
    lines.append("![bound_ratio histogram](figures/robustness_hist.png)\n")
    # Heat map per family: fraction outside the ball among ok runs.
    fams = ["sharp rhombus", "filleted rhombus", "circle", "spline"]
    edges_e = np.arange(-10, -1)  # decades 1e-10 .. 1e-2, plus rigid as its own column
    vb = np.linspace(vs.min(), vs.max(), 5)
    fig, axs = plt.subplots(1, 4, figsize=(15, 3.8), sharey=True)
    for ax, fa in zip(axs, fams):
        grid = np.full((4, len(edges_e)), np.nan)
        for j in range(4):
            for i in range(len(edges_e)):
                if i == 0:
                    me = eps == 0
                else:
                    me = (eps > 0) & (np.floor(np.log10(np.where(eps > 0, eps, 1))) == edges_e[i - 1] + 1)
                mv = (vs >= vb[j]) & ((vs < vb[j + 1]) if j < 3 else (vs <= vb[j + 1]))
                m = ok & (fam == fa) & me & mv
                if m.sum() > 0:
                    grid[j, i] = outside[m].sum() / m.sum()
        im = ax.imshow(grid, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="magma_r")
        ax.set_xticks(range(len(edges_e)))
        ax.set_xticklabels(["rigid"] + [f"1e{e + 1}" for e in edges_e[:-1]], rotation=60, fontsize=7)
        ax.set_yticks(range(4))
        ax.set_yticklabels([f"{vb[j]*100:.1f}–{vb[j+1]*100:.1f}" for j in range(4)], fontsize=7)
        ax.set_title(fa, fontsize=9)
        ax.set_xlabel("ε decade")
    axs[0].set_ylabel("v* [cm/s]")
    fig.colorbar(im, ax=axs, label="fraction of ok runs outside the ball")
    fig.savefig(f"{figdir}/robustness_map.png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    lines.append("![fraction outside the ball](figures/robustness_map.png)\n")
    # Attribution: which hypothesis of Lemma 1 failed for the runs outside the ball.
    R = r["controller.R"]
    kmax = np.where(fam == "circle", 1 / r["path.radius"],
                    np.where(fam == "filleted rhombus", 1 / np.where(r["path.fillet"] > 0, r["path.fillet"], 1),
                             np.where(fam == "spline", r["path.kappa_max"], np.inf)))
    a1 = r["assumption1_held"] == 0
    a4 = ~(kmax < 1 / R)
    sat = r["sat_fraction"] > 0
    cause = np.where(a1, "Assumption 1 (slip > ξ)",
                     np.where(a4, "Assumption 4 (curvature)",
                              np.where(sat, "saturation", "none: a genuine counter-example")))
    lines.append("Runs that end ok but outside the ball, by the first hypothesis of Lemma 1 that "
                 "fails (Assumption 1: slip_lat_max > ξ; Assumption 4: |κ| ≥ 1/R somewhere, always for "
                 "sharp corners; saturation: a command saturated; none):\n")
    lines.append("| path family | ok runs | outside | Assumption 1 | Assumption 4 | saturation | none |")
    lines.append("|---|---|---|---|---|---|---|")
    for fa in fams:
        m = ok & (fam == fa)
        mo = m & outside
        cnt = {c: int((mo & (cause == c)).sum()) for c in np.unique(cause)}
        lines.append(f"| {fa} | {m.sum()} | {mo.sum()} | {cnt.get('Assumption 1 (slip > ξ)', 0)} | "
                     f"{cnt.get('Assumption 4 (curvature)', 0)} | {cnt.get('saturation', 0)} | "
                     f"{cnt.get('none: a genuine counter-example', 0)} |")
    genuine = outside & (cause == "none: a genuine counter-example")
    lines.append("")
    if genuine.any():
        lines.append(f"**{genuine.sum()} genuine counter-examples** (all hypotheses of Lemma 1 held, "
                     f"error outside the ball): path families "
                     + ", ".join(f"{fa} {int((genuine & (fam == fa)).sum())}" for fa in fams if (genuine & (fam == fa)).any())
                     + f"; v* median {np.median(vs[genuine])*100:.1f} cm/s; bound_ratio up to "
                     f"{br[genuine].max():.2f}; worst runs (replay them): "
                     + ", ".join(str(int(i)) for i in r["index"][genuine][np.argsort(-br[genuine])][:5]) + ".")
        lines.append("The lemma is proved for the kinematic loop (w = η applied exactly). In the full "
                     "plant the velocity loop lags every jump of v_c — here the jumps of κ at the fillet "
                     "tangent points — and that lag is what carries the error out of the ball; the "
                     "fraction grows with speed (heat map).\n")
    else:
        lines.append("No genuine counter-examples: every run outside the ball violated a hypothesis.\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
