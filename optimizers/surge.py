"""SurGE: Surrogate Gradient-guided Evolution (Zhuang et al. 2026, Algorithm 1).

CMA-ES whose mean is shifted, between ``tell`` and ``ask``, along the covariance-preconditioned
negative surrogate gradient (paper Eq. (delta_mean), facts §7.1 step 4):

    Δm = −η_g · σ · √n · C ĝ / √(ĝᵀ C ĝ)                                    (1)
    η_g = schedule(g; η0, G)            cosine = paper Eq. (decay), constant = "w/o decay"   (2)

ĝ is the (norm-clipped) surrogate gradient at the feasible image of the mean; the shifted mean is
clamped to the box and mapped back through pycma's bound transform, so pycma keeps sampling from
the point the gradient was taken at. (1) is invariant to ‖ĝ‖, so the clip only shows in the
records. A zero or non-finite ĝ skips the shift for that generation (recorded, never a NaN mean).

``mean_update`` chooses the route: ``shift`` (the paper, default); ``inject`` (the shifted mean is
injected as a solution, Hansen 2011, and the distribution is left to pycma); ``ask_gradf``
(pycma's own ``ask(gradf=...)``, which replaces one candidate by a step along C ĝ).
"""
from __future__ import annotations

import math
import warnings

import numpy as np

from objectives.space import ConfigError, DesignSpace
from optimizers.base import CountingObjective, clip_norm, record_extras, require_positive
from optimizers.cmaes import CMAES
from optimizers.schedules import get_schedule

MEAN_UPDATES = ("shift", "inject", "ask_gradf")


def mean_shift(grad: np.ndarray, C: np.ndarray, sigma: float, eta: float) -> np.ndarray:
    """Eq. (1): Δm = −η σ √n C g / √(gᵀ C g); its Mahalanobis length under σ²C is η √n."""
    Cg = C @ grad
    return -eta * sigma * math.sqrt(grad.size) * Cg / math.sqrt(float(grad @ Cg))


class SurGE(CMAES):
    needs_surrogate = True

    def __init__(self, space: DesignSpace, rng: np.random.Generator, popsize: int = 16, sigma0: float = 0.2,
                 eta0: float = 0.1, schedule: str = "cosine", decay_end_frac: float = 1.0, generations: int = 50,
                 grad_clip: float | None = 1.0, mean_update: str = "shift", name: str | None = None,
                 cma_options: dict | None = None):
        super().__init__(space, rng, popsize, sigma0, name, cma_options)
        if not (isinstance(eta0, (int, float)) and math.isfinite(eta0) and eta0 >= 0):
            raise ConfigError(f"optimizer.eta0: must be a number >= 0, got {eta0!r}")
        require_positive("optimizer.decay_end_frac", decay_end_frac, "in (0, 1]")
        if decay_end_frac > 1:
            raise ConfigError(f"optimizer.decay_end_frac: must be in (0, 1], got {decay_end_frac!r}")
        if grad_clip is not None:
            require_positive("optimizer.grad_clip", grad_clip, "> 0 (or null for no clipping)")
        if mean_update not in MEAN_UPDATES:
            raise ConfigError(f"optimizer.mean_update: unknown route {mean_update!r}; allowed: {', '.join(MEAN_UPDATES)}")
        self.eta0 = float(eta0)
        self.schedule = get_schedule(schedule)
        self.decay_end_frac = float(decay_end_frac)
        self.generations = int(generations)
        self.grad_clip = grad_clip
        self.mean_update = mean_update
        self._gradf = None

    @property
    def evaluations_per_generation(self) -> int:
        return super().evaluations_per_generation + 1  # the candidates + the surrogate rollout at the mean

    def covariance(self) -> np.ndarray:
        """pycma's C with its diagonal scaling (identity unless CMA_stds is set), without σ²."""
        d = np.broadcast_to(np.asarray(self.es.sigma_vec.scaling, dtype=float), (self.space.dim,))
        return d[:, None] * np.asarray(self.es.C, dtype=float) * d[None, :]

    def _prepare(self, objective: CountingObjective, generation: int) -> dict:
        eta = self.schedule(generation, self.generations, self.eta0, self.decay_end_frac)
        m = self.feasible_mean()
        value, grad = objective.surrogate(m)  # value and gradient only: no Evaluation of the mean is recorded
        norm = float(np.linalg.norm(grad)) if np.all(np.isfinite(grad)) else float("nan")
        extras = record_extras(eta=eta, grad_norm=norm, grad_skipped=0, surrogate_value=float(value))
        self._gradf = None
        if not (math.isfinite(norm) and norm > 0.0):
            extras["grad_skipped"] = 1
            return extras
        g = clip_norm(grad, self.grad_clip)
        extras["grad_norm_clipped"] = float(np.linalg.norm(g))
        if eta == 0.0:
            return extras
        C = self.covariance()
        if not float(g @ C @ g) > 0.0:
            extras["grad_skipped"] = 1
            return extras
        shifted = self.space.clip(m + mean_shift(g, C, float(self.es.sigma), eta))
        extras["shift_norm"] = float(np.linalg.norm(shifted - m))
        if self.mean_update == "shift":
            self.set_feasible_mean(shifted)
        elif self.mean_update == "inject":
            self.es.inject([self.es.boundary_handler.inverse(shifted)], force=True)
        else:
            self._gradf = g
        return extras

    def _ask(self) -> np.ndarray:
        if self._gradf is None:
            return super()._ask()
        self._sampled_from = self.feasible_mean()
        self._sampled_sigma = float(self.es.sigma)
        g = self._gradf
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self._asked = self.es.ask(gradf=lambda x: g)
        return np.array(self._asked, dtype=float)
