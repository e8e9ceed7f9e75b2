"""Paper Fig. 1a: the 2-D objective landscape with surrogate-gradient arrows and population-mean
paths, and the AD vs FD gradient fields side by side.

Input is a landscape record (landscape.csv: physical ``<p>``, normalised ``x_<p>``, ``objective``,
``grad_ad_<p>``, ``grad_fd_<p>``, ``flagged``). Gradients are w.r.t. the normalised coordinates,
so an arrow shows −∇/‖∇‖ as the step an optimiser in normalised space would take, drawn on the
physical axes (step d_i = −g_i · nominal_i), with every arrow the same length on screen.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib import patheffects

from analysis import style
from analysis.load import Landscape
from objectives.vectors import cosine_rows

LEVELS = 20
MAX_ARROWS_PER_AXIS = 16
CMAP = "viridis"


def _grid(land: Landscape):
    """(X, Y, Z) meshes for contourf when the records form a full ix × iy grid, else None."""
    f, (p0, p1) = land.frame, land.params
    if not {"ix", "iy"} <= set(f.columns):
        return None
    z = f.pivot_table(index="iy", columns="ix", values="objective", aggfunc="mean")
    if z.isna().to_numpy().any():
        return None
    xs = f.groupby("ix")[p0].mean().reindex(z.columns).to_numpy(float)
    ys = f.groupby("iy")[p1].mean().reindex(z.index).to_numpy(float)
    X, Y = np.meshgrid(xs, ys)
    return X, Y, z.to_numpy(float)


def _levels(f: pd.DataFrame):
    """Contour levels over the unflagged designs' range (a few falls' penalties would otherwise take the
    whole colour scale; flagged designs are marked × and coloured as the top level)."""
    ok = ~f["flagged"].astype(bool) if "flagged" in f else np.ones(len(f), bool)
    z = f["objective"].to_numpy(float)[ok.to_numpy() if hasattr(ok, "to_numpy") else ok]
    z = z[np.isfinite(z)]
    if z.size < 2 or np.ptp(z) == 0:
        return LEVELS
    return np.linspace(z.min(), z.max(), LEVELS + 1)


def _contour(ax, land: Landscape, alpha: float = 1.0):
    f, (p0, p1) = land.frame, land.params
    grid = _grid(land)
    levels = _levels(f)
    extend = "neither" if isinstance(levels, int) else "max"
    if grid is not None:
        cs = ax.contourf(*grid, levels=levels, cmap=CMAP, alpha=alpha, extend=extend)
    else:
        cs = ax.tricontourf(f[p0].to_numpy(float), f[p1].to_numpy(float), f["objective"].to_numpy(float),
                            levels=levels, cmap=CMAP, alpha=alpha, extend=extend)
    if "flagged" in f and f["flagged"].astype(bool).any():
        bad = f[f["flagged"].astype(bool)]
        ax.scatter(bad[p0], bad[p1], marker="x", s=10, c="0.85", lw=0.6, label="_flagged")
    ax.set_xlabel(style.param_label(p0))
    ax.set_ylabel(style.param_label(p1))
    ax.set_xlim(f[p0].min(), f[p0].max())
    ax.set_ylim(f[p1].min(), f[p1].max())
    return cs


def _subsample(f: pd.DataFrame) -> pd.DataFrame:
    if not {"ix", "iy"} <= set(f.columns):
        return f
    step = max(1, int(np.ceil(max(f["ix"].nunique(), f["iy"].nunique()) / MAX_ARROWS_PER_AXIS)))
    return f[(f["ix"] % step == step // 2) & (f["iy"] % step == step // 2)]


def _arrows(ax, land: Landscape, kind: str, colour: str = "white") -> float:
    """Quiver of −∇/‖∇‖ (``grad_<kind>_<p>``); returns the arrow length in axis fractions."""
    f, (p0, p1) = _subsample(land.frame), land.params
    g0, g1 = f[f"grad_{kind}_{p0}"].to_numpy(float), f[f"grad_{kind}_{p1}"].to_numpy(float)
    nom0 = (f[p0] / f[f"x_{p0}"]).to_numpy(float)
    nom1 = (f[p1] / f[f"x_{p1}"]).to_numpy(float)
    span0 = land.frame[p0].max() - land.frame[p0].min()
    span1 = land.frame[p1].max() - land.frame[p1].min()
    u, v = -g0 * nom0 / span0, -g1 * nom1 / span1  # physical step in axis fractions
    norm = np.hypot(u, v)
    ok = np.isfinite(norm) & (norm > 0)
    n_axis = max(f["ix"].nunique(), f["iy"].nunique()) if "ix" in f else np.sqrt(len(f))
    length = 0.55 / max(n_axis, 1)
    u, v = u[ok] / norm[ok] * length * span0, v[ok] / norm[ok] * length * span1
    ax.quiver(f[p0].to_numpy(float)[ok], f[p1].to_numpy(float)[ok], u, v, angles="xy", scale_units="xy",
              scale=1.0, color=colour, width=0.004, headwidth=3.5, headlength=4, alpha=0.9)
    return length


def has_gradients(land: Landscape, kind: str) -> bool:
    """Columns present and not all NaN (value-only objectives write NaN surrogate columns)."""
    cols = [f"grad_{kind}_{p}" for p in land.params]
    return all(c in land.frame for c in cols) and bool(np.isfinite(land.frame[cols].to_numpy(float)).any())


def _landscape_problem(same: pd.DataFrame, land: Landscape) -> pd.DataFrame:
    """The runs of ``same`` on the problem the landscape was computed for: those whose differing
    ``objective.*`` values the landscape's config shares; else the first problem in sort order."""
    if "problem" not in same or same["problem"].nunique() < 2:
        return same
    cfg = land.config or {}

    def matches(problem_config) -> bool:
        items = (problem_config or {}).items()
        known = [(k, v) for k, v in items if f"objective.{k}" in cfg]
        return bool(known) and all(cfg[f"objective.{k}"] == v for k, v in known)

    hit = same[same["problem_config"].map(matches)] if "problem_config" in same else same.iloc[0:0]
    if not hit.empty and hit["problem"].nunique() == 1:
        return hit
    first = min(zip(same["objective"], same["problem_variant"], same["problem"]),
                key=lambda t: style.problem_sort_key(t[0], t[1]))[2]
    return same[same["problem"] == first]


