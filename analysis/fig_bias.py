"""Summary of a problem sweep: final BSF vs the one ``objective.*`` key that varies (e.g. the
surrogate's bias angle ``surrogate.angle_deg``), one line per method, one panel per objective.

Markers are the median final BSF over seeds and bars its interquartile range (input
:func:`analysis.metrics.bias_points`); methods are dodged sideways a little so the bars do not
hide each other. Only objectives whose problems differ in exactly one numeric key qualify
(:func:`analysis.metrics.problem_sweeps`); without any, the figure is skipped.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import style

DODGE = 0.012  # sideways offset between methods, as a fraction of the x range


def _log_y(values) -> bool:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return bool(v.size) and (v > 0).all() and v.max() / v.min() >= 100


def plot_bias(points: pd.DataFrame, runs: pd.DataFrame, out_dir: Path) -> style.Written:
    """``points``: :func:`analysis.metrics.bias_points`; ``runs``: the full runs frame (colours)."""
    if points.empty:
        raise style.SkipFigure("no objective whose problems differ in a single numeric objective.* key")
    objectives = sorted(set(points["objective"]))
    keys = [points[points["objective"] == o]["key"].iloc[0] for o in objectives]
    ncols = min(len(objectives), 3)
    nrows = math.ceil(len(objectives) / ncols)
    fig, axes = style.new_figure(nrows, ncols, width=max(style.FIG_WIDTH, 3.6 * ncols), height=3.3 * nrows + 0.8)
    pal = style.palette(runs)
    flat = axes.ravel()
    logs, seeds = [], []
    for ax, objective, key in zip(flat, objectives, keys):
        part = points[points["objective"] == objective]
        values = np.sort(part["value"].unique())
        span = float(values.max() - values.min()) or 1.0
        labels = [label for label in pal if label in set(part["label"])]
        for i, label in enumerate(labels):
            st = pal[label]
            c = part[part["label"] == label].sort_values("value")
            dx = (i - (len(labels) - 1) / 2) * DODGE * span
            x, m = c["value"].to_numpy(float) + dx, c["median"].to_numpy(float)
            err = np.vstack([m - c["q25"].to_numpy(float), c["q75"].to_numpy(float) - m])
            ax.errorbar(x, m, yerr=np.clip(err, 0, None), color=st.colour, ls=st.linestyle, lw=1.6, marker="o",
                        ms=4.5, capsize=2.5, elinewidth=1.1, label=label)
            seeds += list(c["n"])
        log = _log_y(pd.concat([part["q25"], part["median"], part["q75"]]))
        logs.append(log)
        if log:
            ax.set_yscale("log")
            style.plain_log_labels(ax.yaxis)
        ax.set_xticks(values)
        ax.set_xticklabels([f"{v:g}" for v in values])
        ax.set_xlabel(key)
        ax.set_ylabel("final BSF" + (" (log scale)" if log else ""))
        ax.set_title(f"objective: {objective}", fontsize="medium")
    for ax in flat[len(objectives):]:
        ax.set_visible(False)
    style.legend_above(fig, flat[:len(objectives)], ncol=min(len(pal), 5))
    n = f"{min(seeds)}" if min(seeds) == max(seeds) else f"{min(seeds)}–{max(seeds)}"
    swept = ", ".join(f"`{o}` over {k}" for o, k in zip(objectives, keys))
    caption = (f"Final BSF vs the swept objective key ({swept}): markers are the median and bars the "
               f"interquartile range across {n} seeds per point, one line per method (dodged sideways "
               f"slightly so bars stay visible)"
               + ("; log y-axis where the values span two decades or more" if any(logs) else "") + ".")
    stem = f"bias_{style.stem_name(keys[0])}" if len(set(keys)) == 1 else "bias"
    return style.save(fig, out_dir, stem, caption)
