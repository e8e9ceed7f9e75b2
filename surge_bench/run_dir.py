"""Run and sweep folders that never collide and are never silently reused.

- **Unique names.** ``${surge_bench.uid:}`` (registered here, cached per config like Hydra's
  ``${now:}``) is a random 6-hex token appended to the default folder names, so two runs started
  in the same second with the same names get two folders.
- **Claims.** Before Hydra writes anything, :class:`RunDirGuard` (a Hydra callback, so it works
  with every launcher) claims the run folder (single run) or the sweep folder (multirun) by
  creating ``claim.json`` with ``O_EXCL``: of two processes aimed at one folder only one proceeds.
- **Reuse.** A folder that already holds something is refused with one line naming it and the two
  switches, unless ``resume=true`` (keep it; each job then skips itself when its ``summary.json``
  is ``complete`` with the same :func:`config_hash`, and reruns incomplete, failed and interrupted
  jobs; ``multirun.yaml`` of the earlier sweep is kept as ``multirun.<time>.yaml``) or
  ``overwrite=true`` (the folder is removed first). A folder whose writer is still alive
  (:mod:`surge_bench.heartbeat`) is refused under both switches.
- **End of a sweep.** One summary line (jobs complete / skipped / failed / missing against the
  plan); exit code 2 when a job failed on a config error.

Hydra has no resume of its own (facebookresearch/hydra#1805 asks for it); this is the part Hydra's
callback API leaves to the application.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import secrets
import shutil
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from objectives.space import ConfigError
from surge_bench.heartbeat import heartbeat, live_status

log = logging.getLogger("surge_bench")

CLAIM = "claim.json"
RECORD_FILES = ("summary.json", "generations.csv", "population.csv")
#: keys left out of the config hash: the switches themselves and settings that do not change records
HASH_EXCLUDED = ("resume", "overwrite", "objective.threads")


def register_resolvers() -> None:
    """Register the ``surge_bench.uid`` resolver (a random hex id, cached per run) with OmegaConf."""
    if not OmegaConf.has_resolver("surge_bench.uid"):
        OmegaConf.register_new_resolver("surge_bench.uid", lambda: secrets.token_hex(3), use_cache=True)


# ---------------------------------------------------------------- config identity


def config_hash(cfg: DictConfig | dict) -> str:
    """sha256 (16 hex) of the resolved task config without :data:`HASH_EXCLUDED` keys."""
    if isinstance(cfg, DictConfig):
        try:
            data = OmegaConf.to_container(cfg, resolve=True)
        except Exception:  # noqa: BLE001 - an unresolvable interpolation: hash its text
            data = OmegaConf.to_container(cfg, resolve=False)
    else:
        data = json.loads(json.dumps(cfg, default=str))
    data.pop("hydra", None)
    for dotted in HASH_EXCLUDED:
        *parents, last = dotted.split(".")
        node = data
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict):
            node.pop(last, None)
    text = json.dumps(data, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def switches(cfg) -> tuple[bool, bool]:
    """(resume, overwrite) from a config, checked: both must be booleans and not both true."""
    values = []
    for key in ("resume", "overwrite"):
        value = cfg.get(key, False) if cfg is not None else False
        if not isinstance(value, bool):
            raise ConfigError(f"{key}: must be true or false, got {value!r}")
        values.append(value)
    if all(values):
        raise ConfigError("resume, overwrite: choose one (resume=true keeps complete jobs, overwrite=true replaces all)")
    return values[0], values[1]


# ---------------------------------------------------------------- folders


def read_summary(run_dir: Path) -> dict | None:
    """A run folder's summary.json as a dict; None when missing or unreadable."""
    path = Path(run_dir) / "summary.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def has_records(run_dir: Path) -> bool:
    """Whether the folder holds any run record file."""
    return any((Path(run_dir) / name).exists() for name in RECORD_FILES)


