"""Figures and one self-contained HTML page for any slipbench results file.

    python3 -m slipbench.plot RESULTS.h5 OUTDIR [--by KEY1,KEY2] [--compare KEY
                              [--baseline V]] [--worst N]
    python3 -m slipbench.plot TRAJ.h5 OUTDIR

The canned scripts in studies/analysis/ know their study; this module knows
only the results format, so it works for a sampled study, a paired grid
study, a falsify search or a rare-event estimate alike. Every number the
page states comes from the C++ report (``report_json`` / ``compare_json``)
or is counted from /runs with the report's own definitions, strata from the
report itself (``_core.key_strata``), and is written with the report's own
formatters (``_core.format_g4`` etc., src/util/text.hpp), so the page and
``slipbench report`` never disagree.

This module is the entry point (the command line and ``make_plots``); the
figures are drawn by slipbench.figures, the page written by slipbench.page,
and the numbers both state are counted by slipbench.plot_data. Their public
names are importable from here too, as before the split.

OUTDIR receives bound_ratio.png, envelope_ratio.png, outside_heatmap.png,
outcomes.png, worst_runs.png, run_K.png (one per stored worst run, up to
--worst: slipbench.trajectory_figures), compare.png (with --compare),
search.png (a falsify search) and index.html, which embeds every figure as a data: URI,
so the page can be mailed or archived as one file. A figure that cannot be
drawn (no ok runs, no stored trajectories, a search instead of a sample) is
replaced on the page by a sentence saying why.

Given a trajectory file (``slipbench simulate`` or ``replay``) instead,
OUTDIR receives trajectory.png (the run against Lemma 1's bounds) and an
index.html with it, the run's record and its study.

Exit status: 0 done; 2 bad input (not a results file, an unknown key, bad
arguments, a --compare that `slipbench report --compare` refuses); 3 an
OSError (a missing file, an unwritable OUTDIR). Errors are
one line on stderr, ``slipbench plot: <message>``.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import sys
import textwrap
from typing import Dict, List, Optional, Sequence, Tuple

import slipbench

# The public names of the figures, the page and their numbers, importable
# from slipbench.plot as before they were split off.
from slipbench.figures import (MAX_OUTCOME_BARS, OUTCOME_COLORS, SMOOTHNESS, Drawn,
                               compare_scatter, outcome_bars, outside_heatmap, ratio_histogram,
                               search_order, search_progress, worst_order, worst_runs)
from slipbench.page import (CSS, LOAD_SCRIPT, compare_tables, headline_sentences, page, strata_table,
                            trajectory_page)
from slipbench.plot_data import (EPS_DECADE, VSTAR_BIN, OutsideTable, UsageError, compare_pairs,
                                 default_heatmap_keys, grid_keys, outside_counts, outside_table,
                                 setting_labels, stratum_labels, study_entries)
from slipbench.trajectory_figures import stored_run_figures, trajectory_figure

__all__ = [
    "CSS", "Drawn", "EPS_DECADE", "LOAD_SCRIPT", "MAX_OUTCOME_BARS", "OUTCOME_COLORS", "PROG",
    "SMOOTHNESS", "OutsideTable", "UsageError", "VSTAR_BIN", "compare_pairs", "compare_scatter",
    "compare_tables", "default_heatmap_keys", "grid_keys", "headline_sentences", "main",
    "make_plots", "outcome_bars", "outside_counts", "outside_heatmap", "outside_table", "page",
    "ratio_histogram", "search_order", "search_progress", "setting_labels", "strata_table",
    "stratum_labels", "study_entries", "trajectory_figure", "worst_order", "worst_runs",
]

PROG = "slipbench plot"


# -------------------------------------------------------------------- main


USAGE = (f"{PROG} RESULTS.h5 OUTDIR [--by K1,K2] [--compare KEY [--baseline V]] [--worst N] "
         "[--quiet]")

# Examples that work from a checkout, after `slipbench run`'s (as every
# command's --help ends; tests/python/test_cli_conventions.py runs them).
EXAMPLES = (
    f"{PROG} default.h5 figures",
    f"{PROG} default.h5 figures --by path.kind,contact.eps --worst 3",
)


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are our one line and exit status 2, and whose
    --help is the C++ commands' (src/cli/main.cpp print_help, Boost's
    layout): the usage line, "plot options:" with each option as
    `--name arg (=default)` beside its description, then the examples."""

    def error(self, message):
        raise UsageError(f"{message} (see {PROG} --help)")

    def format_help(self) -> str:
        rows = []
        for a in self._actions:
            if not a.option_strings:
                continue  # the positionals are in the usage line
            long = [s for s in a.option_strings if s.startswith("--")][0]
            short = [s for s in a.option_strings if not s.startswith("--")]
            name = f"{short[0]} [ {long} ]" if short else long
            if a.nargs != 0:
                name += " arg"
                if a.default is not None and a.default is not argparse.SUPPRESS:
                    name += f" (={a.default})"
            rows.append(("  " + name, a.help or ""))
        # As Boost: the description column after the longest name plus one,
        # never past column 39; lines wrapped at 80 columns.
        col = min(max(len(n) for n, _ in rows) + 1, 39) + 1
        out = [f"usage: {USAGE}", "", "plot options:"]
        for name, desc in rows:
            lines = textwrap.wrap(desc, 80 - col) or [""]
            if len(name) >= col:
                out.append(name)
                first = " " * col + lines[0]
            else:
                first = name.ljust(col) + lines[0]
            out.append(first)
            out.extend(" " * col + l for l in lines[1:])
        out += ["", "examples:"] + ["  " + e for e in EXAMPLES]
        return "\n".join(out) + "\n"


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, add_help=False,
                description="Figures and an HTML page for a slipbench results file, "
                            "or the figure of one trajectory file.")
    p.add_argument("-h", "--help", action="help", help="show this help")
    p.add_argument("results", help="the results file (.h5), or a trajectory file of "
                                   "`slipbench simulate` or `replay`")
    p.add_argument("outdir", help="the directory the figures and index.html go to")
    p.add_argument("--by", help="stratum keys KEY1[,KEY2,...] as `slipbench report --by`; "
                                "the heat map uses the first two")
    p.add_argument("--compare", help="a grid key (or KEY,KEY) whose settings are compared paired")
    p.add_argument("--baseline", help="the baseline setting of --compare")
    p.add_argument("--worst", type=int, default=6, help="stored trajectories drawn")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="no progress line (results, errors and warnings are still printed)")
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
    if _is_trajectory_file(path):
        if by or compare:
            raise UsageError(f"{path}: a trajectory file (one run): --by and --compare need a "
                             f"results file")
        return _plot_trajectory(path, outdir, log)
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

    hkeys, how = _heatmap_keys(df, rep, by, usable_study, study_error)
    figs = [ratio_histogram(df, "bound_ratio", strategy),
            ratio_histogram(df, "envelope_ratio", strategy),
            outside_heatmap(df, hkeys[0], hkeys[-1], strategy, how),
            outcome_bars(rep),
            worst_runs(path, df, list(meta.get("trajectories", [])), worst, rep,
                       trajectories_error, study_error)]
    # Each stored worst run against Lemma 1's bounds, in worst_runs' order.
    figs += stored_run_figures(path, df, list(meta.get("trajectories", [])), worst, rep,
                               trajectories_error, study_error)
    if strategy.startswith("falsify"):
        figs.append(search_progress(df, rep))
    if cmp is not None:
        figs.append(compare_scatter(df, list(compare), study_text, cmp))

    os.makedirs(outdir, exist_ok=True)
    written, pngs = _write_figures(outdir, figs, log)
    out = os.path.join(outdir, "index.html")
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(page(path, df, rep, figs, pngs, cmp, study_error))
    written.append(out)
    log(f"wrote {out}")
    return written


