"""slipbench from Python: simulations, studies, searches and their results.

    import slipbench
    traj = slipbench.simulate({"contact.eps": 1e-4}, study="studies/paper_rhombus.ini")
    out, summary = slipbench.run("studies/custom_example.ini", "custom.h5", threads=2)
    runs = slipbench.read_runs(out)          # a pandas DataFrame of /runs

Every function does what the command of the same name does (README,
docs/INTERFACE.md), through the same C++ code: `simulate` here and
`slipbench simulate` compute the same trajectory bit for bit.

Study keys are given as a dict ``keys={"contact.eps": 1e-6}`` or as keyword
arguments with ``__`` for the dot, ``contact__eps=1e-6`` (both apply as
``--set section.key=value`` does; an unknown key raises ValueError naming
it). ``study`` is a path to a study file, its text, or None (simulate: every
key at its default; run: the embedded default study).

Errors: bad input raises ValueError with the command line's one-line
message, I/O failures OSError, an argument of the wrong type TypeError.
Integer arguments (threads, budget, per_level, shard, run, ...) take an int
or a numpy integer, or a float that is exactly an integer (1e6); a float
with a fraction, inf or nan raises ValueError and a bool or any other type
TypeError, so nothing is truncated (budget=5.9 ran 5 simulations). Number
arguments (threshold, p0) take an int or a float, not a bool or a string. Ctrl-C during run/falsify/estimate stops the
study as SIGINT stops the command: the runs done are written to the results
file (incomplete), KeyboardInterrupt is raised, and calling again with
``resume=True`` continues. Simulations and studies release the GIL.

Progress of run/falsify/estimate: ``progress=True`` the command line's
progress line on the process's stderr, ``False`` none, ``"bar"`` a TextBar
(a text bar updated in place in a Jupyter cell), or a callable, called with
a ``Progress`` record (done, planned, failed, elapsed, rate, status, final)
at most every 0.2 s and once at the end (final=True; done == planned unless
the study was stopped), on the calling thread with the GIL held. An
exception raised by the callable stops the study as Ctrl-C does (the runs
done are written, ``resume=True`` continues) and is raised.
"""

from __future__ import annotations

import collections.abc
import json
import math
import numbers
import os
import sys
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple

try:
    import numpy as np
except ModuleNotFoundError as e:  # e.g. a pyenv python3 first in PATH
    raise ModuleNotFoundError(
        f"slipbench needs numpy (and pandas and h5py to read files), which this interpreter "
        f"({sys.executable}) lacks: use Debian's /usr/bin/python3, for which scripts/deps.sh "
        f"installs python3-numpy, python3-pandas and python3-h5py"
    ) from e

from . import _core

__version__ = _core.version

__all__ = [
    "Trajectory",
    "simulate",
    "replay",
    "run",
    "falsify",
    "estimate",
    "read_runs",
    "read_trajectory",
    "report",
    "report_json",
    "compare_json",
    "Progress",
    "TextBar",
]

Progress = _core.Progress


class TextBar:
    """A progress callable (``progress=TextBar()``, or ``progress="bar"``):
    a text bar that updates in place in a Jupyter cell, through
    ``IPython.display.display(..., display_id=True)`` and its ``.update()``
    (no ipywidgets); outside a notebook kernel a ``\\r``-updated line on
    `file` (default stderr), ended by the final call."""

    def __init__(self, width: int = 30, file=None):
        self.width = width
        self.file = file
        self._handle = None

    def text(self, p) -> str:
        """The bar's line for the record `p`."""
        tail = f"{p.failed} failed   {p.elapsed:.1f} s"
        if p.status or p.planned <= 0:  # an adaptive plan: its status, no share
            return f"{p.done} runs   {tail}   {p.status}".rstrip()
        share = min(1.0, p.done / p.planned)
        filled = int(share * self.width)
        bar = "#" * filled + "-" * (self.width - filled)
        return f"[{bar}] {p.done}/{p.planned} runs {share:4.0%}   {tail}"

    def __call__(self, p) -> None:
        line = self.text(p)
        display = _notebook_display()
        if display is not None:
            show, pretty = display
            if self._handle is None:
                self._handle = show(pretty(line), display_id=True)
            else:
                self._handle.update(pretty(line))
            return
        f = self.file if self.file is not None else sys.stderr
        f.write("\r" + line + ("\n" if p.final else ""))
        f.flush()


