#!/usr/bin/python3
"""The cost of calling slipbench from Python (issue 14's note), side by side:

  * slipbench.simulate(...) against the integration's own CPU time (the
    run record's cpu_seconds) and against one `slipbench simulate` process
    with the same keys (process start, study parsing, HDF5 file);
  * simulations in two Python threads against the same ones in one (the
    bindings release the GIL).

usage: PYTHONPATH=build/python scripts/python_overhead.py [BUILD_DIR]
Medians of 30 calls; absolute times are context only.
"""
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import slipbench

BUILD = sys.argv[1] if len(sys.argv) > 1 else "build"
CASES = [("studies/paper_rhombus.ini", {"contact.eps": 1e-4}), ("studies/single_circle.ini", {})]


def med_ms(xs):
    return 1e3 * statistics.median(xs)


for study, keys in CASES:
    py, cpu, cli = [], [], []
    for _ in range(30):
        t = time.perf_counter()
        tr = slipbench.simulate(keys, study=study)
        py.append(time.perf_counter() - t)
        cpu.append(tr.record["cpu_seconds"])
    args = [f"{BUILD}/slipbench", "simulate", study, "--out", "/tmp/slipbench_overhead.h5",
            "--force", "--quiet"]
    for k, v in keys.items():
        args += ["--set", f"{k}={v}"]
    for _ in range(30):
        t = time.perf_counter()
        subprocess.run(args, check=False)
        cli.append(time.perf_counter() - t)
    print(f"{study} {keys}: slipbench.simulate {med_ms(py):.2f} ms = integration "
          f"{med_ms(cpu):.2f} ms + {med_ms(py) - med_ms(cpu):.2f} ms binding "
          f"({len(tr)} samples); `slipbench simulate` process {med_ms(cli):.1f} ms "
          f"({statistics.median(cli) / statistics.median(py):.0f}x the call)")

# Threads: 8 equal runs (so that the split is even), in 1 and in 2 threads.
jobs = [dict(path__kind="circle", contact__eps=1e-4, sim__laps=3, sim__rtol=1e-9,
             sim__atol=1e-11)] * 8
walls = {}
for n in (1, 2):
    ts = []
    for _ in range(3):
        t = time.perf_counter()
        with ThreadPoolExecutor(n) as pool:
            list(pool.map(lambda kw: slipbench.simulate(**kw), jobs))
        ts.append(time.perf_counter() - t)
    walls[n] = statistics.median(ts)
print(f"8 simulations: 1 thread {walls[1]:.3f} s, 2 threads {walls[2]:.3f} s: "
      f"{walls[1] / walls[2]:.2f}x")
