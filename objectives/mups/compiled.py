"""The closed loop inside MuJoCo's C threads: a batch of designs is one ``mujoco.rollout`` call.

``objective.sim.compiled: true`` (default). The per-physics-step knee command (spring + motor
clip, :func:`sim.knee_command`) and the per-control-step policy run in a numba ``@cfunc`` that is
installed as ``mjcb_control`` for the duration of one rollout; MuJoCo calls it inside ``mj_step``
(after the position and velocity stages, before actuation) on ``mujoco.rollout``'s native threads,
with the GIL released. One ``MjModel`` per design (copies of the simulator's model: the callback
finds its design by the model pointer), one ``MjData`` per thread (it finds the data's arrays by the
data pointer), both through tables of raw addresses in one preallocated int64 header whose address
is compiled in (numba freezes global arrays as read-only constants, so all per-step state lives
behind raw addresses). The callback writes everything the cost, the failure rule and the
surrogate need into preallocated arrays: states, contact flag, angular momentum, CoM at the start
of every control step, actions, substep-mean motor and spring torques, and the failure rule's code of
every control step (:func:`trajectory.step_failure`, the rule's one statement, on the state after the
step and its termination contacts), so that after the rollout only the first failure is looked up.

Why this route (and not a MuJoCo plugin): the callback needs no C toolchain and no shared library
to build and load, it is compiled from the same Python constants (gains, policy parameters,
checkpoint weights), and ``mujoco.rollout`` already gives native threads, per-thread MjData and
per-design MjModel; measured cost of the callback itself: docs/engine_room.md, "The control loop in MuJoCo's C threads".

Timing inside one physics step t (4 per control step, control step c = t // 4, c = 0 the warm-up):
the callback at t sees the state reached after step t − 1 with its position/velocity sensors
(CoM, angular momentum) already computed, and still holds the acceleration-stage sensors (contact
forces) and ``actuator_force`` of step t − 1, exactly what the Python loop reads after each
``Batch.step`` (:class:`sim._Workspace`). So at t = 4(k + 1) it closes control step k − 1 (torque
means), records state k, the failure code of step k − 1 (that state and step k − 1's termination
contacts) and computes action k. The rollout runs one extra
physics step (4(N + 1) + 1 in all) whose callback records the final state N.

``mujoco.rollout`` stops stepping a trajectory at its first MuJoCo warning (it fills the rest of
its own outputs with the last state): the callback count then says at which physics step it
happened, which is the control step the Python loop's warning counters flag (rule of
:func:`trajectory.detect_failures`); its unreached records are never written (its failure codes
are zeroed before every rollout), and the design is rerun through the Python loop, whose rows replace
all of its rows (:meth:`sim.Simulator.compiled_rollout`). ``mjcb_control`` is process-global: rollouts are serialised by a
lock, the callback is installed only while one runs (and restored to None after, even on an error),
another component's callback is refused with one clear line, and the callback ignores any model it
does not know (any other MuJoCo user in the process steps as if it were not there).
"""
from __future__ import annotations

import copy
import threading
from enum import IntEnum

import mujoco
import mujoco.rollout
import numpy as np
from numba import carray, cfunc, njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from objectives.mups import constants as C
from objectives.mups.formulas.actuation import clip
from objectives.mups.trajectory import TERMINATION_FORCE_SQ, fill_from_design_major, step_failure, write_reasons
from objectives.space import ConfigError

# --- raw addresses --------------------------------------------------------------------------------


@intrinsic
def _ptr(typingctx, address):
    """int64 address -> void* (for carray)."""
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(types.int64), codegen


@intrinsic
def _int(typingctx, pointer):
    """void* -> int64 address (the model and data pointers MuJoCo passes)."""
    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], cgutils.intp_t)

    return types.int64(types.voidptr), codegen


