#!/usr/bin/python3
"""How well can a study scale on K threads, given its run costs?

Reads /runs/cpu_seconds of a results file (computed with any thread count)
and replays the runner's dispatch: each free worker takes the next run in
index order (src/run/engine.cpp). It prints the speedup that dispatch
allows on K workers, the speedup of longest-first dispatch (LPT, the
classic list-scheduling heuristic, if costs were known in advance), and
the bound max(sum/K, longest run). If the index-order figure is close to
the bound, a slower wall time than sum/K comes from serial work (file
assembly, report, worst trajectories), not from a tail of long runs.

    scripts/schedule_bound.py RESULTS.h5 [K]
"""
import heapq
import sys

import h5py
import numpy as np


def makespan(cost, order, k):
    free = [0.0] * k
    for i in order:
        heapq.heappush(free, heapq.heappop(free) + cost[i])
    return max(free)


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    k = int(sys.argv[2]) if len(sys.argv) == 3 else 2
    with h5py.File(sys.argv[1], "r") as f:
        cost = f["runs"]["cpu_seconds"].astype(float)
    total = cost.sum()
    if total <= 0:
        sys.exit(f"{sys.argv[1]}: no CPU time recorded")
    in_order = total / makespan(cost, range(len(cost)), k)
    lpt = total / makespan(cost, np.argsort(-cost, kind="stable"), k)
    bound = total / max(total / k, cost.max())
    top = np.sort(cost)[-max(1, len(cost) // 20):].sum() / total
    print(f"{sys.argv[1]}: {len(cost)} runs, {total:.2f} s CPU, longest {cost.max():.3f} s "
          f"({100 * cost.max() / total:.1f} %), costliest 5 % of runs {100 * top:.0f} % of CPU")
    print(f"speedup on {k} workers: index order {in_order:.3f}, longest first {lpt:.3f}, "
          f"bound {bound:.3f}")


if __name__ == "__main__":
    main()
