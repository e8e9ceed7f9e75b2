"""Per-term costs: term A vs term B (e.g. heat vs height tracking) of every candidate evaluated.

Input is population.csv's ``term_<t>`` columns (docs/records.md; MUPS writes heat, mech, height,
speed, fall_penalty). For one run per method (its lowest seed), every candidate that was not
flagged is a small translucent dot; the run's best candidate (lowest fitness) is a large star.
Terms are taken in :func:`analysis.metrics.term_order`; terms that are constant over the drawn
candidates (e.g. a zero weight) are left out; with three or more, the first three give three
panels (A–B, A–C, B–C). Problems with fewer than two varying terms are skipped.
"""
from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import metrics, style

MAX_TERMS = 3


def pick_runs(runs: pd.DataFrame, problem: str) -> pd.DataFrame:
    """One run per method label on the problem: the lowest seed (then path)."""
    part = style.select_problem(runs, problem)
    if part.empty:
        return part
    part = part.assign(_seed=part["seed"].fillna(np.inf)).sort_values(["_seed", "path"])
    return part.groupby("label", sort=False).head(1).drop(columns="_seed")


def varying_terms(candidates: pd.DataFrame, columns) -> list[str]:
    """The ``columns`` whose finite values are not all equal over ``candidates``."""
    out = []
    for c in columns:
        v = pd.to_numeric(candidates[c], errors="coerce").to_numpy(float)
        v = v[np.isfinite(v)]
        if v.size >= 2 and v.max() > v.min():
            out.append(c)
    return out


def _log_axis(values) -> bool:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return bool(v.size) and (v > 0).all() and v.max() / v.min() >= 100


def _name(column: str) -> str:
    return column[len(metrics.TERM_PREFIX):]


def plot_terms(population: pd.DataFrame, runs: pd.DataFrame, problem: str, out_dir: Path,
               all_runs: pd.DataFrame | None = None) -> style.Written:
    """``population``: tidy population frame; ``runs``: the runs in the statistics; ``all_runs``:
    the full frame (for colours); ``problem``: a problem label."""
    picked = pick_runs(runs, problem)
    if picked.empty:
        raise style.SkipFigure(f"no runs on {problem!r}")
    columns = metrics.term_columns(population, picked["run_id"]) if not population.empty else []
    if not columns:
        raise style.SkipFigure(f"no term_<t> columns in population.csv on {problem!r}")
    if len(columns) < 2:
        raise style.SkipFigure(f"only one term_<t> column in population.csv on {problem!r} ({columns[0]})")
    cand = population[population["run_id"].isin(set(picked["run_id"]))]
    flagged = cand["flagged"].fillna(0).astype(bool) if "flagged" in cand else pd.Series(False, index=cand.index)
    ok = cand[~flagged]
    terms = varying_terms(ok, columns)[:MAX_TERMS]
    if len(terms) < 2:
        raise style.SkipFigure(f"fewer than 2 term_<t> columns vary over the candidates on {problem!r}")
    pairs = list(itertools.combinations(terms, 2))
    fig, axes = style.new_figure(1, len(pairs), width=max(5.2, 4.2 * len(pairs)), height=4.2)
    pal = style.palette(all_runs if all_runs is not None else runs)
    best = metrics.best_terms(cand, picked).set_index("run_id")
    order = [label for label in pal if label in set(picked["label"])]
    alpha = float(np.clip(12.0 / np.sqrt(max(len(ok), 1)), 0.12, 0.5))  # fainter the more candidates
    entries = []
    for ax, (a, b) in zip(axes[0], pairs):
        for label in order:
            row = picked[picked["label"] == label].iloc[0]
            st = pal[label]
            c = ok[ok["run_id"] == row["run_id"]]
            ax.scatter(c[a], c[b], s=9, alpha=alpha, color=st.colour, lw=0, rasterized=True)
            if row["run_id"] in best.index:
                bst = best.loc[row["run_id"]]
                ax.scatter([bst[a]], [bst[b]], marker="*", s=190, color=st.colour, edgecolor="black", lw=0.8,
                           zorder=5, label=label)
        for axis, col, setter in (("x", a, ax.set_xscale), ("y", b, ax.set_yscale)):
            if _log_axis(ok[col]):
                setter("log")
        ax.set_xlabel(f"{_name(a)} term" + (" (log)" if ax.get_xscale() == "log" else ""))
        ax.set_ylabel(f"{_name(b)} term" + (" (log)" if ax.get_yscale() == "log" else ""))
    for label in order:
        row = picked[picked["label"] == label].iloc[0]
        seed = "" if row["seed"] != row["seed"] else f"seed {int(row['seed'])}"
        n = int((ok["run_id"] == row["run_id"]).sum())
        entries.append(f"{label} ({seed}, {n} candidates)")
    style.legend_above(fig, axes[0][:1], ncol=min(len(order), 5), title=f"objective: {problem} (★ best design)")
    n_flagged = int(flagged.sum())
    caption = (f"Per-term costs on `{problem}`: " + "; ".join(f"{_name(b)} vs {_name(a)}" for a, b in pairs)
               + " of every candidate of one run per method (dots, translucent) and that run's best design "
               "(★, lowest fitness): " + "; ".join(entries)
               + (f"; {n_flagged} flagged candidates (falls, divergence) left out" if n_flagged else "")
               + ". Table: per-term cost of the best design, mean over seeds, in table.md.")
    return style.save(fig, out_dir, f"terms_{style.stem_name(problem)}", caption)
