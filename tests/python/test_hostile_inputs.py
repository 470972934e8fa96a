"""Issue 21: hostile arguments to `import slipbench` (the C++ side is
tests/run/hardening3_test.cpp). Each test failed on the code before its fix.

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
