"""Design-aware analytic hopping controller π(observation, design) for MUPS v2.

It stands in for the paper's PPO policy: no training, differentiable with respect to the design
and the state, written once against :mod:`arraymath` so that the simulator runs it in numpy
(one call per control step for the whole population) and the surrogate in torch (one call for
all P×N recorded steps). It is memoryless: its inputs are the state at the start of the control
step and the foot-contact flag, all of which a :class:`sim.Trajectory` records, so a recorded
rollout's actions can be recomputed exactly.

The gait is fixed by the task, not by the design: hop in place with an apex hip height
``apex_height`` and the stance time of the original gait clock (its stance window, 0.392 of the
0.4 s period). The leg behaves as a virtual spring-mass (SLIP) leg whose stiffness
k_v = m (π / T_stance)² gives that stance time; energy is injected during leg extension so the
flight reaches the apex. The UPS spring supplies part of the knee torque this leg needs and the
motor the rest, so a spring that is too stiff, too soft, engaged too early (it must then be held
off in flight) or too late all cost motor torque, i.e. heat.

Phases (from the contact flag c and the vertical velocity; no internal memory):
- stance (c = 1): leg force F = k_v (ℓ_td − ℓ) + F_e, with the energy term
  F_e = ΔE / (ℓ_td − ℓ) (clipped to ±60 N) during extension (ż ≥ 0, ℓ < ℓ_td) and 0 otherwise, where
  ΔE = m g z_apex − (½ m ż² + m g z + ½ k_v (ℓ_td − ℓ)²) is the energy the SLIP still lacks.
  Knee: τ_knee = F ∂ℓ/∂q_knee + I_knee q̈_knee (massless leg, foot pinned, the knee rotor
  accelerated as m z̈ = F − m g demands); the motor gives τ_knee − τ_s(q; d).
  Hip: τ_hip = c_x F_z − c_z F_x (aims the ground force at the CoM c, measured from the hip)
  + k_θ θ + d_θ H / I (H: whole-body angular momentum, i.e. the pitch rate the torso keeps in
  flight) + a_hip q̈_hip (the hip rotor follows the thigh's counter-rotation q̈_hip = −q̈_knee / 2;
  without it the rotor's reaction pitches the torso during every thrust).
- flight (c = 0): the knee returns to the touchdown angle q_td with the actuator's own PD, the
  motor holding off the spring's torque τ_s(q; d) there; the hip places the foot (Raibert)
  at x_f = ẋ T_stance / 2 + k_v,x (ẋ − v_des) ahead of the hip, v_des = v_cmd − k_x x (clipped),
  with a soft, torque-limited servo, because its reaction pitches the torso.

Torque → action: a PD target held for the 20 ms control step mis-tracks a torque command while
the joint moves, so each target is computed at the joint angle predicted for mid-step,
q_m = q + q̇ Δt/2 (this also accounts for the thigh's counter-rotation while the knee flexes):
q* = q_m + (τ + K_d q̇) / K_p, a = (q* − q_default) / 0.25, clipped to ±6. K_p, K_d are the
simulator's PD gains (the controller's model of its actuators).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from objectives.mups import constants as C
from objectives.mups.arraymath import xp_for
from objectives.mups.formulas.spring import DEFAULT_SPRING, SpringParams, spring_torque

Q_HIP0, Q_KNEE0 = (float(v) for v in C.Q0)
STANCE_FRACTION = 0.392  # stance window of the original 0.4 s gait clock (facts §9.7)


@dataclass(frozen=True)
class PolicyParams:
    """Task and gain constants of the reference controller (none depends on the design)."""

    apex_height: float = 0.5  # m, hip height at the top of the flight
    forward_speed: float = 0.0  # m/s, commanded
    stance_time: float = STANCE_FRACTION * 0.4  # s
    touchdown_knee: float = -1.5  # rad, knee angle held in flight
    mass: float = C.TOTAL_MASS  # kg, the SLIP model's mass
    max_energy_force: float = 60.0  # N, bound on the energy-injection force
    min_stroke: float = 0.02  # m, stroke below which the energy force is not increased further
    pitch_kp: float = 7.0  # N·m/rad, stance hip on torso pitch
    pitch_kd: float = 2.5  # N·m·s/rad, on the flight pitch rate H / I
    pitch_inertia: float = 0.059  # kg·m², whole robot about its CoM (facts §1.2)
    swing_kp: float = 20.0  # N·m/rad, flight hip servo: soft, its reaction pitches the torso
    swing_kd: float = 1.0  # N·m·s/rad
    swing_max: float = 5.0  # N·m
    placement_kv: float = 0.08  # s, Raibert gain on the speed error
    position_k: float = 0.5  # 1/s, desired speed per metre of drift from the start
    max_drift_speed: float = 0.3  # m/s, bound of that correction
    max_placement: float = 0.12  # m, bound of the foot placement
    knee_inertia: float = C.ARMATURE + 0.0014  # kg·m², knee rotor + shank and foot about the knee
    hip_rotor_inertia: float = C.ARMATURE  # kg·m²; its reaction pitches the torso
    stance_spring_compensation: float = 1.0  # share of τ_s the stance law cancels (1: all, the reference)
    kp: float = C.GAINS_OBJECTIVE[0]  # the simulator's PD gains (set from its settings)
    kd: float = C.GAINS_OBJECTIVE[1]
    spring: SpringParams = DEFAULT_SPRING

    @property
    def leg_stiffness(self) -> float:
        """k_v = m (π / T_stance)², N/m."""
        return self.mass * (3.141592653589793 / self.stance_time) ** 2


def _clip(xp, x, lo=None, hi=None):
    """Clip to scalar bounds (np.clip costs ~5× two ufuncs on the small arrays of the loop)."""
    if xp.name == "torch":
        return x.clamp(min=lo, max=hi)
    x = x if lo is None else xp.maximum(x, lo)
    return x if hi is None else xp.minimum(x, hi)


def leg_length(q_knee, xp=math):
    """Hip-to-foot-centre distance ℓ and ∂ℓ/∂q_knee (equal links, the foot's 5° offset included)."""
    half = 0.5 * (q_knee + C.FOOT_OFFSET_ANGLE)
    return 2.0 * C.THIGH_LENGTH * xp.cos(half), -C.THIGH_LENGTH * xp.sin(half)


def action(obs, design, params: PolicyParams = PolicyParams()):
    """Actions (..., 2) for observations obs (fields (..., k), see sim.Observation) and physical
    designs (..., 4). numpy in, numpy out; any torch input gives a differentiable tensor."""
    xp = xp_for(design, obs.q, obs.base)
    p = params
    x, z, pitch = obs.base[..., 0], obs.base[..., 1], obs.base[..., 2]
    vx, vz, _pitch_rate = obs.base_vel[..., 0], obs.base_vel[..., 1], obs.base_vel[..., 2]
    q1, q2 = obs.q[..., 0], obs.q[..., 1]
    qd1, qd2 = obs.qd[..., 0], obs.qd[..., 1]
    stance = (obs.contact > 0.5) * 1.0  # blended arithmetically: both branches are finite

    h = 0.5 * C.CONTROL_DT
    q1m, q2m = q1 + h * qd1, q2 + h * qd2
    ell, dell = leg_length(q2m, xp)
    ell_td, _ = leg_length(p.touchdown_knee)
    tau_s = spring_torque(q2m, design, p.spring)

    # stance: SLIP leg force with energy injection during extension
    k_v = p.leg_stiffness
    mg = p.mass * C.GRAVITY
    squeeze = _clip(xp, ell_td - ell, lo=0.0)
    energy = 0.5 * p.mass * vz * vz + mg * z + 0.5 * k_v * squeeze * squeeze
    deficit = mg * p.apex_height - energy
    f_energy = _clip(xp, deficit / _clip(xp, squeeze, lo=p.min_stroke), -p.max_energy_force, p.max_energy_force)
    extending = ((vz >= 0.0) * 1.0) * ((squeeze > 0.0) * 1.0)
    f_leg = _clip(xp, k_v * squeeze + extending * f_energy, lo=0.0)
    knee_acc = (f_leg - mg) / (p.mass * dell)  # foot pinned: m z̈ = F − m g with z̈ ≈ ∂ℓ/∂q · q̈
    tau_knee_stance = f_leg * dell + p.knee_inertia * knee_acc - p.stance_spring_compensation * tau_s
    hip_acc = -0.5 * knee_acc  # the thigh counter-rotates by half the knee motion
    flight_rate = obs.angmom / p.pitch_inertia  # the torso's rate once the leg stops swinging in flight
    psi = pitch + q1m + 0.5 * (q2m + C.FOOT_OFFSET_ANGLE)  # leg angle: foot at −ℓ(sin ψ, cos ψ) from the hip
    f_x, f_z = f_leg * xp.sin(psi), f_leg * xp.cos(psi)
    tau_through_com = obs.com[..., 0] * f_z - obs.com[..., 1] * f_x  # aims the ground force at the CoM
    tau_hip_stance = (tau_through_com + p.pitch_kp * pitch + p.pitch_kd * flight_rate
                      + p.hip_rotor_inertia * hip_acc)

    # flight: knee back to the touchdown angle (spring held off), hip places the foot
    tau_knee_flight = p.kp * (p.touchdown_knee - q2m) - p.kd * qd2 - tau_s
    v_des = p.forward_speed - _clip(xp, p.position_k * x, -p.max_drift_speed, p.max_drift_speed)
    x_foot = _clip(xp, 0.5 * p.stance_time * vx + p.placement_kv * (vx - v_des), -p.max_placement, p.max_placement)
    leg_angle = -xp.arcsin(x_foot / ell_td)
    q1_flight = leg_angle - pitch - 0.5 * (p.touchdown_knee + C.FOOT_OFFSET_ANGLE)
    tau_hip_flight = _clip(xp, p.swing_kp * (q1_flight - q1m) - p.swing_kd * qd1, -p.swing_max, p.swing_max)

    tau_hip = tau_hip_flight + stance * (tau_hip_stance - tau_hip_flight)
    tau_knee = tau_knee_flight + stance * (tau_knee_stance - tau_knee_flight)
    target_hip = q1m + (tau_hip + p.kd * qd1) / p.kp
    target_knee = q2m + (tau_knee + p.kd * qd2) / p.kp
    a_hip = (target_hip - Q_HIP0) / C.ACTION_SCALE
    a_knee = (target_knee - Q_KNEE0) / C.ACTION_SCALE
    return _clip(xp, xp.stack([a_hip, a_knee], axis=-1), -C.ACTION_CLIP, C.ACTION_CLIP)
