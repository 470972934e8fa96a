"""`import slipbench` against the command line: the same computation, bit for
bit, and the same errors (README "From Python"). The CLI is the second
implementation here; h5py is the independent reader of the files."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import h5py
import numpy as np
import pandas as pd
import pytest

import slipbench

# Cases of `simulate` spanning the code paths: both integrators, the three
# laws, rigid and soft contact, spline and sharp paths.
SIMULATE_CASES = [
    ("studies/paper_rhombus.ini", {"contact.eps": 1e-6}),
    ("studies/single_circle.ini", {"controller.law": "kanayama", "contact.eps": 1e-3}),
    (None, {"path.kind": "spline", "controller.law": "samson", "sim.integrator": "sundials"}),
    (None, {"path.kind": "rhombus", "path.fillet": 0, "controller.v_star": 0.09}),
]


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def same_record(a, b):
    """Records equal field by field (bitwise for numbers), timing excluded."""
    assert set(a) == set(b)
    for k in a:
        if k == "cpu_seconds":
            continue
        x, y = a[k], b[k]
        if isinstance(x, float) and isinstance(y, float):
            assert bits(np.array([x]))[0] == bits(np.array([y]))[0], k
        else:
            assert x == y, k


@pytest.mark.parametrize("study,keys", SIMULATE_CASES)
def test_simulate_equals_cli_bit_for_bit(study, keys, cli, root, tmp_path):
    out = tmp_path / "cli.h5"
    args = ["simulate"] + ([root / study] if study else [])
    for k, v in keys.items():
        args += ["--set", f"{k}={v}"]
    cli(*args, "--out", out, "--quiet")
    ref = slipbench.read_trajectory(out)
    got = slipbench.simulate(keys, study=str(root / study) if study else None)
    assert len(got) > 10
    for c in ref.keys():
        assert np.array_equal(bits(got[c]), bits(ref[c])), c
    same_record(got.record, ref.record)
    assert got.study == ref.study
    # The same keys given as section__key keyword arguments.
    kw = {k.replace(".", "__"): v for k, v in keys.items()}
    again = slipbench.simulate(study=str(root / study) if study else None, **kw)
    assert np.array_equal(bits(again.x1), bits(ref.x1))


def test_simulate_takes_study_text(root):
    text = (root / "studies/single_circle.ini").read_text()
    a = slipbench.simulate(study=text)
    b = slipbench.simulate(study=str(root / "studies/single_circle.ini"))
    assert np.array_equal(bits(a.x2), bits(b.x2))


def test_bad_input_raises_value_error_naming_it(root, tmp_path):
    with pytest.raises(ValueError, match="contact.epz"):
        slipbench.simulate({"contact.epz": 1})
    with pytest.raises(ValueError, match="contact.eps"):
        slipbench.simulate(contact__eps=-1)
    with pytest.raises(ValueError, match="'eps'"):
        slipbench.simulate(eps=1e-3)
    with pytest.raises(ValueError, match="distribution|fixed"):
        slipbench.simulate(study=str(root / "studies/default.ini"))
    with pytest.raises(OSError, match="nope.ini"):
        slipbench.simulate(study=str(tmp_path / "nope.ini"))
    with pytest.raises(ValueError, match="threads"):
        slipbench.run(None, tmp_path / "x.h5", threads=0)
    # Error messages are one line, as the CLI's.
    try:
        slipbench.simulate({"robot.m": "heavy"})
    except ValueError as e:
        assert "\n" not in str(e) and "robot.m" in str(e)


def test_not_a_results_file(tmp_path):
    txt = tmp_path / "notes.txt"
    txt.write_text("hello\n")
    with pytest.raises(ValueError, match="notes.txt") as e:
        slipbench.read_runs(txt)
    assert "\n" not in str(e.value)
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(ValueError, match="foreign.h5"):
        slipbench.read_runs(foreign)
    with pytest.raises(ValueError, match="foreign.h5"):
        slipbench.read_trajectory(foreign)
    with pytest.raises(OSError):
        slipbench.read_runs(tmp_path / "missing.h5")


@pytest.fixture(scope="module")
def study_pair(tmp_path_factory, cli):
    """The default study cut to 120 runs, from Python and from the CLI."""
    d = tmp_path_factory.mktemp("run")
    py_out, summary = slipbench.run(None, d / "py.h5", threads=2, progress=False,
                                    study__runs=120)
    cli("run", "--runs", 120, "--threads", 1, "--out", d / "cli.h5", "--quiet")
    return py_out, summary, str(d / "cli.h5")


def test_run_equals_cli(study_pair, cli):
    py_out, summary, cli_out = study_pair
    a, b = slipbench.read_runs(py_out), slipbench.read_runs(cli_out)
    assert summary["written"] == summary["planned"] == summary["computed"] == 120
    assert summary["failed"] == int((a.outcome != "ok").sum())
    cols = [c for c in a.columns if c != "cpu_seconds"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    # The summary's report is `slipbench report --json`.
    assert summary["report"] == json.loads(cli("report", cli_out, "--json").stdout)


def test_report_equals_cli(study_pair, cli):
    py_out = study_pair[0]
    assert slipbench.report(py_out) == cli("report", py_out).stdout
    assert slipbench.report(py_out, full=True) == cli("report", py_out, "--full").stdout
    assert slipbench.report(py_out, by=["path.kind"]) == cli("report", py_out, "--by",
                                                             "path.kind").stdout


def test_read_runs_against_h5py(study_pair):
    py_out = study_pair[0]
    df = slipbench.read_runs(py_out)
    with h5py.File(py_out, "r") as f:
        raw = f["runs"][()]
    assert len(df) == len(raw) == 120
    assert list(df.columns) == list(raw.dtype.names)
    for name in raw.dtype.names:
        col = raw[name]
        if col.dtype.kind == "S":
            decoded = [v.decode() for v in col]
            assert list(df[name].astype(str)) == decoded, name
            assert all(isinstance(v, str) for v in df[name].astype(object)), name
        elif col.dtype.kind == "f":
            assert np.array_equal(bits(df[name].to_numpy()), bits(col)), name
        else:
            assert np.array_equal(df[name].to_numpy().astype(np.int64), col.astype(np.int64)), name
    assert isinstance(df.outcome.dtype, pd.CategoricalDtype)
    assert isinstance(df["path.kind"].dtype, pd.CategoricalDtype)
    assert "time_limit" in df.outcome.cat.categories
    assert df.attrs["slipbench"]["runs_planned"] == 120
    assert df.attrs["slipbench"]["strategy"] == "sample"


def test_read_trajectory_of_a_results_file_equals_replay(study_pair, cli, tmp_path):
    py_out = study_pair[0]
    stored = slipbench.read_runs(py_out).attrs["slipbench"]["trajectories"]
    assert stored
    k = stored[0]
    cli("replay", py_out, "--run", k, "--out", tmp_path / "r.h5")
    a, b = slipbench.read_trajectory(py_out, run=k), slipbench.read_trajectory(tmp_path / "r.h5")
    for c in a.keys():
        assert np.array_equal(bits(a[c]), bits(b[c])), c
    x, y = a.path_xy(200)
    assert x.shape == (201,) and np.all(np.isfinite(x))
    with pytest.raises(ValueError, match="run=K"):
        slipbench.read_trajectory(py_out)
    with pytest.raises(ValueError, match="no stored trajectory"):
        slipbench.read_trajectory(py_out, run=10**6)


def test_falsify_and_estimate_equal_cli(cli, root, tmp_path):
    study = root / "studies/falsify_example.ini"
    out, s = slipbench.falsify(str(study), tmp_path / "f.h5", budget=24, progress=False)
    ref = json.loads(cli("falsify", study, "--budget", 24, "--out", tmp_path / "fc.h5",
                         "--json", "--quiet").stdout)
    assert s["falsify"] == ref["falsify"]
    assert s["written"] == 24 and out == str(tmp_path / "f.h5")
    study = root / "studies/estimate_example.ini"
    out, s = slipbench.estimate(str(study), "envelope_ratio > 0.85", tmp_path / "e.h5",
                                method="crude", per_level=60, progress=False)
    ref = json.loads(cli("estimate", study, "--event", "envelope_ratio > 0.85", "--method",
                         "crude", "--per-level", 60, "--out", tmp_path / "ec.h5", "--json",
                         "--quiet").stdout)
    for k in ("out", "wall_seconds"):
        s["estimate"].pop(k), ref.pop(k)
    assert s["estimate"] == ref


def test_option_defaults_are_the_clis(cli):
    """falsify's and estimate's keyword defaults are the command's (both read
    them from the C++ options structs): parsed from `--help`'s (=value)."""
    import inspect
    import re

    for command, names in (("falsify", ["objective", "require", "budget", "method"]),
                           ("estimate", ["require", "method", "p0", "per_level"])):
        helptext = cli(command, "--help").stdout
        params = inspect.signature(getattr(slipbench, command)).parameters
        for name in names:
            m = re.search(r"--%s arg \(=([^)]*)\)" % name.replace("_", "-"), helptext)
            assert m, f"{command} --help has no default for --{name}"
            want = params[name].default
            assert type(want)(m.group(1)) == want, (command, name, m.group(1), want)


