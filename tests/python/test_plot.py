"""`python3 -m slipbench.plot` (issue 14): the figures and the page of any
results file. The numbers the page states are checked against counts made
here with h5py from /runs directly, and against the C++ report's JSON; the
page itself is rendered by headless Chromium, which must show it and load
every figure."""

import html
import math
import os
import re
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest

import slipbench
from slipbench import plot

CHROMIUM = "/usr/bin/chromium"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PROG_PREFIX = "slipbench plot: "
FIGURES = ["bound_ratio", "envelope_ratio", "outside_heatmap", "outcomes", "worst_runs"]


def run_plot(*args):
    """The module as the CLI runs it: a separate /usr/bin/python3 process."""
    return subprocess.run([sys.executable, "-m", "slipbench.plot", *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def runs_h5(path):
    """/runs read with h5py only (strings decoded), the independent reader."""
    with h5py.File(path, "r") as f:
        r = f["runs"][:]

    def col(name):
        v = r[name]
        if v.dtype.kind in "SO":
            return np.array([x.decode() if isinstance(x, bytes) else x for x in v])
        return v

    return col


def figure_html(page, name):
    m = re.search(rf'<figure id="fig-{name}"([^>]*)>.*?<figcaption>(.*?)</figcaption>', page,
                  re.S)
    assert m, f"{name} is not a figure on the page"
    return m.group(1), html.unescape(m.group(2))


@pytest.fixture(scope="module")
def default_file(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("default") / "default150.h5"
    cli("run", "--runs", 150, "--force", "--out", out, "--quiet")
    return out


@pytest.fixture(scope="module")
def default_plot(default_file, tmp_path_factory):
    outdir = tmp_path_factory.mktemp("plot_default") / "figs"  # created by the plot
    p = run_plot(default_file, outdir)
    assert p.returncode == 0, p.stderr
    return outdir, p


@pytest.fixture(scope="module")
def laws_file(cli, root, tmp_path_factory):
    # 10 replicates of the 3 laws x 2 xi grid: 60 runs, 20 pairs per setting.
    out = tmp_path_factory.mktemp("laws") / "laws.h5"
    cli("run", root / "studies/laws.ini", "--set", "study.runs=10", "--force", "--out", out,
        "--quiet")
    return out


@pytest.fixture(scope="module")
def falsify_file(cli, root, tmp_path_factory):
    out = tmp_path_factory.mktemp("falsify") / "f.h5"
    cli("falsify", root / "studies/falsify_example.ini", "--budget", 20, "--force", "--out", out,
        "--quiet")
    return out


def run_figures(outdir):
    """The trajectory figures (run_K) a page's OUTDIR holds."""
    return sorted(f.stem for f in outdir.iterdir() if re.fullmatch(r"run_\d+\.png", f.name))


def test_every_figure_is_a_png_and_the_page_is_self_contained(default_file, default_plot):
    outdir, p = default_plot
    for name in FIGURES:
        data = (outdir / f"{name}.png").read_bytes()
        assert data[:8] == PNG_SIGNATURE, name
        assert len(data) > 10_000, f"{name}.png is only {len(data)} bytes"
        assert f"{name}.png" in p.stdout
    page = (outdir / "index.html").read_text()
    assert 'src="http' not in page and "file:" not in page and "<link" not in page
    srcs = re.findall(r'<img[^>]* src="([^"]*)"', page)
    # Besides FIGURES, one trajectory figure per stored worst run (--worst 6).
    runs = run_figures(outdir)
    stored = slipbench.read_runs(default_file).attrs["slipbench"]["trajectories"]
    assert len(runs) == min(6, len(stored)) > 0
    for name in runs:
        assert (outdir / f"{name}.png").read_bytes()[:8] == PNG_SIGNATURE
        assert f"{name}.png" in p.stdout
    assert len(srcs) == len(FIGURES) + len(runs)
    assert all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "<pre>[study]" in page and "default" in page  # the study text, its name
    assert "Lemma 1 holds in" in page and 'class="strata"' in page


def test_shares_outside_stated_on_the_page_match_h5py(default_file, default_plot):
    outdir, _ = default_plot
    page = (outdir / "index.html").read_text()
    col = runs_h5(default_file)
    ok = col("outcome") == "ok"
    for field, what in (("bound_ratio", "ball"), ("envelope_ratio", "envelope")):
        v = col(field)
        outside = int((ok & ~(v <= 1)).sum())  # NaN counts outside, as the report's
        attrs, caption = figure_html(page, field)
        m = re.search(rf"Outside the {what} \({field} > 1 or NaN.*?\): (\d+) of (\d+) ok runs",
                      caption)
        assert m, caption
        assert (int(m.group(1)), int(m.group(2))) == (outside, int(ok.sum()))
        assert f'data-outside="{outside}"' in attrs and f'data-ok="{int(ok.sum())}"' in attrs
    # The outcome counts of the page's table are the file's.
    for name in set(col("outcome")):
        n = int((col("outcome") == name).sum())
        assert re.search(rf"<tr><td>{name}</td><td>{n}</td>", page), name


def _decade_label(x):
    """Independent of the module: the decade d with 1e{d} <= x < 1e{d+1}."""
    if x == 0:
        return "rigid"
    d = int(math.floor(math.log10(x)))
    while x < float(f"1e{d}"):
        d -= 1
    while x >= float(f"1e{d + 1}"):
        d += 1
    return "1e%+03d" % d


def test_heatmap_table_matches_a_brute_force_count_and_the_report(default_file, default_plot):
    df = slipbench.read_runs(default_file)
    rep = slipbench.report_json(default_file)
    keys = plot.default_heatmap_keys(df, rep["by"], df.attrs["slipbench"]["study"])
    assert keys == ["eps decade", "v_star bin"]
    t = plot.outside_table(df, *keys)
    assert int(t.ok.to_numpy().sum()) == int((df.outcome == "ok").sum())

    # The fullest cell against a count from h5py with the report's binning
    # redone by hand: decades of contact.eps; v_star cut from the study's
    # uniform(a, b) at a round step (a quarter of b - a rounded up to 1, 2,
    # 2.5 or 5 times a power of ten), edges as Python's shortest text.
    i, j = np.unravel_index(np.argmax(t.ok.to_numpy()), t.ok.shape)
    row, column = t.ok.index[i], t.ok.columns[j]
    col = runs_h5(default_file)
    eps, vs, br = col("contact.eps"), col("controller.v_star"), col("bound_ratio")
    ok = col("outcome") == "ok"
    dist = dict(plot.study_entries(df.attrs["slipbench"]["study"]))["controller.v_star"]
    a, b = map(float, re.match(r"uniform\(([^,]+),([^)]+)\)", dist).groups())
    lo, hi = min(a, vs.min()), max(b, vs.max())
    w = (hi - lo) / 4
    m = 10 ** math.floor(math.log10(w))
    step = next(f * m for f in (1, 2, 2.5, 5, 10) if f * m >= w * (1 - 1e-9))
    edges = [float(f"{math.floor(lo / step + 1e-9) * step:.12g}")]
    while edges[-1] < hi:
        edges.append(float(f"{edges[0] + len(edges) * step:.12g}"))
    nb = len(edges) - 1
    vbin = np.array([max(k for k in range(nb) if v >= edges[k]) for v in vs])
    labels = [f"[{edges[k]!r}, {edges[k + 1]!r}{')' if k < nb - 1 else ']'}" for k in range(nb)]
    in_cell = (np.array([_decade_label(x) for x in eps]) == row) & \
        (np.array([labels[b] for b in vbin]) == column)
    n_ok = int((in_cell & ok).sum())
    n_out = int((in_cell & ok & ~(br <= 1)).sum())
    assert n_ok > 0
    assert (t.ok.iat[i, j], t.outside.iat[i, j]) == (n_ok, n_out)
    assert t.fraction.iat[i, j] == pytest.approx(n_out / n_ok)

    # Every cell against the report's strata over the same two keys.
    by2 = slipbench.report_json(default_file, by=keys)
    for st in by2["strata"]:
        r, c = st["key"][keys[0]], st["key"][keys[1]]
        assert t.ok.at[r, c] == st["ok"], (r, c)
        assert t.outside.at[r, c] == st["ok"] - st["inside"], (r, c)
    assert sum(st["ok"] for st in by2["strata"]) == int(t.ok.to_numpy().sum())


def _chromium(args, timeout=60):
    """Runs headless Chromium in its own process group, killed (the group,
    i.e. only what this call started) on timeout and after it exits, so no
    renderer outlives the test."""
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium package "
                    f"(apt-get install chromium; scripts/deps.sh installs it)")
    p = subprocess.Popen([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                          "--no-first-run", "--disable-dev-shm-usage",
                          "--virtual-time-budget=5000", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    try:
        out, _ = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        pytest.fail(f"chromium did not finish within {timeout} s")
    finally:
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    return p.returncode, out.decode(errors="replace")


def test_page_renders_in_headless_chromium(default_plot, tmp_path):
    outdir, _ = default_plot
    url = (outdir / "index.html").resolve().as_uri()
    profile = tmp_path / "profile"
    shot = tmp_path / "page.png"
    rc, _ = _chromium([f"--user-data-dir={profile}", f"--screenshot={shot}",
                       "--window-size=1280,4000", url])
    assert rc == 0 and shot.exists(), "chromium wrote no screenshot"
    import matplotlib.image

    img = matplotlib.image.imread(shot)[..., :3]
    assert img.std() > 0.05, "the screenshot is blank"
    assert (img < 0.9).mean() > 0.02, "the screenshot is almost all white"

    rc, dom = _chromium([f"--user-data-dir={profile}", "--dump-dom", url])
    assert rc == 0
    n = len(re.findall(r"<img\b", dom))
    runs = run_figures(outdir)
    assert runs and n == len(FIGURES) + len(runs)  # the trajectory figures too
    for name in runs:
        assert f'<figure id="fig-{name}"' in dom, name
    assert f'data-figures-loaded="{n}/{n}"' in dom
    assert f"{n} of {n} figures loaded" in dom


def test_a_trajectory_files_page_renders_in_headless_chromium(cli, root, tmp_path):
    traj = tmp_path / "t.h5"
    cli("simulate", root / "studies/single_circle.ini", "--set", "sim.t_end=20", "--out", traj,
        "--quiet")
    assert plot.main([str(traj), str(tmp_path / "p")]) == 0
    url = (tmp_path / "p" / "index.html").resolve().as_uri()
    rc, dom = _chromium([f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom", url])
    assert rc == 0
    assert len(re.findall(r"<img\b", dom)) == 1 and '<figure id="fig-trajectory"' in dom
    assert 'data-figures-loaded="1/1"' in dom and "1 of 1 figures loaded" in dom


def test_compare_writes_the_paired_scatter_and_tables(laws_file, tmp_path):
    p = run_plot(laws_file, tmp_path, "--compare", "controller.law")
    assert p.returncode == 0, p.stderr
    data = (tmp_path / "compare.png").read_bytes()
    assert data[:8] == PNG_SIGNATURE and len(data) > 10_000
    page = (tmp_path / "index.html").read_text()
    assert '<section id="compare">' in page and 'class="compare-paired"' in page
    cmp = slipbench.compare_json(laws_file, "controller.law")
    assert cmp["baseline"] == "pena2014"
    for s in cmp["settings"]:
        assert f"<td>{s}</td>" in page
    # The scatter's pairs are the report's: the same counts per setting.
    df = slipbench.read_runs(laws_file)
    base, pairs = plot.compare_pairs(df, ["controller.law"], df.attrs["slipbench"]["study"])
    assert base == "pena2014" and set(pairs) == {"samson", "kanayama"}
    for pr in cmp["strata"][0]["paired"]:
        pp = pairs[pr["setting"]]
        assert len(pp) == pr["pairs"] == 20  # 10 replicates x 2 xi values
        both = pp.ok_base & pp.ok & np.isfinite(pp.d_ult) & np.isfinite(pp.d_ult_base) & \
            (pp.d_ult_base > 0)
        assert int(both.sum()) == pr["d_ult_ratio"]["n"]
    # A pair is one scenario: the same replicate and xi, checked with h5py.
    col = runs_h5(laws_file)
    idx = {int(i): k for k, i in enumerate(col("index"))}
    pp = pairs["samson"]
    for a, b in zip(pp.index_base, pp["index"]):
        ka, kb = idx[int(a)], idx[int(b)]
        assert col("replicate")[ka] == col("replicate")[kb]
        assert col("controller.xi")[ka] == col("controller.xi")[kb]
        assert (col("controller.law")[ka], col("controller.law")[kb]) == ("pena2014", "samson")


RATE_GRID = """[study]
runs = 3
seed = 4
sampler = grid
[contact]
eps = 3e-4
mu = loguniform(0.05, 1)
[controller]
v_star = uniform(0.2, 0.6)
R = 0.5
rate = grid(inf, 20)
[path]
kind = circle
radius = 1.5
[sim]
t_end = 4
"""


def test_compare_on_a_key_with_unset_values_pairs_as_the_report(cli, tmp_path):
    """rate = inf is stored as NaN, which the report labels 'continuous': the
    scatter's settings and pairs are the report's (the Python labels once
    read 'nan', and the scatter found no pair)."""
    study = tmp_path / "rate.ini"
    study.write_text(RATE_GRID)
    out = tmp_path / "rate.h5"
    cli("run", study, "--out", out, "--force", "--quiet")
    cmp = slipbench.compare_json(out, "controller.rate")
    assert cmp["settings"] == ["continuous", "20"]
    df = slipbench.read_runs(out)
    assert plot.setting_labels(df, ["controller.rate"]).tolist() == \
        ["continuous" if math.isnan(r) else "20" for r in df["controller.rate"]]
    base, pairs = plot.compare_pairs(df, ["controller.rate"], df.attrs["slipbench"]["study"],
                                     cmp["baseline"])
    assert base == "continuous" and list(pairs) == ["20"]
    assert len(pairs["20"]) == cmp["strata"][0]["paired"][0]["pairs"] == 3
    p = run_plot(out, tmp_path / "p", "--compare", "controller.rate")
    assert p.returncode == 0, p.stderr
    assert "compare.png" in os.listdir(tmp_path / "p")


def test_a_falsify_file_gets_a_page_with_the_search(falsify_file, tmp_path):
    p = run_plot(falsify_file, tmp_path)
    assert p.returncode == 0, p.stderr
    page = (tmp_path / "index.html").read_text()
    assert "falsify" in page
    assert (tmp_path / "search.png").read_bytes()[:8] == PNG_SIGNATURE
    assert (tmp_path / "worst_runs.png").exists()  # the search's best runs are stored
    # The heat map of a search's runs estimates nothing: said, not drawn.
    assert not (tmp_path / "outside_heatmap.png").exists()
    assert re.search(r'<p class="skipped" id="fig-outside_heatmap">.*falsify', page)
    # Its default keys: the one report key that varies, then a random study key.
    df = slipbench.read_runs(falsify_file)
    study = df.attrs["slipbench"]["study"]
    keys = plot.default_heatmap_keys(df, ["path.kind", "eps decade", "v_star bin"], study)
    assert keys[0] == "v_star bin"
    assert keys[1] in dict(plot.study_entries(study)) and df[keys[1]].nunique() > 1


def test_one_run_and_no_ok_runs_still_make_a_page(cli, tmp_path):
    one = tmp_path / "one.h5"
    cli("run", "--runs", 1, "--force", "--out", one, "--quiet")
    assert plot.main([str(one), str(tmp_path / "one")]) == 0
    assert (tmp_path / "one" / "index.html").exists()

    # d_limit below the initial offset: every run leaves the tube at once.
    bad = tmp_path / "none_ok.h5"
    cli("run", "--runs", 8, "--set", "study.trajectories=0", "--set", "sim.d_limit=1e-4",
        "--set", "initial.d0=0.05", "--force", "--out", bad, "--quiet")
    assert slipbench.report_json(bad)["outcomes"].get("ok", 0) == 0
    assert plot.main([str(bad), str(tmp_path / "bad")]) == 0
    page = (tmp_path / "bad" / "index.html").read_text()
    for name in ("bound_ratio", "envelope_ratio", "outside_heatmap", "worst_runs"):
        assert not (tmp_path / "bad" / f"{name}.png").exists()
        assert f'<p class="skipped" id="fig-{name}">' in page
    assert "no run ended ok" in page and "stores no trajectories" in page
    assert not run_figures(tmp_path / "bad")  # nothing stored: no trajectory figure
    assert (tmp_path / "bad" / "outcomes.png").exists()


@pytest.fixture()
def bad_inputs(tmp_path):
    text = tmp_path / "notes.h5"
    text.write_text("not HDF5\n")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    return {"text": text, "foreign": foreign, "missing": tmp_path / "missing.h5"}


@pytest.mark.parametrize("case,status", [("text", 2), ("foreign", 2), ("missing", 3)])
def test_bad_input_is_one_line_and_its_exit_status(case, status, bad_inputs, tmp_path):
    p = run_plot(bad_inputs[case], tmp_path / "out")
    assert p.returncode == status, p.stderr
    assert p.stderr.startswith("slipbench plot: ") and p.stderr.count("\n") == 1, p.stderr
    assert "Traceback" not in p.stderr
    assert str(bad_inputs[case]) in p.stderr


def test_unknown_keys_and_a_file_as_outdir_are_refused(default_file, tmp_path):
    p = run_plot(default_file, tmp_path / "out", "--by", "path.kind,contact.epz")
    assert p.returncode == 2 and "contact.epz" in p.stderr and "contact.eps" in p.stderr
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr
    p = run_plot(default_file, tmp_path / "out", "--compare", "controller.lawz")
    assert p.returncode == 2 and "controller.lawz" in p.stderr and "controller.law," in p.stderr
    afile = tmp_path / "afile"
    afile.write_text("x")
    p = run_plot(default_file, afile)
    assert p.returncode == 2 and "not a directory" in p.stderr
    assert not (tmp_path / "out").exists()


def _fnv1a(data: bytes) -> str:
    """The study_fnv1a attribute's checksum (FNV-1a 64, 16 hex digits)."""
    h = 0xCBF29CE484222325
    for c in data:
        h = ((h ^ c) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return "%016x" % h


def with_study_text(src, dst, text):
    """A copy of results file `src` whose /study is `text`, with the checksum
    recomputed: the file looks intact, but /study need not be a study."""
    import shutil

    shutil.copy(src, dst)
    b = text.encode()
    with h5py.File(dst, "a") as f:
        del f["study"]
        f.create_dataset("study", data=np.array(b, dtype=f"S{len(b)}"))
        f.attrs["study_fnv1a"] = np.bytes_(_fnv1a(b))


def test_an_invalid_stored_study_degrades_the_page_as_the_report_does(default_file, cli,
                                                                       tmp_path):
    """Issue 21, point 5: plot printed a traceback (exit 1) where report,
    which reads no study, succeeds; now the page is drawn from /runs and
    says what the study would have given."""
    bad = tmp_path / "bad.h5"
    with_study_text(default_file, bad, "[study]\nrunz = 3\n")
    assert cli("report", bad).stdout.startswith("Lemma 1 holds in")
    p = run_plot(bad, tmp_path / "p")
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1, p.stderr
    assert p.stderr.startswith(f"{PROG_PREFIX}warning: {bad}:/study:2: unknown key 'study.runz'")
    page = (tmp_path / "p" / "index.html").read_text()
    m = re.search(r'<p class="skipped" id="study-invalid">(.*?)</p>', page, re.S)
    assert m and "study.runz" in m.group(1), page[-2000:]
    for name in FIGURES:
        assert (tmp_path / "p" / f"{name}.png").exists(), name
    _, caption = figure_html(page, "worst_runs")
    assert "No reference path is drawn" in caption
    # The trajectory figures are drawn without the path, and say so.
    runs = run_figures(tmp_path / "p")
    assert runs
    for name in runs:
        _, caption = figure_html(page, name)
        assert "No reference path is drawn" in caption and "study.runz" in caption


@pytest.mark.parametrize("value", ["", " , ", "contact.eps", "path.kind"])
def test_compare_is_refused_where_report_refuses_it(default_file, cli, tmp_path, value):
    """Issue 21, point 8: `plot --compare ''` (and a key without pairs) drew
    a page and exited 0 where `report --compare` exits 2; the same refusal,
    in the same words, now."""
    r = cli("report", default_file, "--compare", value, check=False)
    assert r.returncode == 2 and r.stderr.startswith("slipbench: report --compare"), r.stderr
    p = run_plot(default_file, tmp_path / "out", "--compare", value)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and p.stderr.count("\n") == 1, p.stderr
    assert p.stderr == PROG_PREFIX + r.stderr[len("slipbench: report "):], (p.stderr, r.stderr)
    assert not (tmp_path / "out").exists()


def test_compare_on_an_invalid_stored_study_is_refused_as_by_report(default_file, cli,
                                                                    tmp_path):
    """--compare needs the study (its grid keys); report refuses it, so does
    the plot (point 5: one line, exit 2, no traceback)."""
    bad = tmp_path / "bad.h5"
    with_study_text(default_file, bad, "[study]\nrunz = 3\n")
    r = cli("report", bad, "--compare", "path.kind", check=False)
    assert r.returncode == 2 and f"{bad}:/study:2: unknown key 'study.runz'" in r.stderr
    p = run_plot(bad, tmp_path / "out", "--compare", "path.kind")
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert f"{bad}:/study:2: unknown key 'study.runz'" in p.stderr
    assert not (tmp_path / "out").exists()
