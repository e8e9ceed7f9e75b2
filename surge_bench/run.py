"""One optimisation run: build objective and optimizer from the config, step, record.

Kept free of Hydra's globals (the entry point passes the run directory and mode in), so tests and
other launchers can call :func:`run` directly.
"""
from __future__ import annotations

import logging
from pathlib import Path

import hydra.utils
from hydra.errors import InstantiationException
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from objectives.space import ConfigError
from surge_bench.gradcheck import gradient_check
from surge_bench.provenance import git_commit, versions
from surge_bench.records import Recorder, now_iso, write_json
from surge_bench.seeding import generators

log = logging.getLogger("surge_bench")


# Keys of a plugin config that describe the plugin to the harness and are not constructor arguments.
PRESENTATION_KEYS = ("display",)


def instantiate_plugin(node: DictConfig, group: str, **kwargs):
    """hydra.utils.instantiate, with the plugin's own ConfigError surfaced as itself."""
    if "_target_" not in node:
        raise ConfigError(f"{group}: the config has no _target_ (choose one of the {group}/ configs)")
    if any(k in node for k in PRESENTATION_KEYS):  # resolved first: interpolations point into the full config
        node = OmegaConf.create({k: v for k, v in OmegaConf.to_container(node, resolve=True).items()
                                 if k not in PRESENTATION_KEYS})
    try:
        factory = hydra.utils.instantiate(node, _convert_="all", _partial_=True)
        return factory(**kwargs)
    except InstantiationException as exc:
        cause = exc.__cause__
        while cause is not None and not isinstance(cause, ConfigError) and cause.__cause__ is not None:
            cause = cause.__cause__
        if isinstance(cause, ConfigError):
            raise cause from None
        if isinstance(cause, TypeError) and "unexpected keyword argument" in str(cause):
            raise ConfigError(f"{group}: {cause}") from None
        raise


def display_meta(node: DictConfig | None, method: str) -> dict:
    """The optimizer config's ``display: {label, colour, order}`` (each optional), checked, with
    the label defaulting to the config name; carried into summary.json for the analysis."""
    raw = node.get("display") if node is not None else None
    raw = {} if raw is None else OmegaConf.to_container(raw, resolve=True) if OmegaConf.is_config(raw) else raw
    if not isinstance(raw, dict):
        raise ConfigError(f"optimizer.display: expected a mapping with label, colour, order; got {raw!r}")
    unknown = sorted(set(raw) - {"label", "colour", "order"})
    if unknown:
        raise ConfigError(f"optimizer.display: unknown keys {unknown}; allowed: label, colour, order")
    label, colour, order = raw.get("label", method), raw.get("colour"), raw.get("order")
    if not isinstance(label, str) or not label:
        raise ConfigError(f"optimizer.display.label: must be a non-empty string, got {label!r}")
    if colour is not None:
        from matplotlib.colors import is_color_like

        if not (isinstance(colour, str) and is_color_like(colour)):
            raise ConfigError(f"optimizer.display.colour: must be a matplotlib colour ('#RRGGBB', 'tab:blue', ...), "
                              f"got {colour!r}")
    if order is not None and (isinstance(order, bool) or not isinstance(order, (int, float)) or order != order):
        raise ConfigError(f"optimizer.display.order: must be a number, got {order!r}")
    return {"label": label, "colour": colour, "order": order}


def build(cfg: DictConfig):
    """Objective and optimizer for cfg (raises ConfigError before anything runs)."""
    display_meta(cfg.get("optimizer"), "optimizer")
    generations = cfg.get("generations")
    if isinstance(generations, bool) or not isinstance(generations, int) or generations < 1:
        raise ConfigError(f"generations: must be an integer >= 1, got {generations!r}")
    rngs = generators(cfg.get("seed"))
    objective = instantiate_plugin(cfg.objective, "objective", rng=rngs["objective"])
    optimizer = instantiate_plugin(cfg.optimizer, "optimizer", space=objective.space, rng=rngs["optimizer"])
    optimizer.check_objective(objective)
    return objective, optimizer


def run_meta(cfg: DictConfig, choices: dict | None = None) -> dict:
    choices = choices or {}
    method = choices.get("optimizer") or cfg.optimizer.get("name")
    try:
        display = display_meta(cfg.optimizer, str(method))
    except ConfigError:
        display = None  # build() reports it; the failed run's summary still gets written
    return {
        "optimizer": method,
        "display": display,
        "optimizer_target": cfg.optimizer.get("_target_"),
        "objective": choices.get("objective") or cfg.objective.get("name"),
        "seed": cfg.get("seed"),
        "generations": cfg.get("generations"),
        "versions": versions(),
        "git_commit": git_commit(),
    }


def write_failed(run_dir: Path, meta: dict, error: str) -> None:
    """A trace for a run that could not even start (invalid config)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    summary = {"status": "failed", "error": error, **meta, "generations_done": 0,
               "start_time": now_iso(), "end_time": now_iso()}
    write_json(run_dir / "summary.json", summary)


def run(cfg: DictConfig, run_dir: Path, progress: bool = False, choices: dict | None = None) -> dict:
    """Run cfg.generations generations into run_dir; returns the final summary."""
    run_dir = Path(run_dir)
    meta = run_meta(cfg, choices)
    try:
        objective, optimizer = build(cfg)
    except ConfigError as exc:
        write_failed(run_dir, meta, f"{type(exc).__name__}: {exc}")
        raise
    meta["objective_info"] = objective.describe()
    recorder = Recorder(run_dir, objective.space, meta)
    record = cfg.get("record") or {}
    check_step = float(record.get("gradient_check_step", 0.02)) if record.get("gradient_check") and objective.has_surrogate else 0.0
    try:
        for g in tqdm(range(cfg.generations), disable=not progress, desc=f"{meta['optimizer']}/{meta['objective']}",
                      leave=False):
            gen = optimizer.step(objective, g)
            if check_step:
                gen.extras.update({f"gc_{k}": v for k, v in gradient_check(objective, gen.mean[None], check_step)[0].items()})
            row = recorder.write(g, gen)
            log.info("gen %3d  bsf %.6g  gen_best %.6g  sigma %.4g  eta %.4g  time %.3fs", g, row["bsf"],
                     row["gen_best"], row["sigma"], row["eta"], row["time_s"])
    except BaseException as exc:  # noqa: BLE001 - recorded, then re-raised
        recorder.finish("failed", f"{type(exc).__name__}: {exc}")
        raise
    stop = getattr(getattr(optimizer, "es", None), "stop", None)
    recorder.finish("complete", pycma_stop=dict(stop()) if callable(stop) else None)
    return recorder.summary
