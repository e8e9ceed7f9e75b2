"""Batched closed loop of MUPS v2 in MuJoCo: P designs stepped in lockstep, 200 Hz physics, 50 Hz control.

One `mujoco.batch.Batch` holds the P simulations (bit-identical results at any thread count);
per control step the controller is called once for all P, per physics step the UPS spring
torque is computed for all P at once with the shared formula of :mod:`spring`.

Actuation (facts §2): the PD motors are MuJoCo actuators (force kp·(q* − q) − kd·q̇, force range
±35), so `implicitfast` integrates their damping implicitly, which an explicit K_d at dt 0.005
on the light shank does not tolerate well. The spring enters through a second knee actuator
whose command is clip(τ_m + τ_s, ±35) − τ_m with τ_m the clipped motor torque, which applies
both clips of the original exactly: the motor alone, then motor + spring.

Failures never raise: a termination contact (facts §1.4: net force > 1 N on torso, weights,
thigh or shank, read at the end of each control step as the original does), a pitch beyond
``pitch_limit``, or a diverged state (non-finite state or a MuJoCo warning) are recorded in the
Trajectory with the step at which they happened; the candidate is then frozen (its recorded
states repeat), so it can neither disturb the others nor emit NaN downstream.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import mujoco.batch
import numpy as np

from objectives.mups import constants as C
from objectives.mups.spring import DEFAULT_SPRING, SpringParams, spring_torque
from objectives.space import ConfigError

GAIN_CHOICES = {
    "consistent": C.GAINS_OBJECTIVE,  # simulator PD = the objective's PD (40, 1.0)
    "original": C.GAINS_SIM_ORIGINAL,  # the original simulator's PD (35, 1.5)
}
INTEGRATORS = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "euler": mujoco.mjtIntegrator.mjINT_EULER}

# The last physics step of a control step also computes the position and velocity stages, so that
# the velocity-stage sensors (CoM, angular momentum) describe the new state; the contact-force
# sensors keep the values of that last step, as the original's contact forces do.
VEL_STAGE = int(mujoco.mjtStage.mjSTAGE_VEL)
NO_STAGE = int(mujoco.mjtStage.mjSTAGE_NONE)

# Column layout of Trajectory.base / base_vel and of the controller's observation.
BASE_FIELDS = ("x", "z", "pitch")


@dataclass(frozen=True)
class SimSettings:
    """Simulator choices; defaults are the ones documented in NOTES.md."""

    gains: str = "consistent"  # key of GAIN_CHOICES
    integrator: str = "implicitfast"
    pitch_limit: float = 1.0  # rad; |pitch| beyond it counts as a fall
    contact_solref: tuple[float, float] = (0.01, 1.0)  # all geoms: time constant, damping ratio
    spring: SpringParams = DEFAULT_SPRING

    def __post_init__(self):
        if self.gains not in GAIN_CHOICES:
            raise ConfigError(f"objective.sim.gains: expected one of {sorted(GAIN_CHOICES)}, got {self.gains!r}")
        if self.integrator not in INTEGRATORS:
            raise ConfigError(f"objective.sim.integrator: expected one of {sorted(INTEGRATORS)}, got {self.integrator!r}")
        if not self.pitch_limit > 0:
            raise ConfigError(f"objective.sim.pitch_limit: must be > 0 rad, got {self.pitch_limit!r}")

    @property
    def kp_kd(self) -> tuple[float, float]:
        return GAIN_CHOICES[self.gains]


@dataclass
class Observation:
    """What the controller sees at the start of a control step; each field (..., k)."""

    base: np.ndarray  # (..., 3) x, z, pitch of the Torso origin (hip joint)
    base_vel: np.ndarray  # (..., 3) their world-frame rates
    q: np.ndarray  # (..., 2) hip, knee
    qd: np.ndarray  # (..., 2)
    contact: np.ndarray  # (...,) 1.0 when the foot's vertical contact force exceeds 1 N, else 0.0
    angmom: np.ndarray  # (...,) whole-robot angular momentum about its CoM, y (kg·m²/s)
    com: np.ndarray  # (..., 2) whole-robot CoM minus the hip, world x and z (m)


@dataclass
class Trajectory:
    """One batched rollout. States are sampled at the start of control step k (index k) and
    after the last step (index N); actions and motor torques belong to step k.

    A failed candidate's states repeat from its failure on (see ``fail_step``)."""

    design: np.ndarray  # (P, 4) physical
    base: np.ndarray  # (P, N+1, 3) x, z, pitch
    base_vel: np.ndarray  # (P, N+1, 3)
    q: np.ndarray  # (P, N+1, 2)
    qd: np.ndarray  # (P, N+1, 2)
    contact: np.ndarray  # (P, N+1) float 0/1, the foot contact flag the controller saw
    angmom: np.ndarray  # (P, N+1) angular momentum about the CoM (y)
    com: np.ndarray  # (P, N+1, 2) CoM minus hip (world x, z)
    action: np.ndarray  # (P, N, 2) policy action after the ±6 clip
    tau_motor_sim: np.ndarray  # (P, N, 2) simulator motor torque (clipped, no spring), substep mean
    tau_spring_sim: np.ndarray  # (P, N) spring torque applied after the sum clip, substep mean
    fell: np.ndarray  # (P,) bool
    diverged: np.ndarray  # (P,) bool
    fail_step: np.ndarray  # (P,) int: control step after which it failed, -1 if it did not
    reason: list[str] = field(default_factory=list)  # (P,) "" or a short text
    kp_kd: tuple[float, float] = C.GAINS_OBJECTIVE  # the simulator's PD gains

    @property
    def n_steps(self) -> int:
        return self.action.shape[1]

    @property
    def z_next(self) -> np.ndarray:
        """(P, N) base height after each step, z_{k+1}."""
        return self.base[:, 1:, 1]

    @property
    def failed(self) -> np.ndarray:
        return self.fell | self.diverged

    def observation(self, k: slice | int = slice(None, -1)) -> Observation:
        """The controller's inputs at the recorded steps (default: all N steps, (P, N, ...))."""
        return Observation(self.base[:, k], self.base_vel[:, k], self.q[:, k], self.qd[:, k], self.contact[:, k],
                           self.angmom[:, k], self.com[:, k])


