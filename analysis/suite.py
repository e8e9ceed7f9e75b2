"""Suite-level comparison over several problems (issue 19 §3; COCO's conventions, Hansen et al.
2021, "COCO: a platform for comparing continuous optimizers in a black-box setting").

A *cell* is one problem (:mod:`analysis.load`'s problem label) at one budget (``generations``);
an *entrant* is a method with its variant minus the budget (``SurGE``, not ``SurGE (generations=10)``),
so one entrant is compared across every cell it ran in.

- Target ladder, per problem: t_l = f_best + l · (f(x0) − f_best), l ∈ :data:`LADDER`, with
  f_best the best final BSF any run on the problem reached (all methods and budgets) and f(x0)
  the objective at the start design (summary.json ``f_x0``, the median over the problem's runs;
  records without it fall back to the median generation-0 BSF, and the ladder says so).
- Runtime: each run's evaluations until its BSF first reached t_l
  (:func:`analysis.metrics.evaluations_to_target`, from generations.csv ``bsf`` and
  ``evaluations``; inf when never).
- Runtime ECDF of an entrant at a budget: the fraction of (run, target) pairs reached within e
  evaluations, every problem weighted equally (each pair weighs 1 / (runs × targets) of its
  problem, divided by the number of problems), for the suite and for each problem.
- ERT (COCO's expected running time) of a (cell, entrant, target): the evaluations all runs
  spent until they reached the target or stopped (their whole budget when they never reached it),
  divided by the number of runs that reached it; inf when none did.
- Leaderboard: per cell the entrants are ranked by their mean final BSF (1 = lowest; ties share
  the average rank); an entrant's mean rank is over the cells it ran in. An entrant *wins* a cell
  when its mean is lower than every other entrant's and each of those pairs differs at
  Benjamini–Hochberg-adjusted p < :data:`analysis.metrics.ALPHA` (two-sided Mann–Whitney,
  :func:`analysis.metrics.rank_sum_p`; BH over every pair of every cell, :func:`analysis.metrics.bh_adjust`).
- The floor: every entrant's BH-adjusted p against ``random_search`` in the same cell (the same
  family of pairs), so "does it beat random search at all" is one column.
- Noise floor of a problem: the median over its runs of the robustness std at their best design
  (robustness.json under the report's settings key, :mod:`surge_bench.robustness`); "n/a" where no
  run has one. Every difference in the tables is printed beside it.

The tables and files: :mod:`analysis.suite_table`; the ECDF figures: :mod:`analysis.fig_suite_ecdf`.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import load, metrics, naming

LADDER = (1.0, 0.3, 0.1, 0.03, 0.01)  # fractions of the way from f_best back to f(x0)
FLOOR = "random_search"  # the method every other is also compared with (issue 19 §2)
# a variant part that is the budget: "generations=10", or "optimizer.generations=10" where the optimizer
# config interpolates ${generations} (surge, nevergrad) and analysis.load shows both keys in full
_BUDGET_PART = re.compile(r"^(?:[\w.]+\.)?generations=[^,]*$")


@dataclass
class Suite:
    """Everything the suite tables and figures are drawn from (tidy frames)."""

    ladder: pd.DataFrame  # problem, level, target, f_best, f_x0, f_x0_source
    hits: pd.DataFrame  # one row per (run, level): cell keys, entrant, target, evaluations (inf), budget
    ert: pd.DataFrame  # cell, entrant, level: ert, successes, runs
    ranks: pd.DataFrame  # cell, entrant: n, mean, std, rank, delta (to the cell's best), p_bh (vs the best)
    leaderboard: pd.DataFrame  # entrant: mean_rank, cells, won, won_cells
    noise: dict = field(default_factory=dict)  # problem -> noise floor (NaN: n/a)
    entrants: list = field(default_factory=list)  # (entrant, method, variant without the budget), display order


# ---------------------------------------------------------------- per run


def start_values(runs: pd.DataFrame) -> pd.Series:
    """run_id -> summary.json ``f_x0`` (NaN where the record has none: runs older than the key)."""
    out = {}
    for run_id, path in zip(runs["run_id"], runs["path"]):
        try:
            value = json.loads((Path(path) / load.SUMMARY).read_text()).get("f_x0")
        except (OSError, ValueError, AttributeError):
            value = None
        out[run_id] = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else np.nan
    return pd.Series(out, dtype=float, name="f_x0")


def suite_variant(variant: str) -> str:
    """The method variant without its budget: "eta0=0.3, generations=10" -> "eta0=0.3",
    "generations=10, optimizer.generations=10" -> ""."""
    parts = [p for p in str(variant or "").split(", ") if p and not _BUDGET_PART.match(p)]
    return ", ".join(parts)


def with_cells(runs: pd.DataFrame) -> pd.DataFrame:
    """runs plus ``budget`` (planned generations; generations done where none is recorded), ``cell``
    ("mups, G 10") and ``entrant``."""
    runs = metrics.with_problem(runs).copy()
    runs["budget"] = metrics.run_budgets(runs).fillna(0).astype(int)
    runs["cell"] = [f"{p}, G {b}" for p, b in zip(runs["problem"], runs["budget"])]
    variants = [suite_variant(v) for v in runs["variant"]]
    runs["entrant"] = [naming.run_label(m, v) for m, v in zip(runs["method"], variants)]
    runs["entrant_key"] = [naming.sort_key(m, v) for m, v in zip(runs["method"], variants)]
    return runs


# ---------------------------------------------------------------- targets and runtimes


def ladder(runs: pd.DataFrame, finals: pd.DataFrame, f_x0: pd.Series, levels=LADDER) -> pd.DataFrame:
    """One row per (problem, level): target = f_best + level · (f(x0) − f_best)."""
    f = metrics.with_problem(runs)[["run_id", "problem"]].merge(finals[["run_id", "final_bsf", "start_bsf"]],
                                                                 on="run_id")
    f["f_x0"] = f["run_id"].map(f_x0)
    rows = []
    for problem, part in f.groupby("problem", sort=True):
        best = float(part["final_bsf"].min())
        recorded = part["f_x0"].dropna()
        top, source = ((float(recorded.median()), "f_x0") if len(recorded) else
                       (float(part["start_bsf"].median()), "generation-0 BSF (no f_x0 recorded)"))
        top = max(top, best)  # a start no run improved on: every target is f_best
        for level in levels:
            rows.append(dict(problem=problem, level=float(level), target=best + float(level) * (top - best),
                             f_best=best, f_x0=top, f_x0_source=source))
    return pd.DataFrame(rows, columns=["problem", "level", "target", "f_best", "f_x0", "f_x0_source"])


def runtimes(generations: pd.DataFrame, runs: pd.DataFrame, lad: pd.DataFrame) -> pd.DataFrame:
    """One row per (run, level): evaluations until the BSF first reached the level's target."""
    cells = with_cells(runs)
    targets = {p: part.sort_values("level", ascending=False)["target"].to_numpy() for p, part in lad.groupby("problem")}
    levels = {p: part.sort_values("level", ascending=False)["level"].to_numpy() for p, part in lad.groupby("problem")}
    hits = metrics.evaluations_to_target(generations, cells, targets)
    # evaluations_to_target writes each run's targets in the order given: the position is the level
    hits["level"] = [levels[p][i] for p, i in zip(hits["problem"], hits.groupby("run_id").cumcount())]
    keep = ["run_id", "seed", "budget", "cell", "entrant", "entrant_key"]
    hits = hits.merge(cells[keep], on="run_id")
    hits = hits.rename(columns={"budget_x": "run_evaluations", "budget_y": "budget"})
    hits["reached"] = np.isfinite(hits["evaluations"])
    return hits


