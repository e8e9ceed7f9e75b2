"""MLflow tracking as a Hydra callback: ``python -m surge_bench hydra/callbacks=mlflow ...``.

Each job becomes one MLflow run (extra ``[tracking]``; ``conf/hydra/callbacks/mlflow.yaml``):

- params: the job's flattened resolved config (summary.json ``config``: ``optimizer.eta0``, ...);
- metrics per generation (``step`` = generation): ``bsf``, ``gen_best``, ``sigma``, ``eta``,
  ``pop_mean_fitness``, ``evaluations`` from generations.csv; final: ``final_bsf``,
  ``final_gap``, ``evaluations_total``, ``time_per_generation_s``;
- tags: status (``complete`` / ``failed``), error, optimizer, objective, seed, git commit, run folder;
- artifacts: the whole run folder (records, .hydra, log).

The store defaults to ``sqlite:///outputs/mlflow.db`` with artifacts under ``outputs/mlartifacts``,
so ``mlflow ui --backend-store-uri sqlite:///outputs/mlflow.db`` browses and compares runs. The
store and the experiment are created once in the launching process (``on_multirun_start`` /
``on_run_start``), before any worker starts: two workers opening a fresh sqlite store at once race
on MLflow's schema migrations and lose runs. Workers then log at the end of their job, from the
records on disk (so MLflow holds exactly what the records hold); sqlite writers still contend for
the database lock, so every store call is retried with backoff, never for more than a few seconds
(MLflow's own retries of opening a store are cut to :data:`STORE_OPEN_RETRIES`). A store or artifact
folder that cannot be written is refused before the sweep in one line (:func:`check_writable`, exit 2).

Under ``resume=true`` a job already complete is skipped and writes nothing: its summary.json is
the same file (inode, mtime, size) at the job's end as at its start. Such a job is not logged
again when the experiment already holds a run of its folder (tag ``run_dir``); it is logged once
when it does not (a sweep first run without MLflow). A job that resume reruns wrote a new record
and is logged as a new MLflow run.

Written here rather than taken from a library: Hydra's callback API is the hook, MLflow's client is
the store; the glue (which records become which params and metrics) is this project's.
"""
from __future__ import annotations

import json
import logging
import math
import tempfile
import time
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

log = logging.getLogger("surge_bench.mlflow")

GENERATION_METRICS = ("bsf", "gen_best", "sigma", "eta", "pop_mean_fitness", "evaluations")
FINAL_METRICS = {"final_bsf": "final_bsf", "final_population_gap": "final_gap", "evaluations": "evaluations_total",
                 "median_time_per_generation_s": "time_per_generation_s"}
MAX_PARAM_VALUE = 6000  # MLflow's limit on a param value
RETRIES = 7  # backoff 0.1 s doubling: at most 6.3 s of waiting in all
#: MLflow's own retries of opening a store (mlflow.store.db.utils, 10 by default: ~100 s of sleeps) -> 0.4 s
STORE_OPEN_RETRIES = 3


def check_writable(tracking_uri: str, artifact_root: str) -> None:
    """Refuse (ConfigError, one line naming the setting) a tracking store or artifact folder that
    cannot be written, before the sweep starts (MLflow itself would retry for about 100 s per call)."""
    from objectives.space import ConfigError

    folders = [("tracking_uri", Path(tracking_uri[len("sqlite:///"):]), True)] if tracking_uri.startswith("sqlite:///") \
        else [("tracking_uri", Path(tracking_uri[len("file://"):] if tracking_uri.startswith("file://") else tracking_uri),
               False)] if "://" not in tracking_uri or tracking_uri.startswith("file://") else []
    folders.append(("artifact_root", Path(artifact_root), False))
    for key, path, is_db in folders:
        folder = path.parent if is_db else path
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=folder):
                pass
            if is_db and path.exists():
                with open(path, "r+b"):
                    pass
        except OSError as exc:
            raise ConfigError(f"hydra.callbacks.mlflow.{key}: cannot write {path if is_db else folder}: "
                              f"{exc.strerror or exc} (errno {exc.errno}); choose a writable place "
                              f"(hydra.callbacks.mlflow.{key}=...) or run without hydra/callbacks=mlflow") from None


