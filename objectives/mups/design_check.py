"""Designs a MUPS objective cannot evaluate, found before any rollout, flagged per candidate.

A candidate with a non-finite value, one outside the objective's box, or (``mups_leg``) one whose
morphology MuJoCo's ``MjSpec`` cannot compile is flagged (``reason`` says which) and given the
objective's ``diverged_penalty``; the batch's other candidates are evaluated as usual, so a batch
without such a candidate takes exactly the path it always took (records unchanged).
"""
from __future__ import annotations

import numpy as np

from objectives.base import Evaluation

#: slack of the box test in normalised units (the optimizers' candidates lie in the box up to rounding)
BOX_SLACK = 1e-9


def problems(objective, X: np.ndarray) -> list[str]:
    """Per row of normalised designs X (P, n): why it cannot be evaluated ("" when it can)."""
    space = objective.space
    names = list(space.names)
    lower, upper = space.to_physical(space.lower), space.to_physical(space.upper)
    out = []
    for x in np.asarray(X, dtype=float):
        if not np.all(np.isfinite(x)):
            bad = [f"{n} = {v}" for n, v in zip(names, x) if not np.isfinite(v)]
            out.append(f"non-finite design ({', '.join(bad)})")
            continue
        outside = np.flatnonzero((x < space.lower - BOX_SLACK) | (x > space.upper + BOX_SLACK))
        if outside.size:
            i = int(outside[0])
            out.append(f"outside the box: {names[i]} = {space.to_physical(x)[i]:.6g} not in "
                       f"[{lower[i]:.6g}, {upper[i]:.6g}]")
            continue
        out.append(_morphology_problem(objective, x))
    return out


def _morphology_problem(objective, x: np.ndarray) -> str:
    """Why MjSpec cannot compile the design's model ("" when it can, or the problem has one model)."""
    if getattr(objective, "leg_models", None) is None:
        return ""
    design = objective.model.physical(x[None])[0]
    try:
        objective.leg_models.model(design[objective.parameters.morphology])
    except Exception as exc:  # noqa: BLE001 - MuJoCo's compiler says what is wrong (ValueError)
        return f"invalid morphology: {' '.join(str(exc).split())}"
    return ""


def evaluate_valid(objective, X: np.ndarray, evaluate) -> Evaluation:
    """``evaluate(X)`` over the candidates of X that can be evaluated; the others flagged, penalised."""
    reasons = problems(objective, X)
    if not any(reasons):
        return evaluate(X)
    good = np.array([not r for r in reasons])
    P = X.shape[0]
    fitness = np.full(P, float(objective.penalty))
    terms = {k: np.zeros(P) for k in objective.cost_terms}
    flagged = np.ones(P, bool)
    if good.any():
        ev = evaluate(X[good])
        fitness[good], flagged[good] = ev.fitness, ev.flagged
        for k, v in ev.terms.items():
            terms.setdefault(k, np.zeros(P))[good] = v
        it = iter(ev.reasons)
        reasons = [r if r else next(it) for r in reasons]
    return Evaluation(fitness=fitness, flagged=flagged, terms=terms, reasons=reasons)


def start_in_box(names, x0, lower, upper, nominal) -> None:
    """Refuse (ConfigError naming ``objective.x0_physical``, physical values) a start outside the box;
    x0, lower, upper normalised, with :class:`objectives.space.DesignSpace`'s rounding slack."""
    from objectives.space import ConfigError

    tol = 1e-9 * np.maximum(1.0, np.abs(x0))
    out = np.flatnonzero((x0 < lower - tol) | (x0 > upper + tol))
    if out.size:
        i = int(out[0])
        raise ConfigError(f"objective.x0_physical: start point outside the bounds; '{names[i]}' = {x0[i] * nominal[i]:.6g} "
                          f"not in [{lower[i] * nominal[i]:.6g}, {upper[i] * nominal[i]:.6g}] (physical units)")


def require_finite(objective, X: np.ndarray) -> None:
    """Refuse (ValueError) a surrogate call on a design with a non-finite value."""
    for p, x in enumerate(np.asarray(X, dtype=float)):
        if not np.all(np.isfinite(x)):
            bad = [f"{n} = {v}" for n, v in zip(objective.space.names, x) if not np.isfinite(v)]
            raise ValueError(f"surrogate: design {p} has non-finite values ({', '.join(bad)}); "
                             f"the surrogate takes finite normalised designs only")
