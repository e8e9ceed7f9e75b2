"""Paper Fig. 3: best-so-far objective vs generation or vs evaluations, spread over seeds as a band.

Lines are the mean with a ± one std band (the paper's); on a log y-axis (chosen when the curves
span three decades, or asked for) they are the median with an interquartile band instead, which
stays positive and reads correctly on a log scale.

``x="generation"`` (the paper's view, input :func:`analysis.metrics.bsf_curves`, file
``bsf_<problem>``) or ``x="evaluations"`` (cumulative objective evaluations, input
:func:`analysis.metrics.bsf_vs_evaluations`, file ``bsf_evals_<problem>``): methods spend very
different numbers of evaluations per generation (GD 1, SurGE popsize + 1), so the second view
compares them at equal cost. One figure per problem, one line per method (variant), each method
with its own colour and line style (:func:`analysis.style.palette`).

Where the optimum f* is known (every run of the problem records the same finite ``f_opt`` in its
summary.json ``objective_info``: the synthetic landscapes and BBOB, f* = 0), the y-axis is the
optimality gap BSF − f* on a log scale (unless ``logy=False``): the distance to the optimum is
what a log axis reads, and a linear axis hides everything after the first decade.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from analysis import style

X_AXES = {"generation": ("generation", "bsf"), "evaluations": ("cumulative objective evaluations", "bsf_evals")}
LOG_Y_DECADES = 3  # auto log y when the mean curves span this many decades (e.g. 4 → 1e-9 on a sphere)


def auto_logx(x_values) -> bool:
    """Log x when the positive x values span two decades or more (e.g. GD's 50 vs SurGE's 850)."""
    x = np.asarray(x_values, dtype=float)
    x = x[np.isfinite(x) & (x > 0)]
    return bool(x.size) and x.max() / x.min() >= 100


def auto_logy(curves: pd.DataFrame) -> bool:
    """Log y when the mean curves span :data:`LOG_Y_DECADES` decades or more and every value drawn
    on a log axis (median, quartiles) is positive."""
    m = curves["mean"].to_numpy(float)
    m = m[np.isfinite(m)]
    drawn = curves[[c for c in ("median", "q25", "q75") if c in curves]].to_numpy(float)
    drawn = drawn[np.isfinite(drawn)]
    return (bool(m.size) and (m > 0).all() and (drawn > 0).all()
            and m.max() / m.min() >= 10.0 ** LOG_Y_DECADES)


def known_optimum(runs: pd.DataFrame, problem: str) -> float | None:
    """f* of a problem when every run on it records the same finite ``f_opt``; else None."""
    if "f_opt" not in runs:
        return None
    values = pd.to_numeric(style.select_problem(runs, problem)["f_opt"], errors="coerce").to_numpy(float)
    if not values.size or not np.isfinite(values).all() or np.ptp(values) != 0:
        return None
    return float(values[0])


def plot_bsf(curves: pd.DataFrame, runs: pd.DataFrame, problem: str, out_dir: Path, x: str = "generation",
             logx: bool | None = None, logy: bool | None = None) -> style.Written:
    """``curves``: :func:`analysis.metrics.bsf_curves` (``x="generation"``) or
    :func:`analysis.metrics.bsf_vs_evaluations` (``x="evaluations"``); ``runs``: the full runs
    frame (colours); ``problem``: a problem label (the objective name when nothing else varies);
    ``logx``: log x-axis (None: only for evaluations, when they span two decades); ``logy``: log
    y-axis with median/IQR (None: when the means span three decades, e.g. a sphere run to 1e-9)."""
    if x not in X_AXES:
        raise ValueError(f"x must be one of {sorted(X_AXES)}, not {x!r}")
    xlabel, prefix = X_AXES[x]
    part = style.select_problem(curves, problem)
    if part.empty or x not in part:
        raise style.SkipFigure(f"no BSF per {x} recorded for {problem!r}")
    part = part[np.isfinite(part[x].to_numpy(float))]
    if logx is None:
        logx = x == "evaluations" and auto_logx(part[x])
    if logx:
        part = part[part[x] > 0]
    f_opt = known_optimum(runs, problem)
    if f_opt is not None:  # plot the optimality gap BSF − f*
        part = part.assign(**{c: part[c] - f_opt for c in ("mean", "median", "q25", "q75") if c in part})
        if logy is None:
            logy = True
    if logy is None:
        logy = auto_logy(part)
    pal = style.palette(runs)
    fig, axes = style.new_figure(height=3.8)
    ax = axes[0, 0]
    seeds, budgets = [], []
    centre, low, high = ("median", "q25", "q75") if logy else ("mean", None, None)
    for label, st in pal.items():
        c = part[part["label"] == label].sort_values(x)
        if c.empty:
            continue
        seeds.append(int(c["n"].max()))
        xs, m = c[x].to_numpy(float), c[centre].to_numpy(float)
        if logy:  # median and interquartile range: positive, and meaningful on a log axis
            lo_, hi_ = c[low].to_numpy(float), c[high].to_numpy(float)
        else:  # mean ± one standard deviation, as in the paper
            s = np.nan_to_num(c["std"].to_numpy(float))
            lo_, hi_ = m - s, m + s
        if x == "evaluations":  # the BSF is a step function of the evaluations spent
            ax.step(xs, m, where="post", color=st.colour, ls=st.linestyle, lw=1.8, label=label,
                    marker=st.marker or None, markevery=max(1, len(xs) // 8), ms=4)
            ax.fill_between(xs, lo_, hi_, step="post", color=st.colour, alpha=0.18, lw=0)
            ax.plot(xs[-1], m[-1], marker="x", ms=7, mew=2, color=st.colour, ls="none")
            budgets.append(f"{label} {xs[-1]:g}")
        else:
            ax.plot(xs, m, color=st.colour, ls=st.linestyle, lw=1.8, label=label,
                    marker=st.marker or None, markevery=max(1, len(xs) // 8), ms=4)
            ax.fill_between(xs, lo_, hi_, color=st.colour, alpha=0.18, lw=0)
    if not seeds:
        raise style.SkipFigure(f"no method of the palette has BSF curves on {problem!r}")
    if logx:
        ax.set_xscale("log")
        ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.xaxis.set_minor_formatter(NullFormatter())
    if logy:
        ax.set_yscale("log")
        style.plain_log_labels(ax.yaxis)
    ax.set_xlabel(xlabel + (" (log scale)" if logx else ""))
    what = "BSF − f*" if f_opt is not None else "best-so-far objective (BSF)"
    ax.set_ylabel(what + (" (log scale)" if logy else ""))
    ax.set_title(f"objective: {problem}", fontsize="medium")
    zoomed = False if logy else _zoom_to_tail(ax, part, x)
    style.legend_above(fig, [ax], ncol=min(len(seeds), 5))
    n = f"{min(seeds)}" if min(seeds) == max(seeds) else f"{min(seeds)}–{max(seeds)}"
    across = f"across {n} seed{'s' if max(seeds) > 1 else ''} per method"
    spread = (f"the median and shaded bands the interquartile range {across} (log y-axis)" if logy else
              f"the mean and shaded bands ± one standard deviation {across}")
    zoom = "; the y-axis is cut to the range of each method's later 90 % of the x range" if zoomed else ""
    gap = f"; the y-axis is the optimality gap BSF − f* with the known optimum f* = {f_opt:g}" if f_opt is not None else ""
    zoom = gap + zoom
    if x == "evaluations":
        caption = (f"BSF objective vs cumulative objective evaluations on `{problem}`"
                   + (" (log x-axis)" if logx else "") + f"; step lines are {spread}, each run's BSF read as "
                   f"a step function of its evaluations; "
                   f"× marks each method's budget ({', '.join(budgets)}){zoom}.")
    else:
        caption = f"BSF objective vs generation on `{problem}`; lines are {spread} (cf. paper Fig. 3){zoom}."
    return style.save(fig, out_dir, f"{prefix}_{style.stem_name(problem)}", caption)


def _zoom_to_tail(ax, part: pd.DataFrame, x: str = "generation") -> bool:
    """Keep the later part readable when the start is far above the final values. "Later" is
    per method (its own x range), so a method with a small budget is not cut off."""
    lo = float((part["mean"] - part["std"].fillna(0)).min())
    hi_all = float((part["mean"] + part["std"].fillna(0)).max())
    late = []
    for _, c in part.groupby("label", sort=False):
        x0, x1 = float(c[x].min()), float(c[x].max())
        late.append(c[c[x] >= x0 + 0.1 * (x1 - x0)])
    late = pd.concat(late) if late else part
    hi_late = float((late["mean"] + late["std"].fillna(0)).max())
    if np.isfinite([lo, hi_late, hi_all]).all() and hi_all - lo > 4 * (hi_late - lo) > 0:
        pad = 0.05 * (hi_late - lo)
        ax.set_ylim(lo - pad, hi_late + pad)
        return True
    return False
