"""Statistics as pure functions of the tidy frames (no files, no plotting).

Definitions (the paper's, Sec. V):
- BSF: best-so-far fitness, the ``bsf`` column of generations.csv; curves are aggregated over
  the runs (seeds) of a group per generation: mean, std (sample, ddof = 1), median, IQR.
- Population gap L̄ − L*: the final generation's mean fitness minus the final best-so-far.
  Undefined (NaN) for a run whose final generation has fewer than 2 candidates in
  population.csv (GD evaluates one design per generation; the paper prints "---").
- Time/Iter: per run the median ``time_s`` over generations, then the median over runs (the same
  for ``time_grad_s`` and ``time_eval_s``).
- Final BSF: mean ± std over runs (std exactly 0 for identical values), a BCa bootstrap 95 % CI
  of the mean (``scipy.stats.bootstrap``, fixed-seed generator, so reports are reproducible), a
  two-sided Mann–Whitney rank-sum p-value against the baseline (CMA-ES) on the same problem and
  its Benjamini–Hochberg adjustment over the report (``scipy.stats.false_discovery_control``).
  With n seeds per side the smallest possible p is 2 / C(2n, n) (:func:`min_rank_sum_p`).
- Bold in tables: :func:`not_worse_than_best` (the best and every method not significantly
  different from it, BH-adjusted Mann–Whitney), only for :data:`LOWER_IS_BETTER` columns.
- Evaluations-to-target (COCO-style ECDF): see :func:`ecdf_targets` (targets per problem).
- BSF vs evaluations: :func:`bsf_vs_evaluations` (each run's BSF as a step function of its
  cumulative evaluations, aggregated on the union of the group's evaluation counts).
- Problem sweeps: :func:`problem_sweeps` / :func:`bias_points` (final BSF, median and IQR over
  seeds, against a single numeric ``objective.*`` key that varies, e.g. the surrogate angle).
- Per-term costs: :func:`term_columns`, :func:`best_terms` (the ``term_<t>`` columns of each
  run's best candidate) and :func:`term_summary` (their mean over seeds).

Everything is grouped by :data:`GROUP`: a *problem* (objective plus the ``objective.*`` keys
that differ, see :mod:`analysis.load`) and a method *label* (method plus its variant). Runs
frames without a ``problem`` column (hand-made ones) use the objective as the problem.
"""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from analysis import naming

GROUP = ["objective", "problem", "method", "variant", "label"]


