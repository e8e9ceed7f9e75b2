"""``python -m analysis.references CAMPAIGN_DIR [...] --out docs/results/suite/references.csv``:
the fixed reference value of every problem without a known optimum (the MUPS problems).

One row per problem (:mod:`analysis.load`'s problem label), from the complete runs under the
folders given (a reference campaign, e.g. ``+experiment=suite_reference``):

- ``f_ref``: the lowest final BSF of any run on the problem; ``run`` / ``method`` / ``seed`` /
  ``run_command``: the run that found it; ``design`` (physical values, JSON) and ``best_x``
  (normalised) its design;
- ``f_x0``: the objective at the start design (summary.json ``f_x0``, the median over the runs);
- ``resolution``: the spread of the objective at the reference design, measured over K Gaussian
  perturbations Π(x_ref + σ z_k) (σ in normalised units x = d / nominal, so σ 1e-4 is 0.01 % of each
  parameter's nominal; z_k the common draws of :func:`surge_bench.robustness.perturbations`; Π the
  box projection): a robust std, 1.4826 × the median absolute deviation of the K values from their
  median (:func:`robust_spread`), so that a cliff a minority of the neighbours fall off (a hop that
  fails: ``mups_forward``'s reference, 14 of 32 neighbours at +4.8) does not swallow the target
  ladder; the sample std beside it (``resolution_std``) and the share of neighbours more than
  ten resolutions worse than f(x_ref) (``cliff_share``); ``resolution_rule`` says K, σ and the seed;
  ``f_ref_reevaluated``: f(x_ref) evaluated again (equal to ``f_ref`` on a deterministic objective);
- ``runs``, ``commits`` (every ``git_commit`` of the problem's runs), ``campaign_end`` (the latest
  run end time), ``command`` (this command line) and ``date`` (when the file was written).

Every suite report (:mod:`analysis.suite`) reads this file for its targets, so targets never move
when a method or a seed is added to a report. Problems with a known optimum (BBOB, the synthetic
landscapes) need no row: their targets are f_opt + 10^k (COCO's).
"""
from __future__ import annotations

import argparse
import json
import shlex
import sys
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from analysis import load, metrics
from surge_bench import robustness
from surge_bench.records import read_summary

COLUMNS = ["problem", "objective", "f_ref", "f_x0", "resolution", "resolution_std", "cliff_share", "resolution_rule",
           "f_ref_reevaluated",
           "design", "best_x", "run", "method", "seed", "run_command", "runs", "commits", "campaign_end",
           "command", "date"]
DEFAULT_PATH = Path("docs/results/suite/references.csv")


def read(path=DEFAULT_PATH) -> pd.DataFrame:
    """The reference file as a frame indexed by problem (an empty frame where there is no file)."""
    path = Path(path)
    if not path.is_file():
        return pd.DataFrame(columns=COLUMNS).set_index("problem")
    return pd.read_csv(path, keep_default_na=True).set_index("problem")


MAD_TO_STD = 1.4826  # the median absolute deviation of a normal sample times this estimates its std


def robust_spread(values) -> float:
    """1.4826 × median |v − median(v)|: the std of the values' central half, blind to a minority of outliers."""
    v = np.asarray(values, dtype=float)
    return float(MAD_TO_STD * np.median(np.abs(v - np.median(v))))


def resolution(run_dir: Path, k: int, sigma: float, seed: int) -> dict:
    """The spread of f over the K perturbations of the run's best design: ``resolution`` (robust spread;
    the sample std where more than half the neighbours tie), ``std`` (sample std), ``cliff_share`` and
    ``raw`` (f of the best design re-evaluated)."""
    from surge_bench.run import instantiate_plugin  # the objective factory of the runs themselves

    targets, skipped = robustness.find_targets([run_dir])
    if not targets:
        raise ValueError(f"{run_dir}: cannot re-evaluate its best design: {skipped[0][1] if skipped else 'no run'}")
    t = targets[0]
    objective = instantiate_plugin(OmegaConf.create(t.objective_cfg), "objective",
                                   rng=robustness.generators(int(seed))["objective"])
    space = objective.space
    z = robustness.perturbations(space.dim, k, seed)
    X = np.vstack([space.clip(t.best_x)[None, :], robustness.perturbed_designs(space, t.best_x, z, sigma)])
    f = np.asarray(objective.evaluate_detailed(X).fitness, dtype=float)
    s = robustness.score(f[0], f[1:], np.zeros(k, dtype=bool))
    res = robust_spread(f[1:]) or float(s["std"])
    return {"resolution": res, "std": float(s["std"]), "raw": float(s["raw"]),
            "cliff_share": float(np.mean(f[1:] > f[0] + 10 * res)) if res > 0 else 0.0}


