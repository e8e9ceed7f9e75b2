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



# ---------------------------------------------------------------------------------------------
# Compiled numpy programs.
#
# The loop evaluates two formulas for P candidates at every step: the knee command (spring and
# motor clip, per physics step) and the controller (per control step). Each is a few dozen numpy
# calls on (P,) arrays, so numpy's per-call overhead (allocation, scalar conversion, dispatch) is
# most of their cost. The formulas stay written once, in spring.py / policy.py / above, for numpy
# and torch alike; here they are *traced*: called once with _Sym inputs that record every ufunc
# call (through __array_ufunc__), then replayed as straight-line code that calls the same ufuncs
# with the same operands in the same order into preallocated buffers (out=), reading the batch's
# live views directly. The results are therefore bit-identical to calling the formula (checked on
# every compile, by replaying and comparing every buffer with the traced values). Calls whose
# inputs depend on the design only (c = l1 + l4, l2², ...) run once per rollout (prepare()),
# repeated calls on the same operands run once, and calls that return an operand bit for bit are
# dropped (x·1.0, x/1.0, a clip of an already clipped value; a comparison times 1.0 becomes the
# comparison written into a float64 buffer). A formula that does something the tracer does not
# model (data-dependent Python control flow, reductions, fancy indexing, ...) makes tracing fail,
# and it is then called as before, once per step, with plain arrays. Numbers on one evaluate of
# 16 designs: the knee command is 33 numpy calls per physics step, the policy 124 per control
# step, ~0.3 µs each; the rollout's ~25 000 calls are most of what evaluate adds to mj_step.
# ---------------------------------------------------------------------------------------------


class _TraceError(Exception):
    """The traced function did something the compiled program cannot replay exactly."""


_SCALARS = (bool, int, float, np.bool_, np.integer, np.floating)
_KEYWORD_OUT = (np.maximum, np.minimum)  # numpy 2.4 deprecates (and slows down) their positional out
_COMPARISONS = (np.greater, np.greater_equal, np.less, np.less_equal, np.equal, np.not_equal)


class _Sym:
    """A traced array: an input or the result of one numpy call; `value` holds its actual value."""

    __slots__ = ("tracer", "idx", "value", "stage")

    def __init__(self, tracer, idx, value, stage):
        self.tracer, self.idx, self.value, self.stage = tracer, idx, value, stage

    shape = property(lambda self: self.value.shape)
    ndim = property(lambda self: self.value.ndim)
    dtype = property(lambda self: self.value.dtype)
    size = property(lambda self: self.value.size)

    def __len__(self):
        return len(self.value)

    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        if method != "__call__" or kwargs or ufunc.nout != 1:
            raise _TraceError(f"np.{ufunc.__name__}.{method} with {sorted(kwargs)}")
        return self.tracer.ufunc(ufunc, inputs)

    def __array_function__(self, func, types, args, kwargs):
        if func is np.stack:
            return self.tracer.stack(*args, **kwargs)
        if func is np.where:
            return self.tracer.where(*args, **kwargs)
        raise _TraceError(f"np.{func.__name__}")

    def __getitem__(self, key):
        return self.tracer.view(self, key)

    def __bool__(self):
        raise _TraceError("truth value of a traced array (data-dependent control flow)")

    def __array__(self, *args, **kwargs):
        raise _TraceError("conversion of a traced array to a plain array")

    def __iter__(self):
        raise _TraceError("iteration over a traced array")

    __hash__ = object.__hash__

    def _op(ufunc, reflected=False):
        if reflected:
            return lambda self, other: self.tracer.ufunc(ufunc, (other, self))
        return lambda self, other: self.tracer.ufunc(ufunc, (self, other))

    __add__, __radd__ = _op(np.add), _op(np.add, True)
    __sub__, __rsub__ = _op(np.subtract), _op(np.subtract, True)
    __mul__, __rmul__ = _op(np.multiply), _op(np.multiply, True)
    __truediv__, __rtruediv__ = _op(np.true_divide), _op(np.true_divide, True)
    __lt__, __le__, __gt__, __ge__ = _op(np.less), _op(np.less_equal), _op(np.greater), _op(np.greater_equal)
    __eq__, __ne__ = _op(np.equal), _op(np.not_equal)
    __and__, __or__ = _op(np.bitwise_and), _op(np.bitwise_or)
    del _op

    def __neg__(self):
        return self.tracer.ufunc(np.negative, (self,))

    def __abs__(self):
        return self.tracer.ufunc(np.absolute, (self,))

    def __invert__(self):
        return self.tracer.ufunc(np.invert, (self,))


