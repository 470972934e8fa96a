"""Issue 24, point 1: one trajectory's figure against Lemma 1's bounds
(slipbench.plot.trajectory_figure) and `slipbench plot` on a trajectory file.

What each panel draws is compared with the file read by h5py directly (its
columns, its record's attributes), and the bounds with the record's own
numbers: the envelope drawn must give the record's envelope_ratio, the
error drawn its e_ult over the ultimate window, the slip drawn its
slip_lat_max, the clamped points its sat_fraction, so the C++ metrics are
recomputed here from the plotted lines, a second computation of each."""

import math
import re
import subprocess
import sys

import h5py
import numpy as np
import pytest

import slipbench
from slipbench import plot
from slipbench.trajectory_figures import PANELS

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
UNITS = {"d": "(m)", "V": "(–)", "e": "(–)", "sigma1": "(m/s)", "v": "(m/s)",
         "omega": "(rad/s)", "u": "(N·m)", "xy": "(m)"}


def run_plot(*args):
    return subprocess.run([sys.executable, "-m", "slipbench.plot", *map(str, args)],
                          capture_output=True, text=True, timeout=180)


def h5_trajectory(path, group="trajectory"):
    """(columns, attributes) of a trajectory group, read with h5py only."""
    with h5py.File(path, "r") as f:
        g = f[group]
        cols = {c: g[c][()] for c in g}
        attrs = {}
        for k, v in g.attrs.items():
            v = v[()] if isinstance(v, np.ndarray) and v.shape == () else v
            attrs[k] = v.decode() if isinstance(v, (bytes, np.bytes_)) else v
    return cols, attrs


def line(ax, gid):
    found = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    assert len(found) == 1, f"{gid}: {len(found)} lines"
    return found[0]


@pytest.fixture(scope="module")
def soft_file(cli, root, tmp_path_factory):
    """A soft-contact run on a circle whose command limits act: vn_max and
    ω_max just above the commands' start, so a quarter of the grid is clamped."""
    out = tmp_path_factory.mktemp("traj") / "soft.h5"
    cli("simulate", root / "studies/single_circle.ini", "--set", "contact.eps=1e-3",
        "--set", "sim.t_end=40", "--set", "controller.vn_max=0.053",
        "--set", "controller.omega_max=0.022", "--out", out, "--force", "--quiet")
    return out


@pytest.fixture(scope="module")
def soft(soft_file):
    traj = slipbench.read_trajectory(soft_file)
    return traj, plot.trajectory_figure(traj), h5_trajectory(soft_file)


def test_every_panel_is_drawn_and_labelled_in_units(soft):
    traj, drawn, (_, a) = soft
    assert drawn.fig is not None and drawn.name == "run_0"
    axes = drawn.data["axes"]
    assert list(axes) == list(PANELS) and len(drawn.fig.axes) == len(PANELS)
    for key, ax in axes.items():
        assert ax.get_ylabel().endswith(UNITS[key]), (key, ax.get_ylabel())
        assert ax.get_xlabel() == ("x1 (m)" if key == "xy" else "t (s)"), key
        assert ax.get_title(), key
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert labels and all(labels), key
    # The bounds are named in the legends.
    legend = {k: " ".join(t.get_text() for t in ax.get_legend().get_texts())
              for k, ax in axes.items()}
    assert "d*" in legend["d"] and "tube" in legend["d"]
    assert "envelope" in legend["V"] and "ball" in legend["V"]
    assert "r*" in legend["e"] and "e_ult" in legend["e"]
    assert "ξ" in legend["sigma1"] and "vn_max" in legend["v"]
    assert "omega_max" in legend["omega"] and "clamped" in legend["u"]
    assert "reference path" in legend["xy"] and "tube" in legend["xy"]
    # The title names the law, ε, v*, the path, the outcome and the run.
    title = drawn.fig._suptitle.get_text()
    for want in (f"run {a['index']:g}", a["controller.law"], "ε = 0.001",
                 f"v* = {a['controller.v_star']:g} m/s", f"path {a['path.kind']}",
                 a["outcome"], "bound_ratio", "envelope_ratio"):
        assert want in title, (want, title)
    png = drawn.fig.canvas.print_png  # the figure renders
    import io
    buf = io.BytesIO()
    png(buf)
    assert buf.getvalue()[:8] == PNG_SIGNATURE


