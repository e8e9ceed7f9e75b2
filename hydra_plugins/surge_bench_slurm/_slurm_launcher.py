"""``hydra/launcher=slurm``: Hydra's submitit SLURM launcher with a bounded wait and resume.

Hydra's ``SlurmLauncher`` submits the sweep as one job array (``executor.map_array``) and then
blocks in ``job.results()``. Two things are added here, because the plugin leaves them open:

- **A job that dies without a result ends the sweep, in bounded time.** submitit learns a job's
  end from ``sacct``; without accounting (or before it records the job) it waits forever for a
  result file that a killed job never writes. Here a job is over once its result file exists or
  it has left ``squeue`` (checked every ``queue_poll_s``), and a job that left the queue is given
  ``result_grace_s`` for its result file to appear (slow shared file systems). One without is
  reported with its SLURM state (``scontrol show job``, else ``sacct``): its ``summary.json`` is
  marked ``interrupted`` (cancelled, preempted, timed out) or ``failed`` (anything else) with
  the job id, state and log file, and the sweep's summary line (``RunDirGuard``) counts it. A
  job that never started has no folder and is counted "without records".
- **A stopped sweep cancels its array.** SIGTERM, SIGINT or SIGHUP to the sweep's process runs
  ``scancel`` on the array it submitted (through the harness's stop handler,
  ``surge_bench.signals.on_stop``) before it exits, and its one line says how many tasks were
  still queued or running and were cancelled: no task starts after the signal.
- **``resume=true`` submits only the jobs still to do.** A job whose folder is complete with the
  same config hash (``surge_bench.run_dir.complete_with``, the test each job applies to
  itself) is not submitted at all; the array holds the others.

Everything else (executor parameters, the array, the job function) is the plugin's.

This module imports nothing of the harness: the run-folder functions it needs (is a folder complete
with this config, read and rewrite its summary) are handed in as :data:`HOOKS` by
``surge_bench.slurm_config.register`` when the harness package is imported, so the harness stays
below its Hydra shim (the package must live in ``hydra_plugins``: Hydra instantiates no launcher
class from anywhere else).
"""
from __future__ import annotations

import copy
import logging
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, filter_overrides
from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher as _SubmititSlurmLauncher
from omegaconf import OmegaConf, open_dict, read_write

log = logging.getLogger(__name__)

#: SLURM end states that mean "stopped from outside" (the run itself did not fail)
INTERRUPTED_STATES = ("CANCELLED", "PREEMPTED", "TIMEOUT", "DEADLINE", "REQUEUED")
#: launcher settings of ours, not sbatch parameters
OWN_KEYS = ("queue_poll_s", "result_grace_s")


@dataclass(frozen=True)
class RecordHooks:
    """The harness's run-folder functions the launcher calls (``surge_bench.run_dir``, ``.records``)."""

    complete_with: Callable  # (folder, config hash) -> the folder is complete with that config
    config_hash: Callable  # (task config) -> its hash
    read_summary: Callable  # (folder) -> summary.json as a dict, or None
    write_json: Callable  # (path, dict) -> None, written atomically
    now_iso: Callable  # () -> the time as ISO 8601
    on_stop: Callable  # (fn) -> None: fn() runs when the sweep is stopped by a signal (surge_bench.signals.on_stop)


HOOKS: RecordHooks | None = None  # set by surge_bench.slurm_config.register


def _hooks() -> RecordHooks:
    if HOOKS is None:
        raise RuntimeError("hydra/launcher=slurm: the surge_bench package was not imported "
                           "(it hands the launcher its record functions)")
    return HOOKS


