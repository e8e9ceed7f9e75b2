"""Shared optimizer template: one generation = prepare (gradient work) -> ask -> evaluate -> tell.

Plugins fill in ``_prepare``, ``_ask``, ``_tell`` (and optionally ``_evaluate``); the base owns the
bookkeeping every record needs (evaluation counts, timings, best-so-far), so no plugin can count
evaluations differently from another. Shapes: design (n,), population (P, n), fitness (P,).
"""
from __future__ import annotations

import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from objectives.base import (
    Evaluation,
    NoSurrogateError,
    Objective,
    SurrogateResult,
    rank_flagged_last,
)
from objectives.space import ConfigError, DesignSpace


@dataclass(frozen=True)
class ExtraColumn:
    """One optimizer-specific column of generations.csv (docs/records.md), with the value a
    generation that does not set it records."""

    name: str
    default: float
    doc: str


# The one schema of the optimizer record extras: records.py writes these columns, in this order,
# after ``sigma``; plugins fill them through :func:`record_extras`. Any other key a plugin returns
# is written after the design columns, sorted by name.
RECORD_EXTRAS: tuple[ExtraColumn, ...] = (
    ExtraColumn("eta", 0.0, "gradient step eta_g of this generation (0 for methods without one)"),
    ExtraColumn("grad_norm", float("nan"), "norm of the surrogate gradient before the clip"),
    ExtraColumn("grad_norm_clipped", float("nan"), "norm after the clip"),
    ExtraColumn("shift_norm", 0.0, "length of the gradient mean shift, normalised units"),
    ExtraColumn("grad_skipped", 0.0, "1 if a zero / non-finite gradient skipped the gradient step"),
    ExtraColumn("surrogate_value", float("nan"), "objective value the surrogate call returned"),
)
EXTRA_NAMES = tuple(c.name for c in RECORD_EXTRAS)


def record_extras(**values) -> dict:
    """The record extras of one generation: every :data:`RECORD_EXTRAS` column (its default where
    ``values`` does not set it), then the plugin's own keys."""
    out = {c.name: values.pop(c.name, c.default) for c in RECORD_EXTRAS}
    out.update(values)
    return out


@dataclass
class Generation:
    """What one generation produced; the recorder turns it into CSV rows."""

    candidates: np.ndarray  # (P, n) normalised, exactly what was evaluated
    evaluation: Evaluation  # fitness (P,), flags, per-term totals
    mean: np.ndarray  # (n,) normalised sampling mean (feasible image) of this generation
    sigma: float  # step size used to sample (GD: learning rate)
    evaluations: int  # objective evaluations spent this generation (candidates + surrogate rollouts)
    extras: dict = field(default_factory=dict)  # RECORD_EXTRAS columns (see record_extras), then plugin-own keys
    timings: dict = field(default_factory=dict)  # grad_s, eval_s, update_s (the optimizer's own time)


