"""The jobs a sweep was planned to run, from its config (``multirun.yaml`` or the live config).

Uses Hydra's own override parser and BasicSweeper's expansion (the sweeper this project uses),
so the plan is exactly the list of jobs Hydra launches: ``hydra.sweeper.params`` (experiment
presets) followed by the command-line task overrides. Jobs are matched to their folders'
``.hydra/overrides.yaml`` by :func:`job_key`, which leaves out the ``resume`` / ``overwrite``
switches: a job skipped under ``resume=true`` without being launched (the SLURM launcher does not
submit it) keeps the overrides of the sweep that ran it and is still the same job.
"""
from __future__ import annotations

from pathlib import Path

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import DictConfig, OmegaConf

#: harness switches, not part of a job's identity (as in surge_bench.run_dir.HASH_EXCLUDED)
SWITCHES = ("resume", "overwrite")


def job_key(overrides) -> tuple[str, ...]:
    """A job's overrides without the :data:`SWITCHES`: what identifies the job within its sweep."""
    return tuple(o for o in map(str, overrides) if o.split("=", 1)[0].lstrip("+~") not in SWITCHES)


def planned_jobs(config: DictConfig | dict) -> list[tuple[str, ...]]:
    """Override tuples of every planned job, in launch order (job num = index)."""
    cfg = OmegaConf.create(config) if isinstance(config, dict) else config
    params = OmegaConf.select(cfg, "hydra.sweeper.params") or {}
    task = OmegaConf.select(cfg, "hydra.overrides.task") or []
    items = [f"{k}={v}" for k, v in OmegaConf.to_container(params, resolve=False).items()] if params else []
    items += [str(o) for o in OmegaConf.to_container(task, resolve=False)] if task else []
    overrides = OverridesParser.create().parse_overrides(items)
    batches = BasicSweeper.split_arguments(overrides, None)
    return [tuple(job) for batch in batches for job in batch]


def load_plan(sweep_dir: Path) -> list[tuple[str, ...]] | None:
    """Planned jobs of the sweep whose multirun.yaml is in sweep_dir (None when there is none)."""
    path = Path(sweep_dir) / "multirun.yaml"
    if not path.is_file():
        return None
    return planned_jobs(OmegaConf.load(path))
