#!/usr/bin/python3
"""Issue 15: docs/INTERFACE.md and docs/MODEL.md stay current with the code.

usage: docs_test.py SOURCE_DIR BINARY_DIR   (PYTHONPATH=BINARY_DIR/python)

The tables of docs/INTERFACE.md are compared with the code's own lists, in
both directions (a row the code does not have is stale):

* the study keys (slipbench._core.study_keys(), i.e. study_keys() of
  include/slipbench/study/scenario.hpp): the table after the marker
  `<!-- docs_test: study keys -->` must have one row per key with the same
  type, default (`unset` for an empty one) and allowed text;
* the /runs fields (_core.field_kinds(), RowSchema::standard()): the table
  after `<!-- docs_test: runs fields -->`, one row per field with its kind;
* the trajectory columns (_core.trajectory_columns()): the table after
  `<!-- docs_test: trajectory columns -->`, in the same order;
* every command that `slipbench --help` lists has a section, a heading
  naming `slipbench <command>`;
* every outcome (_core.outcome_names()) is a row of docs/MODEL.md's outcome
  table (the table after `<!-- docs_test: outcomes -->`).

A table is the run of lines starting with `|` after its marker; its first
column is the name in backticks; cells are split at unescaped `|` (a `\\|`
inside a cell is a literal bar). On failure every missing, stale or
different item is printed, and the exit status is 1.
"""
import os
import re
import subprocess
import sys

SRC, BIN = (os.path.abspath(a) for a in sys.argv[1:3])
sys.path.insert(0, os.path.join(BIN, "python"))
from slipbench import _core  # noqa: E402

problems = []


def problem(msg):
    problems.append(msg)


def read(rel):
    with open(os.path.join(SRC, rel), encoding="utf-8") as f:
        return f.read()


def cells(line):
    """The cells of a Markdown table row, `\\|` unescaped, code ticks kept."""
    parts = re.split(r"(?<!\\)\|", line.strip())
    return [p.strip().replace("\\|", "|") for p in parts[1:-1]]


def untick(text):
    text = text.strip()
    return text[1:-1] if len(text) >= 2 and text[0] == "`" and text[-1] == "`" else text


def table(doc, text, marker):
    """Rows (lists of cells) of the table after `<!-- docs_test: marker -->`,
    without its header and separator; a dict name -> cells and the order."""
    lines = text.split("\n")
    tag = f"<!-- docs_test: {marker} -->"
    at = [i for i, ln in enumerate(lines) if ln.strip() == tag]
    if len(at) != 1:
        problem(f"{doc}: expected one marker '{tag}', found {len(at)}")
        return {}, []
    i = at[0] + 1
    while i < len(lines) and not lines[i].strip():
        i += 1
    rows = []
    while i < len(lines) and lines[i].lstrip().startswith("|"):
        rows.append(cells(lines[i]))
        i += 1
    rows = rows[2:]  # header, separator
    if not rows:
        problem(f"{doc}: no table after '{tag}'")
    byname, order = {}, []
    for r in rows:
        name = untick(r[0]) if r else ""
        if name in byname:
            problem(f"{doc} ({marker}): '{name}' has two rows")
        byname[name] = r
        order.append(name)
    return byname, order


def check_rows(doc, marker, rows, expected, describe):
    """expected: name -> list of (column index, wanted text, what)."""
    for name, cols in expected.items():
        row = rows.get(name)
        if row is None:
            problem(f"{doc} ({marker}): missing row for {describe} '{name}'")
            continue
        for col, want, what in cols:
            have = untick(row[col]) if col < len(row) else "<no cell>"
            if have != want:
                problem(f"{doc} ({marker}): '{name}': {what} is '{have}', the code says '{want}'")
    for name in rows:
        if name not in expected:
            problem(f"{doc} ({marker}): row '{name}' is not a {describe} of the code (stale)")


interface = read("docs/INTERFACE.md")
model = read("docs/MODEL.md")
checked = {}

# Study keys: | key | type | default | allowed | notes |
keys = _core.study_keys()
rows, _ = table("docs/INTERFACE.md", interface, "study keys")
check_rows("docs/INTERFACE.md", "study keys", rows,
           {k["name"]: [(1, k["type"], "type"),
                        (2, k["default"] if k["default"] else "unset", "default"),
                        (3, k["allowed"], "allowed")] for k in keys},
           "study key")
