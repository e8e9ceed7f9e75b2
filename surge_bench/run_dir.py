"""Run and sweep folders that never collide and are never silently reused.

- **Unique names.** ``${surge_bench.uid:}`` (registered here, cached per config like Hydra's
  ``${now:}``) is a random 6-hex token appended to the default folder names, so two runs started
  in the same second with the same names get two folders.
- **Claims.** Before Hydra writes anything, :class:`RunDirGuard` (a Hydra callback, so it works
  with every launcher) claims the run folder (single run) or the sweep folder (multirun) through
  :mod:`surge_bench.claims`: ``claim.json`` created with ``O_EXCL`` and locked for the owner's
  lifetime, so of two processes aimed at one folder only one proceeds, and a folder whose owner is
  alive is never taken over, even before it holds a record.
- **Where.** The working directory, any folder above it, and the empty name are refused as run or
  sweep folders (records would mix with the user's files); a folder that is a file, or that
  cannot be created or written, is one line naming the field, never a traceback.
- **Reuse.** A folder that already holds something is refused with one line naming it and the two
  switches, unless ``resume=true`` (keep it; each job then skips itself when its ``summary.json``
  is ``complete`` with the same :func:`config_hash`, and reruns incomplete, failed and interrupted
  jobs; ``multirun.yaml`` of the earlier sweep is kept as ``multirun.<time>.yaml``; a sweep whose
  complete jobs hold another config is refused up front, nothing renamed) or ``overwrite=true``,
  which deletes only what the harness wrote, and only from a folder the harness claimed
  (``claim.json``) and that holds no file of anyone else (:func:`surge_bench.claims.foreign_files`);
  anything else is refused and no byte changes. A folder whose writer is still alive (its claim's
  lock, :mod:`surge_bench.records.heartbeat`) is refused under both switches.
- **End of a sweep.** One summary line (jobs complete / skipped / failed / missing against the
  plan); exit code 2 when a job failed on a config error.

Hydra has no resume of its own (facebookresearch/hydra#1805 asks for it); this is the part Hydra's
callback API leaves to the application.
"""
from __future__ import annotations

import hashlib
import json
import logging
import secrets
import sys
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf, open_dict

from objectives.space import ConfigError
from surge_bench import claims, manifest
from surge_bench.claims import CLAIM
from surge_bench.records import live_status
from surge_bench.records import summary_or_none as read_summary  # a summary.json as a dict, None if unusable
from surge_bench.signals import stop_workers_on_signal

log = logging.getLogger("surge_bench")

RECORD_FILES = ("summary.json", "generations.csv", "population.csv")
#: keys left out of the config hash: the switches themselves and settings that do not change records
HASH_EXCLUDED = ("resume", "overwrite", "objective.threads")


def register_resolvers() -> None:
    """Register the ``surge_bench.uid`` resolver (a random hex id, cached per run) with OmegaConf."""
    if not OmegaConf.has_resolver("surge_bench.uid"):
        OmegaConf.register_new_resolver("surge_bench.uid", lambda: secrets.token_hex(3), use_cache=True)


# ---------------------------------------------------------------- config identity


def config_hash(cfg: DictConfig | dict) -> str:
    """sha256 (16 hex) of the resolved task config without :data:`HASH_EXCLUDED` keys (and without
    ``budget`` when it is null, so runs recorded before the key existed still match)."""
    if isinstance(cfg, DictConfig):
        if "hydra" in cfg:  # a launcher's job config: the hydra node is not part of the task (and may not resolve)
            cfg = cfg.copy()
            with open_dict(cfg):
                del cfg["hydra"]
        try:
            data = OmegaConf.to_container(cfg, resolve=True)
        except Exception:  # noqa: BLE001 - an unresolvable interpolation: hash its text
            data = OmegaConf.to_container(cfg, resolve=False)
    else:
        data = json.loads(json.dumps(cfg, default=str))
    data.pop("hydra", None)
    if "budget" in data and data["budget"] is None:  # no budget: hashes as before the key existed (resume)
        del data["budget"]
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


def refusal(field: str, folder: Path, what: str, can_resume: bool = True) -> str:
    """The one-line refusal to write into a folder that already holds records, with the options."""
    resume = "resume=true (skip jobs complete with the same config, rerun the rest) or " if can_resume else ""
    return f"{field}: {folder} already holds {what}; pass {resume}overwrite=true (replace it), or choose another {field}"


def _fs_error(field: str, folder: Path, exc: OSError) -> ConfigError:
    """A filesystem fault on folder as the one-line error of its field."""
    return ConfigError(f"{field}: cannot write {folder}: {exc.strerror or exc} (errno {exc.errno})")


