#!/usr/bin/python3
"""Study 7 (issue "Controller benchmark" 5): the paper's law against Samson's
and Kanayama's, and against itself without its robustness terms (xi = 0),
paired on the same scenarios.

usage: laws.py LAWS.h5 COMPARE.json FIGURES_DIR

COMPARE.json is `slipbench report LAWS.h5 --compare controller.law,controller.xi
--json`. Prints the markdown of RESULTS.md's section 7 (every number from the
two files); writes laws_scatter.png and laws_heatmap.png.
"""
import collections
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from slipbench_h5 import open_results  # noqa: E402

H5, CMP, FIG = sys.argv[1:4]
LAWS = ["pena2014", "samson", "kanayama"]


def text(a):
    return np.array([x.decode() if isinstance(x, bytes) else x for x in a])


with open_results(H5) as f:
    r = f["runs"][:]
law = text(r["controller.law"])
xi = r["controller.xi"]
kind = text(r["path.kind"])
smooth = text(r["path_smoothness"])
outcome = text(r["outcome"])
rep = r["replicate"]
d_ult = r["d_ult"]
dbr = r["d_bound_ratio"]
eps = r["contact.eps"]
vstar = r["controller.v_star"]
ok = outcome == "ok"
cls = np.where(kind == "rhombus", np.where(smooth == "sharp", "sharp rhombus", "filleted rhombus"),
               kind)
CLASSES = ["circle", "spline", "filleted rhombus", "sharp rhombus"]
cmp = json.load(open(CMP))


def setting(lw, x):
    return (law == lw) & (xi == x)


SETTINGS = [("pena2014", 1e-3, "pena2014"), ("pena2014", 0.0, "pena2014, ξ = 0"),
            ("samson", 1e-3, "samson"), ("kanayama", 1e-3, "kanayama")]
n_rep = len(np.unique(rep))
print(f"{len(r)} runs: {n_rep} replicates of 6 settings (3 laws × ξ ∈ {{1e-3, 0}}),")
print("paths drawn per replicate (circle, spline, rhombus with or without 0.25 m fillets),")
print("ε log-uniform on [1e-9, 1e-1], v* uniform on [0.02, 0.1] m/s, one lap, Latin hypercube.")
print("Pairs share the replicate (`report --compare` pairs them), so every difference below is")
print("the law's, not the scenarios'.")
print()

# Per-class table: ok rate, inside-d* rate, d_ult median, u_max median.
print("### Per law and path class")
print()
print("| path class | law | runs | ok | inside d* | d_ult p50 (m) | d_ult p95 (m) | "
      "corner_dev p50 (m) | u_max p50 (N·m) | failures |")
print("|---|---|---|---|---|---|---|---|---|---|")
for c in CLASSES:
    for lw, x, label in SETTINGS:
        m = setting(lw, x) & (cls == c)
        n = int(m.sum())
        if n == 0:
            continue
        mo = m & ok
        fails = collections.Counter(outcome[m & ~ok])
        fail_txt = ", ".join(f"{k} {v}" for k, v in fails.most_common()) or "-"
        inside = np.mean(ok[m] & (dbr[m] <= 1))
        q = (lambda a, p: f"{np.nanpercentile(a, p):.3g}" if np.isfinite(a).any() else "-")
        print(f"| {c} | {label} | {n} | {100 * ok[m].mean():.0f}% | {100 * inside:.0f}% | "
              f"{q(d_ult[mo], 50)} | {q(d_ult[mo], 95)} | {q(r['corner_dev'][mo], 50)} | "
              f"{q(r['u_max'][mo], 50)} | {fail_txt} |")
print()

# Paired results over all runs, from the report's JSON.
allr = cmp["strata"][0]
print("### Paired against the paper's law (ξ = 1e-3), all runs")
print()
print("Exact McNemar tests on the discordant pairs (b: only pena2014 ok / inside, c: only the "
      "other), and the median paired ratio d_ult(other) / d_ult(pena2014) with its 95 % "
      "order-statistic interval and the exact sign test, from "
      "`slipbench report laws.h5 --compare controller.law,controller.xi`:")
