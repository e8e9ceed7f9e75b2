"""Kino-SRB one-step dynamics of MUPS v2, the differentiable surrogate of SurGE (facts §6).

Paper (Zhuang et al., 2026), Eq. (srb) and Eq. (srb_torque):

    ẋ = [ṗ_c, θ̇, f/m + g, (r ∧ f)/I],      τ = τ_m + τ_s(q, d) = −Jᵀ f   (massless leg)

as coded in the original (facts §6): a 2×2 leg Jacobian, the hip point taken as the CoM,
m = 2.5 kg, I = 0.05 kg·m², a hard 8 mm contact rule and one semi-implicit Euler step of 0.02 s.

Conventions (all of them, because sign slips are the usual bug here):
- World frame: x forward, z up, gravity (0, −g). Planar: only (x, z) and pitch θ about +y.
- Pitch: positive θ turns body +x toward world −z (nose down). Body → world rotation
  R(θ)(x, z) = (x cosθ + z sinθ, −x sinθ + z cosθ).
- Moment about +y: M_y = r_z f_x − r_x f_z; positive M_y increases θ.
- Joints q = (q_hip, q_knee); foot in the body frame relative to the hip (facts §6):
  r_b(q) = (−L1 sin q1 − L2 sin(q1+q2), −L1 cos q1 − L2 cos(q1+q2)).
- GRF: τ = −Jᵀ f with J = ∂r_b/∂q, so f = −c J⁻ᵀ τ. The original uses this body-frame f
  directly as a world force (``rotate_grf=False``); ``rotate_grf=True`` applies R(θ) first.
- Positions, velocities and the pitch in :class:`SrbState` are those of the hip point (the
  Torso origin), as the simulator reports them. With a non-zero ``com_offset`` the step is taken
  on the CoM (p_c = p + R(θ) c) and mapped back to the hip afterwards.

Everything is torch and broadcasts over any leading shape, so one call covers all P×N control
steps of a rollout. The joint state (q, q̇) passes through unchanged: the SRB has no leg dynamics.

Forms: the array form (torch, :func:`srb_step`: the surrogate's torch pass) and the compiled adjoint
(numba, :func:`step_vjp`: the compiled surrogate pass's chain z_{k+1}, ẋ_{k+1} → f → τ for the hip as the
CoM and the GRF unrotated, what :func:`surrogate_adjoint.supported` allows), both written by hand (numba has
no automatic differentiation). No scalar compiled forward is written: no compiled caller needs the SRB's
value (the surrogate's value is the simulator's, state alignment). ``tests/test_formulas.py`` checks the
adjoint against torch autograd of :func:`srb_step` and a finite difference.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import torch
from numba import njit

from objectives.mups import constants as C
from objectives.mups import numba_cache
from objectives.mups.formulas import watch
from objectives.mups.formulas.actuation import clip_adjoint
from objectives.mups.formulas.spring import DEFAULT_SPRING, SpringParams, spring_torque

DEFAULT_JOINT_POS = tuple(float(v) for v in C.Q0)  # Hip, Knee default angles (rad), facts §1.6
watch(__file__)


@dataclass(frozen=True)
class SrbParams:
    """Constants of the Kino-SRB. The field defaults are the original code's (facts §6)."""

    mass: float = C.SRB_MASS_ORIGINAL  # kg; the URDF total is 1.9498
    pitch_inertia: float = C.SRB_PITCH_INERTIA_ORIGINAL  # kg·m² about the CoM; the URDF gives ≈ 0.059
    gravity: float = C.GRAVITY
    thigh_length: float = C.THIGH_LENGTH  # L1
    shank_length: float = C.SHANK_FOOT_LENGTH  # L2 (ignores the −5° foot offset, facts §6)
    dt: float = C.CONTROL_DT  # control step
    contact_height: float = C.SRB_CONTACT_HEIGHT  # foot z (world) at or below which the foot is in contact
    torque_clip: float = C.TORQUE_CLIP  # on motor + spring
    com_offset: tuple[float, float] = (0.0, 0.0)  # CoM − hip in the body frame (x, z)
    rotate_grf: bool = False  # rotate the body-frame GRF into the world by R(θ)
    spring: SpringParams = DEFAULT_SPRING  # smoothing of the UPS formula: the simulator's own

    @classmethod
    def original(cls) -> "SrbParams":
        """The original code's SRB: m 2.5 kg, I 0.05 kg·m², hip point as the CoM."""
        return cls()

    @classmethod
    def from_model(cls, model, *, use_com_offset: bool = False, **overrides) -> "SrbParams":
        """Mass and pitch inertia taken from a MuJoCo model at the default pose.

        See :func:`model_inertia_at_default_pose` for how the numbers are obtained. The CoM
        offset is computed too but used only with ``use_com_offset=True``: the default keeps the
        original's hip-as-CoM bookkeeping and changes only m and I. ``overrides`` set any other
        field (dt, contact_height, rotate_grf, ...).
        """
        mass, inertia, offset = model_inertia_at_default_pose(model)
        fields = dict(mass=mass, pitch_inertia=inertia)
        if use_com_offset:
            fields["com_offset"] = offset
        fields.update(overrides)
        return cls(**fields)


