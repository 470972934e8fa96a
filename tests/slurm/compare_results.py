#!/usr/bin/python3
"""Two results files hold the same study results, bit for bit.

usage: compare_results.py A.h5 B.h5

Compares, read with h5py: every field of every row of /runs (the raw bytes
of each field's column; cpu_seconds, the only timing field, aside), the root
attributes but `created` (the file's creation time), and every other object
of the file, recursively: each dataset bit for bit and each attribute (a
stored run's cpu_seconds aside): /study, /trajectories, and falsify's
/search or estimate's /levels. Either file having an object the other lacks
is a difference. Prints one line per difference and exits 1 if there is
any, else prints what it compared and exits 0."""
import sys

import h5py
import numpy as np

TIMING = {"cpu_seconds"}
a_path, b_path = sys.argv[1:3]
diffs = []


def same_value(x, y):
    x, y = np.asarray(x), np.asarray(y)
    return x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()


def walk(g, prefix=""):
    """{path: dataset} of a group, recursively."""
    out = {}
    for k, v in g.items():
        p = f"{prefix}/{k}"
        if isinstance(v, h5py.Group):
            out[p] = None
            out.update(walk(v, p))
        else:
            out[p] = v
    return out


def attrs(obj, skip=()):
    return {k: obj.attrs[k] for k in obj.attrs if k not in skip}


def same_attrs(where, x, y):
    if set(x) != set(y):
        diffs.append(f"{where}: attributes {sorted(set(x) ^ set(y))} only in one file")
    for k in sorted(set(x) & set(y)):
        if not same_value(x[k], y[k]):
            diffs.append(f"{where}: attribute {k} differs: {x[k]!r} vs {y[k]!r}")


with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
    ra, rb = a["runs"][()], b["runs"][()]
    fields = [f for f in ra.dtype.names if f not in TIMING]
    if ra.dtype != rb.dtype:
        diffs.append(f"/runs: row types differ: {ra.dtype} vs {rb.dtype}")
    elif ra.shape != rb.shape:
        diffs.append(f"/runs: {ra.shape[0]} vs {rb.shape[0]} rows")
    else:
        for f in fields:
            x, y = np.ascontiguousarray(ra[f]), np.ascontiguousarray(rb[f])
            if x.tobytes() != y.tobytes():
                bad = [i for i in range(len(x)) if x[i].tobytes() != y[i].tobytes()]
                diffs.append(f"/runs: field {f} differs in {len(bad)} rows, first row {bad[0]}: "
                             f"{x[bad[0]]!r} vs {y[bad[0]]!r}")
    if not same_value(a["study"][()], b["study"][()]):
        diffs.append("/study differs")
    same_attrs("/", attrs(a, {"created"}), attrs(b, {"created"}))
    # Everything else, recursively: /study, /trajectories, /search, /levels.
    ta = {p: v for p, v in walk(a).items() if p != "/runs"}
    tb = {p: v for p, v in walk(b).items() if p != "/runs"}
    if set(ta) != set(tb):
        only = sorted(set(ta) ^ set(tb))
        diffs.append(f"{len(only)} objects only in one file: {', '.join(only[:5])}"
                     + (" ..." if len(only) > 5 else ""))
    values = 0
    for p in sorted(set(ta) & set(tb)):
        x, y = a[p], b[p]
        same_attrs(p, attrs(x, TIMING), attrs(y, TIMING))
        if ta[p] is not None:
            values += x.size
            if not same_value(x[()], y[()]):
                diffs.append(f"{p} differs")

for d in diffs[:20] + ([f"... {len(diffs) - 20} more"] if len(diffs) > 20 else []):
    print(f"compare_results: {a_path} vs {b_path}: {d}")
if diffs:
    sys.exit(1)
tops = sorted(p for p in ta if p.count("/") == 1)
print(f"compare_results: identical bit for bit: {ra.shape[0]} rows x {len(fields)} fields of /runs "
      f"(cpu_seconds aside), {', '.join(tops)} ({len(ta)} objects, {values} values), "
      f"the root attributes but 'created'")