class SlurmLauncher(_SubmititSlurmLauncher):
    """One SLURM array per sweep; returns when every job has a result or has left the queue."""

    def __init__(self, queue_poll_s: float = 15.0, result_grace_s: float = 60.0, **params: Any) -> None:
        super().__init__(**params)
        self.queue_poll_s = float(queue_poll_s)
        self.result_grace_s = float(result_grace_s)

    # ------------------------------------------------------------ which jobs to submit

    def _job_config(self, overrides: Sequence[str], idx: int):
        """(task config, job folder) of sweep job idx, resolved as Hydra's run_job will in the job."""
        sweep_config = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
        with open_dict(sweep_config.hydra.job):
            sweep_config.hydra.job.num = idx
        HydraConfig.instance().set_config(sweep_config)
        folder = Path(str(sweep_config.hydra.sweep.dir)) / str(sweep_config.hydra.sweep.subdir)
        task_cfg = copy.deepcopy(sweep_config)
        with read_write(task_cfg), open_dict(task_cfg):
            del task_cfg["hydra"]
        return task_cfg, folder

    def _plan(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int):
        """[(idx, overrides, folder, skip?)]: under resume, jobs complete with the same config are skipped."""
        hooks = _hooks()
        saved = HydraConfig.instance().cfg
        plan = []
        try:
            for idx, overrides in enumerate(job_overrides, start=initial_job_idx):
                task_cfg, folder = self._job_config(overrides, idx)
                skip = task_cfg.get("resume") is True and hooks.complete_with(folder, hooks.config_hash(task_cfg))
                plan.append((idx, list(overrides), folder, skip))
        finally:
            if saved is not None:
                HydraConfig.instance().set_config(saved)
        return plan

    # ------------------------------------------------------------ submission

    def _executor(self):
        """The plugin's executor, built from the launcher parameters exactly as its launch() does."""
        import submitit

        params = {k: v for k, v in self.params.items() if k not in OWN_KEYS}
        init_keys = {"max_num_timeout", "submitit_folder"}
        init = {"folder": params["submitit_folder"]}
        if "max_num_timeout" in params:
            init["slurm_max_num_timeout"] = params["max_num_timeout"]
        executor = submitit.AutoExecutor(cluster=self._EXECUTOR, **init)
        base = set(OmegaConf.structured(BaseQueueConf).keys())
        executor.update_parameters(**{k if k in base else f"{self._EXECUTOR}_{k}": v
                                      for k, v in params.items() if k not in init_keys})
        return executor

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        """Submit the jobs still to do as one array; wait (bounded) for each; one JobReturn per job."""
        assert self.config is not None and self.hydra_context is not None
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        log.info(f"Submitit 'slurm' sweep output dir : {sweep_dir}")
        plan = self._plan(job_overrides, initial_job_idx)
        returns: dict[int, JobReturn] = {}
        todo = []
        for idx, overrides, folder, skip in plan:
            log.info(f"\t#{idx} : {' '.join(filter_overrides(overrides))}" + ("  (complete; not submitted)" if skip else ""))
            if skip:
                returns[idx] = JobReturn(overrides=overrides, status=JobStatus.COMPLETED,
                                         _return_value=(_hooks().read_summary(folder) or {}).get("final_bsf"),
                                         working_dir=str(folder))
            else:
                todo.append((idx, overrides, folder))
        if todo:
            params = [(overrides, "hydra.sweep.dir", idx, f"job_id_for_{idx}", Singleton.get_state())
                      for idx, overrides, _ in todo]
            jobs = self._executor().map_array(self, *zip(*params))
            array = jobs[0].job_id.split("_")[0]
            _hooks().on_stop(lambda: cancel_array(array))  # SIGTERM / SIGINT / SIGHUP to the sweep: scancel
            log.info(f"SLURM array {jobs[0].job_id.split('_')[0]}: {len(jobs)} tasks "
                     f"(logs: {Path(str(self.params['submitit_folder'])).parent}/<array>_<task>/)")
            for (idx, overrides, folder), job in zip(todo, jobs):
                log.info(f"\t#{idx} -> SLURM job {job.job_id}")
            try:
                returns.update(self._wait(todo, jobs))
            except KeyboardInterrupt:  # SIGINT (Ctrl-C); SIGTERM / SIGHUP go through the harness's stop handler
                print(f"surge-bench: sweep {sweep_dir}: stopped by SIGINT; {cancel_array(array)}; running jobs are "
                      f"recorded interrupted: rerun with resume=true to finish", file=sys.stderr, flush=True)
                os._exit(128 + signal.SIGINT)
        return [returns[idx] for idx, *_ in plan]

    # ------------------------------------------------------------ bounded wait

    def _wait(self, todo, jobs) -> dict[int, JobReturn]:
        """Each job's JobReturn once it has a result, or has left the queue and the grace is over."""
        pending = {idx: (overrides, folder, job) for (idx, overrides, folder), job in zip(todo, jobs)}
        left_at: dict[int, float] = {}
        seen: dict[str, str] = {}  # the last squeue state of each job
        returns: dict[int, JobReturn] = {}
        next_queue_check = 0.0
        while pending:
            for idx, (overrides, folder, job) in list(pending.items()):
                if job.paths.result_pickle.exists():
                    try:
                        returns[idx] = job.results()[0]
                    except Exception as exc:  # noqa: BLE001 - submitit's own failure (the job's is in its JobReturn)
                        log.debug(f"{job.job_id}: {exc}")
                        returns[idx] = self._lost(overrides, folder, job, why=f"with submitit's {type(exc).__name__}")
                    del pending[idx]
            if not pending:
                break
            now = time.time()
            if now >= next_queue_check:
                queued = queued_jobs({job.job_id.split("_")[0] for *_, job in pending.values()})
                next_queue_check = now + self.queue_poll_s
                if queued is not None:
                    seen.update(queued)
                    for idx, (*_, job) in pending.items():
                        if job.job_id not in queued:
                            left_at.setdefault(idx, now)
            for idx in [i for i in pending if i in left_at and now - left_at[i] >= self.result_grace_s]:
                overrides, folder, job = pending.pop(idx)
                returns[idx] = self._lost(overrides, folder, job, last_seen=seen.get(job.job_id))
            time.sleep(0.5)
        return returns

    def _lost(self, overrides, folder: Path, job, why: str | None = None, last_seen: str | None = None) -> JobReturn:
        """A job that left the queue without a result (or with submitit's error ``why``): record
        SLURM's verdict in its summary.json (``last_seen``: its last state in squeue, for a job
        that SLURM no longer knows, such as a pending array task that was cancelled)."""
        hooks = _hooks()
        state = end_state(job.job_id, last_seen)
        status = "interrupted" if state.split()[0] in INTERRUPTED_STATES else "failed"
        error = f"SLURM job {job.job_id} ended {state} " + (why or "without a result") + f"; log: {job.paths.stderr}"
        summary = hooks.read_summary(folder)
        if summary is not None and summary.get("status") not in ("complete", "failed", "interrupted"):
            hooks.write_json(folder / "summary.json", {**summary, "status": status, "error": error,
                                                       "end_time": hooks.now_iso(), "slurm_state": state})
        elif summary is not None and summary.get("status") == "interrupted" and "slurm_state" not in summary:
            # the job recorded itself interrupted (SIGTERM from scancel): SLURM's verdict is added
            hooks.write_json(folder / "summary.json", {**summary, "slurm_state": state})
        log.error(f"{folder.name}: {error}" + ("" if summary is not None else " (the job never started: no records)"))
        return JobReturn(overrides=overrides, status=JobStatus.COMPLETED, _return_value=float("nan"),
                         working_dir=str(folder))


