"""The figures of ``slipbench plot`` (python/slipbench/plot.py), each a
matplotlib Figure (or the sentence saying why it is not drawn) in a Drawn.

matplotlib's object API (Figure + its Agg canvas) instead of pyplot: no
global backend is switched, so importing this module from a notebook or a
GUI program leaves the caller's matplotlib state alone. Every number a
title, legend or caption states is counted by plot_data or taken from the
report's JSON, and written with the report's formatters.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Dict, List, Optional, Sequence, Tuple

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import slipbench
from slipbench import _core, units
from slipbench.plot_data import (_path_of, compare_pairs, g4, is_search, num, ok_mask, outside_counts,
                                 outside_table, pct, ratio)


# Above this many report strata the outcome bars are summed over the first
# stratum key: a hundred bars carry no more than the table below them.
MAX_OUTCOME_BARS = 30

SMOOTHNESS = [  # /runs path_smoothness values, in the report's order
    ("smooth", "smooth (κ continuous)", "tab:blue"),
    ("kappa_jumps", "filleted (κ jumps)", "tab:orange"),
    ("sharp", "sharp corners", "tab:red"),
]

OUTCOME_COLORS = {
    "ok": "#2ca02c",
    "left_tube": "#ff7f0e",
    "diverged": "#d62728",
    "nonfinite": "#8c564b",
    "integrator_failure": "#7f7f7f",
    "step_limit": "#bcbd22",
    "singular_command": "#e377c2",
    "invalid_scenario": "#17becf",
    "chattering": "#9467bd",
    "time_limit": "#1f77b4",
}


@dataclasses.dataclass
class Drawn:
    """One figure of the page: drawn (fig) or replaced by `skipped`."""

    name: str  # file name without .png
    title: str
    caption: str = ""
    fig: Optional[Figure] = None
    skipped: str = ""
    data: Dict[str, object] = dataclasses.field(default_factory=dict)

    def png(self, dpi: int = 100) -> Optional[bytes]:
        """The figure as PNG bytes (None if it was not drawn)."""
        if self.fig is None:
            return None
        import io

        buf = io.BytesIO()
        self.fig.savefig(buf, format="png", dpi=dpi)
        return buf.getvalue()

    def _repr_png_(self) -> Optional[bytes]:
        # A notebook shows a Drawn as its image (no pyplot, no %matplotlib).
        return self.png()


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _pooled_laws(df: pd.DataFrame) -> str:
    """A caption's warning when several control laws are pooled: Lemma 1 is
    the pena2014 law's theorem, and the report's headline counts only it."""
    if "controller.law" not in df.columns or df["controller.law"].nunique() < 2:
        return ""
    laws = ", ".join(sorted(df["controller.law"].astype(str).unique()))
    return (f" The runs of every controller.law ({laws}) are pooled here; Lemma 1 is "
            f"pena2014's theorem (the headline counts only its runs; --compare "
            f"controller.law separates them).")


def _smoothness_groups(df: pd.DataFrame):
    """(label, colour, mask) per path class; old files without the
    path_smoothness field fall back to path.kind."""
    if "path_smoothness" in df.columns:
        s = df["path_smoothness"].astype(str).to_numpy()
        groups = [(lab, col, s == v) for v, lab, col in SMOOTHNESS]
        known = np.isin(s, [v for v, _, _ in SMOOTHNESS])
        if (~known).any():
            groups.append(("other", "tab:gray", ~known))
        return [g for g in groups if g[2].any()]
    k = df["path.kind"].astype(str).to_numpy()
    cols = ["tab:blue", "tab:green", "tab:orange", "tab:red", "tab:gray"]
    return [(v, cols[i % len(cols)], k == v) for i, v in enumerate(sorted(set(k)))]


def ratio_histogram(df: pd.DataFrame, field: str, strategy: str) -> Drawn:
    """Histogram of `field` (bound_ratio or envelope_ratio) among ok runs on
    a log axis, stacked by path class, with the ratio = 1 limit marked."""
    what = "Lemma 1's ball" if field == "bound_ratio" else "Lemma 1's envelope"
    short = "ball" if field == "bound_ratio" else "envelope"
    d = Drawn(field, f"{field} of the ok runs")
    c = outside_counts(df, field)
    d.data = dict(c)
    if c["ok"] == 0:
        d.skipped = "no run ended ok."
        return d
    ok = ok_mask(df)
    v = df[field].to_numpy(dtype=float)
    drawable = ok & np.isfinite(v) & (v > 0)
    # A search's runs are counted, never given a share (the report's rule).
    share = f"{c['outside']} of {c['ok']} ok runs" + (
        "" if is_search(strategy) else f" ({pct(c['outside'], c['ok'])})")
    not_drawn = (f"not on the log axis: {c['nan']} NaN, {c['inf']} +inf, "
                 f"{c['nonpositive']} zero or negative")
    fig = _figure(9, 4.8)
    ax = fig.add_subplot()
    if drawable.any():
        x = v[drawable]
        lo = math.floor(math.log10(x.min())) if x.min() < 1 else -1
        hi = math.ceil(math.log10(x.max())) if x.max() > 1 else 1
        lo, hi = min(lo, -1), max(hi, 1)
        bins = np.logspace(lo, hi, min(120, 6 * (hi - lo)) + 1)
        data, labels, colors = [], [], []
        for lab, col, m in _smoothness_groups(df):
            mo = m & ok
            if not mo.any():
                continue
            data.append(v[mo & drawable])
            out_g = int((~(v[mo] <= 1)).sum())
            labels.append(f"{lab}: {int(mo.sum())} ok, {out_g} outside")
            colors.append(col)
        ax.hist(data, bins=bins, stacked=True, label=labels, color=colors, alpha=0.85)
    ax.set_xscale("log")
    ax.axvline(1.0, color="black", ls="--", lw=1.2, label=f"{short}: {field} = 1")
    top = ax.get_xaxis_transform()  # x in data, y in axes units
    ax.text(1.0, 0.98, f" outside the {short} →", transform=top, ha="left", va="top",
            fontsize=9)
    ax.text(1.0, 0.98, "← inside ", transform=top, ha="right", va="top", fontsize=9)
    ax.set_xlabel(f"{units.label(field)}, log scale")
    ax.set_ylabel("ok runs")
    ax.set_title(f"{field}: outside the {short} {share}\n{not_drawn}", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", title=f"NaN: {c['nan']}, +inf: {c['inf']}",
              title_fontsize=8)
    d.fig = fig
    sample_note = (f" The runs were chosen by the {strategy.split()[0]} strategy, not drawn "
                   f"independently from the study's distributions: the share counts runs, it "
                   f"is not a probability." if is_search(strategy) else "")
    d.caption = (f"{field} of the {c['ok']} runs that ended ok, stacked by path class "
                 f"(path_smoothness). The dashed line is {what} ({field} = 1). Outside the "
                 f"{short} ({field} > 1 or NaN, as the report counts): {share}; "
                 f"{c['nan']} NaN and {c['inf']} +inf of them are not drawn on the log "
                 f"axis.{sample_note}{_pooled_laws(df)}")
    return d


def outside_heatmap(df: pd.DataFrame, key1: str, key2: str, strategy: str,
                    how: str) -> Drawn:
    """Heat map of the fraction outside the ball per (key1, key2) cell,
    annotated with outside/ok counts; cells without ok runs stay blank."""
    d = Drawn("outside_heatmap", f"Fraction outside the ball by {key1} and {key2}")
    if is_search(strategy):
        d.skipped = (f"the runs were chosen by the {strategy.split()[0]} strategy, not drawn "
                     f"independently from the study's distributions, so a cell's share "
                     f"outside would estimate nothing (the histograms count them instead).")
        return d
    if not ok_mask(df).any():
        d.skipped = "no run ended ok."
        return d
    t = outside_table(df, key1, key2)
    d.data = {"keys": [key1, key2]}
    nr, nc = t.ok.shape
    fig = _figure(max(5.5, 1.3 * nc + 3), max(3.2, 0.55 * nr + 2))
    ax = fig.add_subplot()
    frac = np.ma.masked_invalid(t.fraction.to_numpy(dtype=float))
    cmap = matplotlib.colormaps["Reds"].with_extremes(bad="white")
    im = ax.imshow(frac, cmap=cmap, vmin=0, vmax=1, aspect="auto")
    for i in range(nr):
        for j in range(nc):
            n = int(t.ok.iat[i, j])
            if n == 0:
                continue
            f = t.fraction.iat[i, j]
            ax.text(j, i, f"{int(t.outside.iat[i, j])}/{n}", ha="center", va="center",
                    fontsize=8, color="white" if f > 0.6 else "black")
    ax.set_xticks(range(nc), [str(c) for c in t.ok.columns], rotation=30, ha="right",
                  fontsize=8)
    ax.set_yticks(range(nr), [str(r) for r in t.ok.index], fontsize=8)
    ax.set_xlabel(units.label(key2))
    ax.set_ylabel(units.label(key1))
    ax.set_title("ok runs outside the ball (bound_ratio > 1 or NaN)", fontsize=10)
    fig.colorbar(im, ax=ax, label="fraction outside")
    d.fig = fig
    total_ok, total_out = int(t.ok.to_numpy().sum()), int(t.outside.to_numpy().sum())
    d.caption = (f"Share of the ok runs outside Lemma 1's ball per stratum of {key1} (rows) "
                 f"and {key2} (columns), strata as the report forms them; each cell says "
                 f"outside/ok, blank cells have no ok run. {total_out} of {total_ok} ok runs "
                 f"are outside in all. Keys: {how}.{_pooled_laws(df)}")
    return d


def outcome_bars(rep: dict) -> Drawn:
    """Stacked horizontal bars of the outcome counts per report stratum (or
    per value of the first stratum key when there are too many strata)."""
    d = Drawn("outcomes", "Outcomes per stratum")
    strata, by = rep.get("strata", []), rep.get("by", [])
    if not strata:
        d.skipped = "the report has no strata (no runs)."
        return d
    names = list(rep["outcomes"]) or list(strata[0]["outcomes"])
    if len(strata) > MAX_OUTCOME_BARS and by:
        rows: Dict[str, Dict[str, int]] = {}
        for st in strata:
            lab = st["key"].get(by[0], "")
            acc = rows.setdefault(lab, dict.fromkeys(names, 0))
            for o in names:
                acc[o] += st["outcomes"].get(o, 0)
        labels, counts = list(rows), [rows[lab] for lab in rows]
        per = f"{by[0]} (the report's {len(strata)} strata summed over its other keys)"
    else:
        labels = [", ".join(str(st["key"][k]) for k in by) or "all runs" for st in strata]
        counts = [st["outcomes"] for st in strata]
        per = ", ".join(by) if by else "all runs"
    fig = _figure(9, max(2.5, 0.32 * len(labels) + 1.6))
    ax = fig.add_subplot()
    y = np.arange(len(labels))
    left = np.zeros(len(labels))
    for o in names:
        w = np.array([c.get(o, 0) for c in counts], dtype=float)
        ax.barh(y, w, left=left, color=OUTCOME_COLORS.get(o, "tab:gray"),
                label=f"{o} ({int(w.sum())})")
        left += w
    ax.set_yticks(y, labels, fontsize=7 if len(labels) > 12 else 9)
    ax.invert_yaxis()
    ax.set_xlabel("runs")
    ax.set_title(f"outcomes per {per}", fontsize=10)
    ax.legend(fontsize=8, loc="best")
    d.fig = fig
    d.caption = (f"Run outcomes per stratum of {per}, one colour per outcome (totals in the "
                 f"legend; {rep['runs']} runs).")
    return d


def worst_order(df: pd.DataFrame, runs: Sequence[int]) -> List[int]:
    """`runs` sorted worst first by the file's rule (docs/INTERFACE.md 4.4:
    for a sampled study ok runs outside the ball or envelope, then runs not
    ok by outcome, then the rest), by the C++ rule itself
    (slipbench._core.rank_runs): the order the file records for its stored
    runs."""
    return [int(k) for k in _core.rank_runs(_path_of(df, "worst_order"), [int(k) for k in runs])]


def search_order(df: pd.DataFrame, runs: Sequence[int], falsify: dict) -> List[int]:
    """`runs` sorted best first by a falsify search's objective (its
    direction), NaN last: the search stores its best runs' trajectories.
    The C++ rule (slipbench._core.rank_runs reads the file's strategy;
    `falsify` is kept for the callers)."""
    del falsify
    return [int(k) for k in _core.rank_runs(_path_of(df, "search_order"), [int(k) for k in runs])]


def worst_stored(df: pd.DataFrame, stored: Sequence[int], n: int,
                 rep: dict) -> Tuple[List[int], str]:
    """The first `n` of the stored runs `stored` as the file ranks them (a
    falsify search: its objective, best first; else the worst runs first)
    and how they were chosen, for a caption."""
    fz = rep.get("falsify") or {}
    if fz.get("objective") in df.columns:
        return (search_order(df, stored, fz)[:n],
                f"the search's best evaluations (its worst cases for the controller), "
                f"ranked by its objective ({fz.get('direction')} {fz['objective']})")
    return (worst_order(df, stored)[:n],
            "the worst runs by the file's rule (docs/INTERFACE.md 4.4: ok runs outside the "
            "ball or the envelope by envelope_ratio, then runs not ok by outcome, then the "
            "other ok runs by bound_ratio)")


def worst_runs(path: str, df: pd.DataFrame, stored: Sequence[int], n: int,
               rep: dict, trajectories_error: str = "", study_error: str = "") -> Drawn:
    """Small panels of the stored trajectories over their reference paths.
    `trajectories_error`: why the file's /trajectories cannot be listed
    (a damaged group), which is not the same as storing none; `study_error`:
    why the stored study cannot be read, so the reference paths (made from
    it) are not drawn."""
    d = Drawn("worst_runs", "Stored trajectories over their reference paths")
    if n <= 0:
        d.skipped = "--worst 0."
        return d
    if trajectories_error:
        d.skipped = f"{trajectories_error}."
        return d
    if not stored:
        d.skipped = ("the file stores no trajectories (study.trajectories = 0; "
                     "`slipbench replay FILE --run K` makes one).")
        return d
    runs, which = worst_stored(df, stored, n, rep)
    ncol = min(3, len(runs))
    nrow = math.ceil(len(runs) / ncol)
    fig = _figure(4.2 * ncol, 3.9 * nrow)
    notes, damaged = [], []
    for i, k in enumerate(runs):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        try:
            traj = slipbench.read_trajectory(path, run=k)
        except (ValueError, OSError, KeyError) as e:
            ax.set_axis_off()
            ax.set_title(f"run {k}: damaged, not drawn", fontsize=9)
            damaged.append((k, str(e)))
            continue
        r = traj.record
        # The path (made from the study, so not with an invalid one), the
        # ±d* band and the tube, axes in metres, as trajectory_figure's x–y.
        from slipbench.trajectory_figures import path_and_tube

        run_notes: list = []
        path_and_tube(ax, traj, not study_error, run_notes)
        notes += [m for m in run_notes if m not in notes]  # one per distinct bound
        ok = r.get("outcome") == "ok"
        ax.plot(traj.x1, traj.x2, color="tab:blue" if ok else "tab:red", lw=1.0,
                label="robot")
        if len(traj):
            ax.plot(traj.x1[0], traj.x2[0], "o", color="tab:green", ms=6, label="start")
            ax.plot(traj.x1[-1], traj.x2[-1], "x", color="black", ms=6, label="end")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"run {k}: {r.get('outcome')}\nbound_ratio {ratio(r.get('bound_ratio'))}, "
                     f"{r.get('path.kind')}", fontsize=9)
        ax.tick_params(labelsize=7)
        if i == len(damaged):  # the first panel drawn
            ax.legend(fontsize=7, loc="best")
    # Only what was drawn is counted; a damaged trajectory is named, never
    # counted among the drawn ones.
    drawn = len(runs) - len(damaged)
    bad = "; ".join(f"run {k}: {msg}" for k, msg in damaged)
    d.data = {"drawn": drawn, "stored": len(stored),
              "damaged": ", ".join(str(k) for k, _ in damaged)}
    if drawn == 0:
        d.skipped = (f"none of the {len(runs)} stored trajectories chosen ({which}) could be "
                     f"read, each is damaged: {bad}.")
        return d
    d.fig = fig
    grey = "" if study_error else (" the reference path in grey with the ±d* band (green) "
                                   "and the tube the run is stopped at (red) dashed,")
    d.caption = (f"{drawn} of the {len(stored)} stored trajectories, {which}: robot "
                 f"position (x1, x2) in metres in blue (ok) or red,{grey} the "
                 f"start as a green dot, the end as a cross; each run's own figure "
                 f"(run_K.png) follows."
                 + (f" Not drawn, damaged: {bad}." if damaged else "")
                 + (f" No reference path is drawn: {study_error}." if study_error else "")
                 + (" " + "; ".join(notes) if notes else ""))
    return d


def compare_scatter(df: pd.DataFrame, keys: Sequence[str], study_text: str,
                    cmp: dict) -> Drawn:
    """Per non-baseline setting, d_ult of the baseline against d_ult of the
    setting on the same scenario, log-log with the diagonal."""
    label = ",".join(keys)
    d = Drawn("compare", f"Paired d_ult: {label}")
    base, pairs = compare_pairs(df, keys, study_text, cmp["baseline"])
    overall = {p["setting"]: p for p in cmp["strata"][0]["paired"]}
    if not pairs:
        d.skipped = "no setting besides the baseline."
        return d
    n = len(pairs)
    ncol = min(3, n)
    nrow = math.ceil(n / ncol)
    fig = _figure(4.6 * ncol, 4.4 * nrow)
    d.data = {"pairs": {s: len(p) for s, p in pairs.items()}}
    for i, (s, p) in enumerate(pairs.items()):
        ax = fig.add_subplot(nrow, ncol, i + 1)
        a, b = p["d_ult_base"].to_numpy(float), p["d_ult"].to_numpy(float)
        both = (p["ok_base"] & p["ok"]).to_numpy(bool)
        drawable = np.isfinite(a) & np.isfinite(b) & (a > 0) & (b > 0)
        for m, col, mk, lab in ((both, "tab:blue", ".", "both ok"),
                                (~both, "tab:red", "x", "one or both not ok")):
            sel = m & drawable
            ax.plot(a[sel], b[sel], mk, color=col, ms=4, alpha=0.7,
                    label=f"{lab}: {int(sel.sum())}")
        x = np.concatenate([a[drawable], b[drawable]])
        if x.size:
            lim = [10 ** math.floor(math.log10(x.min())), 10 ** math.ceil(math.log10(x.max()))]
        else:
            lim = [1e-6, 1.0]
        ax.plot(lim, lim, "k-", lw=0.7, label="equal d_ult")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(lim)
        ax.set_ylim(lim)
        ax.set_xlabel(f"d_ult, {base} (m)")
        ax.set_ylabel(f"d_ult, {s} (m)")
        r = overall.get(s, {}).get("d_ult_ratio", {})
        ax.set_title(f"{s} vs {base}: {len(p)} pairs\nmedian ratio {num(r.get('median'))} "
                     f"[{num(r.get('ci_lo'))}, {num(r.get('ci_hi'))}] (n = {r.get('n', 0)})",
                     fontsize=9)
        undrawn = int((~drawable).sum())
        ax.legend(fontsize=7, loc="upper left",
                  title=f"not drawn (d_ult NaN or ≤ 0): {undrawn}", title_fontsize=7)
        ax.grid(True, which="major", alpha=0.3)
    d.fig = fig
    d.caption = (f"Each point is one scenario run under the baseline {label} = {base} (x) and "
                 f"under another setting (y): the pairs of `slipbench report --compare` (the "
                 f"same replicate and the same values of the other grid keys). Blue: both "
                 f"runs ok (the pairs the median d_ult ratio is computed on); red: at least one "
                 f"not ok. Above the diagonal the setting's ultimate error is larger.")
    return d


def search_progress(df: pd.DataFrame, rep: dict) -> Drawn:
    """A falsify search's objective per evaluation, with its threshold."""
    d = Drawn("search", "The search's evaluations")
    fz = rep.get("falsify")
    if not fz or fz.get("objective") not in df.columns:
        d.skipped = "no falsify result in the report."
        return d
    obj = fz["objective"]
    v = df[obj].to_numpy(dtype=float)
    idx = df["index"].to_numpy()
    ok = ok_mask(df)
    fig = _figure(9, 4.0)
    ax = fig.add_subplot()
    pos = np.isfinite(v) & (v > 0)
    log = pos.sum() > 0 and (v[pos].max() / v[pos].min() > 100)
    for m, col, lab in ((ok, "tab:blue", "ok"), (~ok, "tab:red", "not ok")):
        sel = m & np.isfinite(v) & (pos if log else True)
        ax.plot(idx[sel], v[sel], ".", color=col, label=f"{lab}: {int(sel.sum())}")
    if fz.get("threshold") is not None:
        ax.axhline(fz["threshold"], color="black", ls="--", lw=1,
                   label=f"threshold {g4(fz['threshold'])}")
    if fz.get("run") is not None and fz["run"] in set(idx):
        j = int(np.flatnonzero(idx == fz["run"])[0])
        ax.plot(idx[j], v[j], "*", color="gold", mec="black", ms=14,
                label=f"best: run {fz['run']}")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("evaluation (run index)")
    ax.set_ylabel(units.label(obj))
    ax.set_title(f"falsify ({fz.get('method')}): {fz.get('direction')} {obj}", fontsize=10)
    ax.legend(fontsize=8)
    d.fig = fig
    d.caption = (f"{obj} of each of the {len(df)} evaluations in order; the star is the best "
                 f"the search reports ({g4(fz.get('best'))} at run {fz.get('run')}), the "
                 f"dashed line the threshold of a counter-example.")
    return d
