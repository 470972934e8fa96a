"""The HTML page of ``slipbench plot`` (python/slipbench/plot.py): one
self-contained index.html with the report's headline and tables (from its
JSON, numbers written with the report's formatters) and every figure of
figures.py embedded as a data: URI, so the page can be mailed or archived
as one file.
"""

from __future__ import annotations

import base64
import html
import os
from typing import Dict, List, Optional, Sequence

import pandas as pd

from slipbench import _core
from slipbench.figures import Drawn
import slipbench
from slipbench.plot_data import grid_keys, num, pct, study_entries


def headline_sentences(path: str) -> List[str]:
    """The report's head (`slipbench report`'s text before its strata: a
    search's or estimate's result, the headline, the outcome counts, the
    envelope), one paragraph per statement: the C++ report's own words, so
    the page and the report never word a result differently. A search's
    file states counts, not shares (the report decides: its "sample")."""
    text = slipbench.report(path)
    paras: List[str] = []
    for line in text.splitlines():
        if not line.strip():
            break  # the strata follow the first blank line
        if line.startswith("  ") and paras:  # a wrapped continuation
            paras[-1] += " " + line.strip()
        else:
            paras.append(line.strip())
    return paras


def _table(header: Sequence[str], rows: Sequence[Sequence[str]], cls: str = "") -> str:
    e = html.escape
    head = "".join(f"<th>{e(h)}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>"
                     for r in rows)
    c = f' class="{cls}"' if cls else ""
    return f"<table{c}><thead><tr>{head}</tr></thead><tbody>\n{body}\n</tbody></table>"


def strata_table(rep: dict) -> str:
    """The report's strata, every column of its JSON; a grid key the study
    compares is one of the key columns (the report adds it). A search's file
    (rep["sample"] false) has counts inside, no share or interval."""
    # The outcome "ok" is the ok column itself.
    by, names = rep.get("by", []), [o for o in rep.get("outcomes", {}) if o != "ok"]
    sample = rep.get("sample", True)
    inside = ["inside (share)", "inside 95% CI"] if sample else ["inside (count)"]
    header = (list(by) + ["runs"] + names + ["ok"] + inside
              + ["br p50 (–)", "br p95 (–)", "br p99 (–)", "br max (–)", "d_ult p95 (m)",
                 "A1 held (share)", "worst runs"])
    rows = []
    for st in rep.get("strata", []):
        ci = st.get("inside_ci") or [None, None]
        br = st.get("bound_ratio", {})
        ins = ([num(st.get("inside_fraction")), f"[{num(ci[0])}, {num(ci[1])}]"] if sample
               else [st.get("inside", "")])
        rows.append([st["key"].get(k, "") for k in by] + [st["runs"]]
                    + [st["outcomes"].get(o, 0) for o in names]
                    + [st["ok"]] + ins
                    + [num(br.get("p50")), num(br.get("p95")), num(br.get("p99")),
                       num(br.get("max")), num(st.get("d_ult_p95")),
                       num(st.get("assumption1_held_fraction")),
                       ", ".join(map(str, st.get("worst", [])))])
    return _table(header, rows, "strata")


def compare_tables(cmp: dict) -> str:
    """The tables of `slipbench report --compare --json`, one block per
    stratum (all runs first)."""
    parts = [f"<p>Compared: {html.escape(', '.join(cmp['compare']))}; settings: "
             f"{html.escape(', '.join(cmp['settings']))}; baseline "
             f"<b>{html.escape(cmp['baseline'])}</b>; {cmp['runs']} runs. Pairs: the same "
             f"replicate and the same values of the other grid keys. b/c: pairs where only the "
             f"baseline / only the setting succeeded (exact McNemar p); d_ult ratio = setting / "
             f"baseline over the pairs where both are ok, median with its order-statistic CI "
             f"(level shown) and the exact sign test.</p>"]
    for st in cmp["strata"]:
        lab = ", ".join(f"{k} = {v}" for k, v in st["key"].items()) or "all runs"
        parts.append(f"<h3>{html.escape(lab)} ({st['runs']} runs)</h3>")
        parts.append(_table(
            ["setting", "runs", "ok (share)", "inside d* (share)", "envelope kept (share)",
             "d_ult p50 (m)", "d_ult p95 (m)", "corner_dev p50 (m)", "u_max p50 (N·m)",
             "sat_fraction mean (–)", "cpu p50 (s)"],
            [[s["setting"], s["runs"], num(s["ok_rate"]), num(s["inside_d_star_rate"]),
              num(s["envelope_kept_rate"]), num(s["d_ult_p50"]), num(s["d_ult_p95"]),
              num(s["corner_dev_p50"]), num(s["u_max_p50"]), num(s["sat_fraction_mean"]),
              num(s["cpu_seconds_p50"])] for s in st["settings"]], "compare-settings"))
        rows = []
        for p in st["paired"]:
            r = p["d_ult_ratio"]
            rows.append([p["setting"], p["pairs"],
                         f"{p['ok']['baseline_only']}/{p['ok']['setting_only']}",
                         num(p["ok"]["mcnemar_p"]),
                         f"{p['inside_d_star']['baseline_only']}/"
                         f"{p['inside_d_star']['setting_only']}",
                         num(p["inside_d_star"]["mcnemar_p"]), r["n"], num(r["median"]),
                         f"[{num(r['ci_lo'])}, {num(r['ci_hi'])}]", num(r["ci_level"]),
                         f"{r['above']}/{r['below']}", num(r["sign_test_p"])])
        parts.append(_table(["setting", "pairs", "ok b/c", "McNemar p", "inside d* b/c",
                             "McNemar p", "ratio n", "d_ult ratio median (–)", "CI", "CI level",
                             "above/below", "sign-test p"], rows, "compare-paired"))
    return "\n".join(parts)


