"""A Hydra callback that ends every multirun with one line: complete / failed / incomplete, and where.

Hydra's ``on_multirun_end`` is not called when a job fails (the sweeper re-raises the job's
error first), so the line is also printed at interpreter exit; whichever comes first prints it,
once. Counts come from the records (summary.json ``status``), not from the launcher, so they are
the same for joblib, submitit or the basic launcher.
"""
from __future__ import annotations

import atexit
import json
from collections import Counter
from pathlib import Path

from hydra.experimental.callback import Callback
from omegaconf import DictConfig


def sweep_statuses(sweep_dir: Path) -> Counter:
    """status -> number of job folders (folders holding .hydra/) under sweep_dir; "missing" for a
    job that wrote no summary.json, "unreadable" for one whose summary.json does not parse."""
    counts: Counter = Counter()
    for hydra_dir in sorted(Path(sweep_dir).glob("**/.hydra")):
        summary = hydra_dir.parent / "summary.json"
        if hydra_dir.parent == Path(sweep_dir):
            continue  # the sweep's own .hydra, not a job
        if not summary.is_file():
            counts["missing"] += 1
            continue
        try:
            counts[str(json.loads(summary.read_text()).get("status") or "unknown")] += 1
        except (OSError, ValueError):
            counts["unreadable"] += 1
    return counts


def summary_line(sweep_dir: Path) -> str:
    counts = sweep_statuses(sweep_dir)
    total = sum(counts.values())
    parts = [f"{counts.get('complete', 0)} complete", f"{counts.get('failed', 0)} failed"]
    parts += [f"{n} {'incomplete (running)' if k == 'running' else k}" for k, n in sorted(counts.items())
              if k not in ("complete", "failed")]
    return f"surge-bench: sweep finished: {total} jobs: {', '.join(parts)} -> {sweep_dir}"


class SweepSummary(Callback):
    def __init__(self) -> None:
        self._sweep_dir: Path | None = None

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        self._sweep_dir = Path(config.hydra.sweep.dir)
        atexit.register(self._report)

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        self._report()
        atexit.unregister(self._report)

    def _report(self) -> None:
        if self._sweep_dir is not None:
            print(summary_line(self._sweep_dir), flush=True)
            self._sweep_dir = None
