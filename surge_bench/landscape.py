"""``python -m surge_bench.landscape objective=<2-D objective> grid=32``: landscape + gradient fields.

Evaluates the true objective on a grid x grid mesh over the objective's normalised box (batched),
its surrogate gradient at every point (``Objective.surrogate_batch``) and a central finite
difference of the true objective (documented step ``fd.step`` in normalised units, or the grid
spacing itself with ``fd.method=grid``), and writes ``landscape.csv`` (names in docs/records.md)
and a ``summary.json`` with ``kind: landscape`` into its run directory. Works for any 2-D objective;
value-only objectives get NaN surrogate columns.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from objectives import validate
from objectives.base import Evaluation, NoSurrogateError, Objective
from objectives.space import ConfigError
from surge_bench.cli import hydra_entry
from surge_bench.gradcheck import fd_true_gradients
from surge_bench.provenance import git_commit, versions
from surge_bench.records import now_iso, write_json
from surge_bench.run import instantiate_plugin
from surge_bench.seeding import generators

log = logging.getLogger("surge_bench.landscape")
FD_METHODS = ("step", "grid")


def grid_points(objective: Objective, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ix, iy, X): xy indexing as the original (the first parameter varies along columns)."""
    space = objective.space
    axes = [np.linspace(space.lower[i], space.upper[i], n) for i in range(2)]
    gx, gy = np.meshgrid(*axes, indexing="xy")
    iy, ix = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    return ix.ravel(), iy.ravel(), np.stack([gx.ravel(), gy.ravel()], axis=1)


def evaluate_batched(objective: Objective, X: np.ndarray, batch: int) -> Evaluation:
    """``evaluate_detailed`` over X in chunks of batch designs, joined into one Evaluation."""
    parts = [objective.evaluate_detailed(X[i:i + batch]) for i in range(0, len(X), batch)]
    return Evaluation(np.concatenate([p.fitness for p in parts]), np.concatenate([p.flagged for p in parts]),
                      {k: np.concatenate([p.terms[k] for p in parts]) for k in parts[0].terms},
                      sum((p.reasons for p in parts), []))


def fd_gradient(objective: Objective, X: np.ndarray, f: np.ndarray, n: int, method: str, step: float,
                batch: int) -> np.ndarray:
    """Central finite difference of the TRUE objective, normalised units, (P, 2)."""
    space = objective.space
    if method == "grid":
        F = f.reshape(n, n)  # rows: second parameter, columns: first
        h = [(space.upper[i] - space.lower[i]) / (n - 1) for i in range(2)]
        g_y, g_x = np.gradient(F, h[1], h[0])
        return np.stack([g_x.ravel(), g_y.ravel()], axis=1)
    chunk = max(1, batch // (2 * X.shape[1]))  # gradcheck evaluates 2n probes per design in one call
    return np.concatenate([fd_true_gradients(objective, X[i:i + chunk], step)[0] for i in range(0, len(X), chunk)])


def landscape(cfg: DictConfig, run_dir: Path) -> pd.DataFrame:
    """Evaluate f, the surrogate gradient and a finite-difference gradient on a grid; write the CSV and summary."""
    if cfg.fd.method not in FD_METHODS:
        raise ConfigError(f"fd.method: unknown method {cfg.fd.method!r}; allowed: {', '.join(FD_METHODS)}")
    n = cfg.grid
    if isinstance(n, bool) or not isinstance(n, int) or n < 3:
        raise ConfigError(f"grid: must be an integer >= 3, got {n!r}")
    validate.positive("fd.step", cfg.fd.step)
    validate.integer("batch", cfg.batch, minimum=1)
    objective = instantiate_plugin(cfg.objective, "objective", rng=generators(cfg.seed)["objective"])
    if objective.space.dim != 2:
        raise ConfigError(f"objective: the landscape tool needs a 2-D objective, '{objective.name}' has "
                          f"{objective.space.dim} parameters {list(objective.space.names)}")
    names = objective.space.names
    ix, iy, X = grid_points(objective, n)
    timings = {}
    t = time.perf_counter()
    ev = evaluate_batched(objective, X, cfg.batch)
    timings["evaluate_s"] = time.perf_counter() - t
    t = time.perf_counter()
    try:
        grads = [objective.surrogate_batch(X[i:i + cfg.batch])[1] for i in range(0, len(X), cfg.batch)]
        g_ad = np.concatenate(grads)
    except NoSurrogateError:
        g_ad = np.full_like(X, np.nan)
    timings["surrogate_s"] = time.perf_counter() - t
    t = time.perf_counter()
    g_fd = fd_gradient(objective, X, ev.fitness, n, cfg.fd.method, float(cfg.fd.step), cfg.batch)
    timings["fd_s"] = time.perf_counter() - t
    phys = objective.space.to_physical(X)
    frame = pd.DataFrame({"ix": ix, "iy": iy, names[0]: phys[:, 0], names[1]: phys[:, 1],
                          f"x_{names[0]}": X[:, 0], f"x_{names[1]}": X[:, 1], "objective": ev.fitness})
    for term, values in ev.terms.items():
        frame[f"term_{term}"] = values
    frame["flagged"] = ev.flagged.astype(int)
    for j, p in enumerate(names):
        frame[f"grad_ad_{p}"] = g_ad[:, j]
    for j, p in enumerate(names):
        frame[f"grad_fd_{p}"] = g_fd[:, j]
    run_dir.mkdir(parents=True, exist_ok=True)
    frame.to_csv(run_dir / "landscape.csv", index=False, float_format="%.17g")
    timings["total_s"] = sum(timings.values())
    summary = {"kind": "landscape", "status": "complete", "objective": objective.name, "params": list(names),
               "units": list(objective.space.units), "labels": list(objective.space.labels),
               "grid": n, "fd": {"method": cfg.fd.method, "step": float(cfg.fd.step)}, "timings": timings,
               "n_flagged": int(ev.flagged.sum()), "versions": versions(), "git_commit": git_commit(),
               "end_time": now_iso()}
    write_json(run_dir / "summary.json", summary)
    log.info("landscape %dx%d of %s: evaluate %.1fs, surrogate %.1fs, fd %.1fs -> %s", n, n, objective.name,
             timings["evaluate_s"], timings["surrogate_s"], timings["fd_s"], run_dir)
    return frame


cli = hydra_entry("landscape", landscape)


if __name__ == "__main__":
    cli()