class _Tracer:
    """Records the numpy calls of one function call on _Sym inputs (nodes in call order). Each
    node's key (call, operands by node index, constants by value) serves both to reuse a repeated
    call and as the trace's signature: equal key sequences compile to the same program."""

    def __init__(self):
        self.nodes: list[tuple] = []  # (kind, payload, value, stage)
        self.keys: list = []
        self._cse: dict = {}

    def _new(self, kind, payload, value, stage, key) -> _Sym:
        sym = _Sym(self, len(self.nodes), value, stage)
        self.nodes.append((kind, payload, value, stage))
        self.keys.append(key)
        self._cse[key] = sym
        return sym

    def input(self, array: np.ndarray, stage: int) -> _Sym:
        return self._new("input", array, array, stage, ("input", id(array), stage))

    def _operands(self, inputs):
        """(operands, key parts, values, stage) of a call's arguments: _Sym or constants."""
        args, key, vals, stage = [], [], [], 0
        for a in inputs:
            if type(a) is _Sym:
                if a.tracer is not self:
                    raise _TraceError("a traced array of another trace")
                key.append(a.idx)
                vals.append(a.value)
                stage = max(stage, a.stage)
            elif type(a) is float:
                key.append(("f", a.hex()))
                vals.append(a)
            elif isinstance(a, _SCALARS):
                key.append((type(a).__name__, repr(a)))
                vals.append(a)
            elif isinstance(a, np.ndarray):
                a = a.copy()
                key.append(("a", a.dtype.str, a.shape, a.tobytes()))
                vals.append(a)
            else:
                raise _TraceError(f"operand of type {type(a).__name__}")
            args.append(a)
        return args, tuple(key), vals, stage

    def ufunc(self, ufunc, inputs) -> _Sym:
        # fast path for the usual operands (traced arrays and Python floats); else the general one
        key, vals, stage = [ufunc], [], 0
        for a in inputs:
            t = type(a)
            if t is _Sym and a.tracer is self:
                key.append(a.idx)
                vals.append(a.value)
                if a.stage > stage:
                    stage = a.stage
            elif t is float:
                key.append(("f", a.hex()))
                vals.append(a)
            else:
                args, key, vals, stage = self._operands(inputs)
                key = (ufunc,) + key
                break
        else:
            args, key = list(inputs), tuple(key)
        hit = self._cse.get(key)
        if hit is not None:
            return hit
        if len(args) == 2:
            same = self._identity(ufunc, args)
            if same is not None:
                self._cse[key] = same
                return same
        value = ufunc(*vals)  # the caller holds np.errstate(all="ignore")
        if not isinstance(value, np.ndarray):
            raise _TraceError(f"np.{ufunc.__name__} gave a scalar")
        if ufunc is np.multiply:  # bool comparison * 1.0: the comparison writes 1.0 / 0.0 into a float64 buffer
            for b, one in ((args[0], args[1]), (args[1], args[0])):
                if type(b) is _Sym and type(one) is float and one == 1.0 and value.dtype == np.float64 \
                        and b.value.dtype == np.bool_ and b.value.shape == value.shape:
                    kind, payload = self.nodes[b.idx][:2]
                    if kind == "ufunc" and len(payload) == 2 and payload[0] in _COMPARISONS:
                        return self._new("ufunc", (payload[0], payload[1], value.dtype), value, b.stage, key)
        return self._new("ufunc", (ufunc, args), value, stage, key)

    def _identity(self, ufunc, args) -> _Sym | None:
        """The operand that a call returns unchanged, bit for bit (IEEE 754), or None:
        x·1.0, 1.0·x and x/1.0 on float64 x; max(max(x, a), a), min(min(x, b), b); and the second of
        two equal clips, max(min(max(x, a'), b), a) with a' >= a, b >= a and min(max(min(x, b'), a), b)
        with b' <= b, a <= b (the value is already in range; np.maximum/minimum return a NaN operand)."""
        x, c = args
        if ufunc is np.multiply or ufunc is np.true_divide:
            for x, one in ((args[0], args[1]), (args[1], args[0])) if ufunc is np.multiply else ((x, c),):
                if type(x) is _Sym and type(one) is float and one == 1.0 and x.value.dtype == np.float64:
                    return x
            return None
        if (ufunc is not np.maximum and ufunc is not np.minimum) or type(x) is not _Sym or type(c) is not float \
                or x.value.dtype != np.float64:
            return None
        inner = self._bound(x)
        if inner is None:
            return None
        f, t, c1 = inner
        if f is ufunc and c1 == c:
            return x
        lo_side = ufunc is np.maximum  # max(S, a): is S >= a already?
        if f is (np.minimum if lo_side else np.maximum) and (c1 >= c if lo_side else c1 <= c):
            inner2 = self._bound(t)
            if inner2 is not None and inner2[0] is ufunc and (inner2[2] >= c if lo_side else inner2[2] <= c):
                return x
        return None

    def _bound(self, sym: _Sym):
        """(np.maximum | np.minimum, operand, float bound) if sym is such a call, else None."""
        kind, payload = self.nodes[sym.idx][:2]
        if kind != "ufunc" or len(payload) != 2 or payload[0] not in (np.maximum, np.minimum):
            return None
        t, c = payload[1]
        if type(t) is not _Sym or type(c) is not float:
            return None
        return payload[0], t, c

    def view(self, sym: _Sym, key) -> _Sym:
        parts = key if isinstance(key, tuple) else (key,)
        if not all(p is Ellipsis or p is None or isinstance(p, (int, slice)) for p in parts):
            raise _TraceError(f"indexing with {key!r} (only basic indexing is replayed)")
        ckey = ("view", sym.idx, repr(key))
        hit = self._cse.get(ckey)
        if hit is not None:
            return hit
        return self._new("view", (sym, key), sym.value[key], sym.stage, ckey)

    def stack(self, arrays, axis=0, out=None, **kwargs):
        if out is not None or kwargs:
            raise _TraceError("np.stack with out/dtype/casting")
        args, key, vals, stage = self._operands(arrays)
        key = ("stack", axis) + key
        hit = self._cse.get(key)
        if hit is not None:
            return hit
        return self._new("stack", (args, axis), np.stack(vals, axis=axis), stage, key)

    def where(self, cond, x=None, y=None):
        if x is None or y is None:
            raise _TraceError("np.where with one argument")
        args, key, vals, stage = self._operands((cond, x, y))
        key = ("where",) + key
        hit = self._cse.get(key)
        if hit is not None:
            return hit
        return self._new("where", args, np.where(*vals), stage, key)