def with_problem(runs: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with a ``problem`` column (the objective where the frame has none)."""
    if "problem" in runs:
        return runs
    return runs.assign(problem=runs["objective"])


def _with_groups(frame: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    return frame.merge(with_problem(runs)[["run_id"] + GROUP], on="run_id", how="inner")


def run_budgets(runs: pd.DataFrame) -> pd.Series:
    """Each run's budget (aligned with ``runs``): planned generations, generations done where none was
    planned (records without a plan: what they ran); NaN where a record has neither."""
    planned = pd.to_numeric(runs["generations_planned"], errors="coerce") if "generations_planned" in runs \
        else pd.Series(np.nan, index=runs.index)
    done = pd.to_numeric(runs["generations_done"], errors="coerce") if "generations_done" in runs else planned
    return planned.fillna(done)


def _budgets(runs: pd.DataFrame) -> dict:
    """run_id -> the run's budget (:func:`run_budgets`)."""
    return dict(zip(runs["run_id"], run_budgets(runs)))


def baseline_runs(f: pd.DataFrame, group: dict, ids, baseline: str, budgets: dict) -> pd.DataFrame:
    """The baseline's rows a group is compared with, on the group's problem: the baseline's variant
    of the same name if it has one; else, when the group's runs share one budget and the baseline
    ran that budget as one variant, that variant (SurGE's "generations=50, optimizer.generations=50"
    against CMA-ES's "generations=50", never its G 10 runs); else the baseline's first variant."""
    base = f[(f["problem"] == group["problem"]) & (f["method"] == baseline)]
    if base.empty:
        return base
    variants = set(base["variant"])
    if group["variant"] in variants:
        return base[base["variant"] == group["variant"]]
    mine = {budgets.get(r) for r in ids}
    same = base[base["run_id"].map(budgets).isin(mine)] if len(mine) == 1 else base.iloc[0:0]
    if not same.empty and same["variant"].nunique() == 1:
        return same
    return base[base["variant"] == sorted(variants)[0]]


# ---------------------------------------------------------------- small statistics


def sample_std(values) -> float:
    """Sample standard deviation (ddof = 1) of the finite values; exactly 0 when they are all equal
    (a deterministic method's std is 0, not the 2e-16 of floating-point round-off); NaN below 2."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 2:
        return np.nan
    if np.ptp(x) == 0:
        return 0.0
    return float(np.std(x, ddof=1))


def bootstrap_ci(values, n_boot: int = 10_000, level: float = 0.95, seed: int = 0) -> tuple[float, float]:
    """Bias-corrected and accelerated (BCa) bootstrap CI of the mean, ``scipy.stats.bootstrap``
    (Efron 1987) with a seeded generator; (x, x) when all values equal x, (nan, nan) below 2 values.

    BCa corrects the percentile interval's bias and skew, which matter at 5 seeds: the percentile
    interval is too narrow there (on the paper_table CMA-ES finals [18.58, 18.73] vs BCa
    [18.56, 18.72]; tests/test_analysis.py)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size < 2:
        return (np.nan, np.nan)
    if np.ptp(x) == 0:
        return (float(x[0]), float(x[0]))
    res = stats.bootstrap((x,), np.mean, n_resamples=n_boot, confidence_level=level, method="BCa",
                          vectorized=True, rng=np.random.default_rng(seed))
    return (float(res.confidence_interval.low), float(res.confidence_interval.high))


def bh_adjust(p_values) -> np.ndarray:
    """Benjamini–Hochberg adjusted p-values (``scipy.stats.false_discovery_control``, method "bh");
    NaN entries stay NaN and are not counted in the family."""
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.isfinite(p)
    if ok.any():
        out[ok] = stats.false_discovery_control(p[ok], method="bh")
    return out


def min_rank_sum_p(n: int, m: int) -> float:
    """The smallest two-sided exact Mann–Whitney p-value that samples of sizes n and m can give,
    2 / C(n + m, n) (0.0079 for 5 vs 5): no comparison of so few seeds can be more significant."""
    from math import comb
    return min(1.0, 2.0 / comb(n + m, n)) if n > 0 and m > 0 else np.nan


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
            "time_s", "time_grad_s", "time_eval_s", "uses_gradient"]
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
    out["uses_gradient"] = _uses_gradient(g, out)
    if population is not None and not population.empty:
        final_gen = last["generation"]
        p = population.merge(final_gen.rename("final_generation"), left_on="run_id", right_index=True)
        sizes = p[p["generation"] == p["final_generation"]].groupby("run_id").size()
        sizes = sizes.reindex(out.index).fillna(0)
        out.loc[sizes < 2, "final_gap"] = np.nan
    return out.reset_index()[cols]


def _uses_gradient(g: pd.DataFrame, out: pd.DataFrame) -> pd.Series:
    """Per run: did the method compute a gradient? A finite ``grad_norm`` in any generation (CMA-ES
    records NaN); records without that column: a positive median ``time_grad_s``."""
    if "grad_norm" in g:
        finite = np.isfinite(pd.to_numeric(g["grad_norm"], errors="coerce").to_numpy(float))
        return pd.Series(finite, index=g.index).groupby(g["run_id"]).any().reindex(out.index).fillna(False)
    return (out["time_grad_s"].fillna(0) > 0)


# ---------------------------------------------------------------- per group


def _aggregate(frame: pd.DataFrame, keys: list[str], value: str) -> pd.DataFrame:
    grouped = frame.groupby(keys, sort=False)[value]
    out = grouped.agg(n="count", mean="mean", std="std", median="median", lo_="min", hi_="max")
    quartiles = grouped.quantile([0.25, 0.75]).unstack()
    out["q25"], out["q75"] = quartiles[0.25], quartiles[0.75]
    out.loc[(out["lo_"] == out["hi_"]) & (out["n"] > 1), "std"] = 0.0  # identical values: exactly 0 (sample_std)
    return out.drop(columns=["lo_", "hi_"]).reset_index()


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