def check_target(field: str, folder: Path) -> None:
    """Refuse (ConfigError) a run or sweep folder that is empty, the working directory or a folder
    above it, or an existing file (records must go into a folder of their own)."""
    if str(folder).strip() in ("", "."):
        raise ConfigError(f"{field}: {str(folder)!r} is the working directory; give the records a folder of "
                          f"their own (e.g. {field}=outputs/my_run)")
    resolved, cwd = Path(folder).resolve(), Path.cwd().resolve()
    if resolved == cwd or resolved in cwd.parents:
        raise ConfigError(f"{field}: {folder} is the working directory or a folder above it; give the records "
                          f"a folder of their own (e.g. {field}=outputs/my_run)")
    if Path(folder).exists() and not Path(folder).is_dir():
        raise ConfigError(f"{field}: {folder} is a file, not a folder; choose another {field}")
    for parent in Path(folder).parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(f"{field}: {parent} (above {folder}) is a file, not a folder; choose another {field}")
            break


def _claim(field: str, folder: Path, exclusive: bool, can_resume: bool, kind: str = "run") -> None:
    try:
        claims.claim(folder, exclusive=exclusive, kind=kind)
    except FileExistsError:  # another process claimed it a moment ago
        raise ConfigError(refusal(field, folder, "a run that another process started just now", can_resume)) from None
    except BlockingIOError:  # its owner took the lock between the check and now
        raise ConfigError(f"{field}: {folder} is being written by a live process "
                          f"({claims.claim_owner_alive(folder) or 'its claim is locked'}); wait for it or stop it") from None
    except OSError as exc:
        raise _fs_error(field, folder, exc) from None


def _status_word(folder: Path) -> str:
    summary = read_summary(folder)
    return f"a run (status {live_status(summary)[0]})" if summary else "records"


def folder_kind(folder: Path) -> str | None:
    """What folder's own top level is: ``"run"`` (claim.json with summary.json or Hydra's
    .hydra/config.yaml: a run or a tool's folder), ``"sweep"`` (multirun.yaml with claim.json or a
    job subfolder), or None — never judged by records somewhere below it."""
    folder = Path(folder)
    if (folder / "multirun.yaml").is_file() and not (folder / "multirun.yaml").is_symlink():
        jobs = [c for c in folder.iterdir() if c.is_dir() and not c.is_symlink()
                and ((c / "summary.json").is_file() or (c / ".hydra" / "overrides.yaml").is_file())]
        if (folder / CLAIM).is_file() or jobs:
            return "sweep"
    if (folder / CLAIM).is_file() and ((folder / "summary.json").is_file() or (folder / ".hydra" / "config.yaml").is_file()):
        return "run"
    return None


def _kind_refusal(field: str, folder: Path, found: str) -> ConfigError:
    if found == "sweep":
        return ConfigError(f"{field}: {folder} is a sweep folder (multirun.yaml); a single run never goes into it: "
                           f"resume or overwrite it as a sweep (-m hydra.sweep.dir={folder}) or choose another {field}")
    return ConfigError(f"{field}: {folder} is a single run's folder (claim.json, summary.json at its top); a sweep "
                       f"never goes into it: resume or overwrite it without -m (hydra.run.dir={folder}) or choose another {field}")


