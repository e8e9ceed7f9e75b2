"""``python -m surge_bench.robustness DIRS``: the robust score of every run's best design.

The raw best-so-far rewards a design that sits on the low edge of a jump (on MUPS a contact event
moving by one control step changes f by up to ~1). The robust score asks what a design is worth
under a small perturbation, e.g. a manufacturing tolerance:

    f_rob(x*) = (1/K) Σ_k f(Π(x* + σ z_k)),   z_k ~ N(0, I_n),   k = 1..K              (1)

with x* the run's best design (``best_x`` of summary.json, normalised units x = d / nominal), σ in
normalised units and Π the projection onto the objective's box (the optimizers' own projection).
Recorded per run: mean (1), sample std (also under ``local_sensitivity``: what it measures, the
spread of f within σ of the design; the suite report once called its median the "noise floor", and
records written before the key existed are read from ``std``), worst (max) and best (min) of the K values, median,
flagged count, all K values, and f(x*) re-evaluated (``raw``; on a deterministic objective it
equals the recorded final BSF, which ``raw_matches_record`` checks: a mismatch means the
objective changed since the run).

Common random numbers: the same z_1..z_K (from ``seed``) for every run of the same dimension, so
differences between runs are differences between their designs, not between their draws; z is
drawn row by row, so the first K rows of a larger K are the same draws. Cost: K + 1 evaluations
per run, batched over all runs that share an objective config (``batch`` rows per call).

Each run's scores go into ``<run>/robustness.json`` under the key of their settings
(``k=32,sigma=0.0001,seed=0``), so scores with other settings are added beside, never replace
them; scores that exist are kept unless ``--force`` (which recomputes those settings only).
With ``--tolerance`` the command scores what gets built instead: each run's best design and final mean
under a manufacturing tolerance and from held-out start states, into ``<run>/recommendation.json``
(:mod:`surge_bench.recommendation`).

Defaults (K 32, σ 1e-4, seed 0, batch 512) live in ``conf/robustness.yaml``; ``python -m
analysis`` shows the robust mean beside the raw BSF and ranks the methods on both.
"""
from __future__ import annotations

import argparse
import json
import sys
from importlib import resources
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from objectives.space import ConfigError
from surge_bench import recommendation
from surge_bench.provenance import git_commit, versions
from surge_bench.records import (
    ROBUSTNESS,
    now_iso,
    read_scores,
    settings_key,
    write_json,
)
from surge_bench.score_targets import Target, find_targets, perturbations, perturbed_designs  # noqa: F401 (also robustness.*)
from surge_bench.seeding import generators

FILENAME = ROBUSTNESS  # the record format's name for it (surge_bench.records)
RAW_TOLERANCE = 1e-9  # relative: re-evaluated f(x*) vs the recorded final BSF


def defaults() -> dict:
    """k, sigma, seed, batch, draws, heldout_starts from conf/robustness.yaml (the one place the defaults live)."""
    text = resources.files("surge_bench.conf").joinpath("robustness.yaml").read_text()
    return dict(OmegaConf.to_container(OmegaConf.create(text)))


def check_settings(k, sigma, seed, batch=1) -> None:
    """ConfigError naming the first of k, sigma, seed, batch that is out of range."""
    for field, value, ok, allowed in (
            ("k", k, isinstance(k, int) and not isinstance(k, bool) and k >= 1, "an integer >= 1"),
            ("sigma", sigma, isinstance(sigma, (int, float)) and not isinstance(sigma, bool) and np.isfinite(sigma)
             and sigma > 0, "a number > 0 (normalised units)"),
            ("seed", seed, isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0, "an integer >= 0"),
            ("batch", batch, isinstance(batch, int) and not isinstance(batch, bool) and batch >= 1,
             "an integer >= 1")):
        if not ok:
            raise ConfigError(f"{field}: must be {allowed}, got {value!r}")