# Table columns whose lower value is better for the user, each with its per-run value in finals and
# the summary column it is shown as. The evaluation budget and the evaluation time (which follows the
# budget) are not among them; t_grad only counts for methods that compute a gradient.
LOWER_IS_BETTER = {"bsf": ("final_bsf", "bsf_mean"), "gap": ("final_gap", "gap_mean"),
                   "time": ("time_s", "time_s"), "time_grad": ("time_grad_s", "time_grad_s")}
ALPHA = 0.05


def not_worse_than_best(samples: dict, centres: dict, alpha: float = ALPHA) -> dict:
    """label -> True for the best group (lowest centre) and every group not significantly different
    from it: two-sided Mann–Whitney against the best's values, Benjamini–Hochberg adjusted over the
    comparisons of this column, adjusted p ≥ alpha. A group that cannot be tested (fewer than 2
    values on either side) counts only if its centre equals the best's."""
    finite = {k: c for k, c in centres.items() if np.isfinite(c)}
    if not finite:
        return {k: False for k in centres}
    best = min(finite, key=lambda k: (finite[k], str(k)))
    others = [k for k in finite if k != best]
    p = bh_adjust([rank_sum_p(samples[k], samples[best]) for k in others])
    out = {k: False for k in centres}
    out[best] = True
    for k, pk in zip(others, p):
        out[k] = bool(pk >= alpha) if np.isfinite(pk) else finite[k] == finite[best]
    return out


def summarise(runs: pd.DataFrame, finals: pd.DataFrame, baseline: str = "cmaes",
              n_boot: int = 10_000, seed: int = 0, alpha: float = ALPHA) -> pd.DataFrame:
    """One row per group: the paper's Table II numbers plus seeds, BCa CI, p-values, evaluations.

    ``p_value``: two-sided Mann–Whitney of the final BSF against the baseline on the same problem;
    ``p_bh``: those p-values Benjamini–Hochberg adjusted over every comparison in the frame (all
    problems: one report, one family); ``bold_<col>`` for each :data:`LOWER_IS_BETTER` column:
    :func:`not_worse_than_best` within the problem. ``time_grad_s`` is NaN for a method that
    computes no gradient (its timer measures nothing)."""
    f = _with_groups(finals, runs)
    if "uses_gradient" not in f:
        f = f.assign(uses_gradient=f["time_grad_s"].fillna(0) > 0)
    used = ["run_id", *GROUP, "final_bsf", "final_gap", "time_s", "time_grad_s", "time_eval_s", "evaluations",
            "uses_gradient"]
    f = f[[c for c in used if c in f]]  # the columns read below: row selections stay cheap on wide finals
    rows = []
    budgets = _budgets(runs)
    by_problem = dict(iter(f.groupby("problem", sort=False)))  # each group's comparisons stay on its problem
    base_of = {p: part[part["method"] == baseline] for p, part in by_problem.items()}
    for key, part in f.groupby(GROUP, sort=False):
        g = dict(zip(GROUP, key))
        base = baseline_runs(base_of[g["problem"]], g, part["run_id"], baseline, budgets)
        is_base = g["method"] == baseline
        lo, hi = bootstrap_ci(part["final_bsf"], n_boot=n_boot, seed=seed)
        gaps = part["final_gap"].dropna()
        grad = bool(part["uses_gradient"].astype(bool).any())
        rows.append(dict(
            zip(GROUP, key),
            seeds=int(part["final_bsf"].notna().sum()),
            bsf_mean=part["final_bsf"].mean(),
            bsf_std=sample_std(part["final_bsf"]),
            bsf_ci_lo=lo,
            bsf_ci_hi=hi,
            gap_mean=gaps.mean() if len(gaps) else np.nan,
            time_s=part["time_s"].median(),
            time_grad_s=part["time_grad_s"].median() if grad else np.nan,
            time_eval_s=part["time_eval_s"].median(),
            evaluations=part["evaluations"].median(),
            uses_gradient=grad,
            p_value=np.nan if (is_base or base.empty) else rank_sum_p(part["final_bsf"], base["final_bsf"]),
            baseline_seeds=int(base["final_bsf"].notna().sum()) if not base.empty else 0,
        ))
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    out["p_bh"] = bh_adjust(out["p_value"])
    for col, (value, centre) in LOWER_IS_BETTER.items():
        out[f"bold_{col}"] = False
        for problem, idx in out.groupby("problem", sort=False).groups.items():
            part = out.loc[idx]
            if col == "time_grad":
                part = part[part["uses_gradient"]]
            mine = by_problem[problem]
            rows_of, column = mine.groupby("label", sort=False).indices, mine[value].to_numpy(float)
            samples = {lab: column[rows_of[lab]] if lab in rows_of else column[:0] for lab in part["label"]}
            flags = not_worse_than_best(samples, dict(zip(part["label"], part[centre].astype(float))), alpha)
            out.loc[part.index, f"bold_{col}"] = [flags[lab] for lab in part["label"]]
    return out


