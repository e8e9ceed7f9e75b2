"""Step-size schedules η_g for the SurGE mean shift (paper Eq. (decay), facts §7.1).

Each schedule is ``f(generation, total_generations, eta0, end_frac) -> η_g``; G_end =
floor(end_frac · G) and η_g = 0 from G_end on (the original's DECAY_END_FRAC). Chosen by name in
config and resolved once, at construction, through :func:`get_schedule`.
"""
from __future__ import annotations

import math
from typing import Callable

from objectives.space import ConfigError

Schedule = Callable[[int, int, float, float], float]


def _end(total: int, end_frac: float) -> int:
    return int(math.floor(end_frac * total))


def cosine(generation: int, total: int, eta0: float, end_frac: float = 1.0) -> float:
    """η_g = η0 · ½(1 + cos(π g / G_end)) for g < G_end, else 0 (paper Eq. (decay))."""
    g_end = _end(total, end_frac)
    if generation >= g_end:
        return 0.0
    return eta0 * 0.5 * (1.0 + math.cos(math.pi * generation / g_end))


def linear(generation: int, total: int, eta0: float, end_frac: float = 1.0) -> float:
    """η_g = η0 · (1 − g / G_end) for g < G_end, else 0 (an ablation the paper did not run)."""
    g_end = _end(total, end_frac)
    if generation >= g_end:
        return 0.0
    return eta0 * (1.0 - generation / g_end)


def constant(generation: int, total: int, eta0: float, end_frac: float = 1.0) -> float:
    """η_g = η0 (SurGE "w/o decay", NO_COSINE_DECAY = 1)."""
    return eta0


SCHEDULES: dict[str, Schedule] = {"cosine": cosine, "constant": constant, "linear": linear}


def get_schedule(name: str) -> Schedule:
    """The named step-size schedule; ConfigError naming optimizer.schedule with the allowed names."""
    try:
        return SCHEDULES[name]
    except (KeyError, TypeError):
        raise ConfigError(f"optimizer.schedule: unknown schedule {name!r}; allowed: {', '.join(SCHEDULES)}") from None
