#!/usr/bin/python3
"""eps scan (issue "Studies" 2, the paper's Fig. 3): cost per simulation and
outcome against eps for each integrator of the file (the study's: rodas5p,
the default, rosenbrock and sundials), per speed and path family. Reads
only the HDF5 file of studies/eps_scan.ini; writes a PNG into FIGDIR and
Markdown to stdout.

usage: eps_scan.py EPS_SCAN.h5 FIGDIR
"""
import sys

import matplotlib

from slipbench_h5 import open_results

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main():
    path, figdir = sys.argv[1:3]
    with open_results(path) as f:
        r = f["runs"][:]
    eps = r["contact.eps"]
    plot_eps = np.where(eps > 0, eps, 1e-17)  # rigid drawn at 1e-17
    integ = r["sim.integrator"].astype(str)
    out = r["outcome"].astype(str)
    fam = np.where(r["path.fillet"] > 0, "filleted rhombus", "sharp rhombus")
    speeds = sorted(set(r["controller.v_star"]))
    # The study's integrators, the default first; any other in the file after.
    order = ["rodas5p", "rosenbrock", "sundials"]
    integs = [i for i in order if i in set(integ)] + sorted(set(integ) - set(order))
    markers = dict(zip(integs, "o^sDv"))
    fig, axs = plt.subplots(2, 2, figsize=(12, 8), sharex=True)
    lines = []
    spread = {}  # per integrator: the largest slowest/median CPU ratio of a series
    for col, fa in enumerate(["sharp rhombus", "filleted rhombus"]):
        for v in speeds:
            for k, ig in enumerate(integs):
                mk = markers.get(ig, "x")
                m = (fam == fa) & np.isclose(r["controller.v_star"], v) & (integ == ig)
                if not m.any():
                    continue
                o = np.argsort(eps[m])
                axs[0, col].loglog(plot_eps[m][o], 1e3 * r["cpu_seconds"][m][o], mk + "-", ms=3, lw=0.8,
                                   label=f"{ig}, v* = {v*100:.2f} cm/s")
                ok = out[m][o] == "ok"
                y = np.where(ok, 1, 0) + 0.05 * k + (0.2 if v == speeds[-1] else 0)
                axs[1, col].semilogx(plot_eps[m][o], y, mk, ms=3, label=f"{ig}, v* = {v*100:.2f}")
                cpu = r["cpu_seconds"][m]
                soft = r["cpu_seconds"][m & (eps > 0)]
                if soft.size:
                    spread[ig] = max(spread.get(ig, 0.0), soft.max() / np.median(soft))
                lines.append(f"| {fa} | {v*100:.2f} | {ig} | {int((m & (out == 'ok')).sum())}/{int(m.sum())} | "
                             f"{1e3*np.median(cpu):.1f} | {1e3*cpu.max():.1f} | "
                             + ", ".join(f"{k2} {int((out[m] == k2).sum())}" for k2 in np.unique(out[m])) + " |")
        axs[0, col].set(title=f"{fa}, k_v = 1", ylabel="CPU per run [ms]")
        axs[1, col].set(xlabel="ε (rigid at 1e-17)", ylabel="outcome ok (1) / not (0), offset per series")
        axs[0, col].grid(True, which="both", alpha=0.3)
        axs[0, col].axvline(9e-11, color="grey", ls=":", lw=1)
        axs[1, col].axvline(9e-11, color="grey", ls=":", lw=1)
    axs[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(f"{figdir}/eps_scan.png", dpi=110)
    plt.close(fig)
    print("| path | v* (cm/s) | integrator | ok runs | median CPU (ms) | max CPU (ms) | outcomes |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(lines))
    print("\n![eps scan](figures/eps_scan.png)\n")

    # Every sentence below is computed from the file.
    def outcomes_of(fa, ig):
        m = (fam == fa) & (integ == ig)
        return sorted(zip(np.round(r["controller.v_star"][m], 12), eps[m], out[m]))
    agree = {fa: all(outcomes_of(fa, ig) == outcomes_of(fa, integs[0]) for ig in integs[1:])
             for fa in ("sharp rhombus", "filleted rhombus")}
    numeric = np.isin(out, ["integrator_failure", "step_limit", "nonfinite"])
    pos = eps > 0
    decades = np.log10(eps[pos].max() / eps[pos].min()) if pos.any() else 0.0
    sharp_ok = int(((fam == "sharp rhombus") & (out == "ok")).sum())
    soft_left = eps[(fam == "filleted rhombus") & (out == "left_tube")]
    names = ", ".join(integs)
    all_of = {1: "the one integrator", 2: "the two integrators",
              3: "the three integrators"}.get(len(integs), f"the {len(integs)} integrators")
    text = (f"The dotted line is the paper's ε* = 9e-11. Integrators: {names}. Across the "
            f"{decades:.1f} decades of ε > 0 the slowest run of a series (path, speed, integrator) "
            "takes at most " + ", ".join(f"{spread[ig]:.1f}× ({ig})" for ig in integs if ig in spread)
            + " the series' median; "
            + ("no run fails numerically (integrator_failure, step_limit or nonfinite) anywhere in the scan."
               if not numeric.any() else
               f"{int(numeric.sum())} runs fail numerically (integrator_failure, step_limit or nonfinite).")
            + (f" On the filleted rhombus the runs that leave the tube have ε ≥ {soft_left.min():.0e}."
               if soft_left.size else ""))
    if sharp_ok == 0:
        text += (" On the sharp rhombus (k_v = 1) no run is ok at any ε: at the vertex the law is singular "
                 "(γ undefined at p = V, cos α → 0)")
    else:
        text += f" On the sharp rhombus (k_v = 1) {sharp_ok} runs are ok"
    if agree["sharp rhombus"]:
        text += (f"; {all_of} agree on the outcome of every sharp run"
                 + (" and of every filleted one." if agree["filleted rhombus"] else ", not on every filleted one."))
    else:
        # Which way the sharp runs end, per integrator, as counted.
        sharp = fam == "sharp rhombus"
        ends = "; ".join(f"{ig}: " + ", ".join(f"{o} {int((out[sharp & (integ == ig)] == o).sum())}"
                                             for o in np.unique(out[sharp & (integ == ig)]))
                         for ig in integs)
        text += (f"; {all_of} do not agree on every sharp run's outcome ({ends})"
                 + ("; they agree on every filleted run." if agree["filleted rhombus"] else
                    ", nor on every filleted one."))
    print(text)


if __name__ == "__main__":
    main()
