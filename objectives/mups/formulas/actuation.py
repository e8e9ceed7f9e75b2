"""MUPS v2 actuation formulas (facts §2), the clips and the PD, in their three forms.

- the action clip ±6 (:func:`clip_action`);
- action → PD target q* = q_default + 0.25·a (:func:`pd_target`);
- the torque clip ±35 (:func:`clip_torque`);
- the PD torque K_p (q* − q) − K_d q̇, clipped at ±35, no spring, towards a target (:func:`pd_torque_to`,
  the simulator's knee motor) or a clipped action (:func:`pd_torque`, the cost and the surrogate).

The simulator, the cost, the surrogate, the bench and the survey call these; none writes them again.

Forms, all written by hand (numba compiles neither :mod:`arraymath`'s namespace nor torch and has no
automatic differentiation):
- the array form above, once against :mod:`arraymath` for numpy and torch;
- the scalar compiled forward (:func:`clip`, :func:`pd_to`): the control loop in MuJoCo's C threads, the
  same operations in the same order as the array form (numpy's maximum/minimum: NaN propagates);
- the compiled adjoint (:func:`clip_adjoint`, :func:`pd_adjoint` and its vector-Jacobian product
  :func:`pd_vjp`): the compiled surrogate pass; a clip passes the gradient where its argument lies
  inside the bounds, both ends included (torch's ``clamp``).
``tests/test_formulas.py`` checks the scalar forms bit for bit and the adjoint against torch autograd.
"""
from __future__ import annotations

from numba import njit

from objectives.mups import constants as C
from objectives.mups import numba_cache
from objectives.mups.arraymath import xp_for
from objectives.mups.formulas import watch

watch(__file__)
JIT = dict(nogil=True, error_model="numpy", cache=True)


def clip_action(action):
    """The simulator's ±6 action clip (facts §2)."""
    xp = xp_for(action)
    return xp.minimum(xp.maximum(action, -C.ACTION_CLIP), C.ACTION_CLIP)


def pd_target(action):
    """PD targets q_default + 0.25·a (..., 2) of an (already clipped) action (..., 2)."""
    xp = xp_for(action)
    return xp.asarray(C.Q0, like=action) + C.ACTION_SCALE * action


def clip_torque(tau):
    """The ±35 N·m torque clip (facts §2), applied to the motor and to motor + spring."""
    xp = xp_for(tau)
    return xp.minimum(xp.maximum(tau, -C.TORQUE_CLIP), C.TORQUE_CLIP)


def pd_torque_to(target, q, qd, kp: float, kd: float):
    """The clipped PD torque clip(K_p (q* − q) − K_d q̇, ±35) towards the targets q*."""
    return clip_torque(kp * (target - q) - kd * qd)


def pd_torque(q, qd, action, kp: float, kd: float):
    """Motor torque (..., 2) of the PD on target q0 + 0.25·clip(a, ±6), clipped at ±35, no spring."""
    return pd_torque_to(pd_target(clip_action(action)), q, qd, kp, kd)


@njit(**JIT)
def clip(x, lim):
    """clip(x, ±lim) of one value as the array form computes it: minimum(maximum(x, −lim), lim)."""
    x = -lim if x < -lim else x
    return lim if x > lim else x


@njit(**JIT)
def pd_to(target, q, qd, kp, kd, lim):
    """:func:`pd_torque_to` of one joint: clip(K_p (q* − q) − K_d q̇, ±lim)."""
    return clip(kp * (target - q) - kd * qd, lim)


@njit(**JIT)
def clip_adjoint(x, lim):
    """(clamp(x, ±lim), 1.0 inside [−lim, lim] both ends included else 0.0): torch.clamp and its gradient."""
    if x < -lim:
        return -lim, 0.0
    if x > lim:
        return lim, 0.0
    return x, 1.0


@njit(**JIT)
def pd_adjoint(a, q0, q, qd, kp, kd, scale, action_clip, torque_clip):
    """:func:`pd_torque` of one joint, action a, default angle q0: (τ_m, the torque clip's mask, the action
    clip's mask), for :func:`pd_vjp`."""
    ac, m_a = clip_adjoint(a, action_clip)
    tm, m_u = clip_adjoint(kp * (q0 + scale * ac - q) - kd * qd, torque_clip)
    return tm, m_u, m_a


@njit(**JIT)
def pd_vjp(g_tm, m_u, m_a, kp, scale):
    """∂l/∂a of one joint from ∂l/∂τ_m and :func:`pd_adjoint`'s masks: g · 1[τ inside] · K_p · 0.25 · 1[a inside]."""
    return g_tm * m_u * kp * scale * m_a


numba_cache.drop_damaged(__name__)  # after the kernels it checks: a damaged on-disk entry is recompiled, not a crash
