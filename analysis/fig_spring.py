"""Paper Fig. 1c: spring torque vs knee angle of the initial design and each method's best design.

The curve comes from the objective's documented API (``objectives.mups.diagnostics.curves``: the simulator's
own spring formula, nominal values and knee range), so the figure shows exactly the spring the
simulator applies. Only objectives whose parameters are a subset of
the UPS parameters qualify; parameters a run does not optimise stay at their nominal values.
One figure per problem.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis import style
from objectives.mups.diagnostics import curves

SPRING_PARAMS = curves.PARAM_NAMES


def eligible(params) -> bool:
    """Whether a problem's parameters are all UPS (spring) parameters, so Fig. 1c applies."""
    return bool(params) and set(params) <= set(SPRING_PARAMS)


def full_design(values: dict) -> np.ndarray:
    """(4,) physical design from {param: value}, nominal for the missing ones."""
    return curves.full_design({p: v for p, v in values.items() if p in SPRING_PARAMS})


def initial_design(generations: pd.DataFrame, run_id: str, params) -> np.ndarray:
    """Full physical design of a run's first-generation mean; parameters it does not optimise stay nominal."""
    g = generations[generations["run_id"] == run_id].sort_values("generation")
    first = g.iloc[0]
    return full_design({p: first[f"mean_{p}"] for p in params if f"mean_{p}" in g})


def best_design(row: pd.Series, generations: pd.DataFrame, params) -> np.ndarray:
    """summary.json's best_design, else the last bsf_<p> of generations.csv."""
    if row["best_design"]:
        return full_design(row["best_design"])
    g = generations[generations["run_id"] == row["run_id"]].sort_values("generation")
    last = g.iloc[-1]
    return full_design({p: last[f"bsf_{p}"] for p in params if f"bsf_{p}" in g})


def torque_curve(design: np.ndarray, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Knee angles and spring torque τ_s(q) of a design over the knee range (``curves.spring_torque_curve``)."""
    return curves.spring_torque_curve(design, n=n)


def _best_runs(runs: pd.DataFrame, finals: pd.DataFrame, problem: str) -> pd.DataFrame:
    f = style.select_problem(runs, problem).merge(finals[["run_id", "final_bsf"]], on="run_id")
    f = f.dropna(subset=["final_bsf"]).sort_values(["final_bsf", "path"])
    return f.groupby("label", sort=False).head(1)


def plot_spring(runs: pd.DataFrame, generations: pd.DataFrame, finals: pd.DataFrame, problem: str,
                out_dir: Path, all_runs: pd.DataFrame | None = None) -> style.Written:
    """``runs``: the runs in the statistics; ``all_runs``: the full frame (for colours); ``problem``:
    a problem label (the objective name when nothing else varies)."""
    part = style.select_problem(runs, problem)
    if part.empty:
        raise style.SkipFigure(f"no runs on {problem!r}")
    params = tuple(part["params"].iloc[0])
    if not eligible(params):
        raise style.SkipFigure(f"{problem!r} optimises {params}, not a subset of {SPRING_PARAMS}")
    best = _best_runs(part, finals, problem)
    if best.empty:
        raise style.SkipFigure(f"no finished run with a best design on {problem!r}")
    pal = style.palette(all_runs if all_runs is not None else runs)
    fig, axes = style.new_figure(width=5.6, height=4.0)
    ax = axes[0, 0]
    first = best.sort_values(["seed", "path"]).iloc[0]
    d0 = initial_design(generations, first["run_id"], params)
    q, tau = torque_curve(d0)
    ax.plot(q, tau, color="0.2", ls="--", lw=1.8, label="initial design")
    entries = []
    for _, row in best.sort_values("label", key=lambda s: s.map(list(pal).index)).iterrows():
        d = best_design(row, generations, params)
        q, tau = torque_curve(d)
        ax.plot(q, tau, color=pal[row["label"]].colour, ls=pal[row["label"]].linestyle, lw=1.8,
                label=f"best, {row['label']}")
        entries.append(f"{row['label']} (" + ", ".join(f"{p}={v:.4g}" for p, v in zip(SPRING_PARAMS, d)) + ")")
    ax.set_xlabel(r"knee angle $q$ [rad]")
    ax.set_ylabel(r"spring torque $\tau_s$ [N$\cdot$m]")
    ax.set_xlim(*curves.knee_range())
    style.legend_above(fig, [ax], ncol=2)
    caption = (f"Spring torque vs knee angle on `{problem}` for the initial design ("
               + ", ".join(f"{p}={v:.4g}" for p, v in zip(SPRING_PARAMS, d0))
               + ") and the best design of each method's best run: " + "; ".join(entries)
               + f"; parameters not optimised stay at nominal {tuple(curves.nominal_design().values())} (cf. paper Fig. 1c).")
    return style.save(fig, out_dir, f"spring_{style.stem_name(problem)}", caption)
