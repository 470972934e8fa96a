"""The numbers the figures and the page of ``slipbench plot`` draw from /runs:
each run's stratum label, the counts outside the ball, the heat map's keys,
the pairs of a paired comparison, and the number formats.

Nothing here re-implements a rule of the C++ report: stratum labels come
from ``_core.key_strata``, the counts outside the ball or the envelope
(per heat-map cell and in all) from ``_core.outside_counts`` and the pairs
of a paired comparison from ``_core.compare_pairs``, all computed by the
report's own code (include/slipbench/report/report.hpp); numbers are
written by the report's own formatters (``_core.format_g4``,
``format_shortest``, ``format_value``, ``format_percent``,
``format_share``: src/util/text.hpp). This module only puts them into
DataFrames; tests/python/test_plot.py checks them against the report and
tests/python/test_report_numbers.py against the pandas counts they replaced.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import pandas as pd

from slipbench import _core

# The report's stratum-key rules (include/slipbench/report/report.hpp).
EPS_DECADE, VSTAR_BIN = "eps decade", "v_star bin"


class UsageError(ValueError):
    """Bad arguments or input: exit status 2."""


def is_search(strategy: str) -> bool:
    """Whether the runs were chosen (CMA-ES, subset simulation), not drawn
    independently from the study's distributions: the report's "sample"
    flag negated (src/report/aggregate.cpp; falsify --method random and
    estimate --method crude draw independent points, a sample)."""
    return not _core.is_sample_strategy(strategy)


# ---------------------------------------------------------------- formatting
#
# The report's formats, from the C++ (util/text.hpp through _core); what is
# Python's here is only a JSON null (None), written "-" as the report writes
# a NaN.


def g4(x) -> str:
    """The report's %.4g ("-" for NaN or None)."""
    return "-" if x is None else _core.format_g4(float(x))


def ratio(x) -> str:
    """A ratio for a title: NaN spelled out (a table's '-' reads as missing)."""
    return "NaN" if x is None or math.isnan(float(x)) else g4(x)


def pct(k: int, n: int) -> str:
    """k of n as the report's percentage, g4(100 k / n) + '%' ('-' if n = 0)."""
    return _core.format_percent(int(k), int(n))


def share(k: int, n: int, ci) -> str:
    """'K of N runs (P%, 95% CI [LO%, HI%])' as the report's headline writes
    a share, `ci` the report's [lo, hi] (JSON); 'K of N runs' without one."""
    if n and ci and ci[0] is not None:
        return _core.format_share(int(k), int(n), float(ci[0]), float(ci[1]))
    return f"{k} of {n} runs"


def num(x) -> str:
    """A JSON number for a table cell: null (NaN, inf) as '-'."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    return g4(x)


# ---------------------------------------------------------- stratum labels


def _field_of(key: str) -> str:
    """The /runs field a stratum key reads ('eps decade' → contact.eps)."""
    return {EPS_DECADE: "contact.eps", VSTAR_BIN: "controller.v_star"}.get(key, key)


def _path_of(df: pd.DataFrame, what: str) -> str:
    """The results file `df` was read from (read_runs records it in df.attrs)."""
    path = df.attrs.get("slipbench", {}).get("path")
    if path is None:
        raise UsageError(f"{what} needs a DataFrame from slipbench.read_runs")
    return path


def stratum_labels(df: pd.DataFrame, key: str) -> Tuple[pd.Series, List[str]]:
    """Each run's stratum label for `key` and the labels in the report's
    order, computed by the report itself (slipbench._core.key_strata: the
    rules of include/slipbench/report/report.hpp, "Stratum keys") on the
    file `df` was read from (read_runs records it in df.attrs); rows of `df`
    are picked by its index, the row number in the file."""
    of_row, order = _core.key_strata(_path_of(df, "stratum_labels"), key.strip())
    labels = pd.Series(of_row, dtype=object, name=key.strip())
    return labels.iloc[df.index.to_numpy()].set_axis(df.index), list(order)


# --------------------------------------------------------------- the counts


def ok_mask(df: pd.DataFrame) -> np.ndarray:
    """Which runs ended ok (outcome "ok")."""
    return (df["outcome"].astype(str) == "ok").to_numpy()


def outside_counts(df: pd.DataFrame, field: str = "bound_ratio") -> Dict[str, int]:
    """Among ok runs: how many are outside (`field` > 1 or NaN, as the report
    counts a NaN bound_ratio), and of those how many are NaN or +inf, and how
    many are zero or negative; counted by the report (_core.outside_counts)
    on the file `df` was read from."""
    c = _core.outside_counts(_path_of(df, "outside_counts"), field, [])
    return {"ok": c["total_ok"], "outside": c["total_outside"], "nan": c["nan"],
            "inf": c["inf"], "nonpositive": c["nonpositive"]}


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
    outside) per (key1, key2) stratum cell, counted by the report
    (_core.outside_counts) on the file `df` was read from."""
    c = _core.outside_counts(_path_of(df, "outside_table"), "bound_ratio", [key1, key2])
    o1, o2 = c["labels"]

    def table(counts):
        return pd.DataFrame(np.asarray(counts, dtype=np.int64).reshape(len(o1), len(o2)),
                            index=pd.Index(o1, name=key1), columns=pd.Index(o2, name=key2))

    n_ok, n_out = table(c["ok"]), table(c["outside"])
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
    the values joined by ', ', numbers in shortest form and a NaN as what
    unset means for the key (_core.format_value: 'continuous' for
    controller.rate, 'exact' for the inertia estimates, else 'NaN')."""
    parts = []
    for k in keys:
        c = df[k]
        if c.dtype == object or isinstance(c.dtype, pd.CategoricalDtype):
            parts.append(c.astype(str))
        else:
            parts.append(pd.Series([_core.format_value(k, float(x))
                                    for x in c.to_numpy(dtype=float)], index=df.index))
    out = parts[0]
    for p in parts[1:]:
        out = out + ", " + p
    return out


def compare_pairs(df: pd.DataFrame, keys: Sequence[str], study_text: str,
                  baseline: Optional[str] = None) -> Tuple[str, Dict[str, pd.DataFrame]]:
    """The pairs `slipbench report --compare` forms (report.hpp
    write_compare): runs with the same replicate and the same values of the
    study's other grid keys, one run per setting, formed by the report
    itself (_core.compare_pairs, which reads the study stored in the file
    `df` was read from; `study_text` is not used, kept for callers). Returns
    (baseline, {setting: DataFrame with index_base, index, d_ult_base,
    d_ult, ok_base, ok}) for each non-baseline setting, settings in order of
    first appearance, pairs in the baseline runs' order. ValueError as the
    report refuses the comparison (a key it does not vary, no pairs, an
    unknown baseline)."""
    del study_text
    base, settings, pairs = _core.compare_pairs(_path_of(df, "compare_pairs"), list(keys),
                                                baseline or "")
    frame = pd.DataFrame({"index": df["index"], "d_ult": df["d_ult"].astype(float),
                          "ok": ok_mask(df)}, index=df.index)
    out = {}
    others = [s for s in settings if s != base]
    for s, p in zip(others, pairs):
        rows = np.asarray(p, dtype=np.int64).reshape(-1, 2)
        b, o = frame.loc[rows[:, 0]], frame.loc[rows[:, 1]]
        out[s] = pd.DataFrame({"index_base": b["index"].to_numpy(), "index": o["index"].to_numpy(),
                               "d_ult_base": b["d_ult"].to_numpy(), "d_ult": o["d_ult"].to_numpy(),
                               "ok_base": b["ok"].to_numpy(), "ok": o["ok"].to_numpy()})
    return base, out