class CountingObjective:
    """Proxy that counts every objective evaluation an optimizer asks for (one per row / rollout).

    It is also the one gate between objectives and optimizers that keeps NaN out: fitness goes
    through :func:`objectives.base.rank_flagged_last` (non-finite -> flagged + penalty, flagged
    ranked last), a non-finite surrogate value takes that guarded fitness, and a non-finite
    gradient becomes zero (the optimizers then skip the step, ``grad_skipped``)."""

    def __init__(self, objective: Objective):
        self.inner = objective
        self.space = objective.space
        self.count = 0
        self.penalty = float(getattr(objective, "penalty", Objective.penalty))

    def evaluate_detailed(self, X: np.ndarray) -> Evaluation:
        X = np.array(X, dtype=float, copy=True)  # the objective gets a copy; the optimizer keeps its own
        self.count += X.shape[0]
        return rank_flagged_last(self.inner.evaluate_detailed(X), self.penalty)

    def surrogate(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """(value, gradient) at x, counted and guarded as :meth:`surrogate_detailed` (a non-finite value
        becomes the penalty), without the rollout's Evaluation (for optimizers that read neither it nor ``info``)."""
        plain = getattr(self.inner, "surrogate", None)
        if plain is None:  # an objective with surrogate_detailed only (not an objectives.base.Objective)
            res = self.surrogate_detailed(x)
            return res.value, res.grad
        self.count += 1
        value, grad = plain(np.array(x, dtype=float, copy=True))
        grad = np.asarray(grad, dtype=float)
        return (float(value) if np.isfinite(value) else float(self.penalty),
                grad if np.all(np.isfinite(grad)) else np.zeros_like(grad))

    def surrogate_detailed(self, x: np.ndarray) -> SurrogateResult:
        self.count += 1
        res = self.inner.surrogate_detailed(np.array(x, dtype=float, copy=True))
        evaluation = None if res.evaluation is None else rank_flagged_last(res.evaluation, self.penalty)
        value = res.value
        if not np.isfinite(value):
            value = float(evaluation.fitness[0]) if evaluation is not None else float(self.penalty)
        grad = np.asarray(res.grad, dtype=float)
        if not np.all(np.isfinite(grad)):
            grad = np.zeros_like(grad)
        return SurrogateResult(value=float(value), grad=grad, evaluation=evaluation, info=res.info)


def require_positive(field_name: str, value, allowed: str = "> 0") -> None:
    """ConfigError naming the field unless the value is a finite number > 0."""
    if not (isinstance(value, (int, float, np.floating, np.integer)) and np.isfinite(value) and value > 0):
        raise ConfigError(f"{field_name}: must be a number {allowed}, got {value!r}")


def batch_spread(X: np.ndarray) -> float:
    """The spread of an asked batch: the RMS over axes of the per-axis sample std (normalised units),
    the ``sigma`` of the peers that have no step size of their own (Nevergrad, Optuna)."""
    return float(np.sqrt(np.mean(np.var(X, axis=0, ddof=1))))


def clip_norm(g: np.ndarray, max_norm: float | None) -> np.ndarray:
    """Rescale g to norm max_norm if it is longer (torch's clip_grad_norm_ rule)."""
    norm = float(np.linalg.norm(g))
    if max_norm is not None and norm > max_norm:
        return g * (max_norm / norm)
    return g


class Optimizer(ABC):
    """Base class. Subclasses are built by Hydra with ``space`` and ``rng`` given by the harness."""

    needs_surrogate: bool = False
    own_s: float = 0.0  # this generation's optimizer time inside _ask / _evaluate (see _evaluate)
    # whether ``sampling_mean`` is a point the method recommends (its final mean, scored beside the best
    # design by ``python -m surge_bench.robustness --tolerance``); False where it is fixed (random search)
    has_mean: bool = True

    def __init__(self, space: DesignSpace, rng: np.random.Generator, popsize: int = 16, name: str | None = None):
        if isinstance(popsize, bool) or not isinstance(popsize, (int, np.integer)) or popsize < 2:
            raise ConfigError(f"optimizer.popsize: must be an integer >= 2, got {popsize!r}")
        self.space = space
        self.rng = rng
        self.popsize = int(popsize)
        self.name = name or type(self).__name__.lower()

    @property
    def evaluations_per_generation(self) -> int:
        """Objective evaluations one generation spends: its candidates plus its surrogate rollouts
        (what :class:`CountingObjective` counts; a ``budget`` divides by it, surge_bench/budget.py)."""
        return self.popsize

    @property
    def min_evaluations_per_generation(self) -> int:
        """The fewest evaluations one generation may spend: equal to :attr:`evaluations_per_generation`
        for a fixed spend; fewer where it varies (lq-CMA-ES evaluates only part of a population), and
        then a ``budget`` runs generations until the next one could overrun it (surge_bench/budget.py)."""
        return self.evaluations_per_generation

    def check_objective(self, objective: Objective) -> None:
        """Fail before the run if this optimizer needs a gradient the objective cannot give."""
        if objective.space.dim != self.space.dim:
            raise ConfigError(f"optimizer: dimension mismatch, optimizer built for {self.space.dim}-D, objective is {objective.space.dim}-D")
        if self.needs_surrogate and not objective.has_surrogate:
            raise NoSurrogateError(
                f"optimizer '{self.name}' needs a surrogate gradient, but objective '{objective.name}' has none; "
                f"use optimizer=cmaes there, or an objective with a surrogate"
            )

    def step(self, objective: Objective, generation: int) -> Generation:
        counted = CountingObjective(objective)
        t0 = time.perf_counter()
        extras = self._prepare(counted, generation)
        t1 = time.perf_counter()
        self.own_s = 0.0
        X = self._ask()
        evaluation = self._evaluate(counted, X)
        t2 = time.perf_counter()
        self._tell(X, evaluation)
        t3 = time.perf_counter()
        return Generation(
            candidates=np.array(self._evaluated(X), dtype=float),
            evaluation=evaluation,
            mean=np.array(self.sampling_mean, dtype=float),
            sigma=float(self.step_size),
            evaluations=counted.count,
            extras=extras,
            timings={"grad_s": t1 - t0, "eval_s": t2 - t1 - self.own_s, "update_s": t3 - t2 + self.own_s},
        )

    def _prepare(self, objective: CountingObjective, generation: int) -> dict:
        """Work before sampling (surrogate gradient, mean shift); returns record extras
        (:func:`record_extras`; an empty dict records every default)."""
        return {}

    @abstractmethod
    def _ask(self) -> np.ndarray:
        """Candidates (P, n) in normalised coordinates, inside the bounds."""

    def _evaluate(self, objective: CountingObjective, X: np.ndarray) -> Evaluation:
        """The Evaluation of the rows :meth:`_evaluated` returns (all of X unless a plugin says otherwise).
        Time the optimizer itself spends inside ``_ask`` / ``_evaluate`` (a model fitted while asking
        or between true evaluations) is added to ``self.own_s``: it is moved from eval_s to update_s."""
        return objective.evaluate_detailed(X)

    def _evaluated(self, X: np.ndarray) -> np.ndarray:
        """The rows of X that were truly evaluated, in the order of the Evaluation (default: all of X;
        a surrogate-assisted plugin evaluates only part of its population)."""
        return X

    @abstractmethod
    def _tell(self, X: np.ndarray, evaluation: Evaluation) -> None:
        """Update the search state from the evaluated candidates."""

    @property
    @abstractmethod
    def sampling_mean(self) -> np.ndarray:
        """(n,) normalised mean the current generation was sampled around (feasible)."""

    @property
    @abstractmethod
    def step_size(self) -> float:
        """Scalar step size for the records."""