def ert(hits: pd.DataFrame) -> pd.DataFrame:
    """COCO's ERT per (cell, entrant, level): Σ_runs min(runtime, run's evaluations) / successes."""
    rows = []
    for (cell, problem, budget, entrant, level), part in hits.groupby(
            ["cell", "problem", "budget", "entrant", "level"], sort=False):
        spent = np.where(part["reached"], part["evaluations"], part["run_evaluations"]).sum()
        succ = int(part["reached"].sum())
        rows.append(dict(cell=cell, problem=problem, budget=budget, entrant=entrant, level=level,
                         ert=float(spent) / succ if succ else np.inf, successes=succ, runs=len(part)))
    return pd.DataFrame(rows, columns=["cell", "problem", "budget", "entrant", "level", "ert", "successes", "runs"])


def ecdf(hits: pd.DataFrame, problem: str | None = None) -> pd.DataFrame:
    """Runtime ECDF per (budget, entrant) over (problem, target) pairs, each problem weighted
    equally (``problem``: only that problem). Columns budget, entrant, evaluations, fraction,
    max_evaluations (the largest run budget, where the curve ends)."""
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
        top = float(part["run_evaluations"].max())
        for x, y in zip(xs, cum[ends] if len(order) else []):
            rows.append(dict(budget=budget, entrant=entrant, evaluations=float(x), fraction=float(y),
                             max_evaluations=top))
        if not len(xs):
            rows.append(dict(budget=budget, entrant=entrant, evaluations=np.nan, fraction=0.0, max_evaluations=top))
    return pd.DataFrame(rows, columns=["budget", "entrant", "evaluations", "fraction", "max_evaluations"])


# ---------------------------------------------------------------- leaderboard


