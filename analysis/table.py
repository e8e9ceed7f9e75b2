"""The paper's Table II (Method | BSF ↓ | L̄ − L* ↓ | Time/Iter ↓) plus seeds, CI, p-value, evaluations,
and the per-term cost breakdown of the best designs.

One table per problem (objective plus the ``objective.*`` keys that differ, see
:mod:`analysis.load`). In every column where lower is better for the user (BSF, L̄ − L*,
Time/Iter, t_grad of the methods that compute a gradient; not the evaluation budget) the best
method and every method not significantly worse than it are bold (``bold_<col>`` of the summary).
The BSF spread prints with 2 significant digits, exact zeros as 0. Input: the frame of :func:`analysis.metrics.summarise`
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
    ("time_eval", "t_eval [s]", r"$t_\mathrm{eval}$ [s]", False),  # follows the evaluation budget
    ("seeds", "Seeds", "Seeds", False),
    ("ci", "BSF 95 % CI (BCa)", r"BSF 95\,\% CI (BCa)", False),
    ("p", "p vs {baseline}", r"$p$ vs {baseline}", False),  # {baseline}: the rank test's baseline label
    ("p_bh", "p (BH)", r"$p$ (BH)", False),
    ("evals", "Evaluations", r"Evals.", False),  # the budget: not a score
)
STD_DIGITS = 2  # the spread is known to about 2 significant digits at a handful of seeds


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
    """A p-value for a table cell: ``<0.001``, two significant digits, or a dash when missing."""
    if p is None or not _finite(p):
        return DASH
    return "<0.001" if p < 0.001 else f"{p:.2g}"


def fmt_bsf(mean, std) -> str:
    """A BSF cell: the mean to 4 significant digits, ± the std to 2 (none when it is missing)."""
    return fmt_num(mean) + (f" ± {fmt_num(std, STD_DIGITS)}" if _finite(std) else "")


def cells(summary: pd.DataFrame) -> tuple[list[dict], list[dict]]:
    """(display strings, sort values) per row, rows in method order."""
    rows = sorted(summary.to_dict("records"), key=lambda r: style.sort_key(r["method"], r["variant"]))
    text, value = [], []
    for r in rows:
        bsf = fmt_bsf(r["bsf_mean"], r["bsf_std"])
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
            p_bh=fmt_p(r.get("p_bh")),
            evals=str(int(round(r["evaluations"]))) if _finite(r["evaluations"]) else DASH,
        ))
        value.append(dict(  # the BSF mean as printed, so that visibly tied means are all bold
            bsf=(float(fmt_num(r["bsf_mean"])) if _finite(r["bsf_mean"]) else np.nan),
            gap=r["gap_mean"], time=r["time_s"], time_grad=r["time_grad_s"],
            time_eval=r["time_eval_s"], evals=r["evaluations"],
            **{k: bool(v) for k, v in r.items() if k.startswith("bold_")},
        ))
    return text, value


def _best_flags(text: list[dict], value: list[dict]) -> list[dict]:
    """flags[i][key] is True where row i is bold in a ↓ column: the summary's ``bold_<key>`` (the best
    and every method not significantly worse, :func:`analysis.metrics.not_worse_than_best`) where
    present, else the best printed value."""
    flags = [dict() for _ in text]
    for key, _, _, lower in COLUMNS:
        if not lower:
            continue
        if all(f"bold_{key}" in v for v in value):
            for i, v in enumerate(value):
                flags[i][key] = v[f"bold_{key}"]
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
    """Table II of one problem as a LaTeX table (best values bold)."""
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
    """Per-term cost table of one problem as LaTeX."""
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


# ---------------------------------------------------------------- robust score beside the raw BSF

# (key, markdown header, LaTeX header, lower is better): bold marks the best of a ↓ column
ROBUST_COLUMNS = (
    ("method", "Method", "Method", False),
    ("seeds", "Seeds", "Seeds", False),
    ("bsf", "BSF ↓", r"BSF $\downarrow$", True),
    ("rank_raw", "rank (BSF)", "rank (BSF)", False),
    ("robust", "robust mean ↓", r"robust mean $\downarrow$", True),
    ("rank_robust", "rank (robust)", "rank (robust)", False),
    ("excess", "robust − raw", r"robust $-$ raw", False),
    ("pstd", "perturbation std (median)", "perturbation std (median)", False),
    ("worst", "worst (mean)", "worst (mean)", False),
    ("p", "p robust vs CMA-ES", r"$p$ robust vs CMA-ES", False),
)


def _pm(mean, std) -> str:
    return fmt_num(mean) + (f" ± {fmt_num(std)}" if _finite(std) else "")


def robust_cells(robust: pd.DataFrame) -> tuple[list[dict], list[dict]]:
    """(display strings, values compared for bold) per row of :func:`analysis.metrics.robust_summary`."""
    rows = sorted(robust.to_dict("records"), key=lambda r: style.sort_key(r["method"], r["variant"]))
    text = [dict(method=r["label"], seeds=str(int(r["seeds"])), bsf=_pm(r["bsf_mean"], r["bsf_std"]),
                 rank_raw=str(int(r["rank_raw"])) if _finite(r["rank_raw"]) else DASH,
                 robust=_pm(r["robust_mean"], r["robust_std"]),
                 rank_robust=str(int(r["rank_robust"])) if _finite(r["rank_robust"]) else DASH,
                 excess=fmt_num(r["excess_mean"]), pstd=fmt_num(r["perturbation_std"]),
                 worst=fmt_num(r["worst_mean"]), p=fmt_p(r["p_robust"])) for r in rows]
    value = [dict(bsf=float(fmt_num(r["bsf_mean"])) if _finite(r["bsf_mean"]) else np.nan,
                  robust=float(fmt_num(r["robust_mean"])) if _finite(r["robust_mean"]) else np.nan) for r in rows]
    return text, value


def _robust_bold(value: list[dict]) -> list[dict]:
    flags = [dict() for _ in value]
    for key, _, _, lower in ROBUST_COLUMNS:
        vals = [v.get(key, np.nan) for v in value] if lower else []
        finite = [v for v in vals if _finite(v)]
        for i, v in enumerate(vals):
            flags[i][key] = bool(finite) and _finite(v) and v == min(finite)
    return flags


def at_generations_cells(at: pd.DataFrame) -> tuple[list[int], list[list[str]]]:
    """(generations, rows of [label, cell per generation]) of :func:`analysis.metrics.bsf_at_generations`'s
    frame for one problem, methods in display order; a cell is mean ± std (p, BH) or a dash."""
    gens = sorted(set(int(g) for g in at["generation"]))
    by_label = {}
    for r in sorted(at.to_dict("records"), key=lambda r: style.sort_key(r["method"], r["variant"])):
        by_label.setdefault(r["label"], {})[int(r["generation"])] = r
    rows = []
    for label, by_gen in by_label.items():
        row = [label]
        for g in gens:
            r = by_gen.get(g)
            p = "" if r is None or not _finite(r["p_value"]) else f" (p {fmt_p(r['p_value'])}, BH {fmt_p(r['p_bh'])})"
            row.append(DASH if r is None else fmt_bsf(r["bsf_mean"], r["bsf_std"]) + p)
        rows.append(row)
    return gens, rows


def at_generations_to_markdown(at: pd.DataFrame, objective: str, problem_variant: str = "",
                               baseline: str = style.DEFAULT_BASELINE) -> str:
    """BSF at chosen generations of one problem (:func:`analysis.metrics.bsf_at_generations`): a row per
    method, a column per generation with mean ± std, the p against the baseline and its BH adjustment."""
    gens, rows = at_generations_cells(at)
    head = ["Method"] + [f"generation {g}" for g in gens]
    lines = [f"#### BSF at generations {', '.join(map(str, gens))}, {_title(objective, problem_variant)}", "",
             f"Mean ± std over the runs that reached the generation; p: Mann–Whitney against "
             f"{baseline_label(baseline)} at the same generation, then Benjamini–Hochberg adjusted over every "
             f"generation, method and problem of this table (`--at-generations`).", "",
             "| " + " | ".join(head) + " |", "|" + "|".join(["---"] + [":-:"] * len(gens)) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def robust_settings_text(k, sigma) -> str:
    """One-line description of the robust-score settings (K perturbations of std σ)."""
    return f"K = {int(k)} perturbations of σ = {fmt_num(sigma)} (normalised units)"


def robust_to_markdown(robust: pd.DataFrame, objective: str, problem_variant: str = "", k=None, sigma=None) -> str:
    """The robust score of one problem's best designs beside their raw BSF, ranked on both."""
    text, value = robust_cells(robust)
    flags = _robust_bold(value)
    head = [h for _, h, _, _ in ROBUST_COLUMNS]
    lines = [f"#### Robust score of the best designs, {_title(objective, problem_variant)}", "",
             "Each run's best design evaluated under " + (robust_settings_text(k, sigma) if k else "Gaussian perturbations")
             + " with the same draws for every run (`python -m surge_bench.robustness`); robust mean: mean over "
             "seeds of each run's perturbation mean; ranks: of the means (1 = lowest); p: Mann–Whitney of the "
             "robust means against CMA-ES.", "",
             "| " + " | ".join(head) + " |", "|" + "|".join(["---"] + [":-:"] * (len(head) - 1)) + "|"]
    for t, f in zip(text, flags):
        lines.append("| " + " | ".join(f"**{t[c]}**" if f.get(c) else t[c] for c, _, _, _ in ROBUST_COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def robust_to_latex(robust: pd.DataFrame, objective: str, problem_variant: str = "", k=None, sigma=None) -> str:
    """Robust-score table of one problem as LaTeX (best values bold)."""
    text, value = robust_cells(robust)
    flags = _robust_bold(value)
    title = f"\\texttt{{{_tex_escape(objective)}}}" + (
        f", \\texttt{{{_tex_escape(problem_variant)}}}" if problem_variant else "")
    how = _tex_cell(robust_settings_text(k, sigma)).replace("σ", r"$\sigma$") if k else "Gaussian perturbations"
    lines = [r"\begin{table}[htb]", r"  \centering",
             f"  \\caption{{Robust score of the best designs on {title}: {how}}}",
             f"  \\label{{tab:robust_{style.stem_name(style.problem_label(objective, problem_variant))}}}",
             r"  \resizebox{\linewidth}{!}{%",
             f"  \\begin{{tabular}}{{{'l' + 'c' * (len(ROBUST_COLUMNS) - 1)}}}", r"  \toprule",
             "  " + " & ".join(h for _, _, h, _ in ROBUST_COLUMNS) + r" \\", r"  \midrule"]
    for t, f in zip(text, flags):
        lines.append("  " + " & ".join(rf"\textbf{{{_tex_cell(t[c])}}}" if f.get(c) else _tex_cell(t[c])
                                       for c, _, _, _ in ROBUST_COLUMNS) + r" \\")
    lines += [r"  \bottomrule", r"  \end{tabular}}", r"\end{table}"]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- HTML (the self-contained report page)


def _html_table(head: list[str], rows: list[list[tuple[str, bool]]], caption: str, cls: str) -> str:
    from html import escape
    out = [f'<table class="{cls}">', f"<caption>{escape(caption)}</caption>", "<thead><tr>"]
    out += [f"<th>{escape(h)}</th>" for h in head]
    out.append("</tr></thead><tbody>")
    for row in rows:
        cells_ = "".join(f"<td><strong>{escape(t)}</strong></td>" if bold else f"<td>{escape(t)}</td>"
                         for t, bold in row)
        out.append(f"<tr>{cells_}</tr>")
    out.append("</tbody></table>")
    return "\n".join(out)


def to_html(summary: pd.DataFrame, objective: str, params=(), problem_variant: str = "",
            baseline: str = style.DEFAULT_BASELINE) -> str:
    """Table II of one problem as an HTML table (the same cells, head and bold marks as :func:`to_markdown`)."""
    text, value = cells(summary)
    flags = _best_flags(text, value)
    caption = f"Objective {objective}" + (f", {problem_variant}" if problem_variant else "") + (
        f" ({len(params)}-D: {', '.join(params)})" if params else "")
    rows = [[(t[k], bool(f.get(k))) for k, _, _, _ in COLUMNS] for t, f in zip(text, flags)]
    return _html_table([h.replace("{baseline}", baseline_label(baseline)) for _, h, _, _ in COLUMNS], rows, caption,
                       "results")


def at_generations_to_html(at: pd.DataFrame, objective: str, problem_variant: str = "",
                           baseline: str = style.DEFAULT_BASELINE) -> str:
    """The BSF-at-generations table of one problem as HTML (the cells of :func:`at_generations_to_markdown`)."""
    gens, rows = at_generations_cells(at)
    caption = (f"BSF at generations {', '.join(map(str, gens))}, {objective}" + (f", {problem_variant}" if problem_variant
               else "") + f" (p: Mann–Whitney against {baseline_label(baseline)} at the same generation, BH-adjusted)")
    return _html_table(["Method"] + [f"generation {g}" for g in gens], [[(c, False) for c in r] for r in rows],
                       caption, "results")


def terms_to_html(terms: pd.DataFrame, columns, objective: str, problem_variant: str = "") -> str:
    """Per-term cost table of one problem as HTML."""
    columns = list(columns)
    caption = (f"Per-term cost of the best design, {objective}" + (f", {problem_variant}" if problem_variant else "")
               + " (mean over seeds of each run's best candidate)")
    rows = [[(t["method"], False), (t["seeds"], False), (t["fitness"], False)] + [(t[c], False) for c in columns]
            for t in term_cells(terms, columns)]
    return _html_table(["Method", "Seeds", "fitness"] + [_term_head(c) for c in columns], rows, caption, "terms")