def bsf_at_generations(generations: pd.DataFrame, runs: pd.DataFrame, at, baseline: str = "cmaes") -> pd.DataFrame:
    """Who leads when: per group and generation g in ``at`` the BSF recorded at generation g (mean,
    std over the runs that reached it), the two-sided Mann–Whitney p against the baseline's runs on
    the same problem at the same g, and those p Benjamini–Hochberg adjusted over the frame (one
    family: every method, problem and generation asked for). The final-BSF statistics of
    :func:`summarise` at chosen intermediate budgets."""
    cols = GROUP + ["generation", "seeds", "bsf_mean", "bsf_std", "p_value", "p_bh"]
    g = _with_groups(generations, runs)
    g = g[g["generation"].isin(list(at))]
    if g.empty:
        return pd.DataFrame(columns=cols)
    rows = []
    for key, part in g.groupby(GROUP + ["generation"], sort=False):
        k = dict(zip(GROUP + ["generation"], key))
        base = g[(g["problem"] == k["problem"]) & (g["method"] == baseline) & (g["generation"] == k["generation"])]
        rows.append({**k, "seeds": int(part["bsf"].notna().sum()), "bsf_mean": part["bsf"].mean(),
                     "bsf_std": sample_std(part["bsf"]),
                     "p_value": np.nan if k["method"] == baseline else rank_sum_p(part["bsf"], base["bsf"])})
    out = pd.DataFrame(rows).sort_values(["problem", "generation"], kind="stable").reset_index(drop=True)
    out["p_bh"] = bh_adjust(out["p_value"])
    return out[cols]


# ---------------------------------------------------------------- fixed-target view (ECDF)

TARGET_EXPONENTS = (-0.5, -1.0, -1.5, -2.0, -2.5, -3.0)


def ecdf_targets(finals: pd.DataFrame, runs: pd.DataFrame, exponents=TARGET_EXPONENTS) -> dict[str, np.ndarray]:
    """Targets per problem (keyed by the problem label): f_best + (f_start − f_best) · 10^k.

    f_best is the lowest final BSF of all runs on the problem (pooled over methods), f_start
    the median generation-0 BSF. Objectives have arbitrary offsets and scales, so targets are set
    relative to the range the runs covered: k = −0.5 is "about two thirds of the way from the
    start to the best found", k = −3 is "within 0.1 % of that range of the best found".
    """
    f = _with_groups(finals, runs)
    out = {}
    for problem, part in f.groupby("problem", sort=True):
        best, start = part["final_bsf"].min(), part["start_bsf"].median()
        span = start - best
        if not np.isfinite(span) or span <= 0:
            out[problem] = np.array([best])
        else:
            out[problem] = best + span * 10.0 ** np.asarray(exponents, dtype=float)
    return out


def evaluations_to_target(generations: pd.DataFrame, runs: pd.DataFrame, targets: dict) -> pd.DataFrame:
    """One row per (run, target): evaluations when bsf first reached the target (inf if never),
    and the run's budget (its final evaluations)."""
    g = _with_groups(generations, runs).sort_values(["run_id", "generation"])
    rows = []
    for run_id, part in g.groupby("run_id", sort=False):
        problem = part["problem"].iloc[0]
        bsf = part["bsf"].to_numpy(float)
        evals = part["evaluations"].to_numpy(float)
        for target in targets.get(problem, []):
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


