"""Hostile results files, their /trajectories (issue 15: the hostile-file
tests extended to the trajectories of a results file). Bit flips anywhere
in a stored trajectory must make read_trajectory refuse the file in one line
(ValueError) or read exactly what was written; never different numbers.
The trajectory datasets carry Fletcher-32 checksums, as /runs does, and their
string attributes are fixed-length, inside the checksummed object headers.

Issue 21, point 4: a damaged /trajectories group (one flipped bit in its
header) read as "no trajectories", and a plot page counted an unreadable
trajectory among those it drew."""

import html
import os
import random
import re
import shutil
import subprocess
import sys

import h5py
import numpy as np
import pytest

import slipbench
from slipbench import plot


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.fixture(scope="module")
def stored(tmp_path_factory, cli):
    d = tmp_path_factory.mktemp("hostile")
    out = d / "r.h5"
    cli("run", "--runs", 40, "--set", "study.trajectories=3", "--out", out, "--quiet")
    runs = slipbench.read_runs(out).attrs["slipbench"]["trajectories"]
    ref = {k: slipbench.read_trajectory(out, run=k) for k in runs}
    return out, ref


def same_record(a, b):
    """Equal field by field, numbers bitwise (NaN equals NaN)."""
    if set(a) != set(b):
        return False
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, float) and isinstance(y, float):
            if bits(np.array([x]))[0] != bits(np.array([y]))[0]:
                return False
        elif x != y:
            return False
    return True


def chunk_ranges(path):
    """(offset, size) in the file of every stored trajectory's data chunks."""
    out = []
    with h5py.File(path, "r") as f:
        for name, g in f["trajectories"].items():
            for c in g:
                ds = g[c]
                assert ds.fletcher32, f"{name}/{c} has no checksum"
                for i in range(ds.id.get_num_chunks()):
                    info = ds.id.get_chunk_info(i)
                    out.append((info.byte_offset, info.size))
    return out


def check(path, ref):
    """'refused' or 'identical' for every stored run; fails on anything else."""
    verdicts = []
    for k, r in ref.items():
        try:
            t = slipbench.read_trajectory(path, run=k)
        except (ValueError, OSError) as e:
            assert "\n" not in str(e)
            verdicts.append("refused")
            continue
        for c in r.keys():
            assert np.array_equal(bits(t[c]), bits(r[c])), f"run {k}: {c} reads differently"
        assert same_record(t.record, r.record), f"run {k}: the record reads differently"
        verdicts.append("identical")
    return verdicts


def test_trajectory_strings_are_fixed_length(stored):
    out, ref = stored
    with h5py.File(out, "r") as f:
        for g in f["trajectories"].values():
            for name in g.attrs:
                t = g.attrs.get_id(name).get_type()
                if isinstance(t, h5py.h5t.TypeStringID):
                    assert not t.is_variable_str(), name


def test_flips_in_trajectory_data_are_always_refused(stored, tmp_path):
    out, ref = stored
    data = bytearray(out.read_bytes())
    ranges = chunk_ranges(out)
    rng = random.Random(2026)
    refused = 0
    for trial in range(60):
        off, size = rng.choice(ranges)
        m = bytearray(data)
        pos = off + rng.randrange(size)
        m[pos] ^= 1 << rng.randrange(8)
        p = tmp_path / "m.h5"
        p.write_bytes(bytes(m))
        v = check(p, ref)
        # The damaged chunk belongs to one run: that one is refused.
        assert "refused" in v, f"trial {trial}: a flip at byte {pos} went unnoticed"
        refused += v.count("refused")
    assert refused >= 60


def test_flips_anywhere_are_refused_or_harmless(stored, tmp_path):
    out, ref = stored
    data = out.read_bytes()
    rng = random.Random(7)
    seen = {"refused": 0, "identical": 0}
    for trial in range(150):
        m = bytearray(data)
        for _ in range(1 if trial % 3 else 4):
            m[rng.randrange(len(m))] ^= 1 << rng.randrange(8)
        p = tmp_path / "m.h5"
        p.write_bytes(bytes(m))
        for x in check(p, ref):
            seen[x] += 1
    assert seen["refused"] > 0
    print(seen)


