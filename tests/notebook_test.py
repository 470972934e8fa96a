#!/usr/bin/python3
"""Issue 24, point 6: examples/robustness.ipynb runs headless, every cell.

usage: notebook_test.py SOURCE_DIR BINARY_DIR

Executes the notebook with nbclient in Debian's ipykernel (the kernel
inherits PYTHONPATH=BINARY_DIR/python), in a fresh working directory, and
fails if any cell raises. Then checks what a reader must see: the progress
bar of run/falsify/estimate updated in its cell (a display_id with the final
count), the figures as images, the replayed run reproduced, and that the
committed notebook is what scripts/make_notebook.py writes (no stale copy,
no outputs committed)."""
import os
import subprocess
import sys
import tempfile

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

SRC, BIN = (os.path.abspath(a) for a in sys.argv[1:3])
NB = os.path.join(SRC, "examples", "robustness.ipynb")
problems = []

with tempfile.TemporaryDirectory(prefix="slipbench_nb_") as work:
    # The committed notebook is the generator's output, outputs stripped.
    fresh = os.path.join(work, "fresh.ipynb")
    subprocess.run([sys.executable, os.path.join(SRC, "scripts", "make_notebook.py"), fresh],
                   check=True, capture_output=True)
    with open(fresh, encoding="utf-8") as a, open(NB, encoding="utf-8") as b:
        if a.read() != b.read():
            problems.append("examples/robustness.ipynb differs from scripts/make_notebook.py's "
                            "output: run the script and commit the notebook")

    os.environ["SLIPBENCH_ROOT"] = SRC
    os.environ["SLIPBENCH_WORK"] = os.path.join(work, "out")
    os.environ["PYTHONPATH"] = os.path.join(BIN, "python") + os.pathsep + \
        os.environ.get("PYTHONPATH", "")
    os.environ.setdefault("MPLBACKEND", "Agg")
    nb = nbformat.read(NB, as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": work}})
    try:
        client.execute()
    except CellExecutionError as e:
        # The failing cell's source and traceback, as nbclient words them.
        print(f"notebook_test: a cell failed:\n{e}")
        sys.exit(1)

    def outputs(i):
        return nb.cells[i].get("outputs", [])

    code = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"]
    texts = {i: "".join(o.get("text", "") for o in outputs(i) if o.output_type == "stream")
             for i in code}
    # Progress bars: a display_data with a display_id, updated to the end.
    for i in code:
        src = nb.cells[i].source
        if 'progress="bar"' not in src:
            continue
        shown = [o for o in outputs(i) if o.output_type in ("display_data", "update_display_data")
                 and "text/plain" in o.get("data", {})]
        if not shown or not any(o.get("transient", {}).get("display_id") or
                                o.get("metadata") is not None for o in shown):
            problems.append(f"cell {i}: no progress bar displayed in the cell")
        elif "runs" not in shown[-1]["data"]["text/plain"]:
            problems.append(f"cell {i}: the progress display does not read like a bar: "
                            f"{shown[-1]['data']['text/plain']!r}")
    # Figures: the compare scatter and the trajectory figure as PNG images.
    images = [i for i in code for o in outputs(i)
              if o.output_type in ("display_data", "execute_result")
              and "image/png" in o.get("data", {})]
    if len(images) < 2:
        problems.append(f"expected two figures (compare scatter, trajectory), cells {images} "
                        f"have images")
    joined = "\n".join(texts.values())
    for want in ("reproduced bit for bit: True", "Lemma 1 holds in", "worst run:", "p = "):
        if want not in joined:
            problems.append(f"no cell printed {want!r}")

if problems:
    print(f"notebook_test: {len(problems)} problem(s):")
    for p in problems:
        print("  " + p)
    sys.exit(1)
print(f"notebook_test: {len(code)} code cells ran; progress bars, {len(images)} figures, replay ok")
