"""Scalar numba kernels of the per-step formulas, for the control loop inside MuJoCo's C threads.

:mod:`compiled` runs one design's spring + PD (per physics step) and its policy (per control step)
inside ``mujoco.rollout``, one scalar call per design, so the formulas cannot be the numpy/torch
expressions themselves (numba compiles neither ``arraymath``'s namespace nor dataclass-of-array inputs).
The knee command is built from the spring's and the PD's compiled forwards, which live beside their
array forms (:mod:`formulas.spring`, :mod:`formulas.actuation`); the reference policy's step
(:mod:`policy`) is written here **operation for operation in the same order** as its numpy formula
(IEEE 754 gives the same bits for the same operations; ``math.sin`` & co. are the C library's, the same
functions numpy calls for float64 on this platform), and ``tests/test_compiled.py`` checks it bit for
bit against the numpy formula on random states (NaN included), so a change to one that is not made in
the other fails a test instead of drifting. The learned actor's step is :func:`formulas.actor.learned_kernel`.

The reference policy's kernel (:func:`reference_compiled_kernel`) is registered with the simulator
(:mod:`acceleration`) by :mod:`policy_api`, beside the class, so it is there whenever the type is.
Division by zero follows numpy (``error_model="numpy"``: inf/NaN, never an exception in a C thread).
The kernels are closures over their constants (gains, weights), compiled with the callback in every
process.
"""
from __future__ import annotations

import math

from numba import njit

from objectives.mups import constants as C
from objectives.mups.acceleration import CompiledKernel
from objectives.mups.formulas import actuation
from objectives.mups.formulas import spring as spring_formula
from objectives.mups.formulas.scalar import np_max, np_min
from objectives.mups.formulas.spring import SpringParams
from objectives.mups.policy import Q_HIP0, Q_KNEE0, leg_length

JIT = dict(nogil=True, error_model="numpy", cache=False)


def spring_kernel(spring: SpringParams):
    """τ_s(q, k_s, l0, l2, l4) of the spring formula's compiled forward (:func:`formulas.spring.torque`) with
    the smoothing ``spring`` compiled in."""
    beta, threshold = float(spring.softplus_beta), float(spring.softplus_threshold)

    @njit(**JIT)
    def spring_torque(q, ks, l0, l2, l4):
        return spring_formula.torque(q, ks, l0, l2, l4, beta, threshold)

    return spring_torque


def knee_kernel(kp: float, kd: float, spring: SpringParams):
    """:func:`sim.knee_command` for one design: clip(τ_m + τ_s, ±35) − τ_m, τ_m the clipped PD torque."""
    spring_torque = spring_kernel(spring)
    kp, kd, clip = float(kp), float(kd), float(C.TORQUE_CLIP)

    @njit(**JIT)
    def knee_command(q, qd, target, ks, l0, l2, l4):
        tau_s = spring_torque(q, ks, l0, l2, l4)
        tau_m = actuation.pd_to(target, q, qd, kp, kd, clip)
        return actuation.clip(tau_m + tau_s, clip) - tau_m

    return knee_command


