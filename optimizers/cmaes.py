"""CMA-ES baseline through pycma (Hansen), wrapped the quiet, seeded way.

pycma pitfalls handled here, in one place: its ``seed=0`` means "seed from the clock" and any seed
reseeds numpy's *global* RNG, so we pass seed NaN and our own ``randn`` drawn from the run's
Generator; it writes ``outcmaes/`` and reads ``cma_signals.in`` in the cwd by default, so logging
and the signals file are switched off. Bounds are the objective's normalised box (pycma's default
BoundTransform): ``es.mean`` then lives in pycma's internal (genotype) coordinates, and
:meth:`feasible_mean` gives its image in the box.
"""
from __future__ import annotations

import warnings

import cma
import numpy as np

from objectives.base import Evaluation
from objectives.space import DesignSpace
from optimizers.base import Optimizer, require_positive


class CMAES(Optimizer):
    def __init__(self, space: DesignSpace, rng: np.random.Generator, popsize: int = 16, sigma0: float = 0.2,
                 name: str | None = None, cma_options: dict | None = None):
        super().__init__(space, rng, popsize, name)
        require_positive("optimizer.sigma0", sigma0)
        self.sigma0 = float(sigma0)
        options = {
            "seed": np.nan,  # never reseed numpy's global RNG; sampling uses randn below
            "randn": lambda *shape: self.rng.standard_normal(shape),
            "bounds": [space.lower.tolist(), space.upper.tolist()],
            "popsize": self.popsize,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "verb_filenameprefix": "",
            "signals_filename": "",
            "maxiter": np.inf,  # the harness decides the number of generations
        }
        options.update(dict(cma_options or {}))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.es = cma.CMAEvolutionStrategy(space.x0.tolist(), self.sigma0, options)
        self._sampled_from = self.feasible_mean()
        self._sampled_sigma = self.sigma0

    def feasible_mean(self) -> np.ndarray:
        """Image of pycma's internal mean in the box (where the candidates are centred)."""
        return np.asarray(self.es.boundary_handler.transform(np.array(self.es.mean, dtype=float)), dtype=float)

    def set_feasible_mean(self, m: np.ndarray) -> None:
        """Place pycma's mean so that its image in the box is m (only between tell and ask)."""
        self.es.mean = np.asarray(self.es.boundary_handler.inverse(np.array(m, dtype=float)), dtype=float)

    def _ask(self) -> np.ndarray:
        self._sampled_from = self.feasible_mean()
        self._sampled_sigma = float(self.es.sigma)
        self._asked = self.es.ask()  # kept as returned: tell must get these very arrays
        return np.array(self._asked, dtype=float)

    def _tell(self, X: np.ndarray, evaluation: Evaluation) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.es.tell(self._asked, evaluation.fitness.tolist())
        self._asked = None

    @property
    def evaluations_per_generation(self) -> int:
        return int(self.es.popsize)  # pycma's, so a cma_options popsize is counted as sampled

    @property
    def sampling_mean(self) -> np.ndarray:
        return self._sampled_from

    @property
    def step_size(self) -> float:
        return self._sampled_sigma