class _Program:
    """A traced formula as two generated functions over preallocated buffers: `prepare()` for the
    calls that depend on the design (stage 1) and `run()` for the rest (stage 2)."""

    def __init__(self, signature, prepare, run, n_calls, source, env):
        self.signature, self.prepare, self.run, self.n_calls = signature, prepare, run, n_calls
        self.source, self.env = source, env  # the generated code and its objects, for inspection

    def __call__(self):
        self.run()


def _constant(c):
    """A call's constant operand as the replay passes it: Python scalars as 0-d arrays of the
    dtype numpy gives them (a 0-d array skips the per-call scalar conversion; the compile-time
    check below confirms the result is the same), arrays as private copies."""
    if isinstance(c, np.ndarray):
        return c.copy()
    return np.asarray(c)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and \
        np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


def _trace(fn, inputs):
    """Call fn on _Sym versions of inputs [(array or Observation, stage)]; returns tracer, result."""
    tracer = _Tracer()
    args = []
    for value, stage in inputs:
        if isinstance(value, Observation):
            args.append(Observation(*(tracer.input(getattr(value, f), stage) for f in value.__dataclass_fields__)))
        else:
            args.append(tracer.input(value, stage))
    result = fn(*args)
    if not isinstance(result, _Sym) or result.tracer is not tracer:
        raise _TraceError("the result does not depend on the traced inputs")
    return tracer, result


