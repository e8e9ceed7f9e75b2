"""What the robust score and the recommendation scores share (:mod:`surge_bench.robustness`,
:mod:`surge_bench.recommendation`): the runs to score (:func:`find_targets`) and the common random
perturbations of a design (:func:`perturbations`, :func:`perturbed_designs`)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from objectives.space import DesignSpace
from surge_bench.records import find_record_dirs, read_config, read_summary, upgrade_objective


def perturbations(dim: int, k: int, seed: int) -> np.ndarray:
    """z_1..z_K (K, n) ~ N(0, I): the same for every run of dimension n (common random numbers)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed))).standard_normal((int(k), int(dim)))


def perturbed_designs(space: DesignSpace, x: np.ndarray, z: np.ndarray, sigma: float) -> np.ndarray:
    """Π(x + σ z_k) for every row of z, projected onto the box."""
    return space.clip(np.asarray(x, dtype=float)[None, :] + float(sigma) * np.asarray(z, dtype=float))


@dataclass
class Target:
    """One run to score: its folder, best design and the objective config that produced it."""

    path: Path
    best_x: np.ndarray
    recorded_bsf: float | None
    objective_cfg: dict
    label: str


def find_targets(paths) -> tuple[list[Target], list[tuple[str, str]]]:
    """(runs to score, [(folder, why skipped)]) under ``paths``: complete optimisation runs with a
    best design and a recorded objective config; other tools' records and unfinished runs are skipped."""
    run_dirs, _ = find_record_dirs(paths)
    targets, skipped = [], []
    for run_dir in run_dirs:
        summary, problem = read_summary(run_dir)
        if problem:
            skipped.append((str(run_dir), problem))
            continue
        if summary.get("kind", "run") != "run":
            skipped.append((str(run_dir), f"a '{summary.get('kind')}' record, not an optimisation run"))
            continue
        if summary.get("status") != "complete":
            skipped.append((str(run_dir), f"status {summary.get('status')!r}, not complete"))
            continue
        cfg = read_config(run_dir)
        if not isinstance(cfg.get("objective"), dict) or not summary.get("best_x"):
            skipped.append((str(run_dir), "no best_x in summary.json or no objective in .hydra/config.yaml"))
            continue
        label = f"{summary.get('optimizer')}/{summary.get('objective')} seed {summary.get('seed')}"
        targets.append(Target(path=Path(run_dir), best_x=np.asarray(summary["best_x"], dtype=float),
                              recorded_bsf=summary.get("final_bsf"), objective_cfg=upgrade_objective(cfg["objective"]),
                              label=label))
    return targets, skipped
