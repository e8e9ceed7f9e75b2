"""The result of one surrogate pass (:func:`surrogate.surrogate_pass`), whichever way it was computed: the
torch pass (:mod:`surrogate`) or the compiled adjoint (:mod:`surrogate_adjoint`)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SurrogatePass:
    """Result of :func:`surrogate.surrogate_pass` for P designs (numpy); ``terms``: the per-term totals (P,)."""

    values: np.ndarray  # (P,) surrogate value = the true objective (state alignment)
    grads: np.ndarray  # (P, n) ∂/∂x, normalised active parameters
    grad_paths: dict[str, np.ndarray]  # {'spring', 'policy'}: (P, n) each; they sum to grads
    grad_terms: dict[str, np.ndarray] | None = None  # {term: (P, n)} for non-zero-weight terms (detail)
    grad_term_paths: dict[str, np.ndarray] | None = None  # {'<term>/<path>': (P, n)} (detail)
    terms: dict[str, np.ndarray] = field(default_factory=dict)  # per-term totals (P,) of the pass
    diagnostics: dict = field(default_factory=dict)  # scalar checks (action recomputation error, ...)

    def row(self, p: int) -> dict:
        """The info dict of design p, as SurrogateResult.info carries it."""
        info = {"grad_paths": {k: v[p].copy() for k, v in self.grad_paths.items()}}
        if self.grad_terms is not None:
            info["grad_terms"] = {k: v[p].copy() for k, v in self.grad_terms.items()}
            info["grad_term_paths"] = {k: v[p].copy() for k, v in self.grad_term_paths.items()}
        info.update(self.diagnostics)
        return info
