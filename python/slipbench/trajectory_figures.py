"""One run's trajectory against Lemma 1's bounds (``slipbench plot``; issue 24).

    import slipbench
    from slipbench.plot import trajectory_figure
    drawn = trajectory_figure(slipbench.read_trajectory("t.h5"))
    drawn.fig.savefig("t.png")

Eight panels of one trajectory (a trajectory file of ``simulate`` or
``replay``, or a results file's stored run), each against what the model
says it should stay within (docs/MODEL.md 5.3, 5.4, 8, 9):

* ``d``: the lateral offset d(t) with ±d* (Lemma 1's lateral bound once
  inside the ball) and the tube the run is stopped at, |d| ≥ R or
  |d| ≥ sim.d_limit (outcome left_tube);
* ``V``: V(t) = ½(e2² + e3²) against Lemma 1's envelope
  V(0)e^(−2c0 t) + (ρδ1/c0)(1 − e^(−2c0 t)), c0 = min(k2, k3)·v*, and the
  ball's level ρδ1/c0 = r*²/2;
* ``e``: ‖(e2, e3)‖ against r*, with the ultimate window and e_ult;
* ``v``, ``omega``: vn and ω with their commands vn_c, ω_c, v* and the
  saturation limits ±vn_max, ±ω_max;
* ``u``: the torques u1, u2 (N·m), the grid points where a command is
  clamped shaded (the model has no torque limit: the saturation that acts
  on u is the commands');
* ``sigma1``: the lateral slip σ1 = εμ1 (0 at ε = 0) against ±ξ
  (Assumption 1);
* ``xy``: the robot's (x1, x2) over the reference path, the ±d* band and
  the tube, axes in metres.

Every bound is computed from the run's record (its study keys, r_star,
d_star) and Lemma 1's ρ from the C++ (``_core.lemma1_rho``), never
re-typed. The returned Drawn keeps each panel's Axes in
``data["axes"]`` and the plotted arrays in ``data["series"]``, and every
line has a gid (``d``, ``d_star+``, ``envelope``, ...), so a test can
compare what is drawn with the file.
"""

from __future__ import annotations

import math
from typing import Dict, Optional, Tuple

import numpy as np

from slipbench import _core
from slipbench.figures import Drawn, _figure
from slipbench.plot_data import g4, ratio

# The panels, in the order they are drawn, with their y-axis labels.
PANELS = {
    "d": "d (m)",
    "V": "V (–)",
    "e": "‖(e2, e3)‖ (–)",
    "sigma1": "σ1 (m/s)",
    "v": "v (m/s)",
    "omega": "ω (rad/s)",
    "u": "u (N·m)",
    "xy": "x2 (m)",
}

# A limit (the tube, a saturation) further from 0 than this many times the
# largest value drawn would squash the curves into a line: it is drawn but
# left off the axes, and its legend entry says so.
_OFF_AXES = 3.0


def _num(r: dict, key: str, default: float = math.nan) -> float:
    v = r.get(key, default)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def lemma1_envelope(traj) -> Tuple[np.ndarray, float]:
    """(envelope at every grid time, the ball's level ρδ1/c0) of Lemma 1
    (docs/MODEL.md 5.4) from the run's gains and V(0), the first grid
    point's V (as envelope_ratio takes it)."""
    r = traj.record
    c0 = min(_num(r, "controller.k2"), _num(r, "controller.k3")) * _num(r, "controller.v_star")
    level = _core.lemma1_rho() * _num(r, "controller.delta1") / c0
    t = np.asarray(traj.t, dtype=float)
    v0 = float(traj.V[0]) if len(t) else math.nan
    ex = np.exp(-2.0 * c0 * t)
    return v0 * ex + level * (1.0 - ex), level


def clamped(traj) -> np.ndarray:
    """The grid points where a command is at its saturation limit: the
    commands are stored as applied, and a clamped one is the limit itself
    (docs/MODEL.md 5.3), |vn_c| = vn_max or |ω_c| = ω_max."""
    r = traj.record
    return ((np.abs(traj.vn_c) >= _num(r, "controller.vn_max"))
            | (np.abs(traj.omega_c) >= _num(r, "controller.omega_max")))


def lateral_slip(traj) -> np.ndarray:
    """σ1 = ε·μ1 (docs/MODEL.md 2), 0 at ε = 0 (where μ1 is the quasi-steady
    μ̄ and no slip occurs)."""
    eps = _num(traj.record, "contact.eps")
    mu1 = np.asarray(traj.mu1, dtype=float)
    return np.zeros_like(mu1) if eps == 0 else eps * mu1