def _notebook_display():
    """(display, Pretty) of IPython.display when running in a notebook
    kernel (which renders a display_id's updates in place), else None.
    IPython is only looked at if it is already imported."""
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return None
    shell = ipython.get_ipython()
    if shell is None or getattr(shell, "kernel", None) is None:
        return None
    from IPython.display import Pretty, display
    return display, Pretty


def _progress(progress):
    """progress= of run/falsify/estimate as (engine's stderr line, callable)."""
    if isinstance(progress, (bool, np.bool_)):
        return bool(progress), None
    if isinstance(progress, str):
        if progress == "bar":
            return False, TextBar()
        raise ValueError(f"progress={progress!r}: expected True, False, 'bar' or a callable")
    if callable(progress):
        return False, progress
    raise TypeError(f"progress={progress!r}: expected True, False, 'bar' or a callable")

_FIELD_KINDS = _core.field_kinds()
_COLUMNS = tuple(_core.trajectory_columns())
_MEAS_COLUMNS = ("x1_meas", "x2_meas", "theta_meas")


def _format(value: Any) -> str:
    """A study value as study-file text: floats round-trip (repr)."""
    if isinstance(value, bool):
        raise ValueError(f"{value!r}: study keys take numbers or words, not booleans")
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return str(value)


def _overrides(keys: Optional[Mapping[str, Any]], kwargs: Mapping[str, Any]) -> list:
    if keys is not None and not isinstance(keys, collections.abc.Mapping):
        # A list, a str or bytes had no .items(): an AttributeError said nothing.
        raise TypeError(f"keys={keys!r}: keys must be a mapping of 'section.key' to value, "
                        f"e.g. keys={{'contact.eps': 1e-6}}")
    out = []
    for k, v in (keys or {}).items():
        out.append(f"{k}={_format(v)}")
    for k, v in kwargs.items():
        if "__" not in k:
            raise ValueError(
                f"unknown argument '{k}': give study keys as section__key=value "
                f"(e.g. contact__eps=1e-6) or in keys={{'section.key': value}}"
            )
        out.append(f"{k.replace('__', '.', 1)}={_format(v)}")
    return out


def _one_line(text: str) -> str:
    """An error message's text as the C++ library writes it (one_line_message):
    control characters, a NUL included, as \\xNN."""
    return "".join(f"\\x{ord(c):02x}" if ord(c) < 0x20 or ord(c) == 0x7F else c for c in text)


def _path(path) -> str:
    """`path` (str, bytes or os.PathLike) as str, refused if it holds a NUL
    byte, with the C++ library's message (check_path, src/util/file_safety.hpp):
    the C library ends a file name at the first NUL, so "f.h5\\x00x" would
    read f.h5. For the places where Python opens a file itself (h5py, os)."""
    p = os.fsdecode(os.fspath(path))
    if "\x00" in p:
        raise ValueError(f"'{_one_line(p)}': a path may not contain a NUL byte")
    return p


def _study(study: Any) -> Tuple[str, bool]:
    """(text or path, is_path). A str with a newline or '=' is study text."""
    if study is None:
        return "", False
    if isinstance(study, os.PathLike):
        return os.fspath(study), True
    if not isinstance(study, str):
        raise ValueError(f"study={study!r}: expected a path, the text of a study file, or None")
    if "\n" in study or "=" in study:
        return study, False
    return study, True


def _named(what: str, value) -> str:
    """How a message names an argument and its value: as the command line's
    option for one the C++ checks word that way ("--budget 5.9"), else as
    the keyword ("threads=1.5")."""
    return f"{what} {value!r}" if what.startswith("--") else f"{what}={value!r}"


