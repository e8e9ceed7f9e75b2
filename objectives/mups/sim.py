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

Speed: the loop reads and writes the batch's live views through preallocated buffers, and the two
formulas it evaluates for all P candidates at every step, the knee command (spring + motor clip,
per physics step) and the controller (per control step), run as compiled numpy programs: the
formula (one for numpy and torch, in spring.py / policy.py) is traced once with symbolic arrays and
replayed as the same ufunc calls into fixed buffers, design-only calls hoisted to once per rollout,
so results are bit-identical to calling it (see "Compiled numpy programs" below). Controllers must
be pure functions of (observation, design): the simulator calls each once per rollout on traced
arrays; one it cannot trace is called per step as before.

MuJoCo's warnings (a diverging candidate) go to the Python logger of this module, never to a
MUJOCO_LOG.TXT in the working directory (:func:`route_mujoco_warnings`).
"""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import mujoco.batch
import numpy as np

from objectives.mups import constants as C
from objectives.mups.numpy_program import _Program, _Sym, _compile_or_none
from objectives.mups.spring import DEFAULT_SPRING, SpringParams, spring_torque
from objectives.space import ConfigError

_LOG = logging.getLogger(__name__)


def _log_mujoco_warning(message: str) -> None:
    _LOG.warning("MuJoCo: %s", message)


def route_mujoco_warnings() -> None:
    """Send MuJoCo's warnings to Python logging instead of stdout + MUJOCO_LOG.TXT in the cwd.

    Process-wide and idempotent: MuJoCo's own log file is switched off, and its legacy warning hook
    is set to this module's logger unless some other handler was installed first. The hook is
    called from the Batch's worker threads too; the bindings take the GIL for it (the Batch releases
    it while stepping), and logging is thread-safe.
    """
    cfg = mujoco.MjLogConfig.get()
    if cfg.logto_file:
        cfg.logto_file = False
        cfg.set()
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_log_mujoco_warning)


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
    contact_solref: tuple[float, float] | None = None  # None: the model's own (mups_v2.xml); else every geom's solref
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

    @property
    def counted(self) -> np.ndarray:
        """(P, N) bool: the steps the objective sums: up to and including a fall's step; none of a
        diverged candidate's (its fitness is a fixed penalty). The frozen states after a failure
        are never real steps."""
        N = self.n_steps
        last = np.where(self.fail_step >= 0, self.fail_step, N)
        counted = np.arange(N)[None, :] <= last[:, None]
        counted[self.diverged] = False
        return counted

    @property
    def steps_lost(self) -> np.ndarray:
        """(P,) control steps a fallen candidate did not take (0 otherwise): what the fall penalty counts."""
        return np.where(self.fell, self.n_steps - 1 - self.fail_step, 0)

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
    if settings.contact_solref is not None:
        model.geom_solref[:] = settings.contact_solref
    return model


def knee_command(q_knee, qd_knee, kp_target, design, kp: float, kd: float, spring: SpringParams = DEFAULT_SPRING):
    """Command of the spring actuator for one physics step: clip(τ_m + τ_s, ±35) − τ_m, where τ_m is
    the clipped PD torque kp·target − kp·q − kd·q̇ of the knee motor and τ_s the UPS torque."""
    tau_s = spring_torque(q_knee, design, spring)
    tau_m = kp_target - kp * q_knee - kd * qd_knee
    tau_m = np.minimum(np.maximum(tau_m, -C.TORQUE_CLIP), C.TORQUE_CLIP)
    tau_sum = np.minimum(np.maximum(tau_m + tau_s, -C.TORQUE_CLIP), C.TORQUE_CLIP)
    return tau_sum - tau_m


def clipped_action(controller: Controller, obs: Observation, design):
    """The controller's action as float64, after the simulator's ±6 clip."""
    action = controller(obs, design)
    if not isinstance(action, _Sym):
        action = np.asarray(action, dtype=float)
    return np.minimum(np.maximum(action, -C.ACTION_CLIP), C.ACTION_CLIP)


class Simulator:
    """Reusable batched simulator; `rollout(design, controller)` runs one closed-loop episode."""

    def __init__(self, settings: SimSettings = SimSettings(), threads: int | None = None):
        route_mujoco_warnings()
        self.settings = settings
        self.model = load_model(settings)
        self.threads = int(threads) if threads else (os.cpu_count() or 1)
        if self.threads < 1:
            raise ConfigError(f"objective.threads: must be >= 1, got {threads!r}")
        self._spaces: dict[int, _Workspace] = {}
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

    def _space(self, P: int) -> "_Workspace":
        if P not in self._spaces:
            self._spaces[P] = _Workspace(self, P)
        return self._spaces[P]

    def _batch(self, P: int) -> mujoco.batch.Batch:
        return self._space(P).batch

    def rollout(self, design: np.ndarray, controller: Controller, n_steps: int = C.N_STEPS) -> Trajectory:
        """Reset (facts §1.6), one zero-action control step, then n_steps closed-loop steps."""
        design = np.ascontiguousarray(np.asarray(design, dtype=float).reshape(-1, 4))
        P, N = design.shape[0], int(n_steps)
        ws = self._space(P)
        ws.reset(design)
        tr = _empty_trajectory(design, N, self.settings.kp_kd)
        with np.errstate(invalid="ignore", over="ignore"):  # a diverging candidate is flagged below
            rec = self._loop(ws, ws.controller_program(controller), N)
            _store_records(tr, rec)
            _detect_failures(tr, rec, self.settings.pitch_limit)
        _freeze_failed(tr)
        return tr

    def _loop(self, ws: "_Workspace", control, N: int) -> dict:
        """Warm-up step, then N control steps; returns the step-major records.

        The hot loop: every array is a live view of the batch or a preallocated buffer, and the two
        formulas run as compiled programs (see _Program). Failures are found afterwards from the
        records (_detect_failures): a failed candidate keeps being simulated, independently of the
        others, and everything it records after its failure is discarded by _freeze_failed, so
        the Trajectory is the same as if it had been stopped."""
        P = ws.P
        qpos, qvel, extras, action, sums = ws.qpos, ws.qvel, ws.extras, ws.action, ws.sums
        motor_sum, spring_sum, motor_force, spring_cmd = ws.motor_sum, ws.spring_sum, ws.motor_force, ws.ctrl_spring
        physics, step, term, warn = ws.physics, ws.batch.step, ws.term, ws.warning[:, :, 0]
        physics = physics.run if isinstance(physics, _Program) else physics
        control = control.run if control is not None else None
        rec = {"q": np.empty((N + 1, P, 5)), "v": np.empty((N + 1, P, 5)),
               "x": np.empty((N + 1, P, 4)),  # contact, angmom, com x, com z
               "a": np.empty((N, P, 2)), "s": np.empty((N, P, 3)),  # motor (2) and spring torque, substep mean
               "t": np.empty((N, P) + term.shape[1:]), "w": np.empty((N,) + warn.shape, warn.dtype),
               "w0": warn.sum(axis=1)}
        rec_q, rec_v, rec_x, rec_a, rec_s, rec_t, rec_w = (rec[k] for k in "qvxastw")
        generic, substeps = control is None, range(C.DECIMATION - 1)
        for k in range(-C.WARMUP_STEPS, N):
            if k >= 0:
                np.copyto(rec_q[k], qpos)
                np.copyto(rec_v[k], qvel)
                np.copyto(rec_x[k], extras)
                if not generic:
                    control()
                else:
                    obs = Observation(rec_q[k, :, 0:3], rec_v[k, :, 0:3], rec_q[k, :, 3:5], rec_v[k, :, 3:5],
                                      rec_x[k, :, 0], rec_x[k, :, 1], rec_x[k, :, 2:4])
                    np.copyto(action, clipped_action(ws.controller, obs, ws.design))
            else:
                action.fill(0.0)
            ws.set_targets()
            sums.fill(0.0)
            for _ in substeps:
                physics()
                np.add(spring_sum, spring_cmd, spring_sum)
                step()
                np.add(motor_sum, motor_force, motor_sum)
            physics()  # the last substep also computes the velocity stage (sensors) of the new state
            np.add(spring_sum, spring_cmd, spring_sum)
            step(stage=VEL_STAGE)
            np.add(motor_sum, motor_force, motor_sum)
            ws.read_extras()
            if k >= 0:
                np.copyto(rec_a[k], action)
                np.divide(sums, C.DECIMATION, rec_s[k])
                np.copyto(rec_t[k], term)
                np.copyto(rec_w[k], warn)
        np.copyto(rec_q[N], qpos)
        np.copyto(rec_v[N], qvel)
        np.copyto(rec_x[N], extras)
        return rec

    def profile_parts(self, design: np.ndarray, controller: Controller, n_steps: int = C.N_STEPS) -> dict:
        """Callables that each run one part of a rollout of these designs on its own, for the
        benchmark (surge_bench.bench): 'step' (the Batch.step calls, replaying a rollout's controls),
        'physics' (the knee-command program, once per physics step) and 'control' (the controller
        program, once per control step), and 'reset' (the batch reset that 'step' starts with).
        Each leaves the batch in some state: rollout resets it."""
        design = np.ascontiguousarray(np.asarray(design, dtype=float).reshape(-1, 4))
        tr = self.rollout(design, controller, n_steps)
        ws = self._space(design.shape[0])
        ws.reset(design)
        control = ws.controller_program(controller)
        targets = C.Q0 + C.ACTION_SCALE * tr.action
        N, b = tr.n_steps, ws.batch

        def step():
            ws.reset(design)
            for k in range(N):
                ws.ctrl_target[:] = targets[:, k]
                ws.ctrl_spring[:] = tr.tau_spring_sim[:, k]
                for sub in range(C.DECIMATION):
                    b.step(stage=VEL_STAGE if sub == C.DECIMATION - 1 else NO_STAGE)

        def physics():
            run = ws.physics
            for _ in range(N * C.DECIMATION):
                run()

        def control_part():
            if control is None:
                obs = tr.observation(0)
                for _ in range(N):
                    clipped_action(controller, obs, design)
            else:
                for _ in range(N):
                    control()

        return {"step": step, "physics": physics, "control": control_part, "reset": lambda: ws.reset(design)}


class _Workspace:
    """One batch size's Batch, its live views, the loop's buffers and the compiled programs."""

    def __init__(self, sim: Simulator, P: int):
        self.sim, self.P = sim, P
        self.batch = b = mujoco.batch.Batch(sim.model, P, nthread=min(sim.threads, P), persistent=True)
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.sensor, self.warning = b.bind("sensordata"), b.warning
        self.motor_force = b.bind("actuator_force")[:, 0:2]
        self.ctrl_target, self.ctrl_spring, self.ctrl_knee = self.ctrl[:, 0:2], self.ctrl[:, 2], self.ctrl[:, 1]
        self.foot_fz = self.sensor[:, sim._foot_fz]
        self.angmom_y = self.sensor[:, sim._angmom_y]
        c0, c1 = (int(i) for i in sim._com)
        self.com_xz = self.sensor[:, c0:c1 + 1:c1 - c0]
        self.hip_xz = self.qpos[:, 0:2]
        t = sim._term_idx
        flat = t.ravel()
        if np.array_equal(flat, np.arange(flat[0], flat[0] + flat.size)):  # one slice: a view
            self.term = self.sensor[:, flat[0]:flat[0] + flat.size].reshape(P, *t.shape)
        else:
            raise RuntimeError("mups_v2.xml: expected the termination contact sensors to be adjacent")
        self.design = np.zeros((P, 4))
        self.action = np.zeros((P, 2))
        self.kp_target = np.zeros(P)
        self.extras = np.zeros((P, 4))  # contact flag, angular momentum, CoM − hip (x, z)
        self.sums = np.zeros((P, 3))  # per control step: motor torque (2) and spring command, summed
        self.motor_sum, self.spring_sum = self.sums[:, 0:2], self.sums[:, 2]
        self._contact, self._angmom, self._com = self.extras[:, 0], self.extras[:, 1], self.extras[:, 2:4]
        self._scaled, self._abs = np.zeros((P, 2)), np.zeros(P)
        self._kp, self._scale = np.asarray(float(sim.settings.kp_kd[0])), np.asarray(C.ACTION_SCALE)
        self._q0, self._contact_force = C.Q0.copy(), np.asarray(C.FOOT_CONTACT_FORCE)
        self.obs = Observation(self.qpos[:, 0:3], self.qvel[:, 0:3], self.qpos[:, 3:5], self.qvel[:, 3:5],
                               self._contact, self._angmom, self._com)
        kp, kd = sim.settings.kp_kd
        spring = sim.settings.spring
        self.physics = _compile_or_none(
            lambda q, qd, kpt, d: knee_command(q, qd, kpt, d, kp, kd, spring),
            [(self.qpos[:, 4], 2), (self.qvel[:, 4], 2), (self.kp_target, 2), (self.design, 1)], self.ctrl_spring)
        if self.physics is None:  # not compilable (it should be): the same formula, called directly
            def physics():
                self.ctrl_spring[:] = knee_command(self.qpos[:, 4], self.qvel[:, 4], self.kp_target, self.design,
                                                   kp, kd, spring)
            self.physics = physics
        self.controller = None
        self._controls: dict = {}

    def reset(self, design: np.ndarray) -> None:
        b = self.batch
        b.reset(stage=NO_STAGE)  # the forward below computes the stages of the state written here
        self.qpos[:] = (*C.BASE0[:2], C.BASE0[2], *C.Q0)
        self.qvel[:] = 0.0
        self.ctrl[:] = 0.0
        b.forward()
        np.copyto(self.design, design)
        self.extras.fill(0.0)
        if isinstance(self.physics, _Program):
            self.physics.prepare()

    def controller_program(self, controller: Controller):
        """The controller compiled against this workspace's live observation (None if it cannot be:
        the loop then calls it with views of the recorded step). The controller is traced again for
        every rollout, so a changed controller (or changed parameters it reads) is never missed;
        only the code generation is cached."""
        self.controller = controller
        prog = _compile_or_none(lambda obs, d: clipped_action(controller, obs, d),
                                [(self.obs, 2), (self.design, 1)], self.action, cache=self._controls)
        if prog is not None:
            prog.prepare()
        return prog

    def set_targets(self) -> None:
        """PD targets q0 + 0.25·a into ctrl[:, 0:2], and kp·target of the knee for the spring command."""
        np.multiply(self._scale, self.action, self._scaled)
        np.add(self._q0, self._scaled, self.ctrl_target)
        np.multiply(self._kp, self.ctrl_knee, self.kp_target)

    def read_extras(self) -> None:
        """The foot-contact flag (1.0 / 0.0), angular momentum and CoM − hip of the state reached."""
        np.absolute(self.foot_fz, self._abs)
        np.greater(self._abs, self._contact_force, self._contact)  # bool into float64: 1.0 / 0.0
        np.copyto(self._angmom, self.angmom_y)
        np.subtract(self.com_xz, self.hip_xz, self._com)


def _store_records(tr: Trajectory, rec: dict) -> None:
    """Step-major records (N+1, P, ...) into the Trajectory's candidate-major arrays."""
    q, v, x = rec["q"], rec["v"], rec["x"]
    tr.base[:] = q[:, :, 0:3].transpose(1, 0, 2)
    tr.q[:] = q[:, :, 3:5].transpose(1, 0, 2)
    tr.base_vel[:] = v[:, :, 0:3].transpose(1, 0, 2)
    tr.qd[:] = v[:, :, 3:5].transpose(1, 0, 2)
    tr.contact[:] = x[:, :, 0].T
    tr.angmom[:] = x[:, :, 1].T
    tr.com[:] = x[:, :, 2:4].transpose(1, 0, 2)
    tr.action[:] = rec["a"].transpose(1, 0, 2)
    tr.tau_motor_sim[:] = rec["s"][:, :, 0:2].transpose(1, 0, 2)
    tr.tau_spring_sim[:] = rec["s"][:, :, 2].T


