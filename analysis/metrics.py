"""Statistics as pure functions of the tidy frames (no files, no plotting).

Definitions (the paper's, Sec. V):
- BSF: best-so-far fitness, the ``bsf`` column of generations.csv; curves are aggregated over
  the runs (seeds) of a group per generation: mean, std (sample, ddof = 1), median, IQR.
- Population gap L̄ − L*: the final generation's mean fitness minus the final best-so-far.
  Undefined (NaN) for a run whose final generation has fewer than 2 candidates in
  population.csv (GD evaluates one design per generation; the paper prints "---").
- Time/Iter: per run the median ``time_s`` over generations, then the median over runs (the same
  for ``time_grad_s`` and ``time_eval_s``).
- Final BSF: mean ± std over runs, a percentile bootstrap 95 % CI of the mean (fixed-seed
  ``numpy.random.Generator``, so reports are reproducible) and a two-sided Mann–Whitney rank-sum
  p-value against the baseline (CMA-ES) of the same objective.
- Evaluations-to-target (COCO-style ECDF): see :func:`ecdf_targets`.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

GROUP = ["objective", "method", "variant", "label"]


def _with_groups(frame: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    return frame.merge(runs[["run_id"] + GROUP], on="run_id", how="inner")


# ---------------------------------------------------------------- small statistics


def bootstrap_ci(values, n_boot: int = 10_000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap CI of the mean; (nan, nan) for fewer than 2 finite values."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 2:
        return (np.nan, np.nan)
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(n_boot, x.size))].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    lo, hi = np.quantile(means, [alpha, 1.0 - alpha])
    return (float(lo), float(hi))


def rank_sum_p(x, y) -> float:
    """Two-sided Mann–Whitney U p-value; NaN when either side has fewer than 2 values."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    if x.size < 2 or y.size < 2:
        return np.nan
    return float(stats.mannwhitneyu(x, y, alternative="two-sided").pvalue)


# ---------------------------------------------------------------- per run