CSS = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1200px;
       color: #222; line-height: 1.4; padding: 0 1em; }
h1 { font-size: 1.5em; } h2 { border-bottom: 1px solid #ccc; margin-top: 1.6em; }
.meta { color: #555; } #figures-status { color: #555; font-size: 0.9em; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.92em; color: #333; max-width: 60em; }
p.skipped { background: #fff7e0; border-left: 4px solid #e0b000; padding: 0.4em 0.8em; }
table { border-collapse: collapse; font-size: 0.8em; margin: 0.6em 0; }
th, td { border: 1px solid #ccc; padding: 2px 6px; text-align: right;
         white-space: nowrap; }
th { background: #f0f0f0; white-space: normal; vertical-align: bottom; }
td:first-child, th:first-child { text-align: left; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
.scroll { overflow-x: auto; max-width: 100%; }  /* a wide table scrolls, not the page */
"""

# Counts the figures that decoded (complete with a nonzero natural width)
# once the page has loaded, and says so in the DOM: a browser test (and a
# reader) can tell a page whose images are broken from one that is fine.
LOAD_SCRIPT = """
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var good = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.body.setAttribute("data-figures-loaded", good + "/" + imgs.length);
  // The page's own width: a table wider than the window must scroll inside
  // its box, never widen the page (tests/python/test_page_tables.py).
  document.body.setAttribute("data-page-width", document.documentElement.scrollWidth);
  document.getElementById("figures-status").textContent =
    good + " of " + imgs.length + " figures loaded";
});
"""


def page(path: str, df: pd.DataFrame, rep: dict, figs: Sequence[Drawn],
         pngs: Dict[str, bytes], cmp: Optional[dict], study_error: str = "") -> str:
    """The self-contained index.html: figures as base64 data: URIs, inline
    CSS and script, no reference to any other file. `study_error`: why the
    stored study text is not a valid study (the page shows it as stored)."""
    e = html.escape
    meta = df.attrs.get("slipbench", {})
    strategy = str(meta.get("strategy", ""))
    study_text = str(meta.get("study", ""))
    name = "" if study_error else dict(study_entries(study_text)).get("study.name", "")
    fname = os.path.basename(path)
    n_img = sum(1 for f in figs if f.name in pngs)
    method = strategy.split()[0] if strategy else "?"
    extent = ("" if rep.get("complete", True) else ", incomplete") + \
        (f", shard {e(str(rep['shard']))}" if rep.get("shard") else "")
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>slipbench: {e(fname)}</title>", f"<style>{CSS}</style></head>",
           f'<body data-figures-loaded="0/{n_img}">',
           f"<h1>{e(fname)}: study {e(name or '(unnamed)')}, strategy {e(method)}</h1>",
           f'<p class="meta">strategy: {e(strategy)}<br>{rep["runs"]} runs '
           f'({rep.get("runs_planned", "?")} planned{extent}); seed '
           f'{e(str(meta.get("seed", "?")))}; written {e(str(meta.get("created", "?")))} by '
           f'slipbench {e(str(meta.get("slipbench_version", "?")))}; results format '
           f'{e(str(meta.get("format_version", "?")))}</p>',
           f'<p id="figures-status">{n_img} figures (the count of those loaded appears here '
           f'once the page has loaded)</p>',
           '<section id="headline"><h2>Headline</h2>']
    out += [f"<p>{e(s)}</p>" for s in headline_sentences(path)]
    outcomes = rep.get("outcomes", {})
    out.append(_table(["outcome", "runs", "share"],
                      [[o, k, pct(k, rep["runs"])] for o, k in outcomes.items()], "outcomes"))
    out.append("</section>")

    out.append('<section id="figures"><h2>Figures</h2>')
    for f in figs:
        if f.name in pngs:
            b64 = base64.b64encode(pngs[f.name]).decode("ascii")
            attrs = "".join(f' data-{k}="{e(str(v))}"' for k, v in f.data.items()
                            if isinstance(v, (int, str)))
            out.append(f'<figure id="fig-{f.name}"{attrs}><img alt="{e(f.title)}" '
                       f'src="data:image/png;base64,{b64}">'
                       f"<figcaption><b>{e(f.name)}.png</b>: {e(f.caption)}</figcaption></figure>")
        else:
            out.append(f'<p class="skipped" id="fig-{f.name}"><b>{e(f.name)}.png</b> not '
                       f'drawn: {e(f.skipped)}</p>')
    out.append("</section>")

    out.append('<section id="strata"><h2>Per stratum</h2>')
    inside = ("inside = share with bound_ratio ≤ 1 (NaN counts as outside) with its 95% "
              "Clopper-Pearson CI" if rep.get("sample", True) else
              "inside = the count with bound_ratio ≤ 1 (NaN counts as outside; no share or "
              "interval: the runs were chosen, not sampled)")
    gk = set() if study_error else set(grid_keys(study_text))
    grid = [k for k in rep.get("by", []) if k in gk]
    out.append(f"<p>Strata by {e(', '.join(rep.get('by', [])))}"
               + (f" (the grid keys {e(', '.join(grid))} among them: the report never pools "
                  f"a grid key's settings)" if grid else "")
               + f". Among ok runs: {inside}; br = bound_ratio quantiles; A1 held = share "
               "with Assumption 1 held; the three worst runs of each stratum.</p>")
    out.append(f'<div class="scroll">{strata_table(rep)}</div></section>')

    if cmp is not None:
        out.append('<section id="compare"><h2>Paired comparison</h2>')
        out.append(f'<div class="scroll">{compare_tables(cmp)}</div>')
        out.append("</section>")

    out.append('<section id="study"><h2>Study</h2>')
    if study_error:
        out.append(f'<p class="skipped" id="study-invalid">The stored study text (below, as '
                   f'stored) is not a valid study: {e(study_error)}. The report and the '
                   f'figures from /runs do without it; left out are the reference paths under '
                   f'the stored trajectories and the study keys that fill in the heat map\'s '
                   f'keys when the report\'s strata vary too little.</p>')
    out.append(f'<pre>{e(study_text)}</pre></section>')
    out.append(f"<script>{LOAD_SCRIPT}</script>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def trajectory_page(path: str, traj, fig: Drawn, pngs: Dict[str, bytes]) -> str:
    """The self-contained index.html of a trajectory file (``slipbench plot
    TRAJ.h5 OUTDIR``): its figure, the run's record (every field, as the
    file stores it) and the study text as run."""
    e = html.escape
    r = traj.record
    fname = os.path.basename(path)
    n_img = 1 if fig.name in pngs else 0
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>slipbench: {e(fname)}</title>", f"<style>{CSS}</style></head>",
           f'<body data-figures-loaded="0/{n_img}">',
           f"<h1>{e(fname)}: run {e(str(r.get('index')))}, outcome {e(str(r.get('outcome')))}"
           f"</h1>",
           f'<p class="meta">a trajectory file ({len(traj)} grid points)</p>',
           f'<p id="figures-status">{n_img} figures (the count of those loaded appears here '
           f'once the page has loaded)</p>', '<section id="figures"><h2>Figure</h2>']
    if fig.name in pngs:
        b64 = base64.b64encode(pngs[fig.name]).decode("ascii")
        out.append(f'<figure id="fig-{fig.name}"><img alt="{e(fig.title)}" '
                   f'src="data:image/png;base64,{b64}">'
                   f"<figcaption><b>{e(fig.name)}.png</b>: {e(fig.caption)}</figcaption></figure>")
    else:
        out.append(f'<p class="skipped" id="fig-{fig.name}"><b>{e(fig.name)}.png</b> not '
                   f'drawn: {e(fig.skipped)}</p>')
    out.append("</section>")
    # Full precision (the shortest text that reads back as the same double).
    rows = [[k, _core.format_shortest(v) if isinstance(v, float) else num(v)
             if isinstance(v, int) else v] for k, v in r.items()]
    out.append('<section id="record"><h2>The run\'s record</h2>')
    out.append(f'<div class="scroll">{_table(["field", "value"], rows, "record")}</div>'
               f"</section>")
    out.append(f'<section id="study"><h2>Study</h2><pre>{e(str(traj.study))}</pre></section>')
    out.append(f"<script>{LOAD_SCRIPT}</script>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"
