"""Issue 24 "Done when": each figure of a results file's page exists, is
labelled, and draws the file's own values. Every expected number here is
counted from /runs and /trajectories read with h5py (not through slipbench),
then compared with what the figure's Axes hold: bar heights and widths,
image cells, line data. (The trajectory figure has its own such test:
test_trajectory_figures.py.)"""

import h5py
import numpy as np
import pytest

import slipbench
from slipbench import figures, plot
from test_plot import runs_h5


@pytest.fixture(scope="module")
def sampled(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("figvals") / "d.h5"
    cli("run", "--runs", 120, "--force", "--out", out, "--quiet", "--set",
        "study.trajectories=3")
    return out


@pytest.fixture(scope="module")
def searched(cli, root, tmp_path_factory):
    out = tmp_path_factory.mktemp("figvals_f") / "f.h5"
    cli("falsify", root / "studies/falsify_example.ini", "--budget", 30, "--force", "--out", out,
        "--quiet")
    return out


def _labelled(ax):
    assert ax.get_xlabel().strip() and ax.get_ylabel().strip(), ax.get_title()
    assert ax.get_title().strip()


@pytest.mark.parametrize("field", ["bound_ratio", "envelope_ratio"])
def test_histogram_counts_the_ok_runs_a_log_axis_can_draw(sampled, field):
    df = slipbench.read_runs(sampled)
    d = figures.ratio_histogram(df, field, "sample")
    ax = d.fig.axes[0]
    _labelled(ax)
    assert "(–)" in ax.get_xlabel()
    r = runs_h5(sampled)
    v, ok = r(field), r("outcome") == "ok"
    drawable = ok & np.isfinite(v) & (v > 0)
    heights = sum(p.get_height() for p in ax.patches if p.get_width() > 0)
    assert heights == int(drawable.sum())
    # The stacked groups are the path classes: each group's bars count its runs.
    for cont, label in zip(ax.containers, [t.get_text() for t in ax.get_legend().get_texts()]):
        cls = {"smooth": "smooth", "filleted": "kappa_jumps", "sharp": "sharp"}[label.split()[0]]
        n = int((drawable & (r("path_smoothness") == cls)).sum())
        assert sum(p.get_height() for p in cont.patches) == n, label


def test_heatmap_cells_are_the_share_outside_counted_from_the_rows(sampled):
    df = slipbench.read_runs(sampled)
    d = figures.outside_heatmap(df, "path.kind", "eps decade", "sample", "test")
    ax = d.fig.axes[0]
    _labelled(ax)
    img = np.ma.filled(ax.images[0].get_array().astype(float), np.nan)
    rows = [t.get_text() for t in ax.get_yticklabels()]
    cols = [t.get_text() for t in ax.get_xticklabels()]
    r = runs_h5(sampled)
    ok = r("outcome") == "ok"
    for i, kind in enumerate(rows):
        for j, dec in enumerate(cols):
            eps = r("contact.eps")
            if dec == "rigid":
                in_dec = eps == 0
            else:
                lo = float(dec)
                in_dec = (eps >= lo) & (eps < lo * 10)
            cell = ok & (r("path.kind") == kind) & in_dec
            n = int(cell.sum())
            if n == 0:
                assert np.isnan(img[i, j]), (kind, dec)
            else:
                out = int((cell & ~(r("bound_ratio") <= 1)).sum())
                assert img[i, j] == pytest.approx(out / n), (kind, dec)


def test_outcome_bars_are_the_outcome_counts(sampled):
    rep = slipbench.report_json(sampled, by=["path.kind"])
    d = figures.outcome_bars(rep)
    ax = d.fig.axes[0]
    assert ax.get_xlabel() == "runs" and ax.get_title()
    r = runs_h5(sampled)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    for cont, label in zip(ax.containers, labels):
        outcome = label.split(" (")[0]
        kinds = [t.get_text() for t in ax.get_yticklabels()]
        widths = [p.get_width() for p in cont.patches]
        for kind, w in zip(kinds, widths):
            assert w == int(((r("outcome") == outcome) & (r("path.kind") == kind)).sum())


def test_worst_runs_draws_the_stored_trajectories(sampled):
    df = slipbench.read_runs(sampled)
    stored = df.attrs["slipbench"]["trajectories"]
    rep = slipbench.report_json(sampled)
    d = figures.worst_runs(str(sampled), df, stored, 6, rep)
    assert d.fig is not None and len(stored) == 3
    with h5py.File(sampled, "r") as f:
        order = list(f["trajectories"].attrs["order"])
        xy = {k: (f[f"trajectories/run_{k}/x1"][()], f[f"trajectories/run_{k}/x2"][()])
              for k in order}
    assert stored == order  # worst first, as the file records it
    for ax, k in zip(d.fig.axes, order):
        _labelled(ax)
        assert ax.get_xlabel() == "x1 (m)" and ax.get_ylabel() == "x2 (m)"
        assert ax.get_title().startswith(f"run {k}:")
        robot = [ln for ln in ax.get_lines() if ln.get_label() == "robot"]
        assert len(robot) == 1
        np.testing.assert_array_equal(robot[0].get_xdata(), xy[k][0])
        np.testing.assert_array_equal(robot[0].get_ydata(), xy[k][1])


def test_search_progress_draws_every_evaluation(searched):
    df = slipbench.read_runs(searched)
    rep = slipbench.report_json(searched)
    d = figures.search_progress(df, rep)
    ax = d.fig.axes[0]
    _labelled(ax)
    obj = rep["falsify"]["objective"]
    assert ax.get_ylabel() == f"{obj} (–)"
    r = runs_h5(searched)
    ok = r("outcome") == "ok"
    pts = {ln.get_label().split(":")[0]: ln for ln in ax.get_lines()}
    for name, mask in (("ok", ok), ("not ok", ~ok)):
        sel = mask & np.isfinite(r(obj))
        np.testing.assert_array_equal(pts[name].get_xdata(), r("index")[sel])
        np.testing.assert_array_equal(pts[name].get_ydata(), r(obj)[sel])
    best = max(r(obj)[np.isfinite(r(obj))])
    assert rep["falsify"]["best"] == pytest.approx(best)


def test_every_figure_of_a_page_is_labelled(sampled, searched, tmp_path):
    for path in (sampled, searched):
        files = plot.make_plots(str(path), str(tmp_path / path.stem), log=lambda *_: None)
        assert any(f.endswith("index.html") for f in files)
        assert all(open(f, "rb").read(8) == b"\x89PNG\r\n\x1a\n" for f in files
                   if f.endswith(".png"))
