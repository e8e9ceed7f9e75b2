"""The recommendation ranking of the suite: what each run would hand over to be built, scored.

Each run's ``recommendation.json`` (written by ``python -m surge_bench.robustness``; its keys in
docs/records.md) holds its final best design (and, where the method has one, its final mean)
re-evaluated under a manufacturing tolerance and from held-out starts. The ranking takes one
number per run, the first of :data:`KEYS` (dotted paths into the file) the run's file has, and
ranks the entrants of each cell on its mean exactly as the BSF ranking does
(:func:`analysis.suite_ranks.ranks`). Runs without the file have no value; the table says how many
of a cell's runs have one, and a report with none says so instead of a table.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.suite_ranks import ranks  # the one ranking rule, on another value

FILENAME = "recommendation.json"
# the value ranked, first found: the best design's mean under the tolerance, else its held-out mean
KEYS = ("best.tolerance.mean", "best_design.tolerance.mean", "best.mean", "tolerance.best.mean",
        "best.held_out.mean", "best_design.held_out.mean")


def _flat(node, prefix: str = "") -> dict:
    out = {}
    if isinstance(node, dict):
        for k, v in node.items():
            out.update(_flat(v, f"{prefix}{k}."))
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        out[prefix[:-1]] = float(node)
    return out


def read_values(paths) -> pd.DataFrame:
    """run path -> (value, key) of :data:`KEYS` (NaN, "" where the run has no usable file)."""
    rows = []
    for path in paths:
        value, key = np.nan, ""
        try:
            flat = _flat(json.loads((Path(path) / FILENAME).read_text()))
        except (OSError, ValueError):
            flat = {}
        for k in KEYS:
            if k in flat and np.isfinite(flat[k]):
                value, key = flat[k], k
                break
        rows.append(dict(path=str(path), recommendation=value, recommendation_key=key))
    return pd.DataFrame(rows, columns=["path", "recommendation", "recommendation_key"])


def ranking(per_run: pd.DataFrame) -> pd.DataFrame:
    """Per cell and entrant: the recommendation values' mean ± std, rank, Δ and BH p (as the BSF
    ranking), ``with_file`` runs that have one of ``runs``; empty where no run has a file."""
    values = read_values(per_run["path"])
    runs = per_run.assign(recommendation=values["recommendation"].to_numpy(),
                          recommendation_key=values["recommendation_key"].to_numpy())
    if runs["recommendation"].notna().sum() == 0:
        return pd.DataFrame()
    table_, _ = ranks(runs, value="recommendation")
    counts = runs.groupby(["cell", "entrant"]).agg(with_file=("recommendation", "count"), runs=("run_id", "size"))
    keys = runs[runs["recommendation_key"] != ""].groupby("cell")["recommendation_key"].agg(
        lambda s: ", ".join(sorted(set(s))))
    table_ = table_.merge(counts.reset_index(), on=["cell", "entrant"], how="left")
    table_["key"] = table_["cell"].map(keys)
    return table_
