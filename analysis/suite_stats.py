"""Intervals of the suite protocol: bootstrapped ERT, ECDF bands, the IQM leaderboard.

- **ERT** (COCO's expected running time, :func:`cocopp.toolsstats.sp`): the evaluations all runs
  spent until they reached the target or their budget, over the successes (inf: none). Its 10–90 %
  interval is COCO's bootstrap of it (:func:`cocopp.toolsstats.draw` with ``func=sp``: the runs
  resampled with replacement, the ERT of each resample; percentiles by
  :func:`cocopp.toolsstats.prctile`), here vectorised over the resamples: ``draw`` loops in Python
  (0.2 s per 1,000 resamples and cell, minutes for a suite); :func:`bootstrap_ert` gives the same
  values as ``draw`` from the same ``np.random`` state (tests/test_suite.py), and
  :func:`ert_points` / :func:`ert_intervals` the same numbers as :func:`ert_point` /
  :func:`ert_interval` for every cell, target and entrant at once (every group of n runs resampled by
  the same n-run draw, one numpy pass per chunk of groups instead of a Python loop per group).
- **ECDF bands**: the runs resampled with replacement within each problem (stratified), the ECDF
  of each resample read on a grid of evaluations; 10–90 % of those.
- **IQM leaderboard** (Agarwal et al. 2021, rliable): per entrant the interquartile mean
  (:func:`rliable.metrics.aggregate_iqm`) of its runs' scores over the problems, with a stratified
  bootstrap (runs resampled within each problem) 10–90 % interval. The bootstrap is written here
  because ``rliable.library`` fails to import with the installed ``arch`` and pandas 3 (a
  ``TypeError`` in ``arch.univariate.base``); the statistic is rliable's own.
"""
from __future__ import annotations

import functools
import warnings

import numpy as np
import pandas as pd
from scipy import stats

PERCENTILES = (10, 90)
INSTALL = "pip install -e '.[suite]'"  # cocopp, rliable, autorank


@functools.cache
def toolsstats():
    """cocopp.toolsstats, imported on first use (the ``suite`` extra; its import looks for cocopp's
    online data archive and warns offline: silenced)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from cocopp import toolsstats as ts
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(f"the suite statistics need cocopp: {INSTALL}") from exc
    return ts


def _iqm(m: np.ndarray) -> float:
    try:
        from rliable import metrics as rl_metrics
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(f"the suite leaderboard needs rliable: {INSTALL}") from exc
    return float(rl_metrics.aggregate_iqm(m))
N_BOOT = 1000  # resamples of the ERT and ECDF bootstraps


def ert_point(spent: np.ndarray, reached: np.ndarray) -> float:
    """COCO's ERT of one (cell, entrant, target): :func:`cocopp.toolsstats.sp`."""
    return float(toolsstats().sp(np.asarray(spent, float), issuccessful=np.asarray(reached, bool))[0])


def resample_indices(n: int, n_boot: int = N_BOOT, seed: int = 0) -> np.ndarray:
    """(n_boot, n) run indices, drawn as :func:`cocopp.toolsstats.draw` draws them (``randint(n, size=n)``
    per resample) from ``np.random.RandomState(seed)``."""
    rs = np.random.RandomState(seed)
    return rs.randint(n, size=(int(n_boot), int(n)))


def bootstrap_ert(spent, reached, idx: np.ndarray) -> np.ndarray:
    """The ERT of every resample (rows of ``idx``), sorted (inf where a resample has no success)."""
    spent, reached = np.asarray(spent, float), np.asarray(reached, bool)
    sums = spent[idx].sum(axis=1)
    succ = reached[idx].sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        values = np.where(succ > 0, sums / np.maximum(succ, 1), np.inf)
    return np.sort(values)


def ert_interval(spent, reached, idx: np.ndarray, percentiles=PERCENTILES) -> tuple[float, float]:
    """(lo, hi) percentiles of :func:`bootstrap_ert` by :func:`cocopp.toolsstats.prctile`."""
    values = bootstrap_ert(spent, reached, idx)
    lo, hi = toolsstats().prctile(list(values), list(percentiles), issorted=True)
    return float(lo), float(hi)


