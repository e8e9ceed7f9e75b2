"""Suite runtime ECDF figures (COCO's fixed-target view over a suite; definitions in
:mod:`analysis.suite`): the fraction of (problem, target) pairs each entrant reached within e
evaluations, every problem weighted equally, one panel per budget (generations); one figure for
the whole suite (``suite_ecdf``) and one per problem (``suite_ecdf_<problem>``). Each curve ends
at the entrant's largest run budget (×)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis import fig_ecdf, style
from analysis import suite as suite_mod


def plot(suite: suite_mod.Suite, out_dir: Path, problem: str | None = None) -> style.Written:
    """The suite ECDF (``problem`` None) or one problem's, one panel per budget."""
    curves = suite_mod.ecdf(suite.hits, problem)
    if curves.empty:
        raise style.SkipFigure(f"no runs with evaluations{'' if problem is None else f' on {problem!r}'}")
    pal = style.palette(pd.DataFrame([{"method": m, "variant": v} for _, m, v in suite.entrants]))
    budgets = sorted(curves["budget"].unique())
    fig, axes = style.new_figure(1, len(budgets), width=min(4.2 * len(budgets) + 1.2, 12.8), height=3.9,
                                 sharey=True)
    x_min = max(1.0, float(np.nanmin(curves["evaluations"])) if curves["evaluations"].notna().any() else 1.0)
    for ax, budget in zip(axes[0], budgets):
        part = curves[curves["budget"] == budget]
        for entrant, st in pal.items():
            c = part[part["entrant"] == entrant].sort_values("evaluations")
            if c.empty:
                continue
            end = float(c["max_evaluations"].iloc[0])
            ok = np.isfinite(c["evaluations"].to_numpy(float))
            x = np.r_[x_min, c["evaluations"].to_numpy(float)[ok], end]
            y = c["fraction"].to_numpy(float)[ok]
            y = np.r_[0.0, y, y[-1] if len(y) else 0.0]
            ax.step(x, y, where="post", color=st.colour, ls=st.linestyle, lw=1.8, label=entrant)
            ax.plot(end, y[-1], marker="x", ms=8, mew=2, color=st.colour, ls="none")
        fig_ecdf.log_evaluations_axis(ax, x_min, float(part["max_evaluations"].max()))
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("objective evaluations")
        ax.set_title(f"G {budget}", fontsize="medium")
    axes[0, 0].set_ylabel("fraction of (problem, target) pairs")
    style.legend_above(fig, axes[0], ncol=min(len(pal), 4))
    scope = "the suite" if problem is None else f"`{problem}`"
    problems = sorted(suite.hits["problem"].unique()) if problem is None else [problem]
    levels = ", ".join(f"{lv:g}" for lv in suite_mod.LADDER)
    caption = (f"Runtime ECDF over {scope} ({len(problems)} problem{'s' if len(problems) > 1 else ''}: "
               f"{', '.join(problems)}), one panel per budget: the fraction of (run, target) pairs whose BSF "
               f"reached the target within the evaluations on the x-axis, every problem weighted equally; targets "
               f"f_best + l·(f(x0) − f_best), l ∈ {{{levels}}} (× marks each entrant's budget).")
    stem = "suite_ecdf" if problem is None else f"suite_ecdf_{style.stem_name(problem)}"
    return style.save(fig, out_dir, stem, caption)
