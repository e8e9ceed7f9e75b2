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
# Override keys that moved (issue 22: the policy's settings went into the objective/policy group):
# old key component -> its new spelling.
RENAMED_KEYS = {"policy_checkpoint": "policy.checkpoint", "policy_params": "policy"}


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


def run_tool(tool: Callable[[DictConfig, Path], object], cfg: DictConfig, allocation_threads: bool = True) -> object:
    """Run a Hydra tool entry ``tool(cfg, run_dir)`` in its run directory (never the cwd).

    With ``allocation_threads`` an unset ``objective.threads`` becomes the allocation's cores
    (surge_bench.resources), so a tool under SLURM uses its allocation, not the node."""
    if allocation_threads and "objective" in cfg and "threads" in cfg.objective and cfg.objective.threads is None:
        cfg.objective.threads = simulator_threads(1)
    try:
        return tool(cfg, Path(HydraConfig.get().runtime.output_dir))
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


def renamed_override_exit(args: list[str]) -> None:
    """Exit 2 with one line naming the new spelling when an override uses a key of :data:`RENAMED_KEYS`
    (e.g. ``objective.policy_checkpoint=x`` -> ``objective.policy.checkpoint=x``)."""
    for arg in args:
        key, sep, value = arg.partition("=")
        if not sep or key.startswith("-"):
            continue
        prefix = key[:len(key) - len(key.lstrip("+~"))]
        parts = key[len(prefix):].split(".")
        if any(p in RENAMED_KEYS for p in parts):
            new = prefix + ".".join(RENAMED_KEYS.get(p, p) for p in parts)
            print(f"surge-bench: config error: {key}: renamed, now {new}={value} "
                  f"(the policy is the config group objective/policy, conf/objective/policy/)", file=sys.stderr)
            sys.exit(CONFIG_ERROR_EXIT)


def hydra_entry(config_name: str, tool: Callable[[DictConfig, Path], object], *,
                allocation_threads: bool = True) -> Callable[[], None]:
    """The command line of a Hydra tool, the one block every entry shares: compose
    ``conf/<config_name>.yaml``, run ``tool(cfg, run_dir)`` in the run directory (:func:`run_tool`:
    a config error is one line, exit 2; with ``allocation_threads`` an unset ``objective.threads``
    becomes the allocation's cores) and make Hydra's own composition errors one line
    (:func:`hydra_cli`). Returns the console script's function; ``python -m`` calls it too.
    The job (log file) name is the config's ``hydra.job.name``."""
    import hydra

    @hydra.main(version_base="1.3", config_path="pkg://surge_bench.conf", config_name=config_name)
    def main(cfg: DictConfig):
        return run_tool(tool, cfg, allocation_threads)

    def cli() -> None:
        renamed_override_exit(sys.argv[1:])
        hydra_cli(main)

    cli.__doc__ = f"The console script of conf/{config_name}.yaml (``{tool.__module__}.{tool.__name__}``)."
    return cli
