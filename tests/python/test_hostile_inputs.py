"""Issue 21: hostile arguments to `import slipbench` (the C++ side is
tests/run/hardening3_files_test.cpp). Each test failed on the code before its fix.

 3. A NUL byte in a path: the C library ends a name at the first NUL, so
    "victim\\x00.h5" was written (and with force=True first removed) as
    "victim" and "f.h5\\x00x" read f.h5. Refused with the library's message.
 6. A /runs row whose outcome is none of ours was read as an outcome.
 8. Arguments of the wrong type or value: keys= not a mapping, a budget or
    threshold too large for C++, integers given as non-integral floats or
    bools.
"""

import os
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

import slipbench

NUL_MESSAGE = "a path may not contain a NUL byte"


@pytest.fixture(scope="module")
def small(tmp_path_factory, cli):
    """A results file of a few short runs, with its trajectories."""
    d = tmp_path_factory.mktemp("small")
    out = d / "f.h5"
    cli("run", "--runs", 4, "--set", "sim.t_end=5", "--set", "study.trajectories=2", "--out",
        out, "--quiet")
    return out


# ------------------------------------------------------------ 3. NUL bytes


def test_a_nul_in_an_output_touches_no_other_file(root, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    victim = tmp_path / "victim"
    victim.write_bytes(b"precious\n")
    study = str(root / "studies/falsify_example.ini")
    for force in (True, False):
        with pytest.raises(ValueError) as e:
            slipbench.falsify(study, out="victim\x00.h5", budget=3, force=force, progress=False)
        assert str(e.value) == f"'victim\\x00.h5': {NUL_MESSAGE}"
        with pytest.raises(ValueError, match=NUL_MESSAGE):
            slipbench.estimate(str(root / "studies/estimate_example.ini"), "envelope_ratio > 0.9",
                               out="victim\x00.h5", method="crude", per_level=10, force=force,
                               progress=False)
        with pytest.raises(ValueError, match=NUL_MESSAGE):
            slipbench.run(out="victim\x00.h5", force=force, progress=False, study__runs=2)
        assert victim.read_bytes() == b"precious\n"
    with pytest.raises(ValueError) as e:
        slipbench.run(out="n\x00.h5", progress=False, study__runs=2)
    assert str(e.value) == f"'n\\x00.h5': {NUL_MESSAGE}"
    assert sorted(os.listdir(tmp_path)) == ["victim"]  # no stray "n"


def test_a_nul_in_an_input_is_refused_not_cut_short(small, tmp_path):
    bad = str(small) + "\x00x"
    shown = f"'{small}\\x00x': {NUL_MESSAGE}"
    for read in (slipbench.read_runs, slipbench.report, slipbench.report_json,
                 lambda p: slipbench.read_trajectory(p, run=0),
                 lambda p: slipbench.compare_json(p, "contact.eps")):
        with pytest.raises(ValueError) as e:
            read(bad)
        assert str(e.value) == shown
    # The same name as bytes.
    with pytest.raises(ValueError, match=NUL_MESSAGE):
        slipbench.read_trajectory(os.fsencode(bad), run=0)
    study = tmp_path / "s.ini"
    study.write_text("[path]\nkind = circle\n[sim]\nt_end = 2\n")
    with pytest.raises(ValueError) as e:
        slipbench.simulate(study=str(study) + "\x00x")
    assert str(e.value) == f"'{study}\\x00x': {NUL_MESSAGE}"


def test_plot_refuses_a_nul_in_its_paths(small, tmp_path):
    from slipbench import plot

    for args in ((str(small) + "\x00x", str(tmp_path / "o")),
                 (str(small), str(tmp_path / "o") + "\x00x")):
        with pytest.raises(plot.UsageError, match=NUL_MESSAGE):
            plot.make_plots(*args, log=lambda *_: None)
    assert os.listdir(tmp_path) == []


# ------------------------------------------------------ 6. unknown outcomes


def test_an_unknown_outcome_is_refused(small, tmp_path):
    bad = tmp_path / "bad.h5"
    shutil.copy(small, bad)
    with h5py.File(bad, "a") as f:  # h5py recomputes the chunk's checksum
        row = f["runs"][2]
        row["outcome"] = b"exploded"
        f["runs"][2] = row
    allowed = ", ".join(slipbench._core.outcome_names())
    want = f"{bad}: /runs row 2 (run 2) has outcome 'exploded'; allowed: {allowed}"
    for read in (slipbench.read_runs, slipbench.report, slipbench.report_json):
        with pytest.raises(ValueError) as e:
            read(bad)
        assert str(e.value).startswith(want), str(e.value)
    p = subprocess.run([sys.executable, "-m", "slipbench.plot", str(bad), str(tmp_path / "p")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert p.stderr == f"slipbench plot: {want} (damaged file, or not ours)\n"


# ------------------------------------------------- 8. argument types, values

MAPPING = "keys must be a mapping of 'section.key' to value"


@pytest.mark.parametrize("keys", [["contact.eps=1e-6"], "contact.eps=1e-6", b"contact.eps",
                                  [("contact.eps", 1e-6)]])
def test_keys_must_be_a_mapping(keys, tmp_path):
    # It raised AttributeError: 'list' object has no attribute 'items'.
    with pytest.raises(TypeError, match=MAPPING):
        slipbench.simulate(keys)
    with pytest.raises(TypeError, match=MAPPING):
        slipbench.run(out=tmp_path / "x.h5", keys=keys, progress=False)
    assert not (tmp_path / "x.h5").exists()


def test_numbers_too_large_for_cpp_are_value_errors(root, tmp_path):
    """budget=inf and threshold=10**400 raised OverflowError (int(inf),
    float(10**400)): now ValueError in the words of the C++ checks."""
    study = str(root / "studies/falsify_example.ini")
    out = tmp_path / "f.h5"

    def falsify(**kw):
        return slipbench.falsify(study, out, progress=False, **kw)

    # The C++ check's sentence for the budget (budget=0 reaches it).
    with pytest.raises(ValueError) as e:
        falsify(budget=0)
    assert str(e.value) == "--budget 0: expected an integer >= 1"
    for budget, shown in ((float("inf"), "inf"), (float("nan"), "nan"), (5.9, "5.9"),
                          (-float("inf"), "-inf")):
        with pytest.raises(ValueError) as e:
            falsify(budget=budget)
        assert str(e.value) == f"--budget {shown}: expected an integer >= 1"
    with pytest.raises(ValueError, match=r"^--budget 10{30}: expected an integer >= 1"):
        falsify(budget=10**30)
    for threshold in (10**400, -10**400):
        with pytest.raises(ValueError) as e:
            falsify(threshold=threshold)
        assert str(e.value) == "threshold: expected a finite number"
    est = str(root / "studies/estimate_example.ini")
    with pytest.raises(ValueError) as e:
        slipbench.estimate(est, "envelope_ratio > 0.9", tmp_path / "e.h5", per_level=5,
                           progress=False)
    cpp = str(e.value)  # the C++ check's words
    with pytest.raises(ValueError) as e:
        slipbench.estimate(est, "envelope_ratio > 0.9", tmp_path / "e.h5", per_level=12.5,
                           progress=False)
    assert str(e.value) == "--per-level 12.5" + cpp[len("--per-level 5"):]
    with pytest.raises(ValueError, match=r"^--p0: expected a number in \(0, 0.5\]$"):
        slipbench.estimate(est, "envelope_ratio > 0.9", tmp_path / "e.h5", p0=10**400,
                           progress=False)
    assert os.listdir(tmp_path) == []


def test_integers_are_never_truncated(small, tmp_path):
    """threads=1.5, budget=5.9 and run=4.7 were truncated by int(); a bool
    passed as 0 or 1. Integral floats and numpy integers are integers."""
    out = tmp_path / "x.h5"
    for bad, err in ((1.5, ValueError), (float("inf"), ValueError), (True, TypeError),
                     ("2", TypeError), (2**40, ValueError)):
        with pytest.raises(err, match=r"^threads="):
            slipbench.run(out=out, threads=bad, progress=False, study__runs=2)
    for bad, err in (((0.5, 2), ValueError), ((True, 2), TypeError), ((0, 2, 3), TypeError),
                     (3, TypeError)):
        with pytest.raises(err, match=r"^shard=.*: expected \(I, N\)"):
            slipbench.run(out=out, shard=bad, progress=False, study__runs=2)
    assert not out.exists()
    stored = slipbench.read_runs(small).attrs["slipbench"]["trajectories"]
    k = stored[0]
    for bad, err in ((k + 0.7, ValueError), (True, TypeError), (str(k), TypeError)):
        with pytest.raises(err, match=r"^run="):
            slipbench.read_trajectory(small, run=bad)
    a = slipbench.read_trajectory(small, run=k)
    for same in (np.int64(k), float(k), np.float64(k)):
        b = slipbench.read_trajectory(small, run=same)
        assert b.record["index"] == k and np.array_equal(b.x1, a.x1)
    with pytest.raises(ValueError, match=r"^n=2.5"):
        a.path_xy(2.5)
    assert len(a.path_xy(np.int32(10))[0]) == 11
    from slipbench import plot

    with pytest.raises(plot.UsageError, match=r"^--worst 1.5: expected a count >= 0"):
        plot.make_plots(small, tmp_path / "p", worst=1.5, log=lambda *_: None)
    assert not (tmp_path / "p").exists()
