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
formula (one for numpy and torch, in formulas/spring.py / policy.py) is traced once with symbolic arrays and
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
from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np

from objectives.mups import acceleration
from objectives.mups import constants as C
from objectives.mups.compiled import (
    CompiledBatch,
    CompiledStepper,
    callback_for,
    distinct_models,
    finish_trajectory,
    physics_steps,
)
from objectives.mups.compiled_kernels import knee_kernel
from objectives.mups.formulas.actuation import clip_action, clip_torque, pd_target, pd_torque_to
from objectives.mups.formulas.spring import DEFAULT_SPRING, SpringParams, spring_torque
from objectives.mups.numpy_program import Program, Symbol, compile_formula
from objectives.mups.policy_api import Policy
from objectives.mups.trajectory import (
    Observation,
    Trajectory,
    detect_failures,
    empty_trajectory,
    freeze_failed,
    store_records,
)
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


@dataclass(frozen=True)
class SimSettings:
    """Simulator choices; defaults are the ones documented in NOTES.md."""

    gains: str = "consistent"  # key of GAIN_CHOICES
    integrator: str = "implicitfast"
    pitch_limit: float = 1.0  # rad; |pitch| beyond it counts as a fall
    contact_solref: tuple[float, float] | None = None  # None: the model's own (mups_v2.xml); else every geom's solref
    spring: SpringParams = DEFAULT_SPRING
    compiled: bool = True  # the loop in MuJoCo's C threads (compiled.py); false: the Python loop (numpy programs)

    def __post_init__(self):
        if self.gains not in GAIN_CHOICES:
            raise ConfigError(f"objective.sim.gains: expected one of {sorted(GAIN_CHOICES)}, got {self.gains!r}")
        if self.integrator not in INTEGRATORS:
            raise ConfigError(f"objective.sim.integrator: expected one of {sorted(INTEGRATORS)}, got {self.integrator!r}")
        if not isinstance(self.compiled, bool):
            raise ConfigError(f"objective.sim.compiled: expected true or false, got {self.compiled!r}")
        if not self.pitch_limit > 0:
            raise ConfigError(f"objective.sim.pitch_limit: must be > 0 rad, got {self.pitch_limit!r}")

    @property
    def kp_kd(self) -> tuple[float, float]:
        return GAIN_CHOICES[self.gains]


def load_model(settings: SimSettings = SimSettings()) -> mujoco.MjModel:
    """The MJCF with the settings' gains, integrator and contact softness applied."""
    return configure(mujoco.MjModel.from_xml_path(str(C.MODEL_XML)), settings)


def configure(model: mujoco.MjModel, settings: SimSettings) -> mujoco.MjModel:
    """Apply the settings' gains, integrator and contact softness to a compiled model of mups_v2.xml
    (the XML's own, or one an MjSpec edit compiled: :mod:`payload`, :mod:`leg`); returns it."""
    kp, kd = settings.kp_kd
    for name in ("hip_pd", "knee_pd"):
        a = model.actuator(name).id
        model.actuator_gainprm[a, 0] = kp
        model.actuator_biasprm[a, 1:3] = (-kp, -kd)
    model.opt.integrator = INTEGRATORS[settings.integrator]
    if settings.contact_solref is not None:
        model.geom_solref[:] = settings.contact_solref
    return model


def knee_command(q_knee, qd_knee, target_knee, design, kp: float, kd: float, spring: SpringParams = DEFAULT_SPRING):
    """Command of the spring actuator for one physics step: clip(τ_m + τ_s, ±35) − τ_m, where τ_m is
    the clipped PD torque of the knee motor towards its target (actuation.pd_torque_to) and τ_s the
    UPS torque."""
    tau_s = spring_torque(q_knee, design, spring)
    tau_m = pd_torque_to(target_knee, q_knee, qd_knee, kp, kd)
    return clip_torque(tau_m + tau_s) - tau_m


def clipped_action(controller, obs: Observation, design):
    """The controller's action as float64, after the simulator's ±6 clip."""
    action = controller(obs, design)
    if not isinstance(action, Symbol):
        action = np.asarray(action, dtype=float)
    return clip_action(action)


