"""Progress from Python (issue 24, point 6): run/falsify/estimate's
progress= callable, its throttle and final call, an exception from it
stopping the study resumably, and TextBar in and outside a notebook."""

import io
import sys
import threading
import time
import types

import pytest

import slipbench

INTERVAL = 0.2  # the documented minimum time between two calls


class Recorder:
    def __init__(self):
        self.calls = []  # (monotonic time, record fields)
        self.threads = set()

    def __call__(self, p):
        self.threads.add(threading.get_ident())
        self.calls.append((time.monotonic(), p.done, p.planned, p.final, p.elapsed, p.status))


def check_calls(rec, wall):
    assert rec.calls, "never called"
    # Throttled: at most one call per interval, plus the first and the final.
    assert len(rec.calls) <= wall / INTERVAL + 3, len(rec.calls)
    times = [t for t, *_ in rec.calls]
    for a, b in zip(times[:-2], times[1:-1]):  # the final call is not throttled
        assert b - a >= INTERVAL * 0.9, (a, b)
    *_, last = rec.calls
    assert last[3] is True  # final
    assert last[1] == last[2]  # done == planned
    assert [c[3] for c in rec.calls[:-1]] == [False] * (len(rec.calls) - 1)
    dones = [c[1] for c in rec.calls]
    assert dones == sorted(dones)
    # Called on the calling thread (holding the GIL), never on the engine's.
    assert rec.threads == {threading.get_ident()}


def test_run_callback(tmp_path):
    rec = Recorder()
    t0 = time.monotonic()
    _, s = slipbench.run(None, tmp_path / "r.h5", threads=1, progress=rec, study__runs=60)
    check_calls(rec, time.monotonic() - t0)
    assert rec.calls[-1][1] == s["planned"] == 60


def test_falsify_and_estimate_callback(root, tmp_path):
    rec = Recorder()
    t0 = time.monotonic()
    slipbench.falsify(str(root / "studies/falsify_example.ini"), tmp_path / "f.h5", budget=40,
                      threads=1, progress=rec)
    check_calls(rec, time.monotonic() - t0)
    assert rec.calls[-1][1] == 40
    rec = Recorder()
    t0 = time.monotonic()
    _, s = slipbench.estimate(str(root / "studies/estimate_example.ini"),
                              "envelope_ratio > 0.8", tmp_path / "e.h5", per_level=100,
                              threads=1, progress=rec)
    check_calls(rec, time.monotonic() - t0)
    assert rec.calls[-1][1] == s["computed"]


class Stop(Exception):
    pass


def test_exception_in_callback_stops_resumably(tmp_path):
    ref, _ = slipbench.run(None, tmp_path / "ref.h5", threads=2, progress=False,
                           study__runs=150)
    out = tmp_path / "cut.h5"
    seen = []

    def cut(p):
        seen.append(p.done)
        if not p.final:
            raise Stop(f"at {p.done}")

    with pytest.raises(Stop):
        slipbench.run(None, out, threads=1, progress=cut, study__runs=150)
    assert len(seen) == 1  # not called again once it raised
    # The first call comes within a second; 150 runs on one thread take longer.
    assert seen[0] < 150
    # Stopped as Ctrl-C stops it: the runs done kept, the rest resumed.
    _, s = slipbench.run(None, out, threads=2, progress=False, resume=True, study__runs=150)
    assert s["already"] >= seen[0] and s["computed"] > 0
    assert s["already"] + s["computed"] == 150
    a = slipbench.read_runs(ref).drop(columns=["cpu_seconds"])
    b = slipbench.read_runs(out).drop(columns=["cpu_seconds"])
    assert a.equals(b)


def test_progress_argument_checked(tmp_path):
    with pytest.raises(ValueError, match="progress='yes'"):
        slipbench.run(None, tmp_path / "x.h5", progress="yes", study__runs=2)
    with pytest.raises(TypeError, match="progress=3"):
        slipbench.run(None, tmp_path / "x.h5", progress=3, study__runs=2)
    assert not (tmp_path / "x.h5").exists()


def record(done, planned, final=False, status=""):
    return types.SimpleNamespace(done=done, planned=planned, failed=0, elapsed=1.5, rate=2.0,
                                 status=status, final=final)


def test_textbar_outside_a_notebook():
    f = io.StringIO()
    bar = slipbench.TextBar(width=10, file=f)
    bar(record(5, 20))
    bar(record(20, 20, final=True))
    text = f.getvalue()
    assert text.startswith("\r[##--------] 5/20 runs  25%")
    assert text.endswith("\r[##########] 20/20 runs 100%   0 failed   1.5 s\n")
    assert text.count("\n") == 1  # one line, updated in place
    assert "3 runs" in slipbench.TextBar().text(record(3, 100, status="level 1"))


def test_textbar_in_a_notebook(monkeypatch):
    """In a kernel: one display with a display_id, then .update() in place."""
    events = []

    class Handle:
        def update(self, obj):
            events.append(("update", obj.data))

    class Pretty:
        def __init__(self, data):
            self.data = data

    def display(obj, display_id=False):
        assert display_id is True
        events.append(("display", obj.data))
        return Handle()

    ipython = types.ModuleType("IPython")
    ipython.get_ipython = lambda: types.SimpleNamespace(kernel=object())
    disp = types.ModuleType("IPython.display")
    disp.display, disp.Pretty = display, Pretty
    ipython.display = disp
    monkeypatch.setitem(sys.modules, "IPython", ipython)
    monkeypatch.setitem(sys.modules, "IPython.display", disp)
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    bar = slipbench.TextBar(width=4)
    for d in (1, 2, 4):
        bar(record(d, 4, final=d == 4))
    assert [e[0] for e in events] == ["display", "update", "update"]
    assert events[-1][1].startswith("[####] 4/4 runs 100%")
    assert err.getvalue() == ""  # nothing on stderr in a notebook


def test_bar_through_a_run(tmp_path, monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    slipbench.run(None, tmp_path / "b.h5", threads=1, progress="bar", study__runs=20)
    assert err.getvalue().rstrip("\n").rsplit("\r", 1)[1].startswith("[" + "#" * 30 + "] 20/20")