def score(raw: float, values: np.ndarray, flagged: np.ndarray) -> dict:
    """Statistics of the K perturbed values (eq. 1 and its spread); NaN-free by the objective contract."""
    v = np.asarray(values, dtype=float)
    std = float(v.std(ddof=1)) if v.size > 1 else 0.0
    return {"raw": float(raw), "mean": float(v.mean()), "std": std, "local_sensitivity": std,
            "worst": float(v.max()), "best": float(v.min()), "median": float(np.median(v)),
            "excess": float(v.mean() - raw), "n_flagged": int(np.sum(flagged)), "values": v.tolist()}


# ---------------------------------------------------------------- run folders


def _write_score(run_dir: Path, key: str, entry: dict) -> None:
    scores = read_scores(run_dir)
    scores[key] = entry
    write_json(Path(run_dir) / FILENAME, {"kind": "robustness", "scores": dict(sorted(scores.items()))})


# ---------------------------------------------------------------- scoring


def score_runs(paths, k: int, sigma: float, seed: int = 0, batch: int = 512, force: bool = False) -> dict:
    """Score every complete run under ``paths`` (eq. 1); returns {"scored", "kept", "skipped"}."""
    from surge_bench.run import instantiate_plugin  # here: `analysis` imports this module for its defaults

    check_settings(k, sigma, seed, batch)
    key = settings_key(k, sigma, seed)
    targets, skipped = find_targets(paths)
    todo, kept = [], []
    for t in targets:
        (kept if (key in read_scores(t.path) and not force) else todo).append(t)
    groups: dict[str, list[Target]] = {}
    for t in todo:
        groups.setdefault(json.dumps(t.objective_cfg, sort_keys=True, default=str), []).append(t)
    scored = []
    for cfg_text, members in groups.items():
        try:
            objective = instantiate_plugin(OmegaConf.create(json.loads(cfg_text)), "objective",
                                           rng=generators(int(seed))["objective"])
        except Exception as exc:  # noqa: BLE001 - an objective that no longer builds skips its runs, not all
            skipped += [(str(t.path), f"objective does not build: {type(exc).__name__}: {exc}") for t in members]
            continue
        space = objective.space
        z = perturbations(space.dim, k, seed)
        rows, ok = [], []
        for t in members:
            if t.best_x.shape != (space.dim,):
                skipped.append((str(t.path), f"best_x has {t.best_x.size} values, the objective {space.dim}"))
                continue
            rows.append(np.vstack([space.clip(t.best_x)[None, :], perturbed_designs(space, t.best_x, z, sigma)]))
            ok.append(t)
        if not ok:
            continue
        X = np.vstack(rows)
        fitness, flagged = np.empty(len(X)), np.empty(len(X), dtype=bool)
        for start in range(0, len(X), batch):
            ev = objective.evaluate_detailed(X[start:start + batch])
            fitness[start:start + batch], flagged[start:start + batch] = ev.fitness, ev.flagged
        for i, t in enumerate(ok):
            f, fl = fitness[i * (k + 1):(i + 1) * (k + 1)], flagged[i * (k + 1):(i + 1) * (k + 1)]
            entry = {"k": k, "sigma": float(sigma), "seed": seed, "units": "normalised (x = d / nominal)",
                     "projection": "onto the objective's box", "objective": objective.name,
                     "best_x": t.best_x.tolist(), "recorded_bsf": t.recorded_bsf, **score(f[0], f[1:], fl[1:]),
                     "raw_matches_record": bool(t.recorded_bsf is not None and np.isclose(
                         f[0], t.recorded_bsf, rtol=RAW_TOLERANCE, atol=0.0)),
                     "git_commit": git_commit(), "versions": versions(), "time": now_iso()}
            _write_score(t.path, key, entry)
            scored.append((t, entry))
    return {"key": key, "scored": scored, "kept": kept, "skipped": skipped}


# ---------------------------------------------------------------- command line


