#!/usr/bin/python3
"""The work-precision diagram and tables of `make bench-wp` (benchmarks/README.md,
"Work-precision").

usage: scripts/wp_diagram.py BENCH.json OUTDIR [--reference METHOD]

BENCH.json is build/slipbench_wp's Google Benchmark JSON, with or without
--benchmark_repetitions (then each point's CPU time is the median; names
wp/<path>/eps=<eps>/<method>/rtol=<rtol>, counters pose_err, failed, steps, ...;
benchmarks/wp.cpp). Writes OUTDIR/work_precision.png (one log-log panel per
case: CPU time per lap against final-pose error, one line per method) and
prints markdown:
  * for each case, every other method's CPU time at the final-pose error of
    our default method (the first one marked `ours`) at rtol 1e-6,
    interpolated log-log along that method's line, and its ratio to ours;
  * the same ratio at our error for each of our rtol 1e-4 ... 1e-9 (the
    issue's "ahead at every tolerance").
--reference METHOD takes another of our methods (e.g. rodas5p) as the one
the tables compare against, in place of the first registered.
Interpolation: along the method's points in tolerance order (loose to
tight), the first segment between two ok points whose errors bracket the
target; "<= t" if its loosest point is already as accurate (the time to
reach the target is at most that), "not reached" if no point is. A failed
point (outcome not ok) breaks the line there and is drawn as an x at the
panel's least accurate end (the x axis runs from less to more accurate).
"""
import json
import math
import os
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

TABLE_RTOL = 1e-6
AHEAD_RTOLS = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]
STYLE = {  # method: (colour, marker, line style)
    "rosenbrock": ("tab:red", "o", "-"),
    "rodas5p": ("tab:pink", "*", "-"),
    "rodas5p_all": ("tab:pink", "*", ":"),
    "ros34pw2": ("tab:orange", "s", "-"),
    "ida": ("tab:blue", "^", "--"),
    "cvode": ("tab:green", "v", "--"),
    "arkode": ("tab:purple", "D", "--"),
    "odeint": ("tab:brown", "P", "--"),
}
NAMES = {
    "rosenbrock": "ours: RODAS4P (rosenbrock)",
    "rodas5p": "ours: Rodas5P (rodas5p)",
    "rodas5p_all": "ours: Rodas5P, slip rows in the error test (0.11)",
    "ros34pw2": "ours: ROS34PW2 (ros34pw2)",
    "ida": "SUNDIALS IDA (sundials, DAE)",
    "cvode": "SUNDIALS CVODE BDF (ODE form)",
    "arkode": "SUNDIALS ARKODE ESDIRK436L2SA (ODE form)",
    "odeint": "Boost.Odeint rosenbrock4 (ODE form)",
}


def load(path):
    """The points, one per benchmark; with --benchmark_repetitions, the
    repetitions' median CPU time (the counters are the same in each: runs are
    deterministic) and its coefficient of variation."""
    d = json.load(open(path))
    agg = {}
    for b in d["benchmarks"]:
        if b.get("run_type") == "aggregate":
            agg.setdefault(b["run_name"], {})[b["aggregate_name"]] = b
    points, seen = [], set()
    # In registration order (family_index), not the order of the runs:
    # --benchmark_enable_random_interleaving shuffles those, and the method
    # first registered among ours is the default the ratios are against.
    runs = sorted(d["benchmarks"], key=lambda b: (b.get("family_index", 0),
                                                  b.get("per_family_instance_index", 0)))
    for b in runs:
        if b.get("run_type", "iteration") != "iteration" or not b["name"].startswith("wp/"):
            continue
        run = b.get("run_name", b["name"])
        if run in seen:
            continue
        seen.add(run)
        a = agg.get(run, {})
        if "median" in a:
            cv = a.get("cv", {}).get("cpu_time")
            b = dict(b, cpu_time=a["median"]["cpu_time"], cv=cv)
        parts = b["name"].split("/")
        case = (parts[1], float(parts[2].split("=")[1]))
        method = parts[3]
        rtol = float(parts[4].split("=")[1])
        failed = bool(b.get("error_occurred")) or b.get("failed", 1) != 0
        unit = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b.get("time_unit", "ms")]
        points.append({
            "case": case, "method": method, "rtol": rtol, "failed": failed,
            "ms": b["cpu_time"] * unit if "cpu_time" in b else float("nan"),
            "err": b.get("pose_err", float("nan")), "steps": b.get("steps"),
            "rejected": b.get("rejected"), "rhs": b.get("rhs_evals"), "jac": b.get("jac_evals"),
            "ours": b.get("ours", 0) == 1, "gap": b.get("truth_gap", float("nan")),
            "truth_by_ida": b.get("truth_by_ida", 1) == 1,
            "label": b.get("label", b.get("error_message", "")),
            "cv": b.get("cv"), "reps": len([1 for x in d["benchmarks"]
                                            if x.get("run_type", "iteration") == "iteration"
                                            and x.get("run_name", x["name"]) == run]),
        })
    return d["context"], points


