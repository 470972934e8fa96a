"""Figures and one self-contained HTML page for any slipbench results file.

    python3 -m slipbench.plot RESULTS.h5 OUTDIR [--by KEY1,KEY2] [--compare KEY
                              [--baseline V]] [--worst N]

The canned scripts in studies/analysis/ know their study; this module knows
only the results format, so it works for a sampled study, a paired grid
study, a falsify search or a rare-event estimate alike. Every number the
page states comes from the C++ report (``report_json`` / ``compare_json``)
or is counted here from /runs with the report's own rules (reproduced below
where a figure needs them per run, e.g. the "eps decade" and "v_star bin"
strata), so the page and ``slipbench report`` never disagree.

OUTDIR receives bound_ratio.png, envelope_ratio.png, outside_heatmap.png,
outcomes.png, worst_runs.png, compare.png (with --compare), search.png (a
falsify search) and index.html, which embeds every figure as a data: URI,
so the page can be mailed or archived as one file. A figure that cannot be
drawn (no ok runs, no stored trajectories, a search instead of a sample) is
replaced on the page by a sentence saying why.

Exit status: 0 done; 2 bad input (not a results file, an unknown key, bad
arguments, a --compare that `slipbench report --compare` refuses); 3 an
OSError (a missing file, an unwritable OUTDIR). Errors are
one line on stderr, ``slipbench plot: <message>``.
"""

from __future__ import annotations

import argparse
import base64
import dataclasses
import html
import io
import math
import os
import re
import sys
from typing import Dict, List, Optional, Sequence, Tuple

import matplotlib
import numpy as np
import pandas as pd

# matplotlib's object API (Figure + its Agg canvas) instead of pyplot: no
# global backend is switched, so importing this module from a notebook or a
# GUI program leaves the caller's matplotlib state alone.
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import slipbench
from slipbench import _core

PROG = "slipbench plot"

# The report's stratum-key rules (include/slipbench/report/report.hpp).
EPS_DECADE, VSTAR_BIN = "eps decade", "v_star bin"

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


class UsageError(ValueError):
    """Bad arguments or input: exit status 2."""


# ---------------------------------------------------------------- formatting


def _g4(x) -> str:
    """printf's %.4g, as the report prints bin edges and percentages."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return "%.4g" % x


def _shortest(x: float) -> str:
    """std::to_chars(double): the shortest text that reads back to x, fixed
    or scientific whichever is shorter (fixed on a tie). The report labels
    numeric strata and compare settings this way, so labels built here
    match the JSON's."""
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    fixed = np.format_float_positional(x, trim="-")
    sci = np.format_float_scientific(x, trim="-", exp_digits=2)
    return fixed if len(fixed) <= len(sci) else sci


def _ratio(x) -> str:
    """A ratio for a title: NaN spelled out (a table's '-' reads as missing)."""
    return "NaN" if x is None or math.isnan(float(x)) else _g4(float(x))


def _pct(k: int, n: int) -> str:
    return "-" if n == 0 else _g4(100.0 * k / n) + "%"