def parser(d: dict) -> argparse.ArgumentParser:
    """The command line of ``python -m surge_bench.robustness`` (defaults from the config)."""
    p = argparse.ArgumentParser(
        prog="python -m surge_bench.robustness",
        description=("Robust score of every complete run's best design under the given folders: f at K "
                     "Gaussian perturbations of std sigma (normalised units, projected onto the box), the "
                     "same draws for every run; writes mean, std, worst into <run>/robustness.json under the "
                     "settings' key (other settings are kept beside). python -m analysis shows it."))
    p.add_argument("dirs", nargs="+", type=Path, metavar="RUN_OR_SWEEP_DIRS", help="folders searched recursively")
    p.add_argument("--k", type=int, default=d["k"], help="perturbations per run (default: %(default)s)")
    p.add_argument("--sigma", type=float, default=d["sigma"],
                   help="perturbation std in normalised units (default: %(default)s)")
    p.add_argument("--seed", type=int, default=d["seed"], help="seed of the perturbations (default: %(default)s)")
    p.add_argument("--batch", type=int, default=d["batch"], help="designs per evaluate call (default: %(default)s)")
    p.add_argument("--force", action="store_true", help="recompute runs that already have scores for these settings")
    g = p.add_argument_group(
        "recommendation scores (--tolerance)",
        "score what gets built instead: each run's best design and final mean (where the method has one) at "
        "nominal, under a manufacturing tolerance (K common draws of sigma = TOLERANCE x each parameter's nominal "
        "value, projected onto the box) and from held-out start states (MUPS); writes <run>/recommendation.json")
    g.add_argument("--tolerance", type=float, default=None,
                   help="tolerance as a fraction of each parameter's nominal value, e.g. 0.01 for 1 %%")
    g.add_argument("--draws", type=int, default=d["draws"], help="tolerance draws per design, >= 32 (default: %(default)s)")
    g.add_argument("--heldout-starts", type=int, default=d["heldout_starts"],
                   help="held-out start states per design, 0 for none (default: %(default)s)")
    return p


def main(argv=None) -> int:
    """Entry of ``python -m surge_bench.robustness``: score the runs, print what was scored."""
    from surge_bench.cli import CONFIG_ERROR_EXIT

    args = parser(defaults()).parse_args(argv)
    missing = [str(d) for d in args.dirs if not d.is_dir()]
    try:
        if missing:
            raise ConfigError(f"RUN_OR_SWEEP_DIRS: not a folder: {', '.join(missing)}")
        if args.tolerance is not None:
            result = recommendation.score_recommendations(args.dirs, args.tolerance, args.draws, args.heldout_starts,
                                                          args.seed, args.batch, args.force)
        else:
            result = score_runs(args.dirs, args.k, args.sigma, args.seed, args.batch, args.force)
    except ConfigError as exc:
        print(f"surge-bench: config error: {exc}", file=sys.stderr)
        return CONFIG_ERROR_EXIT
    scored, kept, skipped = result["scored"], result["kept"], result["skipped"]
    if args.tolerance is not None:
        print("\n".join(recommendation.report(result)))
        if not scored and not kept:
            print("robustness: no complete runs found", file=sys.stderr)
            return 1
        return 0
    if scored:
        print(f"{'run':<44} {'raw':>10} {'robust mean':>12} {'local sensitivity (std)':>24} {'worst':>10}")
        for t, e in scored:
            note = "" if e["raw_matches_record"] else f"  (recorded BSF {e['recorded_bsf']}: objective changed?)"
            print(f"{t.label:<44} {e['raw']:10.4f} {e['mean']:12.4f} {e['local_sensitivity']:24.4f} "
                  f"{e['worst']:10.4f}{note}")
    print(f"robustness [{result['key']}]: {len(scored)} runs scored, {len(kept)} already had scores "
          f"(--force recomputes), {len(skipped)} skipped")
    for path, why in skipped:
        print(f"  skipped {path}: {why}")
    if not scored and not kept:
        print("robustness: no complete runs found", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
