"""Suite-level comparison over several problems: the suite protocol of issue 34 (COCO's
conventions, Hansen et al. 2021, "COCO: a platform for comparing continuous optimizers in a
black-box setting"; Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice").

A *cell* is one problem at one budget in evaluations (summary.json ``budget``; a run without it
uses its evaluations); an *entrant* is a method with its variant minus the budget (``SurGE``, not
``SurGE (generations=10)``), so one entrant is compared across every cell it ran in.

- Targets (fixed: :mod:`analysis.suite_targets`): from ``references.csv`` for the problems
  without a known optimum, COCO's f_opt + 10^k otherwise; BBOB instances pooled per function and
  dimension. Adding a method or a seed to a report never moves a target.
- Runtime: the evaluation index of the first candidate strictly below the target
  (:func:`analysis.suite_targets.runtimes`); inf when not within the budget.
- ERT (COCO) per (cell, entrant, target) with its bootstrapped 10–90 % interval
  (:mod:`analysis.suite_stats`).
- Runtime ECDF of an entrant at a budget: the fraction of (run, target) pairs reached within e
  evaluations, every problem weighted equally, with a stratified-bootstrap 10–90 % band.
- Score of a run: the fraction of its problem's targets it reached within the budget. Leaderboard
  per budget: rliable's IQM of the scores over the problems every entrant of the budget ran, with a
  stratified-bootstrap 10–90 % interval; a critical-difference view (autorank: Friedman and
  Nemenyi over the problems, mean score per problem) beside it.
- Per cell: entrants ranked by their mean best value within the budget (1 = lowest, ties averaged),
  two-sided Mann–Whitney p of each pair, Benjamini–Hochberg over every pair of every cell; *won* a
  cell: lower mean than every other entrant, each pair at BH-adjusted p < :data:`analysis.metrics.ALPHA`.
- Perturbation spread of a problem: the median over its runs of the robustness std at their best
  design (robustness.json under the report's settings key: σ 1e-4 by default, what the old tables
  called "noise floor"); seed-to-seed spread: the median over the problem's cells and entrants of
  the sample std of the best value over seeds.
- Recommendation ranking (:mod:`analysis.suite_recommendation`): from each run's
  ``recommendation.json`` where it has one.

The tables and files: :mod:`analysis.suite_table`; the figures: :mod:`analysis.fig_suite_ecdf`.
"""
from __future__ import annotations

import contextlib
import io
import re
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from analysis import load, metrics, naming, suite_recommendation, suite_stats
from analysis import references as references_mod
from analysis import suite_targets as st
from analysis.suite_ranks import FLOOR, ranks  # noqa: F401 (the suite's ranking rule, also analysis.suite.ranks)

# a variant part that is the budget: "generations=10", "budget=800", or "optimizer.generations=10" where the
# optimizer config interpolates ${generations} (surge, nevergrad) and analysis.load shows both keys in full
_BUDGET_PART = re.compile(r"^(?:[\w.]+\.)?(?:generations|budget)=[^,]*$")
GRID_POINTS = 80  # evaluation grid of the ECDF bands


@dataclass
class Suite:
    """Everything the suite tables and figures are drawn from (tidy frames)."""

    targets: pd.DataFrame  # problem, level, delta, target, f_ref, f_x0, resolution, source
    runs: pd.DataFrame  # one row per run: cell keys, entrant, seed, bsf_at_budget, spent, score
    hits: pd.DataFrame  # one row per (run, level): cell keys, entrant, target, evaluations (inf), reached
    ert: pd.DataFrame  # cell, problem, budget, entrant, level, delta, target, ert, ert_lo, ert_hi, successes, runs
    ranks: pd.DataFrame  # cell, entrant: n, mean, std, rank, delta, p_bh_vs_best, p_bh_vs_floor
    leaderboard: pd.DataFrame  # budget, entrant: iqm, iqm_lo, iqm_hi, runs, problems, won, won_cells
    no_targets: list = field(default_factory=list)  # problems without reference nor known optimum
    spread: pd.DataFrame = field(default_factory=pd.DataFrame)  # problem: perturbation_spread, seed_spread
    recommendation: pd.DataFrame = field(default_factory=pd.DataFrame)  # see analysis.suite_recommendation
    entrants: list = field(default_factory=list)  # (entrant, method, variant without the budget), display order
    cd: dict = field(default_factory=dict)  # budget -> (autorank result or None, why none)