def test_simulate_releases_the_gil():
    """While one thread integrates, the main thread keeps running Python: it
    could not if the GIL were held (an ordering check, not a timing)."""
    window = {}

    def work():
        window["t0"] = time.perf_counter()
        # A long run: a soft contact at a tight tolerance, several laps.
        slipbench.simulate(path__kind="circle", contact__eps=1e-4, sim__rtol=1e-10,
                           sim__atol=1e-12, sim__laps=4)
        window["t1"] = time.perf_counter()

    t = threading.Thread(target=work)
    ticks = []
    t.start()
    while t.is_alive():
        ticks.append(time.perf_counter())
    t.join()
    t0, t1 = window["t0"], window["t1"]
    assert t1 - t0 > 0.05, "the run is too short to tell"
    inside = [x for x in ticks if t0 + 0.01 < x < t1 - 0.01]
    assert len(inside) > 1000


INTERRUPT_SCRIPT = textwrap.dedent("""
    import json, os, signal, sys, threading
    import slipbench
    out = sys.argv[1]
    # Ctrl-C as a notebook sends it: SIGINT to the process, here after 1 s.
    threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT)).start()
    try:
        slipbench.run(None, out, threads=1, progress=False, study__runs=600)
        print("NOT INTERRUPTED")
    except KeyboardInterrupt as e:
        print("INTERRUPTED", e)
    print("PARTIAL", len(slipbench.read_runs(out)))
    # The same process (the kernel) goes on and resumes.
    path, s = slipbench.run(None, out, threads=2, progress=False, resume=True,
                            study__runs=600)
    print("SUMMARY", json.dumps({k: s[k] for k in ("already", "computed", "written")}))
""")


