"""The records of one batched MUPS rollout and the failure rule (facts §1.4), with no MuJoCo import.

- :class:`Observation`: what a policy sees at the start of a control step;
- :class:`Trajectory`: one batched rollout, states at the start of each control step and after the
  last, the actions and torques of each step, and each candidate's failure;
- :func:`detect_failures` / :func:`freeze_failed`: the failure rule. A termination contact (net
  force > 1 N on torso, weights, thigh or shank, read at the end of each control step as the
  original does), a pitch beyond the limit, or a diverged state (non-finite, or a MuJoCo warning)
  fails a candidate at that step; its recorded states then repeat the last real one
  (:attr:`Trajectory.last_real`), so nothing downstream sees motion after a fall or a NaN.
  :func:`step_failure` states the rule for one step of one design, as a code; the compiled loop's
  callback calls it inside ``mujoco.rollout``, :func:`failure_codes` on recorded steps (the Python
  loop, the training env).

The simulator (:mod:`sim`) writes these; the objective, the surrogate and the renderer read them.
The passes over the records are numba loops (``cache=True``, their callees in this file, so numba's
disk cache, which watches the cached function's own file, stays valid): numpy needs a dozen calls for
each, and right after a rollout every numpy call costs several times its warm time (docs/engine_room.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from objectives.mups import constants as C
from objectives.mups import numba_cache

# Column layout of Trajectory.base / base_vel and of the controller's observation.
BASE_FIELDS = ("x", "z", "pitch")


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
    activations: np.ndarray | None = None  # (P, N, n) the policy's activations per step, if the rollout kept them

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

    @property
    def last_real(self) -> np.ndarray:
        """(P,) index of the last real recorded state: N without a failure, the landing state
        (fail_step + 1) after a fall, the state before the failing step (fail_step) after a
        divergence; the states after it are frozen copies (see freeze_failed)."""
        out = np.empty(self.fail_step.shape[0], np.int64)
        last_real_rows(self.fail_step, self.diverged, self.n_steps, out)
        return out

    def observation(self, k: slice | int = slice(None, -1)) -> Observation:
        """The controller's inputs at the recorded steps (default: all N steps, (P, N, ...))."""
        return Observation(self.base[:, k], self.base_vel[:, k], self.q[:, k], self.qd[:, k], self.contact[:, k],
                           self.angmom[:, k], self.com[:, k])


def empty_trajectory(design: np.ndarray, N: int, kp_kd) -> Trajectory:
    """A Trajectory of P designs and N steps with NaN states and zero actions, torques and flags."""
    P = design.shape[0]
    nan = lambda *shape: np.full(shape, np.nan)
    return Trajectory(design=design.copy(), base=nan(P, N + 1, 3), base_vel=nan(P, N + 1, 3), q=nan(P, N + 1, 2),
                      qd=nan(P, N + 1, 2), contact=np.zeros((P, N + 1)), angmom=np.zeros((P, N + 1)),
                      com=np.zeros((P, N + 1, 2)), action=np.zeros((P, N, 2)),
                      tau_motor_sim=np.zeros((P, N, 2)), tau_spring_sim=np.zeros((P, N)),
                      fell=np.zeros(P, bool), diverged=np.zeros(P, bool), fail_step=np.full(P, -1),
                      reason=[""] * P, kp_kd=tuple(kp_kd))


# Bits of a failure code (:func:`step_failure`): failed, diverged, MuJoCo warning, then one bit per
# termination body whose contact force exceeded the limit (HIT_SHIFT + its index in TERMINATION_BODIES).
FAILED, DIVERGED, WARNED, HIT_SHIFT = 1, 2, 4, 3
assert HIT_SHIFT + len(C.TERMINATION_BODIES) < 63, "the bodies' bits must fit an int64 code"
TERMINATION_FORCE_SQ = float(C.TERMINATION_FORCE) ** 2


@njit(cache=True, nogil=True)
def step_failure(q, v, forces, warned, pitch_limit, force_sq):
    """The failure rule (facts §1.4) at the end of one control step of one design: state q, v (5,),
    termination-body contact forces (bodies, 3), whether a MuJoCo warning came; returns its code
    (the bits above, 0: no failure). The one statement of the rule: the compiled loop's callback calls
    it at every control step, :func:`failure_codes` on recorded steps. A body hits when
    (f_x² + f_y²) + f_z² (numpy's order for a sum over three) exceeds the termination force squared;
    a comparison with NaN is false, as in numpy; a non-finite state or a warning is a divergence."""
    finite = True
    for j in range(q.shape[0]):
        if not np.isfinite(q[j]):
            finite = False
    for j in range(v.shape[0]):
        if not np.isfinite(v[j]):
            finite = False
    code = 0
    for b in range(forces.shape[0]):
        f0, f1, f2 = forces[b, 0], forces[b, 1], forces[b, 2]
        if (f0 * f0 + f1 * f1) + f2 * f2 > force_sq:
            code |= 1 << (HIT_SHIFT + b)
    if warned:
        code |= WARNED | DIVERGED
    if not finite:
        code |= DIVERGED
    if code != 0 or abs(q[2]) > pitch_limit:
        code |= FAILED
    return code


