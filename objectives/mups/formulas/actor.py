"""The learned policy's actor (facts §9.3): the privileged encoder and the ELU body, in its forms.

- torch: :class:`PrivilegedActor` (with :func:`mlp`), the trained module itself: rsl-rl builds it for
  training by the name ``objectives.mups.learned.networks:PrivilegedActor`` (that module hands it on), the
  checkpoints hold its state dict and the other forms read its weights;
- numpy: :class:`NumpyActor` (and :func:`elu`), the simulator's Python loop and the tracer's input;
- the scalar compiled forward: :func:`learned_kernel` (the actor's step for the control loop in MuJoCo's C
  threads, :func:`dense_layer` its layers, :func:`expm1_nonpositive` its ELU), the numpy form's operations
  in the same order (``tests/test_compiled.py``: bit for bit);
- the compiled adjoint: :func:`back` (a layer's vector-Jacobian product through the ELU), :func:`affine` and
  :func:`encode` (the encoder's activations), for the compiled surrogate pass (``tests/test_surrogate_adjoint.py``
  against the torch pass to 1e-11; ``tests/test_formulas.py``: :func:`back` against autograd).
All written by hand: numba compiles neither torch nor :mod:`arraymath` and has no automatic differentiation.
"""
from __future__ import annotations

import functools
import math
import struct

import numpy as np
import torch
from numba import njit
from torch import nn

from objectives.mups import constants as C
from objectives.mups import numba_cache
from objectives.mups.formulas import watch
from objectives.mups.formulas.frame import (
    ANG_VEL_SCALE,
    COMMAND_SCALE,
    DOF_VEL_SCALE,
    FRAME_SIZE,
    LIN_VEL_SCALE,
    OBS_CLIP,
    PRIVILEGED_SIZE,
)
from objectives.mups.formulas.scalar import fma, np_max, np_min

watch(__file__)
JIT = dict(nogil=True, error_model="numpy", cache=False)  # the kernel: a closure over one checkpoint's weights


LATENT_SIZE = 10
ESTIMATE_SIZE = 1


def mlp(sizes: list[int], last_activation: bool = False) -> nn.Sequential:
    """Linear layers of the given sizes with ELU between them (and after the last if asked)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_activation:
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


class PrivilegedActor(nn.Module):
    """Mean action of [frame | privileged] inputs (..., 34) → (..., output_dim)."""

    def __init__(self, input_dim: int, output_dim: int, hidden_dims=(128, 64, 32), encoder_dims=(64, 20)):
        super().__init__()
        if input_dim < FRAME_SIZE + PRIVILEGED_SIZE:
            raise ValueError(f"PrivilegedActor expects {FRAME_SIZE} + {PRIVILEGED_SIZE} (+ morphology) inputs, got {input_dim}")
        self.privileged_size = input_dim - FRAME_SIZE  # 13, or 13 + 4 with mups_leg's morphology (frame.privileged)
        self.encoder = mlp([self.privileged_size, *encoder_dims, LATENT_SIZE])
        self.body = mlp([FRAME_SIZE + LATENT_SIZE + ESTIMATE_SIZE, *hidden_dims], last_activation=True)
        self.output_layer = nn.Linear(hidden_dims[-1], output_dim)
        with torch.no_grad():  # small initial actions, as a fresh PPO policy (and a clean start for cloning)
            self.output_layer.weight.mul_(0.01)
            self.output_layer.bias.zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        frame, priv = x[..., :FRAME_SIZE], x[..., FRAME_SIZE:]
        latent = self.encoder(priv)
        estimate = torch.zeros_like(frame[..., :ESTIMATE_SIZE])
        return self.output_layer(self.body(torch.cat([frame, latent, estimate], dim=-1)))


def elu(x):
    """ELU(x) = max(x, 0) + expm1(min(x, 0)) (facts §9.3), computed as max(x, expm1(min(x, 0))): three
    ufunc calls instead of four and the same value bit for bit (for x ≥ 0 the second argument is
    expm1(0) = 0; for x < 0 expm1(x) > x, e^x − 1 − x ≈ x²/2, and rounding to nearest keeps
    fl(expm1(x)) ≥ x; tested over 10⁷ values from 1e−320 to 1e3, subnormals, ±0, ±inf and NaN)."""
    return np.maximum(x, np.expm1(np.minimum(x, 0.0)))


class NumpyActor:
    """The privileged encoder and the actor of :class:`networks.PrivilegedActor` in numpy float64 (same
    weights), as expressions: plain arrays in, plain arrays out, and traceable by the simulator's
    compiler (:func:`learned.acceleration.compiled_step`)."""

    def __init__(self, actor: torch.nn.Module):
        lin = lambda seq: [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                           for m in seq if isinstance(m, torch.nn.Linear)]
        self.encoder, self.body = lin(actor.encoder), lin(actor.body)
        self.out = (actor.output_layer.weight.detach().numpy().T.copy(), actor.output_layer.bias.detach().numpy().copy())

    def latent(self, priv):
        """The privileged encoder's latent (..., 10) of privileged vectors (..., 13)."""
        x = priv
        for i, (w, b) in enumerate(self.encoder):
            x = x @ w + b
            if i < len(self.encoder) - 1:
                x = elu(x)
        return x

    def action(self, x):
        """The actor's mean action (P, 2) of inputs [frame | latent | estimate 0] (P, 32)."""
        for w, b in self.body:
            x = elu(x @ w + b)
        return x @ self.out[0] + self.out[1]