def test_the_plotted_values_are_the_files(soft):
    traj, drawn, (c, a) = soft
    ax = drawn.data["axes"]
    t = c["t"]
    for key, gid, col in (("d", "d", "d"), ("V", "V", "V"), ("v", "v", "vn"),
                          ("v", "v_c", "vn_c"), ("omega", "omega", "omega"),
                          ("omega", "omega_c", "omega_c"), ("u", "u1", "u1"), ("u", "u2", "u2")):
        ln = line(ax[key], gid)
        assert np.array_equal(ln.get_xdata(), t), gid
        assert np.array_equal(ln.get_ydata(), c[col]), gid
    assert np.array_equal(line(ax["xy"], "robot").get_xdata(), c["x1"])
    assert np.array_equal(line(ax["xy"], "robot").get_ydata(), c["x2"])
    assert np.array_equal(line(ax["e"], "e").get_ydata(), np.hypot(c["e2"], c["e3"]))
    # The limits sit at the record's values.
    for key, gid, value in (("d", "d_star", a["d_star"]), ("sigma1", "xi", a["controller.xi"]),
                            ("v", "v_max", a["controller.vn_max"]),
                            ("omega", "omega_max", a["controller.omega_max"]),
                            ("d", "tube", min(a["controller.R"], a["sim.d_limit"]))):
        assert list(line(ax[key], gid + "+").get_ydata()) == [value, value], gid
        assert list(line(ax[key], gid + "-").get_ydata()) == [-value, -value], gid
    assert list(line(ax["e"], "r_star").get_ydata()) == [a["r_star"]] * 2
    assert list(line(ax["v"], "v_star").get_ydata()) == [a["controller.v_star"]] * 2


def test_the_bounds_drawn_give_the_records_metrics(soft):
    """The C++ metrics recomputed from what is drawn (docs/MODEL.md 8)."""
    traj, drawn, (c, a) = soft
    ax = drawn.data["axes"]
    t = line(ax["V"], "V").get_xdata()
    V, env = line(ax["V"], "V").get_ydata(), line(ax["V"], "envelope").get_ydata()
    # The envelope starts at V(0) and tends to the ball's level, r*²/2.
    ball = line(ax["V"], "ball").get_ydata()[0]
    assert ball == pytest.approx(a["r_star"] ** 2 / 2, rel=1e-13)
    assert env[0] == V[0]
    later = t > 0
    assert np.max(V[later] / env[later]) == pytest.approx(a["envelope_ratio"], rel=1e-12)
    # The envelope solves V' = -2 c0 V + 2 rho delta1 (its own ODE), c0 and
    # the ball's level from the record: a check of the formula drawn.
    c0 = min(a["controller.k2"], a["controller.k3"]) * a["controller.v_star"]
    denv = np.gradient(env, t)
    assert np.allclose(denv[1:-1], (-2 * c0 * env + 2 * c0 * ball)[1:-1], rtol=1e-3)
    # rho is Lemma 1's: the root of rho = e^-(rho + 1).
    rho = slipbench._core.lemma1_rho()
    assert rho == pytest.approx(math.exp(-(rho + 1)), rel=1e-15)

    # ‖e‖ over the ultimate window is e_ult; bound_ratio = e_ult / r*.
    e = line(ax["e"], "e").get_ydata()
    t_end = a["t_end_used"]
    window = t >= a["sim.ult_fraction"] * t_end - 1e-9 * max(1, t_end)
    assert 0 < window.sum() < len(t)
    assert np.max(e[window]) == pytest.approx(a["e_ult"], rel=1e-14)
    assert np.max(e[window]) / a["r_star"] == pytest.approx(a["bound_ratio"], rel=1e-14)
    assert list(line(ax["e"], "e_ult").get_ydata()) == [a["e_ult"]] * 2

    # The slip drawn: sigma1 = eps mu1, its largest |.| slip_lat_max (> 0 here).
    s1 = line(ax["sigma1"], "sigma1").get_ydata()
    assert np.array_equal(s1, a["contact.eps"] * c["mu1"])
    assert a["slip_lat_max"] > 0
    assert np.max(np.abs(s1)) == pytest.approx(a["slip_lat_max"], rel=1e-14)

    # The clamped points shaded: the share of the grid is sat_fraction, and
    # the largest torque drawn u_max.
    sat = drawn.data["series"]["clamped"]
    assert 0.1 < sat.mean() < 0.9
    assert sat.mean() == pytest.approx(a["sat_fraction"], rel=1e-14)
    assert np.array_equal(sat, (np.abs(c["vn_c"]) == a["controller.vn_max"])
                          | (np.abs(c["omega_c"]) == a["controller.omega_max"]))
    assert max(np.abs(c["u1"]).max(), np.abs(c["u2"]).max()) == a["u_max"]

    # d within ±d*: the d drawn over the window is d_ult.
    d = line(ax["d"], "d").get_ydata()
    assert np.max(np.abs(d[window])) == pytest.approx(a["d_ult"], rel=1e-14)


