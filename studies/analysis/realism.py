#!/usr/bin/python3
"""Study 8 (issue 22): realistic uncertainty. A light, fast robot; the three
laws paired over friction, speed, the controller's model, sampling rate,
delay and sensor noise (studies/realism.ini).

usage: realism.py REALISM.h5 FALSIFY.h5 WORST_TRAJ.h5 FIGURES_DIR

FALSIFY.h5 is `slipbench falsify` of the same space with the paper's law
(objective d_max, the largest lateral error, requirements none: a run that
slides out of the tube counts); WORST_TRAJ.h5 its best run,
replayed. Prints the markdown of RESULTS.md's section 8 (every number from
these files); writes realism_ok_share.png and realism_worst.png.
"""
import os
import sys

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from slipbench_h5 import open_results  # noqa: E402

H5, FALS, WORST, FIG = sys.argv[1:5]
LAWS = ["pena2014", "samson", "kanayama"]


def text(a):
    return np.array([x.decode() if isinstance(x, bytes) else x for x in a])


with open_results(H5) as f:
    r = f["runs"][:]
law = text(r["controller.law"])
outcome = text(r["outcome"])
ok = outcome == "ok"
mu = r["contact.mu"]
vs = r["controller.v_star"]
mhat = r["controller.m_hat"] / r["robot.m"] - 1
ihat = r["controller.Ic_hat"] / r["robot.Ic"] - 1
rate = r["controller.rate"]
delay = r["controller.delay"]
sp = r["sensor.position_sigma"]
sth = r["sensor.heading_sigma"]
dbr = r["d_bound_ratio"]
br = r["bound_ratio"]
fuse = r["friction_use_max"]
beyond = r["beyond_peak_fraction"]
kind = text(r["path.kind"])
# A run "tracks" if it ends ok inside Lemma 1's lateral bound d* (the
# law-neutral measure, docs/MODEL.md 5b).
tracks = ok & (dbr <= 1)
n_rep = len(np.unique(r["replicate"]))

print(f"{len(r)} runs: {n_rep} replicates of each law, paired (the same friction, speed, model "
      f"error, rate, delay, noise, path and start for the three laws).\n")

print("### Outcomes per law\n")
print("| law | ok | tracks (ok, d_ult ≤ d*) | left the tube | other | friction use ≥ 0.95 | past the peak (some sample) |")
print("|---|---|---|---|---|---|---|")
for lw in LAWS:
    m = law == lw
    n = m.sum()
    left = (outcome[m] == "left_tube").sum()
    print(f"| {lw} | {ok[m].sum()} of {n} ({100 * ok[m].mean():.0f} %) | {tracks[m].sum()} "
          f"({100 * tracks[m].mean():.0f} %) | {left} | {n - ok[m].sum() - left} | "
          f"{(fuse[m] >= 0.95).sum()} | {(beyond[m] > 0).sum()} |")

# Which uncertainty breaks each law first: for each factor, the share of runs
# that do not track in the factor's best and worst thirds (the other factors
# vary over their whole ranges in both, by the Latin hypercube), and the
# factor's value from which the running failure share exceeds 25 %.
FACTORS = [
    ("friction μ (low is worse)", -np.log(mu), lambda x: f"μ ≤ {np.exp(-x):.3g}"),
    ("speed v* (m/s)", vs, lambda x: f"v* ≥ {x:.2f} m/s"),
    ("model error \\|m̂/m − 1\\|", np.abs(mhat), lambda x: f"\\|m̂/m − 1\\| ≥ {x:.2f}"),
    ("sample period 1/f (s)", 1 / rate, lambda x: f"f ≤ {1 / x:.0f} Hz"),
    ("delay (samples)", delay.astype(float), lambda x: f"delay ≥ {x:.0f}"),
    ("position noise σ_p (m)", sp, lambda x: f"σ_p ≥ {x:.3f} m"),
    ("heading noise σ_θ (rad)", sth, lambda x: f"σ_θ ≥ {x:.3f} rad"),
]


def onset(x, fail, share=0.25, window=0.1):
    """The smallest x from which the failure share in a sliding window of
    `window` of the runs (sorted by x) stays above `share`; None if never."""
    o = np.argsort(x)
    xs, fs = x[o], fail[o].astype(float)
    w = max(5, int(window * len(xs)))
    run = np.convolve(fs, np.ones(w) / w, mode="valid")
    above = run > share
    if not above.any():
        return None
    # the first window after which the share never falls back below
    idx = None
    for i in range(len(above) - 1, -1, -1):
        if not above[i]:
            break
        idx = i
    return None if idx is None else xs[idx]


print("\n### Which uncertainty breaks each law first\n")
print("Share of runs that do not track in each factor's best third → worst third (all other "
      "factors over their full ranges); the factor with the largest rise breaks the law first. "
      "*Onset*: the value beyond which a running window of 10 % of the runs fails more than 25 % "
      "of the time.\n")
