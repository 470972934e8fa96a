"""The stored runs of a results file and their order (issue 24, point 2;
docs/INTERFACE.md 4.4): attrs["slipbench"]["trajectories"] is worst first,
as the file's `order` attribute records, which is the documented rule
(re-implemented here in pandas, the tolerance applied) on the file's own
rows; a file without the attribute (written before it) is ranked by the
same rule; an `order` that is not the stored runs is refused."""

import shutil

import h5py
import numpy as np
import pytest

import slipbench

STUDY = """[study]
name = order
runs = 60
seed = 11
trajectories = 6
[contact]
eps = choice(0, loguniform(1e-9, 1e-3))
[controller]
v_star = uniform(0.03, 0.09)
R = 0.3
[path]
kind = choice(rhombus, circle)
fillet = choice(0, 0.5)
[initial]
d0 = uniform(-0.1, 0.1)
[sim]
t_end = 30
output_dt = 0.5
"""
CHOICES = {"u.contact.eps": 2, "u.path.kind": 2, "u.path.fillet": 2}
SEVERITY = ["left_tube", "diverged", "nonfinite", "singular_command", "chattering",
            "integrator_failure", "step_limit", "time_limit", "invalid_scenario"]


def desc(x):
    """Larger first, NaN after the numbers, as a sort key."""
    return np.inf if np.isnan(x) else -x


def lemma1_key(r):
    if r.outcome != "ok":
        return (1 + SEVERITY.index(r.outcome), 0.0, 0.0, r["index"])
    if not r.bound_ratio <= 1 or r.envelope_ratio > 1:
        return (0, desc(r.envelope_ratio), desc(r.bound_ratio), r["index"])
    return (100, desc(r.bound_ratio), 0.0, r["index"])


def near(a, b, ucols):
    for c in ucols:
        if not abs(a[c] - b[c]) < 0.01:
            return False
        n = CHOICES.get(c)
        if n and np.floor(a[c] * n) != np.floor(b[c] * n):
            return False
    return True


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("order")
    (d / "order.ini").write_text(STUDY)
    out, _ = slipbench.run(str(d / "order.ini"), str(d / "order.h5"), threads=2, progress=False)
    return out


def test_trajectories_are_the_rule_worst_first(results):
    df = slipbench.read_runs(results)
    meta = df.attrs["slipbench"]
    ucols = [c for c in df.columns if c.startswith("u.")]
    ranked = sorted((r for _, r in df.iterrows()), key=lemma1_key)
    chosen = []
    for r in ranked:
        if len(chosen) == 6:
            break
        if not any(near(c, r, ucols) for c in chosen):
            chosen.append(r)
    expected = [int(r["index"]) for r in chosen]
    assert meta["trajectories"] == expected
    assert meta["trajectories_rule"] == "lemma1"
    with h5py.File(results, "r") as f:
        assert list(f["trajectories"].attrs["order"]) == expected
        assert f["trajectories"].attrs["u_tolerance"] == 0.01
    # The sample holds runs outside the ball; the first stored is one.
    first = df.set_index("index").loc[expected[0]]
    assert first.outcome == "ok" and (not first.bound_ratio <= 1 or first.envelope_ratio > 1)


def test_a_file_without_the_order_is_ranked_by_the_rule(results, tmp_path):
    old = tmp_path / "old.h5"
    shutil.copy(results, old)
    with h5py.File(old, "r+") as f:
        for a in ("order", "rule", "u_tolerance"):
            del f["trajectories"].attrs[a]
        stored = [int(n[4:]) for n in f["trajectories"]]
    df = slipbench.read_runs(old)
    by = df.set_index("index", drop=False)
    expected = sorted(stored, key=lambda k: lemma1_key(by.loc[k]))
    assert df.attrs["slipbench"]["trajectories"] == expected
    assert df.attrs["slipbench"]["trajectories_rule"] == ""
    # HDF5 lists run_10 before run_3: the order is not the names'.
    assert expected == slipbench.read_runs(results).attrs["slipbench"]["trajectories"]


def test_an_order_that_is_not_the_stored_runs_is_refused(results, tmp_path):
    bad = tmp_path / "bad.h5"
    shutil.copy(results, bad)
    with h5py.File(bad, "r+") as f:
        order = list(f["trajectories"].attrs["order"])
        f["trajectories"].attrs["order"] = np.array(order[:-1] + [10**6], dtype=np.int64)
    with pytest.raises(ValueError, match="attribute 'order' does not list exactly the stored"):
        slipbench.read_runs(bad)