def suite_variant(variant: str) -> str:
    """The method variant without its budget: "eta0=0.3, generations=10" -> "eta0=0.3",
    "generations=10, optimizer.generations=10" -> ""."""
    parts = [p for p in str(variant or "").split(", ") if p and not _BUDGET_PART.match(p)]
    return ", ".join(parts)


def cell_label(problem: str, budget: float) -> str:
    """"mups, 800 evals"."""
    return f"{problem}, {budget:g} evals"


def _per_run(runs: pd.DataFrame, facts: pd.DataFrame, generations: pd.DataFrame) -> pd.DataFrame:
    runs = metrics.with_problem(runs).copy()
    runs["report_problem"] = runs["problem"]
    runs["problem"] = runs["run_id"].map(st.suite_problems(runs, facts))
    runs["budget"] = runs["run_id"].map(st.run_budgets(runs, facts, generations))
    runs["cell"] = [cell_label(p, b) for p, b in zip(runs["problem"], runs["budget"])]
    variants = [suite_variant(v) for v in runs["variant"]]
    runs["suite_variant"] = variants
    runs["entrant"] = [naming.run_label(m, v) for m, v in zip(runs["method"], variants)]
    runs["entrant_key"] = [naming.sort_key(m, v) for m, v in zip(runs["method"], variants)]
    return runs


# ---------------------------------------------------------------- ERT and ECDF


ERT_KEYS = ["cell", "problem", "budget", "entrant", "level"]
ERT_COLUMNS = [*ERT_KEYS, "delta", "target", "ert", "ert_lo", "ert_hi", "successes", "runs"]


def ert(hits: pd.DataFrame, n_boot: int = suite_stats.N_BOOT, seed: int = 0) -> pd.DataFrame:
    """COCO's ERT per (cell, entrant, level) with its bootstrapped 10–90 % interval, one row per
    group in the order the groups first appear in ``hits``. Every group of n runs is resampled by
    the same n-run draw (:func:`analysis.suite_stats.resample_indices`); the groups of one size are
    computed together (:func:`analysis.suite_stats.ert_intervals`), a group with a NaN one by one
    (:func:`analysis.suite_stats.ert_point`, which drops NaN as cocopp does)."""
    if hits.empty:
        return pd.DataFrame(columns=ERT_COLUMNS)
    groups = hits.groupby(ERT_KEYS, sort=False)
    code = groups.ngroup().to_numpy()
    first = groups.head(1)  # the first row of each group, in group order
    reached_all = hits["reached"].to_numpy(bool)
    spent_all = np.where(reached_all, hits["evaluations"].to_numpy(float), hits["spent"].to_numpy(float))
    order = np.argsort(code, kind="stable")  # rows by group, in their order within each group
    sizes = np.bincount(code)
    starts = np.r_[0, np.cumsum(sizes)[:-1]]
    n_groups = len(sizes)
    value, lo, hi = np.empty(n_groups), np.empty(n_groups), np.empty(n_groups)
    successes = np.zeros(n_groups, int)
    for n in np.unique(sizes):
        members = np.flatnonzero(sizes == n)
        rows = order[starts[members][:, None] + np.arange(n)[None, :]]
        spent, reached = spent_all[rows], reached_all[rows]
        successes[members] = reached.sum(axis=1)
        idx = suite_stats.resample_indices(int(n), n_boot, seed)  # common resamples for every group of n runs
        clean = ~np.isnan(spent).any(axis=1)
        value[members[clean]] = suite_stats.ert_points(spent[clean], reached[clean])
        lo[members[clean]], hi[members[clean]] = suite_stats.ert_intervals(spent[clean], reached[clean], idx)
        for g, s_, r_ in zip(members[~clean], spent[~clean], reached[~clean]):
            value[g] = suite_stats.ert_point(s_, r_)
            lo[g], hi[g] = suite_stats.ert_interval(s_, r_, idx)
    out = pd.DataFrame({k: first[k].to_numpy() for k in ERT_KEYS})
    out["level"] = out["level"].astype(int)
    out["delta"] = first["delta"].to_numpy(float)
    out["target"] = first["target"].to_numpy(float)
    out["ert"], out["ert_lo"], out["ert_hi"] = value, lo, hi
    out["successes"], out["runs"] = successes, sizes
    return out[ERT_COLUMNS]


