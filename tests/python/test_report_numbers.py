"""The numbers slipbench.plot draws are the report's (issue 23 point 6): the
counts outside the ball or the envelope (_core.outside_counts) and the pairs
of a paired comparison (_core.compare_pairs) come from the C++ report. The
pandas implementations they replaced are kept here as the oracle: the
bindings must give identical results, on a paired grid study (laws.ini) and
on a sampled one (the default study), with the first setting or another as
the baseline."""

import numpy as np
import pandas as pd
import pytest

import slipbench
from slipbench import _core, plot, plot_data


# ------------------------------------------------------ the former pandas code
# (python/slipbench/plot_data.py before the counts moved into the report)


def old_outside_counts(df, field="bound_ratio"):
    ok = plot_data.ok_mask(df)
    v = df[field].to_numpy(dtype=float)[ok]
    return {
        "ok": int(ok.sum()),
        "outside": int((~(v <= 1)).sum()),
        "nan": int(np.isnan(v).sum()),
        "inf": int(np.isposinf(v).sum()),
        "nonpositive": int((v <= 0).sum()),
    }


def old_outside_table(df, key1, key2):
    l1, o1 = plot.stratum_labels(df, key1)
    l2, o2 = plot.stratum_labels(df, key2)
    ok = plot_data.ok_mask(df)
    outside = ok & ~(df["bound_ratio"].to_numpy(dtype=float) <= 1)
    frame = pd.DataFrame({"a": l1.to_numpy(), "b": l2.to_numpy(), "ok": ok, "out": outside})
    sums = frame.groupby(["a", "b"])[["ok", "out"]].sum()
    n_ok = sums["ok"].unstack("b").reindex(index=o1, columns=o2).fillna(0).astype(int)
    n_out = sums["out"].unstack("b").reindex(index=o1, columns=o2).fillna(0).astype(int)
    for t in (n_ok, n_out):
        t.index.name, t.columns.name = key1, key2
    frac = n_out / n_ok.where(n_ok > 0)
    return plot.OutsideTable(key1, key2, n_ok, n_out, frac)


def old_compare_pairs(df, keys, study_text, baseline=None):
    label = plot.setting_labels(df, keys)
    other = [k for k in plot.grid_keys(study_text) if k not in keys and k in df.columns]
    group = pd.Series([_core.format_shortest(float(r))
                       for r in df["replicate"].to_numpy(dtype=float)], index=df.index)
    for k in other:
        group = group + "\x1f" + plot.setting_labels(df, [k])
    settings = list(dict.fromkeys(label))
    base = baseline if baseline is not None else settings[0]
    frame = pd.DataFrame({"setting": label, "group": group, "index": df["index"],
                          "d_ult": df["d_ult"].astype(float), "ok": plot_data.ok_mask(df)})
    b = frame[frame.setting == base].set_index("group")
    pairs = {}
    for s in settings:
        if s == base:
            continue
        o = frame[frame.setting == s].set_index("group")
        j = b.join(o, how="inner", lsuffix="_base")
        pairs[s] = j[["index_base", "index", "d_ult_base", "d_ult", "ok_base", "ok"]]
    return base, pairs


# ------------------------------------------------------------------ the files


@pytest.fixture(scope="module")
def laws_file(cli, root, tmp_path_factory):
    # 10 replicates of the 3 laws x 2 xi grid: 60 runs.
    out = tmp_path_factory.mktemp("numbers_laws") / "laws.h5"
    cli("run", root / "studies/laws.ini", "--runs", 10, "--force", "--out", out, "--quiet")
    return out


