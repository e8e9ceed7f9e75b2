"""MUPS v2 actuation formulas (facts §2), written once against :mod:`arraymath` for numpy and torch.

- the action clip ±6 (:func:`clip_action`);
- action → PD target q* = q_default + 0.25·a (:func:`pd_target`);
- the torque clip ±35 (:func:`clip_torque`);
- the PD torque K_p (q* − q) − K_d q̇, clipped at ±35, no spring, towards a target (:func:`pd_torque_to`,
  the simulator's knee motor) or a clipped action (:func:`pd_torque`, the cost and the surrogate).

The simulator, the cost, the surrogate, the bench and the survey call these; none writes them again.
"""
from __future__ import annotations

from objectives.mups import constants as C
from objectives.mups.arraymath import xp_for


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