def _retry(call, *args, **kwargs):
    """call(*args, **kwargs), retried with backoff while sqlite reports a lock (parallel workers)."""
    delay = 0.1
    for attempt in range(RETRIES):
        try:
            return call(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - MlflowException / sqlalchemy OperationalError
            if attempt == RETRIES - 1 or "locked" not in str(exc).lower():
                raise
            time.sleep(delay)
            delay *= 2


def _client(tracking_uri: str):
    import mlflow.store.db.utils as db_utils
    from mlflow.tracking import MlflowClient

    db_utils.MAX_RETRY_COUNT = min(db_utils.MAX_RETRY_COUNT, STORE_OPEN_RETRIES)  # no module setting exists for it
    return MlflowClient(tracking_uri=tracking_uri)


def ensure_store(tracking_uri: str, experiment: str, artifact_root: str) -> str:
    """Create the store (schema migrations) and the experiment if absent; returns the experiment id."""
    if tracking_uri.startswith("sqlite:///"):
        Path(tracking_uri[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
    client = _client(tracking_uri)
    found = _retry(client.get_experiment_by_name, experiment)
    if found is not None:
        return found.experiment_id
    Path(artifact_root).mkdir(parents=True, exist_ok=True)
    try:
        return _retry(client.create_experiment, experiment, artifact_location=Path(artifact_root).resolve().as_uri())
    except Exception:  # noqa: BLE001 - created meanwhile by another process
        found = client.get_experiment_by_name(experiment)
        if found is None:
            raise
        return found.experiment_id


def _param_value(value) -> str:
    text = json.dumps(value) if isinstance(value, (list, dict)) else str(value)
    return text[:MAX_PARAM_VALUE]


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def log_run_folder(run_dir: Path, tracking_uri: str, experiment: str, artifact_root: str) -> str:
    """Log one run folder's records as an MLflow run; returns the MLflow run id."""
    import pandas as pd
    from mlflow.entities import Metric, Param

    run_dir = Path(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").is_file() else {}
    client = _client(tracking_uri)
    experiment_id = ensure_store(tracking_uri, experiment, artifact_root)
    status = str(summary.get("status") or "missing")
    tags = {"status": status, "run_dir": str(run_dir.resolve()), "optimizer": summary.get("optimizer"),
            "objective": summary.get("objective"), "seed": summary.get("seed"),
            "git_commit": summary.get("git_commit"), "error": (summary.get("error") or "")[:5000]}
    run = _retry(client.create_run, experiment_id, run_name=run_dir.name,
                 tags={k: str(v) for k, v in tags.items() if v is not None})
    rid = run.info.run_id
    params = [Param(k, _param_value(v)) for k, v in sorted((summary.get("config") or {}).items())]
    for i in range(0, len(params), 100):  # MLflow takes at most 100 params per batch
        _retry(client.log_batch, rid, params=params[i:i + 100])
    now = int(time.time() * 1000)
    metrics = []
    gens_path = run_dir / "generations.csv"
    if gens_path.is_file() and gens_path.stat().st_size:
        gens = pd.read_csv(gens_path, on_bad_lines="skip")
        for _, row in gens.iterrows():
            step = int(row["generation"])
            metrics += [Metric(k, float(row[k]), now, step) for k in GENERATION_METRICS
                        if k in row and _finite(float(row[k]))]
    metrics += [Metric(name, float(summary[key]), now, 0) for key, name in FINAL_METRICS.items()
                if _finite(summary.get(key))]
    for i in range(0, len(metrics), 1000):  # MLflow takes at most 1000 metrics per batch
        _retry(client.log_batch, rid, metrics=metrics[i:i + 1000])
    _retry(client.log_artifacts, rid, str(run_dir))
    _retry(client.set_terminated, rid, "FINISHED" if status == "complete" else "FAILED")
    return rid


def fingerprint(path: Path) -> tuple[int, int, int] | None:
    """(inode, mtime_ns, size) of a file, None when absent: summary.json is rewritten atomically
    (a new inode), so an equal fingerprint means the job did not write it."""
    try:
        st = Path(path).stat()
    except OSError:
        return None
    return st.st_ino, st.st_mtime_ns, st.st_size


def logged_run(run_dir: Path, tracking_uri: str, experiment: str) -> str | None:
    """The id of an MLflow run of the experiment logged from ``run_dir`` (tag ``run_dir``), or None."""
    client = _client(tracking_uri)
    found = _retry(client.get_experiment_by_name, experiment)
    if found is None:
        return None
    target = str(Path(run_dir).resolve())
    name = Path(run_dir).name
    where = f"attributes.run_name = '{name}'" if "'" not in name and "\\" not in name else ""
    token = None
    while True:
        page = _retry(client.search_runs, [found.experiment_id], filter_string=where, max_results=1000,
                      page_token=token)
        for run in page:
            if run.data.tags.get("run_dir") == target:
                return run.info.run_id
        token = page.token
        if not token:
            return None


class MLflowCallback(Callback):
    def __init__(self, tracking_uri: str = "sqlite:///outputs/mlflow.db", experiment: str = "surge-bench",
                 artifact_root: str = "outputs/mlartifacts") -> None:
        self.tracking_uri, self.experiment, self.artifact_root = tracking_uri, experiment, artifact_root

    # launching process: check the store is writable, create it once, before any worker opens it
    def _open_store(self) -> None:
        from objectives.space import ConfigError
        from surge_bench.cli import config_error_exit

        try:
            check_writable(self.tracking_uri, self.artifact_root)
        except ConfigError as exc:
            config_error_exit(exc)
        ensure_store(self.tracking_uri, self.experiment, self.artifact_root)

    def on_run_start(self, config: DictConfig, **kwargs) -> None:
        self._open_store()

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        self._open_store()

    # every job, in its own process: note its summary.json, then log its records
    def on_job_start(self, config: DictConfig, **kwargs) -> None:
        run_dir = Path(HydraConfig.get().runtime.output_dir)
        self._at_start = (str(run_dir), fingerprint(run_dir / "summary.json"))

    def on_job_end(self, config: DictConfig, job_return, **kwargs) -> None:
        run_dir = Path(HydraConfig.get().runtime.output_dir)
        before = getattr(self, "_at_start", None)
        untouched = before is not None and before[1] is not None and before == (
            str(run_dir), fingerprint(run_dir / "summary.json"))
        try:
            if untouched:  # resume skipped it: log it only if the store does not hold it yet
                rid = logged_run(run_dir, self.tracking_uri, self.experiment)
                if rid is not None:
                    log.info("mlflow: %s skipped by resume, already logged as run %s", run_dir.name, rid)
                    return
            rid = log_run_folder(run_dir, self.tracking_uri, self.experiment, self.artifact_root)
            log.info("mlflow: logged %s as run %s (%s)", run_dir.name, rid, self.tracking_uri)
        except Exception as exc:  # noqa: BLE001 - tracking must never cost the run its records
            log.error("mlflow: could not log %s: %s: %s", run_dir, type(exc).__name__, exc)
