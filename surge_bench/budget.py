"""A run's budget in objective evaluations (the top-level ``budget`` key) and the generations it buys.

An evaluation is one rollout of the true objective: each candidate a generation evaluates and each
surrogate call (one rollout gives its value and gradient: SurGE's and Guided ES's at the mean, GD's
at its design, where that rollout is also the generation's one candidate). This is what
:class:`optimizers.base.CountingObjective` counts and generations.csv ``evaluations`` sums; the
``record.gradient_check`` columns and ``f_x0`` stay outside it. Every method spends the same
number per generation, :attr:`optimizers.base.Optimizer.evaluations_per_generation` (e), so a
budget B buys G = ⌊B / e⌋ whole generations: the run stops after the last whole generation that
fits, spends G · e ≤ B and leaves B − G · e ≤ e − 1 unused (GD, e = 1: none). A method whose
spend per generation varies between e_min and e (lq-CMA-ES: 1 to popsize true evaluations,
:attr:`optimizers.base.Optimizer.min_evaluations_per_generation`) gets ⌊B / e_min⌋ generations as a
bound and stops before the first generation that could overrun B (spent + e > B): it spends
B − e + 1 to B, and summary.json's ``generations`` is the generations it ran. ``budget: null``
(the default) leaves ``generations`` in charge.
"""
from __future__ import annotations

from objectives.space import ConfigError


def check_budget(value) -> None:
    """ConfigError naming ``budget`` unless it is null or an integer >= 1."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"budget: must be null (generations decide) or an integer >= 1 "
                          f"(objective evaluations), got {value!r}")


def open_ended(optimizer) -> bool:
    """Whether the optimizer's spend per generation varies (the budget, not the generations, stops it)."""
    return int(optimizer.min_evaluations_per_generation) < int(optimizer.evaluations_per_generation)


def next_overruns(spent: int, budget: int, optimizer) -> bool:
    """Whether a generation of an open-ended optimizer could take ``spent`` beyond ``budget``."""
    return spent + int(optimizer.evaluations_per_generation) > budget


def budget_generations(budget: int, optimizer) -> int:
    """Whole generations of ``optimizer`` that fit in ``budget`` evaluations (ConfigError when none does);
    for an open-ended optimizer the bound ⌊budget / e_min⌋ (the run stops at :func:`next_overruns`)."""
    per_generation = int(optimizer.evaluations_per_generation)
    if open_ended(optimizer) and budget >= per_generation:
        return budget // int(optimizer.min_evaluations_per_generation)
    generations = budget // per_generation
    if generations < 1:
        raise ConfigError(f"budget: {budget} evaluations buy no generation of optimizer '{optimizer.name}' "
                          f"({per_generation} evaluations per generation); allowed: an integer >= {per_generation}")
    return generations