# --- expm1 of x <= 0 without a branch (the learned actor's ELU) ------------------------------------
#
# expm1(x) for x ≤ 0 as straight-line code (no branch), for the learned actor's ELU in the C loop (issue 20).
#
# The compiled actor's ELU is expm1 of the hidden units that are not > 0, about 110 calls per control step
# (facts §9.3: ELU(y) = y for y > 0, eʸ − 1 otherwise). Each call to the C library costs about as much as
# the rest of the ELU's unit, and a call cannot be vectorised. :func:`expm1_nonpositive` is the same
# function as arithmetic that LLVM vectorises over a layer's units: fdlibm's ``s_expm1.c`` algorithm (the
# one glibc ships: argument reduction k = round(x / ln 2) split in ln2_hi + ln2_lo, the rational
# approximation with Q1..Q5 evaluated as glibc's ``sysdeps/ieee754/dbl-64/s_expm1.c`` does (R1 + h²R2 +
# h⁴R3), the reconstruction for k = 0, −1 and k ≤ −2), with a fused multiply-add exactly where glibc's
# x86-64 build for CPUs with FMA (the variant its ``expm1`` IFUNC selects on such CPUs) fuses, so that it
# returns that function's bits. The branches of the C code become selects: every path is computed and
# the one the C code would take is kept.
#
# Why not just trust it: the C library's ``expm1`` is picked at load time among builds for different
# CPUs, and another C library or build can round differently. So the compiled actor uses this copy only
# where it returns the process's own ``expm1`` bit for bit on a check set (:func:`check_set`, ≈ 278 k
# arguments over every path, both sides of every threshold and of every change of k to within a few
# hundred to a few thousand ulps, zeros, subnormals, −inf and NaN); anywhere else it calls the C library as before
# (:func:`dense_layer`). Records are the same either way on a machine where the check
# passes (``scripts/check_identical_records.py``).


def _double(bits: int) -> float:
    return struct.unpack("<d", struct.pack("<Q", bits))[0]


