"""Score what gets built: each run's recommendation under a manufacturing tolerance and from held-out starts.

``python -m surge_bench.robustness DIRS --tolerance 0.01 [--draws 32] [--heldout-starts 8]``. A run
recommends up to two designs: its best design (``best_x`` of summary.json, whose value is the BSF) and,
where the method has one, its final mean (generations.csv's last row ``x_mean_<p>``: the mean the final
generation was sampled around; GD: its last iterate, Nevergrad: its recommendation; random search has
none, ``Optimizer.has_mean``). Each is evaluated

- nominally: f(x), with the run's objective config (the BSF again for the best design);
- under tolerance: f(Π(x + τ z_k)), k = 1..K, τ the tolerance as a fraction of each parameter's nominal
  value (normalised units x = d / nominal, so τ 0.01 is 1 % of the nominal), z_k ~ N(0, I) the same K
  draws for every run of the same dimension (:func:`surge_bench.score_targets.perturbations`: common random
  numbers) and Π the projection onto the box; K ≥ 32;
- from held-out starts (objectives with start states, MUPS): f(x) from each of H start offsets drawn
  uniformly over [−h, +h] (h = ``objective.starts.height``, 0.01 m) from the seed, none of them an
  offset the optimisation used (:func:`objectives.mups.starts.heldout_offsets`), the same H for every run
  of the config.

The result is ``<run>/recommendation.json`` (keys in docs/records.md); a file that exists is kept
unless ``force``. Cost per run: (1 + K + H) evaluations per design, batched over the runs that share an
objective config.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from objectives.space import ConfigError
from surge_bench.provenance import git_commit, versions
from surge_bench.records import GENERATIONS, now_iso, read_csv, read_summary, write_json
from surge_bench.score_targets import Target, find_targets, perturbations, perturbed_designs
from surge_bench.seeding import generators

FILENAME = "recommendation.json"
MIN_DRAWS = 32
RAW_TOLERANCE = 1e-9  # relative: the best design's nominal f vs the recorded final BSF


def check_settings(tolerance, draws, heldout, seed, batch) -> None:
    """ConfigError naming the first of tolerance, draws, heldout_starts, seed, batch out of range."""
    for field, value, ok, allowed in (
            ("tolerance", tolerance, isinstance(tolerance, (int, float)) and not isinstance(tolerance, bool)
             and np.isfinite(tolerance) and 0 < tolerance < 1, "a fraction of the nominal in (0, 1), e.g. 0.01"),
            ("draws", draws, isinstance(draws, int) and not isinstance(draws, bool) and draws >= MIN_DRAWS,
             f"an integer >= {MIN_DRAWS} (the protocol's K)"),
            ("heldout_starts", heldout, isinstance(heldout, int) and not isinstance(heldout, bool) and heldout >= 0,
             "an integer >= 0 (0: none)"),
            ("seed", seed, isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0, "an integer >= 0"),
            ("batch", batch, isinstance(batch, int) and not isinstance(batch, bool) and batch >= 1, "an integer >= 1")):
        if not ok:
            raise ConfigError(f"{field}: must be {allowed}, got {value!r}")


def has_mean(optimizer_target: str | None) -> bool:
    """Whether the optimizer class recommends its mean (``Optimizer.has_mean``); True when it cannot be imported."""
    from hydra.utils import get_class

    try:
        return bool(getattr(get_class(str(optimizer_target)), "has_mean", True))
    except Exception:  # noqa: BLE001 - a class that no longer imports: its recorded mean is scored
        return True


@dataclass
class Recommendation:
    """A run's designs to score: best (always) and mean (None where the method has none, with why)."""

    target: Target
    optimizer: str
    mean_x: np.ndarray | None
    mean_missing: str | None


