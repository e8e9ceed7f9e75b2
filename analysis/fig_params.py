"""Paper Fig. 4: design parameters (sampling mean, physical units) vs generation, mean ± std over seeds.

One figure per problem (``params_<problem>``).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import style


def plot_params(curves: pd.DataFrame, runs: pd.DataFrame, problem: str, params, units, out_dir: Path) -> style.Written:
    """``curves``: :func:`analysis.metrics.param_curves` (long: one row per group × param × generation);
    ``problem``: a problem label (the objective name when nothing else varies)."""
    part = style.select_problem(curves, problem)
    params = [p for p in params if p in set(part["param"])]
    if not params:
        raise style.SkipFigure(f"no mean_<param> columns recorded on {problem!r}")
    unit_of = dict(zip(params, units)) if units else {}
    ncols = 2 if len(params) == 4 else min(len(params), 3)
    nrows = math.ceil(len(params) / ncols)
    fig, axes = style.new_figure(nrows, ncols, height=2.6 * nrows + 0.6)
    pal = style.palette(runs)
    flat = axes.ravel()
    for ax, param in zip(flat, params):
        for label, st in pal.items():
            c = part[(part["label"] == label) & (part["param"] == param)].sort_values("generation")
            if c.empty:
                continue
            x, m, s = c["generation"].to_numpy(), c["mean"].to_numpy(float), np.nan_to_num(c["std"].to_numpy(float))
            ax.plot(x, m, color=st.colour, ls=st.linestyle, lw=1.6, label=label)
            ax.fill_between(x, m - s, m + s, color=st.colour, alpha=0.18, lw=0)
        ax.set_ylabel(style.param_label(param, unit_of.get(param)))
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4), useOffset=False)
    for ax in flat[len(params):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("generation")
    style.legend_above(fig, flat[:1], title=f"objective: {problem}")
    caption = (f"Design parameters ({', '.join(params)}; sampling mean of each generation, physical units) vs "
               f"generation on `{problem}`; lines are the mean and bands ± one standard deviation across "
               f"seeds (cf. paper Fig. 4).")
    return style.save(fig, out_dir, f"params_{style.stem_name(problem)}", caption)
