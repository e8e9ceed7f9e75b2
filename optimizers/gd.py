"""Surrogate gradient descent (the paper's GD baseline, facts §7.3).

torch.optim.Adam on the surrogate gradient in normalised coordinates, norm clip, then projection
(element-wise clamp) onto the box. Each generation evaluates the true objective at the current
design (the surrogate call's value is that evaluation: state alignment makes them equal), so BSF
is comparable to the population methods while ``evaluations`` grows by one per generation.
"""
from __future__ import annotations

import numpy as np
import torch

from objectives.base import Evaluation
from objectives.space import DesignSpace
from optimizers.base import CountingObjective, Optimizer, record_extras, require_positive


class GD(Optimizer):
    needs_surrogate = True

    def __init__(self, space: DesignSpace, rng: np.random.Generator, lr: float = 1e-2, grad_clip: float | None = 1.0,
                 betas: tuple = (0.9, 0.999), name: str | None = None, popsize: int = 2):
        super().__init__(space, rng, popsize=max(int(popsize), 2), name=name)
        require_positive("optimizer.lr", lr)
        if grad_clip is not None:
            require_positive("optimizer.grad_clip", grad_clip, "> 0 (or null for no clipping)")
        self.lr = float(lr)
        self.grad_clip = grad_clip
        self.x = torch.tensor(space.x0, dtype=torch.float64, requires_grad=True)
        self.adam = torch.optim.Adam([self.x], lr=self.lr, betas=tuple(betas))
        self._current = space.x0.copy()
        self._evaluation: Evaluation | None = None

    def _prepare(self, objective: CountingObjective, generation: int) -> dict:
        self._current = self.x.detach().numpy().copy()
        result = objective.surrogate_detailed(self._current)
        grad = np.asarray(result.grad, dtype=float)
        self._evaluation = result.evaluation or Evaluation(np.array([result.value]), None)
        finite = bool(np.all(np.isfinite(grad)))
        self.x.grad = torch.as_tensor(grad if finite else np.zeros_like(grad), dtype=torch.float64).clone()
        norm = float(torch.linalg.vector_norm(self.x.grad)) if finite else float("nan")
        if self.grad_clip is not None and finite:
            torch.nn.utils.clip_grad_norm_([self.x], self.grad_clip)
        return record_extras(grad_norm=norm, grad_norm_clipped=float(torch.linalg.vector_norm(self.x.grad)),
                             grad_skipped=int(not (finite and norm > 0)), surrogate_value=float(result.value))

    def _ask(self) -> np.ndarray:
        return self._current[None, :].copy()

    def _evaluate(self, objective: CountingObjective, X: np.ndarray) -> Evaluation:
        return self._evaluation  # already paid for by the surrogate call in _prepare

    def _tell(self, X: np.ndarray, evaluation: Evaluation) -> None:
        self.adam.step()
        with torch.no_grad():
            self.x.copy_(torch.clamp(self.x, torch.as_tensor(self.space.lower), torch.as_tensor(self.space.upper)))
        self.adam.zero_grad(set_to_none=True)

    @property
    def evaluations_per_generation(self) -> int:
        return 1  # the surrogate rollout at the design is the generation's one evaluation

    @property
    def sampling_mean(self) -> np.ndarray:
        return self._current

    @property
    def step_size(self) -> float:
        return self.lr