def final_mean(run_dir: Path, summary: dict, params: list[str]) -> tuple[np.ndarray | None, str | None]:
    """(the final generation's normalised sampling mean, None) or (None, why there is none)."""
    if not has_mean(summary.get("optimizer_target")):
        return None, f"{summary.get('optimizer')} has no mean of its own (Optimizer.has_mean)"
    gens = read_csv(Path(run_dir) / GENERATIONS)
    cols = [f"x_mean_{p}" for p in params]
    if gens.empty or any(c not in gens for c in cols):
        return None, f"{GENERATIONS} has no x_mean_* columns"
    return gens[cols].iloc[-1].to_numpy(dtype=float), None


def find_recommendations(paths) -> tuple[list[Recommendation], list[tuple[str, str]]]:
    """(complete runs with their designs, [(folder, why skipped)])."""
    targets, skipped = find_targets(paths)
    out = []
    for t in targets:
        summary, _ = read_summary(t.path)
        params = list(summary.get("params") or [])
        mean_x, why = final_mean(t.path, summary, params) if params else (None, "summary.json has no params")
        out.append(Recommendation(target=t, optimizer=str(summary.get("optimizer")), mean_x=mean_x,
                                  mean_missing=why))
    return out, skipped


def _evaluate(objective, X: np.ndarray, batch: int) -> tuple[np.ndarray, np.ndarray]:
    fitness, flagged = np.empty(len(X)), np.empty(len(X), dtype=bool)
    for start in range(0, len(X), batch):
        ev = objective.evaluate_detailed(X[start:start + batch])
        fitness[start:start + batch], flagged[start:start + batch] = ev.fitness, ev.flagged
    return fitness, flagged


def heldout_starts(objective, objective_cfg: dict, count: int, seed: int) -> tuple[tuple[float, ...], str | None]:
    """(held-out start offsets, None) for an objective with start states, else ((), why none)."""
    from objectives.mups.starts import heldout_offsets

    if count == 0:
        return (), "heldout_starts 0"
    if not hasattr(objective, "with_starts"):
        return (), f"objective {objective.name} has no start states"
    return heldout_offsets(objective_cfg.get("starts"), count, seed), None


def design_entry(space, x, f_nominal, tol, tol_flagged, heldout) -> dict:
    """One design's scores (keys in docs/records.md)."""
    tol = np.asarray(tol, dtype=float)
    entry = {"design": dict(zip(space.names, (np.asarray(x) * space.nominal).tolist())), "x": np.asarray(x).tolist(),
             "f_nominal": float(f_nominal), "f_tolerance_mean": float(tol.mean()),
             "f_tolerance_std": float(tol.std(ddof=1)), "f_tolerance_worst": float(tol.max()),
             "n_flagged_tolerance": int(np.sum(tol_flagged)), "f_tolerance_values": tol.tolist(),
             "f_heldout_mean": None, "f_heldout_std": None, "f_heldout_values": None}
    if heldout is not None and len(heldout):
        h = np.asarray(heldout, dtype=float)
        entry.update(f_heldout_mean=float(h.mean()), f_heldout_std=float(h.std(ddof=1)) if h.size > 1 else 0.0,
                     f_heldout_values=h.tolist())
    return entry


