"""Unidirectional parallel spring (UPS) knee torque of MUPS v2 (facts §3), in its three forms.

An offset slider-crank driven by the knee: crank radius c = l1 + l4, rod l2, slider offset l5.
Spring compression s(θ) = l0 - l3 + l6 + c sinθ + sqrt(l2² - (l5 - c cosθ)²), θ = -q_knee - π/2;
it is softplus-smoothed in millimetres (β = 1/mm, linear past 20 mm) and multiplied by the
*unsmoothed* moment arm ds/dθ, exactly as the original code does:  τ_s = k_s · δ(s) · ds/dθ.
Positive τ_s extends the knee.

Forms, all written by hand (numba compiles neither :mod:`arraymath`'s namespace nor torch, and has no
automatic differentiation; the tracer of :mod:`numpy_program` replays numpy calls, it does not emit numba):
- :func:`spring_torque`: the array form, numpy (the simulator's Python loop, vectorised over the
  population) and torch (the surrogate pass, differentiable in the design);
- :func:`torque`: the scalar compiled forward (the control loop in MuJoCo's C threads), the same
  operations in the same order, so the same bits (``tests/test_formulas.py``);
- :func:`torque_adjoint`: the compiled adjoint, τ_s and its four partials in (k_s, l0, l2, l4) (the
  compiled surrogate pass), checked against torch autograd of the array form and a finite difference.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from objectives.mups import numba_cache
from objectives.mups.arraymath import xp_for
from objectives.mups.constants import L1_PARALLELOGRAM, L5_SLIDER_OFFSET, L6_SLIDER_SHIFT
from objectives.mups.constants import THIGH_LENGTH as L3_THIGH
from objectives.mups.formulas import watch

watch(__file__)
JIT = dict(nogil=True, error_model="numpy", cache=True)  # numpy's division by zero (inf/NaN, no exception)
HALF_PI = np.pi / 2
L1, L3, L5, L6 = L1_PARALLELOGRAM, L3_THIGH, L5_SLIDER_OFFSET, L6_SLIDER_SHIFT


@dataclass(frozen=True)
class SpringParams:
    """Smoothing of the unidirectional spring (facts §3.3); defaults are the original's."""

    softplus_beta: float = 1.0  # per millimetre
    softplus_threshold: float = 20.0


DEFAULT_SPRING = SpringParams()


def knee_theta(q_knee):
    """Spring-mechanism angle θ = -q - π/2 (0 at a 90° knee; larger = more flexed)."""
    xp = xp_for(q_knee)
    return -q_knee - xp.pi / 2


def _geometry(q_knee, l0, l2, l4):
    xp = xp_for(q_knee, l0, l2, l4)
    theta = knee_theta(q_knee)
    c = L1_PARALLELOGRAM + l4
    offset = L5_SLIDER_OFFSET - c * xp.cos(theta)
    root = xp.sqrt(l2 * l2 - offset * offset)
    s = l0 - L3_THIGH + L6_SLIDER_SHIFT + c * xp.sin(theta) + root
    ds_dtheta = c * xp.cos(theta) - c * xp.sin(theta) * offset / root
    return xp, s, ds_dtheta


def spring_compression(q_knee, design):
    """Signed compression s (m) for knee angle(s) q (...,) and physical design(s) (..., 4)."""
    _, s, _ = _geometry(q_knee, design[..., 1], design[..., 2], design[..., 3])
    return s


def spring_torque(q_knee, design, params: SpringParams = DEFAULT_SPRING):
    """Knee torque τ_s (N·m) for q (...,) and physical design (..., 4) = (k_s, l0, l_r, l_c).

    Broadcasts like numpy: q of shape (P,) with design (P, 4) gives (P,). Returns a numpy array
    for numpy inputs and a differentiable tensor if any input is a torch tensor.
    """
    xp, s, ds_dtheta = _geometry(q_knee, design[..., 1], design[..., 2], design[..., 3])
    s_mm = 1000.0 * s
    delta = xp.softplus(s_mm, params.softplus_beta, params.softplus_threshold) / 1000.0
    return design[..., 0] * delta * ds_dtheta


@njit(**JIT)
def torque(q, ks, l0, l2, l4, beta, threshold):
    """:func:`spring_torque` of one knee angle and design (k_s, l0, l2, l4), softplus ``beta``, ``threshold``:
    the same operations in the same order (numpy's maximum/minimum semantics: NaN propagates)."""
    theta = -q - HALF_PI
    c = L1 + l4
    offset = L5 - c * math.cos(theta)
    root = math.sqrt(l2 * l2 - offset * offset)
    s = l0 - L3 + L6 + c * math.sin(theta) + root
    ds = c * math.cos(theta) - c * math.sin(theta) * offset / root
    s_mm = 1000.0 * s
    bz = beta * s_mm
    soft = s_mm if bz > threshold else math.log1p(math.exp(threshold if bz > threshold else bz)) / beta
    delta = soft / 1000.0
    return ks * delta * ds


@njit(**JIT)
def torque_adjoint(q_knee, ks, l0, l2, l4, beta, threshold, dtau):
    """τ_s of :func:`spring_torque` (facts §3) and its partials ``dtau`` (4) in (k_s, l0, l2, l4)."""
    theta = -q_knee - HALF_PI
    sin_t, cos_t = math.sin(theta), math.cos(theta)
    c = L1 + l4
    offset = L5 - c * cos_t
    root = math.sqrt(l2 * l2 - offset * offset)
    s = l0 - L3 + L6 + c * sin_t + root
    ds = c * cos_t - c * sin_t * offset / root
    s_mm = 1000.0 * s
    bz = beta * s_mm
    if bz > threshold:
        soft, slope = s_mm, 1.0
    else:
        e = math.exp(min(bz, threshold))
        soft, slope = math.log1p(e) / beta, e / (e + 1.0)
    delta = soft / 1000.0
    tau = ks * delta * ds
    d_s = ks * ds * slope  # ∂τ/∂s (δ'(s) = softplus' of s in mm)
    d_ds = ks * delta  # ∂τ/∂(ds/dθ)
    r3 = root * root * root
    dtau[0] = delta * ds
    dtau[1] = d_s
    dtau[2] = d_s * (l2 / root) + d_ds * (c * sin_t * offset * l2 / r3)
    dtau[3] = (d_s * (sin_t + offset * cos_t / root)
               + d_ds * (cos_t - sin_t * offset / root + c * sin_t * cos_t / root
                         + c * sin_t * offset * offset * cos_t / r3))
    return tau


numba_cache.drop_damaged(__name__)  # after the kernels it checks: a damaged on-disk entry is recompiled, not a crash