# |x| below these: the C code's tests on the high word of |x| (hx <= 0x3c8fffff, 0x3fd62e42, 0x3ff0a2b1,
# 0x40436879), as doubles whose high word is one more and low word zero
_TINY = _double(0x3C90000000000000)  # 2^-54: expm1(x) = x
_NO_REDUCTION = _double(0x3FD62E4300000000)  # ≈ ½ ln 2: k = 0
_K_MINUS_ONE = _double(0x3FF0A2B200000000)  # ≈ 1.5 ln 2: k = −1
_SATURATED = _double(0x4043687A00000000)  # ≈ 56 ln 2: expm1(x) = −1 for x ≤ −this
_INVLN2 = _double(0x3FF71547652B82FE)
_LN2_HI, _LN2_LO = _double(0x3FE62E42FEE00000), _double(0x3DEA39EF35793C76)
_Q1, _Q2, _Q3 = _double(0xBFA11111111110F4), _double(0x3F5A01A019FE5585), _double(0xBF14CE199EAADBB7)
_Q4, _Q5 = _double(0x3ED0CFCA86E65239), _double(0xBE8AFDB76E09C32D)


@njit(nogil=True, error_model="numpy", cache=True, inline="always")
def expm1_nonpositive(x):
    """expm1(x) of x ≤ 0 (or NaN), without a branch: the C code's three reductions and reconstructions
    all computed, the one for x's range kept (the comment above)."""
    a = -x
    near = a < _NO_REDUCTION  # k = 0
    mid = a < _K_MINUS_ONE  # k = −1
    k_far = int(max(x * _INVLN2 - 0.5, -64.0))  # (int)(x/ln2 − ½): truncation, as the C cast; clamped
    k = 0 if near else (-1 if mid else k_far)
    t = float(k)
    hi = x if near else (x + _LN2_HI if mid else fma(-t, _LN2_HI, x))
    lo = 0.0 if near else (-_LN2_LO if mid else t * _LN2_LO)
    xr = hi - lo
    c = (hi - xr) - lo
    hfx = xr * 0.5
    hxs = xr * hfx
    r1 = fma(hxs * hxs * (hxs * hxs), fma(hxs, _Q5, _Q4), fma(hxs * hxs, fma(hxs, _Q3, _Q2), fma(hxs, _Q1, 1.0)))
    t3 = fma(-r1, hfx, 3.0)
    e = ((r1 - t3) / fma(-xr, t3, 6.0)) * hxs
    at_zero = xr - fma(e, xr, -hxs)  # k = 0
    e = fma(e - c, xr, -c) - hxs
    at_minus_one = fma(xr - e, 0.5, -0.5)  # k = −1
    m = -k  # k ≤ −2: (1 − (e − x)) · 2^k − 1, 2^k from the bits of −k (exact products of powers of two)
    p = (2.0 ** -32 if m & 32 else 1.0) * (2.0 ** -16 if m & 16 else 1.0)
    p = p * ((2.0 ** -8 if m & 8 else 1.0) * (2.0 ** -4 if m & 4 else 1.0))
    p = p * ((2.0 ** -2 if m & 2 else 1.0) * (0.5 if m & 1 else 1.0))
    far = (1.0 - (e - xr)) * p - 1.0
    r = at_zero if near else (at_minus_one if mid else far)
    r = x if a < _TINY else r
    return -1.0 if a >= _SATURATED else r  # NaN fails every test above and stays NaN through ``far``


@njit(nogil=True, error_model="numpy", cache=True)
def _mismatches(xs) -> int:
    """How many of xs (all ≤ 0 or NaN) :func:`expm1_nonpositive` and the C library's expm1 disagree on
    (bits; any NaN equals any NaN)."""
    n = 0
    for i in range(xs.shape[0]):
        a, b = expm1_nonpositive(xs[i]), math.expm1(xs[i])
        if a != b and not (a != a and b != b):
            n += 1
        elif a == 0.0 and math.copysign(1.0, a) != math.copysign(1.0, b):
            n += 1
    return n


