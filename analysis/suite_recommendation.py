"""The recommendation ranking of the suite: what each run would hand over to be built, scored.

Each run's ``recommendation.json`` (written by ``python -m surge_bench.robustness``; its keys in
docs/records.md) holds its final best design (and, where the method has one, its final mean)
re-evaluated under a manufacturing tolerance and from held-out starts, read by the one reader of
those files (:func:`analysis.load.load_recommendations`). The ranking takes one number per run,
the best design's mean under the tolerance (:data:`VALUE`), and ranks the entrants of each cell on
its mean exactly as the BSF ranking does (:func:`analysis.suite_ranks.ranks`); the held-out starts' mean
and the final mean's score are shown beside it. Runs without the file have no value; the table says
how many of a cell's runs have one, and a report with none says so instead of a table.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from analysis import load
from analysis.suite_ranks import ranks  # the one ranking rule, on another value

VALUE = "best_f_tolerance_mean"  # the value ranked: the best design's mean under the tolerance
BESIDE = {"best_f_heldout_mean": "heldout", "mean_f_tolerance_mean": "mean_tolerance"}  # shown beside it


def ranking(per_run: pd.DataFrame) -> pd.DataFrame:
    """Per cell and entrant: the mean ± std of the best design under the tolerance (:data:`VALUE`), rank,
    Δ and BH p (as the BSF ranking), ``with_file`` runs that have a score of ``runs``, the tolerance and
    draws the files used, and the means of :data:`BESIDE` (the best design from the held-out starts, the
    final mean under the tolerance: NaN where no run of the entrant has one); empty where no run has a file."""
    scores = load.load_recommendations(per_run[["run_id", "path"]]).set_index("run_id")
    runs = per_run.assign(**{c: per_run["run_id"].map(scores[c]) if len(scores) else np.nan
                             for c in (VALUE, *BESIDE, "tolerance", "draws")})
    runs["recommendation"] = runs[VALUE].astype(float)
    if runs["recommendation"].notna().sum() == 0:
        return pd.DataFrame()
    table_, _ = ranks(runs, value="recommendation")
    agg = runs.groupby(["cell", "entrant"]).agg(
        with_file=("recommendation", "count"), runs=("run_id", "size"),
        **{name: (column, "mean") for column, name in BESIDE.items()},
        tolerance=("tolerance", lambda t: ", ".join(f"{v:g}" for v in sorted(set(t.dropna())))),
        draws=("draws", lambda t: ", ".join(f"{v:g}" for v in sorted(set(t.dropna())))))
    table_ = table_.merge(agg.reset_index(), on=["cell", "entrant"], how="left")
    table_["key"] = VALUE
    return table_