def guard_folder(field: str, folder: Path, resume: bool, overwrite: bool, backup: str | None = None,
                 can_resume: bool = True, before_backup=None, kind: str | None = None) -> None:
    """Claim folder for a new run or sweep, or refuse (ConfigError) — before anything is written.

    kind: ``"run"`` or ``"sweep"`` (default: a sweep when ``backup`` is set); resume and overwrite
    take only a folder whose own top level is of that kind (:func:`folder_kind`) and that holds no
    link. before_backup: called (may raise ConfigError) under resume after the folder's checks and
    before ``backup`` is renamed, so a refused resume leaves the folder as it was."""
    folder = Path(folder)
    kind = kind or ("sweep" if backup else "run")
    check_target(field, folder)
    try:
        occupied = folder.exists() and any(folder.iterdir())
    except OSError as exc:
        raise _fs_error(field, folder, exc) from None
    if not occupied:
        _claim(field, folder, True, can_resume, kind)
        return
    owner = claims.claim_owner_alive(folder)
    if owner:
        raise ConfigError(f"{field}: {folder} is being written by a live process ({owner}); "
                          f"wait for it or stop it before reusing the folder")
    if not (resume or overwrite):
        raise ConfigError(refusal(field, folder, _status_word(folder), can_resume))
    switch = "overwrite" if overwrite else "resume"
    linked = manifest.links(folder)
    if linked:
        raise ConfigError(f"{switch}: {folder / linked[0]} is a link; surge-bench never follows a link inside a run "
                          f"folder and nothing was changed: remove the link or choose another {field}")
    live = live_jobs(folder)
    if live:
        raise ConfigError(f"{field}: {folder} is still being written by a live run ({live[0]}); "
                          f"wait for it or stop it before resume / overwrite")
    found = folder_kind(folder)
    if found is not None and found != kind:
        raise _kind_refusal(field, folder, found)
    if overwrite:
        if not (folder / CLAIM).is_file():
            raise ConfigError(f"overwrite: {folder} was not written by surge-bench (no {CLAIM}); overwrite=true "
                              f"deletes only the harness's own folders: empty it yourself or choose another {field}")
        foreign = claims.foreign_files(folder)
        if foreign:
            more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
            raise ConfigError(f"overwrite: {folder} holds files surge-bench did not write ({foreign[0]}{more}); nothing "
                              f"was deleted: move them away or choose another {field}")
        try:
            claims.remove_harness_files(folder)
        except OSError as exc:
            raise _fs_error(field, folder, exc) from None
        _claim(field, folder, True, can_resume, kind)
        return
    if found is None:
        what = "claim.json and summary.json" if kind == "run" else "multirun.yaml and job folders"
        raise ConfigError(f"resume: {folder} holds no surge-bench {'run' if kind == 'run' else 'sweep'} at its own top "
                          f"level (no {what}); records somewhere below do not count: choose the folder of the run "
                          f"or sweep itself")
    if before_backup is not None:
        before_backup()
    try:
        if manifest.load(folder) is None:  # written by an older surge-bench: list its exact known files
            manifest.adopt_old_format(folder, kind)
        if backup and (folder / backup).exists():
            stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
            kept = f"{Path(backup).stem}.{stamp}{Path(backup).suffix}"
            (folder / backup).rename(folder / kept)
            manifest.note(folder, kept, declare=(backup,))
    except OSError as exc:
        raise _fs_error(field, folder, exc) from None
    _claim(field, folder, False, can_resume, kind)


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
    from surge_bench.records.sweep_plan import job_key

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


def check_launcher(config: DictConfig) -> None:
    """The launcher's worker count, checked before anything is claimed: joblib takes an integer >= 1
    or a negative one (-1 = every core, -2 = all but one, ...); 0 would fail only after the claim."""
    n_jobs = OmegaConf.select(config, "hydra.launcher.n_jobs", default=None)
    if n_jobs is None:
        return
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs == 0:
        raise ConfigError(f"hydra.launcher.n_jobs: must be an integer >= 1 (or -1 for every core), got {n_jobs!r}")


def resume_conflicts(config: DictConfig, sweep: Path) -> list[str]:
    """Jobs of the planned sweep whose folder under sweep already holds a complete run of another
    config (``name: old hash vs new``), so a resume can be refused before anything is renamed.

    Each planned job's config and folder are composed as the launcher will compose them (Hydra's
    config loader with the job's overrides, ``hydra.job.num`` set, then ``hydra.sweep.subdir``)."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    from surge_bench.records.sweep_plan import planned_jobs

    if not GlobalHydra.instance().is_initialized() or not any(Path(sweep).glob("*/summary.json")):
        return []
    loader = GlobalHydra.instance().config_loader()
    out = []
    try:
        for num, job in enumerate(planned_jobs(config)):
            job_cfg = loader.load_sweep_config(config, list(job))
            with open_dict(job_cfg):
                job_cfg.hydra.job.id, job_cfg.hydra.job.num = str(num), num
            HydraConfig.instance().set_config(job_cfg)  # the job's ${hydra:...} values, as run_job sets them
            folder = Path(sweep) / str(OmegaConf.select(job_cfg, "hydra.sweep.subdir"))
            summary = read_summary(folder) or {}
            new = config_hash(job_cfg)
            if summary.get("status") == "complete" and summary.get("config_hash") != new:
                out.append(f"{folder.name}: config_hash {summary.get('config_hash')} vs {new}")
    finally:
        HydraConfig.instance().set_config(config)
    return out


def _submitit_folder(config: DictConfig, sweep: Path) -> tuple[str, ...]:
    """The top folder of submitit's files inside the sweep folder (``.submitit``), when it is new or
    already the harness's: submitit alone writes into it."""
    value = OmegaConf.select(config, "hydra.launcher.submitit_folder", default=None)
    if value is None:
        return ()
    path, top = Path(str(value)).absolute(), sweep.absolute()
    if top not in path.parents:
        return ()
    name = path.relative_to(top).parts[0]
    owned = (manifest.load(sweep) or {}).get("folders", [])
    return (name,) if not (sweep / name).exists() or name in owned else ()


