#!/usr/bin/python3
"""Writes examples/robustness.ipynb (its cells are kept here, as text a
review can read; the notebook is this script's output, without outputs).

usage: scripts/make_notebook.py [OUT]   (default examples/robustness.ipynb)

tests/notebook_test.py executes the notebook headless (nbclient, Debian's
ipykernel) in `make test`; `git diff` after running this script shows
whether the committed notebook is current (the test checks it too)."""
import os
import sys

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

CELLS = [
    ("md", """# slipbench from a notebook: three research tasks

A paired law comparison, a worst case with its trajectory against Lemma 1's bounds, and the
probability of a rare event, without plotting code of your own. Start Jupyter from the
repository root with the module on the path (`make python` builds it):

    PYTHONPATH=build/python jupyter notebook examples/robustness.ipynb

The results files go to `notebook_out/` beside the notebook (`SLIPBENCH_WORK` moves it)."""),
    ("code", """import os
import pathlib
import sys

# The repository root (SLIPBENCH_ROOT, else the notebook's parent directory)
# and the module built there, if it is not on the path yet.
ROOT = pathlib.Path(os.environ.get("SLIPBENCH_ROOT", "..")).resolve()
if str(ROOT / "build" / "python") not in sys.path:
    sys.path.insert(0, str(ROOT / "build" / "python"))
WORK = pathlib.Path(os.environ.get("SLIPBENCH_WORK", "notebook_out")).resolve()
WORK.mkdir(exist_ok=True)

import slipbench
from slipbench import figures, plot

print("slipbench", slipbench.__version__, "from", pathlib.Path(slipbench.__file__).parent)"""),
    ("md", """## 1. A paired comparison of three control laws

`studies/laws.ini` runs the paper's law, Samson's and Kanayama's on the same scenarios (a grid of
`controller.law` × `controller.xi`, common random numbers). Ten replicates per grid point here;
`progress="bar"` draws a bar that updates in this cell."""),
    ("code", """laws_h5, summary = slipbench.run(ROOT / "studies" / "laws.ini", out=WORK / "laws.h5",
                                 force=True, progress="bar", study__runs=10)
print(summary["computed"], "runs computed,", summary["failed"], "not ok")
print(slipbench.report(laws_h5))"""),
    ("md", """The results file is an HDF5 dataset; `read_runs` gives it as a DataFrame (categorical
`controller.law`, `outcome`, `path_smoothness`, ...). Per law: the share of runs that ended ok and
the median ultimate lateral error `d_ult` (m)."""),
    ("code", """df = slipbench.read_runs(laws_h5)
df.groupby("controller.law", observed=True).agg(
    runs=("index", "size"),
    ok=("outcome", lambda o: (o == "ok").mean()),
    d_ult_median_m=("d_ult", "median"),
)"""),
    ("md", """The paired test the report makes (`slipbench report --compare controller.law`): each
setting against the baseline on the same scenarios, and its figure, ratio by ratio."""),
    ("code", """cmp = slipbench.compare_json(laws_h5, "controller.law")
for p in cmp["strata"][0]["paired"]:
    r = p["d_ult_ratio"]
    print(f"{p['setting']} vs {cmp['baseline']}: {p['pairs']} pairs, median d_ult ratio "
          f"{r['median']:.3g} [{r['ci_lo']:.3g}, {r['ci_hi']:.3g}], sign-test p {r['sign_test_p']:.2g}")
figures.compare_scatter(df, ["controller.law"], df.attrs["slipbench"]["study"], cmp)"""),
    ("md", """## 2. The worst case: a search, its best run replayed, and its trajectory

`falsify` searches the study's distributions (CMA-ES) for the largest `envelope_ratio`. Its file
is no sample: the report says what it found and counts its runs, without shares."""),
    ("code", """f_h5, found = slipbench.falsify(ROOT / "studies" / "falsify_example.ini", out=WORK / "f.h5",
                                budget=40, force=True, progress="bar")
print(found["text"])
worst = found["falsify"]["run"]
print("worst run:", worst, "stored, worst first:", slipbench.read_runs(f_h5).attrs["slipbench"]["trajectories"])"""),
    ("code", """traj = slipbench.replay(f_h5, worst, WORK / f"run_{worst}.h5", force=True)
print("reproduced bit for bit:", traj.replay["identical"], "| outcome", traj.record["outcome"],
      "| envelope_ratio", traj.record["envelope_ratio"])
assert traj.replay["identical"]"""),
    ("md", """Its trajectory against the theory: d(t) with ±d* and the tube, V(t) under Lemma 1's
envelope, ‖e‖ against r*, the speeds and their commands, the torques with the commands' saturation
shaded, the lateral slip σ1 against ξ, and the path."""),
    ("code", """plot.trajectory_figure(traj)"""),
    ("md", """## 3. A probability

How likely is `envelope_ratio > 0.85` under the study's distributions? Subset simulation
(`estimate`) gives p̂ with its coefficient of variation, or a bound when the event is out of
reach."""),
    ("code", """e_h5, est = slipbench.estimate(ROOT / "studies" / "estimate_example.ini", "envelope_ratio > 0.85",
                               out=WORK / "e.h5", per_level=200, force=True, progress="bar")
e = est["estimate"]
print(est["text"])
print("p =", e["p"], "CoV =", e["cov"], "simulations:", e["simulations"])"""),
    ("md", """The same three tasks from the command line: README "Quick start" and "Search and
estimation"; `slipbench plot FILE OUTDIR` makes every figure of a results file and one HTML page."""),
]


def build():
    nb = new_notebook()
    nb.metadata["kernelspec"] = {"display_name": "Python 3", "language": "python",
                                 "name": "python3"}
    nb.metadata["language_info"] = {"name": "python"}
    for kind, src in CELLS:
        nb.cells.append(new_markdown_cell(src) if kind == "md" else new_code_cell(src))
    for i, c in enumerate(nb.cells):  # stable ids: the file does not change run to run
        c["id"] = f"cell-{i:02d}"
    return nb


if __name__ == "__main__":
    here = os.path.dirname(os.path.abspath(__file__))
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(here, "..", "examples",
                                                             "robustness.ipynb")
    nbformat.write(build(), out)
    print(f"wrote {out}")
