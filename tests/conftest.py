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


def recipe_blocks(page: str, heading: str) -> list[str]:
    """The fenced code blocks under ``## heading`` of docs/<page>, in order and dedented: what a how-to tells
    the user to write, so that a test runs exactly that."""
    import re
    import textwrap

    text = (ROOT / "docs" / page).read_text()
    start = text.index(f"## {heading}\n")
    end = text.find("\n## ", start + 1)
    section = text[start:end if end >= 0 else len(text)]
    return [textwrap.dedent(m[2]) for m in re.finditer(r"^( *)```\w*\n(.*?)^\1```", section, re.M | re.S)]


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



def _numpy_matches_libm() -> bool:
    """Whether this CPU's numpy gives libm's bits for the float64 functions the compiled kernels call
    (numba calls libm: exp, log1p, expm1, tanh, sin, cos, sqrt). True where numpy dispatches to its
    scalar/AVX2 paths; False where it has its own AVX-512 kernels (e.g. exp, log1p, expm1, tanh on
    an AVX-512 AMD EPYC: ≈ 5–30 % of random arguments differ by an ULP). Where False, the compiled loop
    equals the Python loop to rounding (≤ 1e-9 relative, the issue's bar), not bit for bit."""
    import math

    import numpy as np

    x = np.random.default_rng(0).uniform(-3.0, 3.0, 4096)
    pairs = [(np.exp, math.exp, x), (np.log1p, math.log1p, np.abs(x)), (np.expm1, math.expm1, x),
             (np.tanh, math.tanh, x), (np.sin, math.sin, x), (np.cos, math.cos, x), (np.sqrt, math.sqrt, np.abs(x))]
    return all(f(v).tobytes() == np.array([g(t) for t in v]).tobytes() for f, g, v in pairs)


NUMPY_MATCHES_LIBM = _numpy_matches_libm()


def assert_same_bits_or_rounding(a, b, rtol: float = 1e-9, atol: float = 1e-9, msg: str = "") -> None:
    """``a`` and ``b`` bit for bit where numpy's float64 functions are libm's (NUMPY_MATCHES_LIBM),
    else equal NaN/inf positions and within rtol/atol: the compiled kernels against the numpy formulas."""
    import numpy as np

    a, b = np.asarray(a), np.asarray(b)
    if NUMPY_MATCHES_LIBM:
        assert a.tobytes() == b.tobytes(), msg
        return
    assert a.shape == b.shape, msg
    np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b), err_msg=msg)
    np.testing.assert_allclose(a, b, rtol=rtol, atol=atol, equal_nan=True, err_msg=msg)