@pytest.mark.parametrize("name", ["run_x", "run_", "run_-1", "run_99999999999999999999"])
def test_a_foreign_trajectory_group_is_refused_by_name(stored, tmp_path, name):
    """A group under /trajectories that write_trajectory_group would not name
    (run_<index>) makes the file not ours: a one-line ValueError naming the
    file and the group (it was a bare 'stol' from std::stol)."""
    path = str(tmp_path / "foreign.h5")
    shutil.copy(stored[0], path)
    with h5py.File(path, "a") as f:
        f["trajectories"].create_group(name)
    with pytest.raises(ValueError) as e:
        slipbench.read_runs(path)
    msg = str(e.value)
    assert "\n" not in msg and path in msg and name in msg, msg


def flip_in_header(src, dst, name, offset=20):
    """A copy of `src` with one bit flipped in the object header of `name`,
    whose checksum then fails: h5py cannot open the object either."""
    with h5py.File(src, "r") as f:
        addr = h5py.h5o.get_info(f[name].id).addr
    data = bytearray(src.read_bytes())
    assert data[addr:addr + 4] == b"OHDR"
    data[addr + offset] ^= 0x10
    dst.write_bytes(bytes(data))
    with h5py.File(dst, "r") as f:
        with pytest.raises((KeyError, OSError), match="checksum"):
            f[name]


def test_a_damaged_trajectories_group_is_an_error_not_none_stored(stored, tmp_path):
    out, ref = stored
    bad = tmp_path / "group.h5"
    flip_in_header(out, bad, "trajectories")
    k = next(iter(ref))
    for call in (slipbench.read_runs, lambda p: slipbench.read_trajectory(p, run=k),
                 slipbench.read_trajectory):
        with pytest.raises(ValueError) as e:
            call(str(bad))
        msg = str(e.value)
        assert "\n" not in msg and msg.startswith(f"{bad}: /trajectories is damaged: "), msg
        assert "checksum" in msg and "no stored trajectory" not in msg, msg
    # The page draws what needs no trajectory and says why the rest is not
    # drawn (the report, which reads no trajectory, prints as usual).
    p = subprocess.run([sys.executable, "-m", "slipbench.plot", str(bad), str(tmp_path / "p")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    page = (tmp_path / "p" / "index.html").read_text()
    m = re.search(r'<p class="skipped" id="fig-worst_runs">(.*?)</p>', page)
    assert m and "/trajectories is damaged" in html.unescape(m.group(1)), page[-3000:]
    assert "stores no trajectories" not in page
    for name in ("bound_ratio", "envelope_ratio", "outcomes"):
        assert (tmp_path / "p" / f"{name}.png").exists(), name
    assert not (tmp_path / "p" / "worst_runs.png").exists()
    assert not [f for f in os.listdir(tmp_path / "p") if f.startswith("run_")]


def test_the_plot_counts_only_the_trajectories_it_drew(stored, tmp_path):
    out, ref = stored
    k = sorted(ref)[1]
    bad = tmp_path / "one.h5"
    with h5py.File(out, "r") as f:
        info = f[f"trajectories/run_{k}/x1"].id.get_chunk_info(0)
    data = bytearray(out.read_bytes())
    data[info.byte_offset + info.size // 2] ^= 0x04
    bad.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="damaged"):
        slipbench.read_trajectory(bad, run=k)
    assert plot.main([str(bad), str(tmp_path / "p")]) == 0
    page = (tmp_path / "p" / "index.html").read_text()
    m = re.search(r'<figure id="fig-worst_runs"([^>]*)>.*?<figcaption>(.*?)</figcaption>', page,
                  re.S)
    assert m, "worst_runs is not a figure on the page"
    attrs, caption = m.group(1), html.unescape(m.group(2))
    n = len(ref)
    assert f'data-drawn="{n - 1}"' in attrs and f'data-damaged="{k}"' in attrs, attrs
    assert f"worst_runs.png</b>: {n - 1} of the {n} stored trajectories," in caption, caption
    assert f"Not drawn, damaged: run {k}: " in caption, caption
    # Its own trajectory figure is not drawn either, and the page says why;
    # the other stored runs (all 3 are within --worst 6) get theirs.
    m = re.search(rf'<p class="skipped" id="fig-run_{k}">(.*?)</p>', page)
    assert m and "damaged" in html.unescape(m.group(1)), page[-3000:]
    assert not (tmp_path / "p" / f"run_{k}.png").exists()
    for j in set(ref) - {k}:
        assert (tmp_path / "p" / f"run_{j}.png").exists(), j
        assert f'<figure id="fig-run_{j}"' in page, j
