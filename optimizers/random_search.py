"""Uniform random search: the floor every comparison of the suite is read against (issue 19, §2).

Each generation draws ``popsize`` designs independently and uniformly in the objective's
normalised box, x ~ U[lower, upper]^n, from the run's own generator (``Optimizer.rng``), and
learns nothing from their fitness. So the budget is popsize × generations evaluations, exactly as
for CMA-ES and SurGE, and the same seed gives byte-identical records.

Records: the sampling mean is the centre of the box, (lower + upper) / 2; ``sigma`` is the spread
of the sampling distribution, the RMS over axes of the uniform's per-axis standard deviation
(upper − lower) / √12 in normalised units (the same definition of a spread as the Nevergrad
peers' ``sigma``, optimizers/ng.py). Written by hand: one ``Generator.uniform`` call per generation.
"""
from __future__ import annotations

import numpy as np

from objectives.base import Evaluation
from objectives.space import DesignSpace
from optimizers.base import Optimizer


class RandomSearch(Optimizer):
    has_mean = False  # its sampling mean is the box centre, never learned: no recommendation

    def __init__(self, space: DesignSpace, rng: np.random.Generator, popsize: int = 16, name: str | None = None):
        super().__init__(space, rng, popsize, name)
        self._centre = (space.lower + space.upper) / 2.0
        self._spread = float(np.sqrt(np.mean(((space.upper - space.lower) / np.sqrt(12.0)) ** 2)))

    def _ask(self) -> np.ndarray:
        X = self.rng.uniform(self.space.lower, self.space.upper, size=(self.popsize, self.space.dim))
        return self.space.clip(X)  # uniform's half-open interval is already inside; clip keeps the contract explicit

    def _tell(self, X: np.ndarray, evaluation: Evaluation) -> None:
        """Nothing to learn: every generation samples the same distribution."""

    @property
    def sampling_mean(self) -> np.ndarray:
        return self._centre

    @property
    def step_size(self) -> float:
        return self._spread
