"""Guided Evolution Strategies (Maheswaranathan et al. 2019, arXiv:1806.10230, Algorithm 1).

Antithetic perturbations ε ~ N(0, σ² Σ) with a search covariance that leans towards the subspace
of recent surrogate gradients:

    Σ = (α / n) I_n + ((1 − α) / k) U Uᵀ,   U ∈ ℝ^{n×k} orthonormal basis of the last k gradients   (1)
    g̃ = β / (2 σ² P) Σ_{i=1}^{P} ε_i (f(x + ε_i) − f(x − ε_i))                                    (2)
    x ← Π_box(x − lr · clip(g̃))                                                                   (3)

P = popsize / 2 antithetic pairs, so the evaluation budget matches the other methods. α = 1 is
plain antithetic ES (no guidance), the baseline of the paper. The descent step (3) clips g̃ to
``grad_clip`` so one learning rate serves objectives of different scales.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from objectives.base import Evaluation
from objectives.space import ConfigError, DesignSpace
from optimizers.base import CountingObjective, Optimizer, clip_norm, record_extras, require_positive


class GuidedES(Optimizer):
    def __init__(self, space: DesignSpace, rng: np.random.Generator, popsize: int = 16, sigma0: float = 0.2,
                 alpha: float = 0.5, k: int = 1, beta: float = 2.0, lr: float = 0.05, grad_clip: float | None = 1.0,
                 name: str | None = None):
        super().__init__(space, rng, popsize, name)
        if self.popsize % 2:
            raise ConfigError(f"optimizer.popsize: Guided ES samples antithetic pairs, so popsize must be even, got {popsize}")
        require_positive("optimizer.sigma0", sigma0)
        require_positive("optimizer.lr", lr)
        require_positive("optimizer.beta", beta)
        if not (0.0 <= alpha <= 1.0):
            raise ConfigError(f"optimizer.alpha: must be in [0, 1], got {alpha!r}")
        if not (isinstance(k, int) and 1 <= k <= space.dim):
            raise ConfigError(f"optimizer.k: must be an integer in [1, {space.dim}], got {k!r}")
        if grad_clip is not None:
            require_positive("optimizer.grad_clip", grad_clip, "> 0 (or null for no clipping)")
        self.sigma = float(sigma0)
        self.alpha, self.k, self.beta, self.lr, self.grad_clip = float(alpha), k, float(beta), float(lr), grad_clip
        self.needs_surrogate = self.alpha < 1.0
        self.x = space.x0.copy()
        self.gradients: deque[np.ndarray] = deque(maxlen=k)
        self._eps: np.ndarray | None = None

    def _subspace(self) -> np.ndarray | None:
        """Orthonormal basis U (n, k') of the stored surrogate gradients, or None."""
        if not self.gradients:
            return None
        q, r = np.linalg.qr(np.stack(list(self.gradients), axis=1))
        keep = np.abs(np.diag(r)) > 1e-12 * max(1.0, float(np.abs(r).max()))
        return q[:, keep] if keep.any() else None

    def _prepare(self, objective: CountingObjective, generation: int) -> dict:
        extras = record_extras(grad_skipped=0)
        if self.needs_surrogate:
            result = objective.surrogate_detailed(self.x)
            grad = np.asarray(result.grad, dtype=float)
            norm = float(np.linalg.norm(grad)) if np.all(np.isfinite(grad)) else float("nan")
            extras.update(grad_norm=norm, surrogate_value=float(result.value))
            if np.isfinite(norm) and norm > 0:
                self.gradients.append(grad)
            else:
                extras["grad_skipped"] = 1
        return extras

    def _ask(self) -> np.ndarray:
        n, pairs = self.space.dim, self.popsize // 2
        U = self._subspace()
        eps = np.sqrt(self.alpha / n) * self.rng.standard_normal((pairs, n))
        if U is not None:
            eps += np.sqrt((1.0 - self.alpha) / U.shape[1]) * self.rng.standard_normal((pairs, U.shape[1])) @ U.T
        elif self.alpha < 1.0:  # no gradient yet: fall back to the isotropic part with full variance
            eps = self.rng.standard_normal((pairs, n)) / np.sqrt(n)
        self._eps = self.sigma * eps
        self._centre = self.x.copy()
        # Candidates are evaluated as given; outside the box they are clamped (the objective only knows the box).
        return self.space.clip(np.concatenate([self.x + self._eps, self.x - self._eps]))

    def _tell(self, X: np.ndarray, evaluation: Evaluation) -> None:
        pairs = self.popsize // 2
        f = evaluation.fitness
        diff = f[:pairs] - f[pairs:]
        g = self.beta / (2.0 * self.sigma**2 * pairs) * (self._eps * diff[:, None]).sum(axis=0)
        self.x = self.space.clip(self.x - self.lr * clip_norm(g, self.grad_clip))

    @property
    def evaluations_per_generation(self) -> int:
        return 2 * (self.popsize // 2) + int(self.needs_surrogate)  # the pairs + the surrogate rollout (alpha < 1)

    @property
    def sampling_mean(self) -> np.ndarray:
        return self._centre

    @property
    def step_size(self) -> float:
        return self.sigma
