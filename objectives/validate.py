"""Checks for numeric settings: one ConfigError line naming the field, the allowed values and the value.

Used by plugins' constructors and settings dataclasses (e.g. ``objectives/mups/formulas/cost.py``), so a
NaN weight, a negative weight or a fractional step count stops a run before it starts instead of
feeding NaN to an optimizer. Booleans are never accepted as numbers; integer fields reject
fractional values instead of truncating them (``n_steps=1.5`` is an error, not 1).
"""
from __future__ import annotations

import math
from numbers import Integral, Real

from objectives.space import ConfigError


def _number(field: str, value, allowed: str) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ConfigError(f"{field}: must be {allowed}, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{field}: must be {allowed}, got {value!r}")
    return v


def finite(field: str, value) -> float:
    """The value as a float; ConfigError naming the field unless it is a finite number."""
    return _number(field, value, "a finite number")


def non_negative(field: str, value) -> float:
    """The value as a float; ConfigError naming the field unless it is a finite number >= 0."""
    v = _number(field, value, "a finite number >= 0")
    if v < 0:
        raise ConfigError(f"{field}: must be a finite number >= 0, got {value!r}")
    return v


def positive(field: str, value) -> float:
    """The value as a float; ConfigError naming the field unless it is a finite number > 0."""
    v = _number(field, value, "a finite number > 0")
    if v <= 0:
        raise ConfigError(f"{field}: must be a finite number > 0, got {value!r}")
    return v


def integer(field: str, value, minimum: int | None = None) -> int:
    """The value as an int; ConfigError naming the field unless it is integral (and >= minimum)."""
    allowed = "an integer" + (f" >= {minimum}" if minimum is not None else "")
    if isinstance(value, bool) or not isinstance(value, (Integral, Real)):
        raise ConfigError(f"{field}: must be {allowed}, got {value!r}")
    if not isinstance(value, Integral) and not (math.isfinite(value) and float(value).is_integer()):
        raise ConfigError(f"{field}: must be {allowed}, got {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ConfigError(f"{field}: must be {allowed}, got {value!r}")
    return v


def optional_integer(field: str, value, minimum: int | None = None) -> int | None:
    """null (the documented default) or an integer."""
    return None if value is None else integer(field, value, minimum)


def fields(obj, prefix: str, finite_fields=(), non_negative_fields=(), positive_fields=()) -> None:
    """Check a settings dataclass's numeric fields in place (one call from ``__post_init__``)."""
    for names, check in ((finite_fields, finite), (non_negative_fields, non_negative), (positive_fields, positive)):
        for name in names:
            check(f"{prefix}.{name}", getattr(obj, name))