def failure_codes(q_end, v_end, forces, counts, counts0, pitch_limit: float) -> np.ndarray:
    """(N, P) int64 failure codes (:func:`step_failure`) of states after control steps, leading dims
    (N, P): q_end, v_end (N, P, 5), termination-body contact forces (N, P, bodies, 3), MuJoCo warning
    counters (N, P, w) against their values before the rollout counts0 (P,)."""
    codes = np.empty(forces.shape[:2], np.int64)
    _codes_pass(q_end, v_end, forces, counts, np.asarray(counts0), float(pitch_limit), TERMINATION_FORCE_SQ, codes)
    return codes


@njit(cache=True, nogil=True)
def _codes_pass(q_end, v_end, forces, counts, counts0, pitch_limit, force_sq, codes):
    """:func:`step_failure` at every (k, i), in one numba loop (numpy needs a dozen calls per test)."""
    for k in range(forces.shape[0]):
        for i in range(forces.shape[1]):
            n = 0
            for j in range(counts.shape[2]):
                n += counts[k, i, j]
            codes[k, i] = step_failure(q_end[k, i], v_end[k, i], forces[k, i], n > counts0[i], pitch_limit, force_sq)


def failure_tests(q_end, v_end, forces, counts, counts0, pitch_limit: float):
    """The failure rule's tests (:func:`failure_codes`, same inputs) as (failed, diverged, hit, warned):
    (N, P), (N, P), (N, P, bodies) and (N, P) bool."""
    codes = failure_codes(q_end, v_end, forces, counts, counts0, pitch_limit)
    hit = (codes[:, :, None] >> (HIT_SHIFT + np.arange(forces.shape[2]))) & 1 == 1
    return (codes & FAILED) != 0, (codes & DIVERGED) != 0, hit, (codes & WARNED) != 0


def detect_failures(tr: Trajectory, rec: dict, pitch_limit: float) -> None:
    """Flag, for each candidate, the first control step k after which it fell or diverged, with the
    reason (facts §1.4 and the module doc), from the state, contact forces and MuJoCo warning
    counters recorded at the end of every step (the same tests, on the same values, as a check
    at the end of each step)."""
    q_end, v_end = rec["q"][1:], rec["v"][1:]  # (N, P, 5): the state after step k
    forces, counts = rec["t"], rec["w"]  # (N, P, bodies, 3), (N, P, warnings)
    if forces.shape[0] == 0:
        return
    codes = failure_codes(q_end, v_end, forces, counts, rec["w0"], pitch_limit)
    flag_failures(tr, codes.T, q_end[:, :, 2].T)


def flag_failures(tr: Trajectory, codes: np.ndarray, pitch: np.ndarray) -> None:
    """Each candidate's first failing control step, its kind and reason, into ``tr``, from the failure
    codes (P, N) of :func:`step_failure` and the pitch after each step (P, N)."""
    first_failures(codes, tr.fail_step, tr.fell, tr.diverged)
    write_reasons(tr, codes, pitch)


@njit(cache=True, nogil=True)
def first_failures(codes, fail_step, fell, diverged):
    """fail_step (P,) := the first control step whose code fails (-1: none), and fell / diverged (P,) by
    that step's code."""
    for i in range(codes.shape[0]):
        for k in range(codes.shape[1]):
            if codes[i, k] & FAILED:
                fail_step[i] = k
                diverged[i] = (codes[i, k] & DIVERGED) != 0
                fell[i] = not diverged[i]
                break


def write_reasons(tr: Trajectory, codes: np.ndarray, pitch: np.ndarray) -> None:
    """The reason of every failed candidate of ``tr`` (its fail_step set) from its failing step's code."""
    for i in np.flatnonzero(tr.fail_step >= 0):
        k = int(tr.fail_step[i])
        code = int(codes[i, k])
        if code & DIVERGED:
            tr.reason[i] = f"diverged at step {k}" + (" (MuJoCo warning)" if code & WARNED else " (non-finite state)")
        else:
            bodies = [name for j, name in enumerate(C.TERMINATION_BODIES) if code >> (HIT_SHIFT + j) & 1]
            what = f"contact on {'+'.join(bodies)}" if bodies else f"pitch {pitch[i, k]:+.2f} rad beyond the limit"
            tr.reason[i] = f"fell at step {k}: {what}"


@njit(cache=True, nogil=True)
def last_real_rows(fail_step, diverged, N, out):
    """:attr:`Trajectory.last_real` into ``out`` (P,): N without a failure, the state before the failing
    step after a divergence (fail_step), the landing state after a fall (fail_step + 1, at most N)."""
    for i in range(fail_step.shape[0]):
        k = fail_step[i]
        out[i] = N if k < 0 else (k if diverged[i] else min(k + 1, N))


