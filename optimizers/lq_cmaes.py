"""lq-CMA-ES (Hansen 2019) through pycma's own surrogate machinery, as a peer of SurGE.

pycma's ``cma.fitness_models.SurrogatePopulation`` keeps a global linear-quadratic model
(``LQModel``: linear at first, then diagonal, then full quadratic, fitted by rank-weighted
regression on the most recent true evaluations). Called on a population it evaluates the members
the model ranks best on the true objective, one at a time, refits, and stops as soon as the
model's ranking agrees with the truth (Kendall τ ≥ 0.85 on the evaluated points, the evaluated
count growing 1, 2, 3, 5, 8, ...); the rest of the population gets model values (shifted so that
none beats the best true value). CMA-ES is told the whole population, then the model's optimum
is injected into the next population. The generation loop is pycma's ``fmin_lq_surr2`` loop
(ask -> surrogate -> tell -> inject ``model.xopt``) with the harness's ask / evaluate / tell.

- Same CMA-ES as ``cmaes``: x0, σ0 0.2, popsize 16, the objective's normalised box through
  pycma's BoundTransform, seed NaN with the run's own ``randn`` (optimizers/cmaes.py). The
  injected ``model.xopt`` is passed as pycma's loop passes it (the model lives in the box's
  coordinates; inside the box these are the genotype's).
- Not pycma's defaults: none of the surrogate's settings is changed. The one difference to
  ``fmin_lq_surr2`` is that there is no restart and no stopping rule: the harness runs its
  ``generations`` (``maxiter`` inf, as for ``cmaes``).
- Budget: a generation spends 1 to ``popsize`` true evaluations, so with ``budget`` B the run goes on
  while the evaluations spent plus ``popsize`` fit in B (it spends B − 15 to B at popsize 16, as the
  fixed-spend methods spend G · e ≤ B), not ⌊B / popsize⌋ generations (surge_bench/budget.py).
- Records: only truly evaluated designs are candidates (population.csv, ``evaluations``), in the
  order they were evaluated; generations.csv's ``lq_true_evaluations`` says how many of the
  population that was (16 = all). ``time_eval_s`` is the time inside the objective;
  the model's fitting and ranking between true evaluations is in ``time_update_s``.
- pycma's model draws from numpy's global RNG in one failure branch (a singular Hessian); every
  surrogate call runs with the global state saved and restored, so a run leaves it as it was.
"""
from __future__ import annotations

import time
import warnings

import numpy as np
from cma.fitness_models import SurrogatePopulation

from objectives.base import Evaluation
from objectives.space import DesignSpace
from optimizers.base import CountingObjective
from optimizers.cmaes import CMAES


def concat(evaluations: list[Evaluation]) -> Evaluation:
    """One Evaluation of the rows of several (single-design) Evaluations, in order."""
    terms = {k: np.concatenate([e.terms[k] for e in evaluations]) for k in evaluations[0].terms}
    return Evaluation(fitness=np.concatenate([e.fitness for e in evaluations]),
                      flagged=np.concatenate([e.flagged for e in evaluations]), terms=terms,
                      reasons=[r for e in evaluations for r in e.reasons])


class LQCMAES(CMAES):
    def __init__(self, space: DesignSpace, rng: np.random.Generator, popsize: int = 16, sigma0: float = 0.2,
                 name: str | None = None, cma_options: dict | None = None):
        super().__init__(space, rng, popsize, sigma0, name or "lq_cmaes", cma_options)
        self.surrogate = SurrogatePopulation(self._true_fitness)
        self._objective: CountingObjective | None = None
        self._rows: list[Evaluation] = []
        self._order: list[int] = []
        self._values: list | None = None

    @property
    def min_evaluations_per_generation(self) -> int:
        """One: the surrogate evaluates at least the member it ranks best (at most the population)."""
        return 1

    def _true_fitness(self, x) -> float:
        """One true evaluation (what SurrogatePopulation calls), counted and recorded."""
        t0 = time.perf_counter()
        ev = self._objective.evaluate_detailed(np.asarray(x, dtype=float)[None, :])
        self.own_s -= time.perf_counter() - t0  # the objective's time is evaluation time
        self._rows.append(ev)
        self._order.append(next(i for i, a in enumerate(self._asked) if a is x))
        return float(ev.fitness[0])

    def _evaluate(self, objective: CountingObjective, X: np.ndarray) -> Evaluation:
        self._objective, self._rows, self._order = objective, [], []
        t0 = time.perf_counter()
        saved = np.random.get_state()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._values = self.surrogate(self._asked)
        finally:
            np.random.set_state(saved)
            self._objective = None
        self.own_s += time.perf_counter() - t0
        return concat(self._rows)

    def _evaluated(self, X: np.ndarray) -> np.ndarray:
        return X[self._order]

    def _prepare(self, objective: CountingObjective, generation: int) -> dict:
        self._extras = {"lq_true_evaluations": float("nan")}
        return self._extras

    def _tell(self, X: np.ndarray, evaluation: Evaluation) -> None:
        saved = np.random.get_state()
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self.es.tell(self._asked, self._values)
                self.es.inject([self.surrogate.model.xopt])
        finally:
            np.random.set_state(saved)
        self._extras["lq_true_evaluations"] = len(self._order)
        self._asked = self._values = None