def line(points, case, method):
    return sorted((p for p in points if p["case"] == case and p["method"] == method),
                  key=lambda p: -p["rtol"])


def peer_lines(points, case, methods, default):
    """(method, its points) for every method but `default` that has points in `case`."""
    for m in methods:
        if m == default:
            continue
        pts = line(points, case, m)
        if pts:
            yield m, pts


def time_at(pts, target):
    """(ms, kind) at final-pose error `target` along pts (loose to tight): kind is
    "=" (interpolated), "<=" (the loosest ok point is already as accurate), or
    None (not reached)."""
    ok = [p for p in pts if not p["failed"] and p["err"] > 0]
    if not ok or not math.isfinite(target) or target <= 0:
        return None, None
    if ok[0]["err"] <= target:
        return ok[0]["ms"], "<="
    lt = math.log(target)
    for i, a in enumerate(pts):
        if a["failed"] or not a["err"] > 0:
            continue
        if abs(math.log(a["err"]) - lt) < 1e-12:  # a point itself (also one between failures)
            return a["ms"], "="
        b = pts[i + 1] if i + 1 < len(pts) else None
        if b is None or b["failed"] or not b["err"] > 0:
            continue
        la, lb = math.log(a["err"]), math.log(b["err"])
        if min(la, lb) <= lt <= max(la, lb):
            w = 0.0 if la == lb else (lt - la) / (lb - la)
            return math.exp(math.log(a["ms"]) + w * (math.log(b["ms"]) - math.log(a["ms"]))), "="
    return None, None


def fmt_tol(t):
    """1e-06 -> 1e-6."""
    e = round(math.log10(t))
    return f"1e{e}" if abs(t - 10.0 ** e) < 1e-6 * t else f"{t:g}"


def case_name(case):
    path, eps = case
    return f"{path}, eps = {'0 (DAE)' if eps == 0 else f'{eps:g}'}"


def commit():
    try:
        here = os.path.dirname(os.path.abspath(__file__))
        c = subprocess.run(["git", "-C", here, "rev-parse", "--short", "HEAD"],
                           capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True).stdout.strip()
        return c + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "?"


