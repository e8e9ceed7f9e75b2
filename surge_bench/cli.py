"""What every command-line entry does with a bad setting or a filesystem fault: one line, exit code 2."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, NoReturn

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from objectives.space import ConfigError
from surge_bench.resources import simulator_threads

CONFIG_ERROR_EXIT = 2


def config_error_exit(exc: ConfigError) -> NoReturn:
    """Print the config error as one line on stderr and exit with the config-error status (2)."""
    print(f"surge-bench: config error: {exc}", file=sys.stderr)
    sys.exit(CONFIG_ERROR_EXIT)


def filesystem_error_exit(exc: OSError) -> NoReturn:
    """A filesystem fault (disk full, read-only, a path through a file) as one line on stderr, exit 2;
    the records it interrupted end at their last whole row (surge_bench.records)."""
    where = f" {exc.filename}" if exc.filename else ""
    print(f"surge-bench: filesystem error: cannot write{where}: {exc.strerror or exc} (errno {exc.errno})",
          file=sys.stderr)
    sys.exit(CONFIG_ERROR_EXIT)


#: Hydra's override lexer rejects unquoted non-ASCII; its message says nothing about quoting
LEXER_HINT = ("; quote a value that holds non-ASCII or special characters, e.g. "
              "\"hydra.run.dir='outputs/my run é'\"")


def run_tool(tool: Callable[[DictConfig, Path], object], cfg: DictConfig) -> None:
    """Run a Hydra tool entry ``tool(cfg, run_dir)`` in its run directory (never the cwd).

    An unset ``objective.threads`` becomes the allocation's cores (surge_bench.resources), so a
    tool under SLURM uses its allocation, not the node."""
    if "objective" in cfg and "threads" in cfg.objective and cfg.objective.threads is None:
        cfg.objective.threads = simulator_threads(1)
    try:
        tool(cfg, Path(HydraConfig.get().runtime.output_dir))
    except ConfigError as exc:
        config_error_exit(exc)
    except OSError as exc:
        filesystem_error_exit(exc)


def hydra_cli(entry: Callable[[], object]) -> None:
    """Run a ``@hydra.main`` entry so that Hydra's own composition errors (an unknown group choice such
    as ``optimizer=nope``, a key that is not in the config) are one config-error line with exit 2,
    like every other config error (Hydra alone prints several lines and exits 1)."""
    import os

    from hydra.errors import CompactHydraException

    os.environ.setdefault("HYDRA_FULL_ERROR", "1")  # let Hydra's exception reach this frame
    try:
        entry()
    except CompactHydraException as exc:
        message = " ".join(str(exc).split()).split(" Config search path:")[0]
        if "token recognition error" in message or "LexerNoViableAltException" in message:
            message += LEXER_HINT
        print(f"surge-bench: config error: {message}", file=sys.stderr)
        sys.exit(2)
    except OSError as exc:  # Hydra's own writes (.hydra/, the job log) on a full or read-only disk
        filesystem_error_exit(exc)
