"""Shared fixtures: compose the real config tree (as the CLI does) and fake objectives."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parent.parent
CONF = ROOT / "conf"


def compose_cfg(overrides: list[str] | None = None, config_name: str = "config"):
    """The composed config exactly as `python -m surge_bench <overrides>` would see it."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(config_name=config_name, overrides=list(overrides or []), return_hydra_config=False)


def run_cli(args: list[str], cwd: Path, module: str = "surge_bench", timeout: int = 300, env: dict | None = None,
            in_process: bool = False):
    """Run `python -m <module> args` in cwd; returns CompletedProcess (text). ``in_process=True``: the
    same, in this interpreter (run_in_process), for tests of what an entry does rather than of a fresh
    process; each entry keeps a subprocess smoke (tests/test_entries.py)."""
    if in_process:
        return run_in_process(args, cwd, module=module, env=env)
    full_env = dict(os.environ, **(env or {}))
    full_env.setdefault("PYTHONHASHSEED", "0")
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=full_env)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def run_in_process(args: list[str], cwd: Path, module: str = "surge_bench",
                   env: dict | None = None) -> subprocess.CompletedProcess:
    """`python -m <module> args` in this interpreter: runpy runs the module as ``__main__`` exactly as
    ``python -m`` does (same argv, cwd, environment, ``if __name__ == "__main__"`` path, stdout/stderr
    and exit status as run_cli returns them), without a new interpreter paying 2-4 s of CPU for Python,
    Hydra, torch and MuJoCo start-up. For tests of what an entry does; run_cli stays for the contract
    of a fresh process (tests/test_entries.py: one subprocess smoke per entry). Everything the entry changes in the process is put back: argv,
    cwd, environment, sys.path, SIGTERM/SIGHUP/SIGINT handlers, logging handlers, Hydra's global state,
    and the folder claims it took are released (a claim's lock ends with its process: surge_bench.claims)."""
    import contextlib
    import io
    import logging
    import runpy
    import signal
    import traceback
    import warnings

    from hydra.core.global_hydra import GlobalHydra

    from surge_bench import claims

    held_before = set(claims._HELD)
    full_env = dict(os.environ, **(env or {}))
    full_env.setdefault("PYTHONHASHSEED", "0")  # for the workers a sweep spawns, as run_cli does
    saved_env, saved_argv, saved_path, saved_cwd = dict(os.environ), sys.argv[:], sys.path[:], os.getcwd()
    signals = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)
    saved_signals = {s: signal.getsignal(s) for s in signals}
    loggers = [logging.getLogger()] + [lg for lg in logging.Logger.manager.loggerDict.values()
                                        if isinstance(lg, logging.Logger)]
    saved_logging = {lg.name: (lg, lg.handlers[:], lg.level, lg.propagate, lg.disabled) for lg in loggers}
    out, err, code = io.StringIO(), io.StringIO(), 0
    try:
        os.environ.clear()
        os.environ.update(full_env)
        extra = [p for p in (env or {}).get("PYTHONPATH", "").split(os.pathsep) if p]
        sys.path[:0] = [*extra, str(cwd)]  # `python -m` puts the cwd first, then PYTHONPATH
        sys.argv = [module, *args]
        os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # runpy: "found in sys.modules ... prior to execution"
            try:
                runpy.run_module(module, run_name="__main__", alter_sys=True)
            except SystemExit as exc:
                if exc.code is None or isinstance(exc.code, int):
                    code = exc.code or 0
                else:
                    print(exc.code, file=sys.stderr)
                    code = 1
            except KeyboardInterrupt:
                raise
            except BaseException:  # noqa: BLE001 - what the interpreter prints for an uncaught exception
                traceback.print_exc()
                code = 1
    finally:
        os.chdir(saved_cwd)
        os.environ.clear()
        os.environ.update(saved_env)
        sys.argv[:], sys.path[:] = saved_argv, saved_path
        for s, handler in saved_signals.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        for lg in [logging.getLogger()] + [lg for lg in logging.Logger.manager.loggerDict.values()
                                           if isinstance(lg, logging.Logger)]:
            old = saved_logging.get(lg.name)
            for h in lg.handlers[:]:
                if old is None or h not in old[1]:
                    lg.removeHandler(h)
                    h.close()
            if old is not None:
                _, handlers, level, propagate, disabled = old
                lg.handlers[:] = handlers
                lg.level, lg.propagate, lg.disabled = level, propagate, disabled
        GlobalHydra.instance().clear()
        for folder in set(claims._HELD) - held_before:  # a claim's lock lives as long as its process
            claims.release(Path(folder))
    return subprocess.CompletedProcess([sys.executable, "-m", module, *args], code, out.getvalue(), err.getvalue())