# ---------------------------------------------------------------- BSF vs evaluations


def _nan_stats(M: np.ndarray) -> dict[str, np.ndarray]:
    """Column statistics over the finite entries of M (rows: runs), as :func:`_aggregate` gives them."""
    n = np.isfinite(M).sum(axis=0)
    if M.size and n.min() == M.shape[0]:  # every entry finite: each column's numbers at once, the same values
        T = np.ascontiguousarray(M.T)  # one row per column of M, as the loop below reads them
        q25, q75 = np.quantile(T, [0.25, 0.75], axis=1)
        return dict(n=n, mean=T.mean(axis=1), std=T.std(axis=1, ddof=1) if M.shape[0] > 1 else np.full(M.shape[1], np.nan),
                    median=np.median(T, axis=1), q25=q25, q75=q75)
    out = dict(n=n, mean=np.full(M.shape[1], np.nan), std=np.full(M.shape[1], np.nan),
               median=np.full(M.shape[1], np.nan), q25=np.full(M.shape[1], np.nan), q75=np.full(M.shape[1], np.nan))
    for j in np.flatnonzero(n > 0):
        v = M[:, j][np.isfinite(M[:, j])]
        out["mean"][j] = v.mean()
        out["std"][j] = v.std(ddof=1) if v.size > 1 else np.nan
        out["median"][j] = np.median(v)
        out["q25"][j], out["q75"][j] = np.quantile(v, [0.25, 0.75])
    return out


