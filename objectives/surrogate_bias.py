"""Configurable surrogate-gradient models for studying how an optimizer copes with gradient bias.

A model wraps a gradient function x (n,) -> g (n,) into a biased one; models compose by wrapping
in turn. Kinds (g = the wrapped gradient at x, theta = angle_deg, rho = relative_noise, s = shift):

- ``exact``:   g                                        (no bias)
- ``rotated``: cos(theta) g + sin(theta) |g| J g / |J g|  (exact angle theta, same norm)
- ``noisy``:   g + xi,  xi ~ N(0, sigma^2 I), sigma = rho |g| / E|N(0, I_n)|  (E|xi| = rho |g|)
- ``shifted``: grad f(x - s)                            (the surrogate's minimum moves by +s)

J is the fixed skew-symmetric map that turns each axis pair (x0, x1), (x2, x3), ... by +90
degrees; in odd dimension the last axis is left out (J x_{n-1} = 0). For even n ``rotated`` is
therefore the fixed orthogonal rotation exp(theta J) (counter-clockwise in 2-D figures); for odd
n it is that rotation renormalised so the angle stays exactly theta. Axis pairs rather than a
random basis keep the bias the same across seeds, so seeds vary only the optimizer. Where
J g = 0 (g along the left-out axis) the rotation turns g towards x0.

Configured by a mapping ``{kind, angle_deg, relative_noise, shift}``; ``kind`` may also be a list,
applied innermost first (``[shifted, noisy]`` adds noise to the shifted landscape's gradient).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from omegaconf import OmegaConf

from objectives.space import ConfigError

GradFn = Callable[[np.ndarray], np.ndarray]

#: Config keys and their neutral values (a key at its neutral value has no effect).
NEUTRAL = {"angle_deg": 0.0, "relative_noise": 0.0, "shift": 0.0}


@dataclass(frozen=True)
class Exact:
    def wrap(self, grad: GradFn) -> GradFn:
        return grad


def skew_pairs(n: int) -> np.ndarray:
    """The map J of the module docstring: +90 degrees in each axis pair, (n, n)."""
    J = np.zeros((n, n))
    for i in range(0, n - 1, 2):
        J[i + 1, i], J[i, i + 1] = 1.0, -1.0
    return J


def rotate(g: np.ndarray, angle_deg: float, J: np.ndarray) -> np.ndarray:
    """Turn g by exactly angle_deg towards J g, keeping its norm."""
    norm = np.linalg.norm(g)
    if norm == 0.0 or not np.isfinite(norm):
        return g.copy()
    perp = J @ g
    if np.linalg.norm(perp) <= 1e-12 * norm:
        perp = np.zeros_like(g)
        perp[0] = 1.0
        perp -= (perp @ g) / norm**2 * g
    theta = math.radians(angle_deg)
    return math.cos(theta) * g + math.sin(theta) * norm * perp / np.linalg.norm(perp)


@dataclass(frozen=True)
class Rotated:
    angle_deg: float
    dim: int

    def wrap(self, grad: GradFn) -> GradFn:
        J = skew_pairs(self.dim)
        return lambda x: rotate(grad(x), self.angle_deg, J)


def chi_mean(n: int) -> float:
    """E|N(0, I_n)|, so that sigma = rho |g| / chi_mean(n) gives E|xi| = rho |g| exactly."""
    return math.sqrt(2.0) * math.exp(math.lgamma((n + 1) / 2) - math.lgamma(n / 2))


@dataclass(frozen=True)
class Noisy:
    relative_noise: float
    rng: np.random.Generator

    def wrap(self, grad: GradFn) -> GradFn:
        def noisy(x):
            g = grad(x)
            sigma = self.relative_noise * np.linalg.norm(g) / chi_mean(g.size)
            return g + sigma * self.rng.standard_normal(g.size)

        return noisy


@dataclass(frozen=True)
class Shifted:
    shift: np.ndarray  # (n,)

    def wrap(self, grad: GradFn) -> GradFn:
        return lambda x: grad(np.asarray(x, dtype=float) - self.shift)


KINDS = ("exact", "rotated", "noisy", "shifted")
_USES = {"rotated": "angle_deg", "noisy": "relative_noise", "shifted": "shift"}


@dataclass(frozen=True)
class SurrogateBias:
    """A chain of models; ``wrap(true_grad)`` gives the surrogate gradient function."""

    models: tuple
    kinds: tuple[str, ...]

    def wrap(self, grad: GradFn) -> GradFn:
        for model in self.models:
            grad = model.wrap(grad)
        return grad


def _number(key: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"objective.surrogate.{key}: must be a number, got {value!r}") from None
    if not np.isfinite(v):
        raise ConfigError(f"objective.surrogate.{key}: must be finite, got {value!r}")
    return v


def _shift_vector(value, dim: int) -> np.ndarray:
    if np.ndim(value) == 0:
        return np.full(dim, _number("shift", value))
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        arr = np.full(0, np.nan)
    if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"objective.surrogate.shift: expected a finite scalar or {dim} finite values, got {value!r}")
    return arr


def _kinds(kind) -> tuple[str, ...]:
    kinds = (kind,) if isinstance(kind, str) else tuple(kind) if isinstance(kind, (list, tuple)) else (kind,)
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise ConfigError(f"objective.surrogate.kind: unknown kind {bad[0] if bad else kind!r}; "
                          f"allowed: {list(KINDS)} (or a list of them, applied innermost first)")
    return kinds


def to_plain(value):
    """OmegaConf containers as plain dicts and lists (Hydra passes them through); others unchanged."""
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def build_surrogate(cfg: Mapping | None, dim: int, rng: np.random.Generator | None = None) -> SurrogateBias:
    """Build the model chain of ``objective.surrogate``; each error names the field at fault.

    A parameter set away from its neutral value for a kind that is not selected is an error,
    so that ``objective.surrogate.angle_deg=30`` without ``kind=rotated`` cannot pass silently.
    """
    cfg = dict(to_plain(cfg or {"kind": "exact"}))
    unknown = sorted(set(cfg) - {"kind", *NEUTRAL})
    if unknown:
        raise ConfigError(f"objective.surrogate.{unknown[0]}: unknown key; allowed: {['kind', *NEUTRAL]}")
    kinds = _kinds(cfg.get("kind", "exact"))
    for kind, key in _USES.items():
        if kind not in kinds and np.any(np.asarray(cfg.get(key, 0.0), dtype=object) != 0):
            raise ConfigError(f"objective.surrogate.{key}={cfg[key]} has no effect unless objective.surrogate.kind includes '{kind}'")
    return SurrogateBias(models=tuple(_model(k, cfg, dim, rng) for k in kinds), kinds=kinds)


def _model(kind: str, cfg: dict, dim: int, rng: np.random.Generator | None):
    if kind == "exact":
        return Exact()
    if kind == "rotated":
        if dim < 2:
            raise ConfigError(f"objective.surrogate.kind=rotated needs objective.dim >= 2, got {dim}")
        return Rotated(angle_deg=_number("angle_deg", cfg.get("angle_deg", 0.0)), dim=dim)
    if kind == "noisy":
        rho = _number("relative_noise", cfg.get("relative_noise", 0.0))
        if rho < 0:
            raise ConfigError(f"objective.surrogate.relative_noise: must be >= 0, got {rho}")
        if not isinstance(rng, np.random.Generator):
            raise ConfigError("objective.surrogate.kind=noisy needs rng (a numpy Generator) so that runs are reproducible")
        return Noisy(relative_noise=rho, rng=rng)
    return Shifted(shift=_shift_vector(cfg.get("shift", 0.0), dim))