def _find_root_body(model) -> int:
    """The torso: a body named 'torso' (any case) if there is one, else the world's first child."""
    import mujoco

    for b in range(1, model.nbody):
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b).lower() == "torso":
            return b
    return 1


def _find_leg_joints(model) -> tuple[int, int]:
    """Joints named 'hip' and 'knee' (any case), else the model's last two joints in order.

    The fallback matches the MJCF layout of ARCHITECTURE.md: the gantry's slide x, slide z and
    pitch hinge come first, then hip and knee.
    """
    import mujoco

    names = {
        (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or "").lower(): j
        for j in range(model.njnt)
    }
    if "hip" in names and "knee" in names:
        return names["hip"], names["knee"]
    if model.njnt < 2:
        raise ValueError("model has fewer than two joints; cannot find hip and knee")
    return model.njnt - 2, model.njnt - 1


def model_inertia_at_default_pose(model) -> tuple[float, float, tuple[float, float]]:
    """(total mass, pitch inertia about the CoM, CoM − hip (x, z)) of the torso's subtree.

    The model is placed at ``qpos0`` with hip 0.9 and knee −1.8 (facts §1.6) and run through
    ``mj_forward``. Mass is ``body_subtreemass`` of the torso; the CoM is its ``subtree_com``;
    I_yy sums each body's rotated inertia (``ximat``, ``body_inertia``) and its parallel-axis
    term m (Δx² + Δz²) about that CoM. The hip is the torso frame origin (facts §1.1).
    """
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    for j, value in zip(_find_leg_joints(model), DEFAULT_JOINT_POS):
        data.qpos[model.jnt_qposadr[j]] = value
    mujoco.mj_forward(model, data)

    root = _find_root_body(model)
    com = data.subtree_com[root].copy()
    inertia = 0.0
    for b in range(root, model.nbody):
        if b != root and not _is_descendant(model, b, root):
            continue
        rot_y = data.ximat[b].reshape(3, 3)[1]  # row y of the inertial-frame rotation
        inertia += float(rot_y**2 @ model.body_inertia[b])
        d = data.xipos[b] - com
        inertia += float(model.body_mass[b] * (d[0] ** 2 + d[2] ** 2))
    hip = data.xpos[root]
    # At the default pose the torso is at pitch 0 only if qpos0 says so; express in the body frame.
    rot = data.xmat[root].reshape(3, 3)
    offset_body = rot.T @ (com - hip)
    return float(model.body_subtreemass[root]), inertia, (float(offset_body[0]), float(offset_body[2]))