@njit(nogil=True)
def _find(table, n, key):
    """Row of ``key`` in the first column of the (n, 2) table sorted by it (its second column), or -1."""
    lo, hi = 0, n - 1
    while lo <= hi:
        mid = (lo + hi) // 2
        v = table[mid, 0]
        if v == key:
            return table[mid, 1]
        if v < key:
            lo = mid + 1
        else:
            hi = mid - 1
    return -1


def distinct_models(models, n: int, what: str) -> list:
    """``models`` as a list, refused (one ConfigError naming ``what``) unless n distinct objects: the
    callback finds a design or env by its model's address, so two rows must never share one."""
    models = list(models)
    if len(models) != n or len({id(m) for m in models}) != n:
        raise ConfigError(f"{what}: expected {n} distinct models, got {len(models)}")
    return models


def model_table(models) -> np.ndarray:
    """(P, 2) int64 [address, index] of the models, sorted by address (for :func:`_find`)."""
    t = np.array([[m._address, i] for i, m in enumerate(models)], dtype=np.int64).reshape(-1, 2)
    return np.ascontiguousarray(t[np.argsort(t[:, 0])])


def layout(name: str, fields) -> type[IntEnum]:
    """An IntEnum of slot offsets from one ordered list of (field, width): each field's first slot, the
    next one after it, and ``SIZE`` (the row's width, also the first free slot). Numba reads the members
    as compile-time integers, so the callbacks index with the names, not with numbers."""
    offsets, at = [], 0
    for field, width in fields:
        offsets.append((field, at))
        at += int(width)
    return IntEnum(name, [*offsets, ("SIZE", at)])


# The header (int64) of one rollout: sizes, and the addresses of the buffers a CompiledBatch owns.
H = layout("H", [(f, 1) for f in (
    "NMODEL", "MODELS", "NDATA", "DATAS", "N", "DESIGN", "NDESIGN", "COUNT", "SCRATCH",  # tables, design, counters
    "Q", "V", "X", "A", "S", "F", "CTRL",  # the record buffers
    "AUX", "NAUX", "STEP", "NSTEP",  # the policy's per-design and per-step rows
    "ACTS", "NACTS", "ACTS_OFF",  # where a policy's per-step activations go (0: nowhere), how many, from where in aux
    "FOOT", "ANGMOM", "COMX", "COMZ", "TERM", "NTERM", "NSENS",  # sensor slots
    "MODE",  # 0: the rollout callback, 1: the training environment's
    "PITCH",  # the pitch limit of the failure rule, a float64 in its int64 slot
)])
HEADER_SIZE = 32  # slots allocated (H.SIZE used)
assert H.SIZE <= HEADER_SIZE
D = layout("D", [(f, 1) for f in ("PTR", "QPOS", "QVEL", "CTRL", "SENSOR", "FORCE")])  # columns of a data row
# per design's scratch row: the action, its PD targets, the motor torque and spring command sums of a control step
SC = layout("SC", [("ACTION", 2), ("TARGET", 2), ("MOTOR_SUM", 2), ("SPRING_SUM", 1)])
SCRATCH = 8  # the row's width in float64: SC.SIZE rounded up to whole cache lines with ENV_SCRATCH's rule below
assert SC.SIZE <= SCRATCH
CACHE_LINE = 64  # bytes (x86-64, aarch64)
COUNT_STRIDE = CACHE_LINE // 8  # int64 slots per design's counter row: one line each, only slot 0 used


