"""Issue 24, points 3-5: tables that never pool a grid key's settings, a
search's page that states counts and no shares, units on the axes and
headers, bins with round edges, and categorical text fields.

Expected values come from /runs read with h5py (the independent reader of
test_plot.py), from the study's own distributions, and from the C++
report's text (the page must say what the report says, in its words)."""

import html
import re

import h5py
import numpy as np
import pandas as pd
import pytest

import slipbench
from slipbench import _core, figures, plot
from test_plot import _chromium, run_plot

LAW_KEYS = ["controller.law", "controller.xi"]  # studies/laws.ini's grid keys


@pytest.fixture(scope="module")
def laws(cli, root, tmp_path_factory):
    d = tmp_path_factory.mktemp("laws_tables")
    out = d / "laws.h5"
    cli("run", root / "studies/laws.ini", "--set", "study.runs=6", "--force", "--out", out,
        "--quiet")
    figs = d / "figs"
    p = run_plot(out, figs)
    assert p.returncode == 0, p.stderr
    return out, figs


@pytest.fixture(scope="module")
def search(cli, root, tmp_path_factory):
    d = tmp_path_factory.mktemp("search_tables")
    out = d / "f.h5"
    cli("falsify", root / "studies/falsify_example.ini", "--budget", 24, "--force", "--out", out,
        "--quiet")
    figs = d / "figs"
    p = run_plot(out, figs)
    assert p.returncode == 0, p.stderr
    return out, figs


