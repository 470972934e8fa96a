#!/usr/bin/python3
"""Turns Google Benchmark JSON (build/bench.json) into the results table of
benchmarks/README.md and checks the targets of issue 4 as ratios measured in
the same run. Usage: scripts/bench_table.py build/bench.json"""
import json
import sys

d = json.load(open(sys.argv[1]))
ctx = d["context"]
rows = {b["name"]: b for b in d["benchmarks"] if b.get("run_type", "iteration") == "iteration"}

def unit_ns(b):
    f = {"ns": 1, "us": 1e3, "ms": 1e6, "s": 1e9}[b["time_unit"]]
    return b["real_time"] * f

print(f"Machine: {ctx.get('host_name', '?')}, {ctx['num_cpus']} CPUs at {ctx['mhz_per_cpu']} MHz, "
      f"date {ctx['date']}, library build {ctx.get('library_build_type', '?')}\n")
print("| benchmark | label | time | counters |\n|---|---|---|---|")
for n, b in rows.items():
    t = unit_ns(b)
    ts = f"{t:.0f} ns" if t < 1e4 else (f"{t/1e6:.2f} ms" if t < 1e9 else f"{t/1e9:.2f} s")
    cnt = ", ".join(f"{k}={v:.4g}" for k, v in b.items()
                    if k in ("steps", "rhs_evals", "pose_err", "failed", "runs_per_s", "rejected_per_step", "rejected"))
    print(f"| {n.split('/min_time')[0]} | {b.get('label', '')} | {ts} | {cnt} |")

print("\nTargets (ratios within this run):")
jf, jx = rows.get("BM_ClosedLoopJacobian/0"), rows.get("BM_ClosedLoopJacobian/1")
if jf and jx:
    print(f"- closed-loop Jacobian: fd {unit_ns(jf):.0f} ns, exact {unit_ns(jx):.0f} ns "
          f"(target <= 600 ns): {'holds' if unit_ns(jx) <= 600 else 'MISSED'}")
sf, sx = rows.get("BM_RosenbrockStep/0"), rows.get("BM_RosenbrockStep/1")
s5 = rows.get("BM_RosenbrockStep/2")
if sf and sx:
    print(f"- one Rosenbrock step (RODAS4P): fd {unit_ns(sf):.0f} ns, exact {unit_ns(sx):.0f} ns "
          f"(target <= 2500 ns): {'holds' if unit_ns(sx) <= 2500 else 'MISSED'}"
          + (f"; Rodas5P exact {unit_ns(s5):.0f} ns (8 stages against 6)" if s5 else ""))
tt = [rows.get(f"BM_LapTight/{i}/min_time:0.200") for i in range(3)]
if all(tt):
    print(f"- rtol 1e-9 lap (eps 1e-6): IDA / rosenbrock-fd {unit_ns(tt[1]) / unit_ns(tt[0]):.2f}, "
          f"IDA / rosenbrock-exact {unit_ns(tt[1]) / unit_ns(tt[2]):.2f} (target >= 1: not slower than IDA)")
# BM_LapSampled/RATE/EPS/METHOD: METHOD 0 = rosenbrock (RODAS4P), 1 = ros34pw2,
# 3 = rodas5p (the default since 0.11), each with the rigid hold's exact flow
# at eps 0 (docs/MODEL.md 6a.4); 2 = rosenbrock with sim.rigid_hold =
# integrate (eps 0 only). The ratio is against the continuous lap of the
# same integrator (RODAS4P's for 1 and 2, as before 0.11).
sl = {(r, e, m): rows.get(f"BM_LapSampled/{r}/{e}/{m}/min_time:0.200")
      for r in range(3) for e in range(2) for m in range(4)}
for e, name in ((0, "rigid"), (1, "eps 1e-3")):
    for m, method in ((3, "rodas5p"), (0, "rosenbrock"), (1, "ros34pw2"),
                      (2, "rosenbrock, integrate")):
        if e == 1 and m == 2:
            continue
        base = sl[(0, e, 3 if m == 3 else 0)]
        if base and sl[(2, e, m)]:
            r = unit_ns(sl[(2, e, m)]) / unit_ns(base)
            r20 = (unit_ns(sl[(1, e, m)]) / unit_ns(base) if sl[(1, e, m)]
                   else float("nan"))
            print(f"- sampled-data lap ({name}, {method}): 100 Hz / continuous {r:.2f} "
                  f"(20 Hz: {r20:.2f}; target <= 3): {'holds' if r <= 3 else 'MISSED'}")
# The 100 Hz laps' floors (benchmarks/README.md, Speed 2 ... 0.12.0, the
# floors table; ... 0.13.0 for the resume rule): per
# control interval one command (BM_SampleCommand: projection, kinematic
# terms, controller) and the hold: the exact flow (BM_RigidHoldInterval) at
# eps 0, or at eps 1e-3 one held step accepted at once, RODAS4P's
# (BM_HeldStep) or ROS34PW2's with J and its LU kept (BM_HeldStepW), as if
# the error control allowed one step per interval. Their counter lap_s is
# the CPU time per iteration times the lap's intervals; the laps' CPU time
# is the base (the default's, Rodas5P's, continuous laps).
def cpu_ns(b):
    return b["cpu_time"] * {"ns": 1, "us": 1e3, "ms": 1e6, "s": 1e9}[b["time_unit"]]