def _integer(value, what: str, allowed: str, bits: int = 64) -> int:
    """An integer argument as int: an int or numpy integer, or a float that
    is exactly an integer. A bool (True is no count) or another type raises
    TypeError; a float with a fraction, inf or nan ValueError (int() would
    truncate 5.9 to 5, or overflow on inf); so does an integer the C++
    parameter (`bits`, signed) cannot hold. `allowed` ends the message, in
    the words of the C++ check of the same argument."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{_named(what, value)}: {allowed} (an int, not {type(value).__name__})")
    if not isinstance(value, numbers.Integral):
        v = float(value)
        if not (math.isfinite(v) and v.is_integer()):
            raise ValueError(f"{_named(what, value)}: {allowed}")
        value = v
    n = int(value)
    if not -(2 ** (bits - 1)) <= n < 2 ** (bits - 1):
        raise ValueError(f"{_named(what, value)}: {allowed} (it does not fit in {bits} bits)")
    return n


def _real(value, what: str, allowed: str) -> float:
    """A number argument as float: int or float, not a bool or a string;
    one too large for a float (10**400) raises ValueError, not OverflowError."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{_named(what, value)}: {allowed} (a number, not {type(value).__name__})")
    try:
        return float(value)
    except OverflowError:
        raise ValueError(f"{what}: {allowed}") from None


def _threads(threads) -> int:
    if threads is None:
        return 0
    allowed = "expected an integer >= 1 or None (all cores)"
    n = _integer(threads, "threads", allowed, bits=32)
    if n < 1:
        raise ValueError(f"threads={threads!r}: {allowed}")
    return n


def _budget(budget) -> int:
    """estimate's budget= (None: no limit), as --budget."""
    allowed = "expected an integer >= 1 or None (no limit)"
    n = _integer(budget, "budget", allowed)
    if n < 1:
        raise ValueError(f"budget={budget!r}: {allowed}")
    return n


def _typed_record(record: Mapping[str, Any]) -> Dict[str, Any]:
    """A run's fields with /runs' types: ints, bools, floats and str."""
    out = {}
    for k, v in record.items():
        kind = _FIELD_KINDS.get(k, "f8")
        if isinstance(v, (bytes, np.bytes_)):
            v = v.decode()
        elif isinstance(v, np.generic):
            v = v.item()
        if kind == "i8" and not isinstance(v, str):
            v = int(v)
        elif kind == "bool" and not isinstance(v, str):
            v = bool(v)
        out[k] = v
    return out


class Trajectory:
    """One run on its output grid.

    ``traj.t``, ``traj["x1"]``, ... are float64 arrays, one per /trajectory
    column (docs/INTERFACE.md "Trajectory file"); ``traj.record`` is the run's
    /runs fields as a dict (outcome, bound_ratio, every study key, ...);
    ``traj.study`` the study text as run; ``traj.path_xy()`` the reference
    path's points; ``traj.to_frame()`` a DataFrame of the columns.
    """

    def __init__(self, columns, record, study, path_source=None):
        self.columns: Dict[str, np.ndarray] = {c: np.asarray(columns[c]) for c in _COLUMNS}
        self.record: Dict[str, Any] = _typed_record(record)
        # slipbench.replay sets it: {stored, differing, identical, outcome}.
        self.replay: Optional[Dict[str, Any]] = None
        self.study: str = study
        self._path_source = path_source

    def __getattr__(self, name):
        columns = self.__dict__.get("columns", {})
        if name in columns:
            return columns[name]
        raise AttributeError(name)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def keys(self):
        return self.columns.keys()

    def __len__(self) -> int:
        return len(self.columns["t"])

    def __repr__(self) -> str:
        r = self.record
        return (
            f"<slipbench.Trajectory run {r.get('index')}: {len(self)} samples, "
            f"outcome {r.get('outcome')}, bound_ratio {r.get('bound_ratio')}>"
        )

    def to_frame(self):
        import pandas as pd

        return pd.DataFrame(self.columns)

    def path_xy(self, n: int = 2000, s_max: Optional[float] = None):
        """The reference path at n + 1 points evenly in arc length, over one
        lap of a closed path, or [0, s_max] (default: the arc length the run
        reached on an open one). Returns (x, y) arrays."""
        s_top = float(np.nanmax(self.columns["s"])) if len(self) else 0.0
        if s_max is None:
            s_max = 0.0 if self.record.get("path.kind") != "line" else max(s_top, 1.0)
        n = _integer(n, "n", "expected an integer >= 1", bits=32)
        s_max = _real(s_max, "s_max", "expected a number")
        kind, src = self._path_source or ("study", self.study)
        if kind == "run":
            return _core.path_of_run(src[0], src[1], n, s_max)
        return _core.path_of_study(src, n, s_max)