def run_finals(generations: pd.DataFrame, population: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per run: final_bsf, start_bsf, final_gap, evaluations, generations, time medians."""
    cols = ["run_id", "final_bsf", "start_bsf", "final_gap", "evaluations", "generations",
            "time_s", "time_grad_s", "time_eval_s"]
    if generations.empty:
        return pd.DataFrame(columns=cols)
    g = generations.sort_values(["run_id", "generation"])
    last = g.groupby("run_id", sort=False).tail(1).set_index("run_id")
    first = g.groupby("run_id", sort=False).head(1).set_index("run_id")
    out = pd.DataFrame(index=last.index)
    out["final_bsf"] = last["bsf"].astype(float)
    out["start_bsf"] = first["bsf"].astype(float)
    out["final_gap"] = (last["pop_mean_fitness"].astype(float) - last["bsf"].astype(float)
                        if "pop_mean_fitness" in last else np.nan)
    out["evaluations"] = last["evaluations"].astype(float) if "evaluations" in last else np.nan
    out["generations"] = g.groupby("run_id")["generation"].count()
    for col in ("time_s", "time_grad_s", "time_eval_s"):
        out[col] = g.groupby("run_id")[col].median() if col in g else np.nan
    if population is not None and not population.empty:
        final_gen = last["generation"]
        p = population.merge(final_gen.rename("final_generation"), left_on="run_id", right_index=True)
        sizes = p[p["generation"] == p["final_generation"]].groupby("run_id").size()
        sizes = sizes.reindex(out.index).fillna(0)
        out.loc[sizes < 2, "final_gap"] = np.nan
    return out.reset_index()[cols]


# ---------------------------------------------------------------- per group


def _aggregate(frame: pd.DataFrame, keys: list[str], value: str) -> pd.DataFrame:
    grouped = frame.groupby(keys, sort=False)[value]
    return grouped.agg(
        n="count",
        mean="mean",
        std=lambda v: v.std(ddof=1),
        median="median",
        q25=lambda v: v.quantile(0.25),
        q75=lambda v: v.quantile(0.75),
    ).reset_index()


def bsf_curves(generations: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Per group and generation: n, mean, std, median, q25, q75 of the BSF over runs."""
    g = _with_groups(generations, runs)
    if g.empty:
        return pd.DataFrame(columns=GROUP + ["generation", "n", "mean", "std", "median", "q25", "q75"])
    return _aggregate(g, GROUP + ["generation"], "bsf")


def param_curves(generations: pd.DataFrame, runs: pd.DataFrame, params, prefix: str = "mean_") -> pd.DataFrame:
    """Long frame: group, generation, param, n, mean, std, ... of ``<prefix><param>`` over runs."""
    g = _with_groups(generations, runs)
    cols = [f"{prefix}{p}" for p in params if f"{prefix}{p}" in g]
    if g.empty or not cols:
        return pd.DataFrame(columns=GROUP + ["generation", "param", "n", "mean", "std", "median", "q25", "q75"])
    long = g.melt(id_vars=GROUP + ["generation"], value_vars=cols, var_name="param", value_name="value")
    long["param"] = long["param"].str.slice(len(prefix))
    return _aggregate(long.dropna(subset=["value"]), GROUP + ["param", "generation"], "value")


def summarise(runs: pd.DataFrame, finals: pd.DataFrame, baseline: str = "cmaes",
              n_boot: int = 10_000, seed: int = 0) -> pd.DataFrame:
    """One row per group: the paper's Table II numbers plus seeds, CI, p-value, evaluations."""
    f = _with_groups(finals, runs)
    rows = []
    for key, part in f.groupby(GROUP, sort=False):
        objective = key[0]
        base = f[(f["objective"] == objective) & (f["method"] == baseline)]
        if not base.empty:  # a baseline with variants: the same variant if it has one, else its first
            variants = set(base["variant"])
            base = base[base["variant"] == (key[2] if key[2] in variants else sorted(variants)[0])]
        is_base = key[1] == baseline
        lo, hi = bootstrap_ci(part["final_bsf"], n_boot=n_boot, seed=seed)
        gaps = part["final_gap"].dropna()
        rows.append(dict(
            zip(GROUP, key),
            seeds=int(part["final_bsf"].notna().sum()),
            bsf_mean=part["final_bsf"].mean(),
            bsf_std=part["final_bsf"].std(ddof=1),
            bsf_ci_lo=lo,
            bsf_ci_hi=hi,
            gap_mean=gaps.mean() if len(gaps) else np.nan,
            time_s=part["time_s"].median(),
            time_grad_s=part["time_grad_s"].median(),
            time_eval_s=part["time_eval_s"].median(),
            evaluations=part["evaluations"].median(),
            p_value=np.nan if (is_base or base.empty) else rank_sum_p(part["final_bsf"], base["final_bsf"]),
        ))
    return pd.DataFrame(rows)


# ---------------------------------------------------------------- fixed-target view (ECDF)

TARGET_EXPONENTS = (-0.5, -1.0, -1.5, -2.0, -2.5, -3.0)


def ecdf_targets(finals: pd.DataFrame, runs: pd.DataFrame, exponents=TARGET_EXPONENTS) -> dict[str, np.ndarray]:
    """Targets per objective: f_best + (f_start − f_best) · 10^k.

    f_best is the lowest final BSF of all runs on the objective (pooled over methods), f_start
    the median generation-0 BSF. Objectives have arbitrary offsets and scales, so targets are set
    relative to the range the runs covered: k = −0.5 is "about two thirds of the way from the
    start to the best found", k = −3 is "within 0.1 % of that range of the best found".
    """
    f = _with_groups(finals, runs)
    out = {}
    for objective, part in f.groupby("objective", sort=True):
        best, start = part["final_bsf"].min(), part["start_bsf"].median()
        span = start - best
        if not np.isfinite(span) or span <= 0:
            out[objective] = np.array([best])
        else:
            out[objective] = best + span * 10.0 ** np.asarray(exponents, dtype=float)
    return out


def evaluations_to_target(generations: pd.DataFrame, runs: pd.DataFrame, targets: dict) -> pd.DataFrame:
    """One row per (run, target): evaluations when bsf first reached the target (inf if never),
    and the run's budget (its final evaluations)."""
    g = _with_groups(generations, runs).sort_values(["run_id", "generation"])
    rows = []
    for run_id, part in g.groupby("run_id", sort=False):
        objective = part["objective"].iloc[0]
        bsf = part["bsf"].to_numpy(float)
        evals = part["evaluations"].to_numpy(float)
        for target in targets.get(objective, []):
            hit = np.flatnonzero(bsf <= target)
            rows.append(dict(
                run_id=run_id, **{k: part[k].iloc[0] for k in GROUP}, target=float(target),
                evaluations=float(evals[hit[0]]) if hit.size else np.inf, budget=float(evals[-1]),
            ))
    return pd.DataFrame(rows, columns=["run_id"] + GROUP + ["target", "evaluations", "budget"])


def ecdf(hits: pd.DataFrame) -> pd.DataFrame:
    """Per group: a step curve (evaluations, fraction of (run, target) pairs reached by then)."""
    rows = []
    for key, part in hits.groupby(GROUP, sort=False):
        total = len(part)
        reached = np.sort(part["evaluations"].to_numpy(float))
        reached = reached[np.isfinite(reached)]
        xs, counts = np.unique(reached, return_counts=True)
        frac = np.cumsum(counts) / total
        budget = float(part["budget"].max())
        for x, y in zip(xs, frac):
            rows.append(dict(zip(GROUP, key), evaluations=float(x), fraction=float(y), budget=budget))
        if not len(xs):
            rows.append(dict(zip(GROUP, key), evaluations=np.nan, fraction=0.0, budget=budget))
    return pd.DataFrame(rows, columns=GROUP + ["evaluations", "fraction", "budget"])
