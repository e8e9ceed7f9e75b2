"""``index.html``: the whole report on one self-contained page (opens from disk, no network).

Sections: the tables (Table II per problem, bold marks and the significance note as in
table.md; the per-term tables), the suite-level comparison when there is one (:mod:`analysis.suite_table`), every figure inline (PNG as a base64 data URI) with its caption,
the skipped and failed figures, every run with its status (complete, failed, incomplete,
missing records: the ones left out of the statistics first) and the environment (versions and
git commits recorded by the runs, the machine and library versions that wrote the report).

Written by hand (string templates, ``html.escape``): what it needs is a few tables and images on
one page, which no templating dependency would make shorter; pandas' ``to_html`` cannot carry
the table's per-cell bold marks.
"""
from __future__ import annotations

import base64
import json
import os
import platform
import re
from collections import Counter
from datetime import datetime, timezone
from html import escape
from importlib import metadata
from pathlib import Path

import pandas as pd

from analysis import load, metrics, style, suite_table, table

INDEX = "index.html"
REPORT_PACKAGES = ("surge-bench", "numpy", "pandas", "scipy", "matplotlib", "seaborn", "duckdb")

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,sans-serif;margin:2em auto;max-width:1200px;
padding:0 1em;color:#222;background:#fff;line-height:1.45}
h1{font-size:1.6em;border-bottom:2px solid #0072B2;padding-bottom:.2em}
h2{font-size:1.3em;margin-top:2em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:1em 0;font-size:.9em}
caption{text-align:left;font-weight:600;padding:.3em 0}
th,td{border:1px solid #ccc;padding:.25em .6em;text-align:center}
th{background:#eef3f8}td:first-child{text-align:left}
tr.status-complete td.status{color:#1a7f37}
tr.status-failed td.status,tr.status-unreadable td.status{color:#c62828;font-weight:600}
tr.status-running td.status,tr.status-unknown td.status,tr.status-no_records td.status{color:#b26a00;font-weight:600}
figure{margin:1.5em 0;border:1px solid #ddd;padding:.6em;background:#fafafa}
figure img{max-width:100%;height:auto;display:block;margin:0 auto}
figcaption{font-size:.9em;margin-top:.4em}
code{background:#f2f2f2;padding:0 .2em;border-radius:3px}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:.5em .8em}
.small{font-size:.85em;color:#555}
.scroll{overflow-x:auto}
table.runs td.path,table.runs td.error{text-align:left;word-break:break-all;font-size:.85em}
"""


def _inline(text: str) -> str:
    """Markdown-ish caption text -> HTML: escape, then `code` and **bold**."""
    out = escape(text)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)


def _figure(fig: style.Written) -> str:
    png = next((p for p in fig.paths if p.suffix == ".png"), None)
    if png is None or not png.is_file():
        return f"<p>{escape(fig.stem)}: no PNG written</p>"
    data = base64.b64encode(png.read_bytes()).decode("ascii")
    pdf = next((p.name for p in fig.paths if p.suffix == ".pdf"), None)
    link = f' <a href="{escape(pdf)}">PDF</a>' if pdf else ""
    return (f'<figure id="fig-{escape(fig.stem)}"><img alt="{escape(fig.stem)}" src="data:image/png;base64,{data}">'
            f"<figcaption><strong>{escape(fig.stem)}</strong>: {_inline(fig.caption)}{link}</figcaption></figure>")


def _runs_table(runs: pd.DataFrame) -> str:
    cols = ["status", "label", "problem", "seed", "generations_done", "generations_planned", "git_commit", "error",
            "path"]
    head = "".join(f"<th>{escape(c)}</th>" for c in cols)
    rows = []
    for _, r in runs.iterrows():
        vals = []
        for c in cols:
            v = r.get(c)
            if c == "seed" and v == v and v is not None:
                v = int(v)
            if c == "git_commit" and isinstance(v, str):
                v = v[:12] + ("-dirty" if v.endswith("-dirty") else "")  # the full hash: Environment
            vals.append("" if v is None or (isinstance(v, float) and v != v) else str(v))
        status = style.safe_name(vals[0]).replace("-", "_")
        tds = "".join(f'<td class="{escape(c)}">{escape(v)}</td>' for c, v in zip(cols, vals))
        rows.append(f'<tr class="status-{status}">{tds}</tr>')
    return (f'<div class="scroll"><table class="runs"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}'
            "</tbody></table></div>")


def _run_environments(runs: pd.DataFrame) -> list[tuple[str, int]]:
    """(versions text, number of runs) over the runs' summary.json ``versions``."""
    counts: Counter = Counter()
    for path in runs["path"]:
        try:
            summary = json.loads((Path(path) / load.SUMMARY).read_text())
        except (OSError, ValueError):
            continue
        versions = summary.get("versions") if isinstance(summary, dict) else None  # a corrupt summary: none
        if not isinstance(versions, dict):
            continue
        counts[", ".join(f"{k} {v}" for k, v in sorted(versions.items()) if v)] += 1
    return counts.most_common()


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def _environment(runs: pd.DataFrame) -> str:
    commits = Counter(str(c) for c in runs["git_commit"] if isinstance(c, str) and c) if not runs.empty else Counter()
    lines = ["<h3>Runs</h3><ul>"]
    lines += [f"<li>git commit <code>{escape(c)}</code>: {n} run{'s' if n > 1 else ''}</li>" for c, n in
              commits.most_common()] or ["<li>no git commit recorded</li>"]
    lines += [f"<li>{escape(v) or 'no versions recorded'}: {n} run{'s' if n > 1 else ''}</li>"
              for v, n in (_run_environments(runs) if not runs.empty else [])]
    lines.append("</ul><h3>This report</h3><ul>")
    lines.append(f"<li>written {escape(datetime.now(timezone.utc).isoformat(timespec='seconds'))} on "
                 f"<code>{escape(platform.node())}</code>: {escape(platform.platform())}, "
                 f"{escape(platform.machine())}, {os.cpu_count()} CPUs, Python {escape(platform.python_version())}</li>")
    lines.append("<li>" + ", ".join(f"{escape(p)} {escape(_version(p))}" for p in REPORT_PACKAGES) + "</li></ul>")
    return "\n".join(lines)


def render(report, problems, runs_used: pd.DataFrame, significance: str, where: str | None = None) -> str:
    """The page for a :class:`analysis.report.Report` (``problems``: report.problems_in_order)."""
    records = report.records
    runs, left = records.runs, records.not_selected()
    has_suite = getattr(report, "suite", None) is not None
    body = ["<h1>surge-bench report</h1>",
            f'<p class="small">{len(runs)} run folders, {len(runs) - len(left)} used in the statistics '
            f"(status in {escape(', '.join(records.statuses))}), {len(left)} left out; "
            f"{len(records.landscapes)} landscape records; {len(report.figures)} figures."
            + (f" Selection: <code>{escape(where)}</code>." if where else "") + "</p>",
            '<nav><a href="#tables">Tables</a> · ' + ('<a href="#suite">Suite</a> · ' if has_suite else '')
            + '<a href="#figures">Figures</a> · <a href="#runs">Runs</a> · <a href="#environment">Environment</a></nav>',
            '<h2 id="tables">Tables (paper Table II layout)</h2>']
    if significance:
        body.append(f'<p class="note">{_inline(significance)}</p>')
    if report.summary.empty:
        body.append("<p>No complete runs.</p>")
    for problem, objective, variant in problems if not report.summary.empty else []:
        part = style.select_problem(report.summary, problem)
        if part.empty:
            continue
        row = style.select_problem(runs_used, problem)
        params = tuple(row.iloc[0]["params"]) if not row.empty else ()
        body.append(f'<div class="scroll">{table.to_html(part, objective, params, variant, report.baseline)}</div>')
        terms = style.select_problem(report.terms, problem) if not report.terms.empty else report.terms
        columns = metrics.term_columns(records.population, row["run_id"]) if not terms.empty else []
        if columns:
            body.append(table.terms_to_html(terms, columns, objective, variant))
        at = report.at_generations_of(problem)
        if at is not None:
            body.append(f'<div class="scroll">{table.at_generations_to_html(at, objective, variant, report.baseline)}</div>')
    if has_suite:
        body.append(suite_table.html_section(report.suite))
    body.append('<h2 id="figures">Figures</h2>')
    body += [_figure(fig) for fig in report.figures] or ["<p>No figures.</p>"]
    if report.skipped or report.failed:
        body.append("<h3>Figures not drawn</h3><ul>")
        body += [f"<li>skipped {escape(n)}: {escape(w)}</li>" for n, w in report.skipped]
        body += [f"<li><strong>failed</strong> {escape(n)}: {escape(e)}</li>" for n, e in report.failed]
        body.append("</ul>")
    body.append('<h2 id="runs">Runs</h2>')
    if len(left):
        body.append("<h3>Left out of the statistics (incomplete, failed, missing records)</h3>")
        body.append(_runs_table(left))
    body.append("<h3>All runs</h3>")
    body.append(_runs_table(runs) if not runs.empty else "<p>No run folders found.</p>")
    body.append('<h2 id="environment">Environment</h2>')
    body.append(_environment(runs))
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>surge-bench report</title><style>{CSS}</style></head><body>\n"
            + "\n".join(body) + "\n</body></html>\n")


def write(report, problems, runs_used: pd.DataFrame, significance: str, where: str | None = None) -> Path:
    """Render the report page and write it as ``index.html`` in the report folder; returns its path."""
    path = Path(report.out_dir) / INDEX
    path.write_text(render(report, problems, runs_used, significance, where), encoding="utf-8")
    return path
