"""``python -m surge_bench [overrides]``: the Hydra entry point (thin; the work is in run.py)."""
from __future__ import annotations

import logging
import sys
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from objectives.space import ConfigError
from surge_bench.cli import config_error_exit, filesystem_error_exit, hydra_entry
from surge_bench.resources import parallel_jobs
from surge_bench.run import run

log = logging.getLogger("surge_bench")


def job(cfg: DictConfig, run_dir: Path) -> float:
    """One job. A config error or a filesystem fault ends a single run with one line (exit 2); in a
    multirun the job is recorded as failed and the sweep goes on (RunDirGuard prints one summary line at the end)."""
    hc = HydraConfig.get()
    single = hc.mode == RunMode.RUN
    try:
        summary = run(cfg, run_dir, progress=single and sys.stderr.isatty(),
                      choices=dict(hc.runtime.choices),
                      parallel_jobs=1 if single else parallel_jobs(hc.launcher))
    except ConfigError as exc:
        if single:
            config_error_exit(exc)
        log.error("config error: %s", exc)
        return float("nan")
    except OSError as exc:  # disk full, read-only: the records end at their last whole row
        if single:
            filesystem_error_exit(exc)
        log.error("filesystem error: %s", exc)
        return float("nan")
    if summary.get("skipped"):
        return summary.get("final_bsf")
    log.info("done: bsf %.6g after %d evaluations -> %s", summary["final_bsf"], summary["evaluations"],
             run_dir)
    return summary["final_bsf"]


cli = hydra_entry("config", job, allocation_threads=False)  # run() sets objective.threads (cores // jobs)


if __name__ == "__main__":
    cli()