def bsf_vs_evaluations(generations: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Per group and evaluation count: n, mean, std, median, q25, q75 of the BSF over runs.

    Each run's BSF is a step function of its cumulative evaluations (after evaluation e it is the
    BSF of the last generation whose ``evaluations`` ≤ e). It is read at every evaluation count
    that any run of the group recorded, from the run's first generation to its last; outside that
    range the run does not count (``n`` says how many did). Groups differ in evaluations per
    generation (GD: 1, SurGE: popsize + 1), which is what this view makes comparable.
    """
    cols = GROUP + ["evaluations", "n", "mean", "std", "median", "q25", "q75"]
    g = _with_groups(generations, runs)
    if g.empty or "evaluations" not in g:
        return pd.DataFrame(columns=cols)
    g = g[["run_id", *GROUP, "generation", "evaluations", "bsf"]].sort_values(["run_id", "generation"])
    run_ids = g["run_id"].to_numpy(object)
    evaluations, bsf = g["evaluations"].to_numpy(float), g["bsf"].to_numpy(float)
    groups = sorted(g.groupby(GROUP, sort=False).indices.items(), key=lambda kv: kv[1][0])  # first appearance
    frames = []
    for key, rows in groups:
        per_run = []
        starts = np.flatnonzero(np.r_[True, run_ids[rows][1:] != run_ids[rows][:-1]])  # rows are by run_id
        for part in np.split(rows, starts[1:]):
            e, b = evaluations[part], bsf[part]
            ok = np.isfinite(e)
            if ok.any():
                per_run.append((e[ok], b[ok]))
        if not per_run:
            continue
        grid = np.unique(np.concatenate([e for e, _ in per_run]))
        M = np.full((len(per_run), grid.size), np.nan)
        for i, (e, b) in enumerate(per_run):
            idx = np.searchsorted(e, grid, side="right") - 1
            inside = (idx >= 0) & (grid <= e[-1])
            M[i, inside] = b[idx[inside]]
        frames.append((key, grid, _nan_stats(M)))
    if not frames:
        return pd.DataFrame(columns=cols)
    sizes = [len(grid) for _, grid, _ in frames]
    out = {c: np.repeat(np.array([key[i] for key, _, _ in frames], dtype=object), sizes) for i, c in enumerate(GROUP)}
    out["evaluations"] = np.concatenate([grid for _, grid, _ in frames])
    for c in ("n", "mean", "std", "median", "q25", "q75"):
        out[c] = np.concatenate([stats_[c] for _, _, stats_ in frames])
    frame = pd.DataFrame(out)[cols]
    return frame.astype({c: str for c in GROUP})


# ---------------------------------------------------------------- problem sweeps (e.g. surrogate bias)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool) and bool(
        np.isfinite(value))


def problem_sweeps(runs: pd.DataFrame) -> dict[str, str]:
    """objective -> the one ``objective.*`` key (relative, e.g. ``surrogate.angle_deg``) its problems
    differ in, for objectives with ≥ 2 problems that differ in exactly one key whose value is a
    number in every run. Objectives that do not qualify are left out."""
    if "problem_config" not in runs or runs.empty:
        return {}
    out = {}
    for objective, part in runs.groupby("objective", sort=True):
        configs = [c if isinstance(c, dict) else {} for c in part["problem_config"]]
        keys = {k for c in configs for k in c}
        if len(keys) != 1:
            continue
        key = keys.pop()
        values = [c.get(key) for c in configs]
        if all(_is_number(v) for v in values) and len(set(float(v) for v in values)) >= 2:
            out[objective] = key
    return out


def bias_points(finals: pd.DataFrame, runs: pd.DataFrame, sweeps: dict[str, str] | None = None) -> pd.DataFrame:
    """Final BSF against the swept key: one row per (objective, method label, key value) with n,
    median, q25, q75 and mean over runs (seeds). ``sweeps``: :func:`problem_sweeps` (default)."""
    cols = ["objective", "key", "value", "method", "variant", "label", "n", "median", "q25", "q75", "mean"]
    sweeps = problem_sweeps(runs) if sweeps is None else sweeps
    if not sweeps:
        return pd.DataFrame(columns=cols)
    r = runs[runs["objective"].isin(list(sweeps))]
    r = r.assign(key=r["objective"].map(sweeps))
    r = r.assign(value=[float(c[k]) for c, k in zip(r["problem_config"], r["key"])])
    f = r[["run_id", "objective", "key", "value", "method", "variant", "label"]].merge(
        finals[["run_id", "final_bsf"]], on="run_id", how="inner")
    if f.empty:
        return pd.DataFrame(columns=cols)
    out = f.groupby(["objective", "key", "value", "method", "variant", "label"], sort=True)["final_bsf"].agg(
        n="count", median="median", q25=lambda v: v.quantile(0.25), q75=lambda v: v.quantile(0.75),
        mean="mean").reset_index()
    return out[cols]


# ---------------------------------------------------------------- per-term costs

TERM_PREFIX = "term_"
# Terms shown first where present (MUPS: heat and height tracking are the trade-off of interest),
# then the other cost terms as the records' objectives name them (summary.json), the fall penalty last.
TERM_FIRST = ("heat", "height")
TERM_LAST = ("fall_penalty",)


def term_order() -> tuple[str, ...]:
    """heat, height, the other cost terms the loaded records named (naming.registered_terms), fall_penalty."""
    named = tuple(t for t in naming.registered_terms() if t not in TERM_FIRST + TERM_LAST)
    return TERM_FIRST + named + TERM_LAST


def _term_rank(column: str) -> tuple:
    name, order = column[len(TERM_PREFIX):], term_order()
    return (order.index(name), "") if name in order else (len(order), name)


def term_columns(population: pd.DataFrame, run_ids=None) -> list[str]:
    """``term_<t>`` columns with at least one finite value (among the runs ``run_ids`` if given),
    in :func:`term_order`, then alphabetically."""
    cols = [c for c in population.columns if c.startswith(TERM_PREFIX)]
    if not cols:
        return []
    p = population[cols] if run_ids is None else population.loc[population["run_id"].isin(set(run_ids)), cols]
    cols = [c for c in cols if np.isfinite(pd.to_numeric(p[c], errors="coerce").to_numpy(float)).any()]
    return sorted(cols, key=_term_rank)


def best_terms(population: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """One row per run: its best candidate (lowest fitness; ties: earliest generation, then lowest
    index) with GROUP, seed, generation, index, fitness and every ``term_<t>`` column."""
    terms = term_columns(population) if not population.empty else []
    base = ["run_id"] + GROUP + ["seed", "generation", "index", "fitness"]
    if population.empty or "fitness" not in population:
        return pd.DataFrame(columns=base + terms)
    r = with_problem(runs)
    p = population.merge(r[["run_id"] + GROUP + (["seed"] if "seed" in r else [])], on="run_id", how="inner")
    if "seed" not in p:
        p["seed"] = np.nan
    if "index" not in p:
        p["index"] = 0
    p = p[np.isfinite(pd.to_numeric(p["fitness"], errors="coerce"))]
    p = p.sort_values(["run_id", "fitness", "generation", "index"], kind="mergesort")
    best = p.groupby("run_id", sort=False).head(1)
    return best[base + terms].sort_values("run_id").reset_index(drop=True)


def term_summary(best: pd.DataFrame, terms=None) -> pd.DataFrame:
    """Per group: seeds and the mean over runs of the best candidate's fitness and terms."""
    terms = list(terms) if terms is not None else [c for c in best.columns if c.startswith(TERM_PREFIX)]
    if best.empty:
        return pd.DataFrame(columns=GROUP + ["seeds", "fitness"] + terms)
    g = best.groupby(GROUP, sort=False)
    out = g[["fitness"] + terms].mean()
    out.insert(0, "seeds", g["fitness"].count())
    return out.reset_index()