cmd = rows.get("BM_SampleCommand")
for name, hold, base in (("rigid", rows.get("BM_RigidHoldInterval"), sl[(0, 0, 3)]),
                         ("soft, RODAS4P step", rows.get("BM_HeldStep"), sl[(0, 1, 3)]),
                         ("soft, ROS34PW2 step", rows.get("BM_HeldStepW"), sl[(0, 1, 3)])):
    if cmd and hold and base and "lap_s" in cmd and "lap_s" in hold:
        floor = (cmd["lap_s"] + hold["lap_s"]) * 1e9
        print(f"- {name} 100 Hz floor (command {cpu_ns(cmd):.0f} ns + {hold['name']} "
              f"{cpu_ns(hold):.0f} ns per interval): {floor/1e6:.2f} ms a lap, "
              f"{floor / cpu_ns(base):.1f} x the continuous lap (the 3x target is out of reach "
              f"while this exceeds 3)")
def lap(i, e):
    return rows.get(f"BM_Lap/{i}/{e}/min_time:0.200")
ok = True
rig = lap(0, 0)
if rig:
    for e, name in ((6, "1e-2"), (1, "1e-16")):
        r = unit_ns(lap(0, e)) / unit_ns(rig)
        print(f"- lap at eps={name} / rigid lap (rosenbrock fd): {r:.2f} (target <= 3): {'holds' if r <= 3 else 'MISSED'}")
    fails = sum(lap(i, e)["failed"] for i in (0, 1, 2, 3) for e in range(7) if lap(i, e))
    print(f"- failed laps over eps in [0, 1e-2], all integrators: {int(fails)} (target 0)")
    if lap(2, 0):
        ex = [unit_ns(lap(1, e)) / unit_ns(lap(2, e)) for e in range(7)]
        flat = max(unit_ns(lap(2, e)) for e in range(1, 7)) / unit_ns(lap(2, 0))
        print("- IDA time / Rosenbrock-exact time per eps: " + ", ".join(f"{r:.2f}" for r in ex))
        print(f"- Rosenbrock-exact: slowest lap over eps in [1e-16, 1e-2] / rigid lap: {flat:.2f} (target <= 1.5)")
        print("- final-pose error (rosenbrock-exact) [m]: "
              + ", ".join(f"{lap(2, e)['pose_err']:.1e}" for e in range(7)))
    ratios = [unit_ns(lap(1, e)) / unit_ns(lap(0, e)) for e in range(7)]
    errs = [(lap(0, e)["pose_err"], lap(1, e)["pose_err"]) for e in range(7)]
    print("- IDA time / Rosenbrock-fd time per eps: " + ", ".join(f"{r:.2f}" for r in ratios)
          + " (target >= 3 at equal or better accuracy)")
    print("- final-pose error vs reference (rosenbrock fd, ida) [m]: "
          + ", ".join(f"({a:.1e}, {b:.1e})" for a, b in errs))
# Equal accuracy: IDA's time interpolated (log-log in error) at Rosenbrock's
# default-tolerance final-pose error, from the BM_LapIdaTol sweep.
import math
for e, (li, tag) in [(e, m) for m in ((0, "fd"), (2, "exact"), (3, "rodas5p")) for e in (0, 4, 5)]:
    rb = lap(li, e)
    pts = sorted((b["pose_err"], unit_ns(b)) for n, b in rows.items()
                 if n.startswith("BM_LapIdaTol/") and n.split("/")[2] == str(e))
    if not rb or len(pts) < 2:
        continue
    target = rb["pose_err"]
    t_ida = None
    for (e1, t1_), (e2, t2_) in zip(pts, pts[1:]):
        if e1 <= target <= e2 and e1 > 0:
            w = (math.log(target) - math.log(e1)) / (math.log(e2) - math.log(e1))
            t_ida = math.exp(math.log(t1_) + w * (math.log(t2_) - math.log(t1_)))
    eps_name = ["0", "1e-16", "1e-12", "1e-9", "1e-6", "1e-3", "1e-2"][e]
    if t_ida is None:
        best = min(pts)
        print(f"- eps={eps_name} ({tag}): IDA never reached Rosenbrock's error {target:.1e} m in the sweep "
              f"(best {best[0]:.1e} m at {best[1]/1e6:.2f} ms vs Rosenbrock {unit_ns(rb)/1e6:.2f} ms)")
    else:
        print(f"- eps={eps_name} ({tag}): at equal final-pose error {target:.1e} m, IDA {t_ida/1e6:.2f} ms / "
              f"Rosenbrock {unit_ns(rb)/1e6:.2f} ms = {t_ida/unit_ns(rb):.2f} (target >= 3)")
t1, t2 = rows.get("BM_StudyThroughput/1/iterations:3/real_time"), rows.get("BM_StudyThroughput/2/iterations:3/real_time")
if t1 and t2:
    r = t2["runs_per_s"] / t1["runs_per_s"]
    print(f"- 2 threads / 1 thread runs per second (200 runs): {r:.2f} (target >= 1.85): {'holds' if r >= 1.85 else 'MISSED'}")
ds = rows.get("BM_DefaultStudy/2/iterations:1/real_time")
if ds:
    print(f"- default 2000-run study, 2 threads: {unit_ns(ds)/1e9:.1f} s wall (target <= 8 s): {'holds' if unit_ns(ds) <= 8e9 else 'MISSED'}")
for k in range(4):
    b = rows.get(f"BM_TorqueLaw/{k}")
    if b:
        print(f"- full control law, {b['label']}: {unit_ns(b):.0f} ns per call (target < 1000 ns on circle and filleted rhombus)")