def line_rows(n: int, width: int, dtype=np.float64) -> np.ndarray:
    """Zeros (n, width) whose every row starts on its own cache line (width rounded up to whole lines,
    the base aligned): the per-design rows the callback writes at every physics step. Two MuJoCo threads
    work on neighbouring designs (``chunk_size=1``); rows sharing a line would bounce it between the
    cores at every step (false sharing)."""
    item = np.dtype(dtype).itemsize
    per_line = CACHE_LINE // item
    stride = -(-int(width) // per_line) * per_line
    raw = np.zeros(n * stride + per_line, dtype=dtype)
    skip = (-raw.ctypes.data % CACHE_LINE) // item
    return raw[skip:skip + n * stride].reshape(n, stride)

_HEADER = np.zeros(HEADER_SIZE, dtype=np.int64)  # lives as long as the process: its address is compiled in
_HEADER_ADDR = int(_HEADER.ctypes.data)
_LOCK = threading.Lock()
_CALLBACKS: dict = {}


def physics_steps(n_steps: int) -> int:
    """Physics steps of one compiled rollout: warm-up + n_steps control steps, + 1 to record the last state."""
    return C.DECIMATION * (n_steps + C.WARMUP_STEPS) + 1


def make_callback(knee, action):
    """The mjcb_control cfunc for a knee-command kernel and a policy kernel (compiled_kernels)."""
    header_addr = _HEADER_ADDR
    dec, warm = C.DECIMATION, C.WARMUP_STEPS
    aclip, scale = float(C.ACTION_CLIP), float(C.ACTION_SCALE)
    q0_hip, q0_knee = float(C.Q0[0]), float(C.Q0[1])
    foot_force = float(C.FOOT_CONTACT_FORCE)
    force_sq = TERMINATION_FORCE_SQ

    @cfunc(types.void(types.voidptr, types.voidptr), nopython=True, error_model="numpy")
    def control(m, d):
        h = carray(_ptr(header_addr), (HEADER_SIZE,), np.int64)
        P = h[H.NMODEL]
        if P == 0 or h[H.MODE] != 0:
            return
        p = _find(carray(_ptr(h[H.MODELS]), (P, 2), np.int64), P, _int(m))
        if p < 0:
            return  # not one of ours: leave the model's controls alone
        nd = h[H.NDATA]
        datas = carray(_ptr(h[H.DATAS]), (nd, D.SIZE), np.int64)
        di = _int(d)
        r = -1
        for i in range(nd):
            if datas[i, D.PTR] == di:
                r = i
                break
        if r < 0:
            return
        N = h[H.N]
        count = carray(_ptr(h[H.COUNT]), (P, COUNT_STRIDE), np.int64)[p]  # a cache line per design (line_rows)
        t = count[0]
        if t >= dec * (N + warm) + 1:
            return  # a second forward in one step (MuJoCo's reset after a bad acceleration): nothing to add
        count[0] = t + 1
        qpos = carray(_ptr(datas[r, D.QPOS]), (5,), np.float64)
        qvel = carray(_ptr(datas[r, D.QVEL]), (5,), np.float64)
        ctrl = carray(_ptr(datas[r, D.CTRL]), (3,), np.float64)
        sens = carray(_ptr(datas[r, D.SENSOR]), (h[H.NSENS],), np.float64)
        force = carray(_ptr(datas[r, D.FORCE]), (2,), np.float64)
        design = carray(_ptr(h[H.DESIGN]), (P, h[H.NDESIGN]), np.float64)[p]
        sc = carray(_ptr(h[H.SCRATCH]), (P, SCRATCH), np.float64)[p]
        c = t // dec
        j = t - c * dec
        k = c - warm  # the control step this physics step belongs to (-1: warm-up)
        if t > 0 and (j > 0 or k - 1 >= 0):  # the motor torque of step t − 1, if it belongs to a recorded step
            sc[SC.MOTOR_SUM] += force[0]
            sc[SC.MOTOR_SUM + 1] += force[1]
        if j == 0:
            kp = k - 1  # the control step that just ended
            if kp >= 0:
                s = carray(_ptr(h[H.S]), (P, N, 3), np.float64)[p, kp]
                s[0] = sc[SC.MOTOR_SUM] / dec
                s[1] = sc[SC.MOTOR_SUM + 1] / dec
                s[2] = sc[SC.SPRING_SUM] / dec
            if k >= 0:
                qr = carray(_ptr(h[H.Q]), (P, N + 1, 5), np.float64)[p, k]
                vr = carray(_ptr(h[H.V]), (P, N + 1, 5), np.float64)[p, k]
                xr = carray(_ptr(h[H.X]), (P, N + 1, 4), np.float64)[p, k]
                for i in range(5):
                    qr[i] = qpos[i]
                    vr[i] = qvel[i]
                fz = sens[h[H.FOOT]]
                xr[0] = 1.0 if abs(fz) > foot_force else 0.0
                xr[1] = sens[h[H.ANGMOM]]
                xr[2] = sens[h[H.COMX]] - qpos[0]
                xr[3] = sens[h[H.COMZ]] - qpos[1]
                if kp >= 0:  # the failure rule on the state after step kp and its termination contacts
                    forces = carray(_ptr(datas[r, D.SENSOR] + 8 * h[H.TERM]), (h[H.NTERM] // 3, 3), np.float64)
                    codes = carray(_ptr(h[H.F]), (P, N), np.int64)[p]
                    pitch_limit = carray(_ptr(header_addr + 8 * H.PITCH), (1,), np.float64)[0]  # a float slot
                    codes[kp] = step_failure(qr, vr, forces, False, pitch_limit, force_sq)
                if k < N:
                    ar = carray(_ptr(h[H.A]), (P, N, 2), np.float64)[p]
                    naux = h[H.NAUX]
                    aux = carray(_ptr(h[H.AUX]), (P, naux), np.float64)[p]
                    nst = h[H.NSTEP]
                    step = carray(_ptr(h[H.STEP]), (N, nst), np.float64)[k]
                    last = sc[SC.ACTION:SC.ACTION + 2]  # the previous applied action, then the new one
                    if k == 0:
                        last[0] = 0.0
                        last[1] = 0.0
                    else:
                        last[0] = ar[k - 1, 0]
                        last[1] = ar[k - 1, 1]
                    action(qr, vr, xr, design, aux, step, last, last)
                    if h[H.ACTS] != 0:  # the kernel's activations of this step, for the surrogate's pass
                        nact = h[H.NACTS]
                        acts = carray(_ptr(h[H.ACTS]), (P, N, nact), np.float64)[p, k]
                        off = h[H.ACTS_OFF]
                        for i in range(nact):
                            acts[i] = aux[off + i]
                    for i in range(2):
                        a = clip(sc[SC.ACTION + i], aclip)  # the simulator's ±6 action clip
                        ar[k, i] = a
                        sc[SC.ACTION + i] = a
                else:
                    sc[SC.ACTION] = 0.0
                    sc[SC.ACTION + 1] = 0.0
            else:
                sc[SC.ACTION] = 0.0
                sc[SC.ACTION + 1] = 0.0
            sc[SC.TARGET] = q0_hip + scale * sc[SC.ACTION]
            sc[SC.TARGET + 1] = q0_knee + scale * sc[SC.ACTION + 1]
            sc[SC.MOTOR_SUM] = 0.0
            sc[SC.MOTOR_SUM + 1] = 0.0
            sc[SC.SPRING_SUM] = 0.0
        ctrl[0] = sc[SC.TARGET]
        ctrl[1] = sc[SC.TARGET + 1]
        spring = knee(qpos[4], qvel[4], sc[SC.TARGET + 1], design[0], design[1], design[2], design[3])
        ctrl[2] = spring
        sc[SC.SPRING_SUM] += spring
        if h[H.CTRL] != 0:
            cr = carray(_ptr(h[H.CTRL]), (P, dec * (N + warm) + 1, 3), np.float64)[p, t]
            cr[0] = ctrl[0]
            cr[1] = ctrl[1]
            cr[2] = ctrl[2]

    return control


def _mujoco_function(name: str, argtypes):
    """A function of the loaded libmujoco as a ctypes object (numba calls it from nopython code)."""
    import ctypes
    import glob
    import os

    path = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    if not path:
        raise ConfigError("objective.sim.compiled: libmujoco.so not found next to the mujoco package; "
                          "set objective.sim.compiled=false")
    fn = getattr(ctypes.CDLL(path[0]), name)
    fn.argtypes, fn.restype = argtypes, None
    return fn


ENV = layout("ENV", [("QPOS", 5), ("QVEL", 5), ("CTRL", 3)])  # per env's row: mj_getState's qpos, qvel; mj_setState's ctrl
ENV_SCRATCH = 16  # the row's width in float64 (whole cache lines)
assert ENV.SIZE <= ENV_SCRATCH
# The callbacks index these rows with their widths as strides, so each width must be whole cache lines
# (line_rows pads a width that is not, which would shift every row after the first).
assert all(w * 8 % CACHE_LINE == 0 for w in (SCRATCH, COUNT_STRIDE, ENV_SCRATCH))


def make_env_callback(knee):
    """The mjcb_control cfunc of the training environment's control step (``Batch.step``, any
    thread): the actions are given (the trainer's), each physics step gets the PD targets of its
    env's action and the knee command of its state, read and written with ``mj_getState`` /
    ``mj_setState`` (the Batch owns its MjData, so the callback has no table of their arrays)."""
    import ctypes

    get_state = _mujoco_function("mj_getState", [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint])
    set_state = _mujoco_function("mj_setState", [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint])
    spec_qv = int(mujoco.mjtState.mjSTATE_QPOS) | int(mujoco.mjtState.mjSTATE_QVEL)
    spec_ctrl = int(mujoco.mjtState.mjSTATE_CTRL)
    header_addr = _HEADER_ADDR
    scale = float(C.ACTION_SCALE)
    q0_hip, q0_knee = float(C.Q0[0]), float(C.Q0[1])

    @cfunc(types.void(types.voidptr, types.voidptr), nopython=True, error_model="numpy")
    def control(m, d):
        h = carray(_ptr(header_addr), (HEADER_SIZE,), np.int64)
        P = h[H.NMODEL]
        if P == 0 or h[H.MODE] != 1:
            return
        p = _find(carray(_ptr(h[H.MODELS]), (P, 2), np.int64), P, _int(m))
        if p < 0:
            return
        row = h[H.SCRATCH] + 8 * ENV_SCRATCH * p
        get_state(m, d, _ptr(row), spec_qv)
        st = carray(_ptr(row), (ENV_SCRATCH,), np.float64)
        a = carray(_ptr(h[H.A]), (P, 2), np.float64)[p]
        design = carray(_ptr(h[H.DESIGN]), (P, h[H.NDESIGN]), np.float64)[p]
        st[ENV.CTRL] = q0_hip + scale * a[0]
        st[ENV.CTRL + 1] = q0_knee + scale * a[1]
        st[ENV.CTRL + 2] = knee(st[ENV.QPOS + 4], st[ENV.QVEL + 4], st[ENV.CTRL + 1], design[0], design[1], design[2],
                                design[3])
        set_state(m, d, _ptr(row + 8 * ENV.CTRL), spec_ctrl)

    return control


def finish_trajectory(tr, rec: dict) -> None:
    """The Trajectory of a compiled rollout from its buffers (:meth:`CompiledBatch.run`): the records,
    each design's first failure (the callback's codes, :func:`trajectory.step_failure`) and the freeze
    after it, in one compiled pass (:func:`trajectory.fill_from_design_major`), then the failed designs'
    reasons. Right after ``mujoco.rollout`` the caches hold the simulator's data, not Python's, and
    every numpy call costs several times its warm time (measured in docs/engine_room.md), so these
    steps are one call instead of about twenty."""
    fill_from_design_major(tr, rec["q"], rec["v"], rec["x"], rec["a"], rec["s"], rec["f"])
    write_reasons(tr, rec["f"], rec["q"][:, 1:, 2])


class CompiledStepper:
    """The training environment's control step in MuJoCo's threads: a ``mujoco.batch.Batch`` with one
    MjModel per env (``set_models``), stepped ``DECIMATION`` physics steps per call with the env
    callback installed; ``action`` (B, 2, clipped) and ``design`` (B, 4) are the buffers it reads."""

    def __init__(self, batch, model: mujoco.MjModel, knee_key: tuple, build_knee, action: np.ndarray,
                 design: np.ndarray, models=None):
        B = batch.nsim
        # ``models``: one per env already set on the batch (distinct objects); None: copies of ``model``
        self.batch, self.models = batch, list(models) if models is not None else [copy.copy(model) for _ in range(B)]
        batch.set_models(self.models)
        self.table = model_table(self.models)
        key = ("env",) + knee_key
        self.callback = _CALLBACKS.get(key)
        if self.callback is None:
            self.callback = _CALLBACKS[key] = make_env_callback(build_knee())
        if action.shape != (B, 2) or design.ndim != 2 or design.shape[0] != B or design.shape[1] < 4 \
                or action.dtype != np.float64 \
                or design.dtype != np.float64 or not (action.flags.c_contiguous and design.flags.c_contiguous):
            raise ConfigError(f"objective.sim.compiled: env buffers {action.shape}/{design.shape} do not fit {B} envs")
        self.action, self.design = action, design
        self.scratch = line_rows(B, ENV_SCRATCH)

    def step(self, stage: int) -> None:
        """DECIMATION physics steps of every env, then the stages up to ``stage`` of the new state."""
        values = {H.NMODEL: self.batch.nsim, H.MODELS: self.table.ctypes.data, H.A: self.action.ctypes.data,
                  H.DESIGN: self.design.ctypes.data, H.NDESIGN: self.design.shape[1],
                  H.SCRATCH: self.scratch.ctypes.data, H.MODE: 1}
        with _LOCK:
            if mujoco.get_mjcb_control() is not None:
                raise ConfigError("objective.sim.compiled: another mjcb_control callback is installed in this "
                                  "process; set objective.sim.compiled=false to use the Python loop")
            for slot, v in values.items():
                _HEADER[slot] = int(v)
            mujoco.set_mjcb_control(self.callback.ctypes)
            try:
                self.batch.step(nstep=C.DECIMATION, stage=stage)
            finally:
                mujoco.set_mjcb_control(None)
                _HEADER[H.NMODEL] = 0


def callback_for(key, build):
    """The cached cfunc of ``key`` (built once per process by ``build()`` -> (knee, action) kernels)."""
    cb = _CALLBACKS.get(key)
    if cb is None:
        try:
            cb = make_callback(*build())
        except Exception as exc:  # a kernel numba cannot compile: one line, the Python loop still works
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise ConfigError(f"objective.sim.compiled: the compiled loop of policy {key[4]!r} "
                              f"could not be built ({type(exc).__name__}: {first}); "
                              f"objective.sim.compiled=false runs the Python loop") from None
        _CALLBACKS[key] = cb
    return cb


class CompiledBatch:
    """P per-design MjModel copies, one MjData per thread and the record buffers of one batch size."""

    def __init__(self, model: mujoco.MjModel, P: int, threads: int, sensors: dict, ndesign: int, pitch_limit: float):
        self.P, self.threads = P, max(1, min(int(threads), P))
        self.pitch_limit = float(pitch_limit)
        self.models = [copy.copy(model) for _ in range(P)]
        self.datas = [mujoco.MjData(model) for _ in range(self.threads)]
        self.model_ptrs = model_table(self.models)
        self.data_rows = np.array([[d._address, d.qpos.ctypes.data, d.qvel.ctypes.data,
                                    d.ctrl.ctypes.data, d.sensordata.ctypes.data, d.actuator_force.ctypes.data]
                                   for d in self.datas], dtype=np.int64)
        self.sensors = sensors
        self.nsensordata = model.nsensordata
        self.design = np.zeros((P, int(ndesign)))
        self.count = line_rows(P, COUNT_STRIDE, np.int64)  # the callback's step counter, slot 0 of each row
        self.scratch = line_rows(P, SCRATCH)
        self.runner = mujoco.rollout.Rollout(nthread=self.threads if self.threads > 1 else 0)
        data = mujoco.MjData(model)
        data.qpos[:] = (*C.BASE0, *C.Q0)
        mujoco.mj_forward(model, data)
        self.nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.state0 = np.empty(self.nstate)
        mujoco.mj_getState(model, data, self.state0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self.z_index = 1 + 1  # FULLPHYSICS starts with time, then qpos (x, z, ...)
        self._buffers: dict[int, dict] = {}
        self._state0_rows: np.ndarray | None = None

    def buffers(self, N: int, naux: int, nstep: int, record_ctrl: bool) -> dict:
        key = (N, naux, nstep, record_ctrl)
        b = self._buffers.get(key)
        if b is None:
            P = self.P
            b = {"q": np.zeros((P, N + 1, 5)), "v": np.zeros((P, N + 1, 5)), "x": np.zeros((P, N + 1, 4)),
                 "a": np.zeros((P, N, 2)), "s": np.zeros((P, N, 3)), "f": np.zeros((P, N), np.int64),
                 "aux": line_rows(P, max(1, naux)), "step": np.zeros((N, max(1, nstep))),
                 "ctrl": np.zeros((P, physics_steps(N), 3)) if record_ctrl else None}
            if len(self._buffers) > 4:
                self._buffers.clear()
            self._buffers[key] = b
        return b

    def initial_states(self, start_height) -> np.ndarray:
        """(P, nstate) initial states, every row the facts' start, the hip raised by ``start_height`` (P,);
        without one, the same read-only array every call (mujoco.rollout only reads it)."""
        if start_height is None:
            if self._state0_rows is None:
                self._state0_rows = np.repeat(self.state0[None], self.P, axis=0)
                self._state0_rows.flags.writeable = False
            return self._state0_rows
        s = np.repeat(self.state0[None], self.P, axis=0)
        s[:, self.z_index] += start_height
        return s

    def run(self, callback, design: np.ndarray, N: int, aux: np.ndarray | None, step: np.ndarray | None,
            start_height=None, record_ctrl: bool = False, models=None, activations: tuple | None = None) -> dict:
        """One rollout of the P designs through ``callback``; returns the filled buffers and the
        callback counts (P,). ``models``: one MjModel per design (distinct objects of the batch model's
        layout: mups_leg's, leg.py), None: the copies of the simulator's model. ``activations`` (offset,
        count): also keep, at every control step, that slice of the design's aux row after the policy's
        step (the learned actor's hidden activations, :attr:`acceleration.CompiledKernel.activations`), in
        the returned ``acts`` (P, N, count)."""
        P = self.P
        models, table = (self.models, self.model_ptrs) if models is None else self._own(models)
        if design.shape != self.design.shape or design.dtype != np.float64:
            raise ConfigError(f"objective.sim.compiled: design batch {design.dtype}{design.shape} does not fit "
                              f"the compiled batch of {P} designs")
        naux = 0 if aux is None else aux.shape[1]
        nstep = 0 if step is None else step.shape[1]
        b = self.buffers(N, naux, nstep, record_ctrl)
        if aux is not None:
            if aux.shape != (P, naux):
                raise ConfigError(f"objective.sim.compiled: policy rows {aux.shape}, expected ({P}, {naux})")
            np.copyto(b["aux"][:, :naux], aux)  # rows padded to whole cache lines (line_rows)
        if step is not None:
            if step.shape != (N, nstep):
                raise ConfigError(f"objective.sim.compiled: policy step rows {step.shape}, expected ({N}, {nstep})")
            np.copyto(b["step"], step)
        np.copyto(self.design, design)
        self.count.fill(0)
        b["f"].fill(0)  # a design that mujoco.rollout stops early keeps no code of an earlier rollout
        self.scratch.fill(0.0)
        state0 = self.initial_states(start_height)
        header = self._header(b)
        header[H.MODELS] = table.ctypes.data
        acts = None
        if activations is not None:
            off, nact = (int(v) for v in activations)
            if not (0 <= off and nact > 0 and off + nact <= b["aux"].shape[1]):
                raise ConfigError(f"objective.sim.compiled: activations {activations} outside the policy rows")
            acts = np.zeros((P, N, nact))
        header[H.ACTS], header[H.NACTS], header[H.ACTS_OFF] = (0, 0, 0) if acts is None else (acts.ctypes.data, nact, off)
        with _LOCK:
            installed = mujoco.get_mjcb_control()
            if installed is not None:
                raise ConfigError("objective.sim.compiled: another mjcb_control callback is installed in this "
                                  "process; set objective.sim.compiled=false to use the Python loop")
            np.copyto(_HEADER, header)
            mujoco.set_mjcb_control(callback.ctypes)
            try:
                self.runner.rollout(models, self.datas, state0, None, nstep=physics_steps(N),
                                    skip_checks=True, chunk_size=1 if self.threads > 1 else None)
            finally:
                mujoco.set_mjcb_control(None)
                _HEADER[H.NMODEL] = 0
        return {**b, "count": self.count[:, 0].copy(), "acts": acts}

    def _header(self, b: dict) -> np.ndarray:
        """The header of a rollout into the buffers ``b`` (H.MODELS left to the caller): built once per
        buffer set, since every address and size in it is fixed with the buffers."""
        header = b.get("header")
        if header is None:
            s, P = self.sensors, self.P
            values = {H.NMODEL: P, H.NDESIGN: self.design.shape[1], H.NDATA: self.threads,
                      H.DATAS: self.data_rows.ctypes.data, H.N: b["q"].shape[1] - 1, H.DESIGN: self.design.ctypes.data,
                      H.COUNT: self.count.ctypes.data, H.SCRATCH: self.scratch.ctypes.data,
                      H.Q: b["q"].ctypes.data, H.V: b["v"].ctypes.data, H.X: b["x"].ctypes.data,
                      H.A: b["a"].ctypes.data, H.S: b["s"].ctypes.data, H.F: b["f"].ctypes.data,
                      H.AUX: b["aux"].ctypes.data, H.NAUX: b["aux"].shape[1], H.STEP: b["step"].ctypes.data,
                      H.NSTEP: b["step"].shape[1], H.CTRL: 0 if b["ctrl"] is None else b["ctrl"].ctypes.data,
                      H.FOOT: s["foot_fz"], H.ANGMOM: s["angmom_y"], H.COMX: s["com_x"], H.COMZ: s["com_z"],
                      H.TERM: s["term"], H.NTERM: s["nterm"], H.NSENS: self.nsensordata, H.MODE: 0}
            header = b["header"] = np.zeros(HEADER_SIZE, dtype=np.int64)
            for slot, v in values.items():
                header[slot] = int(v)
            header[H.PITCH:H.PITCH + 1].view(np.float64)[0] = self.pitch_limit
        return header

    def _own(self, models) -> tuple[list, np.ndarray]:
        """(models, their pointer table) of per-design models, refused unless P distinct objects."""
        models = distinct_models(models, self.P, "objective.sim.compiled")
        return models, model_table(models)

    def replay(self, ctrl: np.ndarray, start_height=None, record: bool = False) -> np.ndarray | None:
        """The C floor: the same rollout (models, data, initial states, steps, threads) replaying the
        recorded controls (P, T, 3), no callback; with ``record`` the states after every step (P, T, nstate)."""
        if ctrl.shape != (self.P, ctrl.shape[1], 3) or ctrl.dtype != np.float64 or not ctrl.flags.c_contiguous:
            raise ConfigError(f"objective.sim.compiled: controls {ctrl.dtype}{ctrl.shape} do not fit {self.P} designs")
        state0 = self.initial_states(start_height)
        state = np.empty((self.P, ctrl.shape[1], self.nstate)) if record else None
        self.runner.rollout(self.models, self.datas, state0, ctrl, nstep=ctrl.shape[1], skip_checks=True,
                            state=state, chunk_size=1 if self.threads > 1 else None)
        return state


