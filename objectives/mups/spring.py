"""Unidirectional parallel spring (UPS) knee torque of MUPS v2 (facts §3).

An offset slider-crank driven by the knee: crank radius c = l1 + l4, rod l2, slider offset l5.
Spring compression s(θ) = l0 - l3 + l6 + c sinθ + sqrt(l2² - (l5 - c cosθ)²), θ = -q_knee - π/2;
it is softplus-smoothed in millimetres (β = 1/mm, linear past 20 mm) and multiplied by the
*unsmoothed* moment arm ds/dθ, exactly as the original code does:  τ_s = k_s · δ(s) · ds/dθ.
Positive τ_s extends the knee. One formula for the simulator (numpy, vectorised over the
population) and the surrogate (torch, differentiable w.r.t. the design).
"""
from __future__ import annotations

from dataclasses import dataclass

from objectives.mups.arraymath import xp_for
from objectives.mups.constants import L1_PARALLELOGRAM, L5_SLIDER_OFFSET, L6_SLIDER_SHIFT
from objectives.mups.constants import THIGH_LENGTH as L3_THIGH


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