def reference_kernel(p) -> object:
    """:func:`policy.action` for one design (params ``p``: :class:`policy.PolicyParams`), writing the
    two actions after the ±6 clip into ``out``. Arguments: state q (5), v (5), extras (4: contact,
    angmom, CoM − hip x, z), design (4), the per-design and per-step rows (unused), last action
    (unused), out (2)."""
    spring_torque = spring_kernel(p.spring)
    h = 0.5 * C.CONTROL_DT
    two_l, minus_l, foa = 2.0 * C.THIGH_LENGTH, -C.THIGH_LENGTH, C.FOOT_OFFSET_ANGLE
    ell_td = leg_length(p.touchdown_knee)[0]
    k_v = p.leg_stiffness
    mg = p.mass * C.GRAVITY
    half_mass, half_kv, mg_apex = 0.5 * p.mass, 0.5 * k_v, mg * p.apex_height
    min_stroke, max_f = p.min_stroke, p.max_energy_force
    mass, knee_inertia, ssc = p.mass, p.knee_inertia, p.stance_spring_compensation
    pitch_kp, pitch_kd, pitch_inertia, hip_rotor = p.pitch_kp, p.pitch_kd, p.pitch_inertia, p.hip_rotor_inertia
    kp, kd, tdk = p.kp, p.kd, p.touchdown_knee
    fwd, pos_k, mds = p.forward_speed, p.position_k, p.max_drift_speed
    half_stance, pkv, mpl = 0.5 * p.stance_time, p.placement_kv, p.max_placement
    q1_td = 0.5 * (p.touchdown_knee + C.FOOT_OFFSET_ANGLE)
    swing_kp, swing_kd, swing_max = p.swing_kp, p.swing_kd, p.swing_max
    scale, aclip = C.ACTION_SCALE, C.ACTION_CLIP

    @njit(**JIT)
    def action(q, v, x, d, aux, step, last, out):
        bx, z, pitch = q[0], q[1], q[2]
        vx, vz = v[0], v[1]
        q1, q2, qd1, qd2 = q[3], q[4], v[3], v[4]
        stance = 1.0 if x[0] > 0.5 else 0.0
        q1m = q1 + h * qd1
        q2m = q2 + h * qd2
        half = 0.5 * (q2m + foa)
        ell = two_l * math.cos(half)
        dell = minus_l * math.sin(half)
        tau_s = spring_torque(q2m, d[0], d[1], d[2], d[3])
        squeeze = np_max(ell_td - ell, 0.0)
        energy = half_mass * vz * vz + mg * z + half_kv * squeeze * squeeze
        deficit = mg_apex - energy
        f_energy = np_min(np_max(deficit / np_max(squeeze, min_stroke), -max_f), max_f)
        extending = (1.0 if vz >= 0.0 else 0.0) * (1.0 if squeeze > 0.0 else 0.0)
        f_leg = np_max(k_v * squeeze + extending * f_energy, 0.0)
        knee_acc = (f_leg - mg) / (mass * dell)
        tau_knee_stance = f_leg * dell + knee_inertia * knee_acc - ssc * tau_s
        hip_acc = -0.5 * knee_acc
        flight_rate = x[1] / pitch_inertia
        psi = pitch + q1m + 0.5 * (q2m + foa)
        f_x = f_leg * math.sin(psi)
        f_z = f_leg * math.cos(psi)
        tau_through_com = x[2] * f_z - x[3] * f_x
        tau_hip_stance = tau_through_com + pitch_kp * pitch + pitch_kd * flight_rate + hip_rotor * hip_acc
        tau_knee_flight = kp * (tdk - q2m) - kd * qd2 - tau_s
        v_des = fwd - np_min(np_max(pos_k * bx, -mds), mds)
        x_foot = np_min(np_max(half_stance * vx + pkv * (vx - v_des), -mpl), mpl)
        leg_angle = -math.asin(x_foot / ell_td)
        q1_flight = leg_angle - pitch - q1_td
        tau_hip_flight = np_min(np_max(swing_kp * (q1_flight - q1m) - swing_kd * qd1, -swing_max), swing_max)
        tau_hip = tau_hip_flight + stance * (tau_hip_stance - tau_hip_flight)
        tau_knee = tau_knee_flight + stance * (tau_knee_stance - tau_knee_flight)
        target_hip = q1m + (tau_hip + kd * qd1) / kp
        target_knee = q2m + (tau_knee + kd * qd2) / kp
        out[0] = np_min(np_max((target_hip - Q_HIP0) / scale, -aclip), aclip)
        out[1] = np_min(np_max((target_knee - Q_KNEE0) / scale, -aclip), aclip)

    return action


def reference_compiled_kernel(policy) -> CompiledKernel:
    """The reference policy's kernel for the C loop (:class:`policy_api.ReferencePolicy`, which registers
    it with :mod:`acceleration` where it is defined): :func:`reference_kernel` of its parameters."""
    return CompiledKernel(("reference", policy.params), lambda: reference_kernel(policy.params))