def test_ctrl_c_stops_a_study_resumably(tmp_path, cli):
    out = tmp_path / "i.h5"
    p = subprocess.run([sys.executable, "-c", INTERRUPT_SCRIPT, str(out)], capture_output=True,
                       text=True, timeout=600, env=os.environ)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("INTERRUPTED"), p.stdout
    assert "resume=True" in lines[0]
    done = int(lines[1].split()[1])
    assert 0 < done < 600, "the partial results file holds the runs done"
    s = json.loads(lines[2].split(" ", 1)[1])
    assert s == {"already": done, "computed": 600 - done, "written": 600}
    # Resumed = uninterrupted (timing aside).
    cli("run", "--runs", 600, "--out", tmp_path / "ref.h5", "--quiet")
    a, b = slipbench.read_runs(out), slipbench.read_runs(tmp_path / "ref.h5")
    cols = [c for c in a.columns if c != "cpu_seconds"]
    pd.testing.assert_frame_equal(a[cols], b[cols])


def test_read_runs_of_a_file_larger_than_one_block(cli, tmp_path):
    """read_runs fills its columns block by block (16384 rows): a file of
    20000 short runs reads as h5py reads it, across the block boundary."""
    study = tmp_path / "many.ini"
    study.write_text("[study]\nname = many\nruns = 20000\ntrajectories = 0\n"
                     "[contact]\neps = uniform(0, 0.001)\n[path]\nkind = line\n"
                     "[sim]\nt_end = 0.05\noutput_dt = 0.05\n")
    cli("run", study, "--out", tmp_path / "many.h5", "--quiet")
    df = slipbench.read_runs(tmp_path / "many.h5")
    with h5py.File(tmp_path / "many.h5", "r") as f:
        raw = f["runs"][()]
    assert len(df) == 20000
    assert np.array_equal(df["index"].to_numpy(), raw["index"])
    assert np.array_equal(bits(df["contact.eps"].to_numpy()), bits(raw["contact.eps"]))
    assert list(df["outcome"].astype(str)) == [v.decode() for v in raw["outcome"]]


