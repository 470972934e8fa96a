#!/usr/bin/env python3
"""The library's folders form layers (issue 23, "Foundations at the bottom"):
a folder of src/ or include/slipbench/ includes only folders below it in
LAYERS, so there is no cycle between folders (study never includes io, sim
never study's callers). cli/ and python/ are the front ends, above all.

Usage: layering_test.py SOURCE_DIR. Exit 1 with each offending #include.
"""
import os
import re
import sys

# Lowest first. util: errors, the safe file reader, the integration
# defaults, text helpers. stats: pure statistics.
LAYERS = ["util", "stats", "model", "study", "sim", "io", "search", "report", "run"]
FRONT_ENDS = {"cli", "python"}
INCLUDE = re.compile(r'\s*#\s*include\s+"(?:slipbench/)?([a-z_]+)/')


def folder_includes(root):
    """Yields (folder, included folder, file, line number), and
    (folder, None, directory, 0) for each directory walked."""
    for base in ("src", os.path.join("include", "slipbench")):
        top = os.path.join(root, base)
        for d, _, files in os.walk(top):
            rel = os.path.relpath(d, top).split(os.sep)[0]
            if rel == "." or rel in FRONT_ENDS:
                continue
            yield rel, None, d, 0
            for f in sorted(files):
                if not f.endswith((".cpp", ".hpp", ".in")):
                    continue
                path = os.path.join(d, f)
                with open(path, encoding="utf-8") as fh:
                    for n, line in enumerate(fh, 1):
                        m = INCLUDE.match(line)
                        if m and m.group(1) != rel:
                            yield rel, m.group(1), os.path.relpath(path, root), n


def main():
    root = sys.argv[1]
    bad = []
    seen = set()
    for folder, dep, path, n in folder_includes(root):
        seen.add(folder)
        if dep is None:
            continue
        if folder not in LAYERS:
            bad.append(f"{path}:{n}: folder '{folder}' is not in LAYERS")
        elif dep not in LAYERS:
            bad.append(f"{path}:{n}: includes '{dep}/', not a layer")
        elif LAYERS.index(dep) >= LAYERS.index(folder):
            bad.append(f"{path}:{n}: '{folder}' includes '{dep}/', which is not below it")
    if not seen:
        bad.append(f"{root}: no sources found")
    for b in bad:
        print(b)
    print(f"layering: {len(bad)} problem(s) in {len(seen)} folders")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