# ---------------------------------------------------------------- robust score (surge_bench.robustness)


def rank_lowest(values: pd.Series) -> pd.Series:
    """Rank 1 for the lowest value; ties share the lower rank; NaN stays unranked."""
    return values.rank(method="min", ascending=True)


def robust_summary(runs: pd.DataFrame, finals: pd.DataFrame, robust: pd.DataFrame,
                   baseline: str = "cmaes") -> pd.DataFrame:
    """Per group, over the runs that have a robust score (``analysis.load.load_robustness``):
    seeds; final BSF mean ± std (the raw score, of the same runs); robust mean ± std over runs
    (each run's perturbation mean, eq. 1 of :mod:`surge_bench.robustness`; both stds are
    :func:`sample_std`, exactly 0 for identical values as in the main table); the median over runs
    of the perturbation std; the mean worst value; the two-sided Mann–Whitney p of the robust
    means against the baseline on the same problem; and the rank of each group on the raw and on
    the robust mean within its problem (1 = lowest)."""
    cols = GROUP + ["seeds", "bsf_mean", "bsf_std", "robust_mean", "robust_std", "perturbation_std",
                    "worst_mean", "excess_mean", "p_robust", "rank_raw", "rank_robust", "raw_mismatches"]
    if robust.empty:
        return pd.DataFrame(columns=cols)
    f = _with_groups(finals[["run_id", "final_bsf"]].merge(robust, on="run_id", how="inner"), runs)
    rows = []
    budgets = _budgets(runs)
    by_problem = dict(iter(f.groupby("problem", sort=False)))  # each group's comparisons stay on its problem
    base_of = {p: part[part["method"] == baseline] for p, part in by_problem.items()}
    for key, part in f.groupby(GROUP, sort=False):
        g = dict(zip(GROUP, key))
        base = baseline_runs(base_of[g["problem"]], g, part["run_id"], baseline, budgets)
        rows.append(dict(
            g, seeds=int(part["robust_mean"].notna().sum()),
            bsf_mean=part["final_bsf"].mean(), bsf_std=sample_std(part["final_bsf"]),
            robust_mean=part["robust_mean"].mean(), robust_std=sample_std(part["robust_mean"]),
            perturbation_std=part["robust_std"].median(), worst_mean=part["robust_worst"].mean(),
            excess_mean=(part["robust_mean"] - part["robust_raw"]).mean(),
            p_robust=np.nan if (g["method"] == baseline or base.empty) else rank_sum_p(part["robust_mean"],
                                                                                     base["robust_mean"]),
            raw_mismatches=int((part["robust_raw_matches_record"] == False).sum()),  # None = not checked
        ))
    out = pd.DataFrame(rows)
    out["rank_raw"] = out.groupby("problem")["bsf_mean"].transform(rank_lowest)
    out["rank_robust"] = out.groupby("problem")["robust_mean"].transform(rank_lowest)
    return out[cols]
