"""The paper's Table II (Method | BSF ↓ | L̄ − L* ↓ | Time/Iter ↓) plus seeds, CI, p-value, evaluations,
and the per-term cost breakdown of the best designs.

One table per problem (objective plus the ``objective.*`` keys that differ, see
:mod:`analysis.load`). The best value of every "lower is better" column is bold (ties at the
printed precision are all bold). Input: the frame of :func:`analysis.metrics.summarise`
(:func:`analysis.metrics.term_summary` for :func:`terms_to_markdown` / :func:`terms_to_latex`).

Numbers: :func:`fmt_num` everywhere (markdown and LaTeX print the same strings): 4 significant
digits, fixed notation for 1e-3 ≤ |x| < 1e5 and scientific otherwise (``1.530e-04``), so tiny
BSFs never print as 0.000000; p-values use :func:`fmt_p`, counts are integers.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from analysis import style

DASH = "—"

# (key, markdown header, LaTeX header, lower is better)
COLUMNS = (
    ("method", "Method", "Method", False),
    ("bsf", "BSF ↓", r"BSF $\downarrow$", True),
    ("gap", "L̄ − L* ↓", r"$\bar{\mathcal{L}} - \mathcal{L}^*$ $\downarrow$", True),
    ("time", "Time/Iter [s] ↓", r"Time\,/\,Iter. [s] $\downarrow$", True),
    ("time_grad", "t_grad [s] ↓", r"$t_\mathrm{grad}$ [s] $\downarrow$", True),
    ("time_eval", "t_eval [s] ↓", r"$t_\mathrm{eval}$ [s] $\downarrow$", True),
    ("seeds", "Seeds", "Seeds", False),
    ("ci", "BSF 95 % CI", r"BSF 95\,\% CI", False),
    ("p", "p vs {baseline}", r"$p$ vs {baseline}", False),  # {baseline}: the rank test's baseline label
    ("evals", "Evaluations ↓", r"Evals. $\downarrow$", True),
)


def _finite(x) -> bool:
    return x is not None and isinstance(x, (int, float, np.floating, np.integer)) and math.isfinite(x)


SIG_DIGITS = 4
SCI_BELOW, SCI_FROM = 1e-3, 1e5  # scientific notation for |x| < 1e-3 or |x| ≥ 1e5


def fmt_num(x, digits: int = SIG_DIGITS) -> str:
    """``digits`` significant digits: 1.002, 26.90, 1234, 0.01234; 1.530e-04 and 1.235e+05 outside
    [1e-3, 1e5); "0" for zero, "—" for missing or non-finite."""
    if not _finite(x):
        return DASH
    if x == 0:
        return "0"
    x = float(x)
    text = f"{x:.{digits - 1}e}"
    if abs(float(text)) < SCI_BELOW or abs(float(text)) >= SCI_FROM:  # decide on the rounded value
        return text
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(float(text)))))
    return f"{x:.{decimals}f}"


def fmt_sig(x, digits: int = SIG_DIGITS) -> str:
    """Kept for callers of the old name: the same as :func:`fmt_num`."""
    return fmt_num(x, digits)


def fmt_p(p) -> str:
    if not _finite(p):
        return DASH
    return "<0.001" if p < 0.001 else f"{p:.2g}"


def cells(summary: pd.DataFrame) -> tuple[list[dict], list[dict]]:
    """(display strings, sort values) per row, rows in method order."""
    rows = sorted(summary.to_dict("records"), key=lambda r: style.sort_key(r["method"], r["variant"]))
    text, value = [], []
    for r in rows:
        bsf = fmt_num(r["bsf_mean"])
        if _finite(r["bsf_std"]):
            bsf += f" ± {fmt_num(r['bsf_std'])}"
        text.append(dict(
            method=r["label"],
            bsf=bsf,
            gap=fmt_num(r["gap_mean"]),
            time=fmt_num(r["time_s"]),
            time_grad=fmt_num(r["time_grad_s"]),
            time_eval=fmt_num(r["time_eval_s"]),
            seeds=str(int(r["seeds"])),
            ci=(f"[{fmt_num(r['bsf_ci_lo'])}, {fmt_num(r['bsf_ci_hi'])}]"
                if _finite(r["bsf_ci_lo"]) else DASH),
            p=fmt_p(r["p_value"]),
            evals=str(int(round(r["evaluations"]))) if _finite(r["evaluations"]) else DASH,
        ))
        value.append(dict(  # the BSF mean as printed, so that visibly tied means are all bold
            bsf=(float(fmt_num(r["bsf_mean"])) if _finite(r["bsf_mean"]) else np.nan),
            gap=r["gap_mean"], time=r["time_s"], time_grad=r["time_grad_s"],
            time_eval=r["time_eval_s"], evals=r["evaluations"],
        ))
    return text, value


def _best_flags(text: list[dict], value: list[dict]) -> list[dict]:
    """flags[i][key] is True where row i holds the best printed value of a ↓ column."""
    flags = [dict() for _ in text]
    for key, _, _, lower in COLUMNS:
        if not lower:
            continue
        vals = [v[key] for v in value]
        finite = [v for v in vals if _finite(v)]
        if not finite:
            continue
        best = min(finite)
        best_text = {t[key] for t, v in zip(text, vals) if _finite(v) and v == best}
        for i, t in enumerate(text):
            # compare the printed numbers so that visibly tied values are all marked
            flags[i][key] = _finite(vals[i]) and (t[key] in best_text or vals[i] == best)
    return flags


def _title(objective: str, problem_variant: str = "") -> str:
    return f"`{objective}`" + (f", {problem_variant}" if problem_variant else "")


def baseline_label(baseline: str = style.DEFAULT_BASELINE) -> str:
    """Display label of the rank test's baseline method (its optimizer YAML's display.label)."""
    return style.method_label(baseline)


def to_markdown(summary: pd.DataFrame, objective: str, params=(), problem_variant: str = "",
                baseline: str = style.DEFAULT_BASELINE) -> str:
    """Table II of one problem: ``objective`` plus its ``problem_variant`` (e.g. "surrogate.angle_deg=30");
    ``baseline``: the optimizer config name the p-values were computed against."""
    text, value = cells(summary)
    flags = _best_flags(text, value)
    head = [h.replace("{baseline}", baseline_label(baseline)) for _, h, _, _ in COLUMNS]
    lines = [f"### Objective {_title(objective, problem_variant)}"
             + (f" ({len(params)}-D: {', '.join(params)})" if params else ""), "",
             "| " + " | ".join(head) + " |", "|" + "|".join(["---"] + [":-:"] * (len(head) - 1)) + "|"]
    for t, f in zip(text, flags):
        row = [f"**{t[k]}**" if f.get(k) else t[k] for k, _, _, _ in COLUMNS]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


_TEX = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "_": r"\_", "#": r"\#", "$": r"\$",
        "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}


def _tex_escape(s: str) -> str:
    return "".join(_TEX.get(c, c) for c in s)


def _tex_cell(s: str) -> str:
    s = _tex_escape(s).replace("±", r"$\pm$").replace("—", "---").replace("<", r"$<$")
    return s


def to_latex(summary: pd.DataFrame, objective: str, params=(), problem_variant: str = "",
             baseline: str = style.DEFAULT_BASELINE) -> str:
    text, value = cells(summary)
    flags = _best_flags(text, value)
    spec = "l" + "c" * (len(COLUMNS) - 1)
    caption = f"Design optimisation results on \\texttt{{{_tex_escape(objective)}}}"
    if problem_variant:
        caption += f", \\texttt{{{_tex_escape(problem_variant)}}}"
    if params:
        caption += f" ({len(params)}-D)"
    n_seeds = sorted({t["seeds"] for t in text})
    caption += f" ({'/'.join(n_seeds)} seeds)"
    lines = [
        r"\begin{table}[htb]", r"  \centering", f"  \\caption{{{caption}}}",
        f"  \\label{{tab:results_{style.stem_name(style.problem_label(objective, problem_variant))}}}",
        r"  \resizebox{\linewidth}{!}{%",
        f"  \\begin{{tabular}}{{{spec}}}", r"  \toprule",
        "  " + " & ".join(h.replace("{baseline}", _tex_escape(baseline_label(baseline))) for _, _, h, _ in COLUMNS)
        + r" \\", r"  \midrule",
    ]
    for t, f in zip(text, flags):
        row = [(rf"\textbf{{{_tex_cell(t[k])}}}" if f.get(k) else _tex_cell(t[k])) for k, _, _, _ in COLUMNS]
        lines.append("  " + " & ".join(row) + r" \\")
    lines += [r"  \bottomrule", r"  \end{tabular}}", r"\end{table}"]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- per-term breakdown of the best designs


def _term_head(column: str) -> str:
    return column[len("term_"):] if column.startswith("term_") else column


def term_cells(terms: pd.DataFrame, columns) -> list[dict]:
    """Display strings per row (method order) of :func:`analysis.metrics.term_summary`."""
    rows = sorted(terms.to_dict("records"), key=lambda r: style.sort_key(r["method"], r["variant"]))
    return [dict(method=r["label"], seeds=str(int(r["seeds"])), fitness=fmt_num(r["fitness"]),
                 **{c: fmt_num(r[c]) for c in columns}) for r in rows]


def terms_to_markdown(terms: pd.DataFrame, columns, objective: str, problem_variant: str = "") -> str:
    """Per method: the best design's fitness and ``term_<t>`` totals, mean over seeds."""
    columns = list(columns)
    head = ["Method", "Seeds", "fitness"] + [_term_head(c) for c in columns]
    lines = [f"#### Per-term cost of the best design, {_title(objective, problem_variant)}", "",
             "Mean over seeds of each run's best candidate (lowest fitness).", "",
             "| " + " | ".join(head) + " |", "|" + "|".join(["---"] + [":-:"] * (len(head) - 1)) + "|"]
    for t in term_cells(terms, columns):
        lines.append("| " + " | ".join([t["method"], t["seeds"], t["fitness"]] + [t[c] for c in columns]) + " |")
    return "\n".join(lines) + "\n"


def terms_to_latex(terms: pd.DataFrame, columns, objective: str, problem_variant: str = "") -> str:
    columns = list(columns)
    head = ["Method", "Seeds", "Fitness"] + [rf"\texttt{{{_tex_escape(_term_head(c))}}}" for c in columns]
    title = f"\\texttt{{{_tex_escape(objective)}}}" + (
        f", \\texttt{{{_tex_escape(problem_variant)}}}" if problem_variant else "")
    lines = [r"\begin{table}[htb]", r"  \centering",
             f"  \\caption{{Per-term cost of the best design on {title} (mean over seeds)}}",
             f"  \\label{{tab:terms_{style.stem_name(style.problem_label(objective, problem_variant))}}}",
             f"  \\begin{{tabular}}{{{'l' + 'c' * (len(head) - 1)}}}", r"  \toprule",
             "  " + " & ".join(head) + r" \\", r"  \midrule"]
    for t in term_cells(terms, columns):
        lines.append("  " + " & ".join(_tex_cell(v) for v in [t["method"], t["seeds"], t["fitness"]]
                                       + [t[c] for c in columns]) + r" \\")
    lines += [r"  \bottomrule", r"  \end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"
