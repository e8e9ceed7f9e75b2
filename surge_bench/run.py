"""One optimisation run: build objective and optimizer from the config, step, record.

Kept free of Hydra's globals (the entry point passes the run directory and mode in), so tests and
other launchers can call :func:`run` directly. Before anything is built the run folder is checked
(:func:`surge_bench.run_dir.prepare_job`: refuse reuse, or under ``resume`` skip a complete run of
the same config); ``objective.threads: null`` becomes the non-oversubscribing default of
:mod:`surge_bench.resources`.
"""
from __future__ import annotations

import logging
import math
from pathlib import Path

import hydra.utils
from hydra.errors import InstantiationException
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from objectives.space import ConfigError
from surge_bench.budget import budget_generations, next_overruns, open_ended
from surge_bench.config_check import check_run_config
from surge_bench.gradcheck import gradient_check
from surge_bench.provenance import git_commit, versions
from surge_bench.records import Recorder, flat_config, now_iso, write_json
from surge_bench.resources import simulator_threads, slurm_job
from surge_bench.run_dir import config_hash, prepare_job, read_summary, switches
from surge_bench.seeding import generators
from surge_bench.signals import Interrupted, deferred, exit_interrupted, job_signals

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
            raise ConfigError(f"{group}: {_unexpected(cause, group, tuple(kwargs))}") from None
        raise
    except TypeError as exc:  # a nested settings dataclass (e.g. CostSettings) got an unknown key
        if "unexpected keyword argument" in str(exc):
            raise ConfigError(f"{group}: {_unexpected(exc, group, tuple(kwargs))}") from None
        raise


def _unexpected(exc: TypeError, group: str = "", harness: tuple = ()) -> str:
    """'CostSettings.__init__() got an unexpected keyword argument 'w_foo'' -> unknown key + allowed keys; a key
    of ``harness`` (what the harness itself passes, e.g. rng) is named as such, not as the user's."""
    import inspect
    import re

    text = str(exc)
    match = re.match(r"(\w+)\.__init__\(\) got an unexpected keyword argument '(\w+)'", text)
    if not match:
        return text
    owner, key = match.groups()
    if key in harness:
        return (f"{owner} takes no '{key}', which the harness passes to every {group} (not a config key): "
                f"give its constructor a parameter {key}=None")
    tb = exc.__traceback__  # the settings class is a global of the frame that called it
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    scope = tb.tb_frame.f_globals if tb is not None else {}
    cls = scope.get(owner) or next((getattr(m, owner) for m in scope.values()
                                    if inspect.ismodule(m) and inspect.isclass(getattr(m, owner, None))), None)
    allowed = ", ".join(inspect.signature(cls).parameters) if inspect.isclass(cls) else ""
    return f"unknown key '{key}' for {owner}" + (f"; allowed: {allowed}" if allowed else "")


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


def build(cfg: DictConfig, parallel_jobs: int = 1):
    """Objective and optimizer for cfg (raises ConfigError before anything runs).

    ``parallel_jobs``: jobs running beside this one on the same cores; an unset
    ``objective.threads`` becomes cores // parallel_jobs (surge_bench.resources). With ``budget``
    set, ``cfg.generations`` is replaced by the whole generations the budget buys
    (:mod:`surge_bench.budget`) and the optimizer is built for them, from a fresh generator of the
    same seed: the records are those of a run configured with that ``generations``."""
    check_run_config(cfg)
    display_meta(cfg.get("optimizer"), "optimizer")
    generations = cfg.get("generations")
    if isinstance(generations, bool) or not isinstance(generations, int) or generations < 1:
        raise ConfigError(f"generations: must be an integer >= 1, got {generations!r}")
    rngs = generators(cfg.get("seed"))
    extra = {}
    if "threads" in cfg.objective and cfg.objective.threads is None:
        extra["threads"] = simulator_threads(parallel_jobs)
    objective = instantiate_plugin(cfg.objective, "objective", rng=rngs["objective"], **extra)
    optimizer = instantiate_plugin(cfg.optimizer, "optimizer", space=objective.space, rng=rngs["optimizer"])
    if cfg.get("budget") is not None:  # generations follow from the budget; the optimizer is built for them
        cfg.generations = budget_generations(cfg.budget, optimizer)
        optimizer = instantiate_plugin(cfg.optimizer, "optimizer", space=objective.space,
                                       rng=generators(cfg.get("seed"))["optimizer"])
    optimizer.check_objective(objective)
    return objective, optimizer


def run_meta(cfg: DictConfig, choices: dict | None = None) -> dict:
    """Run metadata for summary.json: optimizer, display, objective, seed, generations, budget, ..."""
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
        "budget": cfg.get("budget"),
        "versions": versions(),
        "git_commit": git_commit(),
        "slurm": slurm_job(),
        "config": _flat_config_or_none(cfg),
    }


def _flat_config_or_none(cfg: DictConfig) -> dict | None:
    """flat_config, or None when the config cannot be resolved (the error is the run's to report)."""
    try:
        return flat_config(cfg)
    except Exception:  # noqa: BLE001 - an unresolvable config fails in build() with its own message
        return None


