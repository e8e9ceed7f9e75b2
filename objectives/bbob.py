"""The noiseless BBOB suite (functions f1-f24) as bundled with pycma, for value-only optimizers.

Fitness is f(x) - f_opt, so 0 is optimal on every function and instance and runs compare on one
scale. Instances follow pycma's ``cma.bbobbenchmarks`` numbering (the BBOB-2009 convention: the
instance seeds x_opt, f_opt and the rotations as rseed = function + 1e4 * instance). pycma draws
these from its own Park-Miller generator, never from numpy's global RNG (a test holds it to that).
Normalised and physical coordinates coincide; the standard domain is [-5, 5]^n. The values equal
COCO's (``cocoex``, suite ``bbob``) for every function, instance and dimension COCO has: f7 is
evaluated as :data:`ROW_BY_ROW` says, f20 takes COCO's x_opt constant (:data:`SCHWEFEL_X_OPT`).
"""
from __future__ import annotations

import numpy as np
from cma import bbobbenchmarks

from objectives.base import Evaluation, NoSurrogateError, Objective, SurrogateResult
from objectives.space import ConfigError, box_space
from objectives.surrogate_bias import to_plain

FUNCTIONS = range(1, 25)
# pycma's step ellipsoid (f7) on a batch takes its |x1| term from a view of the transformed
# candidates that the step rounding then rounds in place, so f is flat (f - f_opt = 0) on most of
# the box near x_opt; on one candidate (a 1-D array) the term is a copy, as in COCO. f7 is
# therefore evaluated one row at a time (tests/test_bbob_coco.py holds all 24 to cocoex).
ROW_BY_ROW = frozenset({7})
SCHWEFEL_X_OPT = 0.5 * 4.2096874637  # f20: COCO's f_schwefel.c constant (pycma's differs in the 10th digit)


def _integer(field: str, value, allowed: str, ok) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not ok(int(value)):
        raise ConfigError(f"objective.{field}: must be an integer {allowed}, got {value!r}")
    return int(value)


class BbobObjective(Objective):
    """BBOB function ``function`` (1..24), instance ``instance`` (>= 1), in ``dim`` >= 2 dimensions.

    No surrogate: ``surrogate`` raises NoSurrogateError naming this objective. A non-finite value
    (only from a non-finite candidate) gets ``penalty`` and a flag, so evaluate never raises.
    """

    has_surrogate = False
    penalty = 1e30
    f_opt = 0.0

    def __init__(self, name: str = "bbob", function: int = 1, instance: int = 1, dim: int = 4,
                 lower=-5.0, upper=5.0, x0=0.0, rng: np.random.Generator | None = None):
        self.name = name
        self.function = _integer("function", function, "in 1..24", lambda v: v in FUNCTIONS)
        self.instance = _integer("instance", instance, ">= 1", lambda v: v >= 1)
        _integer("dim", dim, ">= 2 (BBOB is defined from 2-D up)", lambda v: v >= 2)
        self.space = box_space(dim, to_plain(lower), to_plain(upper), to_plain(x0))
        self._fun, self.fopt_raw = bbobbenchmarks.instantiate(self.function, iinstance=self.instance)
        self._fun(np.zeros((1, dim)))  # fixes the dimension, which sets x_opt
        if self.function == 20:  # COCO's Schwefel optimum is 4.2096874637 / 2 per axis, pycma's ...633 / 2
            self._fun.xopt = np.sign(self._fun.xopt) * SCHWEFEL_X_OPT
            self._fun.lastshape = None  # pycma rebuilds its per-batch copies of x_opt on the next call

    @property
    def x_opt(self) -> np.ndarray:
        """Optimum of the instance (f5's lies on the boundary of [-5, 5]^n)."""
        return np.array(self._fun.xopt, dtype=float)

    def evaluate_detailed(self, X: np.ndarray) -> Evaluation:
        X = self.space.check_batch(X)
        with np.errstate(all="ignore"):
            if self.function in ROW_BY_ROW:
                f = np.array([float(self._fun(x.copy())) for x in X], dtype=float) - self.fopt_raw
            else:
                f = np.asarray(self._fun(X.copy()), dtype=float).reshape(-1) - self.fopt_raw
        bad = ~np.isfinite(f)
        return Evaluation(fitness=np.where(bad, self.penalty, f), flagged=bad,
                          reasons=["non-finite value" if b else "" for b in bad])

    def surrogate_detailed(self, x: np.ndarray) -> SurrogateResult:
        raise NoSurrogateError(
            f"objective '{self.name}' (BBOB f{self.function}, instance {self.instance}) is value-only and has "
            f"no surrogate gradient; choose a value-only optimizer (optimizer=cmaes) for objective=bbob"
        )

    def describe(self) -> dict:
        return {**super().describe(), "suite": "bbob", "function": self.function, "instance": self.instance,
                "fopt_raw": self.fopt_raw, "x_opt": self.x_opt.tolist(), "f_opt": self.f_opt}
