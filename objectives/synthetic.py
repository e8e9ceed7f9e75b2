"""Synthetic landscapes with exact values and closed-form gradients, in any dimension.

Each landscape is written in shifted coordinates z = x - x*, so its optimum is z = 0 with
f* = 0; ``SyntheticObjective`` places x* (its ``center``) inside the box and away from x0.
Values and gradients are float64 numpy, vectorised over a batch Z of shape (P, n).
The flat basin is the failure mode circled in the SurGE paper's Fig. 1: a gradient that is
almost zero on a wide plateau tells a gradient method nothing about where the basin is.
See docs/objectives.md, "Synthetic landscapes", for the table of formulas, optima and defaults.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from objectives.space import ConfigError


def _positive(name: str, value, minimum: float = 0.0, strict: bool = True) -> float:
    """Coerce a landscape parameter to float and check its range (config values may be strings)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"objective.{name}: must be a number, got {value!r}") from None
    ok = v > minimum if strict else v >= minimum
    if not (np.isfinite(v) and ok):
        raise ConfigError(f"objective.{name}: must be finite and {'>' if strict else '>='} {minimum}, got {value!r}")
    return v


@dataclass(frozen=True)
class Sphere:
    """f(z) = sum_i z_i^2.  Optimum z* = 0, f* = 0.  Isotropic: the easy reference case."""

    default_center: ClassVar[float] = 1.0
    min_dim: ClassVar[int] = 1

    def value(self, Z: np.ndarray) -> np.ndarray:
        return np.sum(Z * Z, axis=1)

    def grad(self, Z: np.ndarray) -> np.ndarray:
        return 2.0 * Z


@dataclass(frozen=True)
class Ellipsoid:
    """f(z) = sum_i condition^(i/(n-1)) z_i^2 (weight 1 when n = 1).  Optimum z* = 0, f* = 0.

    Axis-aligned ill-conditioning (default condition number 1e6, as BBOB's f2): a raw gradient
    step is dominated by the stiffest axis, which tests how an optimizer scales its mean shift.
    """

    condition: float = 1e6
    default_center: ClassVar[float] = 1.0
    min_dim: ClassVar[int] = 1

    def __post_init__(self):
        object.__setattr__(self, "condition", _positive("condition", self.condition, minimum=1.0, strict=False))

    def weights(self, n: int) -> np.ndarray:
        return self.condition ** (np.arange(n) / max(n - 1, 1))

    def value(self, Z: np.ndarray) -> np.ndarray:
        return np.sum(self.weights(Z.shape[1]) * Z * Z, axis=1)

    def grad(self, Z: np.ndarray) -> np.ndarray:
        return 2.0 * self.weights(Z.shape[1]) * Z


@dataclass(frozen=True)
class Rosenbrock:
    """f(z) = sum_{i<n-1} 100 (y_{i+1} - y_i^2)^2 + (1 - y_i)^2 with y = z + 1.  z* = 0, f* = 0.

    The classic curved valley, moved so that its optimum y = 1 sits at z = 0. Needs n >= 2;
    for n >= 4 it also has a local minimum near y = (-1, 1, ..., 1).
    """

    default_center: ClassVar[float] = 1.0
    min_dim: ClassVar[int] = 2

    def value(self, Z: np.ndarray) -> np.ndarray:
        Y = Z + 1.0
        return np.sum(100.0 * (Y[:, 1:] - Y[:, :-1] ** 2) ** 2 + (1.0 - Y[:, :-1]) ** 2, axis=1)

    def grad(self, Z: np.ndarray) -> np.ndarray:
        Y = Z + 1.0
        valley = Y[:, 1:] - Y[:, :-1] ** 2
        G = np.zeros_like(Y)
        G[:, :-1] = -400.0 * Y[:, :-1] * valley - 2.0 * (1.0 - Y[:, :-1])
        G[:, 1:] += 200.0 * valley
        return G


@dataclass(frozen=True)
class Rastrigin:
    """f(z) = amplitude n + sum_i (z_i^2 - amplitude cos(2 pi z_i)).  z* = 0, f* = 0.

    A bowl covered by a lattice of local minima near integer z; the gradient points to the
    nearest local minimum, not to the global one. Default amplitude 10.
    """

    amplitude: float = 10.0
    default_center: ClassVar[float] = 0.5
    min_dim: ClassVar[int] = 1

    def __post_init__(self):
        object.__setattr__(self, "amplitude", _positive("amplitude", self.amplitude, strict=False))

    def value(self, Z: np.ndarray) -> np.ndarray:
        A = self.amplitude
        return A * Z.shape[1] + np.sum(Z * Z - A * np.cos(2.0 * np.pi * Z), axis=1)

    def grad(self, Z: np.ndarray) -> np.ndarray:
        return 2.0 * Z + 2.0 * np.pi * self.amplitude * np.sin(2.0 * np.pi * Z)


@dataclass(frozen=True)
class FlatBasin:
    """f(z) = level (1 - exp(-|z|^2 / (2 width^2))) + bowl |z|^2.  z* = 0, f* = 0.

    A plateau at height ~level around a Gaussian basin of radius ~width. On the plateau the
    gradient is only the faint bowl's 2 bowl z (plus the basin's exponentially small tail), so a
    gradient step barely moves while a rank-based sampler still sees the bowl's ordering;
    bowl = 0 makes the plateau exactly flat. Defaults: level 1, width 0.2 (= sigma0), bowl 1e-3.
    The minimum is unique because both terms increase with |z|.
    """

    level: float = 1.0
    width: float = 0.2
    bowl: float = 1e-3
    default_center: ClassVar[float] = 1.0
    min_dim: ClassVar[int] = 1

    def __post_init__(self):
        object.__setattr__(self, "level", _positive("level", self.level))
        object.__setattr__(self, "width", _positive("width", self.width, minimum=1e-150))  # width² stays > 0
        object.__setattr__(self, "bowl", _positive("bowl", self.bowl, strict=False))

    def _basin(self, Z: np.ndarray) -> np.ndarray:
        return np.exp(-np.sum(Z * Z, axis=1) / (2.0 * self.width**2))

    def value(self, Z: np.ndarray) -> np.ndarray:
        return self.level * (1.0 - self._basin(Z)) + self.bowl * np.sum(Z * Z, axis=1)

    def grad(self, Z: np.ndarray) -> np.ndarray:
        slope = self.level / self.width**2 * self._basin(Z) + 2.0 * self.bowl
        return slope[:, None] * Z


#: The registry Hydra configs name in ``objective.landscape`` (checked by tests/test_synthetic.py).
LANDSCAPES: dict[str, type] = {
    "sphere": Sphere,
    "ellipsoid": Ellipsoid,
    "rosenbrock": Rosenbrock,
    "rastrigin": Rastrigin,
    "flat_basin": FlatBasin,
}


def make_landscape(name: str, dim: int, **params):
    """Build a landscape by name, with errors that name the config field at fault."""
    if name not in LANDSCAPES:
        raise ConfigError(f"objective.landscape: unknown landscape {name!r}; allowed: {sorted(LANDSCAPES)}")
    cls = LANDSCAPES[name]
    allowed = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ConfigError(f"objective.{unknown[0]}: not a parameter of landscape {name!r}; allowed: {allowed}")
    if dim < cls.min_dim:
        raise ConfigError(f"objective.dim: landscape {name!r} needs dim >= {cls.min_dim}, got {dim}")
    return cls(**params)