def _num(x) -> str:
    """A JSON number for a table cell: null (NaN, inf) as '-'."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    return _g4(float(x))


# ---------------------------------------------------------- stratum labels


def _field_of(key: str) -> str:
    """The /runs field a stratum key reads ('eps decade' → contact.eps)."""
    return {EPS_DECADE: "contact.eps", VSTAR_BIN: "controller.v_star"}.get(key, key)


def stratum_labels(df: pd.DataFrame, key: str) -> Tuple[pd.Series, List[str]]:
    """Each run's stratum label for `key` and the labels in the report's
    order, computed by the report itself (slipbench._core.key_strata: the
    rules of include/slipbench/report/report.hpp, "Stratum keys") on the
    file `df` was read from (read_runs records it in df.attrs); rows of `df`
    are picked by its index, the row number in the file."""
    path = df.attrs.get("slipbench", {}).get("path")
    if path is None:
        raise UsageError("stratum_labels needs a DataFrame from slipbench.read_runs")
    of_row, order = _core.key_strata(path, key.strip())
    labels = pd.Series(of_row, dtype=object, name=key.strip())
    return labels.iloc[df.index.to_numpy()].set_axis(df.index), list(order)


# --------------------------------------------------------------- the counts


def _ok(df: pd.DataFrame) -> np.ndarray:
    return (df["outcome"].astype(str) == "ok").to_numpy()


def outside_counts(df: pd.DataFrame, field: str = "bound_ratio") -> Dict[str, int]:
    """Among ok runs: how many are outside (`field` > 1 or NaN, as the report
    counts a NaN bound_ratio), and of those how many are NaN or +inf."""
    ok = _ok(df)
    v = df[field].to_numpy(dtype=float)[ok]
    return {
        "ok": int(ok.sum()),
        "outside": int((~(v <= 1)).sum()),
        "nan": int(np.isnan(v).sum()),
        "inf": int(np.isposinf(v).sum()),
        "nonpositive": int((v <= 0).sum()),
    }


@dataclasses.dataclass
class OutsideTable:
    """The heat map's numbers: rows are `key1`'s strata, columns `key2`'s,
    in the report's order. `ok` and `outside` count runs; `fraction` is
    outside / ok (NaN where a cell has no ok run)."""

    key1: str
    key2: str
    ok: pd.DataFrame
    outside: pd.DataFrame
    fraction: pd.DataFrame


def outside_table(df: pd.DataFrame, key1: str, key2: str) -> OutsideTable:
    """Fraction of ok runs outside the ball (bound_ratio > 1, NaN counted
    outside) per (key1, key2) stratum cell."""
    l1, o1 = stratum_labels(df, key1)
    l2, o2 = stratum_labels(df, key2)
    ok = _ok(df)
    outside = ok & ~(df["bound_ratio"].to_numpy(dtype=float) <= 1)
    frame = pd.DataFrame({"a": l1.to_numpy(), "b": l2.to_numpy(), "ok": ok, "out": outside})
    sums = frame.groupby(["a", "b"])[["ok", "out"]].sum()
    n_ok = sums["ok"].unstack("b").reindex(index=o1, columns=o2).fillna(0).astype(int)
    n_out = sums["out"].unstack("b").reindex(index=o1, columns=o2).fillna(0).astype(int)
    for t in (n_ok, n_out):
        t.index.name, t.columns.name = key1, key2
    frac = n_out / n_ok.where(n_ok > 0)
    return OutsideTable(key1, key2, n_ok, n_out, frac)


# ------------------------------------------------------------- key choices


def study_entries(study_text: str, source: str = "<study text>") -> List[Tuple[str, str]]:
    """(section.key, value) of a study text, in file order, as the study
    reader parses it (slipbench._core.study_entries); ValueError naming
    `source` if it is not a valid study."""
    return [tuple(e) for e in _core.study_entries(study_text, source)]


def grid_keys(study_text: str) -> List[str]:
    """The study's grid(...) keys, which (with the replicate) identify the
    scenario a paired run belongs to."""
    return [k for k, v in study_entries(study_text) if v.startswith("grid(")]


def _n_labels(df: pd.DataFrame, key: str) -> int:
    return len(stratum_labels(df, key)[1])


def default_heatmap_keys(df: pd.DataFrame, report_by: Sequence[str],
                         study_text: str) -> List[str]:
    """The heat map's two keys when --by does not name two.

    The report's stratum keys that vary (two or more strata), the last two of
    them: the default (path.kind, eps decade, v_star bin) gives eps decade ×
    v_star bin, the operating map, while the path split is the histograms'.
    When fewer than two vary, the study's random keys (a distribution in the
    study text) with the most distinct values fill in, in study order on ties.
    """
    varying = [k for k in report_by if _n_labels(df, k) >= 2]
    keys = varying[-2:]
    if len(keys) < 2:
        used = {_field_of(k) for k in keys}
        cands = []
        for pos, (k, v) in enumerate(study_entries(study_text)):
            if "(" not in v or k.startswith("study.") or k not in df.columns or k in used:
                continue
            distinct = df[k].nunique(dropna=True)
            if distinct >= 2:
                cands.append((-distinct, pos, k))
        keys += [k for _, _, k in sorted(cands)][: 2 - len(keys)]
    # Nothing varies (e.g. one run): the report's keys, a one-cell map.
    for k in list(report_by)[::-1]:
        if len(keys) >= 2:
            break
        if k not in keys:
            keys.insert(0, k)
    return keys[:2]


def setting_labels(df: pd.DataFrame, keys: Sequence[str]) -> pd.Series:
    """Each run's setting of the compared keys as the report labels it:
    the values joined by ', ', numbers in shortest form."""
    parts = []
    for k in keys:
        c = df[k]
        if c.dtype == object or isinstance(c.dtype, pd.CategoricalDtype):
            parts.append(c.astype(str))
        else:
            parts.append(pd.Series([_shortest(x) for x in c.to_numpy(dtype=float)],
                                   index=df.index))
    out = parts[0]
    for p in parts[1:]:
        out = out + ", " + p
    return out


def compare_pairs(df: pd.DataFrame, keys: Sequence[str], study_text: str,
                  baseline: Optional[str] = None) -> Tuple[str, Dict[str, pd.DataFrame]]:
    """The pairs `slipbench report --compare` forms (report.hpp
    write_compare): runs with the same replicate and the same values of the
    study's other grid keys, one run per setting. Returns (baseline, {setting:
    DataFrame with index_base, index, d_ult_base, d_ult, ok_base, ok}) for each
    non-baseline setting, settings in order of first appearance."""
    label = setting_labels(df, keys)
    other = [k for k in grid_keys(study_text) if k not in keys and k in df.columns]
    group = pd.Series([_shortest(r) for r in df["replicate"].to_numpy(dtype=float)],
                      index=df.index)
    for k in other:
        group = group + "\x1f" + setting_labels(df, [k])
    settings = list(dict.fromkeys(label))
    base = baseline if baseline is not None else settings[0]
    frame = pd.DataFrame({"setting": label, "group": group, "index": df["index"],
                          "d_ult": df["d_ult"].astype(float), "ok": _ok(df)})
    b = frame[frame.setting == base].set_index("group")
    pairs = {}
    for s in settings:
        if s == base:
            continue
        o = frame[frame.setting == s].set_index("group")
        j = b.join(o, how="inner", lsuffix="_base")
        pairs[s] = j[["index_base", "index", "d_ult_base", "d_ult", "ok_base", "ok"]]
    return base, pairs


# ----------------------------------------------------------------- figures


@dataclasses.dataclass
class Drawn:
    """One figure of the page: drawn (fig) or replaced by `skipped`."""

    name: str  # file name without .png
    title: str
    caption: str = ""
    fig: Optional[Figure] = None
    skipped: str = ""
    data: Dict[str, object] = dataclasses.field(default_factory=dict)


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


def _is_search(strategy: str) -> bool:
    return not strategy.startswith("sample")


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
    ok = _ok(df)
    v = df[field].to_numpy(dtype=float)
    drawable = ok & np.isfinite(v) & (v > 0)
    share = f"{c['outside']} of {c['ok']} ok runs ({_pct(c['outside'], c['ok'])})"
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
    ax.set_xlabel(f"{field} (log scale)")
    ax.set_ylabel("ok runs")
    ax.set_title(f"{field}: outside the {short} {share}\n{not_drawn}", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", title=f"NaN: {c['nan']}, +inf: {c['inf']}",
              title_fontsize=8)
    d.fig = fig
    sample_note = (f" The runs were chosen by the {strategy.split()[0]} strategy, not drawn "
                   f"independently from the study's distributions: the share counts runs, it "
                   f"is not a probability." if _is_search(strategy) else "")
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
    if _is_search(strategy):
        d.skipped = (f"the runs were chosen by the {strategy.split()[0]} strategy, not drawn "
                     f"independently from the study's distributions, so a cell's share "
                     f"outside would estimate nothing (the histograms count them instead).")
        return d
    if not _ok(df).any():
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
    ax.set_xlabel(key2)
    ax.set_ylabel(key1)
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
    """`runs` sorted as the runner ranks the worst (ranks_worse,
    src/io/row_schema_internal.hpp): runs not ok first by index, then ok
    runs by bound_ratio descending, NaN last, ties by index. (The file lists
    its stored trajectories in HDF5 name order, run_10 before run_3.)"""
    rec = df.set_index("index")

    def rank(k):
        ok = str(rec.at[k, "outcome"]) == "ok"
        br = float(rec.at[k, "bound_ratio"])
        if not ok:
            return (0, 0, 0.0, k)
        if math.isnan(br):
            return (1, 1, 0.0, k)
        return (1, 0, -br, k)

    return sorted((int(k) for k in runs if int(k) in rec.index), key=rank)


def search_order(df: pd.DataFrame, runs: Sequence[int], falsify: dict) -> List[int]:
    """`runs` sorted best first by a falsify search's objective (its
    direction), NaN last: the search stores its best runs' trajectories."""
    rec = df.set_index("index")
    sign = -1.0 if falsify.get("direction", "max") == "max" else 1.0

    def rank(k):
        v = float(rec.at[k, falsify["objective"]])
        return (math.isnan(v), 0.0 if math.isnan(v) else sign * v, k)

    return sorted((int(k) for k in runs if int(k) in rec.index), key=rank)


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
    fz = rep.get("falsify") or {}
    if fz.get("objective") in df.columns:
        runs = search_order(df, stored, fz)[:n]
        which = (f"the search's best evaluations (its worst cases for the controller), "
                 f"ranked by its objective ({fz.get('direction')} {fz['objective']})")
    else:
        runs = worst_order(df, stored)[:n]
        which = ("the worst runs, ranked as the runner ranks them (not ok first, then the "
                 "largest bound_ratio)")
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
        if not study_error:  # the path is made from the study
            try:
                px, py = traj.path_xy()
                ax.plot(px, py, color="0.6", lw=1.0, label="reference path")
            except (ValueError, RuntimeError) as e:
                notes.append(f"run {k}: path not drawn ({e})")
        ok = r.get("outcome") == "ok"
        ax.plot(traj.x1, traj.x2, color="tab:blue" if ok else "tab:red", lw=1.0,
                label="robot")
        if len(traj):
            ax.plot(traj.x1[0], traj.x2[0], "o", color="tab:green", ms=6, label="start")
            ax.plot(traj.x1[-1], traj.x2[-1], "x", color="black", ms=6, label="end")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"run {k}: {r.get('outcome')}\nbound_ratio {_ratio(r.get('bound_ratio'))}, "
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
    grey = "" if study_error else " the reference path in grey,"
    d.caption = (f"{drawn} of the {len(stored)} stored trajectories, {which}: robot "
                 f"position (x1, x2) in blue (ok) or red,{grey} the "
                 f"start as a green dot, the end as a cross."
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
        ax.set_title(f"{s} vs {base}: {len(p)} pairs\nmedian ratio {_num(r.get('median'))} "
                     f"[{_num(r.get('ci_lo'))}, {_num(r.get('ci_hi'))}] (n = {r.get('n', 0)})",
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
    ok = _ok(df)
    fig = _figure(9, 4.0)
    ax = fig.add_subplot()
    pos = np.isfinite(v) & (v > 0)
    log = pos.sum() > 0 and (v[pos].max() / v[pos].min() > 100)
    for m, col, lab in ((ok, "tab:blue", "ok"), (~ok, "tab:red", "not ok")):
        sel = m & np.isfinite(v) & (pos if log else True)
        ax.plot(idx[sel], v[sel], ".", color=col, label=f"{lab}: {int(sel.sum())}")
    if fz.get("threshold") is not None:
        ax.axhline(fz["threshold"], color="black", ls="--", lw=1,
                   label=f"threshold {_g4(fz['threshold'])}")
    if fz.get("run") is not None and fz["run"] in set(idx):
        j = int(np.flatnonzero(idx == fz["run"])[0])
        ax.plot(idx[j], v[j], "*", color="gold", mec="black", ms=14,
                label=f"best: run {fz['run']}")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("evaluation (run index)")
    ax.set_ylabel(obj)
    ax.set_title(f"falsify ({fz.get('method')}): {fz.get('direction')} {obj}", fontsize=10)
    ax.legend(fontsize=8)
    d.fig = fig
    d.caption = (f"{obj} of each of the {len(df)} evaluations in order; the star is the best "
                 f"the search reports ({_g4(fz.get('best'))} at run {fz.get('run')}), the "
                 f"dashed line the threshold of a counter-example.")
    return d


# -------------------------------------------------------------------- page


def headline_sentences(rep: dict, strategy: str) -> List[str]:
    """The report's headline as sentences, from its JSON (the same wording
    as the text report)."""
    out = []
    fz = rep.get("falsify")
    if fz:
        held = "requirements held" if fz.get("requirements_held") else "requirements not held"
        out.append(f"falsify ({fz.get('method')}): {fz.get('direction')} {fz.get('objective')} = "
                   f"{_num(fz.get('best'))} at run {fz.get('run')} after "
                   f"{fz.get('evaluations')} evaluations; {held}.")
        out.append(f"{fz.get('counterexamples')} counter-examples ({fz.get('objective')} > "
                   f"{_num(fz.get('threshold'))} with the requirements held), "
                   f"{fz.get('unconverged')} of them unconverged.")
    elif _is_search(strategy):
        out.append(f"Strategy: {strategy}. The runs were chosen by the method, not drawn "
                   f"independently, so the shares below count runs, not probabilities.")

    def share(k, n, ci):
        s = f"{k} of {n} runs"
        if n and ci and ci[0] is not None:
            s += f" ({_pct(k, n)}, 95% CI [{_g4(100 * ci[0])}%, {_g4(100 * ci[1])}%])"
        return s

    h, hf = rep["headline"], rep["headline_filleted"]
    s = (f"Lemma 1 holds in {share(h['inside'], h['n'], h.get('ci'))} on smooth paths (circle, "
         f"spline, line) with Assumption 1 held and outcome ok"
         + (" (no such runs)" if h["n"] == 0 else ""))
    if hf["n"] > 0:
        s += (f", and in {share(hf['inside'], hf['n'], hf.get('ci'))} on filleted rhombi "
              f"(curvature jumps at the tangent points)")
    if h.get("other_law_runs"):
        s += (f" (runs of controller.law = pena2014 only, whose theorem it is; the "
              f"{h['other_law_runs']} runs of other laws: report --compare controller.law)")
    out.append(s + ".")
    he, hfe = rep["headline_envelope"], rep["headline_filleted_envelope"]
    if h["n"] + hf["n"] > 0:
        s = (f"Lemma 1's envelope (envelope_ratio ≤ 1) is kept in {he['kept']} of {he['n']} "
             f"runs on smooth paths")
        if hf["n"] > 0:
            s += f", and in {hfe['kept']} of {hfe['n']} runs on filleted rhombi"
        out.append(s + ".")
        if rep.get("unconverged_outside") is not None:
            out.append(f"Unconverged: {rep['unconverged_outside']} of the runs outside the ball "
                       f"(envelope transient > 1% of the ball at t_ult).")
    return out


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    e = html.escape
    head = "".join(f"<th>{e(h)}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>"
                     for r in rows)
    c = f' class="{cls}"' if cls else ""
    return f"<table{c}><thead><tr>{head}</tr></thead><tbody>\n{body}\n</tbody></table>"


def strata_table(rep: dict) -> str:
    by, names = rep.get("by", []), list(rep.get("outcomes", {}))
    header = list(by) + ["runs"] + names + ["ok", "inside", "inside 95% CI", "br p50",
                                            "br p95", "br p99", "br max", "d_ult p95",
                                            "A1 held", "worst runs"]
    rows = []
    for st in rep.get("strata", []):
        ci = st.get("inside_ci") or [None, None]
        br = st.get("bound_ratio", {})
        rows.append([st["key"].get(k, "") for k in by] + [st["runs"]]
                    + [st["outcomes"].get(o, 0) for o in names]
                    + [st["ok"], _num(st.get("inside_fraction")),
                       f"[{_num(ci[0])}, {_num(ci[1])}]", _num(br.get("p50")),
                       _num(br.get("p95")), _num(br.get("p99")), _num(br.get("max")),
                       _num(st.get("d_ult_p95")), _num(st.get("assumption1_held_fraction")),
                       ", ".join(map(str, st.get("worst", [])))])
    return _table(header, rows, "strata")


def compare_tables(cmp: dict) -> str:
    """The tables of `slipbench report --compare --json`, one block per
    stratum (all runs first)."""
    parts = [f"<p>Compared: {html.escape(', '.join(cmp['compare']))}; settings: "
             f"{html.escape(', '.join(cmp['settings']))}; baseline "
             f"<b>{html.escape(cmp['baseline'])}</b>; {cmp['runs']} runs. Pairs: the same "
             f"replicate and the same values of the other grid keys. b/c: pairs where only the "
             f"baseline / only the setting succeeded (exact McNemar p); d_ult ratio = setting / "
             f"baseline over the pairs where both are ok, median with its order-statistic CI "
             f"(level shown) and the exact sign test.</p>"]
    for st in cmp["strata"]:
        lab = ", ".join(f"{k} = {v}" for k, v in st["key"].items()) or "all runs"
        parts.append(f"<h3>{html.escape(lab)} ({st['runs']} runs)</h3>")
        parts.append(_table(
            ["setting", "runs", "ok", "inside d*", "envelope kept", "d_ult p50", "d_ult p95",
             "corner_dev p50", "u_max p50", "sat_fraction mean", "cpu s p50"],
            [[s["setting"], s["runs"], _num(s["ok_rate"]), _num(s["inside_d_star_rate"]),
              _num(s["envelope_kept_rate"]), _num(s["d_ult_p50"]), _num(s["d_ult_p95"]),
              _num(s["corner_dev_p50"]), _num(s["u_max_p50"]), _num(s["sat_fraction_mean"]),
              _num(s["cpu_seconds_p50"])] for s in st["settings"]], "compare-settings"))
        rows = []
        for p in st["paired"]:
            r = p["d_ult_ratio"]
            rows.append([p["setting"], p["pairs"],
                         f"{p['ok']['baseline_only']}/{p['ok']['setting_only']}",
                         _num(p["ok"]["mcnemar_p"]),
                         f"{p['inside_d_star']['baseline_only']}/"
                         f"{p['inside_d_star']['setting_only']}",
                         _num(p["inside_d_star"]["mcnemar_p"]), r["n"], _num(r["median"]),
                         f"[{_num(r['ci_lo'])}, {_num(r['ci_hi'])}]", _num(r["ci_level"]),
                         f"{r['above']}/{r['below']}", _num(r["sign_test_p"])])
        parts.append(_table(["setting", "pairs", "ok b/c", "McNemar p", "inside d* b/c",
                             "McNemar p", "ratio n", "d_ult ratio median", "CI", "CI level",
                             "above/below", "sign-test p"], rows, "compare-paired"))
    return "\n".join(parts)


CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px;
       color: #222; line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.5em; } h2 { border-bottom: 1px solid #ccc; margin-top: 1.6em; }
.meta { color: #555; } #figures-status { color: #555; font-size: 0.9em; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.92em; color: #333; max-width: 60em; }
p.skipped { background: #fff7e0; border-left: 4px solid #e0b000; padding: 0.4em 0.8em; }
table { border-collapse: collapse; font-size: 0.8em; margin: 0.6em 0; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right;
         white-space: nowrap; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
.scroll { overflow-x: auto; }
"""

# Counts the figures that decoded (complete with a nonzero natural width)
# once the page has loaded, and says so in the DOM: a browser test (and a
# reader) can tell a page whose images are broken from one that is fine.
LOAD_SCRIPT = """
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var good = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute("data-figures-loaded", good + "/" + imgs.length);
  document.getElementById("figures-status").textContent =
    good + " of " + imgs.length + " figures loaded";
});
"""


def page(path: str, df: pd.DataFrame, rep: dict, figs: Sequence[Drawn],
         pngs: Dict[str, bytes], cmp: Optional[dict], study_error: str = "") -> str:
    """The self-contained index.html: figures as base64 data: URIs, inline
    CSS and script, no reference to any other file. `study_error`: why the
    stored study text is not a valid study (the page shows it as stored)."""
    e = html.escape
    meta = df.attrs.get("slipbench", {})
    strategy = str(meta.get("strategy", ""))
    study_text = str(meta.get("study", ""))
    name = "" if study_error else dict(study_entries(study_text)).get("study.name", "")
    fname = os.path.basename(path)
    n_img = sum(1 for f in figs if f.name in pngs)
    method = strategy.split()[0] if strategy else "?"
    extent = ("" if rep.get("complete", True) else ", incomplete") + \
        (f", shard {e(str(rep['shard']))}" if rep.get("shard") else "")
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>slipbench: {e(fname)}</title>", f"<style>{CSS}</style></head>",
           f'<body data-figures-loaded="0/{n_img}">',
           f"<h1>{e(fname)}: study {e(name or '(unnamed)')}, strategy {e(method)}</h1>",
           f'<p class="meta">strategy: {e(strategy)}<br>{rep["runs"]} runs '
           f'({rep.get("runs_planned", "?")} planned{extent}); seed '
           f'{e(str(meta.get("seed", "?")))}; written {e(str(meta.get("created", "?")))} by '
           f'slipbench {e(str(meta.get("slipbench_version", "?")))}; results format '
           f'{e(str(meta.get("format_version", "?")))}</p>',
           f'<p id="figures-status">{n_img} figures (the count of those loaded appears here '
           f'once the page has loaded)</p>',
           '<section id="headline"><h2>Headline</h2>']
    out += [f"<p>{e(s)}</p>" for s in headline_sentences(rep, strategy)]
    outcomes = rep.get("outcomes", {})
    out.append(_table(["outcome", "runs", "share"],
                      [[o, k, _pct(k, rep["runs"])] for o, k in outcomes.items()], "outcomes"))
    out.append("</section>")

    out.append('<section id="figures"><h2>Figures</h2>')
    for f in figs:
        if f.name in pngs:
            b64 = base64.b64encode(pngs[f.name]).decode("ascii")
            attrs = "".join(f' data-{k}="{e(str(v))}"' for k, v in f.data.items()
                            if isinstance(v, (int, str)))
            out.append(f'<figure id="fig-{f.name}"{attrs}><img alt="{e(f.title)}" '
                       f'src="data:image/png;base64,{b64}">'
                       f"<figcaption><b>{e(f.name)}.png</b>: {e(f.caption)}</figcaption></figure>")
        else:
            out.append(f'<p class="skipped" id="fig-{f.name}"><b>{e(f.name)}.png</b> not '
                       f'drawn: {e(f.skipped)}</p>')
    out.append("</section>")

    out.append('<section id="strata"><h2>Per stratum</h2>')
    out.append("<p>Among ok runs: inside = share with bound_ratio ≤ 1 (NaN counts as outside) "
               "with its 95% Clopper-Pearson CI; br = bound_ratio quantiles; A1 held = share "
               "with Assumption 1 held; the three worst runs of each stratum.</p>")
    out.append(f'<div class="scroll">{strata_table(rep)}</div></section>')

    if cmp is not None:
        out.append('<section id="compare"><h2>Paired comparison</h2>')
        out.append(f'<div class="scroll">{compare_tables(cmp)}</div>')
        out.append("</section>")

    out.append('<section id="study"><h2>Study</h2>')
    if study_error:
        out.append(f'<p class="skipped" id="study-invalid">The stored study text (below, as '
                   f'stored) is not a valid study: {e(study_error)}. The report and the '
                   f'figures from /runs do without it; left out are the reference paths under '
                   f'the stored trajectories and the study keys that fill in the heat map\'s '
                   f'keys when the report\'s strata vary too little.</p>')
    out.append(f'<pre>{e(study_text)}</pre></section>')
    out.append(f"<script>{LOAD_SCRIPT}</script>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


# -------------------------------------------------------------------- main


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are our one line and exit status 2."""

    def error(self, message):
        raise UsageError(f"{message} (see {PROG} --help)")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Figures and an HTML page for a slipbench results file.")
    p.add_argument("results", help="the results file (.h5)")
    p.add_argument("outdir", help="the directory the figures and index.html go to")
    p.add_argument("--by", help="stratum keys KEY1[,KEY2,...] as `slipbench report --by`; "
                                "the heat map uses the first two")
    p.add_argument("--compare", help="a grid key (or KEY,KEY) whose settings are compared paired")
    p.add_argument("--baseline", help="the baseline setting of --compare")
    p.add_argument("--worst", type=int, default=6, help="stored trajectories drawn (default 6)")
    return p


def _split(s: Optional[str]) -> List[str]:
    return [k.strip() for k in (s or "").split(",") if k.strip()]


def _strip_prefix(msg: str) -> str:
    """The report's messages start with 'report[ --by]: '; ours with PROG."""
    return re.sub(r"^report( --\w+)?: ", "", msg)


def make_plots(path: str, outdir: str, by: Sequence[str] = (), compare: Sequence[str] = (),
               baseline: Optional[str] = None, worst: int = 6,
               log=print) -> List[str]:
    """Writes the figures and index.html; returns the files written.
    Raises UsageError/ValueError for bad input, OSError for I/O failures."""
    try:
        path, outdir = slipbench._path(path), slipbench._path(outdir)
    except ValueError as e:  # a NUL byte: the name would be cut short
        raise UsageError(str(e)) from None
    if os.path.exists(outdir) and not os.path.isdir(outdir):
        raise UsageError(f"{outdir}: exists and is not a directory")
    try:  # an int, as every integer argument of the package (slipbench._integer)
        worst = slipbench._integer(worst, "--worst", "expected a count >= 0", bits=32)
    except ValueError as e:
        raise UsageError(str(e)) from None
    if worst < 0:
        raise UsageError(f"--worst {worst}: expected a count >= 0")
    if baseline and not compare:
        raise UsageError("--baseline needs --compare KEY")
    try:
        # Not read_runs: a damaged /trajectories group leaves /runs intact, so
        # the page is drawn without the trajectories and says why.
        df = slipbench._runs_frame(path)
    except ValueError as e:
        raise UsageError(str(e)) from None
    meta = df.attrs["slipbench"]
    trajectories_error = meta.pop("trajectories_error")
    strategy, study_text = str(meta.get("strategy", "sample")), str(meta.get("study", ""))
    try:
        rep = slipbench.report_json(path, by=list(by))
    except ValueError as e:
        raise UsageError(f"--by: {_strip_prefix(str(e))}") from None

    cmp = None
    if compare:
        # Refused as `slipbench report --compare` refuses it (exit 2): a key
        # the file does not vary, one without pairs, an unknown baseline. (A
        # page drawn without the comparison asked for would exit 0 where the
        # report exits 2.)
        try:
            cmp = slipbench.compare_json(path, list(compare), baseline, None)
        except ValueError as e:
            raise UsageError(f"--compare: {_strip_prefix(str(e))}") from None

    # The stored study (its checksum intact) may still not be a valid study.
    # The report reads none of it, so the page degrades as the report does:
    # what needs only /runs is drawn, and the page says what is left out.
    study_error = ""
    try:
        study_entries(study_text, f"{path}:/study")
    except ValueError as e:
        study_error = str(e)
        print(f"{PROG}: warning: {study_error} (drawn without the study: no reference paths)",
              file=sys.stderr)
    usable_study = "" if study_error else study_text

    rule = ("the report's stratum keys that vary, the last two, filled in with the study's "
            "random keys with the most distinct values")
    if len(by) >= 2:
        hkeys, how = list(by[:2]), "the first two --by keys"
    elif by:
        hkeys = default_heatmap_keys(df, rep["by"], usable_study)
        hkeys = [by[0]] + [k for k in hkeys if k != by[0]][:1]
        how = f"{by[0]} from --by, the other by the default rule ({rule})"
    else:
        hkeys, how = default_heatmap_keys(df, rep["by"], usable_study), rule
    if study_error and len(by) < 2:
        how += " (the stored study is not valid: no study key filled in)"

    figs = [ratio_histogram(df, "bound_ratio", strategy),
            ratio_histogram(df, "envelope_ratio", strategy),
            outside_heatmap(df, hkeys[0], hkeys[-1], strategy, how),
            outcome_bars(rep),
            worst_runs(path, df, list(meta.get("trajectories", [])), worst, rep,
                       trajectories_error, study_error)]
    if strategy.startswith("falsify"):
        figs.append(search_progress(df, rep))
    if cmp is not None:
        figs.append(compare_scatter(df, list(compare), study_text, cmp))

    os.makedirs(outdir, exist_ok=True)
    written, pngs = [], {}
    for f in figs:
        if f.fig is None:
            log(f"not drawn: {f.name}.png: {f.skipped}")
            continue
        buf = io.BytesIO()
        f.fig.savefig(buf, format="png", dpi=100)
        pngs[f.name] = buf.getvalue()
        out = os.path.join(outdir, f.name + ".png")
        with open(out, "wb") as fh:
            fh.write(pngs[f.name])
        written.append(out)
        log(f"wrote {out}")
    out = os.path.join(outdir, "index.html")
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(page(path, df, rep, figs, pngs, cmp, study_error))
    written.append(out)
    log(f"wrote {out}")
    return written


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The command line; returns the exit status (0, 2 bad input, 3 I/O)."""
    try:
        a = _parser().parse_args(argv)
        if a.compare is not None and not _split(a.compare):
            # As `slipbench report --compare ''` (it drew no comparison, exit 0).
            raise UsageError(f"--compare '{a.compare}': give a key")
        make_plots(a.results, a.outdir, _split(a.by), _split(a.compare), a.baseline, a.worst)
    except OSError as e:
        msg = f"{e.filename}: {e.strerror}" if e.filename and e.strerror else str(e)
        print(f"{PROG}: {msg}", file=sys.stderr)
        return 3
    except UsageError as e:
        print(f"{PROG}: {(str(e).splitlines() or ['bad input'])[0]}", file=sys.stderr)
        return 2
    except SystemExit as e:  # --help
        return int(e.code or 0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