def simulate(keys: Optional[Mapping[str, Any]] = None, study=None, **overrides) -> Trajectory:
    """One closed-loop run with every key fixed (``slipbench simulate``).

    keys: ``{"section.key": value}``; study: a study file's path or text (its
    values must be fixed); overrides: ``section__key=value``. Returns a
    Trajectory. Releases the GIL while it integrates.
    """
    text, is_path = _study(study)
    columns, record, canonical = _core.simulate(text, is_path, _overrides(keys, overrides))
    return Trajectory(columns, record, canonical)


def run(
    study=None,
    out: Optional[str] = None,
    threads: Optional[int] = None,
    progress: Any = True,
    resume: bool = False,
    force: bool = False,
    shard: Optional[Tuple[int, int]] = None,
    keys: Optional[Mapping[str, Any]] = None,
    **overrides,
) -> Tuple[str, Dict[str, Any]]:
    """A Monte Carlo study (``slipbench run``) into the results file `out`
    (default ``<study.name>.h5``).

    Returns (path, summary): the summary has the run counts (planned,
    computed, already, failed, written), wall_seconds, warnings, and
    ``report``: the report as ``slipbench report --json`` gives it.
    shard=(I, N) runs only the runs with index % N == I.
    """
    text, is_path = _study(study)
    line, callback = _progress(progress)
    allowed = "expected (I, N), two integers with 0 <= I < N"
    try:
        si, sn = shard if shard is not None else (0, 1)
    except (TypeError, ValueError):
        raise TypeError(f"shard={shard!r}: {allowed}") from None
    try:
        si, sn = (_integer(x, "shard", allowed, bits=32) for x in (si, sn))
    except (TypeError, ValueError) as e:  # the message names the pair
        raise type(e)(f"shard={shard!r}: {allowed}") from None
    s = _core.run(
        text, is_path, _overrides(keys, overrides), os.fspath(out) if out else "",
        _threads(threads), line, bool(resume), bool(force), si, sn, callback,
    )
    s.pop("json")  # run has none: its result is the report
    s["report"] = report_json(s["out"])
    return s["out"], s


# The options' defaults are the C++ structs' (falsify.hpp, estimate.hpp),
# as the command line's are.
_FALSIFY = _core.option_defaults()["falsify"]
_ESTIMATE = _core.option_defaults()["estimate"]


def falsify(
    study,
    out: Optional[str] = None,
    objective: str = _FALSIFY["objective"],
    minimize: bool = _FALSIFY["minimize"],
    require: str = _FALSIFY["require"],
    budget: int = _FALSIFY["budget"],
    method: str = _FALSIFY["method"],
    threshold: Optional[float] = None,
    threads: Optional[int] = None,
    progress: Any = True,
    resume: bool = False,
    force: bool = False,
    keys: Optional[Mapping[str, Any]] = None,
    **overrides,
) -> Tuple[str, Dict[str, Any]]:
    """Searches the study's distributions for the worst value of a /runs
    metric (``slipbench falsify``). Returns (path, summary): the run counts
    and ``falsify``, the result as ``slipbench falsify --json`` gives it, and
    ``text``, what the command prints after its first line."""
    text, is_path = _study(study)
    if not text:
        raise ValueError("falsify: give a study file (its distributions are searched)")
    line, callback = _progress(progress)
    s = _core.falsify(
        text, is_path, _overrides(keys, overrides), os.fspath(out) if out else "",
        objective, bool(minimize), require,
        # check_falsify's words for --budget; the range is checked there.
        _integer(budget, "--budget", "expected an integer >= 1"), method,
        float("nan") if threshold is None else _real(threshold, "threshold",
                                                     "expected a finite number"),
        _threads(threads), line, bool(resume), bool(force), callback,
    )
    s["falsify"] = json.loads(s.pop("json"))["falsify"]
    return s["out"], s