def main():
    args = sys.argv[1:]
    reference = None
    if "--reference" in args:
        k = args.index("--reference")
        if k + 1 >= len(args):
            sys.exit("wp_diagram: --reference needs a method name")
        reference = args[k + 1]
        del args[k:k + 2]
    if len(args) != 2:
        sys.exit("usage: scripts/wp_diagram.py BENCH.json OUTDIR [--reference METHOD]")
    bench, outdir = args
    ctx, points = load(bench)
    cases = sorted({p["case"] for p in points}, key=lambda c: (c[0] != "rhombus", c[0], c[1]))
    methods = list(dict.fromkeys(p["method"] for p in points))
    ours = [m for m in methods if any(p["ours"] for p in points if p["method"] == m)]
    if not ours:
        sys.exit("wp_diagram: no method of ours in " + bench)
    default = ours[0]
    if reference is not None:
        if reference not in ours:
            sys.exit(f"wp_diagram: --reference {reference}: not one of ours in {bench} "
                     f"({', '.join(ours)})")
        default = reference
    paths = list(dict.fromkeys(c[0] for c in cases))
    epss = sorted({c[1] for c in cases})

    fig, axes = plt.subplots(len(paths), len(epss), figsize=(5.2 * len(epss), 4.4 * len(paths)),
                             squeeze=False)
    for i, path in enumerate(paths):
        for j, eps in enumerate(epss):
            ax = axes[i][j]
            case = (path, eps)
            pts_case = [p for p in points if p["case"] == case]
            if not pts_case:
                ax.set_visible(False)
                continue
            errs = [p["err"] for p in pts_case if not p["failed"] and p["err"] > 0]
            right = max(errs) * 3 if errs else 1.0
            for m in methods:
                pts = line(points, case, m)
                if not pts:
                    continue
                c, mk, ls = STYLE.get(m, ("k", ".", ":"))
                # Failed points break the line.
                seg = []
                for p in pts + [None]:
                    if p is None or p["failed"] or not p["err"] > 0:
                        if seg:
                            ax.plot([q["err"] for q in seg], [q["ms"] for q in seg], ls=ls,
                                    marker=mk, color=c, lw=2.2 if m in ours else 1.3, ms=5)
                        seg = []
                        if p is not None and p["failed"]:
                            ax.plot([right], [p["ms"]], "x", color=c, ms=9, mew=2)
                    else:
                        seg.append(p)
                ax.plot([], [], ls=ls, marker=mk, color=c, label=NAMES.get(m, m))
                if m == default:
                    for p in pts:
                        if not p["failed"] and p["rtol"] in (1e-4, 1e-6, 1e-10):
                            ax.annotate(f"rtol {fmt_tol(p['rtol'])}", (p["err"], p["ms"]), fontsize=7,
                                        xytext=(4, -9), textcoords="offset points", color=c)
            gap = pts_case[0]["gap"]
            if math.isfinite(gap) and gap > 0:
                ax.axvline(gap, color="0.6", ls=":", lw=1)
                ax.text(gap, 0.97, " truth gap", transform=ax.get_xaxis_transform(), fontsize=7,
                        color="0.4", va="top")
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.invert_xaxis()  # more accurate to the right
            title = case_name(case)
            if not pts_case[0]["truth_by_ida"]:
                title += f"\n(truth: {default} at rtol 1e-12; IDA fails)"
            ax.set_title(title, fontsize=10)
            ax.set_xlabel("final-pose error [m]")
            ax.set_ylabel("CPU time per lap [ms]")
            ax.grid(True, which="major", alpha=0.3)
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=9, frameon=False)
    fig.suptitle("Work-precision: one closed-loop lap, rtol 1e-4 ... 1e-10 (atol = 1e-3 rtol); "
                 "x: failed", fontsize=11)
    fig.tight_layout(rect=(0, 0.07, 1, 0.96))
    os.makedirs(outdir, exist_ok=True)
    png = os.path.join(outdir, "work_precision.png")
    fig.savefig(png, dpi=110)

    print(f"Machine: {ctx.get('host_name', '?')}, {ctx['num_cpus']} CPUs at "
          f"{ctx['mhz_per_cpu']} MHz, date {ctx['date']}, commit {commit()}; figure {png}\n")
    print(f"CPU time per lap at the final-pose error of {default} at rtol {fmt_tol(TABLE_RTOL)} "
          "(interpolated log-log along each line; ratio = method / ours):\n")
    print("| case | ours: error, time | method | time at that error | ratio | "
          "steps, rejected, rhs, J at rtol 1e-6 |")
    print("|---|---|---|---|---|---|")
    for case in cases:
        ref = [p for p in line(points, case, default) if p["rtol"] == TABLE_RTOL]
        if not ref or ref[0]["failed"]:
            print(f"| {case_name(case)} | {default} failed at rtol {fmt_tol(TABLE_RTOL)} | | | | |")
            continue
        r = ref[0]
        for m, pts in peer_lines(points, case, methods, default):
            t, kind = time_at(pts, r["err"])
            at6 = [p for p in pts if p["rtol"] == TABLE_RTOL]
            work = (f"{at6[0]['steps']:.0f}, {at6[0]['rejected']:.0f}, {at6[0]['rhs']:.0f}, "
                    f"{at6[0]['jac']:.0f}" + (" (failed)" if at6[0]["failed"] else "")
                    if at6 and at6[0]["steps"] is not None else "")
            ts = "not reached" if t is None else (f"<= {t:.3g} ms" if kind == "<=" else f"{t:.3g} ms")
            ratio = "" if t is None else (f"<= {t / r['ms']:.2f}" if kind == "<=" else f"{t / r['ms']:.2f}")
            print(f"| {case_name(case)} | {r['err']:.2e} m, {r['ms']:.3g} ms | {m} | {ts} | {ratio} "
                  f"| {work} |")
        print(f"| {case_name(case)} | | {default} itself | {r['ms']:.3g} ms | 1 | "
              f"{r['steps']:.0f}, {r['rejected']:.0f}, {r['rhs']:.0f}, {r['jac']:.0f} |")

    print(f"\nRatio method / {default} at {default}'s error for each of its tolerances "
          "(< 1, in bold: the method is faster there; n.r.: never that accurate; "
          "<= x: already that accurate at its loosest tolerance, at most x; †: our error is "
          "within 10 times the truth gap, so not resolved):\n")
    print("| case | method | " + " | ".join(f"rtol {fmt_tol(t)}" for t in AHEAD_RTOLS) + " |")
    print("|---|---|" + "---|" * len(AHEAD_RTOLS))
    for case in cases:
        mine = line(points, case, default)
        for m, pts in peer_lines(points, case, methods, default):
            cells = []
            for tol in AHEAD_RTOLS:
                ref = [p for p in mine if p["rtol"] == tol]
                if not ref or ref[0]["failed"]:
                    cells.append("ours failed")
                    continue
                t, kind = time_at(pts, ref[0]["err"])
                mark = " †" if ref[0]["err"] < 10 * ref[0]["gap"] else ""
                if t is None:
                    cells.append("n.r." + mark)
                    continue
                q = t / ref[0]["ms"]
                s = f"{q:.2f}"
                if kind == "<=":
                    s = "<= " + s
                cells.append((f"**{s}**" if q < 1 else s) + mark)
            print(f"| {case_name(case)} | {m} | " + " | ".join(cells) + " |")
    cvs = sorted(p["cv"] for p in points if p.get("cv") is not None)
    if cvs:
        print(f"\nCPU times: medians of {max(p['reps'] for p in points)} repetitions; their "
              f"coefficient of variation: median {100 * cvs[len(cvs) // 2]:.1f} %, "
              f"90th percentile {100 * cvs[int(0.9 * (len(cvs) - 1))]:.1f} %")
    fails = [p for p in points if p["failed"]]
    print(f"\nFailed points: {len(fails)} of {len(points)}")
    for p in fails:
        print(f"- {case_name(p['case'])}, {p['method']}, rtol {fmt_tol(p['rtol'])}: {p['label']}")
    gaps = {case_name(c): next(p["gap"] for p in points if p["case"] == c) for c in cases}
    print("\nTruth gap per case (distance between the truth and " + default +
          " at rtol 1e-12 [m]): " + ", ".join(f"{k}: {v:.2g}" for k, v in gaps.items()))


if __name__ == "__main__":
    main()
