"""What every command-line entry does with a bad setting: one line naming the field, exit code 2."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, NoReturn

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from objectives.space import ConfigError

CONFIG_ERROR_EXIT = 2


def config_error_exit(exc: ConfigError) -> NoReturn:
    print(f"surge-bench: config error: {exc}", file=sys.stderr)
    sys.exit(CONFIG_ERROR_EXIT)


def run_tool(tool: Callable[[DictConfig, Path], object], cfg: DictConfig) -> None:
    """Run a Hydra tool entry ``tool(cfg, run_dir)`` in its run directory (never the cwd)."""
    try:
        tool(cfg, Path(HydraConfig.get().runtime.output_dir))
    except ConfigError as exc:
        config_error_exit(exc)
