"""The one place where ``cfg.seed`` becomes random generators.

A ``numpy.random.SeedSequence`` spawns named, independent child generators that are passed down
(nothing touches global RNG state: joblib reuses worker processes, so global state would leak
from one job into the next). Any non-negative integer is a valid seed, 0 included.
"""
from __future__ import annotations

import numpy as np

from objectives.space import ConfigError

STREAMS = ("optimizer", "objective", "policy")


def generators(seed) -> dict[str, np.random.Generator]:
    """One independent generator per stream from the seed (SeedSequence.spawn); ConfigError on a bad seed."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed: must be an integer >= 0, got {seed!r}")
    children = np.random.SeedSequence(int(seed)).spawn(len(STREAMS))
    return {name: np.random.default_rng(child) for name, child in zip(STREAMS, children)}
