"""``python -m analysis.synthetic_runs OUT [--runs 1000] [--problems 75] [--popsize 16] [--generations 10]``:
write realistic BBOB-like run folders fast, for timing the analysis at scale (``python -m analysis.bench``).

Each folder is what ``python -m surge_bench`` writes for a value-only method on ``objective=bbob``
(summary.json with ``objective_info`` {suite bbob, function, instance, dim, f_opt 0}, ``f_x0``,
``budget``; generations.csv; population.csv with one row per candidate; .hydra/config.yaml and
overrides.yaml), from a cheap stand-in search (a shrinking Gaussian around a drifting mean on a
shifted sphere-like value) instead of a real optimizer. Problems are (function, dimension) pairs,
instances and methods vary across the runs, so the suite pools instances COCO's way. Nothing here is
a result: the values only have the shape of real records.
"""
from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

METHODS = {"cmaes": ("CMA-ES", "#0072B2", 10), "random_search": ("Random search", "#999999", 90),
           "ng_de": ("NG TwoPointsDE", "#CC79A7", 60), "ng_ngopt": ("NG NgIohTuned", "#E69F00", 70)}
DIMS = (2, 3, 5, 10, 20)


def write_run(out: Path, method: str, function: int, dim: int, instance: int, seed: int, popsize: int,
              generations: int) -> None:
    """One run folder under ``out``."""
    rng = np.random.default_rng([function, dim, instance, seed, sum(map(ord, method))])
    x_opt = rng.uniform(-4, 4, dim)
    scale = 10.0 ** rng.uniform(0, 2)
    mean, sigma = np.zeros(dim), 2.0
    rate = {"cmaes": 0.3, "random_search": 0.05, "ng_de": 0.2, "ng_ngopt": 0.25}[method]
    gens, pops, evals, bsf, best_x = [], [], 0, np.inf, mean

    def value(X):
        return scale * ((X - x_opt) ** 2).sum(axis=1)
    f_x0 = float(value(mean[None])[0])
    for g in range(generations):
        X = np.clip(mean + sigma * rng.standard_normal((popsize, dim)), -5, 5)
        f = value(X)
        evals += popsize
        if f.min() < bsf:
            bsf, best_x = float(f.min()), X[np.argmin(f)]
        gens.append(dict(generation=g, evaluations=evals, gen_best=float(f.min()), bsf=bsf,
                         pop_mean_fitness=float(f.mean()), pop_std_fitness=float(f.std()), n_flagged=0, sigma=sigma,
                         eta=0.0, time_s=0.01, time_grad_s=0.0, time_eval_s=0.01, time_update_s=0.0))
        for i in range(popsize):
            pops.append(dict(generation=g, index=i, **{f"x{j}": X[i, j] for j in range(dim)},
                             **{f"x_x{j}": X[i, j] for j in range(dim)}, fitness=f[i], flagged=0, reason=""))
        mean = mean + rate * (x_opt - mean) + 0.1 * rng.standard_normal(dim)
        sigma *= 0.85
    run_dir = out / f"{method}_f{function}_d{dim}_i{instance}_s{seed}"
    (run_dir / ".hydra").mkdir(parents=True, exist_ok=True)
    params = [f"x{j}" for j in range(dim)]
    label, colour, order = METHODS[method]
    cfg = dict(seed=seed, generations=generations, optimizer=dict(name=method, popsize=popsize),
               objective=dict(name="bbob", function=function, instance=instance, dim=dim))
    (run_dir / ".hydra" / "config.yaml").write_text(yaml.safe_dump(cfg))
    (run_dir / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(
        [f"optimizer={method}", "objective=bbob", f"objective.function={function}", f"objective.dim={dim}",
         f"objective.instance={instance}", f"seed={seed}"]))
    pd.DataFrame(gens).to_csv(run_dir / "generations.csv", index=False)
    pd.DataFrame(pops).to_csv(run_dir / "population.csv", index=False)
    summary = dict(status="complete", error=None, optimizer=method, display=dict(label=label, colour=colour, order=order),
                   objective="bbob", seed=seed, generations=generations, generations_done=generations, params=params,
                   units=[""] * dim, final_bsf=bsf, best_design=dict(zip(params, map(float, best_x))),
                   best_x=list(map(float, best_x)), evaluations=evals, budget=popsize * generations, f_x0=f_x0,
                   objective_info=dict(name="bbob", suite="bbob", function=function, instance=instance, dim=dim,
                                       f_opt=0.0, params=params),
                   git_commit="0" * 40, versions={}, start_time="2026-01-01T00:00:00+00:00",
                   end_time="2026-01-01T00:01:00+00:00")
    (run_dir / "summary.json").write_text(json.dumps(summary))


def problem_list(problems: int) -> list[tuple[int, int]]:
    """The first ``problems`` (function, dimension) pairs: f1 in 2, 3, 5, 10, 20-D, then f2, ..."""
    return list(itertools.product(range(1, 25), DIMS))[:problems]


def write_runs(out: Path, runs: int = 1000, problems: int = 75, popsize: int = 16, generations: int = 10) -> int:
    """Write ``runs`` run folders over the first ``problems`` problems into ``out``, seed-major (every
    problem and method at seed 0, then seed 1, ...; instance 1 + seed % 5); the number written (at
    most 100 seeds of each problem and method)."""
    pairs = problem_list(problems)
    jobs = itertools.product(range(100), pairs, METHODS)  # seed-major: every problem and method before seed 2
    n = 0
    for n, (seed, (function, dim), method) in enumerate(itertools.islice(jobs, runs), start=1):
        write_run(Path(out), method, function, dim, 1 + seed % 5, seed, popsize, generations)
    return n


MAX_PROBLEMS = 24 * len(DIMS)


def main(argv=None) -> int:
    """Write ``--runs`` run folders over ``--problems`` (function, dimension) problems."""
    ap = argparse.ArgumentParser(prog="python -m analysis.synthetic_runs", description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--runs", type=int, default=1000, help="run folders to write, >= 1 (default: %(default)s)")
    ap.add_argument("--problems", type=int, default=75,
                    help=f"(function, dimension) pairs, 1 to {MAX_PROBLEMS} (default: %(default)s)")
    ap.add_argument("--popsize", type=int, default=16, help="candidates per generation, >= 1 (default: %(default)s)")
    ap.add_argument("--generations", type=int, default=10, help="generations per run, >= 1 (default: %(default)s)")
    args = ap.parse_args(argv)
    bad = check(args.runs, args.problems, args.popsize, args.generations)
    if bad:
        ap.error(bad)
    n = write_runs(args.out, args.runs, args.problems, args.popsize, args.generations)
    print(f"synthetic_runs: {n} runs over {args.problems} problems -> {args.out}")
    return 0


def check(runs: int, problems: int, popsize: int = 16, generations: int = 10) -> str | None:
    """The one-line complaint about bad sizes, or None."""
    if runs < 1:
        return f"--runs: must be an integer >= 1, got {runs}"
    if not 1 <= problems <= MAX_PROBLEMS:
        return f"--problems: must be an integer from 1 to {MAX_PROBLEMS}, got {problems}"
    if popsize < 1:
        return f"--popsize: must be an integer >= 1, got {popsize}"
    if generations < 1:
        return f"--generations: must be an integer >= 1, got {generations}"
    return None


if __name__ == "__main__":
    raise SystemExit(main())