def _overrides(run_dir: Path) -> str:
    path = Path(run_dir) / ".hydra" / "overrides.yaml"
    try:
        items = OmegaConf.to_container(OmegaConf.load(path))
    except (OSError, ValueError):
        return ""
    return "python -m surge_bench " + " ".join(shlex.quote(str(o)) for o in items or [])


def build(dirs, k: int, sigma: float, seed: int, command: str, include_known: bool = False) -> pd.DataFrame:
    """The reference rows of the complete runs under ``dirs`` (problems with a known optimum left out
    unless ``include_known``)."""
    records = load.load(dirs).selected()
    runs = metrics.with_problem(records.runs)
    finals = metrics.run_finals(records.generations, records.population)
    f = runs.merge(finals[["run_id", "final_bsf"]], on="run_id")
    f = f[(f["f_opt"].isna() | include_known) & f["final_bsf"].notna()]
    rule = (f"1.4826 x median absolute deviation of f over K {k} perturbations x_ref + sigma z_k, sigma {sigma:g} (normalised units x = "
            f"d / nominal: {100 * sigma:g} % of each nominal), z_k ~ N(0, I) seed {seed} (common draws), "
            "projected on the box")
    date = datetime.now(timezone.utc).strftime("%Y-%m-%d")
    rows = []
    for problem, part in f.groupby("problem", sort=True):
        best = part.sort_values(["final_bsf", "run_id"], kind="stable").iloc[0]
        summary, _ = read_summary(Path(best["path"]))
        spread = resolution(Path(best["path"]), k, sigma, seed)
        starts, ends, commits = [], [], set()
        for path in part["path"]:
            s, _ = read_summary(Path(path))
            if isinstance(s.get("f_x0"), (int, float)):
                starts.append(float(s["f_x0"]))
            if s.get("end_time"):
                ends.append(str(s["end_time"]))
            if s.get("git_commit"):
                commits.add(str(s["git_commit"]))
        rows.append(dict(problem=problem, objective=best["objective"], f_ref=float(best["final_bsf"]),
                         f_x0=float(np.median(starts)) if starts else np.nan, resolution=spread["resolution"],
                         resolution_std=spread["std"], cliff_share=spread["cliff_share"],
                         resolution_rule=rule, f_ref_reevaluated=spread["raw"],
                         design=json.dumps(summary.get("best_design") or {}, sort_keys=True),
                         best_x=json.dumps(summary.get("best_x") or []), run=str(best["path"]),
                         method=best["method"], seed=int(best["seed"]), run_command=_overrides(Path(best["path"])),
                         runs=len(part), commits=";".join(sorted(commits)), campaign_end=max(ends) if ends else "",
                         command=command, date=date))
    return pd.DataFrame(rows, columns=COLUMNS)


def main(argv=None) -> int:
    """Entry of ``python -m analysis.references``: measure and write the reference file."""
    d = robustness.defaults()
    p = argparse.ArgumentParser(prog="python -m analysis.references", description=__doc__.split("\n\n")[0])
    p.add_argument("dirs", nargs="+", type=Path, metavar="CAMPAIGN_DIR")
    p.add_argument("--out", type=Path, default=DEFAULT_PATH, help="the reference file (default: %(default)s)")
    p.add_argument("--k", type=int, default=d["k"], help="perturbations of the resolution (default: %(default)s)")
    p.add_argument("--sigma", type=float, default=d["sigma"],
                   help="perturbation std of the resolution, normalised units (default: %(default)s)")
    p.add_argument("--seed", type=int, default=d["seed"], help="seed of the perturbations (default: %(default)s)")
    args = p.parse_args(argv)
    missing = [str(x) for x in args.dirs if not x.is_dir()]
    if missing:
        print(f"analysis.references: not a folder: {', '.join(missing)}", file=sys.stderr)
        return 2
    if args.k < 2 or not (args.sigma > 0):
        print(f"analysis.references: --k must be >= 2 and --sigma > 0, got {args.k} and {args.sigma}", file=sys.stderr)
        return 2
    command = "python -m analysis.references " + " ".join(shlex.quote(a) for a in (argv if argv is not None
                                                                                     else sys.argv[1:]))
    table_ = build(args.dirs, args.k, args.sigma, args.seed, command)
    if table_.empty:
        print("analysis.references: no complete run on a problem without a known optimum", file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    table_.to_csv(args.out, index=False)
    for r in table_.itertuples():
        print(f"  {r.problem}: f_ref {r.f_ref:.6g} ({r.method} seed {r.seed}), f(x0) {r.f_x0:.6g}, "
              f"resolution {r.resolution:.3g} (sample std {r.resolution_std:.3g}, {100 * r.cliff_share:.0f} % of the "
              f"neighbours off a cliff), {r.runs} runs")
    print(f"analysis.references: {len(table_)} problems -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