@pytest.fixture(scope="module")
def sampled_file(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("numbers_default") / "default200.h5"
    cli("run", "--runs", 200, "--force", "--out", out, "--quiet")
    return out


RATE_GRID = """[study]
runs = 4
seed = 9
sampler = grid
[contact]
eps = loguniform(1e-6, 1e-2)
[controller]
v_star = uniform(0.2, 0.6)
rate = grid(inf, 20, 50)
[path]
kind = circle
radius = 1.5
[sim]
t_end = 3
"""


@pytest.fixture(scope="module")
def rate_file(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("numbers_rate")
    (d / "rate.ini").write_text(RATE_GRID)
    cli("run", d / "rate.ini", "--out", d / "rate.h5", "--force", "--quiet")
    return d / "rate.h5"


# ------------------------------------------------------------------ the checks


def check_counts(df):
    for field in ("bound_ratio", "envelope_ratio"):
        assert plot.outside_counts(df, field) == old_outside_counts(df, field), field


def check_table(df, key1, key2):
    new, old = plot.outside_table(df, key1, key2), old_outside_table(df, key1, key2)
    assert (new.key1, new.key2) == (old.key1, old.key2)
    for what in ("ok", "outside", "fraction"):
        pd.testing.assert_frame_equal(getattr(new, what), getattr(old, what), obj=what)
    return new


def check_pairs(df, keys, baseline=None):
    study = df.attrs["slipbench"]["study"]
    base, pairs = plot.compare_pairs(df, keys, study, baseline)
    obase, opairs = old_compare_pairs(df, keys, study, baseline)
    assert base == obase
    assert list(pairs) == list(opairs)
    for s in pairs:
        pd.testing.assert_frame_equal(pairs[s], opairs[s].reset_index(drop=True), obj=s)
    return base, pairs


def test_paired_grid_counts_and_pairs_are_the_pandas_ones(laws_file):
    df = slipbench.read_runs(laws_file)
    assert len(df) == 60
    check_counts(df)
    t = check_table(df, "controller.law", "eps decade")
    assert int(t.ok.to_numpy().sum()) == int(plot_data.ok_mask(df).sum())
    check_table(df, "path.kind", "controller.xi")

    base, pairs = check_pairs(df, ["controller.law"])
    assert base == "pena2014" and list(pairs) == ["samson", "kanayama"]
    assert all(len(p) == 20 for p in pairs.values())  # 10 replicates x 2 xi values
    # A baseline that is not the first setting.
    base, pairs = check_pairs(df, ["controller.law"], "kanayama")
    assert base == "kanayama" and list(pairs) == ["pena2014", "samson"]
    # Two compared keys: six settings, 10 pairs each.
    base, pairs = check_pairs(df, ["controller.law", "controller.xi"], "samson, 0")
    assert len(pairs) == 5 and all(len(p) == 10 for p in pairs.values())

    # The pair counts are the report's.
    cmp = slipbench.compare_json(laws_file, "controller.law", "kanayama")
    _, pairs = plot.compare_pairs(df, ["controller.law"], "", "kanayama")
    for pr in cmp["strata"][0]["paired"]:
        assert len(pairs[pr["setting"]]) == pr["pairs"]


def test_sampled_counts_and_heat_map_are_the_pandas_ones(sampled_file):
    df = slipbench.read_runs(sampled_file)
    assert len(df) == 200
    check_counts(df)
    t = check_table(df, "path.kind", "eps decade")
    assert t.ok.shape[0] >= 2 and t.ok.shape[1] >= 2
    check_table(df, "eps decade", "v_star bin")
    check_table(df, "path.kind", "path.kind")  # one key on both axes: the diagonal


def test_a_sampled_study_is_refused_as_the_report_refuses_it(sampled_file):
    """Sampled runs form no pairs: the report refuses the comparison, and so
    does compare_pairs, with its message (the pandas code found no pair)."""
    df = slipbench.read_runs(sampled_file)
    study = df.attrs["slipbench"]["study"]
    with pytest.raises(ValueError) as report:
        slipbench.compare_json(sampled_file, "path.kind", "spline")
    assert "form pairs" in str(report.value)
    with pytest.raises(ValueError) as mine:
        plot.compare_pairs(df, ["path.kind"], study, "spline")
    assert str(mine.value) == str(report.value)
    _, old = old_compare_pairs(df, ["path.kind"], study, "spline")
    assert old and all(len(p) == 0 for p in old.values())


def test_unset_values_and_baselines_pair_as_the_pandas_code(rate_file):
    df = slipbench.read_runs(rate_file)
    check_counts(df)
    check_table(df, "controller.rate", "eps decade")
    for baseline in (None, "continuous", "20", "50"):
        base, pairs = check_pairs(df, ["controller.rate"], baseline)
        assert base == (baseline or "continuous")
        assert all(len(p) == 4 for p in pairs.values())


def test_the_bindings_refuse_what_the_report_refuses(laws_file):
    path = str(laws_file)
    with pytest.raises(ValueError, match="no-such-field"):
        _core.outside_counts(path, "bound_ratio", ["no-such-field"])
    with pytest.raises(ValueError, match="numeric"):
        _core.outside_counts(path, "path.kind", [])
    with pytest.raises(ValueError, match="baseline"):
        _core.compare_pairs(path, ["controller.law"], "nobody")
    c = _core.outside_counts(path, "bound_ratio", [])
    assert c["labels"] == [] and c["ok"] == [c["total_ok"]]
    assert c["outside"] == [c["total_outside"]]