def _detect_failures(tr: Trajectory, rec: dict, pitch_limit: float) -> None:
    """Flag, for each candidate, the first control step k after which it fell or diverged, with the
    reason (facts §1.4 and the module doc), from the state, contact forces and MuJoCo warning
    counters recorded at the end of every step (the same tests, on the same values, as a check
    at the end of each step)."""
    q_end, v_end = rec["q"][1:], rec["v"][1:]  # (N, P, 5): the state after step k
    forces, counts = rec["t"], rec["w"]  # (N, P, bodies, 3), (N, P, warnings)
    N, P = forces.shape[:2]
    if N == 0:
        return
    # each test is skipped where a cheap one shows it cannot fire: no force at all, all finite, no warning
    hit = np.zeros(forces.shape[:3], bool)
    touched = forces.reshape(N, -1).any(axis=1)
    if touched.any():
        f = forces[touched]
        hit[touched] = (f * f).sum(axis=3) > C.TERMINATION_FORCE ** 2
    if np.isfinite(q_end.sum() + v_end.sum()):
        state_ok = np.ones((N, P), bool)
    else:
        state_ok = np.isfinite(q_end).all(axis=2) & np.isfinite(v_end).all(axis=2)
    if counts.any() or rec["w0"].any():
        warned = counts.sum(axis=2) > rec["w0"]
    else:
        warned = np.zeros((N, P), bool)
    bad = ~state_ok | warned | hit.any(axis=2) | (np.abs(q_end[:, :, 2]) > pitch_limit)
    for i in np.flatnonzero(bad.any(axis=0)):
        k = int(np.argmax(bad[:, i]))
        tr.fail_step[i] = k
        if warned[k, i] or not state_ok[k, i]:
            tr.diverged[i] = True
            tr.reason[i] = f"diverged at step {k}" + (" (MuJoCo warning)" if warned[k, i] else " (non-finite state)")
        else:
            tr.fell[i] = True
            bodies = [C.TERMINATION_BODIES[j] for j in np.flatnonzero(hit[k, i])]
            what = f"contact on {'+'.join(bodies)}" if bodies else f"pitch {q_end[k, i, 2]:+.2f} rad beyond the limit"
            tr.reason[i] = f"fell at step {k}: {what}"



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