def _is_descendant(model, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = model.body_parentid[body]
    return False


class SrbState(NamedTuple):
    """Planar base state (hip point, world frame) plus the joint state; leading shapes broadcast."""

    x: torch.Tensor
    z: torch.Tensor
    pitch: torch.Tensor
    vx: torch.Tensor
    vz: torch.Tensor
    pitch_rate: torch.Tensor
    q: torch.Tensor  # (..., 2) hip, knee
    qd: torch.Tensor  # (..., 2)


class SrbInfo(NamedTuple):
    """What the step used: contact flag c (0/1), world GRF f (..., 2), clipped joint torque τ."""

    contact: torch.Tensor
    grf: torch.Tensor
    tau_total: torch.Tensor
    foot_world: torch.Tensor  # (..., 2) p_f = p + R(θ) r_b, hip-based


def _as_tensor(x, like: torch.Tensor | None = None) -> torch.Tensor:
    if isinstance(x, torch.Tensor):
        return x
    return torch.as_tensor(x, dtype=like.dtype if like is not None else torch.float64)


def rotate(pitch: torch.Tensor, vx: torch.Tensor, vz: torch.Tensor):
    """R(θ)(x, z) = (x cosθ + z sinθ, −x sinθ + z cosθ): body vector → world vector."""
    c, s = torch.cos(pitch), torch.sin(pitch)
    return vx * c + vz * s, -vx * s + vz * c


def foot_position_body(q: torch.Tensor, params: SrbParams = SrbParams()) -> torch.Tensor:
    """Foot relative to the hip in the body frame, r_b(q) (..., 2), massless 2-link leg."""
    q = _as_tensor(q)
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    l1, l2 = params.thigh_length, params.shank_length
    return torch.stack((-l1 * torch.sin(q1) - l2 * torch.sin(q12),
                        -l1 * torch.cos(q1) - l2 * torch.cos(q12)), dim=-1)


def leg_jacobian(q: torch.Tensor, params: SrbParams = SrbParams()) -> torch.Tensor:
    """J = ∂r_b/∂q (..., 2, 2); rows (x, z), columns (hip, knee). det J = −L1 L2 sin q2."""
    q = _as_tensor(q)
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    l1, l2 = params.thigh_length, params.shank_length
    c1, c12, s1, s12 = torch.cos(q1), torch.cos(q12), torch.sin(q1), torch.sin(q12)
    row_x = torch.stack((-l1 * c1 - l2 * c12, -l2 * c12), dim=-1)
    row_z = torch.stack((l1 * s1 + l2 * s12, l2 * s12), dim=-1)
    return torch.stack((row_x, row_z), dim=-2)


def grf_from_torque(q: torch.Tensor, tau: torch.Tensor, params: SrbParams = SrbParams()):
    """Body-frame GRF f = −J⁻ᵀ τ (..., 2) for a massless leg in contact (solves Jᵀ f = −τ).

    The 2×2 solve is written out (adjugate / det) so it broadcasts over any leading shapes and
    stays cheap; det J = −L1 L2 sin q2 is far from 0 inside the knee range (facts §6).
    """
    jac = leg_jacobian(q, params)
    a, b = jac[..., 0, 0], jac[..., 0, 1]
    c, d = jac[..., 1, 0], jac[..., 1, 1]
    det = a * d - b * c
    t1, t2 = tau[..., 0], tau[..., 1]
    # Jᵀ = [[a, c], [b, d]];  (Jᵀ)⁻¹ = [[d, −c], [−b, a]] / det
    fx = (d * t1 - c * t2) / det
    fz = (-b * t1 + a * t2) / det
    return -torch.stack((fx, fz), dim=-1)


def srb_step(state: SrbState, tau_motor: torch.Tensor, design: torch.Tensor,
             params: SrbParams = SrbParams(), contact: torch.Tensor | None = None):
    """One control step of the Kino-SRB (facts §6): returns (next SrbState, SrbInfo).

    tau_motor (..., 2) is the motor torque (the surrogate's PD, no spring); design (..., 4) is
    physical (k_s, l0, l_r, l_c). τ = clip(τ_m + (0, τ_s(q_knee, d)), ±clip). ``contact``: None
    uses the SRB's own rule (world foot z ≤ contact_height, as the original); a tensor (0/1 or
    bool, broadcastable to the batch) uses that flag instead, e.g. the simulator's foot contact.
    The flag is a hard switch and carries no gradient either way.
    """
    x, z, pitch, vx, vz, wy, q, qd = state
    tau_motor = _as_tensor(tau_motor, x)
    design = _as_tensor(design, x)
    m, inertia, g, dt = params.mass, params.pitch_inertia, params.gravity, params.dt

    tau_spring = spring_torque(q[..., 1], design, params.spring)
    tau = torch.stack((tau_motor[..., 0], tau_motor[..., 1] + tau_spring), dim=-1)
    tau = torch.clamp(tau, -params.torque_clip, params.torque_clip)

    rb = foot_position_body(q, params)
    dx, dz = rotate(pitch, rb[..., 0], rb[..., 1])
    foot_x, foot_z = x + dx, z + dz
    if contact is None:
        c = (foot_z <= params.contact_height).to(x.dtype)
    else:
        c = _as_tensor(contact, x).detach().to(x.dtype)

    f = grf_from_torque(q, tau, params)
    fx, fz = f[..., 0], f[..., 1]
    if params.rotate_grf:
        fx, fz = rotate(pitch, fx, fz)
    fx, fz = c * fx, c * fz

    # CoM state. With com_offset (0, 0) these are the hip values exactly (the original).
    ox, oz = params.com_offset
    cx_w, cz_w = rotate(pitch, torch.full_like(x, ox), torch.full_like(x, oz))
    com_x, com_z = x + cx_w, z + cz_w
    com_vx, com_vz = vx + wy * cz_w, vz - wy * cx_w  # v_c = v + θ̇ ∂R/∂θ c = v + θ̇ (c_z, −c_x)_w

    ax, az = fx / m, fz / m - g
    rx, rz = foot_x - com_x, foot_z - com_z
    alpha = (rz * fx - rx * fz) / inertia

    com_vx, com_vz = com_vx + ax * dt, com_vz + az * dt
    com_x, com_z = com_x + com_vx * dt, com_z + com_vz * dt
    wy_next = wy + alpha * dt
    pitch_next = pitch + wy_next * dt

    cx_w, cz_w = rotate(pitch_next, torch.full_like(x, ox), torch.full_like(x, oz))
    next_state = SrbState(
        x=com_x - cx_w, z=com_z - cz_w, pitch=pitch_next,
        vx=com_vx - wy_next * cz_w, vz=com_vz + wy_next * cx_w, pitch_rate=wy_next,
        q=q, qd=qd,
    )
    info = SrbInfo(contact=c, grf=torch.stack((fx, fz), dim=-1), tau_total=tau,
                   foot_world=torch.stack((foot_x, foot_z), dim=-1))
    return next_state, info


@njit(nogil=True, error_model="numpy", cache=True)
def step_vjp(g_z, g_vx, tau0, tau1, q_hip, q_knee, contact, l_thigh, l_shank, mass, dt, torque_clip):
    """(∂l/∂τ_0, ∂l/∂τ_1) of one :func:`srb_step` (hip as CoM, GRF unrotated, the given contact flag) from
    ∂l/∂z_{k+1} ``g_z`` and ∂l/∂ẋ_{k+1} ``g_vx``, τ = τ_m + (0, τ_s) before the ±``torque_clip`` clamp:
    z_{k+1} = z + (v_z + (f_z/m − g) Δt) Δt and ẋ_{k+1} = ẋ + f_x/m Δt with f = −c J⁻ᵀ clamp(τ)."""
    _, m_t0 = clip_adjoint(tau0, torque_clip)
    _, m_t1 = clip_adjoint(tau1, torque_clip)
    q1, q12 = q_hip, q_hip + q_knee
    c1, c12, sn1, sn12 = math.cos(q1), math.cos(q12), math.sin(q1), math.sin(q12)
    ja = -l_thigh * c1 - l_shank * c12
    jb = -l_shank * c12
    jc = l_thigh * sn1 + l_shank * sn12
    jd = l_shank * sn12
    det = ja * jd - jb * jc
    g_fz = -(g_z * dt * dt / mass) * contact  # f = −(fx', fz')
    g_fx = -(g_vx * dt / mass) * contact
    return (g_fx * jd - g_fz * jb) / det * m_t0, (g_fz * ja - g_fx * jc) / det * m_t1


numba_cache.drop_damaged(__name__)  # after the kernels it checks: a damaged on-disk entry is recompiled, not a crash