def estimate(
    study,
    event: str,
    out: Optional[str] = None,
    require: str = _ESTIMATE["require"],
    method: str = _ESTIMATE["method"],
    p0: float = _ESTIMATE["p0"],
    per_level: int = _ESTIMATE["per_level"],
    budget: Optional[int] = None,
    threads: Optional[int] = None,
    progress: Any = True,
    resume: bool = False,
    force: bool = False,
    keys: Optional[Mapping[str, Any]] = None,
    **overrides,
) -> Tuple[str, Dict[str, Any]]:
    """The probability of a rare event ``'METRIC > X'`` (``slipbench
    estimate``). Returns (path, summary): the run counts and ``estimate``,
    the result as ``slipbench estimate --json`` gives it (p, cov, upper,
    not_rare, budget_exhausted, strata, ...). budget: at most this many
    simulations in all (None: no limit), as ``--budget``."""
    text, is_path = _study(study)
    if not text:
        raise ValueError("estimate: give a study file (its distributions are integrated over)")
    line, callback = _progress(progress)
    s = _core.estimate(
        text, is_path, _overrides(keys, overrides), os.fspath(out) if out else "",
        event, require, method, _real(p0, "--p0", "expected a number in (0, 0.5]"),
        # check_estimate's words for --per-level; the range is checked there.
        _integer(per_level, "--per-level",
                 "expected an integer in [10, 1e7] with --method crude" if method == "crude"
                 else "expected an integer in [10, 1e6] with --method subset"),
        0 if budget is None else _budget(budget),
        _threads(threads), line, bool(resume), bool(force), callback,
    )
    s["estimate"] = json.loads(s.pop("json"))
    return s["out"], s


# The /runs text fields with a closed set of values, categorical in
# read_runs: every possible value a category (counts show zeros), in the
# library's order.
_CATEGORIES = {"outcome": list(_core.outcome_names()), "path.kind": list(_core.path_kinds()),
               "contact.model": list(_core.contact_models()),
               "controller.law": list(_core.law_names()),
               "path_smoothness": list(_core.path_smoothness_names()),
               "sim.integrator": list(_core.integrator_names())}


def replay(results, run: int, out, force: bool = False) -> Trajectory:
    """Run `run` of a results file made again, bit for bit (``slipbench
    replay``), into the trajectory file `out`; returns its Trajectory.
    ``traj.replay`` says how it compares with the stored row: ``stored``
    (the file holds the run's row), ``differing`` (the fields, timing
    excluded, that differ: empty when reproduced) and ``identical``. An
    existing `out` is replaced only with force=True. Releases the GIL while
    it simulates. Raises ValueError for bad input (a run the study does not
    have, a file that is not ours), OSError for I/O."""
    src, dst = _path(results), _path(out)
    k = _integer(run, "run", "expected a run index, an integer")
    r = _core.replay(src, k, dst, bool(force))
    traj = read_trajectory(dst)
    r["identical"] = bool(r["stored"] and not r["differing"])
    traj.replay = r
    return traj


def read_runs(path):
    """The /runs table of a results file as a pandas DataFrame, one row per
    run in index order: numbers as float64 or int64, flags as bool, texts as
    str, ``outcome``, ``path.kind``, ``contact.model``, ``controller.law``,
    ``path_smoothness`` and ``sim.integrator`` categorical (every possible value a
    category, so counts show zeros). ``df.attrs["slipbench"]`` holds the
    file's metadata (study text, seed, strategy, ``trajectories``: the
    stored runs worst first by the file's rule, docs/INTERFACE.md 4.4, and
    ``trajectories_rule``, ...).
    A file that is not a slipbench results file, or is damaged (its
    /trajectories group included), raises ValueError; a missing one OSError."""
    df = _runs_frame(path)
    error = df.attrs["slipbench"].pop("trajectories_error")
    if error:
        raise ValueError(error)
    return df


def _runs_frame(path):
    """read_runs without refusing a damaged /trajectories group: its error is
    in attrs["slipbench"]["trajectories_error"] ("" if none), for a caller
    that can do without the trajectories (slipbench.plot)."""
    import pandas as pd

    cols, order, meta = _core.read_runs(os.fspath(path))
    data = {}
    for name in order:
        v = cols[name]
        if name in _CATEGORIES:
            # A value the library does not list (a law a test registered, an
            # older file's word) is a category too, after the known ones:
            # never read as NaN.
            known = _CATEGORIES[name]
            extra = sorted(set(map(str, v)) - set(known))
            v = pd.Categorical(v, categories=known + extra)
        data[name] = v
    df = pd.DataFrame(data, columns=order)
    df.attrs["slipbench"] = dict(meta, path=os.fspath(path))
    return df