Controller = Callable[[Observation, np.ndarray], np.ndarray]


def load_model(settings: SimSettings = SimSettings()) -> mujoco.MjModel:
    """The MJCF with the settings' gains, integrator and contact softness applied."""
    model = mujoco.MjModel.from_xml_path(str(C.MODEL_XML))
    kp, kd = settings.kp_kd
    for name in ("hip_pd", "knee_pd"):
        a = model.actuator(name).id
        model.actuator_gainprm[a, 0] = kp
        model.actuator_biasprm[a, 1:3] = (-kp, -kd)
    model.opt.integrator = INTEGRATORS[settings.integrator]
    model.geom_solref[:] = settings.contact_solref
    return model


class Simulator:
    """Reusable batched simulator; `rollout(design, controller)` runs one closed-loop episode."""

    def __init__(self, settings: SimSettings = SimSettings(), threads: int | None = None):
        self.settings = settings
        self.model = load_model(settings)
        self.threads = int(threads) if threads else (os.cpu_count() or 1)
        if self.threads < 1:
            raise ConfigError(f"objective.threads: must be >= 1, got {threads!r}")
        self._batches: dict[int, mujoco.batch.Batch] = {}
        m = self.model
        adr = lambda name: int(m.sensor_adr[m.sensor(name).id])
        self._foot_fz = adr("foot_contact") + 2
        self._angmom_y = adr("angmom") + 1
        self._com = adr("com") + np.array([0, 2])
        self._term_idx = np.array([adr(f"{b.lower()}_contact") + np.arange(3) for b in C.TERMINATION_BODIES])
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in ("root_x", "root_z", "root_pitch", "Hip", "Knee")])
        self._vadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in ("root_x", "root_z", "root_pitch", "Hip", "Knee")])
        if not (np.array_equal(self._qadr, np.arange(5)) and np.array_equal(self._vadr, np.arange(5))):
            raise RuntimeError("mups_v2.xml: expected qpos/qvel ordered root_x, root_z, root_pitch, Hip, Knee")

    def _batch(self, P: int) -> mujoco.batch.Batch:
        if P not in self._batches:
            self._batches[P] = mujoco.batch.Batch(self.model, P, nthread=min(self.threads, P), persistent=True)
        return self._batches[P]

    def rollout(self, design: np.ndarray, controller: Controller, n_steps: int = C.N_STEPS) -> Trajectory:
        """Reset (facts §1.6), one zero-action control step, then n_steps closed-loop steps."""
        design = np.ascontiguousarray(np.asarray(design, dtype=float).reshape(-1, 4))
        P, N = design.shape[0], int(n_steps)
        b = self._batch(P)
        b.reset()
        b.qpos = (*C.BASE0[:2], C.BASE0[2], *C.Q0)
        b.qvel = 0.0
        b.ctrl = 0.0
        b.forward()
        tr = _empty_trajectory(design, N, self.settings.kp_kd)
        with np.errstate(invalid="ignore", over="ignore"):  # a diverging candidate is flagged below
            self._loop(b, design, controller, tr, N)
        _freeze_failed(tr)
        return tr

    def _loop(self, b, design, controller, tr, N) -> None:
        """Warm-up step, then N control steps; the hot loop, so state lives in bound views."""
        kp, kd = self.settings.kp_kd
        spring = self.settings.spring
        P = design.shape[0]
        qpos, qvel, ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        sensor, warning = b.bind("sensordata"), b.warning
        alive = np.ones(P, bool)
        warn0 = warning[:, :, 0].sum(axis=1).copy()
        q_knee, qd_knee = qpos[:, 4], qvel[:, 4]
        motor_sum = np.empty((P, 2))
        spring_sum = np.empty(P)
        zero_action = np.zeros((P, 2))
        contact = np.zeros(P)
        angmom = np.zeros(P)
        com = np.zeros((P, 2))
        last = C.DECIMATION - 1
        for k in range(-C.WARMUP_STEPS, N):
            if k >= 0:
                _record_state(tr, k, qpos, qvel, contact, angmom, com)
                action = np.asarray(controller(tr.observation(k), design), dtype=float)
                action = np.minimum(np.maximum(action, -C.ACTION_CLIP), C.ACTION_CLIP)
                if not alive.all():
                    action[~alive] = 0.0
            else:
                action = zero_action
            target = C.Q0 + C.ACTION_SCALE * action
            ctrl[:, 0:2] = target
            kp_target = kp * target[:, 1]
            motor_sum[:] = 0.0
            spring_sum[:] = 0.0
            for sub in range(C.DECIMATION):
                tau_s = spring_torque(q_knee, design, spring)
                tau_m = kp_target - kp * q_knee - kd * qd_knee
                tau_m = np.minimum(np.maximum(tau_m, -C.TORQUE_CLIP), C.TORQUE_CLIP)
                tau_sum = np.minimum(np.maximum(tau_m + tau_s, -C.TORQUE_CLIP), C.TORQUE_CLIP)
                ctrl[:, 2] = tau_sum - tau_m
                spring_sum += ctrl[:, 2]
                b.step(stage=VEL_STAGE if sub == last else NO_STAGE)
                motor_sum += b.actuator_force[:, 0:2]
            contact = (np.abs(sensor[:, self._foot_fz]) > C.FOOT_CONTACT_FORCE).astype(float)
            angmom = sensor[:, self._angmom_y].copy()
            com = sensor[:, self._com] - qpos[:, 0:2]
            if k >= 0:
                tr.action[:, k] = action
                tr.tau_motor_sim[:, k] = motor_sum / C.DECIMATION
                tr.tau_spring_sim[:, k] = spring_sum / C.DECIMATION
                alive = self._check_failures(tr, k, alive, qpos, qvel, sensor, warning, warn0)
                if not alive.any():
                    _record_state(tr, k + 1, qpos, qvel, contact, angmom, com)
                    return
        _record_state(tr, N, qpos, qvel, contact, angmom, com)

    def _check_failures(self, tr, k, alive, qpos, qvel, sensor, warning, warn0) -> np.ndarray:
        """Flag candidates that fell or diverged during step k; returns the new alive mask."""
        forces = sensor[:, self._term_idx]  # (P, bodies, 3)
        hit = (forces * forces).sum(axis=2) > C.TERMINATION_FORCE ** 2
        state_ok = np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1)
        bad = ~state_ok | (warning[:, :, 0].sum(axis=1) > warn0) | hit.any(axis=1) \
            | (np.abs(qpos[:, 2]) > self.settings.pitch_limit)
        new = alive & bad
        for i in np.flatnonzero(new):
            tr.fail_step[i] = k
            warned = warning[i, :, 0].sum() > warn0[i]
            if warned or not state_ok[i]:
                tr.diverged[i] = True
                tr.reason[i] = f"diverged at step {k}" + (" (MuJoCo warning)" if warned else " (non-finite state)")
            else:
                tr.fell[i] = True
                bodies = [C.TERMINATION_BODIES[j] for j in np.flatnonzero(hit[i])]
                what = f"contact on {'+'.join(bodies)}" if bodies else f"pitch {qpos[i, 2]:+.2f} rad beyond the limit"
                tr.reason[i] = f"fell at step {k}: {what}"
        return alive & ~new


