"""Paper Fig. 3: best-so-far objective vs generation, mean ± std band over seeds, per method."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis import style


def plot_bsf(curves: pd.DataFrame, runs: pd.DataFrame, objective: str, out_dir: Path) -> style.Written:
    """``curves``: :func:`analysis.metrics.bsf_curves`; ``runs``: the full runs frame (colours)."""
    part = curves[curves["objective"] == objective]
    if part.empty:
        raise style.SkipFigure(f"no generations recorded for objective {objective!r}")
    pal = style.palette(runs)
    fig, axes = style.new_figure(height=3.8)
    ax = axes[0, 0]
    seeds = []
    for label, st in pal.items():
        c = part[part["label"] == label].sort_values("generation")
        if c.empty:
            continue
        seeds.append(int(c["n"].max()))
        x, m, s = c["generation"].to_numpy(), c["mean"].to_numpy(float), np.nan_to_num(c["std"].to_numpy(float))
        ax.plot(x, m, color=st.colour, ls=st.linestyle, lw=1.8, label=label)
        ax.fill_between(x, m - s, m + s, color=st.colour, alpha=0.18, lw=0)
    ax.set_xlabel("generation")
    ax.set_ylabel("best-so-far objective (BSF)")
    ax.set_title(f"objective: {objective}", fontsize="medium")
    zoomed = _zoom_to_tail(ax, part)
    style.legend_above(fig, [ax])
    n = f"{min(seeds)}" if min(seeds) == max(seeds) else f"{min(seeds)}–{max(seeds)}"
    caption = (f"BSF objective vs generation on `{objective}`; lines are the mean and shaded bands ± one "
               f"standard deviation across {n} seed{'s' if max(seeds) > 1 else ''} per method (cf. paper Fig. 3)"
               + ("; the y-axis is cut to the range of the later 90 % of generations." if zoomed else "."))
    return style.save(fig, out_dir, f"bsf_{style.safe_name(objective)}", caption)


def _zoom_to_tail(ax, part: pd.DataFrame) -> bool:
    """Keep the later generations readable when the first ones are far above the final values."""
    lo = float((part["mean"] - part["std"].fillna(0)).min())
    late = part[part["generation"] >= part["generation"].max() * 0.1]
    hi_late = float((late["mean"] + late["std"].fillna(0)).max())
    hi_all = float((part["mean"] + part["std"].fillna(0)).max())
    if np.isfinite([lo, hi_late, hi_all]).all() and hi_all - lo > 4 * (hi_late - lo) > 0:
        pad = 0.05 * (hi_late - lo)
        ax.set_ylim(lo - pad, hi_late + pad)
        return True
    return False