def _attr(v):
    if isinstance(v, (bytes, np.bytes_)):
        return v.decode()
    if isinstance(v, np.ndarray) and v.shape == ():
        return _attr(v[()])
    if isinstance(v, np.generic):
        return v.item()
    return v


def read_trajectory(path, run: Optional[int] = None) -> Trajectory:
    """A trajectory: of a trajectory file (``slipbench simulate`` or
    ``replay`` output; `run` not needed), or of run `run` among the worst
    runs stored in a results file's /trajectories. Raises ValueError for a
    file that is not ours or a run the file does not hold."""
    import h5py

    p = _path(path)
    if not os.path.exists(p):
        raise FileNotFoundError(f"{p}: no such file")
    if not h5py.is_hdf5(p):
        raise ValueError(f"{p}: not an HDF5 file (expected a slipbench trajectory or results file)")
    try:
        with h5py.File(p, "r") as f:
            fmt = _attr(f.attrs.get("format", ""))
    except (OSError, KeyError, TypeError, RuntimeError, UnicodeDecodeError) as e:
        raise ValueError(f"{p}: not a readable HDF5 file: {' '.join(str(e).split())}")
    if fmt == "slipbench-results":
        meta = _core.results_meta(p)  # the C++ reader's checks: ours, not damaged
        if meta["trajectories_error"]:
            raise ValueError(meta["trajectories_error"])
        if run is None:
            raise ValueError(
                f"{p}: a results file: give run=K (stored trajectories: {meta['trajectories']})"
            )
        run = _integer(run, "run", "expected a run index, an integer")
        if run not in meta["trajectories"]:
            raise ValueError(
                f"{p}: run {run} has no stored trajectory (stored: {meta['trajectories']}; "
                f"`slipbench replay {p} --run {run} --out run_{run}.h5` makes one)"
            )
        group, study, src = f"trajectories/run_{run}", meta["study"], ("run", (p, run))
    elif fmt == "slipbench-trajectory":
        group, study, src = "trajectory", None, None
    else:
        raise ValueError(f"{p}: not a slipbench trajectory or results file (format '{fmt}')")
    try:
        with h5py.File(p, "r") as f:
            g = f[group]
            # Files before 0.5 (trajectory format 2) lack the measurement
            # columns of docs/MODEL.md 6c: NaN there, as a missing /runs field.
            columns = {c: g[c][()] for c in _COLUMNS if c in g or c not in _MEAS_COLUMNS}
            t_len = len(columns["t"])
            for c in _MEAS_COLUMNS:
                columns.setdefault(c, np.full(t_len, np.nan))
            record = {k: _attr(v) for k, v in g.attrs.items()}
            if study is None:
                study = _attr(f["study"][()])
    except (OSError, KeyError, TypeError, RuntimeError, UnicodeDecodeError) as e:
        # A failed Fletcher-32 checksum, a missing column or attribute: the
        # file is damaged (or not written by us), never read as numbers.
        raise ValueError(f"{p}: {group} is damaged or incomplete: {' '.join(str(e).split())}")
    n = {len(a) for a in columns.values()}
    if len(n) != 1 or any(a.dtype != np.float64 or a.ndim != 1 for a in columns.values()):
        raise ValueError(f"{p}: {group}: columns of different lengths or types")
    return Trajectory(columns, record, study, src)


def report(path, by: Optional[Sequence[str]] = None, full: bool = False) -> str:
    """The text report of a results file (``slipbench report [--full]``):
    compact by default, every stratum with full=True."""
    return _core.report(os.fspath(path), False, bool(full), list(by or []), [], "")


def report_json(path, by: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    """The report as a dict (``slipbench report --json``)."""
    return json.loads(_core.report(os.fspath(path), True, False, list(by or []), [], ""))


def compare_json(path, key, baseline: Optional[str] = None, by: Optional[Sequence[str]] = None):
    """The paired comparison of a grid key's settings (``slipbench report
    --compare KEY --json``) as a dict."""
    keys = [key] if isinstance(key, str) else list(key)
    return json.loads(_core.report(os.fspath(path), True, False, list(by or []), keys,
                                   baseline or ""))