def ecdf(hits: pd.DataFrame, problem: str | None = None) -> pd.DataFrame:
    """Runtime ECDF per (budget, entrant) over (problem, target) pairs, each problem weighted
    equally (``problem``: only that problem). Columns budget, entrant, evaluations, fraction,
    max_evaluations (the largest evaluations spent, where the curve ends)."""
    h = hits if problem is None else hits[hits["problem"] == problem]
    rows = []
    for (budget, entrant), part in h.groupby(["budget", "entrant"], sort=False):
        n_problems = part["problem"].nunique()
        weight = 1.0 / part.groupby("problem")["run_id"].transform("size") / n_problems
        reached = part["reached"].to_numpy()
        evals = part["evaluations"].to_numpy(float)[reached]
        w = weight.to_numpy(float)[reached]
        order = np.argsort(evals, kind="stable")
        xs, idx = np.unique(evals[order], return_index=True)
        cum = np.cumsum(w[order])
        ends = np.r_[idx[1:], len(order)] - 1
        top = float(part["spent"].max())
        for x, y in zip(xs, cum[ends] if len(order) else []):
            rows.append(dict(budget=budget, entrant=entrant, evaluations=float(x), fraction=float(y),
                             max_evaluations=top))
        if not len(xs):
            rows.append(dict(budget=budget, entrant=entrant, evaluations=np.nan, fraction=0.0, max_evaluations=top))
    return pd.DataFrame(rows, columns=["budget", "entrant", "evaluations", "fraction", "max_evaluations"])


def _runs_by_levels(run_ids: np.ndarray, levels: np.ndarray, evaluations: np.ndarray) -> np.ndarray | None:
    """(runs, levels) matrix of evaluations, rows by run_id and columns by level in sorted order, NaN
    where a run has no row for a level: ``pivot_table(index="run_id", columns="level",
    aggfunc="first")`` for rows without NaN and without repeats (None for any other)."""
    if np.isnan(evaluations).any():
        return None
    runs, r = np.unique(run_ids, return_inverse=True)
    cols, c = np.unique(levels, return_inverse=True)
    if len(np.unique(r * len(cols) + c)) != len(r):
        return None
    e = np.full((len(runs), len(cols)), np.nan)
    e[r, c] = evaluations
    return e