checked["study keys"] = len(keys)

# Units (slipbench/units.py, the plot's axes): a key's is the first word of
# its notes when a unit ("kg, mass"; a symbol such as "εD, ..." is none), a
# column's the unit column; both directions.
from slipbench import units  # noqa: E402

UNIT = re.compile(r"^(kg|kg·m²|m|N|1/N|m/s|1/m|1/m²|1/s|rad|rad/s|Hz|s)(,| of )")
doc_units = {}
for name, r in rows.items():
    m = UNIT.match(r[4]) if len(r) > 4 else None
    if m:
        doc_units[name] = m.group(1)
for name in sorted(set(doc_units) | set(units.KEYS)):
    if doc_units.get(name, "") != units.KEYS.get(name, ""):
        problem(f"docs/INTERFACE.md (study keys): '{name}': unit '{doc_units.get(name, '')}', "
                f"slipbench/units.py says '{units.KEYS.get(name, '')}'")
checked["key units"] = len(doc_units)

# /runs fields: | field | kind | meaning |
kinds = _core.field_kinds()
rows, _ = table("docs/INTERFACE.md", interface, "runs fields")
check_rows("docs/INTERFACE.md", "runs fields", rows,
           {name: [(1, kind, "kind")] for name, kind in kinds.items()}, "/runs field")
checked["/runs fields"] = len(kinds)

# Trajectory columns: | column | unit | meaning |, in the code's order.
columns = list(_core.trajectory_columns())
rows, order = table("docs/INTERFACE.md", interface, "trajectory columns")
check_rows("docs/INTERFACE.md", "trajectory columns", rows, {c: [] for c in columns},
           "trajectory column")
if set(order) == set(columns) and order != columns:
    problem(f"docs/INTERFACE.md (trajectory columns): order {order}, the files' order {columns}")
checked["trajectory columns"] = len(columns)
for c in columns:
    have = untick(rows[c][1]) if c in rows and len(rows[c]) > 1 else ""
    if have != units.COLUMNS.get(c, ""):
        problem(f"docs/INTERFACE.md (trajectory columns): '{c}': unit '{have}', "
                f"slipbench/units.py says '{units.COLUMNS.get(c, '')}'")
if set(units.COLUMNS) != set(columns):
    problem(f"slipbench/units.py: COLUMNS {sorted(units.COLUMNS)} are not the trajectory "
            f"columns {sorted(columns)}")
for f in units.METRICS:
    if f not in kinds:
        problem(f"slipbench/units.py: METRICS names '{f}', not a /runs field")

# Commands: those `slipbench --help` lists, each with a section.
exe = os.path.join(BIN, "slipbench")
help_text = subprocess.run([exe, "--help"], capture_output=True, text=True, check=True).stdout
# The block from "commands:" to the next blank line; a command starts a line
# with two spaces (its description lines with six).
block = help_text.split("commands:\n", 1)[1].split("\n\n", 1)[0] if "commands:" in help_text else ""
commands = re.findall(r"^  ([a-z]+)\b", block, re.M)
if not commands:
    problem(f"{exe} --help lists no commands (expected a 'commands:' block)")
headings = [ln for ln in interface.split("\n") if ln.startswith("#")]
for c in commands:
    if not any(re.search(rf"`slipbench {c}`", h) for h in headings):
        problem(f"docs/INTERFACE.md: no section (heading with `slipbench {c}`) for the command "
                f"'{c}' of slipbench --help")
checked["commands"] = len(commands)

# Outcomes: each a row of docs/MODEL.md's outcome table.
outcomes = list(_core.outcome_names())
rows, _ = table("docs/MODEL.md", model, "outcomes")
check_rows("docs/MODEL.md", "outcomes", rows, {o: [] for o in outcomes}, "outcome")
checked["outcomes"] = len(outcomes)

if problems:
    print(f"docs_test: {len(problems)} problem(s); docs/INTERFACE.md and docs/MODEL.md must "
          f"follow the code:")
    for p in problems:
        print("  " + p)
    sys.exit(1)
print("docs_test: docs current: " + ", ".join(f"{n} {what}" for what, n in checked.items()))