def ert_points(spent: np.ndarray, reached: np.ndarray) -> np.ndarray:
    """COCO's ERT (:func:`cocopp.toolsstats.sp`) of every row of (groups, runs) matrices without NaN:
    the sum over the runs of the evaluations spent over the successes (inf: none)."""
    spent, reached = np.asarray(spent, float), np.asarray(reached, bool)
    succ = reached.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(succ > 0, spent.sum(axis=1) / np.maximum(succ, 1), np.inf)


def prctile_sorted(x: np.ndarray, p: float) -> np.ndarray:
    """:func:`cocopp.toolsstats.prctile` of every row of ``x`` (sorted rows without NaN), row-wise:
    the same interpolation (by proximity where a neighbour is infinite) and the same arithmetic."""
    n = float(x.shape[1])
    i = -0.5 + (p / 100.0) * n
    ilow, ihigh = int(np.floor(i)), int(np.ceil(i))
    if i <= 0:
        return x[:, 0].copy()
    if i >= n - 1:
        return x[:, -1].copy()
    if ilow == ihigh:
        return x[:, ilow].copy()
    a, b = x[:, ilow], x[:, ihigh]
    near = b if ihigh - i <= 0.5 else a
    with np.errstate(invalid="ignore"):
        linear = (ihigh - i) * a + (i - ilow) * b
    return np.where(np.isfinite(a) & np.isfinite(b), linear, near)


def ert_intervals(spent, reached, idx: np.ndarray, percentiles=PERCENTILES,
                  chunk_elements: int = 4_000_000) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ert_interval` of every row of (groups, runs) matrices without NaN, all resampled by the
    same ``idx`` (n_boot, runs): identical values, one numpy pass per chunk of groups."""
    spent, reached = np.asarray(spent, float), np.asarray(reached, bool)
    groups = spent.shape[0]
    lo, hi = np.empty(groups), np.empty(groups)
    step = max(1, chunk_elements // max(1, idx.size))
    for start in range(0, groups, step):
        rows = slice(start, start + step)
        g = len(spent[rows])
        # (groups x n_boot, runs) summed along its rows: each resample's sum in bootstrap_ert's order
        sums = spent[rows][:, idx].reshape(g * idx.shape[0], idx.shape[1]).sum(axis=1).reshape(g, idx.shape[0])
        succ = reached[rows][:, idx].sum(axis=2)
        with np.errstate(divide="ignore", invalid="ignore"):
            values = np.where(succ > 0, sums / np.maximum(succ, 1), np.inf)
        values.sort(axis=1)
        lo[rows], hi[rows] = (prctile_sorted(values, p) for p in percentiles)
    return lo, hi


def ecdf_band(reached_at: np.ndarray, problem_codes: np.ndarray, weights_per_problem: int, n_boot: int = N_BOOT,
              seed: int = 0, percentiles=PERCENTILES) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of the ECDF on a grid: ``reached_at`` is (runs, grid), each run's fraction of its
    problem's targets reached by each grid point; runs resampled within each problem, every problem
    weighted equally (``weights_per_problem``: the number of problems)."""
    rng = np.random.default_rng(seed)
    curves = np.zeros((n_boot, reached_at.shape[1]))
    for code in np.unique(problem_codes):
        rows = np.flatnonzero(problem_codes == code)
        pick = rows[rng.integers(0, len(rows), size=(n_boot, len(rows)))]
        curves += reached_at[pick].mean(axis=1) / weights_per_problem
    lo, hi = np.percentile(curves, percentiles, axis=0)
    return lo, hi


def iqm_interval(scores: dict[str, np.ndarray], n_boot: int = 2000, seed: int = 0,
                 percentiles=PERCENTILES) -> pd.DataFrame:
    """entrant -> IQM of its (runs, problems) score matrix and the stratified-bootstrap interval."""
    rng = np.random.default_rng(seed)
    rows = []
    for entrant, m in scores.items():
        m = np.asarray(m, float)
        point = _iqm(m)
        n, k = m.shape
        pick = rng.integers(0, n, size=(n_boot, n, k))  # runs resampled within each problem (column)
        boot = m[pick, np.arange(k)[None, None, :]]
        values = stats.trim_mean(boot.reshape(n_boot, -1), 0.25, axis=1)  # aggregate_iqm, per resample
        lo, hi = np.percentile(values, percentiles)
        rows.append(dict(entrant=entrant, iqm=point, iqm_lo=float(lo), iqm_hi=float(hi), runs=n, problems=k))
    return pd.DataFrame(rows, columns=["entrant", "iqm", "iqm_lo", "iqm_hi", "runs", "problems"])
