"""Suite figures (definitions in :mod:`analysis.suite`): the runtime ECDF (COCO's fixed-target view,
fixed targets from references.csv or f_opt + 10^k) with its 10–90 % stratified-bootstrap band, one
panel per budget, for the whole suite (``suite_ecdf``) and per problem (``suite_ecdf_<problem>``);
the critical-difference diagram per budget (``suite_cd``, autorank). Each ECDF curve ends at the
entrant's budget (×)."""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import fig_ecdf, style
from analysis import suite as suite_mod

PANELS_PER_ROW = 3


def plot(suite: suite_mod.Suite, out_dir: Path, problem: str | None = None) -> style.Written:
    """The suite ECDF (``problem`` None) or one problem's, one panel per budget."""
    curves = suite_mod.ecdf(suite.hits, problem)
    if curves.empty:
        raise style.SkipFigure(f"no runs with targets{'' if problem is None else f' on {problem!r}'}")
    bands = suite_mod.ecdf_bands(suite.hits, problem)
    pal = style.palette(pd.DataFrame([{"method": m, "variant": v} for _, m, v in suite.entrants]))
    budgets = sorted(curves["budget"].unique())
    ncol = min(len(budgets), PANELS_PER_ROW)
    nrow = int(np.ceil(len(budgets) / ncol))
    n_entrants = curves["entrant"].nunique()
    legend_rows = int(np.ceil(n_entrants / 4))
    fig, axes = style.new_figure(nrow, ncol, width=4.3 * ncol + 0.6, height=3.3 * nrow + 0.35 * legend_rows + 0.4,
                                 sharey=True)
    x_min = 1.0
    for ax, budget in zip(axes.flat, budgets):
        part = curves[curves["budget"] == budget]
        band = bands[bands["budget"] == budget]
        for entrant, st in pal.items():
            c = part[part["entrant"] == entrant].sort_values("evaluations")
            if c.empty:
                continue
            end = float(c["max_evaluations"].iloc[0])
            ok = np.isfinite(c["evaluations"].to_numpy(float))
            x = np.r_[x_min, c["evaluations"].to_numpy(float)[ok], end]
            y = c["fraction"].to_numpy(float)[ok]
            y = np.r_[0.0, y, y[-1] if len(y) else 0.0]
            b = band[band["entrant"] == entrant]
            if len(b):
                ax.fill_between(b["evaluations"], b["lo"], b["hi"], step="post", color=st.colour, alpha=0.15, lw=0)
            ax.step(x, y, where="post", color=st.colour, ls=st.linestyle, lw=1.8, label=entrant)
            ax.plot(end, y[-1], marker="x", ms=8, mew=2, color=st.colour, ls="none")
        fig_ecdf.log_evaluations_axis(ax, x_min, float(part["max_evaluations"].max()))
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("objective evaluations")
        ax.set_title(f"budget {budget:g} evaluations", fontsize="medium")
    for ax in list(axes.flat)[len(budgets):]:
        ax.set_visible(False)
    for row in axes:
        row[0].set_ylabel("fraction of (run, target) pairs")
    style.legend_above(fig, axes.flat, ncol=min(n_entrants, 4))
    scope = "the suite" if problem is None else f"`{problem}`"
    problems = sorted(suite.hits["problem"].unique()) if problem is None else [problem]
    caption = (f"Runtime ECDF over {scope} ({len(problems)} problem{'s' if len(problems) > 1 else ''}: "
               f"{', '.join(problems)}), one panel per budget: the fraction of (run, target) pairs with a candidate "
               "strictly below the target within the evaluations on the x-axis, every problem weighted equally; "
               "fixed targets (references.csv: f_ref + Δ, Δ log-spaced from f(x0) − f_ref to the resolution; known "
               "optimum: f_opt + 10^k); shaded: 10–90 % stratified bootstrap over the runs (× marks each "
               "entrant's budget).")
    stem = "suite_ecdf" if problem is None else f"suite_ecdf_{style.stem_name(problem)}"
    return style.save(fig, out_dir, stem, caption)


def plot_cd(suite: suite_mod.Suite, out_dir: Path) -> style.Written:
    """autorank's critical-difference diagram per budget (one panel each)."""
    import autorank
    import matplotlib.pyplot as plt

    ok = [(b, r) for b, (r, _) in sorted(suite.cd.items()) if r is not None and r.omnibus == "friedman"]
    if not ok:
        why = "; ".join(f"{b:g}: {w}" for b, (r, w) in sorted(suite.cd.items()) if w) or "no leaderboard"
        raise style.SkipFigure(f"no critical-difference result ({why})")
    style.apply_theme()
    fig, axes = plt.subplots(len(ok), 1, figsize=(7.5, 2.4 * len(ok)), squeeze=False, layout="constrained")
    for ax, (budget, result) in zip(axes[:, 0], ok):
        with contextlib.redirect_stdout(io.StringIO()):  # autorank prints while it draws
            autorank.plot_stats(result, ax=ax, allow_insignificant=True)
        ax.set_title(f"budget {budget:g} evaluations: Friedman p {result.pvalue:.2g}, Nemenyi CD {result.cd:.2f}",
                     fontsize="medium")
    caption = ("Critical-difference diagrams (autorank: Friedman test, Nemenyi post-hoc, α 0.05) of the entrants' "
               "mean rank over the problems all of them ran, by each problem's mean fraction of targets reached "
               "(rank 1 = best); entrants joined by a bar do not differ significantly.")
    return style.save(fig, out_dir, "suite_cd", caption)
