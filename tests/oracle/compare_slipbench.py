"""Compare slipbench (the C++ implementation) with the oracle's trajectories.

For every case of out/trajectories.json (samson, kanayama) and of the shared
pena2014 vectors, run `slipbench simulate` with the case's keys, the same
output grid and tolerances, and report the max pose deviation
(x1, x2 in m, theta in rad) against the oracle's stored trajectory.

Then, if slipbench knows the MODEL 3b/6b/6c keys, the same for the cases of
realism_trajectories.json (pose, torques, friction_use_max, beyond_peak_fraction).

Run: python3 compare_slipbench.py [path/to/slipbench]
"""

import json
import os
import subprocess
import sys
import tempfile

import h5py
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "data", "oracle")
SHARED = os.path.join(HERE, "..", "data")  # copies of ../shared/vectors


def run_slipbench(exe, keys, output_dt, rtol, atol, out):
    sets = []
    for k, v in dict(keys, **{"sim.output_dt": output_dt, "sim.rtol": rtol, "sim.atol": atol}).items():
        sets += ["--set", f"{k}={v}"]
    return subprocess.run([exe, "simulate", *sets, "--out", out, "--force", "--quiet"],
                          capture_output=True, text=True)


def compare(exe, meta_file, h5_dir):
    meta = json.load(open(meta_file))
    with tempfile.TemporaryDirectory() as tmp:
        for name, case in meta.items():
            out = os.path.join(tmp, name + ".h5")
            r = run_slipbench(exe, case["keys"], case["output_dt"], case["rtol"], case["atol"], out)
            if r.returncode != 0:
                print(f"{name}: slipbench failed (exit {r.returncode}): {r.stderr.strip()}")
                continue
            a = h5py.File(out, "r")["trajectory"]
            b = h5py.File(os.path.join(h5_dir, name + ".h5"), "r")["trajectory"]
            n = min(len(a["t"]), len(b["t"]))
            dev = {c: float(np.max(np.abs(a[c][:n] - b[c][:n]))) for c in ("x1", "x2", "theta")}
            print(f"{name}: {n}/{len(b['t'])} samples, max pose deviation "
                  f"{max(dev.values()):.2e} (x1 {dev['x1']:.1e}, x2 {dev['x2']:.1e}, theta {dev['theta']:.1e})")


def compare_realism(exe):
    """MODEL 3b/6b/6c cases of realism_trajectories.json (samples stored in the JSON)."""
    meta = json.load(open(os.path.join(OUT, "realism_trajectories.json")))
    with tempfile.TemporaryDirectory() as tmp:
        for name, case in meta.items():
            out = os.path.join(tmp, name + ".h5")
            r = run_slipbench(exe, case["keys"], case["output_dt"], case["rtol"], case["atol"], out)
            if r.returncode != 0:
                print(f"{name}: slipbench failed (exit {r.returncode}): {r.stderr.strip()}")
                continue
            g = h5py.File(out, "r")["trajectory"]
            n = min(len(g["t"]), len(case["t"]))
            dev = {c: float(np.max(np.abs(g[c][:n] - np.array(case[c][:n])))) for c in ("x1", "x2", "theta", "u1", "u2")}
            line = (f"{name}: {n}/{len(case['t'])} samples, max pose deviation "
                    f"{max(dev['x1'], dev['x2'], dev['theta']):.2e}, torque {max(dev['u1'], dev['u2']):.2e}")
            for m in ("friction_use_max", "beyond_peak_fraction"):
                if m in case and m in g.attrs:
                    line += f", {m} {float(g.attrs[m]):.6g} (oracle {case[m]:.6g})"
            print(line)


if __name__ == "__main__":
    exe = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "build", "slipbench")
    probe = subprocess.run([exe, "simulate", "--set", "controller.law=samson", "--set", "sim.t_end=0.1",
                            "--out", os.path.join(tempfile.gettempdir(), "probe.h5"), "--force", "--quiet"],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        print(f"slipbench does not support controller.law yet: {probe.stderr.strip()}")
    else:
        compare(exe, os.path.join(OUT, "trajectories.json"), OUT)
    print("pena2014 (shared vectors):")
    compare(exe, os.path.join(SHARED, "trajectories.json"), SHARED)
    probe = subprocess.run([exe, "simulate", "--set", "contact.model=tanh", "--set", "contact.eps=1e-3",
                            "--set", "controller.rate=20", "--set", "controller.m_hat=900", "--set", "sim.t_end=0.1",
                            "--out", os.path.join(tempfile.gettempdir(), "probe.h5"), "--force", "--quiet"],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        print(f"slipbench does not support MODEL 3b/6b/6c keys yet: {probe.stderr.strip()}")
    else:
        print("MODEL 3b/6b/6c (realism_trajectories.json):")
        compare_realism(exe)
