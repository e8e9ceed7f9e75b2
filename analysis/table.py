"""The paper's Table II (Method | BSF ↓ | L̄ − L* ↓ | Time/Iter ↓) plus seeds, CI, p-value, evaluations.

One table per objective. The best value of every "lower is better" column is bold (ties at the
printed precision are all bold). Input: the frame of :func:`analysis.metrics.summarise`.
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
    ("p", "p vs CMA-ES", r"$p$ vs CMA-ES", False),
    ("evals", "Evaluations ↓", r"Evals. $\downarrow$", True),
)


def _finite(x) -> bool:
    return x is not None and isinstance(x, (int, float, np.floating, np.integer)) and math.isfinite(x)


def bsf_decimals(stds) -> int:
    """Enough decimals to show the smallest cross-seed std with one significant digit (2..6)."""
    s = [abs(v) for v in stds if _finite(v) and v > 0]
    if not s:
        return 2
    return int(min(6, max(2, -math.floor(math.log10(min(s))))))


def fmt_fixed(x, decimals: int) -> str:
    return f"{x:.{decimals}f}" if _finite(x) else DASH


def fmt_sig(x, digits: int = 3) -> str:
    """Fixed notation with about ``digits`` significant digits (65.9, 0.580, 1234)."""
    if not _finite(x):
        return DASH
    if x == 0:
        return "0"
    if abs(x) < 1e-3 or abs(x) >= 1e7:
        return f"{x:.{digits - 1}e}"
    decimals = max(0, digits - 1 - math.floor(math.log10(abs(x))))
    return f"{x:.{decimals}f}"


def fmt_p(p) -> str:
    if not _finite(p):
        return DASH
    return "<0.001" if p < 0.001 else f"{p:.2g}"


def cells(summary: pd.DataFrame) -> tuple[list[dict], list[dict]]:
    """(display strings, sort values) per row, rows in method order."""
    rows = sorted(summary.to_dict("records"), key=lambda r: style.sort_key(r["method"], r["variant"]))
    d = bsf_decimals([r["bsf_std"] for r in rows])
    text, value = [], []
    for r in rows:
        bsf = fmt_fixed(r["bsf_mean"], d)
        if _finite(r["bsf_std"]):
            bsf += f" ± {fmt_fixed(r['bsf_std'], d)}"
        text.append(dict(
            method=r["label"],
            bsf=bsf,
            gap=fmt_sig(r["gap_mean"]),
            time=fmt_sig(r["time_s"]),
            time_grad=fmt_sig(r["time_grad_s"]),
            time_eval=fmt_sig(r["time_eval_s"]),
            seeds=str(int(r["seeds"])),
            ci=(f"[{fmt_fixed(r['bsf_ci_lo'], d)}, {fmt_fixed(r['bsf_ci_hi'], d)}]"
                if _finite(r["bsf_ci_lo"]) else DASH),
            p=fmt_p(r["p_value"]),
            evals=str(int(round(r["evaluations"]))) if _finite(r["evaluations"]) else DASH,
        ))
        value.append(dict(
            bsf=(round(r["bsf_mean"], d) if _finite(r["bsf_mean"]) else np.nan),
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


def to_markdown(summary: pd.DataFrame, objective: str, params=()) -> str:
    text, value = cells(summary)
    flags = _best_flags(text, value)
    head = [h for _, h, _, _ in COLUMNS]
    lines = [f"### Objective `{objective}`" + (f" ({len(params)}-D: {', '.join(params)})" if params else ""), "",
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


def to_latex(summary: pd.DataFrame, objective: str, params=()) -> str:
    text, value = cells(summary)
    flags = _best_flags(text, value)
    spec = "l" + "c" * (len(COLUMNS) - 1)
    caption = f"Design optimisation results on \\texttt{{{_tex_escape(objective)}}}"
    if params:
        caption += f" ({len(params)}-D)"
    n_seeds = sorted({t["seeds"] for t in text})
    caption += f" ({'/'.join(n_seeds)} seeds)"
    lines = [
        r"\begin{table}[htb]", r"  \centering", f"  \\caption{{{caption}}}",
        f"  \\label{{tab:results_{style.safe_name(objective)}}}",
        r"  \resizebox{\linewidth}{!}{%",
        f"  \\begin{{tabular}}{{{spec}}}", r"  \toprule",
        "  " + " & ".join(h for _, _, h, _ in COLUMNS) + r" \\", r"  \midrule",
    ]
    for t, f in zip(text, flags):
        row = [(rf"\textbf{{{_tex_cell(t[k])}}}" if f.get(k) else _tex_cell(t[k])) for k, _, _, _ in COLUMNS]
        lines.append("  " + " & ".join(row) + r" \\")
    lines += [r"  \bottomrule", r"  \end{tabular}}", r"\end{table}"]
    return "\n".join(lines) + "\n"