def check_set(seed: int = 0, n: int = 60_000) -> np.ndarray:
    """Arguments ≤ 0 over every path of the C code: uniform in each range, log-uniform from 1e-300 to
    800, ±2000 ulps around each of the C code's thresholds, ±200 ulps around each (m + ½) ln 2, m = 1..56
    (where k = (int)(x/ln 2 − ½) changes), and the special values (≈ 278 k in all)."""
    rng = np.random.default_rng(seed)
    parts = [-rng.uniform(0.0, _NO_REDUCTION, n), -rng.uniform(_NO_REDUCTION, _K_MINUS_ONE, n),
             -rng.uniform(_K_MINUS_ONE, _SATURATED, n), -np.exp(rng.uniform(np.log(1e-300), np.log(800.0), n))]
    for edge in (_TINY, _NO_REDUCTION, _K_MINUS_ONE, _SATURATED):
        parts.append(-edge * (1.0 + np.arange(-2000, 2001) * 2.0 ** -52))
    for m in range(1, 57):
        parts.append(-(m + 0.5) * math.log(2.0) * (1.0 + np.arange(-200, 201) * 2.0 ** -52))
    parts.append(np.array([0.0, -0.0, -np.inf, np.nan, -5e-324, -1e-310, -2.2250738585072014e-308, -709.8,
                           -1e308, -np.finfo(float).max]))
    return np.concatenate(parts)


@functools.cache
def matches_libm() -> bool:
    """Whether :func:`expm1_nonpositive` returns this process's C library expm1 bit for bit on
    :func:`check_set` (once per process, a few milliseconds once numba's cache holds both loops)."""
    return _mismatches(check_set()) == 0


@njit(nogil=True, error_model="numpy", cache=True)
def dense_layer(aux, src, n_src, dst, W, b, elu, neg):
    """aux[dst:dst+n] = ELU?(aux[src:src+n_src] @ W + b), each output's sum an FMA chain over the inputs in
    order (:func:`fma`: numpy's gemm here). Inputs i outer, outputs j inner (independent chains, contiguous
    in W's row), eight inputs per pass over the outputs (the same chains, an eighth of the accumulator
    loads and stores).

    ``W`` may be float32 (:func:`weight_storage`): each weight is widened to float64 exactly before its
    FMA, so the sums are the float64 weights' bit for bit with half the bytes to read (the 32 -> 128 ->
    64 -> 32 body's 112 KB of float64 weights do not fit the 48 KB L1 cache here).

    ``elu`` (:data:`ELU_NONE`, :data:`ELU_LIBM`, :data:`ELU_INLINE`; the kernel's choice is :func:`elu_mode`):
    ELU(y) = max(y, expm1(min(y, 0))), the same bits either way. ELU_INLINE computes it for every unit in
    one vectorised loop with :func:`expm1_nonpositive`, used where that returns the C library's expm1 bit
    for bit. ELU_LIBM calls the C library's ``expm1`` for the units that are not > 0 only (for y > 0 the
    ELU is y: expm1(0) = 0 < y). Which units those are, and how negative, changes from step to step, and a
    mispredicted branch costs about as much as the call, so a first pass sorts the units without a branch
    into three index lists in ``aux[neg:neg+3n]`` (float64, exact) by the path fdlibm's expm1 takes for
    them: |y| ≤ ½ ln 2 (no argument reduction), ½ ln 2 < |y| < 1.5 ln 2 (k = −1) and beyond (k ≤ −2); NaN
    goes with the first. A second pass calls ``expm1`` on each list in turn.

    On the recorded inputs of a 16-design evaluate (``python scripts/actor_layer_timing.py``) the learned
    kernel's step is 0.97-1.07 µs with ELU_INLINE, against 1.65-1.71 µs at 1cf040f (the index lists and
    the C library's calls; 2.01-2.02 µs at 55fa021: float64 weights, four inputs per pass, a branch per
    unit); its three layers 0.91-0.96 µs with the ELU and 0.64-0.71 µs without.

    It takes the weights as arguments and reads no closure, so numba caches it on disk (``cache=True``):
    written inside :func:`learned_kernel`, the same loop cost every process 1 s more of compile (2.0 -> 3.1 s)."""
    n = W.shape[1]
    out = aux[dst:dst + n]  # views: indices from 0 let LLVM vectorise the loops over the outputs
    x = aux[src:src + n_src]
    lists = aux[neg:neg + 3 * n]
    for j in range(n):
        out[j] = 0.0
    i = 0
    while i + 8 <= n_src:
        x0, x1, x2, x3 = x[i], x[i + 1], x[i + 2], x[i + 3]
        x4, x5, x6, x7 = x[i + 4], x[i + 5], x[i + 6], x[i + 7]
        w0, w1, w2, w3 = W[i], W[i + 1], W[i + 2], W[i + 3]
        w4, w5, w6, w7 = W[i + 4], W[i + 5], W[i + 6], W[i + 7]
        for j in range(n):
            acc = fma(x1, np.float64(w1[j]), fma(x0, np.float64(w0[j]), out[j]))
            acc = fma(x3, np.float64(w3[j]), fma(x2, np.float64(w2[j]), acc))
            acc = fma(x5, np.float64(w5[j]), fma(x4, np.float64(w4[j]), acc))
            out[j] = fma(x7, np.float64(w7[j]), fma(x6, np.float64(w6[j]), acc))
        i += 8
    while i < n_src:
        xi = x[i]
        wi = W[i]
        for j in range(n):
            out[j] = fma(xi, np.float64(wi[j]), out[j])
        i += 1
    if elu == ELU_INLINE:  # bias and ELU in one loop over the units, vectorised (expm1_nonpositive)
        for j in range(n):
            y = out[j] + b[j]
            out[j] = np_max(y, expm1_nonpositive(np_min(y, 0.0)))
        return
    if elu == ELU_NONE:
        for j in range(n):
            out[j] = out[j] + b[j]
        return
    m0 = m1 = m2 = 0  # ELU_LIBM: the C library's expm1 on the units not > 0, sorted by its path
    for j in range(n):
        y = out[j] + b[j]
        out[j] = y
        lists[m0] = j
        lists[n + m1] = j
        lists[2 * n + m2] = j
        beyond_half = 1 if -y >= _NO_REDUCTION else 0  # the C code's own thresholds (above)
        beyond_one_and_half = 1 if -y >= _K_MINUS_ONE else 0
        m0 += (0 if y > 0.0 else 1) - beyond_half  # NaN counts here: its ELU is NaN, as numpy's
        m1 += beyond_half - beyond_one_and_half
        m2 += beyond_one_and_half
    for g in range(3):
        m = m0 if g == 0 else (m1 if g == 1 else m2)
        for k in range(m):
            j = int(lists[g * n + k])
            y = out[j]
            out[j] = np_max(y, math.expm1(np_min(y, 0.0)))


