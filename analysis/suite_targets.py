"""Fixed targets and exact runtimes of the suite protocol (issue 34; COCO's conventions, Hansen et al.
2021, "COCO: a platform for comparing continuous optimizers in a black-box setting").

- **Targets** never depend on the runs of a report. A problem without a known optimum (MUPS) takes
  f_ref, f(x0) and its resolution r from ``docs/results/suite/references.csv``
  (:mod:`analysis.references`): the target offsets Δ_j above f_ref are :data:`N_TARGETS` values
  log-spaced from f(x0) − f_ref (left out: f(x0) itself is never a target) down to r (no target finer
  than the spread of the objective at the reference design). A problem with a known optimum (BBOB,
  the synthetic landscapes) takes COCO's f_opt + 10^k, k ∈ {2, 1.8, ..., −8}. A problem with
  neither has no targets (the tables say so).
- **Reached** means strictly below: a candidate with f < target.
- **Runtime**: the evaluation index of the first candidate of population.csv strictly below the
  target: for candidate i (1-based) of generation g with n_g rows, E_g − n_g + i, E_g the
  cumulative evaluations at the end of g (generations.csv). For CMA-ES and the others that log
  every evaluation this is the row's position in population.csv; where a generation spends
  evaluations population.csv does not list (SurGE's surrogate rollouts or mean evaluation), they
  are counted before its candidates.
- **Budget** of a run: summary.json ``budget`` (evaluations, equal for every method of a cell);
  runs without it use their evaluations. A runtime above the budget is not a success; a run's
  spent evaluations are min(evaluations, budget).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import load

N_TARGETS = 10  # offsets per reference problem, log-spaced from f(x0) − f_ref to the resolution
COCO_EXPONENTS = tuple(np.round(np.arange(2.0, -8.0 - 1e-9, -0.2), 1))  # f_opt + 10^k: COCO's 51 bbob targets
TARGET_COLUMNS = ["problem", "level", "delta", "target", "f_ref", "f_x0", "resolution", "source"]


def run_facts(runs: pd.DataFrame) -> pd.DataFrame:
    """run_id -> f_x0, budget (NaN where not recorded) and the BBOB function / dimension (summary.json)."""
    rows = []
    for run_id, path in zip(runs["run_id"], runs["path"]):
        try:
            s = json.loads((Path(path) / load.SUMMARY).read_text())
        except (OSError, ValueError):
            s = {}
        s = s if isinstance(s, dict) else {}
        info = s.get("objective_info") if isinstance(s.get("objective_info"), dict) else {}

        def number(v):
            return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else np.nan
        rows.append(dict(run_id=run_id, f_x0=number(s.get("f_x0")), budget_recorded=number(s.get("budget")),
                         suite=info.get("suite"), function=info.get("function"), dim=info.get("dim")))
    return pd.DataFrame(rows, columns=["run_id", "f_x0", "budget_recorded", "suite", "function", "dim"])


def suite_problems(runs: pd.DataFrame, facts: pd.DataFrame) -> pd.Series:
    """run_id -> the problem of the suite: the report's problem label, except that BBOB instances
    are pooled per function and dimension (COCO's way), e.g. ``bbob f3 4-D``."""
    f = facts.set_index("run_id")
    out = {}
    for run_id, problem in zip(runs["run_id"], runs["problem"]):
        r = f.loc[run_id]
        out[run_id] = (f"bbob f{int(r['function'])} {int(r['dim'])}-D" if r["suite"] == "bbob" and r["function"]
                       is not None and r["dim"] is not None else problem)
    return pd.Series(out, name="problem")


def targets(problems: pd.DataFrame, refs: pd.DataFrame, n: int = N_TARGETS) -> pd.DataFrame:
    """One row per (problem, level): ``problems`` has problem and f_opt (NaN: unknown); ``refs`` is
    :func:`analysis.references.read`. Level 0 is the easiest target."""
    rows = []
    for problem, f_opt in zip(problems["problem"], problems["f_opt"]):
        if problem in refs.index:
            r = refs.loc[problem]
            f_ref, f_x0, res = float(r["f_ref"]), float(r["f_x0"]), float(r["resolution"])
            span = f_x0 - f_ref
            if not (np.isfinite(span) and np.isfinite(res) and span > res > 0):
                continue  # nothing to resolve between f(x0) and f_ref: no targets
            deltas = np.geomspace(span, res, n + 1)[1:]
            source = "references.csv"
        elif np.isfinite(f_opt):
            f_ref, f_x0, res = float(f_opt), np.nan, np.nan
            deltas = 10.0 ** np.asarray(COCO_EXPONENTS)
            source = "known f_opt (COCO)"
        else:
            continue
        for level, d in enumerate(deltas):
            rows.append(dict(problem=problem, level=level, delta=float(d), target=f_ref + float(d), f_ref=f_ref,
                             f_x0=f_x0, resolution=res, source=source))
    return pd.DataFrame(rows, columns=TARGET_COLUMNS)


def candidate_evaluations(population: pd.DataFrame, generations: pd.DataFrame) -> pd.DataFrame:
    """population with ``evaluation``: each candidate's evaluation index E_g − n_g + i (module docstring)."""
    pop = population[["run_id", "generation", "fitness"]].copy()
    pop["position"] = pop.groupby(["run_id", "generation"], sort=False).cumcount() + 1
    n_g = pop.groupby(["run_id", "generation"], sort=False)["position"].transform("size")
    ends = generations.set_index(["run_id", "generation"])["evaluations"]
    e_g = ends.reindex(pd.MultiIndex.from_frame(pop[["run_id", "generation"]])).to_numpy(float)
    e_g = np.where(np.isfinite(e_g), e_g, np.nan)
    pop["evaluation"] = e_g - n_g.to_numpy() + pop["position"].to_numpy()
    return pop


def runtimes(population: pd.DataFrame, generations: pd.DataFrame, run_problem: pd.Series, budgets: pd.Series,
             tg: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(one row per (run, level): ``evaluations`` (the runtime; inf when never strictly below the
    target within the run's budget), ``spent`` (min(evaluations, budget)), ``reached``;
    one row per run: ``bsf_at_budget`` (the best value within the budget) and ``spent``)."""
    pop = candidate_evaluations(population, generations)
    by_problem = {p: part.sort_values("level") for p, part in tg.groupby("problem")}
    rows, per_run = [], []
    for run_id, part in pop.groupby("run_id", sort=False):
        problem = run_problem.get(run_id)
        budget = float(budgets.get(run_id, np.nan))
        part = part.sort_values("evaluation", kind="stable")
        ev = part["evaluation"].to_numpy(float)
        f = part["fitness"].to_numpy(float)
        within = ev <= budget if np.isfinite(budget) else np.ones(len(ev), bool)
        ev, f = ev[within], np.where(np.isfinite(f[within]), f[within], np.inf)
        spent = float(ev[-1]) if len(ev) else 0.0
        running = np.minimum.accumulate(f) if len(f) else f
        best = float(running[-1]) if len(running) else np.nan
        per_run.append(dict(run_id=run_id, bsf_at_budget=best, spent=spent, budget=budget))
        lv = by_problem.get(problem)
        if lv is None:
            continue
        t = lv["target"].to_numpy(float)
        first = np.searchsorted(-running, -t, side="right")  # first position with running min < target
        hit = first < len(running)
        evals = np.where(hit, ev[np.minimum(first, max(len(ev) - 1, 0))] if len(ev) else np.inf, np.inf)
        for level, target, e, h in zip(lv["level"], t, evals, hit):
            rows.append(dict(run_id=run_id, problem=problem, level=int(level), target=float(target),
                             evaluations=float(e), reached=bool(h), spent=spent, budget=budget))
    return (pd.DataFrame(rows, columns=["run_id", "problem", "level", "target", "evaluations", "reached", "spent",
                                        "budget"]),
            pd.DataFrame(per_run, columns=["run_id", "bsf_at_budget", "spent", "budget"]))


def run_budgets(runs: pd.DataFrame, facts: pd.DataFrame, generations: pd.DataFrame) -> pd.Series:
    """run_id -> the run's budget in evaluations: summary.json ``budget``, else its last ``evaluations``."""
    done = generations.sort_values("generation").groupby("run_id")["evaluations"].last()
    recorded = facts.set_index("run_id")["budget_recorded"]
    return pd.Series({r: float(recorded.get(r)) if np.isfinite(recorded.get(r, np.nan)) else float(done.get(r, np.nan))
                      for r in runs["run_id"]}, name="budget")
