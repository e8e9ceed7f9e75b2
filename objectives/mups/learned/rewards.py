"""The training reward of the paper's policy (facts §9.7), one named function per term.

Each term is computed on a :class:`RewardState` of B envs (numpy arrays (B,) or (B, k)), multiplied
by its scale and by dt = 0.02; the sum is clipped at ≥ 0 (``only_positive_rewards``), the
termination term is 0 and left out. The code's definitions are used where the paper's table differs
(marked ⚠ in the fact sheet): the height kernel exp(−(z − 0.5)² / 0.25), the orientation penalty.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from objectives import validate
from objectives.mups import constants as C
from objectives.mups.formulas.frame import stance_wanted
from objectives.space import ConfigError

TARGET_HEIGHT = 0.5  # m
TRACKING_SIGMA = 0.25
COLLISION_FORCE = 0.1  # N, a penalised body "collides" above it
FOOT_FORCE_LIMIT = 100.0  # N
DT = C.CONTROL_DT


@dataclass
class RewardState:
    """What the reward reads after control step k, for B envs."""

    z: np.ndarray  # (B,) base (hip) height
    v_base: np.ndarray  # (B, 3) base-frame linear velocity
    w_base: np.ndarray  # (B, 3) base-frame angular velocity
    gravity: np.ndarray  # (B, 3) projected gravity
    commands: np.ndarray  # (B, 3) v_x, v_y, ω_yaw
    q: np.ndarray  # (B, 2)
    qd: np.ndarray  # (B, 2)
    last_qd: np.ndarray  # (B, 2) joint speeds after the previous step
    action: np.ndarray  # (B, 2) clipped action of this step
    last_action: np.ndarray  # (B, 2) of the previous step
    torque: np.ndarray  # (B, 2) PD motor torque of this step
    last_torque: np.ndarray  # (B, 2)
    foot_contact: np.ndarray  # (B,) bool, foot F_z > 1 N
    foot_force: np.ndarray  # (B,) ‖F_foot‖ (N)
    body_forces: np.ndarray  # (B, bodies) ‖F‖ on the penalised bodies (N)
    step: np.ndarray  # (B,) episode step counter of this observation (the phase clock's t)


def tracking_target_height(s: RewardState):
    """Height tracking term exp(−(z − 0.5)² / 0.25) (facts §9.7, the code's kernel)."""
    return np.exp(-(s.z - TARGET_HEIGHT) ** 2 / TRACKING_SIGMA)


def tracking_target_height_paper(s: RewardState):
    """The paper's Table III form exp(−|z − 0.5| / 0.25²) (facts §9.7 ⚠: the code uses the squared
    error over 0.25); ``height_kernel: paper`` swaps it in for the code's."""
    return np.exp(-np.abs(s.z - TARGET_HEIGHT) / TRACKING_SIGMA ** 2)


def tracking_lin_vel(s: RewardState):
    """Linear velocity tracking term exp(−‖cmd_xy − v_xy‖² / σ) (facts §9.7)."""
    err = s.commands[:, :2] - s.v_base[:, :2]
    return np.exp(-(err * err).sum(axis=1) / TRACKING_SIGMA)


def tracking_ang_vel(s: RewardState):
    """Yaw rate tracking term exp(−(cmd_ω − ω_z)² / σ) (facts §9.7)."""
    return np.exp(-(s.commands[:, 2] - s.w_base[:, 2]) ** 2 / TRACKING_SIGMA)


def orientation(s: RewardState):
    """Orientation penalty: squared x and y components of the projected gravity (facts §9.7)."""
    return s.gravity[:, 0] ** 2 + s.gravity[:, 1] ** 2


def action_rate(s: RewardState):
    """Action rate penalty ‖a_{k−1} − a_k‖² (facts §9.7)."""
    return ((s.last_action - s.action) ** 2).sum(axis=1)


def delta_torques(s: RewardState):
    """Torque change penalty ‖τ_k − τ_{k−1}‖² (facts §9.7)."""
    return ((s.torque - s.last_torque) ** 2).sum(axis=1)


def torques(s: RewardState):
    """Torque penalty ‖τ‖² (facts §9.7)."""
    return (s.torque ** 2).sum(axis=1)


def dof_acc(s: RewardState):
    """Joint acceleration penalty ‖(q̇_{k−1} − q̇_k) / dt‖² (facts §9.7)."""
    return (((s.last_qd - s.qd) / DT) ** 2).sum(axis=1)


def dof_error(s: RewardState):
    """Joint position error ‖q − q0‖² from the default pose (facts §9.7)."""
    return ((s.q - C.Q0) ** 2).sum(axis=1)


def collision(s: RewardState):
    """Collision count: penalised bodies with contact force above 0.1 N (facts §9.7)."""
    return (s.body_forces > COLLISION_FORCE).sum(axis=1).astype(float)


def lin_vel_z_up(s: RewardState):
    """Upward base velocity penalty max(v_z, 0)² while below the target height (facts §9.7)."""
    return np.maximum(s.v_base[:, 2], 0.0) ** 2 * (s.z < TARGET_HEIGHT)


def phase_contact_match(s: RewardState):
    """+1 when foot contact matches the phase clock's wanted stance, −1 otherwise (facts §9.7)."""
    return np.where(s.foot_contact == stance_wanted(s.step), 1.0, -1.0)


def ang_vel_xy(s: RewardState):
    """Roll and pitch rate penalty ω_x² + ω_y² (facts §9.7)."""
    return s.w_base[:, 0] ** 2 + s.w_base[:, 1] ** 2


def feet_contact_forces(s: RewardState):
    """Foot contact force above 100 N (facts §9.7)."""
    return np.maximum(s.foot_force - FOOT_FORCE_LIMIT, 0.0)


SCALES = {  # facts §9.7
    tracking_target_height: 2.0, tracking_lin_vel: 1.0, tracking_ang_vel: 0.5, orientation: -1.0,
    action_rate: -0.1, delta_torques: -1e-7, torques: -5e-3, dof_acc: -5e-5, dof_error: -0.02,
    collision: -10.0, lin_vel_z_up: 0.1, phase_contact_match: 1.0, ang_vel_xy: -0.01, feet_contact_forces: -10.0,
}


HEIGHT_KERNELS = {"code": tracking_target_height, "paper": tracking_target_height_paper}


TERM_NAMES = tuple(fn.__name__ for fn in SCALES)


def scales_with(overrides: dict | None = None) -> dict:
    """SCALES with some terms' scales replaced ({term name: scale}, for ablations; ConfigError naming
    ``reward.scales`` for an unknown term or a non-finite scale)."""
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(TERM_NAMES))
    if unknown:
        raise ConfigError(f"reward.scales: unknown term(s) {unknown}; expected names from {list(TERM_NAMES)}")
    values = {k: validate.finite(f"reward.scales.{k}", v) for k, v in overrides.items()}
    return {fn: values.get(fn.__name__, scale) for fn, scale in SCALES.items()}


def reward_terms(s: RewardState, height_kernel: str = "code", scales: dict | None = None) -> dict[str, np.ndarray]:
    """Each scaled term × dt, (B,) per name; ``height_kernel`` picks the height term's form, ``scales``
    (from :func:`scales_with`) the scales (default: the facts' SCALES)."""
    height = HEIGHT_KERNELS[height_kernel]
    return {fn.__name__: scale * DT * (height(s) if fn is tracking_target_height else fn(s))
            for fn, scale in (scales or SCALES).items()}


def total_reward(s: RewardState, height_kernel: str = "code",
                 scales: dict | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The clipped sum (B,) and the terms."""
    terms = reward_terms(s, height_kernel, scales)
    return np.maximum(sum(terms.values()), 0.0), terms
