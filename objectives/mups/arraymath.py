"""One formula, two array libraries: numpy for the no-grad simulator path, torch for autograd.

Formulas shared by the simulator and the surrogate (spring torque, PD torque, policy laws) are
written once against the small namespace returned by :func:`xp_for`, so the numbers the
simulator applies and the numbers the surrogate differentiates are the same expression.

The numpy subset a formula keeps to, so that the simulator can compile it (:mod:`numpy_program`;
anything else makes it fall back to a per-step call, with a warning): element-wise ufunc calls
(arithmetic operators, the functions of this namespace, comparisons) on arrays of the inputs' batch
shape and Python/numpy scalars; ``xp.stack`` of such arrays along the last axis; ``xp.where``;
attribute access on dataclass inputs (``obs.q``) and basic slicing (``x[..., 0]``); and, for numpy
only (the learned policy's compiled step), ``x @ W`` with a constant matrix and ``np.concatenate``.
Not allowed: Python control flow on array values (``if x > 0``), reductions (``sum``, ``max`` over
an axis), fancy indexing, in-place writes, conversions (``float(x)``, ``np.asarray(x)``).
"""
from __future__ import annotations

import numpy as np

try:  # torch is a hard dependency of the project, but keep numpy-only use importable
    import torch
    import torch.nn.functional as F
except ImportError:  # pragma: no cover
    torch = None


class NumpyMath:
    name = "numpy"
    pi = np.pi
    # staticmethod: numpy 2's dispatcher objects (np.where) would otherwise bind as methods
    sin, cos, tan, sqrt, exp, log1p, tanh = (staticmethod(f) for f in (np.sin, np.cos, np.tan, np.sqrt, np.exp,
                                                                        np.log1p, np.tanh))
    arcsin, arctan2, abs, sign = (staticmethod(f) for f in (np.arcsin, np.arctan2, np.abs, np.sign))
    where, maximum, minimum = (staticmethod(f) for f in (np.where, np.maximum, np.minimum))
    stack = staticmethod(lambda xs, axis=-1: np.stack(xs, axis=axis))

    @staticmethod
    def clip(x, lo, hi):
        return np.clip(x, lo, hi)

    @staticmethod
    def softplus(z, beta: float = 1.0, threshold: float = 20.0):
        """torch.nn.functional.softplus semantics: (1/beta) log(1 + e^(beta z)), linear past threshold."""
        bz = beta * z
        return np.where(bz > threshold, z, np.log1p(np.exp(np.minimum(bz, threshold))) / beta)

    @staticmethod
    def asarray(x, like=None):
        return np.asarray(x, dtype=float)


class TorchMath:
    name = "torch"
    pi = np.pi

    def __getattr__(self, item):  # sin, cos, sqrt, exp, log1p, tanh, abs, sign, where, maximum, minimum
        return getattr(torch, item)

    @staticmethod
    def maximum(a, b):
        """torch.maximum that also takes a Python scalar on either side (as np.maximum does)."""
        return _elementwise_bound(a, b, torch.maximum, "min")

    @staticmethod
    def minimum(a, b):
        return _elementwise_bound(a, b, torch.minimum, "max")

    arcsin = staticmethod(lambda x: torch.asin(x))
    arctan2 = staticmethod(lambda y, x: torch.atan2(y, x))
    stack = staticmethod(lambda xs, axis=-1: torch.stack(xs, dim=axis))

    @staticmethod
    def clip(x, lo, hi):
        return torch.clamp(x, lo, hi)

    @staticmethod
    def softplus(z, beta: float = 1.0, threshold: float = 20.0):
        return F.softplus(z, beta=beta, threshold=threshold)

    @staticmethod
    def asarray(x, like=None):
        dtype = like.dtype if like is not None else torch.float64
        return torch.as_tensor(x, dtype=dtype)


def _elementwise_bound(a, b, tensor_op, clamp_side: str):
    """tensor_op(a, b) for two tensors; a clamp against the scalar when one side is a Python number."""
    if not isinstance(b, torch.Tensor):
        return torch.clamp(a, **{clamp_side: b})
    if not isinstance(a, torch.Tensor):
        return torch.clamp(b, **{clamp_side: a})
    return tensor_op(a, b)


NUMPY = NumpyMath()
TORCH = TorchMath()


def xp_for(*arrays):
    """The namespace matching the inputs: torch if any input is a tensor, else numpy."""
    if torch is not None and any(isinstance(a, torch.Tensor) for a in arrays):
        return TORCH
    return NUMPY
