"""Design spaces: names, units, nominal values and bounds of the optimised parameters.

Optimizers work in normalised coordinates x = d / nominal (as the SurGE code does), so that
the paper's sigma0 = 0.2 and eta0 = 0.1 mean the same on every objective. Records carry both.
Shapes: a design is (n,), a population is (P, n).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


class ConfigError(ValueError):
    """A setting that cannot run; the message names the field and the allowed values."""


@dataclass(frozen=True)
class DesignSpace:
    names: tuple[str, ...]
    nominal: np.ndarray  # physical value of x = 1, shape (n,)
    lower: np.ndarray  # normalised lower bounds, shape (n,)
    upper: np.ndarray  # normalised upper bounds, shape (n,)
    x0: np.ndarray  # normalised initial design, shape (n,)
    units: tuple[str, ...] = field(default=())
    labels: tuple[str, ...] = field(default=())  # axis labels (matplotlib math text); default: the names

    def __post_init__(self):
        n = len(self.names)
        for name in ("nominal", "lower", "upper", "x0"):
            arr = as_floats(f"objective.{name}", getattr(self, name)).reshape(-1)
            if arr.shape != (n,):
                raise ConfigError(
                    f"objective.{name}: expected {n} values (one per parameter {list(self.names)}), got {arr.size}"
                )
            if not np.all(np.isfinite(arr)):
                raise ConfigError(f"objective.{name}: values must be finite, got {arr.tolist()}")
            object.__setattr__(self, name, arr)
        units = tuple(self.units) if self.units else ("",) * n
        if len(units) != n:
            raise ConfigError(f"objective.units: expected {n} entries, got {len(units)}")
        object.__setattr__(self, "units", units)
        labels = tuple(self.labels) if self.labels else tuple(self.names)
        if len(labels) != n:
            raise ConfigError(f"objective.labels: expected {n} entries, got {len(labels)}")
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "names", tuple(self.names))
        if np.any(self.nominal == 0):
            raise ConfigError(f"objective.nominal: must be non-zero (it scales x = d / nominal), got {self.nominal.tolist()}")
        bad = np.flatnonzero(self.lower >= self.upper)
        if bad.size:
            i = bad[0]
            raise ConfigError(
                f"objective.bounds: lower must be < upper for every parameter; "
                f"'{self.names[i]}' has lower={self.lower[i]} >= upper={self.upper[i]}"
            )
        # a start given exactly on a bound in physical units (0.08 / 0.10 = 0.7999999999999999)
        # is on the bound: snap values within rounding of a bound onto it before checking
        tol = 1e-9 * np.maximum(1.0, np.abs(self.x0))
        object.__setattr__(self, "x0", np.where(np.abs(self.x0 - self.lower) <= tol, self.lower,
                                                np.where(np.abs(self.x0 - self.upper) <= tol, self.upper, self.x0)))
        out = np.flatnonzero((self.x0 < self.lower) | (self.x0 > self.upper))
        if out.size:
            i = out[0]
            nom = self.nominal[i]
            raise ConfigError(
                f"objective.x0: start point outside the bounds; '{self.names[i]}' = {self.x0[i] * nom:.6g} "
                f"not in [{self.lower[i] * nom:.6g}, {self.upper[i] * nom:.6g}] (physical units; normalised "
                f"x = d / nominal = {self.x0[i]:.6g} not in [{self.lower[i]:.6g}, {self.upper[i]:.6g}])"
            )

    @property
    def dim(self) -> int:
        return len(self.names)

    def to_physical(self, x: np.ndarray) -> np.ndarray:
        """Normalised (.., n) -> physical (.., n)."""
        return np.asarray(x, dtype=float) * self.nominal

    def to_normalised(self, d: np.ndarray) -> np.ndarray:
        """Physical (.., n) -> normalised (.., n)."""
        return np.asarray(d, dtype=float) / self.nominal

    def clip(self, x: np.ndarray) -> np.ndarray:
        """Element-wise projection onto the box (the original code's projection)."""
        return np.clip(np.asarray(x, dtype=float), self.lower, self.upper)

    def check_batch(self, X: np.ndarray) -> np.ndarray:
        """Return X as a float (P, n) array or raise a ConfigError naming the mismatch."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            X = X[None, :]
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ConfigError(f"design batch: expected shape (P, {self.dim}) for {list(self.names)}, got {X.shape}")
        return X


def box_space(dim: int, lower: float | list, upper: float | list, x0: float | list, names: list | None = None) -> DesignSpace:
    """A unit-nominal box for synthetic landscapes (normalised == physical)."""
    if not isinstance(dim, int) or dim < 1:
        raise ConfigError(f"objective.dim: must be an integer >= 1, got {dim!r}")
    names = tuple(names) if names else tuple(f"x{i}" for i in range(dim))
    def as_vec(name, v):
        arr = as_floats(f"objective.{name}", v)
        return np.broadcast_to(arr, (dim,)).copy() if arr.ndim == 0 else arr
    return DesignSpace(names=names, nominal=np.ones(dim), lower=as_vec("lower", lower), upper=as_vec("upper", upper),
                       x0=as_vec("x0", x0))


def as_floats(field: str, value) -> np.ndarray:
    """``value`` (a number or a list of numbers) as a float array; ConfigError naming ``field`` otherwise
    (``objective.x0=[0,0,0,abc]`` is one line, not numpy's ValueError)."""
    if isinstance(value, bool) or (isinstance(value, (list, tuple)) and any(isinstance(v, bool) for v in value)):
        raise ConfigError(f"{field}: expected a number or a list of numbers, got {value!r}")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: expected a number or a list of numbers, got {value!r}") from None
