"""Checks of the run config's own keys (``conf/config.yaml``): the top-level keys and ``record.*``.

Plugins check their own settings (``objectives/validate.py``, the settings dataclasses); these are
the keys no plugin owns. Hydra accepts any ``+key=value`` on the command line and the run would
ignore it (``+generation=3``, a typo of ``generations``, ran the default 50 generations), so an
unknown key is an error naming the key, its close match (``difflib.get_close_matches``) and the
allowed keys. ``tests/test_bad_inputs.py`` checks that :data:`TOP_LEVEL_KEYS` is exactly what the
composed ``conf/config.yaml`` holds (plus ``hydra``, which the CLI's config carries).
"""
from __future__ import annotations

import difflib

from omegaconf import DictConfig, OmegaConf

from objectives import validate
from objectives.space import ConfigError
from surge_bench.budget import check_budget

TOP_LEVEL_KEYS = ("optimizer", "objective", "seed", "generations", "budget", "resume", "overwrite", "record", "hydra")
RECORD_KEYS = ("gradient_check", "gradient_check_step")


def unknown_key(field: str, keys, allowed: tuple[str, ...]) -> None:
    """ConfigError for the first key of ``keys`` not in ``allowed``: the key, its close match, the allowed keys."""
    unknown = sorted(str(k) for k in keys if k not in allowed)
    if not unknown:
        return
    key = unknown[0]
    close = difflib.get_close_matches(key, allowed, n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    raise ConfigError(f"{field}{key}: unknown key{hint}; allowed: {', '.join(allowed)}")


def check_run_config(cfg: DictConfig) -> None:
    """ConfigError (one line naming the field) for an unknown top-level or ``record.*`` key, a
    ``budget`` that is not null or an integer >= 1, a ``record.gradient_check`` that is not a boolean, or a ``record.gradient_check_step`` that is
    not a finite number > 0."""
    unknown_key("", cfg.keys(), TOP_LEVEL_KEYS)
    check_budget(cfg.get("budget"))
    record = cfg.get("record")
    if record is None:
        return
    if not isinstance(record, DictConfig):
        raise ConfigError(f"record: expected a mapping with keys {', '.join(RECORD_KEYS)}, got {record!r}")
    unknown_key("record.", record.keys(), RECORD_KEYS)
    record = OmegaConf.to_container(record, resolve=True)
    check = record.get("gradient_check", False)
    if not isinstance(check, bool):
        raise ConfigError(f"record.gradient_check: must be true or false, got {check!r}")
    if "gradient_check_step" in record:
        validate.positive("record.gradient_check_step", record["gradient_check_step"])