def test_the_bands_on_the_xy_panel_lie_at_their_distance_from_the_path(soft):
    traj, drawn, (_, a) = soft
    ax = drawn.data["axes"]["xy"]
    px, py = line(ax, "path").get_xdata(), line(ax, "path").get_ydata()
    # The circle of studies/single_circle.ini: radius 2.5 about its centre.
    r = np.hypot(px - px.mean(), py - py.mean())
    assert np.allclose(r, a["path.radius"], rtol=1e-3)
    for gid, dist in (("xy_d_star", a["d_star"]), ("xy_tube", min(a["controller.R"],
                                                                  a["sim.d_limit"]))):
        radii = []
        for side in "+-":
            ln = line(ax, gid + side)
            x, y = ln.get_xdata(), ln.get_ydata()
            keep = np.isfinite(x)
            assert keep.mean() > 0.9, gid
            radii.append(np.median(np.hypot(x[keep] - px.mean(), y[keep] - py.mean())))
        # One band boundary inside the circle, one outside, each at dist.
        assert sorted(radii) == pytest.approx([a["path.radius"] - dist, a["path.radius"] + dist],
                                              rel=2e-3), gid


def test_a_rigid_run_draws_no_slip(cli, root, tmp_path):
    out = tmp_path / "rigid.h5"
    cli("simulate", root / "studies/single_circle.ini", "--set", "sim.t_end=5", "--out", out,
        "--quiet")
    traj = slipbench.read_trajectory(out)
    assert traj.record["contact.eps"] == 0 and traj.record["slip_lat_max"] == 0
    drawn = plot.trajectory_figure(traj)
    s1 = line(drawn.data["axes"]["sigma1"], "sigma1")
    assert np.array_equal(s1.get_ydata(), np.zeros(len(traj)))
    assert "ε = 0 (rigid)" in drawn.fig._suptitle.get_text()


def test_plot_of_a_simulate_file_and_a_replay_file(cli, soft_file, tmp_path):
    results = tmp_path / "r.h5"
    cli("run", "--runs", 6, "--set", "study.trajectories=2", "--out", results, "--quiet")
    k = slipbench.read_runs(results).attrs["slipbench"]["trajectories"][0]
    replayed = tmp_path / "replayed.h5"
    cli("replay", results, "--run", k, "--out", replayed)
    for src in (soft_file, replayed):
        outdir = tmp_path / f"plot_{src.stem}"
        p = cli("plot", src, outdir)
        assert p.returncode == 0, p.stderr
        assert p.stdout == f"wrote {outdir}/trajectory.png\nwrote {outdir}/index.html\n"
        assert (outdir / "trajectory.png").read_bytes()[:8] == PNG_SIGNATURE
        page = (outdir / "index.html").read_text()
        srcs = re.findall(r'<img[^>]* src="([^"]*)"', page)
        assert len(srcs) == 1 and srcs[0].startswith("data:image/png;base64,")
        _, a = h5_trajectory(src)
        assert f"<td>outcome</td><td>{a['outcome']}</td>" in page
        assert "<td>bound_ratio</td><td>" in page and "<pre>[study]" in page
    # The replayed figure is the stored run's: the same numbers drawn.
    stored = plot.trajectory_figure(slipbench.read_trajectory(results, run=k))
    again = plot.trajectory_figure(slipbench.read_trajectory(replayed))
    assert stored.name == again.name == f"run_{k}"
    assert np.array_equal(line(stored.data["axes"]["d"], "d").get_ydata(),
                          line(again.data["axes"]["d"], "d").get_ydata())
    # --by and --compare mean nothing for one run: refused, one line, exit 2.
    p = run_plot(soft_file, tmp_path / "x", "--by", "path.kind")
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert "a trajectory file" in p.stderr and not (tmp_path / "x").exists()


def test_a_results_page_has_one_trajectory_figure_per_stored_worst_run(cli, tmp_path):
    results = tmp_path / "r.h5"
    cli("run", "--runs", 12, "--set", "study.trajectories=4", "--out", results, "--quiet")
    df = slipbench.read_runs(results)
    stored = df.attrs["slipbench"]["trajectories"]
    assert len(stored) == 4
    for worst, n in ((6, 4), (2, 2), (0, 0)):
        outdir = tmp_path / f"w{worst}"
        assert plot.main([str(results), str(outdir), "--worst", str(worst)]) == 0
        runs = sorted(f for f in outdir.iterdir() if f.name.startswith("run_"))
        assert len(runs) == n, runs
        page = (outdir / "index.html").read_text()
        want = plot.worst_order(df, stored)[:n]
        # On the page in the ranking's order, each after worst_runs.png.
        pos = [page.index(f'<figure id="fig-run_{k}"') for k in want]
        assert pos == sorted(pos)
        if n:
            assert page.index('id="fig-worst_runs"') < pos[0]
            assert {f.name for f in runs} == {f"run_{k}.png" for k in want}
        for k in want:
            traj = slipbench.read_trajectory(results, run=k)
            cap = re.search(rf'<figure id="fig-run_{k}".*?<figcaption>(.*?)</figcaption>',
                            page, re.S).group(1)
            assert "Lemma 1" in cap and "clamped" in cap
            assert traj.record["outcome"] in page