print()
print("| setting | pairs | ok b/c | McNemar p | inside d* b/c | McNemar p | d_ult ratio [95% CI] | "
      "sign-test p |")
print("|---|---|---|---|---|---|---|---|")
for p in allr["paired"]:
    d = p["d_ult_ratio"]

    def fmt(v):
        return "-" if v is None else f"{v:.3g}"

    def fmt6(v):
        return "-" if v is None else f"{v:.6g}"
    print(f"| {p['setting']} | {p['pairs']} | {p['ok']['baseline_only']}/{p['ok']['setting_only']} | "
          f"{fmt(p['ok']['mcnemar_p'])} | {p['inside_d_star']['baseline_only']}/"
          f"{p['inside_d_star']['setting_only']} | {fmt(p['inside_d_star']['mcnemar_p'])} | "
          f"{fmt6(d['median'])} [{fmt6(d['ci_lo'])}, {fmt6(d['ci_hi'])}] | "
          f"{fmt(d['sign_test_p'])} |")
print()


def paired(a_lw, a_x, b_lw, b_x, extra=None):
    """d_ult of (b) against (a) on the same replicate, both ok."""
    ma, mb = setting(a_lw, a_x), setting(b_lw, b_x)
    if extra is not None:
        ma, mb = ma & extra, mb & extra
    da = dict(zip(rep[ma & ok], d_ult[ma & ok]))
    db = dict(zip(rep[mb & ok], d_ult[mb & ok]))
    keys = sorted(set(da) & set(db))
    return np.array([da[k] for k in keys]), np.array([db[k] for k in keys]), keys


# The robustness terms: xi = 0 against xi = 1e-3 on the same scenarios.
a, b, _ = paired("pena2014", 1e-3, "pena2014", 0.0)
ratio = b / a
a1 = r["assumption1_held"].astype(bool)
base_ok = setting("pena2014", 1e-3) & ok
m_hi = base_ok & ~a1
oa = dict(zip(rep[setting("pena2014", 1e-3)], outcome[setting("pena2014", 1e-3)]))
ob = dict(zip(rep[setting("pena2014", 0.0)], outcome[setting("pena2014", 0.0)]))
changed = sum(oa[k] != ob[k] for k in oa if k in ob)
small = np.all(np.abs(ratio - 1) < 0.05) and changed == 0
print(f"**Do the paper's robustness terms buy anything?** On the {len(a)} pairs where both run ok, "
      f"removing them (ξ = 0) changes d_ult by a median factor of {np.median(ratio):.5f} "
      f"(range {ratio.min():.4f} to {ratio.max():.4f}), and {changed} of {len(oa)} runs change "
      f"outcome. The ξ terms are corrections of size ξ = 1e-3 m/s, smoothed by δ1; "
      f"in {int(m_hi.sum())} of the {int(base_ok.sum())} ok runs the lateral slip exceeded ξ "
      f"(Assumption 1 failed, soft contact), where they were meant to help." +
      (" Here they do not measurably: the error is set by the law's structure and the "
       "velocity loop, not by ξ." if small else ""))
print()
for other in ("samson", "kanayama"):
    a, b, _ = paired("pena2014", 1e-3, other, 1e-3)
    q = b / a
    sm = (cls == "circle") | (cls == "spline")
    a2, b2, _ = paired("pena2014", 1e-3, other, 1e-3, sm)
    print(f"- **{other}**: on {len(a)} pairs with both ok its d_ult is a median {np.median(q):.3g} "
          f"times pena2014's ({np.mean(q > 1) * 100:.0f}% of pairs larger); on smooth paths "
          f"(circles, splines) {np.median(b2 / a2):.3g} times.")
print()

