"""Cosine similarity, the one home of the formula cos∠(a, b) = a·b / (‖a‖ ‖b‖).

Used wherever a surrogate gradient is compared with another gradient: the synthetic objectives'
``info['cosine']`` (surrogate vs exact gradient), the gradient check and the gradient-quality
tool (surrogate vs finite differences), the analysis' gradient-field figure. A zero, missing or
non-finite norm gives NaN (there is no direction to compare), never a division warning.
"""
from __future__ import annotations

import numpy as np


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    """cos∠(a, b) of two vectors (NaN where either norm is 0 or the norms are not finite)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0 or not np.isfinite(na * nb):
        return float("nan")
    return float(a @ b / (na * nb))


def cosine_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise :func:`cosine` of two (P, n) arrays: (P,)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    denom = np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1)
    ok = np.isfinite(denom) & (denom > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(ok, (a * b).sum(axis=1) / np.where(ok, denom, 1.0), np.nan)