def ecdf_bands(hits: pd.DataFrame, problem: str | None = None, n_boot: int = 200, seed: int = 0) -> pd.DataFrame:
    """The ECDF on a log grid of evaluations with its stratified-bootstrap 10–90 % band, per
    (budget, entrant): columns budget, entrant, evaluations, fraction, lo, hi."""
    h = hits if problem is None else hits[hits["problem"] == problem]
    out = []
    for (budget, entrant), part in h.groupby(["budget", "entrant"], sort=False):
        top = max(float(part["spent"].max()), 1.0)
        grid = np.unique(np.r_[np.geomspace(1.0, top, GRID_POINTS), top])
        mats, codes = [], []
        problems = sorted(part["problem"].unique())
        run_ids = part["run_id"].to_numpy(object)
        levels, evaluations = part["level"].to_numpy(), part["evaluations"].to_numpy(float)
        for code, (p, rows) in enumerate(sorted(part.groupby("problem", sort=True).indices.items())):
            e = _runs_by_levels(run_ids[rows], levels[rows], evaluations[rows])
            if e is None:  # NaN or repeated (run, level) rows: pandas' own pivot and its rules
                e = part.iloc[rows].pivot_table(index="run_id", columns="level", values="evaluations",
                                                aggfunc="first").to_numpy(float)
            mats.append((e[:, :, None] <= grid[None, None, :]).mean(axis=1))
            codes += [code] * len(e)
        reached_at, codes = np.vstack(mats), np.asarray(codes)
        point = sum(reached_at[codes == c].mean(axis=0) for c in range(len(problems))) / len(problems)
        lo, hi = suite_stats.ecdf_band(reached_at, codes, len(problems), n_boot=n_boot, seed=seed)
        out.append(pd.DataFrame(dict(budget=budget, entrant=entrant, evaluations=grid, fraction=point, lo=lo, hi=hi)))
    cols = ["budget", "entrant", "evaluations", "fraction", "lo", "hi"]
    return pd.concat(out, ignore_index=True)[cols] if out else pd.DataFrame(columns=cols)


# ---------------------------------------------------------------- leaderboards


def score_matrices(per_run: pd.DataFrame, budget) -> tuple[dict, list]:
    """({entrant: (runs, problems) score matrix}, problems) at one budget over the problems every
    entrant of the budget ran, the first n seeds of each (n: the fewest any entrant has there)."""
    part = per_run[(per_run["budget"] == budget) & per_run["score"].notna()]
    entrants = sorted(part["entrant"].unique())
    problems = sorted(set.intersection(*[set(part[part["entrant"] == e]["problem"]) for e in entrants])) \
        if entrants else []
    if not problems:
        return {}, []
    part = part[part["problem"].isin(problems)].sort_values(["seed", "run_id"], kind="stable")
    n = int(part.groupby(["entrant", "problem"]).size().min())
    out = {}
    for e in entrants:
        cols = [part[(part["entrant"] == e) & (part["problem"] == p)]["score"].to_numpy(float)[:n] for p in problems]
        out[e] = np.column_stack(cols)
    return out, problems


def leaderboard(per_run: pd.DataFrame, won: dict, seed: int = 0) -> pd.DataFrame:
    """Per budget: rliable's IQM of the scores with its stratified-bootstrap interval, and cells won."""
    frames = []
    for budget in sorted(per_run["budget"].dropna().unique()):
        scores, problems = score_matrices(per_run, budget)
        if not scores:
            continue
        board = suite_stats.iqm_interval(scores, seed=seed).assign(budget=budget)
        frames.append(board.sort_values(["iqm", "entrant"], ascending=[False, True], kind="stable"))
    cols = ["budget", "entrant", "iqm", "iqm_lo", "iqm_hi", "runs", "problems", "won", "won_cells"]
    if not frames:
        return pd.DataFrame(columns=cols)
    board = pd.concat(frames, ignore_index=True)
    cells = {e: [c for c in cs] for e, cs in won.items()}
    budget_of = per_run.drop_duplicates("cell").set_index("cell")["budget"]
    board["won_cells"] = ["; ".join(c for c in cells.get(e, []) if budget_of.get(c) == b)
                          for e, b in zip(board["entrant"], board["budget"])]
    board["won"] = [len([c for c in w.split("; ") if c]) for w in board["won_cells"]]
    return board[cols]