def _is_trajectory_file(path: str) -> bool:
    """Whether `path` is a trajectory file (format "slipbench-trajectory",
    written by `simulate` and `replay`); anything else, a missing or foreign
    file included, goes on to the results file's reader and its errors."""
    import h5py

    try:
        if not os.path.isfile(path) or not h5py.is_hdf5(path):
            return False
        with h5py.File(path, "r") as f:
            return slipbench._attr(f.attrs.get("format", "")) == "slipbench-trajectory"
    except (OSError, KeyError, TypeError, RuntimeError, UnicodeDecodeError):
        return False


def _plot_trajectory(path: str, outdir: str, log) -> List[str]:
    """A trajectory file: OUTDIR/trajectory.png (trajectory_figure) and an
    index.html with it and the run's record."""
    try:
        traj = slipbench.read_trajectory(path)
    except ValueError as e:  # damaged: one line, exit 2
        raise UsageError(str(e)) from None
    fig = trajectory_figure(traj, "trajectory")
    os.makedirs(outdir, exist_ok=True)
    written, pngs = _write_figures(outdir, [fig], log)
    out = os.path.join(outdir, "index.html")
    with open(out, "w", encoding="utf-8") as fh:
        fh.write(trajectory_page(path, traj, fig, pngs))
    written.append(out)
    log(f"wrote {out}")
    return written


def _heatmap_keys(df, rep: dict, by: Sequence[str], usable_study: str,
                  study_error: str) -> Tuple[List[str], str]:
    """The heat map's two keys and how they were chosen (for its caption)."""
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
    return hkeys, how


def _write_figures(outdir: str, figs: Sequence[Drawn], log) -> Tuple[List[str], Dict[str, bytes]]:
    """Writes each drawn figure as OUTDIR/NAME.png; returns the files written
    and the PNG bytes by name (for the page)."""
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
    return written, pngs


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
