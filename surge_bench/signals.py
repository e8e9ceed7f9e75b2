"""SIGTERM and SIGHUP: a run records itself ``interrupted`` with whole rows; a sweep stops its workers.

- **A job** (:func:`job_signals`, around :func:`surge_bench.run.run`'s loop): the signal raises
  :class:`Interrupted` (a ``SystemExit``, exit status 128 + signal), which the run records as
  ``interrupted`` before its process ends (:func:`exit_interrupted`). While a generation's rows are being written (:func:`deferred`) the signal waits
  until they are whole, so a record never ends in a torn row and nothing is written after it.
- **A sweep's launcher** (:func:`stop_workers_on_signal`, installed by the run-dir callback when a
  multirun starts): the signal goes on to every process below the launcher (joblib's loky workers,
  submitit's local jobs; not the resource trackers, which end by themselves once the launcher has
  gone), which then record their jobs ``interrupted``;
  those still alive after a grace period are killed, one line says what happened, and the
  launcher exits 128 + signal. Steps registered with :func:`on_stop` run first (the SLURM launcher
  cancels its job array there, so no queued task starts after the signal). Without this, loky's workers outlive a terminated launcher as
  orphans and go on running jobs.

Written by hand: neither Hydra's launchers nor joblib forward a signal to their workers. The
process tree is read from ``/proc`` (Linux), so no extra dependency is needed.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from pathlib import Path

STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)
GRACE_S = 10.0  # how long stopped workers get to record their jobs before they are killed


class Interrupted(SystemExit):
    """Raised in a run by SIGTERM / SIGHUP; recorded as ``interrupted``; exit status 128 + signal."""

    def __init__(self, signum: int):
        super().__init__(128 + signum)
        self.signum = signum

    def __str__(self) -> str:
        return f"stopped by {signal.Signals(self.signum).name}"


_state = threading.local()


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_or_defer(signum, frame) -> None:
    if getattr(_state, "deferring", 0):
        _state.pending = signum
        return
    raise Interrupted(signum)


@contextlib.contextmanager
def job_signals():
    """Within: SIGTERM / SIGHUP raise :class:`Interrupted` (previous handlers restored after).
    Outside the main thread (where Python cannot take signals) this does nothing."""
    if not _in_main_thread():
        yield
        return
    previous = {s: signal.signal(s, _raise_or_defer) for s in STOP_SIGNALS}
    _state.pending, _state.deferring = None, 0
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def deferred():
    """Within: a stop signal waits; it is raised (as :class:`Interrupted`) when the block ends."""
    _state.deferring = getattr(_state, "deferring", 0) + 1
    try:
        yield
    finally:
        _state.deferring -= 1
        pending = getattr(_state, "pending", None)
        if not _state.deferring and pending is not None:
            _state.pending = None
            raise Interrupted(pending)


def exit_interrupted(exc: Interrupted, line: str) -> None:
    """End this process at once with exc's status after one line on stderr (logs flushed): a run
    stopped by a signal must not go on, and a pool worker (joblib's loky) would otherwise catch
    the SystemExit and start the next job."""
    import logging

    print(f"surge-bench: {line}", file=sys.stderr, flush=True)
    logging.shutdown()
    os._exit(exc.code)


# ---------------------------------------------------------------- the launcher side


def descendants(pid: int) -> list[int]:
    """Every process below pid (children first, then theirs), read from /proc."""
    parent_of: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:  # gone meanwhile
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) ": state, ppid, ...
        parent_of[int(entry.name)] = int(fields[1])
    out, frontier = [], [pid]
    while frontier:
        children = [p for p, parent in parent_of.items() if parent in frontier and p not in out]
        out.extend(children)
        frontier = children
    return out


def _is_resource_tracker(pid: int) -> bool:
    """Whether pid is a (loky / multiprocessing) resource tracker: it ignores SIGTERM and ends by itself,
    cleaning up, once the processes that talk to it are gone — so it is left alone."""
    try:
        return b"resource_tracker" in (Path("/proc") / str(pid) / "cmdline").read_bytes()
    except OSError:
        return False


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")  # a zombie has ended; its parent has not reaped it yet


def stop_processes(pids: list[int], signum: int = signal.SIGTERM, grace_s: float = GRACE_S) -> tuple[int, int]:
    """Send signum to pids, wait up to grace_s for them to end, SIGKILL the rest; (stopped, killed)."""
    for pid in pids:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, signum)
    deadline = time.monotonic() + grace_s
    while time.monotonic() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.05)
    left = [p for p in pids if _alive(p)]
    for pid in left:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.kill(pid, signal.SIGKILL)
    return len(pids) - len(left), len(left)


_ON_STOP: list = []  # callables run by the launcher's stop handler, each returning a text for its line


def on_stop(fn) -> None:
    """Have the launcher's stop handler (:func:`stop_workers_on_signal`) call ``fn()`` before it exits;
    fn returns what it did, for the handler's one line (e.g. the SLURM launcher's scancel)."""
    _ON_STOP.append(fn)


def _run_on_stop() -> str:
    notes = []
    for fn in list(_ON_STOP):
        try:
            notes.append(fn())
        except Exception as exc:  # noqa: BLE001 - the line says what failed; the launcher exits anyway
            notes.append(f"{getattr(fn, '__name__', 'a stop step')} failed: {type(exc).__name__}: {exc}")
    return "".join(f"; {n}" for n in notes if n)


def stop_workers_on_signal(describe: str, grace_s: float = GRACE_S) -> None:
    """Install, in the launcher, SIGTERM / SIGHUP handlers that stop every process below it, print
    one line naming ``describe`` (the sweep) and exit 128 + signal. Main thread only."""
    if not _in_main_thread():
        return

    def handler(signum, frame) -> None:
        for s in STOP_SIGNALS:  # a second signal while stopping must not re-enter
            signal.signal(s, signal.SIG_IGN)
        cancelled = _run_on_stop()  # first: no queued job may start while the workers stop
        workers = [p for p in descendants(os.getpid()) if not _is_resource_tracker(p)]
        stopped, killed = stop_processes(workers, signal.SIGTERM, grace_s)
        name = signal.Signals(signum).name
        print(f"surge-bench: {describe}: stopped by {name}; {stopped} worker processes stopped"
              + (f", {killed} killed after {grace_s:.0f} s" if killed else "") + cancelled
              + "; running jobs are recorded interrupted: rerun with resume=true to finish", file=sys.stderr,
              flush=True)
        os._exit(128 + signum)  # the workers are gone: nothing is left for an orderly shutdown to wait for

    for s in STOP_SIGNALS:
        signal.signal(s, handler)