def critical_difference(per_run: pd.DataFrame, budget, alpha: float = metrics.ALPHA):
    """autorank's result over the problems (rows) and entrants (columns) of one budget, the mean
    score per (problem, entrant), Friedman and Nemenyi (``force_mode='nonparametric'``), or the
    reason there is none."""
    scores, problems = score_matrices(per_run, budget)
    if len(scores) < 2 or len(problems) < 2:
        return None, f"{len(scores)} entrant(s) over {len(problems)} problem(s) ran by all: needs 2 and 2"
    data = pd.DataFrame({e: m.mean(axis=0) for e, m in scores.items()}, index=problems)
    try:
        import autorank
    except ModuleNotFoundError:
        return None, f"autorank is not installed: {suite_stats.INSTALL}"
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # autorank prints its rank frame and test choice
            return autorank.autorank(data, alpha=alpha, verbose=False, order="descending",
                                     force_mode="nonparametric"), ""
    except (ValueError, TypeError) as exc:
        return None, f"autorank: {exc}"


def spreads(per_run: pd.DataFrame, settings_key: str) -> pd.DataFrame:
    """problem -> perturbation spread (median robustness std at the runs' best designs; NaN where no
    run has a score) and seed-to-seed spread (median over cells and entrants of the std over seeds)."""
    scores = load.load_robustness(per_run, settings_key)
    rows = []
    for problem, part in per_run.groupby("problem", sort=True):
        s = pd.to_numeric(scores[scores["run_id"].isin(part["run_id"])]["robust_std"], errors="coerce").dropna()
        seed_std = part.groupby(["cell", "entrant"])["bsf_at_budget"].agg(metrics.sample_std).dropna()
        rows.append(dict(problem=problem, perturbation_spread=float(s.median()) if len(s) else np.nan,
                         seed_spread=float(seed_std.median()) if len(seed_std) else np.nan))
    return pd.DataFrame(rows, columns=["problem", "perturbation_spread", "seed_spread"]).set_index("problem")


def build(runs: pd.DataFrame, generations: pd.DataFrame, population: pd.DataFrame, settings_key: str,
          refs: pd.DataFrame | None = None, n_boot: int = suite_stats.N_BOOT, seed: int = 0) -> Suite:
    """The suite frames of the selected runs; ``refs``: :func:`analysis.references.read` (None: the
    committed docs/results/suite/references.csv)."""
    refs = references_mod.read() if refs is None else refs
    facts = st.run_facts(runs)
    per_run = _per_run(runs, facts, generations)
    problems = per_run.groupby("problem", sort=True)["f_opt"].first().reset_index()
    tg = st.targets(problems, refs)
    hits, at_budget = st.runtimes(population, generations, per_run.set_index("run_id")["problem"],
                                  per_run.set_index("run_id")["budget"], tg)
    per_run = per_run.merge(at_budget[["run_id", "bsf_at_budget", "spent"]], on="run_id", how="left")
    keep = ["run_id", "seed", "cell", "entrant", "entrant_key", "method", "label"]
    hits = hits.merge(per_run[keep], on="run_id").merge(tg[["problem", "level", "delta"]], on=["problem", "level"])
    score = hits.groupby("run_id")["reached"].mean()
    per_run["score"] = per_run["run_id"].map(score)
    rank_table, won = ranks(per_run)
    entrants = sorted({(e, m, v, k) for e, m, v, k in
                       zip(per_run["entrant"], per_run["method"], per_run["suite_variant"], per_run["entrant_key"])},
                      key=lambda t: t[3])
    order = {e: i for i, (e, *_) in enumerate(entrants)}
    rank_table = rank_table.sort_values(["cell", "entrant"], key=lambda s: s.map(order) if s.name == "entrant" else s,
                                        kind="stable").reset_index(drop=True)
    board = leaderboard(per_run, won, seed)
    return Suite(targets=tg, runs=per_run, hits=hits, ert=ert(hits, n_boot, seed), ranks=rank_table,
                 leaderboard=board, cd={b: critical_difference(per_run, b) for b in board["budget"].unique()},
                 no_targets=sorted(set(problems["problem"]) - set(tg["problem"])),
                 spread=spreads(per_run, settings_key),
                 recommendation=suite_recommendation.ranking(per_run),
                 entrants=[(e, m, v) for e, m, v, _ in entrants])