def pick_path_runs(runs: pd.DataFrame, land: Landscape, methods=None) -> list[str]:
    """One run per method on the landscape's objective (or, if the landscape does not name one,
    any objective over exactly its two parameters): the lowest seed of the first variant, on one
    problem (the landscape's own, when its config names the differing ``objective.*`` values).

    ``methods``: optimizer config names to draw, in that order; None: every method with a run
    there, in display order (optimizer YAML ``display.order``)."""
    same = runs[runs["objective"] == land.objective] if land.objective else runs.iloc[0:0]
    if same.empty:
        same = runs[runs["params"].map(lambda p: tuple(p) in (land.params, land.params[::-1]))]
    if same.empty:
        return []
    same = _landscape_problem(same, land)
    if methods is None:
        methods = sorted(set(same["method"]), key=style.method_rank)
    picked = []
    for method in methods:
        m = same[same["method"] == method]
        if m.empty:
            continue
        m = m[m["variant"] == sorted(m["variant"].unique(), key=lambda v: style.sort_key(method, v))[0]]
        picked.append(m.sort_values(["seed", "path"]).iloc[0]["run_id"])
    return picked


def _paths(ax, generations: pd.DataFrame, runs: pd.DataFrame, run_ids, params, pal) -> list[str]:
    p0, p1 = params
    drawn = []
    halo = [patheffects.withStroke(linewidth=3.2, foreground="white")]
    for run_id in run_ids:
        row = runs[runs["run_id"] == run_id].iloc[0]
        g = generations[generations["run_id"] == run_id].sort_values("generation")
        if g.empty or f"mean_{p0}" not in g or f"mean_{p1}" not in g:
            continue
        st = pal[row["label"]]
        x, y = g[f"mean_{p0}"].to_numpy(float), g[f"mean_{p1}"].to_numpy(float)
        seed = "" if row["seed"] != row["seed"] else f", seed {int(row['seed'])}"
        ax.plot(x, y, color=st.colour, lw=1.8, marker=".", ms=5, path_effects=halo, label=f"{row['label']}{seed}")
        ax.plot(x[0], y[0], marker="o", ms=8, mfc="white", mec=st.colour, mew=2, ls="none")
        ax.plot(x[-1], y[-1], marker="*", ms=13, color=st.colour, mec="white", mew=0.8, ls="none")
        drawn.append(f"{row['label']}{seed}")
    return drawn


