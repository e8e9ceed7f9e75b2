"""The runs the exports write (:mod:`analysis.export`): each complete run's candidates in evaluation order,
with their exact evaluation index; shared by :mod:`analysis.export_coco` and :mod:`analysis.export_ioh`."""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import load
from surge_bench.records import read_summary


class ExportError(ValueError):
    """Input the export refuses (one line, exit 2)."""


@dataclass
class ExportRun:
    """One complete run as the exports need it: its candidates in evaluation order."""

    path: str
    method: str  # the method's label with its variant, e.g. "CMA-ES" or "SurGE (eta0=0.3)"
    problem: str  # the analysis's problem label
    seed: int
    params: tuple[str, ...]
    info: dict  # summary.json's objective_info (BBOB: function, instance, fopt_raw)
    evaluations: np.ndarray  # (N,) exact evaluation index of each candidate, 1-based, increasing
    fitness: np.ndarray  # (N,) the recorded fitness
    designs: np.ndarray  # (N, n) physical designs
    total: int  # evaluations the run spent (generations.csv's last ``evaluations``)
    bsf: np.ndarray  # (G,) generations.csv's bsf, for checks
    bsf_evaluations: np.ndarray  # (G,) generations.csv's evaluations

    @property
    def dim(self) -> int:
        return len(self.params)

    @property
    def is_bbob(self) -> bool:
        return self.info.get("suite") == "bbob"


def evaluation_index(gens: pd.DataFrame, pop: pd.DataFrame) -> np.ndarray:
    """Exact 1-based evaluation index of each row of ``pop`` (sorted by generation, index).

    Generation g spends E_g − E_{g−1} evaluations (generations.csv's cumulative ``evaluations``) on its
    P_g candidates and E_g − E_{g−1} − P_g other evaluations before them (surrogate rollouts), so candidate
    i of g is evaluation E_{g−1} + (E_g − E_{g−1} − P_g) + i + 1. A population ``evaluation`` column, where
    the records have one, is taken as it is."""
    if "evaluation" in pop:
        return pop["evaluation"].to_numpy(dtype=np.int64)
    ends = gens.set_index("generation")["evaluations"].astype(np.int64)
    starts = ends.shift(1, fill_value=0)
    sizes = pop.groupby("generation").size().reindex(ends.index, fill_value=0)
    overhead = ends - starts - sizes
    if (overhead < 0).any():
        g = int(overhead.index[overhead < 0][0])
        raise ExportError(f"generation {g} has more candidates than evaluations")
    g = pop["generation"].astype(np.int64)
    return (starts.reindex(g).to_numpy() + overhead.reindex(g).to_numpy() + pop["index"].to_numpy(np.int64) + 1)


def collect(dirs) -> tuple[list[ExportRun], list[tuple[str, str]]]:
    """(complete runs under ``dirs`` with their candidates, [(folder, why left out)])."""
    records = load.load(dirs)
    skipped = [(r.path, f"status {r.status}") for r in records.not_selected().itertuples()]
    sel = records.selected()
    gens = dict(tuple(sel.generations.groupby("run_id", sort=False)))
    pops = dict(tuple(sel.population.groupby("run_id", sort=False)))
    runs = []
    for row in sel.runs.itertuples():
        g, p = gens.get(row.run_id), pops.get(row.run_id)
        if g is None or p is None or p.empty:
            skipped.append((row.path, "no population.csv rows"))
            continue
        p = p.sort_values(["generation", "index"], kind="stable")
        params = tuple(row.params)
        try:
            evals = evaluation_index(g, p)
        except ExportError as exc:
            skipped.append((row.path, str(exc)))
            continue
        summary, _ = read_summary(Path(row.path))
        runs.append(ExportRun(
            path=row.path, method=row.label, problem=row.problem, seed=int(row.seed), params=params,
            info=summary.get("objective_info") or {}, evaluations=evals,
            fitness=p["fitness"].to_numpy(dtype=float), designs=p[list(params)].to_numpy(dtype=float),
            total=int(g["evaluations"].iloc[-1]), bsf=g["bsf"].to_numpy(dtype=float),
            bsf_evaluations=g["evaluations"].to_numpy(dtype=np.int64)))
    return runs, skipped


def slug(text: str) -> str:
    """A file-name-safe form of a label: runs of anything but letters, digits, '.', '-' become '_'."""
    return re.sub(r"[^A-Za-z0-9.\-]+", "_", str(text)).strip("_") or "unnamed"
