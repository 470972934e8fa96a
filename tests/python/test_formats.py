"""The report's number formats as the bindings expose them (_core.format_*,
src/util/text.hpp), which the figures and the page of `slipbench plot` use
instead of formatting numbers themselves. Each is checked against an
independent expectation: Python's own printf ('%.4g'), hand-written cases
for the special values, float() reading a shortest text back, and the text
report itself (its headline shares)."""

import math
import random
import re
import struct

import pytest

import slipbench
from slipbench import _core

NAN, INF = float("nan"), float("inf")


def ordinary_values():
    rnd = random.Random(23)
    vals = [0.0, -0.0, 1.0, -1.0, 0.1, 1 / 3, 2 / 3, 100.0, 99.995, 12345.0, 0.5, 0.00012345,
            1e-300, 5e-324, 1.7976931348623157e308, 2.0**53, 2.0**60, 1e22, 1e23, 123456789.0]
    for _ in range(3000):
        vals.append(rnd.uniform(-1, 1) * 10 ** rnd.randint(-30, 30))
        vals.append(float(rnd.randint(1, 10 ** rnd.randint(1, 22))))
    return vals


def test_g4_is_printf_percent_4g_and_a_dash_for_nan():
    for x in ordinary_values():
        assert _core.format_g4(x) == "%.4g" % x, x
    assert _core.format_g4(INF) == "inf"
    assert _core.format_g4(-INF) == "-inf"
    assert _core.format_g4(NAN) == "-"
    assert _core.format_g4(-NAN) == "-"
    assert _core.format_g4(100 * 29 / 29) == "100"
    assert _core.format_g4(0.8806) == "0.8806"


def test_shortest_reads_back_and_is_the_shorter_of_fixed_and_scientific():
    for x in ordinary_values():
        s = _core.format_shortest(x)
        assert float(s) == x and math.copysign(1, float(s)) == math.copysign(1, x), (x, s)
        # No fewer significant digits reads back (repr's digits are the
        # fewest), and no exponent where the fixed form is no longer.
        digits = re.sub(r"e.*$", "", repr(x)).lstrip("-").replace(".", "").strip("0")
        if "e" in s:
            mant = s.split("e")[0].lstrip("-").replace(".", "")
            assert mant.strip("0") == digits, (x, s)
    # Fixed on a tie (1e4); a large integer in full (to_chars' fixed form).
    cases = [(0.1, "0.1"), (1e4, "10000"), (1e5, "1e+05"), (150000.0, "150000"),
             (0.0001, "1e-04"), (0.001, "0.001"), (1.5e-7, "1.5e-07"), (1e20, "1e+20"),
             (123456.0, "123456"), (-0.0, "-0"), (0.0, "0"), (2.0**60, "1152921504606846976"),
             (INF, "inf"), (-INF, "-inf")]
    for x, s in cases:
        assert _core.format_shortest(x) == s, x
    assert _core.format_shortest(NAN) in ("nan", "-nan")
    neg_nan = struct.unpack("<d", struct.pack("<Q", 0xFFF8000000000000))[0]
    assert _core.format_shortest(neg_nan) == "-nan"


def test_value_labels_a_nan_by_what_unset_means_for_the_key():
    assert _core.format_value("controller.rate", NAN) == "continuous"
    for k in ("controller.m_hat", "controller.Ic_hat", "controller.Iw_hat"):
        assert _core.format_value(k, NAN) == "exact"
    assert _core.format_value("contact.eps", NAN) == "NaN"
    for x in (20.0, 1e-4, 0.3, 2.0**60):
        assert _core.format_value("controller.rate", x) == _core.format_shortest(x)


def test_percent_and_share_as_the_report_writes_them():
    assert _core.format_percent(1, 3) == "%.4g%%" % (100 / 3) == "33.33%"
    assert _core.format_percent(29, 29) == "100%"
    assert _core.format_percent(0, 7) == "0%"
    assert _core.format_percent(0, 0) == "-"
    assert _core.format_share(4, 7, 0.18405, 0.9010) == \
        "4 of 7 runs (57.14%, 95% CI [18.4%, 90.1%])"
    assert _core.format_share(0, 0, NAN, NAN) == "0 of 0 runs"
    for k, n, lo, hi in ((3, 9, 0.0749, 0.701), (10, 10, 0.6915, 1.0), (0, 5, 0.0, 0.5218)):
        assert _core.format_share(k, n, lo, hi) == \
            f"{k} of {n} runs ({'%.4g' % (100 * k / n)}%, 95% CI [{'%.4g' % (100 * lo)}%, " \
            f"{'%.4g' % (100 * hi)}%])"


@pytest.fixture(scope="module")
def small_file(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("formats") / "small.h5"
    cli("run", "--runs", 40, "--force", "--out", out, "--quiet")
    return out


def test_share_matches_the_text_reports_headline(small_file):
    """The report's own share (report.cpp) and the bound one agree on the
    headline's numbers, read back from the report's JSON."""
    text = slipbench.report(small_file)
    h = slipbench.report_json(small_file)["headline"]
    assert h["n"] > 0
    s = _core.format_share(h["inside"], h["n"], h["ci"][0], h["ci"][1])
    assert f"Lemma 1 holds in {s} on smooth paths" in " ".join(text.split())