def _tables(page):
    """Each <table> as (header cells, body rows of cells), unescaped."""
    out = []
    for t in re.findall(r"<table[^>]*>(.*?)</table>", page, re.S):
        head = [html.unescape(c) for c in re.findall(r"<th>(.*?)</th>", t)]
        rows = [[html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", r)]
                for r in re.findall(r"<tr>(.*?)</tr>", t.split("</thead>")[-1], re.S)]
        out.append((head, rows))
    return out


def _h5_text(path, field):
    with h5py.File(path, "r") as f:
        v = f["runs"][field]
    return np.array([x.decode() if isinstance(x, bytes) else str(x) for x in v])


def test_every_stratum_holds_one_setting_of_each_grid_key(laws):
    path, figs = laws
    rep = slipbench.report_json(path)
    assert rep["by"][:2] == sorted(LAW_KEYS, key=rep["by"].index)
    assert set(LAW_KEYS) <= set(rep["by"])
    # Per (law, xi) setting: the runs the strata hold equal the runs of /runs.
    law, xi = _h5_text(path, "controller.law"), None
    with h5py.File(path, "r") as f:
        xi = f["runs"]["controller.xi"][:]
    want = {}
    for a, b in zip(law, xi):
        key = (a, float(b))
        want[key] = want.get(key, 0) + 1
    got = {}
    for st in rep["strata"]:
        key = (st["key"]["controller.law"], float(st["key"]["controller.xi"]))
        got[key] = got.get(key, 0) + st["runs"]
    assert got == want
    # The page's stratum table: a column per grid key, every row one law.
    page = (figs / "index.html").read_text()
    strata = page[page.index('<section id="strata">'):]
    head, rows = _tables(strata)[0]
    for k in LAW_KEYS:
        assert k in head
    j = head.index("controller.law")
    assert rows and {r[j] for r in rows} == set(law)
    assert all(len(r) == len(head) for r in rows)
    # The text report's compact table names both (short headers if cut).
    text = slipbench.report(path)
    table_head = [ln for ln in text.splitlines() if "worst runs" in ln and "runs" in ln][-1]
    assert "law" in table_head and "xi" in table_head


def test_the_page_fits_1200_px_with_wide_tables_scrolling_inside(laws, tmp_path):
    _, figs = laws
    url = (figs / "index.html").resolve().as_uri()
    rc, dom = _chromium([f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1200,3000",
                         "--dump-dom", url])
    assert rc == 0
    m = re.search(r'data-page-width="(\d+)"', dom)
    assert m, "the page did not record its width"
    assert int(m.group(1)) <= 1200
    n = len(re.findall(r"<img\b", dom))
    assert f'data-figures-loaded="{n}/{n}"' in dom


def _report_head(path):
    """The report's text before its strata, one statement per paragraph."""
    paras = []
    for line in slipbench.report(path).splitlines():
        if not line.strip():
            break
        if line.startswith("  "):
            paras[-1] += " " + line.strip()
        else:
            paras.append(line.strip())
    return paras


def test_a_search_page_states_counts_and_its_result_not_shares(search):
    path, figs = search
    rep = slipbench.report_json(path)
    assert rep["sample"] is False
    assert rep["headline"]["ci"] is None and rep["headline_filleted"]["fraction"] is None
    page = (figs / "index.html").read_text()
    head = page[page.index('<section id="headline">'):page.index("</section>")]
    paras = [html.unescape(p) for p in re.findall(r"<p>(.*?)</p>", head)]
    assert paras == _report_head(path)
    assert paras[0].startswith("falsify (cmaes): max envelope_ratio = ")
    assert any(p.startswith("Not a sample: falsify (cmaes) chose these 24 runs") for p in paras)
    assert not re.search(r"runs \([0-9.]+%", " ".join(paras))
    assert "95% CI" not in " ".join(paras)
    # Counted from /runs: the ok runs outside the ball, stated as a count.
    ok = _h5_text(path, "outcome") == "ok"
    with h5py.File(path, "r") as f:
        br = f["runs"]["bound_ratio"][:]
    outside = int((ok & ~(br <= 1)).sum())
    _, cap = re.search(r'<figure id="fig-bound_ratio"([^>]*)>.*?<figcaption>(.*?)</figcaption>',
                       page, re.S).groups()
    assert f"{outside} of {int(ok.sum())} ok runs;" in html.unescape(cap)
    strata = page[page.index('<section id="strata">'):]
    head_cells, _ = _tables(strata)[0]
    assert "inside (count)" in head_cells and "inside 95% CI" not in head_cells


def test_axes_carry_units_and_bins_have_round_edges(cli, root, tmp_path):
    out = tmp_path / "d.h5"
    cli("run", "--runs", 60, "--force", "--out", out, "--quiet")
    df = slipbench.read_runs(out)
    d = figures.outside_heatmap(df, "eps decade", "v_star bin", "sample", "test")
    ax = d.fig.axes[0]
    assert ax.get_xlabel() == "v_star bin (m/s)" and ax.get_ylabel() == "eps decade (1/N)"
    h = figures.ratio_histogram(df, "bound_ratio", "sample")
    assert h.fig.axes[0].get_xlabel().startswith("bound_ratio (–)")
    # The default study draws v_star from uniform(a, b): its bins are cut
    # from [a, b] at a round step (a quarter of b - a rounded up to 1, 2,
    # 2.5 or 5 times a power of ten), whatever values the 60 runs drew.
    dist = dict(plot.study_entries(df.attrs["slipbench"]["study"]))["controller.v_star"]
    a, b = map(float, re.match(r"uniform\(([^,]+),([^)]+)\)", dist).groups())
    w = (b - a) / 4
    m = 10 ** np.floor(np.log10(w))
    step = next(f * m for f in (1, 2, 2.5, 5, 10) if f * m >= w * (1 - 1e-9))
    _, labels = plot.stratum_labels(df, "v_star bin")
    for lab in labels:
        lo, hi = map(float, re.match(r"[\[(]([^,]+), ([^\])]+)[\])]", lab).groups())
        assert hi - lo == pytest.approx(step, rel=1e-9), lab
        assert lo / step == pytest.approx(round(lo / step), abs=1e-9), lab
        assert len(lab) <= 16, lab  # "[0.08, 0.1]", not "[0.07998, 0.09996]"
        assert a - step < lo and hi < b + step


def test_text_fields_with_closed_values_are_categorical(laws):
    path, _ = laws
    df = slipbench.read_runs(path)
    for field, known in (("controller.law", _core.law_names()),
                         ("path_smoothness", _core.path_smoothness_names()),
                         ("sim.integrator", _core.integrator_names()),
                         ("outcome", _core.outcome_names())):
        col = df[field]
        assert isinstance(col.dtype, pd.CategoricalDtype), field
        assert list(col.cat.categories[:len(known)]) == list(known), field
        assert list(col.astype(str)) == list(_h5_text(path, field)), field