def _limit_lines(ax, value: float, extent: float, label: str, gid: str, color: str,
                 ls: str = "--") -> bool:
    """±value as two horizontal lines (gids GID+ and GID-); returns whether
    it is close enough to the curves to be kept on the axes."""
    on = math.isfinite(value) and value <= _OFF_AXES * max(extent, 1e-300)
    lab = label if on or not math.isfinite(value) else f"{label} (off the axes)"
    for sign, suffix in ((1, "+"), (-1, "-")):
        ln = ax.axhline(sign * value, color=color, ls=ls, lw=1.0,
                        label=lab if sign > 0 else None)
        ln.set_gid(gid + suffix)
    return on


def _set_ylim(ax, lo: float, hi: float) -> None:
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return
    if hi <= lo:
        lo, hi = lo - max(abs(lo), 1e-12), hi + max(abs(hi), 1e-12)
    pad = 0.06 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)


def _line(ax, x, y, gid: str, **kw):
    (ln,) = ax.plot(x, y, **kw)
    ln.set_gid(gid)
    return ln


def _amax(*arrays) -> float:
    m = [np.nanmax(np.abs(a)) for a in arrays if np.size(a) and np.isfinite(a).any()]
    return float(max(m)) if m else 0.0


def _window_mark(ax, t_ult: float) -> None:
    if math.isfinite(t_ult):
        ln = ax.axvline(t_ult, color="0.5", ls=":", lw=1.0, label=f"ultimate window t ≥ {g4(t_ult)} s")
        ln.set_gid("t_ult")


def _log_ok(*arrays) -> bool:
    """Whether the arrays can go on a log axis: their finite values all > 0."""
    vals = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays])
    vals = vals[np.isfinite(vals)]
    return vals.size > 0 and bool((vals > 0).all())


def _offset(px: np.ndarray, py: np.ndarray, dist: float) -> Tuple[np.ndarray, np.ndarray]:
    """The boundary of the band |d| < |dist| on the side of `dist`'s sign
    (d > 0 is to the left, docs/INTERFACE.md 5): the path's points moved by
    `dist` along the left normal (from their finite differences), where
    the offset folds over (inside a bend tighter than |dist|, at a sharp
    corner) left out as NaN: a point is kept only if no point of the path
    is nearer than |dist| (to 1%), as on the band's true boundary."""
    tx, ty = np.gradient(px), np.gradient(py)
    n = np.hypot(tx, ty)
    n[n == 0] = np.nan
    ox, oy = px - dist * ty / n, py + dist * tx / n
    nearest = np.empty_like(ox)
    for i in range(0, len(ox), 512):  # 512 x N distances at a time
        dx = ox[i:i + 512, None] - px[None, :]
        dy = oy[i:i + 512, None] - py[None, :]
        nearest[i:i + 512] = np.sqrt(np.nanmin(dx * dx + dy * dy, axis=1))
    folded = ~(nearest >= 0.99 * abs(dist))
    return np.where(folded, np.nan, ox), np.where(folded, np.nan, oy)


def path_and_tube(ax, traj, reference_path: bool, notes: list,
                  series: Optional[dict] = None) -> None:
    """The reference path of `traj` on `ax` (in grey) with the ±d* band and
    the tube the run is stopped at as the boundaries of those bands, in
    metres (_offset); a band far beyond the axes is named in `notes`
    instead. Also worst_runs.png's panels."""
    if series is None:
        series = {}
    r = traj.record
    x1, x2 = np.asarray(traj.x1), np.asarray(traj.x2)
    finite = np.isfinite(x1) & np.isfinite(x2)
    extent = 0.0
    if finite.any():
        extent = max(float(np.ptp(x1[finite])), float(np.ptp(x2[finite])), 1e-9)
    if reference_path:
        try:
            px, py = traj.path_xy()
        except (ValueError, RuntimeError) as e:
            notes.append(f"the reference path is not drawn ({e})")
            px = py = None
        if px is not None:
            px, py = np.asarray(px), np.asarray(py)
            series["path"] = (px, py)
            _line(ax, px, py, "path", color="0.55", lw=1.2, label="reference path")
            extent = max(extent, float(np.ptp(px)), float(np.ptp(py)))
            d_star = _num(r, "d_star")
            stop, what = _tube(r)
            for dist, gid, lab, col in ((d_star, "xy_d_star", f"±d* = {g4(d_star)} m", "tab:green"),
                                        (stop, "xy_tube", f"tube {what}", "tab:red")):
                if not math.isfinite(dist) or dist <= 0:
                    continue
                if dist > _OFF_AXES * extent:
                    notes.append(f"{lab} lies beyond the x–y axes")
                    continue
                for sign, suffix in ((1, "+"), (-1, "-")):
                    ox, oy = _offset(px, py, sign * dist)
                    _line(ax, ox, oy, gid + suffix, color=col, ls="--", lw=0.8,
                          label=lab if sign > 0 else None)
    ax.set_xlabel("x1 (m)")
    ax.set_ylabel(PANELS["xy"])


