"""scripts/wp_diagram.py's log-log interpolation (the work-precision table of
benchmarks/README.md): along a line, at a target error, on synthetic points
whose answers follow from the definition (a straight segment in log-log)."""
import importlib.util
import math
import os

import pytest

_SRC = os.path.join(os.path.dirname(__file__), "..", "..", "scripts", "wp_diagram.py")
_spec = importlib.util.spec_from_file_location("wp_diagram", _SRC)
wp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(wp)


def pt(rtol, err, ms, failed=False):
    return {"rtol": rtol, "err": err, "ms": ms, "failed": failed}


LINE = [pt(1e-4, 1e-6, 10.0), pt(1e-6, 1e-8, 40.0), pt(1e-8, 1e-10, 160.0)]


def test_midpoint_in_log_log_is_the_geometric_mean():
    t, kind = wp.time_at(LINE, 1e-7)  # halfway between 1e-6 and 1e-8 in log
    assert kind == "="
    assert t == pytest.approx(math.sqrt(10.0 * 40.0))


def test_a_point_is_its_own_time():
    assert wp.time_at(LINE, 1e-8) == (pytest.approx(40.0), "=")


def test_more_accurate_than_the_line_is_not_reached():
    assert wp.time_at(LINE, 1e-11) == (None, None)


def test_less_accurate_than_the_loosest_point_is_an_upper_bound():
    assert wp.time_at(LINE, 1e-5) == (10.0, "<=")


def test_a_failed_point_breaks_the_line():
    broken = [LINE[0], pt(1e-6, float("nan"), 5.0, failed=True), LINE[2]]
    # No segment joins the two ok points across the failure.
    assert wp.time_at(broken, 1e-7) == (None, None)
    assert wp.time_at(broken, 1e-10) == (pytest.approx(160.0), "=")


def test_the_first_crossing_from_the_loose_end_counts():
    # Error not monotone in rtol: 1e-7 is crossed on the first segment.
    wiggly = [pt(1e-4, 1e-6, 10.0), pt(1e-5, 1e-8, 20.0), pt(1e-6, 1e-6, 30.0),
              pt(1e-7, 1e-9, 80.0)]
    t, _ = wp.time_at(wiggly, 1e-7)
    assert t == pytest.approx(math.sqrt(10.0 * 20.0))


def test_fmt_tol():
    assert wp.fmt_tol(1e-6) == "1e-6"
    assert wp.fmt_tol(1e-10) == "1e-10"
    assert wp.fmt_tol(3e-7) == "3e-07"