def _compile(tracer: _Tracer, result: _Sym, out: np.ndarray, signature) -> _Program:
    nodes = tracer.nodes
    live = [False] * len(nodes)
    uses = [0] * len(nodes)

    def operands(i):
        kind, payload = nodes[i][0], nodes[i][1]
        if kind == "ufunc":
            return payload[1]
        if kind == "view":
            return [payload[0]]
        if kind == "stack":
            return payload[0]
        if kind == "where":
            return payload
        return []

    stack = [result.idx]
    while stack:
        i = stack.pop()
        if live[i]:
            continue
        live[i] = True
        for a in operands(i):
            if isinstance(a, _Sym):
                uses[a.idx] += 1
                stack.append(a.idx)
    if nodes[result.idx][0] in ("input", "view"):
        raise _TraceError("the result is an input or a view of one")
    if result.shape != out.shape or result.dtype != out.dtype:
        raise _TraceError(f"result {result.dtype}{result.shape} does not fit the output {out.dtype}{out.shape}")

    names: dict[int, str] = {}
    env: dict[str, object] = {}

    def name(obj) -> str:
        if id(obj) not in names:
            names[id(obj)] = f"v{len(names)}"
            env[names[id(obj)]] = obj
        return names[id(obj)]

    buffers: dict[int, np.ndarray] = {}
    owned: set[int] = set()  # nodes whose buffer holds their value at the end (checked below)
    lines: dict[int, list[str]] = {1: [], 2: []}

    def arg(a) -> str:
        return name(buffers[a.idx]) if isinstance(a, _Sym) else name(_constant(a))

    for i, (kind, payload, value, stage) in enumerate(nodes):
        if not live[i]:
            continue
        if kind == "input":
            buffers[i] = payload
            continue
        if kind == "view":
            buffers[i] = buffers[payload[0].idx][payload[1]]
            continue
        if stage == 0:
            raise _TraceError("a call on constants only")
        if kind == "ufunc":
            ufunc, args = payload[:2]
            with np.errstate(all="ignore"):  # the replay's operands give the same result (dtype, bits)
                check = np.asarray(ufunc(*(a.value if isinstance(a, _Sym) else _constant(a) for a in args)))
            if len(payload) == 3:  # a comparison written into a float64 buffer
                check = check.astype(payload[2])
            if not _same_bits(check, value):
                raise _TraceError(f"np.{ufunc.__name__} with 0-d constants differs from the traced call")
        buf = out if i == result.idx else None
        if kind == "where":
            cond, x, y = payload
            if buf is None and isinstance(y, _Sym) and uses[y.idx] == 1 and y.idx in owned \
                    and y.shape == value.shape and y.dtype == value.dtype:
                buf = buffers[y.idx]  # y's only use: overwrite it in place
                owned.discard(y.idx)
                lines[stage].append(f"copyto({name(buf)}, {arg(x)}, where={arg(cond)})")
            else:
                buf = np.empty(value.shape, value.dtype) if buf is None else buf
                lines[stage].append(f"copyto({name(buf)}, {arg(y)})")
                lines[stage].append(f"copyto({name(buf)}, {arg(x)}, where={arg(cond)})")
        else:
            buf = np.empty(value.shape, value.dtype) if buf is None else buf
            if kind == "ufunc":
                out_arg = f"out={name(buf)}" if ufunc in _KEYWORD_OUT else name(buf)
                lines[stage].append(f"{name(ufunc)}({', '.join(arg(a) for a in args)}, {out_arg})")
            else:  # stack
                arrays, axis = payload
                axis = axis % value.ndim
                for j, a in enumerate(arrays):
                    slot = buf[(slice(None),) * axis + (j,)]
                    lines[stage].append(f"copyto({name(slot)}, {arg(a)})")
        buffers[i] = buf
        owned.add(i)
    env["copyto"] = np.copyto

    fns, sources = {}, {}
    for stage in (1, 2):
        body = "\n".join(f"        {line}" for line in lines[stage]) or "        pass"
        params = ", ".join(sorted(env))
        src = f"def make({params}):\n    def run():\n{body}\n    return run\n"
        sources[stage] = lines[stage]
        namespace: dict = {}
        exec(compile(src, f"<compiled stage {stage}>", "exec"), namespace)
        fns[stage] = namespace["make"](**env)
    prog = _Program(signature, fns[1], fns[2], (len(lines[1]), len(lines[2])), sources, env)
    with np.errstate(all="ignore"):
        prog.prepare()
        prog.run()
    for i in owned:
        if not _same_bits(buffers[i], nodes[i][2]):
            raise _TraceError(f"replay of node {i} ({nodes[i][0]}) differs from the traced value")
    return prog


def _compile_or_none(fn, inputs, out: np.ndarray, cache: dict | None = None) -> _Program | None:
    """Trace fn on inputs and compile it to write `out`; None where it cannot be replayed exactly.
    With a cache, a trace with a known signature reuses that program (same inputs, same calls)."""
    try:
        with np.errstate(all="ignore"):
            tracer, result = _trace(fn, inputs)
    except Exception as exc:  # whatever a traced function does that plain arrays allow but _Sym not
        _LOG.debug("not compiled, called per step instead: %r", exc)
        return None
    signature = (tuple(tracer.keys), result.idx)
    if cache is not None and signature in cache:
        return cache[signature]
    try:
        prog = _compile(tracer, result, out, signature)
    except _TraceError as exc:
        _LOG.debug("not compiled, called per step instead: %s", exc)
        return None
    except Exception as exc:  # a bug here must not stop a rollout: the plain call gives the same numbers
        _LOG.warning("compiling %r failed, called per step instead: %r", fn, exc)
        return None
    if cache is not None:
        if len(cache) > 8:
            cache.clear()
        cache[signature] = prog
    return prog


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