def live_jobs(root: Path) -> list[str]:
    """Folders under root (itself included) whose summary.json is ``running`` with a live writer."""
    out = []
    for path in sorted(Path(root).rglob("summary.json")) if Path(root).is_dir() else []:
        summary = read_summary(path.parent)
        if summary and live_status(summary)[0] == "running":
            out.append(str(path.parent))
    return out


def claim(folder: Path, exclusive: bool = True) -> None:
    """Create folder and claim.json (O_EXCL when exclusive: fails if another process claimed it)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    flags = os.O_WRONLY | os.O_CREAT | (os.O_EXCL if exclusive else os.O_TRUNC)
    fd = os.open(folder / CLAIM, flags, 0o644)
    with os.fdopen(fd, "w") as fh:
        json.dump({**heartbeat(), "argv": sys.argv}, fh, indent=2)


def refusal(field: str, folder: Path, what: str, can_resume: bool = True) -> str:
    """The one-line refusal to write into a folder that already holds records, with the options."""
    resume = "resume=true (skip jobs complete with the same config, rerun the rest) or " if can_resume else ""
    return f"{field}: {folder} already holds {what}; pass {resume}overwrite=true (replace it), or choose another {field}"


def guard_folder(field: str, folder: Path, resume: bool, overwrite: bool, backup: str | None = None,
                 can_resume: bool = True) -> None:
    """Claim folder for a new run or sweep, or refuse (ConfigError) — before anything is written."""
    folder = Path(folder)
    occupied = folder.exists() and any(folder.iterdir())
    if not occupied:
        try:
            claim(folder)
            return
        except FileExistsError:  # another process claimed it a moment ago
            raise ConfigError(refusal(field, folder, "a run that another process started just now", can_resume)) from None
    if not (resume or overwrite):
        summary = read_summary(folder)
        what = f"a run (status {summary.get('status')})" if summary else "records"
        raise ConfigError(refusal(field, folder, what, can_resume))
    live = live_jobs(folder)
    if live:
        raise ConfigError(f"{field}: {folder} is still being written by a live run ({live[0]}); "
                          f"wait for it or stop it before resume / overwrite")
    if overwrite:
        shutil.rmtree(folder)
        claim(folder)
        return
    if backup and (folder / backup).exists():
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
        (folder / backup).rename(folder / f"{Path(backup).stem}.{stamp}{Path(backup).suffix}")
    claim(folder, exclusive=False)


def complete_with(run_dir: Path, cfg_hash: str) -> bool:
    """Whether run_dir holds a complete run of this config hash: what ``resume`` skips."""
    summary = read_summary(run_dir) or {}
    return summary.get("status") == "complete" and summary.get("config_hash") == cfg_hash


def prepare_job(run_dir: Path, cfg_hash: str, resume: bool, overwrite: bool) -> str:
    """What a job does with its folder: ``"run"`` (records cleared if any) or ``"skip"`` (complete, same config).

    Raises ConfigError (nothing changed) for a folder that holds records without a switch, one
    still written by a live process, or, under resume, a complete run of a different config."""
    run_dir = Path(run_dir)
    if not has_records(run_dir):
        return "run"
    summary = read_summary(run_dir) or {}
    status, _ = live_status(summary) if summary else ("unreadable", None)
    if status == "running":
        raise ConfigError(f"run dir: {run_dir} is still being written by a live run "
                          f"(pid {summary['heartbeat']['pid']} on {summary['heartbeat']['host']})")
    if not (resume or overwrite):
        raise ConfigError(refusal("run dir", run_dir, f"a run (status {status})"))
    if resume and status == "complete":
        if complete_with(run_dir, cfg_hash):
            return "skip"
        raise ConfigError(f"resume: {run_dir} holds a complete run of a different config (config_hash "
                          f"{summary.get('config_hash')} vs {cfg_hash}); use overwrite=true or another folder")
    for name in RECORD_FILES:
        (run_dir / name).unlink(missing_ok=True)
    return "run"


# ---------------------------------------------------------------- the Hydra callback


def _select(cfg: DictConfig, key: str) -> str:
    """The resolved value of ``key``; the ``${hydra:...}`` resolvers of the default folder names need the
    Hydra config, which Hydra sets only after ``on_run_start``, so it is set here first (as run_job does)."""
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized() and "hydra" in cfg:
        HydraConfig.instance().set_config(cfg)
    return str(OmegaConf.select(cfg, key))


def _exit(exc: ConfigError) -> None:
    print(f"surge-bench: config error: {exc}", file=sys.stderr)
    sys.exit(2)


def _saved_overrides(run_dir: Path) -> tuple[str, ...] | None:
    from surge_bench.sweep_plan import job_key

    try:
        return job_key(OmegaConf.to_container(OmegaConf.load(Path(run_dir) / ".hydra" / "overrides.yaml")))
    except Exception:  # noqa: BLE001
        return None


def _saved_hash(run_dir: Path) -> str | None:
    """config_hash of the job config Hydra saved in run_dir/.hydra/config.yaml (None if unreadable)."""
    try:
        return config_hash(OmegaConf.load(Path(run_dir) / ".hydra" / "config.yaml"))
    except Exception:  # noqa: BLE001 - no verdict without a readable config
        return None


class RunDirGuard(Callback):
    """Claims the run / sweep folder before Hydra writes into it; summarises a sweep at its end."""

    def __init__(self) -> None:
        self.started = time.time()

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            resume, overwrite = switches(config)  # the tools (landscape, ...) have only overwrite
            guard_folder("hydra.run.dir", Path(_select(config, "hydra.run.dir")), resume, overwrite,
                         can_resume="resume" in config)
        except ConfigError as exc:
            _exit(exc)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self.started = time.time()
        try:
            resume, overwrite = switches(config)
            guard_folder("hydra.sweep.dir", Path(_select(config, "hydra.sweep.dir")), resume, overwrite,
                         backup="multirun.yaml")
        except ConfigError as exc:
            _exit(exc)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from surge_bench.sweep_plan import job_key, planned_jobs

        sweep = Path(_select(config, "hydra.sweep.dir"))
        try:
            planned = {job_key(job) for job in planned_jobs(config)}
        except Exception:  # noqa: BLE001 - the line then reports what is on disk
            planned = None
        summaries = {}
        for path in sorted(sweep.glob("*/summary.json")):
            if planned is None or _saved_overrides(path.parent) in planned:  # a job of this sweep
                summaries[path.parent] = read_summary(path.parent) or {}
        planned = len(summaries) if planned is None else len(planned)
        complete = [d for d, s in summaries.items() if s.get("status") == "complete"]
        untouched = [d for d in complete if (d / "summary.json").stat().st_mtime < self.started]
        # an untouched complete job whose config (as Hydra saved it for this sweep) differs was refused
        refused = [d for d in untouched if _saved_hash(d) not in (None, summaries[d].get("config_hash"))]
        skipped = [d for d in untouched if d not in refused]
        failed = {d: s for d, s in summaries.items() if s.get("status") != "complete"}
        config_failed = [d for d, s in failed.items() if "ConfigError" in str(s.get("error"))] + refused
        missing = max(0, planned - len(summaries))
        line = (f"surge-bench: sweep {sweep}: {planned} jobs: {len(complete) - len(refused)} complete "
                f"({len(skipped)} skipped as already complete), {len(failed)} failed, "
                + (f"{len(refused)} refused (complete with a different config; kept), " if refused else "")
                + f"{missing} without records")
        if failed:
            first, s = next(iter(failed.items()))
            line += f"; first failure {first.name}: {s.get('error') or s.get('status')}"
        print(line, file=sys.stderr)
        if config_failed or failed or missing:
            sys.exit(2 if config_failed else 1)