def _xy_panel(ax, traj, reference_path: bool, notes: list, series: dict) -> None:
    r = traj.record
    ok = r.get("outcome") == "ok"
    path_and_tube(ax, traj, reference_path, notes, series)
    x1, x2 = np.asarray(traj.x1), np.asarray(traj.x2)
    finite = np.isfinite(x1) & np.isfinite(x2)
    _line(ax, x1, x2, "robot", color="tab:blue" if ok else "tab:red", lw=1.0,
          label="robot (x1, x2)")
    if finite.any():
        i0, i1 = np.flatnonzero(finite)[[0, -1]]
        _line(ax, x1[i0], x2[i0], "start", ls="none", marker="o", color="tab:green", ms=6,
              label="start")
        _line(ax, x1[i1], x2[i1], "end", ls="none", marker="x", color="black", ms=6,
              label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("position over the reference path", fontsize=9)


def _tube(r: dict) -> Tuple[float, str]:
    """Where the run is stopped (left_tube, docs/MODEL.md 9): |d| ≥ R or
    |d| ≥ sim.d_limit, whichever is smaller; with its description."""
    big_r, d_limit = _num(r, "controller.R"), _num(r, "sim.d_limit")
    stop = min(big_r, d_limit) if math.isfinite(d_limit) else big_r
    which = "sim.d_limit" if math.isfinite(d_limit) and d_limit < big_r else "R"
    return stop, (f"|d| < {g4(stop)} m (stopped at |d| ≥ {which}; R = {g4(big_r)} m, "
                  f"sim.d_limit = {g4(d_limit)} m)")


def title_of(r: dict) -> str:
    """The figure's title: run, law, ε, v*, path, outcome and the ratios."""
    eps = _num(r, "contact.eps")
    eps_s = "0 (rigid)" if eps == 0 else g4(eps)
    return (f"run {r.get('index')}: {r.get('controller.law')}, ε = {eps_s}, "
            f"v* = {g4(_num(r, 'controller.v_star'))} m/s, path {r.get('path.kind')}: "
            f"{r.get('outcome')}\nbound_ratio {ratio(r.get('bound_ratio'))}, "
            f"envelope_ratio {ratio(r.get('envelope_ratio'))}, "
            f"d_bound_ratio {ratio(r.get('d_bound_ratio'))}")


def trajectory_figure(traj, name: Optional[str] = None, reference_path: bool = True) -> Drawn:
    """The eight panels of one trajectory against Lemma 1's bounds (the
    module's docstring lists them), as a Drawn named `name` (default
    ``run_K``, K the run's index). `reference_path=False` leaves the path
    (made from the study text) out of the x–y panel, for a stored study
    that is not a valid study."""
    r = traj.record
    k = r.get("index")
    d = Drawn(name or f"run_{k}", title_of(r).replace("\n", "; "))
    t = np.asarray(traj.t, dtype=float)
    if len(t) == 0:
        d.skipped = f"run {k}: the trajectory has no grid point."
        return d
    series: Dict[str, object] = {}
    axes: Dict[str, object] = {}
    notes: list = []
    fig = _figure(13, 15)
    grid = fig.subplots(4, 2)
    for ax, key in zip(grid.ravel(), PANELS):
        axes[key] = ax
    t_end = _num(r, "t_end_used")
    t_ult = _num(r, "sim.ult_fraction") * t_end

    # d(t) with ±d* and the tube.
    ax = axes["d"]
    dd = np.asarray(traj.d, dtype=float)
    d_star = _num(r, "d_star")
    _line(ax, t, dd, "d", color="tab:blue", lw=1.0, label="d(t)")
    ext = _amax(dd, [d_star])
    _limit_lines(ax, d_star, ext, f"±d* = {g4(d_star)} m (Lemma 1, inside the ball)",
                 "d_star", "tab:green")
    stop, what = _tube(r)
    on = _limit_lines(ax, stop, ext, f"tube {what}", "tube", "tab:red", ls="-")
    top = max(ext, stop) if on else ext
    _set_ylim(ax, -top, top)
    _window_mark(ax, t_ult)
    series["d"] = dd

    # V(t) against the envelope and the ball's level.
    ax = axes["V"]
    V = np.asarray(traj.V, dtype=float)
    env, level = lemma1_envelope(traj)
    _line(ax, t, V, "V", color="tab:blue", lw=1.0, label="V(t) = ½(e2² + e3²)")
    _line(ax, t, env, "envelope", color="tab:orange", ls="--", lw=1.2,
          label=f"Lemma 1's envelope (envelope_ratio {ratio(r.get('envelope_ratio'))})")
    ln = ax.axhline(level, color="tab:green", ls=":", lw=1.2,
                    label=f"ball: V = r*²/2 = ρδ1/c0 = {g4(level)}")
    ln.set_gid("ball")
    if _log_ok(V, env):
        ax.set_yscale("log")
    series["V"], series["envelope"], series["ball"] = V, env, level

    # ‖e(t)‖ against r*.
    ax = axes["e"]
    e = np.hypot(np.asarray(traj.e2, dtype=float), np.asarray(traj.e3, dtype=float))
    r_star = _num(r, "r_star")
    _line(ax, t, e, "e", color="tab:blue", lw=1.0, label="‖(e2, e3)‖")
    ln = ax.axhline(r_star, color="tab:green", ls="--", lw=1.2,
                    label=f"r* = {g4(r_star)} (Lemma 1's ball)")
    ln.set_gid("r_star")
    e_ult = _num(r, "e_ult")
    if math.isfinite(e_ult) and math.isfinite(t_ult):
        _line(ax, [t_ult, t_end], [e_ult, e_ult], "e_ult", color="tab:red", lw=1.5,
              label=f"e_ult = {g4(e_ult)} (bound_ratio {ratio(r.get('bound_ratio'))})")
    _window_mark(ax, t_ult)
    if _log_ok(e, [r_star]):
        ax.set_yscale("log")
    series["e"] = e

    # σ1 against ±ξ.
    ax = axes["sigma1"]
    s1 = lateral_slip(traj)
    xi = _num(r, "controller.xi")
    eps = _num(r, "contact.eps")
    _line(ax, t, s1, "sigma1", color="tab:blue", lw=1.0,
          label="σ1 = εμ1" + (" = 0 (rigid, ε = 0)" if eps == 0 else "")
          + f", max |σ1| = slip_lat_max = {g4(_num(r, 'slip_lat_max'))} m/s")
    held = r.get("assumption1_held")
    _limit_lines(ax, xi, math.inf, f"±ξ = {g4(xi)} m/s (Assumption 1"
                 + ("" if held is None else (", held" if held else ", not held")) + ")",
                 "xi", "tab:red")
    _set_ylim(ax, -_amax(s1, [xi]), _amax(s1, [xi]))
    series["sigma1"] = s1

    # v and ω with their commands and saturation limits.
    vn_max, om_max = _num(r, "controller.vn_max"), _num(r, "controller.omega_max")
    for key, y, yc, lim, what, unit, ref in (
            ("v", traj.vn, traj.vn_c, vn_max, "vn", "m/s", _num(r, "controller.v_star")),
            ("omega", traj.omega, traj.omega_c, om_max, "ω", "rad/s", None)):
        ax = axes[key]
        y, yc = np.asarray(y, dtype=float), np.asarray(yc, dtype=float)
        _line(ax, t, y, key, color="tab:blue", lw=1.0, label=f"{what} (nominal)")
        _line(ax, t, yc, key + "_c", color="tab:orange", ls="--", lw=1.0,
              label=f"{what}_c (command, as applied)")
        ext = _amax(y, yc, [] if ref is None else [ref])
        if ref is not None:
            ln = ax.axhline(ref, color="tab:green", ls=":", lw=1.0, label=f"v* = {g4(ref)} m/s")
            ln.set_gid("v_star")
        lim_name = "vn_max" if key == "v" else "omega_max"
        on = _limit_lines(ax, lim, ext, f"±controller.{lim_name} = {g4(lim)} {unit} "
                          f"(saturation)", key + "_max", "tab:red", ls="-")
        vals = np.concatenate([y, yc, [] if ref is None else [ref]]
                              + ([[-lim, lim]] if on else []))
        vals = vals[np.isfinite(vals)]
        if vals.size:
            _set_ylim(ax, float(vals.min()), float(vals.max()))
        series[key], series[key + "_c"] = y, yc

    # u(t), the grid points where a command is clamped shaded.
    ax = axes["u"]
    u1, u2 = np.asarray(traj.u1, dtype=float), np.asarray(traj.u2, dtype=float)
    sat = clamped(traj)
    _line(ax, t, u1, "u1", color="tab:blue", lw=1.0, label="u1 (wheel 1)")
    _line(ax, t, u2, "u2", color="tab:purple", lw=1.0, label="u2 (wheel 2)")
    frac = float(sat.mean())
    if sat.any():
        poly = ax.fill_between(t, 0, 1, where=sat, transform=ax.get_xaxis_transform(),
                               color="tab:red", alpha=0.15, step="mid", lw=0,
                               label=f"a command clamped ({g4(100 * frac)}% of the grid; "
                                     f"sat_fraction {g4(_num(r, 'sat_fraction'))})")
        poly.set_gid("clamped")
    else:
        ax.plot([], [], ls="none", label="no command clamped (sat_fraction 0)")
    ln = ax.axhline(0.0, color="0.7", lw=0.6)
    ln.set_gid("zero")
    series["u1"], series["u2"], series["clamped"] = u1, u2, sat

    _xy_panel(axes["xy"], traj, reference_path, notes, series)

    for key, ax in axes.items():
        if key != "xy":
            ax.set_xlabel("t (s)")
            ax.set_ylabel(PANELS[key])
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6.5, loc="best")
        ax.grid(True, alpha=0.25)
    for key, title in (("d", "lateral offset against d* and the tube"),
                       ("V", "V against Lemma 1's envelope"),
                       ("e", "tracking error against r*"),
                       ("sigma1", "lateral slip against ξ"),
                       ("v", "forward speed and its command"),
                       ("omega", "yaw rate and its command"),
                       ("u", "wheel torques (no torque limit in the model)")):
        axes[key].set_title(title, fontsize=9)
    fig.suptitle(title_of(r), fontsize=10)

    d.fig = fig
    d.data = {"run": k if isinstance(k, int) else str(k), "outcome": str(r.get("outcome")),
              "axes": axes, "series": series}
    d.caption = (f"Run {k} against Lemma 1 (docs/MODEL.md 5.4): d(t) with ±d* and the tube "
                 f"the run is stopped at; V(t) with the envelope V(0)e^(−2c0 t) + "
                 f"(ρδ1/c0)(1 − e^(−2c0 t)) and the ball's level; ‖(e2, e3)‖ with r* and e_ult "
                 f"over the ultimate window (dotted line); σ1 = εμ1 with ±ξ; vn, ω and their "
                 f"commands with the saturation limits; the torques u1, u2 with the grid "
                 f"points where a command is clamped shaded (the model limits the commands, "
                 f"not the torques: that is the saturation acting on u); the position over "
                 f"the reference path with the ±d* band and the tube, in metres."
                 + (" " + "; ".join(notes) + "." if notes else ""))
    return d


