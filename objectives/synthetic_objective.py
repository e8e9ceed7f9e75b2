"""The synthetic-landscape objective: exact values, and a surrogate gradient with configurable bias.

Built by Hydra from conf/objective/{sphere,ellipsoid,rosenbrock,rastrigin,flat_basin}.yaml as
``hydra.utils.instantiate(cfg.objective, rng=generator)``. Normalised and physical coordinates
coincide (unit nominal); the optimum x* = ``center`` has f* = 0 (see objectives/synthetic.py).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from objectives.base import Evaluation, Objective, SurrogateResult
from objectives.space import ConfigError, as_floats, box_space
from objectives.surrogate_bias import build_surrogate, to_plain
from objectives.synthetic import make_landscape
from objectives.vectors import cosine


def _vector(field: str, value, dim: int) -> np.ndarray:
    """A scalar broadcast to (dim,) or a list of dim finite values."""
    value = to_plain(value)
    arr = as_floats(f"objective.{field}", value)
    arr = np.full(dim, float(arr)) if arr.ndim == 0 else arr
    if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"objective.{field}: expected a finite scalar or {dim} values, got {arr.tolist()}")
    return arr


class SyntheticObjective(Objective):
    """A landscape from ``objectives.synthetic.LANDSCAPES`` on a box, with a biased surrogate.

    ``evaluate`` is the true landscape; ``surrogate`` returns the true value and the gradient of
    the surrogate model chosen in ``surrogate`` (objectives/surrogate_bias.py), with the exact
    gradient in ``info['true_grad']`` so that records can measure the bias. A non-finite value
    (only from a non-finite candidate) gets ``penalty`` and a flag, so evaluate never raises.
    """

    has_surrogate = True
    #: above any finite value the default configs can produce (the ellipsoid reaches ~1e7)
    penalty = 1e30
    f_opt = 0.0

    def __init__(self, name: str, landscape: str, dim: int, lower, upper, x0, surrogate=None,
                 rng: np.random.Generator | None = None, center=None, **landscape_params):
        self.name = name
        self.space = box_space(dim, to_plain(lower), to_plain(upper), to_plain(x0))
        self.landscape_name = landscape
        self.landscape = make_landscape(landscape, dim, **landscape_params)
        self.center = _vector("center", type(self.landscape).default_center if center is None else center, dim)
        self.surrogate_config = to_plain(surrogate or {"kind": "exact"})
        self.bias = build_surrogate(self.surrogate_config, dim, rng)
        self._surrogate_grad = self.bias.wrap(self.true_grad)

    @property
    def x_opt(self) -> np.ndarray:
        """Unconstrained minimiser (inside the box for every default config)."""
        return self.center.copy()

    def true_grad(self, x: np.ndarray) -> np.ndarray:
        """Exact gradient of the landscape at one design (n,)."""
        with np.errstate(all="ignore"):
            return self.landscape.grad(np.asarray(x, dtype=float).reshape(1, -1) - self.center)[0]

    def evaluate_detailed(self, X: np.ndarray) -> Evaluation:
        X = self.space.check_batch(X)
        with np.errstate(all="ignore"):
            f = self.landscape.value(X - self.center)
        bad = ~np.isfinite(f)
        return Evaluation(fitness=np.where(bad, self.penalty, f), flagged=bad,
                          reasons=["non-finite value" if b else "" for b in bad])

    def surrogate_detailed(self, x: np.ndarray) -> SurrogateResult:
        """True value at x and the biased surrogate gradient; non-finite gradient entries become 0."""
        x = self.space.check_batch(x)
        if x.shape[0] != 1:
            raise ConfigError(f"surrogate: expected one design of shape ({self.space.dim},), got {x.shape}")
        x = x[0]
        evaluation = self.evaluate_detailed(x[None])
        true = self.true_grad(x)
        grad = self._surrogate_grad(x)
        grad = np.where(np.isfinite(grad), grad, 0.0)
        return SurrogateResult(value=float(evaluation.fitness[0]), grad=grad, evaluation=evaluation,
                               info={"true_grad": true, "cosine": cosine(grad, true)})

    def describe(self) -> dict:
        return {
            **super().describe(),
            "landscape": self.landscape_name,
            "landscape_params": dataclasses.asdict(self.landscape),
            "x_opt": self.x_opt.tolist(),
            "f_opt": self.f_opt,
            "surrogate": self.surrogate_config,
        }