ELU_NONE, ELU_LIBM, ELU_INLINE = 0, 1, 2  # dense_layer's ``elu``: none, the C library's expm1, expm1_nonpositive


def elu_mode() -> int:
    """The ELU the compiled actor uses in this process: :func:`expm1_nonpositive` where it returns the C
    library's expm1 bit for bit (:func:`matches_libm`), the C library's calls elsewhere."""
    return ELU_INLINE if matches_libm() else ELU_LIBM


def weight_storage(w) -> np.ndarray:
    """A layer's weights as the compiled actor stores them: float32 where every weight is a float32 value
    (a checkpoint trained in float32: the shipped ones), else float64. Widening float32 to float64 is exact,
    so :func:`dense_layer` computes the same float64 sums either way."""
    w64 = np.ascontiguousarray(w, dtype=np.float64)
    w32 = w64.astype(np.float32)
    return np.ascontiguousarray(w32) if np.array_equal(w32.astype(np.float64), w64) else w64


def learned_layout(n_in: int, widths: list, latent_size: int) -> tuple[int, ...]:
    """The learned kernel's aux row: offsets of the actor's input (n_in), its three hidden layers'
    activations and the ELU's index lists (each as long as the widest layer), and the row's width."""
    n0, n1, n2 = widths[:3]
    s_in = latent_size
    s0 = s_in + n_in
    s1 = s0 + n0
    s2 = s1 + n1
    s_neg = s2 + n2
    return s_in, s0, s1, s2, s_neg, s_neg + 3 * max(n0, n1, n2)


