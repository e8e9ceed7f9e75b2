"""Fixed-target view (COCO runtime ECDF): fraction of (run, target) pairs reached vs evaluations.

A budget-fair comparison: GD spends a few evaluations per generation, the ES methods a whole
population, so curves are drawn against evaluations (log axis), not generations. Each curve ends
at its method's budget (×). One figure per problem, with that problem's own targets.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from analysis import metrics, style


def log_evaluations_axis(ax, x_min: float, x_max: float) -> None:
    """A log x-axis of evaluations with plain numbers as tick labels (more ticks under 1.5 decades)."""
    ax.set_xscale("log")
    few_decades = np.log10(max(x_max, x_min + 1) / max(x_min, 1e-12)) < 1.5
    subs = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0) if few_decades else (1.0, 2.0, 5.0)
    ax.xaxis.set_major_locator(LogLocator(base=10, subs=subs))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())


def plot_ecdf(curves: pd.DataFrame, runs: pd.DataFrame, problem: str, targets, out_dir: Path) -> style.Written:
    """``curves``: :func:`analysis.metrics.ecdf`; ``targets``: this problem's target values;
    ``problem``: a problem label (the objective name when nothing else varies)."""
    part = style.select_problem(curves, problem)
    if part.empty:
        raise style.SkipFigure(f"no runs with evaluations on {problem!r}")
    pal = style.palette(runs)
    fig, axes = style.new_figure(width=5.6, height=3.9)
    ax = axes[0, 0]
    x_min = np.nanmin(part["evaluations"]) if part["evaluations"].notna().any() else 1.0
    for label, st in pal.items():
        c = part[part["label"] == label].sort_values("evaluations")
        if c.empty:
            continue
        budget = float(c["budget"].iloc[0])
        x = c["evaluations"].to_numpy(float)
        y = c["fraction"].to_numpy(float)
        ok = np.isfinite(x)
        x, y = np.r_[x_min, x[ok], budget], np.r_[0.0, y[ok], (y[ok][-1] if ok.any() else 0.0)]
        ax.step(x, y, where="post", color=st.colour, ls=st.linestyle, lw=1.8, label=label)
        ax.plot(budget, y[-1], marker="x", ms=8, mew=2, color=st.colour, ls="none")
    log_evaluations_axis(ax, x_min, float(part["budget"].max()))
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("objective evaluations")
    ax.set_ylabel("fraction of (run, target) pairs reached")
    ax.set_title(f"objective: {problem}", fontsize="medium")
    style.legend_above(fig, [ax], ncol=min(len(pal), 5))
    ks = ", ".join(f"{k:g}" for k in metrics.TARGET_EXPONENTS)
    if len(targets) == len(metrics.TARGET_EXPONENTS):
        how = (f"{len(targets)} targets f_best + (f_start − f_best)·10^k, k ∈ {{{ks}}}, with f_best the best "
               f"final BSF over all runs and f_start the median initial BSF")
    else:
        how = "one target, the best final BSF over all runs (the runs did not improve on their start)"
    caption = (f"Runtime ECDF on `{problem}`: fraction of (run, target) pairs whose BSF reached the "
               f"target within the evaluations on the x-axis (× marks each method's budget). {how} "
               f"(targets {', '.join(f'{t:.4g}' for t in targets)}).")
    return style.save(fig, out_dir, f"ecdf_{style.stem_name(problem)}", caption)