def _empty_trajectory(design: np.ndarray, N: int, kp_kd) -> Trajectory:
    P = design.shape[0]
    nan = lambda *shape: np.full(shape, np.nan)
    return Trajectory(design=design.copy(), base=nan(P, N + 1, 3), base_vel=nan(P, N + 1, 3), q=nan(P, N + 1, 2),
                      qd=nan(P, N + 1, 2), contact=np.zeros((P, N + 1)), angmom=np.zeros((P, N + 1)),
                      com=np.zeros((P, N + 1, 2)), action=np.zeros((P, N, 2)),
                      tau_motor_sim=np.zeros((P, N, 2)), tau_spring_sim=np.zeros((P, N)),
                      fell=np.zeros(P, bool), diverged=np.zeros(P, bool), fail_step=np.full(P, -1),
                      reason=[""] * P, kp_kd=tuple(kp_kd))


def _record_state(tr: Trajectory, k: int, qpos, qvel, contact, angmom, com) -> None:
    tr.base[:, k] = qpos[:, 0:3]
    tr.base_vel[:, k] = qvel[:, 0:3]
    tr.q[:, k] = qpos[:, 3:5]
    tr.qd[:, k] = qvel[:, 3:5]
    tr.contact[:, k] = contact
    tr.angmom[:, k] = angmom
    tr.com[:, k] = com


def _freeze_failed(tr: Trajectory) -> None:
    """From a failure on, repeat the last state before the failure and zero the actions, so that
    nothing downstream sees the motion after a fall or any diverged (possibly NaN) state."""
    for i in np.flatnonzero(tr.fail_step >= 0):
        k = tr.fail_step[i]
        last = k if tr.diverged[i] else k + 1  # a fall's landing state is real and finite
        for arr in (tr.base, tr.base_vel, tr.q, tr.qd, tr.contact, tr.angmom, tr.com):
            arr[i, last + 1:] = arr[i, last]
        tr.action[i, k + 1:] = 0.0
        tr.tau_motor_sim[i, k + 1:] = 0.0
        tr.tau_spring_sim[i, k + 1:] = 0.0