def score_recommendations(paths, tolerance: float, draws: int = MIN_DRAWS, heldout: int = 8, seed: int = 0,
                          batch: int = 512, force: bool = False) -> dict:
    """Score every complete run's recommendation under ``paths``; returns {"scored", "kept", "skipped"}."""
    from surge_bench.run import instantiate_plugin  # here: the run module imports the optimizers and objectives

    check_settings(tolerance, draws, heldout, seed, batch)
    recs, skipped = find_recommendations(paths)
    done = [(r.target.path / FILENAME).is_file() and not force for r in recs]
    kept = [r for r, d in zip(recs, done) if d]
    todo = [r for r, d in zip(recs, done) if not d]
    groups: dict[str, list[Recommendation]] = {}
    for r in todo:
        groups.setdefault(json.dumps(r.target.objective_cfg, sort_keys=True, default=str), []).append(r)
    scored = []
    for cfg_text, members in groups.items():
        objective_cfg = json.loads(cfg_text)
        try:
            objective = instantiate_plugin(OmegaConf.create(objective_cfg), "objective",
                                           rng=generators(int(seed))["objective"])
            offsets, no_heldout = heldout_starts(objective, objective_cfg, heldout, seed)
        except Exception as exc:  # noqa: BLE001 - an objective that no longer builds skips its runs, not all
            skipped += [(str(r.target.path), f"objective does not build: {type(exc).__name__}: {exc}") for r in members]
            continue
        space = objective.space
        z = perturbations(space.dim, draws, seed)
        designs, ok = [], []  # per run: [(name, x)], the designs it recommends
        for r in members:
            if r.target.best_x.shape != (space.dim,):
                skipped.append((str(r.target.path), f"best_x has {r.target.best_x.size} values, the objective {space.dim}"))
                continue
            mine = [("best", space.clip(r.target.best_x))]
            if r.mean_x is not None:
                mine.append(("mean", space.clip(r.mean_x)))
            designs.append(mine)
            ok.append(r)
        if not ok:
            continue
        X0 = np.vstack([x for mine in designs for _, x in mine])  # nominal, one row per design
        XT = np.vstack([perturbed_designs(space, x, z, tolerance) for mine in designs for _, x in mine])
        f0, _ = _evaluate(objective, X0, batch)
        ft, flt = _evaluate(objective, XT, batch)
        fh = np.column_stack([_evaluate(objective.with_starts((o,)), X0, batch)[0] for o in offsets]) \
            if offsets else np.empty((len(X0), 0))
        row = 0
        for r, mine in zip(ok, designs):
            entries = {}
            for name, x in mine:
                entries[name] = design_entry(space, x, f0[row], ft[row * draws:(row + 1) * draws],
                                             flt[row * draws:(row + 1) * draws], fh[row])
                row += 1
            recorded = r.target.recorded_bsf
            entries["best"]["f_recorded"] = recorded
            entries["best"]["nominal_matches_record"] = bool(recorded is not None and np.isclose(
                entries["best"]["f_nominal"], recorded, rtol=RAW_TOLERANCE, atol=0.0))
            doc = {"kind": "recommendation", "objective": objective.name, "optimizer": r.optimizer,
                   "tolerance": float(tolerance), "tolerance_units": "fraction of each parameter's nominal value "
                   "(normalised sigma)", "draws": draws, "seed": seed, "projection": "onto the objective's box",
                   "heldout_starts": list(offsets), "heldout_units": "m, initial hip-height offset",
                   "heldout_rule": "uniform over [-starts.height, +starts.height] from the seed, none an optimisation "
                   "start" if offsets else None, "heldout_missing": no_heldout,
                   "best": entries["best"], "mean": entries.get("mean"), "mean_missing": r.mean_missing,
                   "git_commit": git_commit(), "versions": versions(), "time": now_iso()}
            write_json(r.target.path / FILENAME, doc)
            scored.append((r, doc))
    return {"scored": scored, "kept": kept, "skipped": skipped}


def report(result: dict) -> list[str]:
    """The lines ``python -m surge_bench.robustness --tolerance`` prints."""
    lines = []
    if result["scored"]:
        lines.append(f"{'run':<44} {'design':<6} {'nominal':>10} {'tolerance mean':>15} {'std':>9} {'held-out':>10}")
        for r, doc in result["scored"]:
            for name in ("best", "mean"):
                e = doc[name]
                if e is None:
                    lines.append(f"{r.target.label:<44} {name:<6} {'—':>10}  ({doc['mean_missing']})")
                    continue
                held = "n/a" if e["f_heldout_mean"] is None else f"{e['f_heldout_mean']:.4f}"
                lines.append(f"{r.target.label:<44} {name:<6} {e['f_nominal']:10.4f} {e['f_tolerance_mean']:15.4f} "
                             f"{e['f_tolerance_std']:9.4f} {held:>10}")
    lines.append(f"recommendation: {len(result['scored'])} runs scored, {len(result['kept'])} already had "
                 f"{FILENAME} (--force recomputes), {len(result['skipped'])} skipped")
    lines += [f"  skipped {path}: {why}" for path, why in result["skipped"]]
    return lines