def write_failed(run_dir: Path, meta: dict, error: str) -> None:
    """A trace for a run that could not even start (invalid config)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    summary = {"status": "failed", "error": error, **meta, "generations_done": 0,
               "start_time": now_iso(), "end_time": now_iso()}
    write_json(run_dir / "summary.json", summary)


class _Progress:
    """One tqdm bar (single runs on a terminal) with logging routed through it, or nothing."""

    def __init__(self, total: int, meta: dict, enabled: bool):
        self.enabled = enabled
        self.bar = tqdm(total=total, disable=not enabled, desc=f"{meta['optimizer']}/{meta['objective']}",
                        leave=False, dynamic_ncols=True)
        self._redirect = logging_redirect_tqdm(loggers=[logging.getLogger()]) if enabled else None

    def __enter__(self):
        if self._redirect is not None:
            root = logging.getLogger()
            before = set(root.handlers)
            consoles = [h.level for h in root.handlers if type(h) is logging.StreamHandler]
            self._redirect.__enter__()
            for handler in set(root.handlers) - before:  # tqdm's handler does not keep the console's level
                handler.setLevel(min(consoles, default=logging.NOTSET))
        return self

    def __exit__(self, *exc):
        if self._redirect is not None:
            self._redirect.__exit__(*exc)
        self.bar.close()
        return False


def _report_generation(progress: _Progress, g: int, row: dict) -> None:
    """Per generation: a DEBUG line (the run's log file; the console shows INFO) and the bar's postfix."""
    log.debug("gen %3d  bsf %.6g  gen_best %.6g  sigma %.4g  eta %.4g  time %.3fs", g, row["bsf"],
              row["gen_best"], row["sigma"], row["eta"], row["time_s"])
    if progress.enabled:
        progress.bar.update(1)
        progress.bar.set_postfix(bsf=f"{row['bsf']:.4g}", sigma=f"{row['sigma']:.3g}")  # redraws the bar


def run(cfg: DictConfig, run_dir: Path, progress: bool = False, choices: dict | None = None,
        parallel_jobs: int = 1) -> dict:
    """Run cfg.generations generations into run_dir; returns the final summary.

    A run_dir that already holds records is refused (ConfigError, nothing touched) unless
    ``resume`` (a complete run of the same config is returned as it is, with ``skipped``: True) or
    ``overwrite`` is set."""
    run_dir = Path(run_dir)
    resume, overwrite = switches(cfg)
    cfg_hash = config_hash(cfg)
    if prepare_job(run_dir, cfg_hash, resume, overwrite) == "skip":
        log.info("resume: %s is complete with the same config (%s); skipped", run_dir, cfg_hash)
        return {**read_summary(run_dir), "skipped": True}
    meta = {**run_meta(cfg, choices), "config_hash": cfg_hash}
    try:
        objective, optimizer = build(cfg, parallel_jobs)
        meta["objective_info"] = objective.describe()  # may build the policy's compiled kernel (sim_path)
    except ConfigError as exc:
        write_failed(run_dir, meta, f"{type(exc).__name__}: {exc}")
        raise
    if cfg.get("budget") is not None:  # the generations the budget bought
        meta.update(generations=cfg.generations, config=_flat_config_or_none(cfg))
    _log_paths(meta["objective_info"])
    recorder = Recorder(run_dir, objective.space, meta)
    record = cfg.get("record") or {}
    check_step = float(record.get("gradient_check_step", 0.02)) if record.get("gradient_check") and objective.has_surrogate else 0.0
    try:
        stop_at_budget = cfg.get("budget") is not None and open_ended(optimizer)
        with job_signals(), _Progress(cfg.generations, meta, progress) as bar:
            for g in range(cfg.generations):
                if stop_at_budget and next_overruns(recorder.evaluations, cfg.budget, optimizer):
                    break
                gen = optimizer.step(objective, g)
                if check_step:
                    gen.extras.update({f"gc_{k}": v for k, v in gradient_check(objective, gen.mean[None], check_step)[0].items()})
                with deferred():  # SIGTERM / SIGHUP wait for whole rows (surge_bench.signals)
                    row = recorder.write(g, gen)
                _report_generation(bar, g, row)
    except BaseException as exc:  # noqa: BLE001 - recorded, then re-raised
        status = "interrupted" if isinstance(exc, (KeyboardInterrupt, SystemExit)) else "failed"
        recorder.finish(status, f"{type(exc).__name__}: {exc}")
        if isinstance(exc, Interrupted):  # a pool worker would catch the SystemExit and start the next job
            exit_interrupted(exc, f"{run_dir}: {exc}; recorded interrupted after {recorder.summary['generations_done']} "
                                  f"generations")
        raise
    if stop_at_budget:  # the generations the budget let it run (summary.json's plan = what ran)
        recorder.summary["generations"] = recorder.summary["generations_done"]
    stop = getattr(getattr(optimizer, "es", None), "stop", None)
    recorder.finish("complete", pycma_stop=dict(stop()) if callable(stop) else None, f_x0=start_value(objective))
    return recorder.summary


def _log_paths(info: dict) -> None:
    """One INFO line naming the simulator loop and the surrogate pass the run uses (objective_info's
    sim_path / surrogate_path, docs/records.md), with the reason of a fallback."""
    said = [f"{kind} {info[f'{kind}_path']}" + (f" ({info[f'{kind}_path_reason']})" if info.get(f"{kind}_path_reason") else "")
            for kind in ("sim", "surrogate") if f"{kind}_path" in info]
    if said:
        log.info("paths: %s", "; ".join(said))


def start_value(objective) -> float | None:
    """f(x0): the objective at its start design, the top of the suite's target ladder
    (:mod:`analysis.suite`). Evaluated once after the last generation, outside the optimizer's
    counted budget, so generations.csv and population.csv are byte for byte what they are without
    it; None where the value is not finite (a start that falls) or the evaluation fails (the run's
    own records are complete; a warning says why)."""
    try:
        value = float(objective.evaluate(objective.space.x0[None])[0])
    except Exception as exc:  # noqa: BLE001 - the run is complete; only the ladder's top is missing
        log.warning("f(x0) not recorded: %s: %s", type(exc).__name__, exc)
        return None
    return value if math.isfinite(value) else None