class RunDirGuard(Callback):
    """Claims the run / sweep folder before Hydra writes into it (released at its end), stops a
    sweep's workers on SIGTERM / SIGHUP (:mod:`surge_bench.signals`), summarises a sweep at its end."""

    def __init__(self) -> None:
        self.started = time.time()
        self._job_files: dict[str, set[str]] = {}  # job folder -> the files it held at the job's start

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        try:
            resume, overwrite = switches(config)  # the tools (landscape, ...) have only overwrite
            guard_folder("hydra.run.dir", Path(_select(config, "hydra.run.dir")), resume, overwrite,
                         can_resume="resume" in config, kind="run")
        except ConfigError as exc:
            _exit(exc)

    def on_run_end(self, config: DictConfig, **kwargs: Any) -> None:
        claims.release(Path(_select(config, "hydra.run.dir")))

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self.started = time.time()
        sweep = Path(_select(config, "hydra.sweep.dir"))
        try:
            resume, overwrite = switches(config)
            check_launcher(config)

            def refuse_changed_jobs() -> None:
                changed = resume_conflicts(config, sweep)
                if changed:
                    raise ConfigError(f"resume: {sweep} holds {len(changed)} complete job(s) of a different config "
                                      f"({changed[0]}); nothing was changed: use overwrite=true or another hydra.sweep.dir")

            guard_folder("hydra.sweep.dir", sweep, resume, overwrite, backup="multirun.yaml",
                         before_backup=refuse_changed_jobs)
            # Hydra's launcher writes multirun.yaml next, submitit its folder: both places are empty now
            manifest.note(sweep, declare=("multirun.yaml",), folders=_submitit_folder(config, sweep))
        except ConfigError as exc:
            _exit(exc)
        except OSError as exc:
            _exit(_fs_error("hydra.sweep.dir", sweep, exc))
        stop_workers_on_signal(f"sweep {sweep}")

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        """List the files Hydra has just written into the job's folder (its .hydra/, the log) in the
        folder's manifest (a sweep's job folder gets its own, naming the sweep), and remember what
        the folder holds, so that :meth:`on_job_end` lists what the job created."""
        from hydra.core.hydra_config import HydraConfig

        folder = Path(str(config.hydra.runtime.output_dir))
        if HydraConfig.get().mode != RunMode.RUN:
            sweep_id = (manifest.load(Path(_select(config, "hydra.sweep.dir"))) or {}).get("id")
            if manifest.load(folder) is None:
                if any(folder.iterdir()):  # a job an older surge-bench wrote (resume): its exact known files
                    manifest.adopt_old_format(folder, "job")
            manifest.note(folder, kind="job", sweep=sweep_id)
        hydra_dir = OmegaConf.select(config, "hydra.output_subdir", default=None)
        rels = [f"{hydra_dir}/{name}" for name in ("config.yaml", "hydra.yaml", "overrides.yaml")] if hydra_dir else []
        log_file = OmegaConf.select(config, "hydra.job_logging.handlers.file.filename", default=None)
        if log_file and Path(str(log_file)).parent.resolve() == folder.resolve():
            rels.append(Path(str(log_file)).name)
        manifest.note(folder, *rels)
        self._job_files[str(folder)] = {rel for rel, is_dir, link in manifest.walk(folder) if not is_dir}

    def on_job_end(self, config: DictConfig, **kwargs: Any) -> None:
        """List in the job folder's manifest every file the job created there (tool outputs
        included), and the sizes the listed files have grown to."""
        folder = Path(str(config.hydra.runtime.output_dir))
        before = self._job_files.pop(str(folder), None)
        if before is None or not folder.is_dir():
            return
        new = [rel for rel, is_dir, link in manifest.walk(folder)
               if not is_dir and not link and rel not in before and rel != manifest.NAME
               and not rel.startswith(f"{manifest.NAME}.")]
        manifest.note(folder, *new)
        manifest.refresh(folder)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from surge_bench.records.sweep_plan import job_key, planned_jobs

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
        cancelled = [d for d, s in summaries.items() if str(s.get("slurm_state", "")).startswith("CANCELLED")]
        failed = {d: s for d, s in summaries.items() if s.get("status") != "complete" and d not in cancelled}
        config_failed = [d for d, s in failed.items() if "ConfigError" in str(s.get("error"))] + refused
        missing = max(0, planned - len(summaries))
        line = (f"surge-bench: sweep {sweep}: {planned} jobs: {len(complete) - len(refused)} complete "
                f"({len(skipped)} skipped as already complete), {len(failed)} failed, "
                + (f"{len(cancelled)} cancelled by SLURM, " if cancelled else "")
                + (f"{len(refused)} refused (complete with a different config; kept), " if refused else "")
                + f"{missing} without records")
        if failed:
            first, s = next(iter(failed.items()))
            line += f"; first failure {first.name}: {s.get('error') or s.get('status')}"
        print(line, file=sys.stderr)
        manifest.refresh(sweep)
        claims.release(sweep)
        if config_failed or failed or missing or cancelled:
            sys.exit(2 if config_failed else 1)
