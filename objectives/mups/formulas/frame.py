"""The policy's inputs (facts §9.1, §9.2), one formula for numpy (simulator, training env) and torch
(surrogate): the 21-value proprioceptive frame, the 0.4 s phase clock and the 13-value privileged
vector. On the planar gantry (facts §1.5) with pitch θ:

    projected gravity   g_b = (sin θ, 0, −cos θ)
    base linear vel.    v_b = (ẋ cos θ − ż sin θ, 0, ẋ sin θ + ż cos θ)
    base angular vel.   ω_b = (0, θ̇, 0)

Frame (facts §9.1 table, scales applied): [z, 2·v_b, 0.25·ω_b, g_b, commands·(2, 2, 0.25),
q − q_default, 0.05·q̇, last clipped action, sin 2πφ, cos 2πφ], φ = ((t·0.02) mod 0.4) / 0.4 with t
the episode step counter (1 at the first observation of a co-design rollout, facts §10.10).
Observations are clipped to ±50 (facts §9.1).

Forms: the array form here (numpy and torch, written once against :mod:`arraymath`), and the scalar compiled
forward inside the learned actor's step (:func:`formulas.actor.learned_kernel`, written by hand in the same
order, tested bit for bit by ``tests/test_compiled.py``). No adjoint: the frame holds no design (the
surrogate's policy path enters through the privileged vector).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from objectives.mups import constants as C
from objectives.mups.arraymath import NUMPY, xp_for

FRAME_SIZE = 21
HISTORY = 10
PRIVILEGED_SIZE = 13
PHASE_PERIOD = 0.4  # s, the gait clock
OBS_CLIP = 50.0
LIN_VEL_SCALE, ANG_VEL_SCALE, DOF_VEL_SCALE = 2.0, 0.25, 0.05
COMMAND_SCALE = (2.0, 2.0, 0.25)
STANCE_THRESHOLD = 2.0 * (1.0 / 3.0) - 1.0  # stance wanted while sin 2πφ ≤ −1/3 (facts §9.7)


def phase(step):
    """φ ∈ [0, 1) of the 0.4 s clock at episode step counter ``step`` (int or array)."""
    t = np.asarray(step, dtype=float) * C.CONTROL_DT
    return np.mod(t, PHASE_PERIOD) / PHASE_PERIOD


def _clock(step):
    """(sin 2πφ, cos 2πφ) of the 0.4 s clock at ``step`` (facts §9.1)."""
    two_pi_phase = 2.0 * math.pi * phase(step)
    return np.sin(two_pi_phase), np.cos(two_pi_phase)


@functools.lru_cache(maxsize=4096)
def clock(step: int) -> tuple[float, float]:
    """:func:`_clock` of one integer step counter, as Python floats (cached: a rollout asks for the
    same few counters at every step)."""
    s, c = _clock(step)
    return float(s), float(c)


def base_frame(pitch, vx, vz, xp):
    """Projected gravity (g_x, g_z) and base-frame linear velocity (v_x, v_z) on the gantry."""
    s, c = xp.sin(pitch), xp.cos(pitch)
    return (s, -c), (vx * c - vz * s, vx * s + vz * c)


def frame_columns(obs, last_action, step, commands=(0.0, 0.0, 0.0), xp=None, clock_values=None) -> list:
    """The 21 frame entries before the clip, in order (facts §9.1): arrays (...,) or Python floats for
    the entries that are constant over the batch (the zeros, commands, and the clock when ``step`` is
    a scalar). ``clock_values``: (sin 2πφ, cos 2πφ) given instead of computed from ``step`` (a compiled
    policy reads them from a buffer). The one formula of the frame; :func:`frame` assembles it."""
    xp = xp or xp_for(obs.base, last_action)
    z, pitch = obs.base[..., 1], obs.base[..., 2]
    vx, vz, rate = obs.base_vel[..., 0], obs.base_vel[..., 1], obs.base_vel[..., 2]
    (gx, gz), (bvx, bvz) = base_frame(pitch, vx, vz, xp)
    if clock_values is not None:
        sin_p, cos_p = clock_values
    else:
        sin_p, cos_p = clock(int(step)) if np.ndim(step) == 0 else _clock(step)
    q, qd = obs.q, obs.qd
    return [z, LIN_VEL_SCALE * bvx, 0.0, LIN_VEL_SCALE * bvz,
            0.0, ANG_VEL_SCALE * rate, 0.0,
            gx, 0.0, gz,
            COMMAND_SCALE[0] * commands[0], COMMAND_SCALE[1] * commands[1], COMMAND_SCALE[2] * commands[2],
            q[..., 0] - C.Q0[0], q[..., 1] - C.Q0[1], DOF_VEL_SCALE * qd[..., 0], DOF_VEL_SCALE * qd[..., 1],
            last_action[..., 0], last_action[..., 1], sin_p, cos_p]


def frame(obs, last_action, step, commands=(0.0, 0.0, 0.0), clock_values=None, zero=None):
    """The 21-value frame (..., 21) of observations ``obs`` (trajectory.Observation, fields (..., k)),
    the last applied clipped action (..., 2) and the step counter (scalar or (...,); or the clock
    given as ``clock_values``, :func:`frame_columns`), clipped to ±50; stacked, so numpy, torch
    (differentiable) and a compiled numpy program alike. The entries constant over the batch are
    ``zero + c``, ``zero`` an array of zeros of the batch shape (default z · 0; a compiled policy passes
    one that depends on the design only, so they are computed once per rollout)."""
    xp = xp_for(obs.base, last_action)
    cols = frame_columns(obs, last_action, step, commands, xp, clock_values)
    z = cols[0]
    zero = z * 0.0 if zero is None else zero
    if xp is NUMPY:
        cols = [zero + c if isinstance(c, float) else c for c in cols]
    else:
        cols = [c if isinstance(c, type(z)) else xp.asarray(np.asarray(c), like=z) + zero for c in cols]
    out = xp.stack(cols, axis=-1)
    return xp.minimum(xp.maximum(out, -OBS_CLIP), OBS_CLIP)


def privileged(design_normalised, friction: float = 1.0, mass_com=None):
    """The 13-value privileged vector (facts §9.2) of normalised designs (..., 4) = (ks/4115,
    l0/0.138, l2/0.1, l4/0.02): added mass and CoM offset (x, 0, z) (always 0 in the code; ``mass_com``
    (..., 3) = (Δm, Δc_x, Δc_z) of a payload, :func:`payload.privileged_entries`, fills them), friction,
    K_p and K_d multipliers − 1 (hip, knee; 0 without gain randomisation), then the design; a design of
    more than 4 columns (mups_leg: the morphology of objectives/mups/leg.py, normalised) appends them, so
    the vector has 13 + (ndesign − 4) entries."""
    xp = xp_for(design_normalised)
    zero = design_normalised[..., 0] * 0.0
    head = [zero] * 4 if mass_com is None else _mass_com_columns(mass_com, zero)
    cols = head + [zero + friction] + [zero] * 4 + [design_normalised[..., i] for i in range(4)]
    cols += [design_normalised[..., i] for i in range(4, design_normalised.shape[-1])]  # mups_leg's morphology
    return xp.stack(cols, axis=-1)


def _mass_com_columns(mass_com, zero) -> list:
    """[Δm, Δc_x, 0, Δc_z] of (..., 3) or (3,) payload entries, broadcast to the batch (``zero``)."""
    if np.ndim(mass_com) == 1:  # one payload for the batch: Python floats (a traced program's constants)
        m, cx, cz = (float(v) for v in mass_com)
        return [zero + m, zero + cx, zero, zero + cz]
    if not hasattr(zero, "detach"):  # numpy
        mc = np.asarray(mass_com, dtype=float)
    else:
        import torch

        mc = torch.as_tensor(np.asarray(mass_com, dtype=float), dtype=zero.dtype)
    return [zero + mc[..., 0], zero + mc[..., 1], zero, zero + mc[..., 2]]


def stance_wanted(step):
    """The clock's desired contact state (facts §9.7): sin 2πφ ≤ −1/3 (0.392 of the period)."""
    return np.sin(2.0 * math.pi * phase(step)) <= STANCE_THRESHOLD


class History:
    """The 10-frame history of facts §9.1 for a batch of B envs (numpy): reset rows are zeroed, and
    while a row's counter is ≤ 1 the buffer is refilled with copies of its current frame; after that
    it shifts. ``block()`` is the history *before* the update, as the original builds it."""

    def __init__(self, B: int):
        self.buf = np.zeros((B, HISTORY, FRAME_SIZE))

    def reset(self, ids) -> None:
        self.buf[ids] = 0.0

    def block(self) -> np.ndarray:
        return self.buf.reshape(self.buf.shape[0], -1).copy()

    def push(self, current: np.ndarray, counter: np.ndarray) -> None:
        fresh = counter <= 1
        self.buf[:, :-1] = self.buf[:, 1:].copy()
        self.buf[:, -1] = current
        if fresh.any():
            self.buf[fresh] = current[fresh, None, :]