def learned_kernel(body: list, out_layer: tuple, commands=(0.0, 0.0, 0.0), elu: int | None = None) -> tuple:
    """The actor step of :meth:`learned.policy.LearnedPolicy.step_actions` for one design, with the
    checkpoint's weights compiled in as constants (float32 storage of float32 values, :func:`weight_storage`;
    float64 arithmetic): the 21-value frame (:func:`formulas.frame.frame`,
    same operations, clipped to ±50), [frame | latent | 0], the ELU body and the output layer, each
    ``x @ W + b`` as an FMA chain over the inputs in order (numpy's gemm here, see :func:`fma`).
    ``commands`` (v_x, v_y, ω_yaw): the policy's constant command (frame entries 10–12), compiled in.
    ``elu``: the ELU's expm1 (:data:`ELU_LIBM` or :data:`ELU_INLINE`; None: :func:`elu_mode`), compiled in.

    Returns (kernel, aux width): the per-design row ``aux`` holds the latent (10, computed once per
    rollout by the numpy encoder itself, so it is the Python path's to the bit) then the scratch of
    the hidden layers and the ELU's index lists; the per-step row ``step`` holds the clock (sin 2πφ, cos 2πφ) of that step."""
    weights = tuple(weight_storage(w) for w, _ in body) + (weight_storage(out_layer[0]),)
    biases = tuple(np.ascontiguousarray(b, dtype=np.float64) for _, b in body) + (np.ascontiguousarray(out_layer[1]),)
    n_in = weights[0].shape[0]
    latent_size = n_in - FRAME_SIZE - 1
    widths = [w.shape[1] for w in weights]
    if len(weights) != 4 or weights[-1].shape[1] != 2:
        raise ValueError(f"the learned kernel expects 3 hidden layers and 2 outputs, got widths {widths}")
    w0, w1, w2, w3 = weights
    b0, b1, b2, b3 = biases
    n0, n1, n2 = widths[:3]
    s_in, s0, s1, s2, s_neg, aux_width = learned_layout(n_in, widths, latent_size)
    lin, ang, dof, clip = LIN_VEL_SCALE, ANG_VEL_SCALE, DOF_VEL_SCALE, OBS_CLIP
    c10, c11, c12 = (COMMAND_SCALE[i] * float(commands[i]) for i in range(3))
    q0_hip, q0_knee = C.Q0[0], C.Q0[1]
    elu = elu_mode() if elu is None else int(elu)

    @njit(**JIT)
    def action(q, v, x, d, aux, step, last, out):
        zero = d[0] * 0.0
        pitch, vx, vz = q[2], v[0], v[1]
        s = math.sin(pitch)
        c = math.cos(pitch)
        f = aux[s_in:s_in + n_in]
        f[0] = q[1]
        f[1] = lin * (vx * c - vz * s)
        f[2] = zero + 0.0
        f[3] = lin * (vx * s + vz * c)
        f[4] = zero + 0.0
        f[5] = ang * v[2]
        f[6] = zero + 0.0
        f[7] = s
        f[8] = zero + 0.0
        f[9] = -c
        f[10] = zero + c10
        f[11] = zero + c11
        f[12] = zero + c12
        f[13] = q[3] - q0_hip
        f[14] = q[4] - q0_knee
        f[15] = dof * v[3]
        f[16] = dof * v[4]
        f[17] = last[0]
        f[18] = last[1]
        f[19] = step[0]
        f[20] = step[1]
        for i in range(21):
            f[i] = np_min(np_max(f[i], -clip), clip)
        for i in range(latent_size):
            f[21 + i] = aux[i]
        f[21 + latent_size] = zero
        dense_layer(aux, s_in, n_in, s0, w0, b0, elu, s_neg)
        dense_layer(aux, s0, n0, s1, w1, b1, elu, s_neg)
        dense_layer(aux, s1, n1, s2, w2, b2, elu, s_neg)
        acc0 = acc1 = 0.0  # the two outputs' chains side by side (each still over the inputs in order)
        for i in range(n2):
            xi = aux[s2 + i]
            acc0 = fma(xi, np.float64(w3[i, 0]), acc0)
            acc1 = fma(xi, np.float64(w3[i, 1]), acc1)
        out[0] = acc0 + b3[0]
        out[1] = acc1 + b3[1]

    return action, aux_width


