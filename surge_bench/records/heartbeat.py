"""Liveness of a run record: who writes it (pid, host) and when it last wrote.

``summary.json`` carries ``heartbeat = {time, pid, host}``, refreshed with every generation. A
record that says ``running`` is *interrupted* when its writer is gone: on the same host when the
pid no longer exists, anywhere when the heartbeat is older than :func:`stale_after` (the larger
of :data:`MIN_STALE_S` and :data:`STALE_GENERATIONS` median generation times). Written by hand:
no library turns a file's heartbeat into a liveness verdict.
"""
from __future__ import annotations

import os
import socket
import time
from datetime import datetime, timezone

MIN_STALE_S = 600.0  # a live run writes at least once per generation; 10 min covers slow generations
STALE_GENERATIONS = 20.0


def heartbeat() -> dict:
    """{time (ISO 8601 UTC), unix, pid, host} of the calling process, now."""
    now = time.time()
    return {"time": datetime.fromtimestamp(now, timezone.utc).isoformat(timespec="seconds"), "unix": now,
            "pid": os.getpid(), "host": socket.gethostname()}


def stale_after(summary: dict) -> float:
    """Seconds after which a running record's heartbeat counts as stale."""
    median = summary.get("median_time_per_generation_s")
    return max(MIN_STALE_S, STALE_GENERATIONS * float(median)) if isinstance(median, (int, float)) else MIN_STALE_S


def pid_alive(pid: int) -> bool:
    """Whether a process with this pid exists on this host."""
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True
    return True


def writer_alive(summary: dict, now: float | None = None) -> tuple[bool, str]:
    """(alive?, why) for the process that wrote ``summary`` (meaningful while status is running)."""
    beat = summary.get("heartbeat")
    if not isinstance(beat, dict) or not isinstance(beat.get("unix"), (int, float)):
        return False, "no heartbeat in summary.json"
    now = time.time() if now is None else now
    age = now - float(beat["unix"])
    if beat.get("host") == socket.gethostname() and isinstance(beat.get("pid"), int) and not pid_alive(beat["pid"]):
        return False, f"writer pid {beat['pid']} on {beat['host']} is gone (last heartbeat {beat.get('time')})"
    limit = stale_after(summary)
    if age > limit:
        return False, f"last heartbeat {beat.get('time')} is {age:.0f} s old (> {limit:.0f} s)"
    return True, f"pid {beat.get('pid')} on {beat.get('host')}, heartbeat {age:.0f} s ago"


def live_status(summary: dict, now: float | None = None) -> tuple[str, str | None]:
    """The status a reader should believe: ``running`` becomes ``interrupted`` once the writer is gone."""
    status = str(summary.get("status") or "unknown")
    if status != "running":
        return status, None
    alive, why = writer_alive(summary, now)
    return ("running", None) if alive else ("interrupted", why)