def queued_jobs(array_ids: set[str]) -> dict[str, str] | None:
    """{id (``<array>_<task>``): state} of these arrays' tasks still in the queue; None if squeue failed."""
    try:
        out = subprocess.run(["squeue", "-h", "-r", "-o", "%i %T", "-j", ",".join(sorted(array_ids))],
                             capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as exc:
        log.warning(f"squeue failed ({exc}); will ask again")
        return None
    if out.returncode != 0:
        if "Invalid job id" in out.stderr:  # every listed array has left the controller's memory
            return {}
        log.warning(f"squeue failed ({out.stderr.strip()}); will ask again")
        return None
    return dict((line.split() + ["?"])[:2] for line in out.stdout.splitlines() if line.strip())


def cancel_array(array_id: str) -> str:
    """scancel a submitted array; what was done, for the stop line ("SLURM array 12: 3 tasks cancelled")."""
    queued = queued_jobs({array_id})
    try:
        out = subprocess.run(["scancel", array_id], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.SubprocessError) as exc:
        return f"SLURM array {array_id}: scancel failed ({exc}); cancel it yourself: scancel {array_id}"
    if out.returncode != 0:
        return f"SLURM array {array_id}: scancel failed ({out.stderr.strip()}); cancel it yourself: scancel {array_id}"
    count = "its" if queued is None else str(len(queued))
    return f"SLURM array {array_id}: {count} tasks cancelled (scancel)"


def end_state(job_id: str, last_seen: str | None = None) -> str:
    """SLURM's end state of a finished job, e.g. ``CANCELLED (exit 0:15)``: from the controller
    (``scontrol``, while it remembers the job: MinJobAge), else accounting (``sacct``), else
    ``UNKNOWN`` with the last state squeue showed."""
    try:
        out = subprocess.run(["scontrol", "show", "job", "-o", job_id], capture_output=True, text=True, timeout=60)
        fields = dict(f.split("=", 1) for f in out.stdout.split() if "=" in f) if out.returncode == 0 else {}
        if fields.get("JobState"):
            return f"{fields['JobState']} (exit {fields.get('ExitCode', '?')})"
        out = subprocess.run(["sacct", "-n", "-X", "-P", "-o", "State,ExitCode", "-j", job_id],
                             capture_output=True, text=True, timeout=60)
        if out.returncode == 0 and out.stdout.strip():
            state, _, code = out.stdout.splitlines()[0].partition("|")
            return f"{state.split()[0]} (exit {code or '?'})"
    except (OSError, subprocess.SubprocessError):
        pass
    return f"UNKNOWN (left the queue while {last_seen or 'unseen'})"
