#!/usr/bin/python3
"""Paper reproduction (issue "Studies" 1): Table 1 beside the paper's, a
figure like its Fig. 4 (reference and the four paths, zoom on the first
corner), slip components like its Fig. 5, and the corner deviation against
fillet radius. Reads only the HDF5 files of studies/paper_table1.ini and
studies/paper_fillet.ini; writes PNGs into FIGDIR and Markdown to stdout.

usage: paper.py TABLE1.h5 FILLET.h5 FIGDIR
"""
import sys

import matplotlib

from slipbench_h5 import open_results

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

PAPER = {0.0234: (1.37, 0.85), 0.0468: (3.88, 3.13), 0.0702: (8.54, 5.22), 0.0936: (18.47, 15.33)}
SPEEDS = sorted(PAPER)


def runs(path):
    with open_results(path) as f:
        r = f["runs"][:]
        trajs = {}
        if "trajectories" in f:
            for name, g in f["trajectories"].items():
                trajs[int(name[4:])] = {k: g[k][:] for k in g} | {"attrs": dict(g.attrs)}
    return r, trajs


def rhombus(d1=6.28, d2=6.28):
    v = np.array([[d1 / 2, 0], [0, d2 / 2], [-d1 / 2, 0], [0, -d2 / 2], [d1 / 2, 0]])
    return v[:, 0], v[:, 1]


def main():
    t1_path, fil_path, figdir = sys.argv[1:4]
    r1, tr1 = runs(t1_path)
    rf, _ = runs(fil_path)
    out = []
    out.append("### Table 1: maximum deviation near the first corner (cm)\n")
    out.append("Sharp rhombus (6.28 m diagonals), paper gains, k_v = 0, one lap. "
               "`corner_dev` = max |d| within 1 m of V1 on the first lap.\n")
    out.append("| v* (cm/s) | paper ε = 0 | slipbench ε = 0 | paper ε = 4e-11 | slipbench ε = 4e-11 | outcome |")
    out.append("|---|---|---|---|---|---|")
    for v in SPEEDS:
        row = {}
        for e in (0.0, 4e-11):
            m = (np.isclose(r1["controller.v_star"], v)) & (r1["contact.eps"] == e)
            row[e] = r1[m][0]
        out.append(f"| {v*100:.2f} | {PAPER[v][0]} | {row[0.0]['corner_dev']*100:.1f} | {PAPER[v][1]} | "
                   f"{row[4e-11]['corner_dev']*100:.1f} | {row[0.0]['outcome'].decode()} at t = "
                   f"{row[0.0]['t_reached']:.0f} s |")
    out.append("")
    # Fig. 4: reference and the four paths (eps = 0), zoom on V1.
    fig, (ax, az) = plt.subplots(1, 2, figsize=(11, 5))
    x, y = rhombus()
    for a in (ax, az):
        a.plot(x, y, "k--", lw=1, label="reference")
    for idx, t in sorted(tr1.items()):
        at = t["attrs"]
        if at["contact.eps"] != 0:
            continue
        lab = f"v* = {at['controller.v_star']*100:.2f} cm/s"
        for a in (ax, az):
            a.plot(t["x1"], t["x2"], lw=1.2, label=lab)
    ax.set(xlabel="x1 [m]", ylabel="x2 [m]", title="Sharp rhombus, k_v = 0, ε = 0 (cf. paper Fig. 4)")
    ax.set_aspect("equal")
    ax.legend(fontsize=8)
    az.set(xlim=(-0.6, 0.6), ylim=(2.6, 3.8), xlabel="x1 [m]", ylabel="x2 [m]",
           title="zoom: first corner V1 = (0, 3.14)")
    az.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(f"{figdir}/paper_fig4.png", dpi=110)
    plt.close(fig)
    # Fig. 5: slip velocities sigma = eps A^T A mu at eps = 4e-11.
    b, r = 1.0, 0.35
    AtA = np.array([[1, 0, 0], [0, 1 + b * b + r * r, b * b - 1], [0, b * b - 1, 1 + b * b + r * r]])
    fig, axs = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for idx, t in sorted(tr1.items()):
        at = t["attrs"]
        if at["contact.eps"] == 0:
            continue
        mu = np.vstack([t["mu1"], t["mu2"], t["mu3"]])
        sig = at["contact.eps"] * AtA @ mu
        for k in range(3):
            axs[k].plot(t["t"], sig[k], lw=1, label=f"v* = {at['controller.v_star']*100:.2f} cm/s")
    for k, name in enumerate(["σ1 lateral", "σ2 wheel 1", "σ3 wheel 2"]):
        axs[k].set_ylabel(f"{name} [m/s]")
    axs[0].set_title("Slip velocities at ε = 4e-11, sharp rhombus, k_v = 0 (cf. paper Fig. 5)")
    axs[-1].set_xlabel("t [s]")
    axs[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{figdir}/paper_fig5.png", dpi=110)
    plt.close(fig)
    # Fillet sweep.
    out.append("### Corner deviation against fillet radius (cm), ε = 0\n")
    fillets = sorted(set(rf["path.fillet"]), reverse=True)
    for kv in (0.0, 1.0):
        out.append(f"k_v = {kv:g}:\n")
        out.append("| fillet (m) | " + " | ".join(f"v* = {v*100:.2f}" for v in SPEEDS) + " |")
        out.append("|---|" + "---|" * len(SPEEDS))
        for fl in fillets:
            cells = []
            for v in SPEEDS:
                m = (rf["path.fillet"] == fl) & (rf["controller.kv"] == kv) & (rf["contact.eps"] == 0) & \
                    np.isclose(rf["controller.v_star"], v)
                row = rf[m][0]
                o = row["outcome"].decode()
                cells.append(f"{row['corner_dev']*100:.2f}" + ("" if o == "ok" else f" ({o})"))
            out.append(f"| {fl:g} | " + " | ".join(cells) + " |")
        out.append("")
    # Largest change from eps = 0 to 4e-11 anywhere in the sweep.
    diff = 0.0
    for row in rf[rf["contact.eps"] == 0]:
        m = (rf["contact.eps"] == 4e-11) & (rf["path.fillet"] == row["path.fillet"]) & \
            (rf["controller.kv"] == row["controller.kv"]) & (rf["controller.v_star"] == row["controller.v_star"])
        diff = max(diff, abs(rf[m][0]["corner_dev"] - row["corner_dev"]))
    out.append(f"Largest change of corner_dev between ε = 0 and ε = 4e-11 over the sweep: {diff:.2e} m.\n")
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.5), sharey=False)
    for ax, kv in zip(axs, (0.0, 1.0)):
        for v in SPEEDS:
            m = (rf["controller.kv"] == kv) & (rf["contact.eps"] == 0) & np.isclose(rf["controller.v_star"], v)
            sel = rf[m]
            o = np.argsort(sel["path.fillet"])
            ax.loglog(sel["path.fillet"][o], sel["corner_dev"][o] * 100, "o-", label=f"v* = {v*100:.2f} cm/s")
        ax.set(xlabel="fillet radius r_f [m]", ylabel="corner deviation [cm]", title=f"k_v = {kv:g}, ε = 0")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(f"{figdir}/paper_fillet.png", dpi=110)
    plt.close(fig)
    print("\n".join(out))


if __name__ == "__main__":
    main()
