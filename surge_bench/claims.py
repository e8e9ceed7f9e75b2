"""Who owns a run or sweep folder, whether its owner is alive, and what the harness may delete.

- **Claim.** ``claim.json`` (pid, host, time, argv) is created with ``O_EXCL`` when a run or sweep
  starts, and its writer holds an exclusive ``flock`` on it for as long as it lives: another
  process on the same host learns that the owner is alive from a failed non-blocking lock, even
  while the owner has written nothing else yet (a sweep's launcher, a run still building its
  objective). The lock goes with the process (crash, SIGKILL), so a dead owner never blocks.
  Across hosts (a shared filesystem) a claim younger than :data:`surge_bench.records.heartbeat.MIN_STALE_S`
  counts as alive; the per-job heartbeats of ``summary.json`` cover the rest.
- **Ownership.** A folder is the harness's when it holds a ``claim.json`` and every file under it
  is one the harness or a tool of this project writes (:data:`HARNESS_FILES`): records, Hydra's
  ``.hydra/``, logs, sweep plans, tool outputs, submitit's folder. :func:`foreign_files` lists
  the others; ``overwrite=true`` refuses while there is any, and :func:`remove_harness_files`
  deletes only matching files (never following a link), so a user's file is never touched.

Written by hand: neither Hydra nor the standard library has a notion of a folder's owner.
``fcntl.flock`` is the standard library's advisory lock (POSIX).
"""
from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
import time
from fnmatch import fnmatch
from pathlib import Path

from surge_bench.records.heartbeat import MIN_STALE_S, heartbeat

CLAIM = "claim.json"

#: files the harness and its tools write, as glob patterns of the path relative to the claimed
#: folder (``*`` spans folders, so ``*/summary.json`` covers every job of a sweep)
HARNESS_FILES = (
    CLAIM, "*claim.json", "multirun.yaml", "multirun.*.yaml",
    "summary.json", "*/summary.json", "generations.csv", "*/generations.csv", "population.csv",
    "*/population.csv", "robustness.json", "*/robustness.json", "*.log", "*/.summary.json.*.tmp",
    ".summary.json.*.tmp", "*.hydra/config.yaml", "*.hydra/hydra.yaml", "*.hydra/overrides.yaml",
    ".submitit/*", "*/.submitit/*",
    # the tools' outputs (landscape, gradquality, render, bench, survey, policy report, training)
    "*landscape.csv", "*gradquality.csv", "*report.json", "*report.md", "*rollout.gif", "*timeseries.png",
    "*bench.json", "*survey.md", "*progress.csv", "*progress.png", "*policy.pt", "*policy_warm_start.pt",
    "*checkpoints/model_*.pt", "*tb/events.out.tfevents.*", "*.report.json.*.tmp", "*.bench.json.*.tmp",
)

_HELD: dict[str, int] = {}  # resolved folder -> fd of its claim.json, locked by this process


def _is_harness_file(relative: str) -> bool:
    return any(fnmatch(relative, pattern) for pattern in HARNESS_FILES)


def foreign_files(folder: Path) -> list[str]:
    """Paths (relative, sorted) under folder that the harness did not write, links included."""
    folder = Path(folder)
    out = []
    for dirpath, dirnames, filenames in os.walk(folder):
        here = Path(dirpath)
        for name in list(dirnames):
            if (here / name).is_symlink():  # os.walk does not descend into it; never follow it
                out.append((here / name).relative_to(folder).as_posix())
                dirnames.remove(name)
        for name in filenames:
            path = here / name
            rel = path.relative_to(folder).as_posix()
            if path.is_symlink() or not path.is_file() or not _is_harness_file(rel):
                out.append(rel)
    return sorted(out)


def remove_harness_files(folder: Path) -> None:
    """Delete the harness's files under folder, then the folders left empty (deepest first).

    Call only after :func:`foreign_files` came back empty; files that do not match
    :data:`HARNESS_FILES` are left where they are even so."""
    folder = Path(folder)
    for dirpath, dirnames, filenames in os.walk(folder, topdown=False):
        here = Path(dirpath)
        for name in filenames:
            path = here / name
            if not path.is_symlink() and _is_harness_file(path.relative_to(folder).as_posix()):
                path.unlink()
        if here != folder and not any(here.iterdir()):
            here.rmdir()


# ---------------------------------------------------------------- claims and their locks


def read_claim(folder: Path) -> dict | None:
    """The claim.json of folder as a dict; None when there is none or it is unreadable."""
    try:
        data = json.loads((Path(folder) / CLAIM).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def claim_owner_alive(folder: Path) -> str | None:
    """Who holds folder's claim, when that process is alive ("pid 12 on host, claimed at ..."); None
    when nobody does (no claim, or its owner is gone)."""
    path = Path(folder) / CLAIM
    if not path.is_file():
        return None
    data = read_claim(folder) or {}
    who = f"pid {data.get('pid')} on {data.get('host')}, claimed at {data.get('time')}"
    if data.get("host") not in (None, socket.gethostname()):
        unix = data.get("unix")
        recent = isinstance(unix, (int, float)) and time.time() - float(unix) < MIN_STALE_S
        return who if recent else None
    if str(Path(folder).resolve()) in _HELD:
        return who + " (this process)"
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return who
    finally:
        os.close(fd)  # closing drops the probe's own lock
    return None


def claim(folder: Path, exclusive: bool = True) -> None:
    """Create folder and claim.json, and hold its lock until :func:`release` or the process ends.

    exclusive: fail with FileExistsError if another process created claim.json first; otherwise
    take over an existing claim (resume, overwrite) — BlockingIOError while its owner is alive."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    flags = os.O_RDWR | os.O_CREAT | (os.O_EXCL if exclusive else 0)
    fd = os.open(folder / CLAIM, flags, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.ftruncate(fd, 0)
        os.write(fd, (json.dumps({**heartbeat(), "argv": sys.argv}, indent=2) + "\n").encode())
    except BaseException:
        os.close(fd)
        raise
    release(folder)
    _HELD[str(folder.resolve())] = fd


def release(folder: Path) -> None:
    """Drop this process's lock on folder's claim (the file stays: it says who wrote the folder)."""
    fd = _HELD.pop(str(Path(folder).resolve()), None)
    if fd is not None:
        os.close(fd)