print("| law | " + " | ".join(name for name, _, _ in FACTORS) + " | breaks first |")
print("|---|" + "---|" * (len(FACTORS) + 1))
first = {}
for lw in LAWS:
    m = law == lw
    fail = ~tracks[m]
    cells, rises = [], []
    for name, x, where in FACTORS:
        xm = x[m]
        lo, hi = np.quantile(xm, [1 / 3, 2 / 3])
        a, b = fail[xm <= lo].mean(), fail[xm >= hi].mean()
        rises.append(b - a)
        on = onset(xm, fail)
        cells.append(f"{100 * a:.0f} → {100 * b:.0f} %" + (f" ({where(on)})" if on is not None else ""))
    k = int(np.argmax(rises))
    first[lw] = FACTORS[k][0] if rises[k] > 0 else "none (no factor raises its failures)"
    print(f"| {lw} | " + " | ".join(cells) + f" | {first[lw]} |")

# The ok share over (μ, v*) per law: the figure.
mu_edges = np.geomspace(0.05, 1, 7)
v_edges = np.linspace(0.2, 1.0, 6)
fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
for ax, lw in zip(axes, LAWS):
    m = law == lw
    share = np.full((len(v_edges) - 1, len(mu_edges) - 1), np.nan)
    for i in range(len(v_edges) - 1):
        for j in range(len(mu_edges) - 1):
            c = m & (vs >= v_edges[i]) & (vs < v_edges[i + 1]) & (mu >= mu_edges[j]) & (mu < mu_edges[j + 1])
            if c.sum() > 0:
                share[i, j] = tracks[c].mean()
    im = ax.pcolormesh(mu_edges, v_edges, share, vmin=0, vmax=1, cmap="RdYlGn", shading="flat")
    # Friction needed to hold a bend of radius r: v² = μ g r (the 1.5 m
    # circle, and the splines' tightest bend 1/κ_max).
    mm = np.geomspace(0.05, 1, 100)
    ax.plot(mm, np.sqrt(mm * 9.81 * 1.5), "k--", lw=1, label="v² = μ g r, circle (r = 1.5 m)")
    ax.plot(mm, np.sqrt(mm * 9.81 / 1.2), "k:", lw=1, label="v² = μ g r, spline bend (r = 0.83 m)")
    ax.set_xscale("log")
    ax.set_ylim(0.2, 1.0)
    ax.set_title(lw)
    ax.set_xlabel("friction coefficient μ")
fig.suptitle("share of runs that track (outcome ok and d_ult ≤ d*), by friction and speed", y=1.02)
axes[0].set_ylabel("desired speed v* (m/s)")
axes[0].legend(loc="lower right", fontsize=8)
fig.colorbar(im, ax=axes, shrink=0.9)
fig.savefig(os.path.join(FIG, "realism_ok_share.png"), dpi=110, bbox_inches="tight")
plt.close(fig)
print("\n![Share that tracks over (μ, v*), per law](figures/realism_ok_share.png)\n")

# Lemma 1's prediction once its hypotheses fail: the measured ultimate error
# of the paper's law against the ball, by how far the run is from the
# lemma's setting.
print("### Lemma 1's ball against the measured error (pena2014, runs ok)\n")
print("`bound_ratio` = e_ult / r* (inside the ball: ≤ 1). Every run here breaks the lemma's "
      "setting (friction-limited contact, sampled noisy control, model error); the rows split "
      "them by what else they break.\n")
print("| runs | n | bound_ratio median | 95th percentile | inside the ball |")
print("|---|---|---|---|---|")
p = (law == "pena2014") & ok
groups = [
    ("all", p),
    ("friction use < 0.5 (far from the limit)", p & (fuse < 0.5)),
    ("friction use ≥ 0.95 (at the limit)", p & (fuse >= 0.95)),
    ("100 Hz, no delay, σ_p < 3 mm", p & (rate == 100) & (delay == 0) & (sp < 0.003)),
    ("10 Hz or delay 2", p & ((rate == 10) | (delay == 2))),
    ("\\|m̂/m − 1\\| > 0.2", p & (np.abs(mhat) > 0.2)),
]
for name, g in groups:
    if g.sum() == 0:
        print(f"| {name} | 0 | – | – | – |")
        continue
    b = br[g]
    print(f"| {name} | {g.sum()} | {np.nanmedian(b):.2f} | {np.nanquantile(b, 0.95):.2f} | "
          f"{100 * np.mean(b <= 1):.0f} % |")

# The worst case falsify found (paper's law), replayed.
with open_results(FALS) as f:
    fr = f["runs"][:]
    search = f["search"][:]
