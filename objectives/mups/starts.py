"""The start-averaged MUPS objective (``objective.starts``): f(d) = (1/K) Σ_j f(d; z₀ + δ_j), the mean
cost of K rollouts of each design from K fixed initial hip heights z₀ + δ_j, δ_j evenly spaced over
[−height, +height] (K = 1: δ = 0, exactly the facts' single start, §1.6).

Why: with one start the cost jumps where a small design change moves a foot-contact onset across a
physics step (the roughness and local noise of ``python -m mups_tools.policy_report``); K starts put
those jumps at K different designs, so each is K times smaller, and the surrogate gradient is the
mean of the K rows' gradients (the gradient of the mean). The offsets are the same for every design
and every call, so runs stay deterministic. Cost: K rollouts per design, in the same batch.

Averaging rule for a design's K rows: fitness, per-term totals, values and every gradient are means;
the design is flagged when any of its starts is (a fall in one start is a fall), and its reason is
the first flagged start's, with the start's index.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from objectives import validate
from objectives.base import Evaluation
from objectives.space import ConfigError


def offsets_from(starts: Mapping | None) -> tuple[float, ...]:
    """The offsets of an ``objective.starts`` mapping {count, height} (missing: one start)."""
    starts = dict(starts or {})
    bad = sorted(set(starts) - {"count", "height"})
    if bad:
        raise ConfigError(f"objective.starts: unknown key(s) {bad}; expected count, height")
    return start_offsets(starts.get("count", 1), starts.get("height", 0.0))


def start_offsets(count, height) -> tuple[float, ...]:
    """K initial-height offsets (m) evenly spaced over [−height, +height]; (0.0,) for K = 1."""
    K = validate.integer("objective.starts.count", count, minimum=1)
    h = validate.non_negative("objective.starts.height", height)
    return (0.0,) if K == 1 else tuple(float(v) for v in np.linspace(-h, h, K))


def expand(design: np.ndarray, offsets: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray | None]:
    """Rows (P·K, ...) of each design (physical or normalised) repeated K times (design-major) and their
    start offsets (P·K,) (None for the single facts start, so that path is unchanged)."""
    K = len(offsets)
    if K == 1 and offsets[0] == 0.0:
        return design, None
    return np.repeat(design, K, axis=0), np.tile(np.asarray(offsets, float), design.shape[0])


def _mean(a: np.ndarray, K: int) -> np.ndarray:
    a = np.asarray(a)
    return a.reshape(a.shape[0] // K, K, *a.shape[1:]).mean(axis=1)


def average_evaluation(ev: Evaluation, K: int) -> Evaluation:
    """The Evaluation of P designs from that of their P·K start rows (module doc)."""
    if K == 1:
        return ev
    flagged = np.asarray(ev.flagged).reshape(-1, K)
    reasons = []
    for p, row in enumerate(flagged):
        j = int(np.argmax(row)) if row.any() else -1
        reasons.append(f"{ev.reasons[p * K + j]} (start {j + 1} of {K})" if j >= 0 else "")
    return Evaluation(fitness=_mean(ev.fitness, K), flagged=flagged.any(axis=1),
                      terms={k: _mean(v, K) for k, v in ev.terms.items()}, reasons=reasons)


def average_pass(sp, K: int):
    """The surrogate.SurrogatePass of P designs from that of their P·K start rows (means)."""
    if K == 1:
        return sp
    mean_dict = lambda d: None if d is None else {k: _mean(v, K) for k, v in d.items()}
    return replace(sp, values=_mean(sp.values, K), grads=_mean(sp.grads, K), grad_paths=mean_dict(sp.grad_paths),
                   grad_terms=mean_dict(sp.grad_terms), grad_term_paths=mean_dict(sp.grad_term_paths),
                   terms=mean_dict(sp.terms) or {})


HELDOUT_STREAM = 0x4E1D  # the held-out starts' own random stream, apart from every other use of a seed
DEFAULT_HEIGHT = 0.01  # m: conf/objective/mups.yaml's starts.height, for records written before the key existed


def heldout_offsets(starts: Mapping | None, count: int, seed: int) -> tuple[float, ...]:
    """``count`` held-out start offsets (m) for an ``objective.starts`` mapping: drawn uniformly over
    [−height, +height] (the range the optimisation's starts span) from ``seed``, none equal to one of the
    optimisation's own offsets (:func:`offsets_from`). The same for every run of the config and seed."""
    used = offsets_from(starts)
    K = validate.integer("heldout_starts", count, minimum=1)
    h = validate.positive("objective.starts.height", dict(starts or {}).get("height", DEFAULT_HEIGHT))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), HELDOUT_STREAM]))
    out: list[float] = []
    while len(out) < K:
        v = float(rng.uniform(-h, h))
        if min(abs(v - u) for u in (*used, *out)) > 1e-9 * h:
            out.append(v)
    return tuple(out)
