"""Who owns a run or sweep folder, whether its owner is alive, and what the harness may delete.

- **Claim.** ``claim.json`` (pid, host, time, argv) is created with ``O_EXCL`` when a run or sweep
  starts, and its writer holds an exclusive ``flock`` on it for as long as it lives: another
  process on the same host learns that the owner is alive from a failed non-blocking lock, even
  while the owner has written nothing else yet (a sweep's launcher, a run still building its
  objective). The lock goes with the process (crash, SIGKILL), so a dead owner never blocks.
  Across hosts (a shared filesystem) a claim younger than :data:`surge_bench.records.heartbeat.MIN_STALE_S`
  counts as alive; the per-job heartbeats of ``summary.json`` cover the rest.
- **Ownership** is proven by the folder's manifest (:mod:`surge_bench.manifest`): a file is the
  harness's only if the harness recorded writing it. :func:`foreign_files` lists the others (links
  included); ``overwrite=true`` refuses while there is any, and :func:`remove_harness_files`
  deletes exactly the recorded files, so a user's file is never touched.
- **No link is followed**: ``claim.json`` is opened with ``O_NOFOLLOW`` for reading and writing.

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
from pathlib import Path

from surge_bench import manifest
from surge_bench.records.heartbeat import MIN_STALE_S, heartbeat

CLAIM = "claim.json"

_HELD: dict[str, int] = {}  # resolved folder -> fd of its claim.json, locked by this process


def foreign_files(folder: Path) -> list[str]:
    """Paths (relative, sorted) under folder that the harness did not write, links included."""
    return manifest.removable(folder)[1]


def remove_harness_files(folder: Path) -> None:
    """Delete exactly the files the harness wrote under folder (its manifest), then the folders
    they leave empty. Call only after :func:`foreign_files` came back empty."""
    manifest.remove(folder, manifest.removable(folder)[0])


# ---------------------------------------------------------------- claims and their locks


def read_claim(folder: Path) -> dict | None:
    """The claim.json of folder as a dict; None when there is none or it is unreadable."""
    try:
        fd = os.open(Path(folder) / CLAIM, os.O_RDONLY | os.O_NOFOLLOW)
        with os.fdopen(fd, "rb") as fh:
            data = json.loads(fh.read())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def claim_owner_alive(folder: Path) -> str | None:
    """Who holds folder's claim, when that process is alive ("pid 12 on host, claimed at ..."); None
    when nobody does (no claim, or its owner is gone)."""
    path = Path(folder) / CLAIM
    if path.is_symlink() or not path.is_file():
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
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return who
    finally:
        os.close(fd)  # closing drops the probe's own lock
    return None


def claim(folder: Path, exclusive: bool = True, kind: str | None = None) -> None:
    """Create folder and claim.json, and hold its lock until :func:`release` or the process ends;
    claim.json goes into the folder's manifest (``kind``: run or sweep, for a new manifest).

    exclusive: fail with FileExistsError if another process created claim.json first; otherwise
    take over an existing claim (resume, overwrite) — BlockingIOError while its owner is alive.
    A claim.json that is a link is never opened through (OSError ELOOP, nothing written)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | (os.O_EXCL if exclusive else 0)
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
    manifest.note(folder, CLAIM, kind=kind)


def release(folder: Path) -> None:
    """Drop this process's lock on folder's claim (the file stays: it says who wrote the folder)."""
    fd = _HELD.pop(str(Path(folder).resolve()), None)
    if fd is not None:
        os.close(fd)