best_i = int(search["best_index"][-1])
row = fr[fr["index"] == best_i][0]
with h5py.File(WORST, "r") as f:  # a trajectory file (slipbench replay)
    g = f["trajectory"]
    t, x1, x2 = g["t"][:], g["x1"][:], g["x2"][:]
    d = g["d"][:]
    y1, y2 = g["y1"][:], g["y2"][:]
    dstar = float(g.attrs["d_star"])
    rec = {k: g.attrs[k] for k in ("contact.mu", "controller.v_star", "controller.rate",
                                   "controller.delay", "controller.m_hat", "d_bound_ratio",
                                   "friction_use_max", "outcome")}
fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
a1.plot(t, d, lw=1)
a1.axhline(dstar, color="k", ls="--", lw=1, label=f"±d* = {dstar:.3f} m (Lemma 1)")
a1.axhline(-dstar, color="k", ls="--", lw=1)
a1.set_xlabel("t (s)")
a1.set_ylabel("lateral error d (m)")
a1.legend(fontsize=8)
a1.set_title("worst case found by falsify (pena2014), replayed")
a2.plot(x1, x2, lw=1, label="axle midpoint")
a2.set_aspect("equal")
a2.set_xlabel("x1 (m)")
a2.set_ylabel("x2 (m)")
mu_w = float(rec["contact.mu"])
a2.set_title(f"μ = {mu_w:.3g}, v* = {float(rec['controller.v_star']):.2f} m/s, "
             f"{float(rec['controller.rate']):.0f} Hz, delay {int(rec['controller.delay'])}")
fig.savefig(os.path.join(FIG, "realism_worst.png"), dpi=110, bbox_inches="tight")
plt.close(fig)
print(f"\n### The worst case `falsify` finds (pena2014, {len(fr)} evaluations)\n")
print(f"Run {best_i}: d_max = {float(row['d_max']):.3g} m against d* = "
      f"{float(row['d_star']):.3g} m (d_bound_ratio {float(row['d_bound_ratio']):.3g}), outcome "
      f"{row['outcome'].decode() if isinstance(row['outcome'], bytes) else row['outcome']}, at "
      f"μ = {mu_w:.3g}, v* = {float(rec['controller.v_star']):.2f} m/s, "
      f"f = {float(rec['controller.rate']):.0f} Hz, delay {int(rec['controller.delay'])}, "
      f"m̂ = {float(rec['controller.m_hat']):.1f} kg, friction use {float(rec['friction_use_max']):.2f}.\n")
print("![The worst case, replayed](figures/realism_worst.png)\n")
print("**Which breaks each law first:** " +
      "; ".join(f"{lw}: {first[lw]}" for lw in LAWS) + ".\n")
bad = ~ok
if bad.any():
    print(f"**Where.** Every run that is not ok ({bad.sum()} of {len(r)}: "
          + ", ".join(f"{(bad & (law == lw)).sum()} {lw}" for lw in LAWS)
          + f") has μ ≤ {mu[bad].max():.3g} and v* ≥ {vs[bad].min():.2f} m/s, on "
          + ", ".join(sorted(set(kind[bad]))) + " paths: the robot slides where the friction "
          "cannot supply the centripetal force (v² = μ g r: the dashed line for the circle, the "
          "dotted one for a spline's tightest bend, r = 1/κ_max). "
          f"Of the runs with μ ≤ {mu[bad].max():.3g} and v* ≥ {vs[bad].min():.2f}, "
          f"{bad[(mu <= mu[bad].max()) & (vs >= vs[bad].min())].sum()} of "
          f"{((mu <= mu[bad].max()) & (vs >= vs[bad].min())).sum()} fail, and no run outside "
          "that corner fails, whatever its rate (10–100 Hz), delay (0–2 samples), noise (up to "
          "1 cm, 0.01 rad) and model error (±30 %): in these ranges friction and speed, together "
          "(v²/μ), break every law first; the other factors' few per cent in the table are those "
          "same runs falling unevenly into their thirds.\n")
pb = p & np.isfinite(br)
pl = law == "pena2014"
sat = pl & (fuse >= 0.95)
left_tube = outcome == "left_tube"
if pb.any():
    med = np.median(br[pb])
    print(f"**Lemma 1's ball once its hypotheses fail.** For the paper's law, the {pb.sum()} runs "
          f"that end ok keep e_ult at a median {med:.2g} of r* (95th percentile "
          f"{np.quantile(br[pb], 0.95):.2g}; {100 * np.mean(br[pb] <= 1):.0f} % inside the ball), "
          "though none is in the lemma's setting: the ball still bounds the error, "
          f"{1 / med:.0f} times too loosely at the median to predict it. Of the "
          f"{sat.sum()} runs whose contact reached 95 % of its friction limit, "
          f"{(sat & left_tube).sum()} left the tube: there the slip is no longer small (Assumption 1 "
          "fails outright), the failure is abrupt, and the ball has nothing to say about it.\n")
