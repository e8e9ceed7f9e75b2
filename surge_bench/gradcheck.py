"""Surrogate-gradient quality: the surrogate gradient against a central finite difference of the
TRUE objective, at given designs.

Reported per design: cosine similarity and norm ratio ‖ĝ‖/‖g_FD‖ for the whole gradient, per cost
term (when the objective reports per-term totals and its surrogate reports per-term gradients in
``info['grad_terms']``) and per path (``info['grad_paths']``, e.g. through the spring into the
dynamics vs through the policy's design input; each path is compared with the FD of the total).
The FD step is ``step`` in normalised units, one-sided where the box edge is closer than a step.
"""
from __future__ import annotations

import numpy as np

from objectives.base import Objective
from objectives.vectors import cosine

__all__ = ["cosine", "norm_ratio", "fd_true_gradients", "gradient_check"]


def norm_ratio(a: np.ndarray, b: np.ndarray) -> float:
    """‖a‖ / ‖b‖, NaN when b is zero."""
    nb = float(np.linalg.norm(b))
    return float(np.linalg.norm(a) / nb) if nb > 0 else float("nan")


def fd_true_gradients(objective: Objective, X: np.ndarray, step: float) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Central FD of the true objective and of each reported term at every row of X: (P, n), {term: (P, n)}.

    All 2n probes of all P designs go through one batched ``evaluate_detailed`` call.
    """
    space = objective.space
    X = space.check_batch(X)
    P, n = X.shape
    hi = np.repeat(X[:, None, :], n, axis=1)
    lo = hi.copy()
    idx = np.arange(n)
    hi[:, idx, idx] += step
    lo[:, idx, idx] -= step
    hi, lo = space.clip(hi), space.clip(lo)
    ev = objective.evaluate_detailed(np.concatenate([hi.reshape(-1, n), lo.reshape(-1, n)]))
    width = (hi[:, idx, idx] - lo[:, idx, idx])

    def fd(values: np.ndarray) -> np.ndarray:
        v_hi, v_lo = values[: P * n].reshape(P, n), values[P * n:].reshape(P, n)
        return (v_hi - v_lo) / width

    return fd(ev.fitness), {t: fd(v) for t, v in ev.terms.items()}


def gradient_check(objective: Objective, X: np.ndarray, step: float = 0.02) -> list[dict]:
    """One dict per design: cos and norm ratio of the surrogate vs FD(true), whole / per term / per path."""
    X = objective.space.check_batch(X)
    g_fd, terms_fd = fd_true_gradients(objective, X, step)
    rows = []
    for p, x in enumerate(X):
        res = objective.surrogate_detailed(x)
        g = np.asarray(res.grad, dtype=float)
        row = {"cos": cosine(g, g_fd[p]), "norm_ratio": norm_ratio(g, g_fd[p]),
               "fd_norm": float(np.linalg.norm(g_fd[p])), "ad_norm": float(np.linalg.norm(g))}
        for term, g_term in res.info.get("grad_terms", {}).items():
            if term in terms_fd:
                row[f"cos_{term}"] = cosine(np.asarray(g_term), terms_fd[term][p])
                row[f"norm_ratio_{term}"] = norm_ratio(np.asarray(g_term), terms_fd[term][p])
        for path, g_path in res.info.get("grad_paths", {}).items():
            row[f"cos_path_{path}"] = cosine(np.asarray(g_path), g_fd[p])
            row[f"share_path_{path}"] = norm_ratio(np.asarray(g_path), g)
        rows.append(row)
    return rows
