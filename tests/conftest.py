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


def run_cli(args: list[str], cwd: Path, module: str = "surge_bench", timeout: int = 300, env: dict | None = None):
    """Run `python -m <module> args` in cwd; returns CompletedProcess (text)."""
    full_env = dict(os.environ, **(env or {}))
    full_env.setdefault("PYTHONHASHSEED", "0")
    return subprocess.run([sys.executable, "-m", module, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=full_env)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