def freeze_failed(tr: Trajectory) -> None:
    """From a failure on, repeat the last state before the failure and zero the actions, so that
    nothing downstream sees the motion after a fall or any diverged (possibly NaN) state."""
    if (tr.fail_step >= 0).any():
        freeze_rows(tr.fail_step, tr.last_real, tr.base, tr.base_vel, tr.q, tr.qd, tr.com, tr.contact, tr.angmom,
                     tr.action, tr.tau_motor_sim, tr.tau_spring_sim)


@njit(cache=True, nogil=True)
def freeze_rows(fail_step, last_real, base, base_vel, q, qd, com, contact, angmom, action, tau_motor, tau_spring):
    """:func:`freeze_failed`'s copies and zeros, one compiled pass (numpy: ten calls per failed row)."""
    N = action.shape[1]
    for i in range(fail_step.shape[0]):
        k = fail_step[i]
        if k < 0:
            continue
        last = last_real[i]
        for t in range(last + 1, N + 1):
            for j in range(3):
                base[i, t, j] = base[i, last, j]
                base_vel[i, t, j] = base_vel[i, last, j]
            for j in range(2):
                q[i, t, j] = q[i, last, j]
                qd[i, t, j] = qd[i, last, j]
                com[i, t, j] = com[i, last, j]
            contact[i, t] = contact[i, last]
            angmom[i, t] = angmom[i, last]
        for t in range(k + 1, N):
            action[i, t, 0] = 0.0
            action[i, t, 1] = 0.0
            tau_motor[i, t, 0] = 0.0
            tau_motor[i, t, 1] = 0.0
            tau_spring[i, t] = 0.0


def store_records(tr: Trajectory, q, v, x, a, s) -> None:
    """Records into ``tr``'s arrays from design-major arrays (views of step-major ones too): q, v
    (P, N+1, 5) = (base x, z, pitch, hip, knee) and their rates, x (P, N+1, 4) = (contact, angmom,
    CoM − hip x, z), a (P, N, 2) actions, s (P, N, 3) = (motor torques, spring torque). One compiled pass
    (numpy's ten strided copies cost five times as much)."""
    _copy_records(q, v, x, a, s, tr.base, tr.q, tr.base_vel, tr.qd, tr.contact, tr.angmom, tr.com, tr.action,
                  tr.tau_motor_sim, tr.tau_spring_sim)


def fill_from_design_major(tr: Trajectory, q, v, x, a, s, codes) -> None:
    """``tr``'s records (as :func:`store_records`), failures and freeze from the compiled loop's
    design-major buffers and its failure codes (P, N) (:func:`step_failure`), in one compiled pass; the
    reasons are left to :func:`write_reasons`."""
    _fill(q, v, x, a, s, codes, tr.base, tr.q, tr.base_vel, tr.qd, tr.contact, tr.angmom, tr.com, tr.action,
          tr.tau_motor_sim, tr.tau_spring_sim, tr.fail_step, tr.fell, tr.diverged)


@njit(cache=True, nogil=True)
def _copy_records(q, v, x, a, s, base, joint, base_vel, qd, contact, angmom, com, action, tau_motor, tau_spring):
    """:func:`store_records`'s copies."""
    for p in range(q.shape[0]):
        for k in range(q.shape[1]):
            for j in range(3):
                base[p, k, j] = q[p, k, j]
                base_vel[p, k, j] = v[p, k, j]
            for j in range(2):
                joint[p, k, j] = q[p, k, 3 + j]
                qd[p, k, j] = v[p, k, 3 + j]
                com[p, k, j] = x[p, k, 2 + j]
            contact[p, k] = x[p, k, 0]
            angmom[p, k] = x[p, k, 1]
        for k in range(a.shape[1]):
            for j in range(2):
                action[p, k, j] = a[p, k, j]
                tau_motor[p, k, j] = s[p, k, j]
            tau_spring[p, k] = s[p, k, 2]


@njit(cache=True, nogil=True)
def _fill(q, v, x, a, s, codes, base, joint, base_vel, qd, contact, angmom, com, action, tau_motor, tau_spring,
          fail_step, fell, diverged):
    """:func:`fill_from_design_major`: the functions the Python loop's path uses too (_copy_records,
    first_failures, last_real_rows, freeze_rows), in one call."""
    _copy_records(q, v, x, a, s, base, joint, base_vel, qd, contact, angmom, com, action, tau_motor, tau_spring)
    first_failures(codes, fail_step, fell, diverged)
    last = np.empty(fail_step.shape[0], np.int64)
    last_real_rows(fail_step, diverged, a.shape[1], last)
    freeze_rows(fail_step, last, base, base_vel, joint, qd, com, contact, angmom, action, tau_motor, tau_spring)


numba_cache.drop_damaged(__name__)  # after the kernels it checks: a damaged on-disk entry is recompiled, not a crash