def plot_landscape(land: Landscape, generations: pd.DataFrame, runs: pd.DataFrame, out_dir: Path,
                   all_runs: pd.DataFrame | None = None, suffix: str = "") -> style.Written:
    """Filled contour (20 levels), −∇/‖∇‖ arrows of the surrogate gradient, and mean paths.

    ``runs``: the runs to pick the paths from; ``all_runs``: the full frame (for colours)."""
    fig, axes = style.new_figure(width=5.6, height=4.8)
    ax = axes[0, 0]
    cs = _contour(ax, land)
    fig.colorbar(cs, ax=ax, label="objective")
    arrows = has_gradients(land, "ad")
    if arrows:
        _arrows(ax, land, "ad")
    pal = style.palette(all_runs if all_runs is not None else runs)
    drawn = _paths(ax, generations, runs, pick_path_runs(runs, land), land.params, pal)
    if drawn:
        ax.plot([], [], marker="o", mfc="white", mec="0.3", ls="none", label="start")
        ax.plot([], [], marker="*", ms=11, color="0.3", ls="none", label="end")
        style.legend_above(fig, [ax], ncol=2)
    name = land.objective or "landscape"
    caption = (f"Objective landscape of `{name}` over ({', '.join(land.params)}) from `{land.path}` "
               f"({LEVELS}-level filled contour"
               + ("; white arrows: −∇/‖∇‖ of the surrogate gradient, normalised coordinates" if arrows else
                  "; no surrogate gradient recorded")
               + ("; population-mean paths of " + ", ".join(drawn) + ", ○ start, ★ end" if drawn else
                  "; no optimisation run on this objective to overlay")
               + ") (cf. paper Fig. 1a).")
    return style.save(fig, out_dir, f"landscape_{style.safe_name(name)}{suffix}", caption)


def plot_gradient_fields(land: Landscape, out_dir: Path, suffix: str = "") -> style.Written:
    """AD (surrogate) and FD (true objective) gradient directions over the same contour."""
    missing = [k for k in ("ad", "fd") if not has_gradients(land, k)]
    if missing:
        raise style.SkipFigure(f"{land.path / 'landscape.csv'} has no grad_{'/'.join(missing)}_<p> columns")
    fig, axes = style.new_figure(1, 2, width=9.6, height=4.2, sharey=True)
    cos = cosine_similarity(land)
    for ax, kind, title in zip(axes[0], ("ad", "fd"), ("surrogate gradient (AD)", "finite difference (FD)")):
        cs = _contour(ax, land, alpha=0.75)
        _arrows(ax, land, kind)
        ax.set_title(title, fontsize="medium")
    axes[0, 1].set_ylabel("")
    fig.colorbar(cs, ax=axes[0].tolist(), label="objective", shrink=0.9)
    med = float(np.nanmedian(cos)) if np.isfinite(cos).any() else float("nan")
    fig.suptitle(f"{land.objective or 'landscape'}: median cos(AD, FD) = {med:.2f}", fontsize="medium")
    name = land.objective or "landscape"
    caption = (f"Gradient fields on `{name}` over ({', '.join(land.params)}): −∇/‖∇‖ of the surrogate "
               f"gradient (left) and of a finite-difference gradient of the true objective (right), "
               f"normalised coordinates, over the objective contour; median cosine similarity {med:.2f}.")
    return style.save(fig, out_dir, f"gradient_fields_{style.safe_name(name)}{suffix}", caption)


def cosine_similarity(land: Landscape) -> np.ndarray:
    """Per grid point cos(∇_AD, ∇_FD) (NaN where either is zero or missing)."""
    f, ps = land.frame, land.params
    a = np.stack([f[f"grad_ad_{p}"].to_numpy(float) for p in ps], axis=1)
    b = np.stack([f[f"grad_fd_{p}"].to_numpy(float) for p in ps], axis=1)
    return cosine_rows(a, b)