class Simulator:
    """Reusable batched simulator; `rollout(design, policy)` runs one closed-loop episode."""

    def __init__(self, settings: SimSettings = SimSettings(), threads: int | None = None,
                 model: mujoco.MjModel | None = None, ndesign: int = 4):
        route_mujoco_warnings()
        self.settings = settings
        self.ndesign = int(ndesign)  # columns of a physical design: the spring's 4 (facts §4) + morphology (leg.py)
        # ``model``: a configured model of another body (payload.py: a torso payload); None: the XML's
        self.model = load_model(settings) if model is None else model
        self.threads = int(threads) if threads else (os.cpu_count() or 1)
        if self.threads < 1:
            raise ConfigError(f"objective.threads: must be >= 1, got {threads!r}")
        self._spaces: dict[int, _Workspace] = {}
        self._compiled: dict[int, object] = {}  # batch size -> compiled.CompiledBatch
        m = self.model
        adr = lambda name: int(m.sensor_adr[m.sensor(name).id])
        self._foot_fz = adr("foot_contact") + 2
        self._angmom_y = adr("angmom") + 1
        self._com = adr("com") + np.array([0, 2])
        self._term_idx = np.array([adr(f"{b.lower()}_contact") + np.arange(3) for b in C.TERMINATION_BODIES])
        self._sensors = {"foot_fz": self._foot_fz, "angmom_y": self._angmom_y, "com_x": int(self._com[0]),
                         "com_z": int(self._com[1]), "term": int(self._term_idx.ravel()[0]),
                         "nterm": int(self._term_idx.size)}
        if not np.array_equal(self._term_idx.ravel(), self._sensors["term"] + np.arange(self._term_idx.size)):
            raise RuntimeError("mups_v2.xml: expected the termination contact sensors to be adjacent")
        self._qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in ("root_x", "root_z", "root_pitch", "Hip", "Knee")])
        self._vadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in ("root_x", "root_z", "root_pitch", "Hip", "Knee")])
        if not (np.array_equal(self._qadr, np.arange(5)) and np.array_equal(self._vadr, np.arange(5))):
            raise RuntimeError("mups_v2.xml: expected qpos/qvel ordered root_x, root_z, root_pitch, Hip, Knee")

    def stepper(self, P: int) -> "_Workspace":
        """The reusable batch of P simulations with its step-wise API (reset, reset_rows, action,
        control_step and the live state views): what `rollout` drives, and what a vectorised
        training environment steps (objectives.mups.learned.env)."""
        return self._space(P)

    def _space(self, P: int) -> "_Workspace":
        if P not in self._spaces:
            self._spaces[P] = _Workspace(self, P)
        return self._spaces[P]

    def _batch(self, P: int) -> mujoco.batch.Batch:
        return self._space(P).batch

    def rollout(self, design: np.ndarray, policy: Policy, n_steps: int = C.N_STEPS,
                start_height: np.ndarray | None = None, models=None, activations: bool = False) -> Trajectory:
        """Reset (facts §1.6), one zero-action control step, then n_steps closed-loop steps of the
        policy (:class:`policy_api.Policy`) on the physical designs (P, ndesign); ``start_height`` (P,)
        offsets each row's initial hip height (None: the facts' start for all); ``models``: one
        MjModel per design (mups_leg, leg.py; distinct objects), None: the simulator's model for all.
        ``activations``: keep the policy's per-step activations in ``Trajectory.activations`` where the
        compiled loop can (:attr:`acceleration.CompiledKernel.activations`; the surrogate's pass reads them)."""
        design = np.ascontiguousarray(np.asarray(design, dtype=float).reshape(-1, self.ndesign))
        N = int(n_steps)
        if self.settings.compiled:
            policy.reset(design)
            kernel = acceleration.compiled_kernel(policy)
            if kernel is not None:
                return self.compiled_rollout(design, policy, kernel, N, start_height, models, activations)
        return self.python_rollout(design, policy, N, start_height, models)

    def path(self, policy: Policy, design: np.ndarray) -> tuple[str, str | None]:
        """Which loop :meth:`rollout` runs for ``policy`` on physical designs (P, ndesign): ("compiled", None)
        or ("python", why). Resets the policy (its kernel is asked for after a reset, as in a rollout).
        A compiled rollout still runs the rows that MuJoCo stopped with a warning through the Python loop."""
        if not self.settings.compiled:
            return "python", "objective.sim.compiled is false"
        policy.reset(np.ascontiguousarray(np.asarray(design, dtype=float).reshape(-1, self.ndesign)))
        if acceleration.compiled_kernel(policy) is None:
            return "python", f"the {policy.name!r} policy has no compiled kernel"
        return "compiled", None

    def compiled_batch(self, P: int):
        """The reusable compiled batch of P designs (:class:`compiled.CompiledBatch`)."""
        if P not in self._compiled:
            self._compiled[P] = CompiledBatch(self.model, P, self.threads, self._sensors, self.ndesign,
                                              self.settings.pitch_limit)
        return self._compiled[P]

    def compiled_callback(self, kernel):
        """The mjcb_control cfunc of the simulator's knee command and a policy kernel (cached per process)."""
        kp, kd = self.settings.kp_kd
        spring = self.settings.spring
        return callback_for(("knee", kp, kd, spring) + kernel.key,
                            lambda: (knee_kernel(kp, kd, spring), kernel.build()))

    def compiled_records(self, design: np.ndarray, policy: Policy, n_steps: int = C.N_STEPS,
                         start_height: np.ndarray | None = None, record_ctrl: bool = False):
        """(records, batch) of one rollout in MuJoCo's C threads (:mod:`compiled`); None if the policy
        has no compiled kernel."""
        design = np.ascontiguousarray(np.asarray(design, dtype=float).reshape(-1, self.ndesign))
        policy.reset(design)
        kernel = acceleration.compiled_kernel(policy)
        if kernel is None:
            return None
        return self._run_compiled(design, kernel, int(n_steps), start_height, record_ctrl)

    def _run_compiled(self, design, kernel, N: int, start_height, record_ctrl: bool = False, models=None,
                      activations: bool = False):
        batch = self.compiled_batch(design.shape[0])
        rec = batch.run(self.compiled_callback(kernel), design, N, kernel.aux(design) if kernel.aux else None,
                        kernel.step(N) if kernel.step else None, start_height, record_ctrl, models,
                        kernel.activations if activations else None)
        return rec, batch

    def compiled_rollout(self, design: np.ndarray, policy: Policy, kernel, N: int,
                         start_height: np.ndarray | None = None, models=None, activations: bool = False) -> Trajectory:
        """:meth:`rollout` in MuJoCo's C threads (:mod:`compiled`): the same Trajectory as the Python loop."""
        rec, _ = self._run_compiled(design, kernel, N, start_height, models=models, activations=activations)
        tr = empty_trajectory(design, N, self.settings.kp_kd)
        finish_trajectory(tr, rec)
        tr.activations = rec["acts"]

        stopped = np.flatnonzero(rec["count"] < physics_steps(N))
        if stopped.size:  # mujoco.rollout stops a design at its first MuJoCo warning; the Python loop does not
            sub = self.python_rollout(design[stopped], policy, N, None if start_height is None
                                      else np.asarray(start_height)[stopped],
                                      None if models is None else [models[i] for i in stopped])
            _copy_rows(tr, stopped, sub)
            tr.activations = None  # the Python loop's rows keep none
        return tr

    def python_rollout(self, design: np.ndarray, policy: Policy, N: int,
                       start_height: np.ndarray | None = None, models=None) -> Trajectory:
        """:meth:`rollout` through the Python loop (``objective.sim.compiled: false``)."""
        P = design.shape[0]
        ws = self._space(P)
        if models is not None or ws.models is not None:
            ws.set_models(models)
        ws.reset(design, start_height)
        policy.reset(design)
        tr = empty_trajectory(design, N, self.settings.kp_kd)
        with np.errstate(invalid="ignore", over="ignore"):  # a diverging candidate is flagged below
            rec = self._loop(ws, ws.controller_program(policy), N)
            store_records(tr, *(rec[k].swapaxes(0, 1) for k in "qvxas"))  # step-major -> design-major views
            detect_failures(tr, rec, self.settings.pitch_limit)
        freeze_failed(tr)
        return tr

    def _loop(self, ws: "_Workspace", control, N: int) -> dict:
        """Warm-up step, then N control steps; returns the step-major records.

        The hot loop: every array is a live view of the batch or a preallocated buffer, and the two
        formulas run as compiled programs (see Program). Failures are found afterwards from the
        records (detect_failures): a failed candidate keeps being simulated, independently of the
        others, and everything it records after its failure is discarded by freeze_failed, so
        the Trajectory is the same as if it had been stopped."""
        P = ws.P
        qpos, qvel, extras, action, term, warn = ws.qpos, ws.qvel, ws.extras, ws.action, ws.term, ws.warning[:, :, 0]
        control = control.run if control is not None else None
        rec = {"q": np.empty((N + 1, P, 5)), "v": np.empty((N + 1, P, 5)),
               "x": np.empty((N + 1, P, 4)),  # contact, angmom, com x, com z
               "a": np.empty((N, P, 2)), "s": np.empty((N, P, 3)),  # motor (2) and spring torque, substep mean
               "t": np.empty((N, P) + term.shape[1:]), "w": np.empty((N,) + warn.shape, warn.dtype),
               "w0": warn.sum(axis=1)}
        rec_q, rec_v, rec_x, rec_a, rec_s, rec_t, rec_w = (rec[k] for k in "qvxastw")
        generic, control_step, advance = control is None, ws.control_step, ws.advance
        for k in range(-C.WARMUP_STEPS, N):
            if k >= 0:
                np.copyto(rec_q[k], qpos)
                np.copyto(rec_v[k], qvel)
                np.copyto(rec_x[k], extras)
                if not generic:
                    if advance is not None:  # a compiled policy with memory: its state for step k
                        advance(k, action)
                    control()
                else:
                    obs = Observation(rec_q[k, :, 0:3], rec_v[k, :, 0:3], rec_q[k, :, 3:5], rec_v[k, :, 3:5],
                                      rec_x[k, :, 0], rec_x[k, :, 1], rec_x[k, :, 2:4])
                    np.copyto(action, clipped_action(lambda o, d: ws.policy.act(o, d, k), obs, ws.design))
            else:
                action.fill(0.0)
            control_step()
            if k >= 0:
                np.copyto(rec_a[k], action)
                np.divide(ws.sums, C.DECIMATION, rec_s[k])
                np.copyto(rec_t[k], term)
                np.copyto(rec_w[k], warn)
        np.copyto(rec_q[N], qpos)
        np.copyto(rec_v[N], qvel)
        np.copyto(rec_x[N], extras)
        return rec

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
        self.design = np.zeros((P, sim.ndesign))
        self.action = np.zeros((P, 2))
        self.extras = np.zeros((P, 4))  # contact flag, angular momentum, CoM − hip (x, z)
        self.sums = np.zeros((P, 3))  # per control step: motor torque (2) and spring command, summed
        self.motor_sum, self.spring_sum = self.sums[:, 0:2], self.sums[:, 2]
        self._contact, self._angmom, self._com = self.extras[:, 0], self.extras[:, 1], self.extras[:, 2:4]
        self._abs = np.zeros(P)
        self._contact_force = np.asarray(C.FOOT_CONTACT_FORCE)
        self.obs = Observation(self.qpos[:, 0:3], self.qvel[:, 0:3], self.qpos[:, 3:5], self.qvel[:, 3:5],
                               self._contact, self._angmom, self._com)
        kp, kd = sim.settings.kp_kd
        spring = sim.settings.spring
        self.physics = compile_formula(
            lambda q, qd, target, d: knee_command(q, qd, target, d, kp, kd, spring),
            [(self.qpos[:, 4], 2), (self.qvel[:, 4], 2), (self.ctrl_knee, 2), (self.design, 1)], self.ctrl_spring)
        if self.physics is None:  # not compilable (it should be): the same formula, called directly
            def physics():
                self.ctrl_spring[:] = knee_command(self.qpos[:, 4], self.qvel[:, 4], self.ctrl_knee, self.design,
                                                   kp, kd, spring)
            self.physics = physics
        self._physics_run = self.physics.run if isinstance(self.physics, Program) else self.physics
        targets = compile_formula(pd_target, [(self.action, 2)], self.ctrl_target)
        if targets is not None:
            targets.prepare()  # no design-only inputs: nothing to hoist, but keep the Program protocol
        self._targets = targets.run if targets is not None else None
        self.policy = None
        self.advance = None  # the compiled policy's state update before each control step (acceleration.compiled_step)
        self._controls: dict = {}
        self._stepper = None  # compiled.CompiledStepper of compiled_control_step, made on first use
        self._clipped = np.zeros((P, 2))  # the action it applies
        self.models = None  # per-simulation models (set_models), None: the simulator's model for all

    def set_models(self, models) -> None:
        """Step simulation i on ``models[i]`` (a training env's own payload, :mod:`payload`): models of
        mups_v2.xml's layout, each a separate object (the compiled step finds an env by its model's
        pointer); the compiled stepper is rebuilt on its next step."""
        if models is None:  # back to the simulator's model for all
            self.models = None
            self.batch.set_models(None)
            self._stepper = None
            return
        self.models = models = distinct_models(models, self.P, "set_models")
        self.batch.set_models(models)
        self._stepper = None

    def reset(self, design: np.ndarray, start_height: np.ndarray | None = None) -> None:
        b = self.batch
        b.reset(stage=NO_STAGE)  # the forward below computes the stages of the state written here
        self.qpos[:] = (*C.BASE0[:2], C.BASE0[2], *C.Q0)
        if start_height is not None:
            self.qpos[:, 1] += start_height
        self.qvel[:] = 0.0
        self.ctrl[:] = 0.0
        b.forward()
        np.copyto(self.design, design)
        self.extras.fill(0.0)
        if isinstance(self.physics, Program):
            self.physics.prepare()

    def controller_program(self, policy: Policy):
        """The policy's step (:func:`acceleration.compiled_step`: a traceable policy's ``act``, or a formula
        with state buffers and their ``advance``) compiled against this workspace's live observation;
        None if it offers none or cannot be compiled: the loop then calls ``policy.act`` with views of
        the recorded step. The policy is traced again for every rollout, so a changed policy (or
        changed parameters it reads) is never missed; only the code generation is cached."""
        self.policy = policy
        self.advance = None
        step = acceleration.compiled_step(policy)
        if step is None:
            return None
        prog = compile_formula(lambda obs, d, *state: clipped_action(lambda o, dd: step.formula(o, dd, *state), obs, d),
                               [(self.obs, 2), (self.design, 1)] + [(s, 2) for s in step.state], self.action,
                               cache=self._controls)
        if prog is not None:
            prog.prepare()
            self.advance = step.advance
        return prog

    def control_step(self) -> None:
        """Hold ``action`` for one control step: PD targets, DECIMATION physics steps, each with the
        spring command of the state it starts from (the knee-command formula), summing the motor and
        spring torques; the last also computes the velocity stage, so the sensors describe the new
        state; then the contact flag and the other extras of that state."""
        self.set_targets()
        self.sums.fill(0.0)
        physics, step = self._physics_run, self.batch.step
        spring_sum, spring_cmd, motor_sum, motor_force = self.spring_sum, self.ctrl_spring, self.motor_sum, self.motor_force
        for _ in range(C.DECIMATION - 1):
            physics()
            np.add(spring_sum, spring_cmd, spring_sum)
            step()
            np.add(motor_sum, motor_force, motor_sum)
        physics()  # the last substep also computes the velocity stage (sensors) of the new state
        np.add(spring_sum, spring_cmd, spring_sum)
        step(stage=VEL_STAGE)
        np.add(motor_sum, motor_force, motor_sum)
        self.read_extras()

    def compiled_control_step(self) -> None:
        """:meth:`control_step` with the PD targets and the knee command computed in MuJoCo's threads
        (:class:`compiled.CompiledStepper`, the training environment's path under
        ``objective.sim.compiled``): the same physics bit for bit; ``sums`` are not accumulated."""
        if self._stepper is None:
            kp, kd = self.sim.settings.kp_kd
            spring = self.sim.settings.spring
            self._stepper = CompiledStepper(self.batch, self.sim.model, ("knee", kp, kd, spring),
                                            lambda: knee_kernel(kp, kd, spring), self._clipped, self.design,
                                            models=self.models)
        np.copyto(self._clipped, self.action)
        self._stepper.step(VEL_STAGE)
        self.read_extras()

    def reset_rows(self, ids: np.ndarray, design_rows: np.ndarray, start_height=None) -> None:
        """Reset the simulations ``ids`` alone (facts §1.6) to new physical designs (len(ids), ndesign):
        the partial reset of a vectorised training environment; ``start_height`` (len(ids),) offsets
        their initial hip height (mups_leg: leg.start_offset)."""
        ids = np.asarray(ids, dtype=np.int64)
        if ids.size == 0:
            return
        b = self.batch
        b.reset(ids=ids, stage=NO_STAGE)
        self.qpos[ids] = (*C.BASE0[:2], C.BASE0[2], *C.Q0)
        if start_height is not None:
            self.qpos[ids, 1] += start_height
        self.qvel[ids] = 0.0
        self.ctrl[ids] = 0.0
        b.forward(ids=ids)
        self.design[ids] = design_rows
        self.extras[ids] = 0.0
        if isinstance(self.physics, Program):
            self.physics.prepare()

    def set_targets(self) -> None:
        """PD targets (actuation.pd_target) into ctrl[:, 0:2]."""
        if self._targets is not None:
            self._targets()
        else:
            np.copyto(self.ctrl_target, pd_target(self.action))

    def read_extras(self) -> None:
        """The foot-contact flag (1.0 / 0.0), angular momentum and CoM − hip of the state reached."""
        np.absolute(self.foot_fz, self._abs)
        np.greater(self._abs, self._contact_force, self._contact)  # bool into float64: 1.0 / 0.0
        np.copyto(self._angmom, self.angmom_y)
        np.subtract(self.com_xz, self.hip_xz, self._com)


def _copy_rows(tr: Trajectory, rows: np.ndarray, sub: Trajectory) -> None:
    """Rows ``rows`` of ``tr`` := the rows of ``sub`` (every array field, and the reasons)."""
    for name, value in vars(tr).items():
        if isinstance(value, np.ndarray) and name not in ("design", "activations"):
            value[rows] = getattr(sub, name)
    for i, r in enumerate(rows):
        tr.reason[int(r)] = sub.reason[i]