# Where each law breaks: the path class with its lowest ok and inside-d* rates.
for lw, x, label in SETTINGS[:1] + SETTINGS[2:]:
    rates = []
    for c in CLASSES:
        m = setting(lw, x) & (cls == c)
        if m.sum():
            rates.append((ok[m].mean(), np.mean(ok[m] & (dbr[m] <= 1)), c))
    worst_ok = min(rates)
    worst_in = min(rates, key=lambda t: t[1])
    u = np.nanmedian(r["u_max"][setting(lw, x) & ok & ((cls == "circle") | (cls == "spline"))])
    print(f"- {label}: lowest ok rate {100 * worst_ok[0]:.0f}% on {worst_ok[2]} paths, lowest "
          f"inside-d* rate {100 * worst_in[1]:.0f}% on {worst_in[2]} paths; median u_max on smooth "
          f"paths {u:.3g} N·m.")
print()

# Figures: paired scatter, and ok / inside heat maps per law.
fig, axes = plt.subplots(1, 3, figsize=(14, 4.5))
colors = {"circle": "tab:blue", "spline": "tab:green", "filleted rhombus": "tab:orange",
          "sharp rhombus": "tab:red"}
for ax, (lw, x, label) in zip(axes, [("samson", 1e-3, "samson"), ("kanayama", 1e-3, "kanayama"),
                                     ("pena2014", 0.0, "pena2014, ξ = 0")]):
    for c in CLASSES:
        a, b, _ = paired("pena2014", 1e-3, lw, x, cls == c)
        if len(a):
            ax.loglog(a, b, ".", ms=4, color=colors[c], label=c)
    lim = [1e-7, 10]
    ax.plot(lim, lim, "k-", lw=0.6)
    ax.set_xlim(lim)
    ax.set_ylim(lim)
    ax.set_xlabel("d_ult, pena2014 (m)")
    ax.set_ylabel(f"d_ult, {label} (m)")
    ax.set_title(f"{label} vs pena2014, paired")
    ax.grid(True, which="major", alpha=0.3)
axes[0].legend(loc="upper left", fontsize=8)
fig.tight_layout()
fig.savefig(os.path.join(FIG, "laws_scatter.png"), dpi=110)
print("![Paired d_ult](figures/laws_scatter.png)")
print()

dec = np.floor(np.log10(eps)).astype(int)
decs = np.arange(-9, -1)
vb = np.linspace(0.02, 0.1, 5)
vbin = np.clip(np.digitize(vstar, vb) - 1, 0, 3)
fig, axes = plt.subplots(2, 3, figsize=(14, 7), sharex=True, sharey=True)
for col, lw in enumerate(LAWS):
    for row, (what, name) in enumerate([("ok", "ok rate"), ("inside", "inside d* rate")]):
        grid = np.full((4, len(decs)), np.nan)
        for i in range(4):
            for j, d in enumerate(decs):
                m = setting(lw, 1e-3) & (vbin == i) & (dec == d)
                if m.sum():
                    v = ok[m] if what == "ok" else ok[m] & (dbr[m] <= 1)
                    grid[i, j] = v.mean()
        ax = axes[row, col]
        im = ax.imshow(grid, origin="lower", aspect="auto", vmin=0, vmax=1, cmap="RdYlGn",
                       extent=[decs[0] - 0.5, decs[-1] + 0.5, 0, 4])
        ax.set_title(f"{lw}: {name}")
        ax.set_yticks(range(5))
        ax.set_yticklabels([f"{v:.2f}" for v in vb])
        if row == 1:
            ax.set_xlabel("log10 ε")
        if col == 0:
            ax.set_ylabel("v* (m/s)")
fig.colorbar(im, ax=axes, shrink=0.8)
fig.savefig(os.path.join(FIG, "laws_heatmap.png"), dpi=110)
print("![ok and inside-d* rates over ε and v*, all paths](figures/laws_heatmap.png)")
print()