@njit(nogil=True, error_model="numpy", cache=True)
def affine(x, w, b, out):
    """out = x @ w + b (the encoder's layers; w (in, out))."""
    for j in range(w.shape[1]):
        out[j] = b[j]
    for i in range(w.shape[0]):
        for j in range(w.shape[1]):
            out[j] += x[i] * w[i, j]


@njit(nogil=True, error_model="numpy", cache=True)
def elu_slope(h):
    """ELU'(y) from the activation h = ELU(y): 1 where h > 0, h + 1 = e^y where h ≤ 0."""
    return 1.0 if h > 0.0 else h + 1.0


@njit(nogil=True, error_model="numpy", cache=True, fastmath={"contract"})
def back(wt, g_out, act, g_in):
    """g_in = (wtᵀ @ g_out) ⊙ ELU'(act): the gradient at a layer's input pre-activation, from the layer's
    weights stored (out, in) (torch's layout), so that the inner loop runs over independent inputs
    (vectorised; each input's sum in the order of the outputs, eight of them per pass over the inputs
    with fused multiply-adds, so g_in is loaded and stored once per eight outputs)."""
    n = wt.shape[1]
    for i in range(n):
        g_in[i] = 0.0
    j = 0
    while j + 8 <= wt.shape[0]:
        g0, g1, g2, g3 = g_out[j], g_out[j + 1], g_out[j + 2], g_out[j + 3]
        g4, g5, g6, g7 = g_out[j + 4], g_out[j + 5], g_out[j + 6], g_out[j + 7]
        r0, r1, r2, r3 = wt[j], wt[j + 1], wt[j + 2], wt[j + 3]
        r4, r5, r6, r7 = wt[j + 4], wt[j + 5], wt[j + 6], wt[j + 7]
        for i in range(n):
            acc = g_in[i] + r0[i] * g0
            acc = acc + r1[i] * g1
            acc = acc + r2[i] * g2
            acc = acc + r3[i] * g3
            acc = acc + r4[i] * g4
            acc = acc + r5[i] * g5
            acc = acc + r6[i] * g6
            g_in[i] = acc + r7[i] * g7
        j += 8
    while j < wt.shape[0]:
        gj, row = g_out[j], wt[j]
        for i in range(n):
            g_in[i] += row[i] * gj
        j += 1
    for i in range(n):
        g_in[i] *= elu_slope(act[i])


@njit(nogil=True, error_model="numpy", cache=True)
def encode(priv0, design_cols, design, nominal, e0, f0, e1, f1, h_e0, h_e1):
    """The privileged encoder's two ELU activations of each design (P, ·), for the backward: the privileged
    vector is the template ``priv0`` with the normalised design in its slots."""
    priv = priv0.copy()
    for p in range(design.shape[0]):
        for i in range(design_cols.shape[0]):
            priv[design_cols[i]] = design[p, i] / nominal[i]
        a0, a1 = h_e0[p], h_e1[p]
        affine(priv, e0, f0, a0)
        for j in range(a0.shape[0]):
            a0[j] = max(a0[j], math.expm1(min(a0[j], 0.0)))
        affine(a0, e1, f1, a1)
        for j in range(a1.shape[0]):
            a1[j] = max(a1[j], math.expm1(min(a1[j], 0.0)))


numba_cache.drop_damaged(__name__)  # after the kernels it checks: a damaged on-disk entry is recompiled, not a crash