def stored_run_figures(path: str, df, stored, n: int, rep: dict, trajectories_error: str = "",
                       study_error: str = "") -> list:
    """One trajectory_figure (run_K.png) per stored run among the first `n`
    as worst_runs.png ranks them (figures.worst_stored). A damaged stored
    trajectory gives a Drawn that says why instead of a figure; no stored
    trajectories, a damaged /trajectories group or n = 0 give none
    (worst_runs.png says why). `study_error`: the stored study is not valid,
    so the x–y panels have no reference path."""
    import slipbench
    from slipbench.figures import worst_stored

    if n <= 0 or trajectories_error or not stored:
        return []
    runs, which = worst_stored(df, stored, n, rep)
    out = []
    for rank, k in enumerate(runs, 1):
        try:
            traj = slipbench.read_trajectory(path, run=k)
        except (ValueError, OSError, KeyError) as e:
            out.append(Drawn(f"run_{k}", f"run {k}", skipped=f"run {k} is damaged: {e}."))
            continue
        d = trajectory_figure(traj, f"run_{k}", reference_path=not study_error)
        d.caption = (f"Stored run {rank} of {len(runs)} chosen ({which}). " + d.caption
                     + (f" No reference path is drawn: {study_error}." if study_error else ""))
        out.append(d)
    return out
