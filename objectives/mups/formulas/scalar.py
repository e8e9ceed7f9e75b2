"""Scalar helpers the compiled forms of the formulas share (numba, numpy's semantics).

- :func:`fma`: fl(a·b + c) rounded once, the accumulation of OpenBLAS's dgemm kernels;
- :func:`np_max`, :func:`np_min`: numpy's maximum/minimum of a scalar and a constant (NaN propagates).

Written by hand: they are the building blocks the compiled forwards are written with.
"""
from __future__ import annotations

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

JIT = dict(nogil=True, error_model="numpy", cache=False)


@intrinsic
def fma(typingctx, a, b, c):
    """fl(a·b + c) rounded once (llvm.fma.f64): the accumulation OpenBLAS's dgemm kernels use, so a
    dot product written with it gives numpy's ``x @ W`` bit for bit for batches of ≥ 2 rows here
    (tests/test_compiled.py)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d, d, d]), "llvm.fma.f64")
        return builder.call(fn, args)

    return sig, codegen


@njit(**JIT)
def np_max(x, c):
    """np.maximum(x, c) for a scalar: NaN propagates."""
    return c if x < c else x


@njit(**JIT)
def np_min(x, c):
    """np.minimum(x, c) for a scalar: NaN propagates."""
    return c if x > c else x
