"""The objective plugin interface every optimizer talks to.

An objective owns a DesignSpace and answers two questions in *normalised* coordinates:
- ``evaluate(X) -> f``: the true objective of a batch X (P, n) -> (P,); batched, deterministic,
  never raises on a bad candidate (a diverged candidate gets a large finite penalty and a flag);
- ``surrogate(x) -> (value, grad)``: the surrogate objective and its gradient at one design (n,),
  for objectives that have one. ``value`` is the true objective at x (state alignment makes this
  hold for MUPS; synthetic landscapes keep the same contract), so it costs one evaluation.

``evaluate_detailed`` / ``surrogate_detailed`` return the same numbers plus what the records need
(flags, per-term totals); the plain methods are thin views of them.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from objectives.space import ConfigError, DesignSpace


class NoSurrogateError(ConfigError):
    """Raised when a gradient-using optimizer meets a value-only objective."""


@dataclass
class Evaluation:
    """Result of evaluating a batch of P designs."""

    fitness: np.ndarray  # (P,) float64, finite (penalised where flagged)
    flagged: np.ndarray  # (P,) bool: fell, diverged or otherwise penalised
    terms: dict[str, np.ndarray] = field(default_factory=dict)  # per-term totals, each (P,)
    reasons: list[str] | None = None  # (P,) short text per candidate, "" when fine

    def __post_init__(self):
        self.fitness = np.asarray(self.fitness, dtype=float).reshape(-1)
        P = self.fitness.shape[0]
        self.flagged = np.zeros(P, bool) if self.flagged is None else np.asarray(self.flagged, bool).reshape(P)
        self.terms = {k: np.asarray(v, dtype=float).reshape(P) for k, v in self.terms.items()}
        if self.reasons is None:
            self.reasons = [""] * P


def rank_flagged_last(evaluation: Evaluation, penalty: float) -> Evaluation:
    """The fitness optimizers see: finite everywhere, flagged candidates ranked after unflagged ones.

    A non-finite fitness (from any objective or setting) is flagged, with the reason, and gets
    ``penalty``; every flagged candidate's fitness is raised, where needed, to just above the
    largest unflagged fitness of the batch, so no flagged candidate can rank before (or become the
    best-so-far ahead of) an unflagged one, even when finite values exceed the penalty (1e30 on a
    synthetic landscape far out). Returns a new Evaluation; the input is left as it is."""
    fitness = np.array(evaluation.fitness, dtype=float, copy=True)
    flagged = np.array(evaluation.flagged, dtype=bool, copy=True)
    reasons = list(evaluation.reasons)
    bad = ~np.isfinite(fitness)
    for i in np.flatnonzero(bad):
        reasons[i] = "; ".join(r for r in (reasons[i], f"non-finite fitness ({fitness[i]})") if r)
    flagged |= bad
    fitness[bad] = penalty
    if flagged.any() and (~flagged).any():
        floor = float(np.max(fitness[~flagged]))
        above = np.nextafter(floor, np.inf) if floor < np.finfo(float).max else floor
        fitness[flagged] = np.maximum(fitness[flagged], above)
    return Evaluation(fitness=fitness, flagged=flagged, terms=dict(evaluation.terms), reasons=reasons)


@dataclass
class SurrogateResult:
    value: float  # true objective at x
    grad: np.ndarray  # (n,) surrogate gradient w.r.t. normalised x
    evaluation: Evaluation | None = None  # the rollout at x as a 1-candidate Evaluation, if available
    info: dict = field(default_factory=dict)  # extra diagnostics (per-term / per-path gradients, ...)


class Objective(ABC):
    """Base class of objective plugins. Subclasses set ``self.space`` and ``self.name``."""

    space: DesignSpace
    name: str = "objective"
    has_surrogate: bool = False
    cost_terms: tuple[str, ...] = ()  # names of Evaluation.terms, in the objective's order
    #: fitness given to a candidate whose evaluation diverged (documented per objective)
    penalty: float = 1e6

    @abstractmethod
    def evaluate_detailed(self, X: np.ndarray) -> Evaluation:
        """True objective of a batch X (P, n) in normalised coordinates."""

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        return self.evaluate_detailed(X).fitness

    def surrogate_detailed(self, x: np.ndarray) -> SurrogateResult:
        raise NoSurrogateError(
            f"objective '{self.name}' has no surrogate gradient; optimizer.name must be a value-only "
            f"optimizer (cmaes) for this objective"
        )

    def surrogate(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        r = self.surrogate_detailed(x)
        return r.value, r.grad

    def surrogate_batch(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Surrogate values (P,) and gradients (P, n) at many designs; objectives with a batched
        pipeline (MUPS) override this, the result must equal per-design ``surrogate`` calls."""
        results = [self.surrogate_detailed(x) for x in np.asarray(X, dtype=float)]
        return np.array([r.value for r in results]), np.stack([np.asarray(r.grad, dtype=float) for r in results])

    def describe(self) -> dict:
        """Static facts for summary.json (override to add more): the parameters with their units and
        axis labels and the cost terms, so the analysis names them without importing the objective."""
        return {"name": self.name, "params": list(self.space.names), "dim": self.space.dim,
                "units": list(self.space.units), "labels": list(self.space.labels),
                "cost_terms": list(self.cost_terms),
                **({} if self.has_surrogate else {"surrogate_path": "none"})}