def test_estimate_budget_equals_the_clis(cli, root, tmp_path):
    # issue 21 point 9: budget= is --budget (a subset estimate that runs out
    # is a bound, not an estimate); 0, a fraction or a bool are refused.
    study = root / "studies/estimate_example.ini"
    out, s = slipbench.estimate(str(study), "envelope_ratio > 2", tmp_path / "b.h5",
                                per_level=20, budget=50, progress=False)
    ref = json.loads(cli("estimate", study, "--event", "envelope_ratio > 2", "--per-level", 20,
                         "--budget", 50, "--out", tmp_path / "bc.h5", "--json",
                         "--quiet").stdout)
    for k in ("out", "wall_seconds"):
        s["estimate"].pop(k), ref.pop(k)
    assert s["estimate"] == ref
    assert ref["budget_exhausted"] is True and ref["simulations"] == 50 and ref["p"] is None
    for bad, err in ((0, ValueError), (5.5, ValueError), (True, TypeError)):
        with pytest.raises(err, match="budget"):
            slipbench.estimate(str(study), "envelope_ratio > 2", tmp_path / "x.h5", budget=bad)


def test_sampled_run_has_measurement_columns_and_old_files_read_as_nan(tmp_path, cli):
    # docs/MODEL.md 6c: x1_meas - x1 is the noise at the samples; a
    # trajectory file of format 2 (before 0.5) reads with NaN there.
    t = slipbench.simulate({"controller.rate": 20, "sensor.position_sigma": 0.01,
                            "sim.t_end": 5, "sim.output_dt": 0.05, "contact.eps": 1e-4})
    r = t["x1_meas"] - t["x1"]
    assert 0.005 < np.std(r) < 0.02
    assert t.record["controller.rate"] == 20
    cont = slipbench.simulate({"sim.t_end": 2})
    assert np.array_equal(cont["x1_meas"], cont["x1"])
    cli("simulate", "--set", "sim.t_end=2", "--out", tmp_path / "t.h5")
    with h5py.File(tmp_path / "t.h5", "r+") as f:
        for c in ("x1_meas", "x2_meas", "theta_meas"):
            del f["trajectory"][c]
        f.attrs["format_version"] = np.int32(2)
    old = slipbench.read_trajectory(tmp_path / "t.h5")
    assert np.isnan(old["x1_meas"]).all() and len(old["x1_meas"]) == len(old["t"])
    assert np.array_equal(old["x1"], cont["x1"])