def ranks(runs: pd.DataFrame, finals: pd.DataFrame, alpha: float = metrics.ALPHA) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per cell and entrant: mean ± std final BSF, rank, Δ to the cell's best, BH-adjusted p of the
    pair with the best and of the pair with random search; per entrant: mean rank, cells, cells won)."""
    cells = with_cells(runs).merge(finals[["run_id", "final_bsf"]], on="run_id")
    rows, pairs = [], []
    for (cell, problem, budget), part in cells.groupby(["cell", "problem", "budget"], sort=True):
        groups = {e: g["final_bsf"].to_numpy(float) for e, g in part.groupby("entrant", sort=False)}
        methods = dict(zip(part["entrant"], part["method"]))
        means = pd.Series({e: float(np.mean(v)) for e, v in groups.items()})
        rank = means.rank(method="average")
        best = means.idxmin()
        for e, v in groups.items():
            rows.append(dict(cell=cell, problem=problem, budget=budget, entrant=e, method=methods[e], n=len(v),
                             mean=means[e],
                             std=metrics.sample_std(v), rank=float(rank[e]), delta=means[e] - means[best],
                             best=e == best))
        names = list(groups)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                pairs.append(dict(cell=cell, a=a, b=b, p=metrics.rank_sum_p(groups[a], groups[b])))
    table_ = pd.DataFrame(rows, columns=["cell", "problem", "budget", "entrant", "method", "n", "mean", "std", "rank",
                                         "delta", "best"])
    pairs = pd.DataFrame(pairs, columns=["cell", "a", "b", "p"])
    pairs["p_bh"] = metrics.bh_adjust(pairs["p"]) if len(pairs) else []
    p_of = {(c, a, b): q for c, a, b, q in zip(pairs["cell"], pairs["a"], pairs["b"], pairs["p_bh"])}
    p_of.update({(c, b, a): q for (c, a, b), q in list(p_of.items())})
    bests = table_[table_["best"]].set_index("cell")["entrant"]
    table_["p_bh_vs_best"] = [np.nan if best else p_of.get((c, e, bests[c]), np.nan)
                              for c, e, best in zip(table_["cell"], table_["entrant"], table_["best"])]
    floors = table_[(table_["method"] == FLOOR) & (table_["entrant"] == naming.run_label(FLOOR, ""))]
    floors = floors.set_index("cell")["entrant"]
    table_["p_bh_vs_floor"] = [p_of.get((c, e, floors[c]), np.nan) if c in floors.index else np.nan
                               for c, e in zip(table_["cell"], table_["entrant"])]
    won = {}
    for cell, part in table_.groupby("cell", sort=True):
        others = part[~part["best"]]
        winner = bests[cell]
        if len(others) and (others["delta"] > 0).all() and (others["p_bh_vs_best"] < alpha).all():
            won.setdefault(winner, []).append(cell)
    board = table_.groupby("entrant", sort=False).agg(mean_rank=("rank", "mean"), cells=("cell", "count")).reset_index()
    board["won"] = [len(won.get(e, [])) for e in board["entrant"]]
    board["won_cells"] = ["; ".join(won.get(e, [])) for e in board["entrant"]]
    board = board.sort_values(["mean_rank", "entrant"], kind="stable").reset_index(drop=True)
    return table_, board


def noise_floors(runs: pd.DataFrame, settings_key: str) -> dict:
    """problem -> median robustness std at the runs' best designs (NaN where no run has a score)."""
    scores = load.load_robustness(runs, settings_key)
    runs = metrics.with_problem(runs)
    out = {}
    for problem, part in runs.groupby("problem", sort=True):
        s = scores[scores["run_id"].isin(part["run_id"])]["robust_std"]
        s = pd.to_numeric(s, errors="coerce").dropna()
        out[problem] = float(s.median()) if len(s) else np.nan
    return out


def build(runs: pd.DataFrame, generations: pd.DataFrame, finals: pd.DataFrame, settings_key: str) -> Suite:
    """The suite frames of the selected runs (``finals``: :func:`analysis.metrics.run_finals`)."""
    lad = ladder(runs, finals, start_values(runs))
    hits = runtimes(generations, runs, lad)
    rank_table, board = ranks(runs, finals)
    cells = with_cells(runs)
    entrants = sorted({(e, m, suite_variant(v), k) for e, m, v, k in
                       zip(cells["entrant"], cells["method"], cells["variant"], cells["entrant_key"])},
                      key=lambda t: t[3])
    order = {e: i for i, (e, *_) in enumerate(entrants)}
    rank_table = rank_table.sort_values(["cell", "entrant"], key=lambda s: s.map(order) if s.name == "entrant" else s,
                                        kind="stable").reset_index(drop=True)
    return Suite(ladder=lad, hits=hits, ert=ert(hits), ranks=rank_table, leaderboard=board,
                 noise=noise_floors(runs, settings_key), entrants=[(e, m, v) for e, m, v, _ in entrants])
