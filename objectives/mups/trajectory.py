"""The records of one batched MUPS rollout and the failure rule (facts §1.4), with no MuJoCo import.

- :class:`Observation`: what a policy sees at the start of a control step;
- :class:`Trajectory`: one batched rollout, states at the start of each control step and after the
  last, the actions and torques of each step, and each candidate's failure;
- :func:`detect_failures` / :func:`freeze_failed`: the failure rule. A termination contact (net
  force > 1 N on torso, weights, thigh or shank, read at the end of each control step as the
  original does), a pitch beyond the limit, or a diverged state (non-finite, or a MuJoCo warning)
  fails a candidate at that step; its recorded states then repeat the last real one
  (:attr:`Trajectory.last_real`), so nothing downstream sees motion after a fall or a NaN.

The simulator (:mod:`sim`) writes these; the objective, the surrogate and the renderer read them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from objectives.mups import constants as C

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
        k = self.fail_step
        return np.where(k < 0, self.n_steps, np.where(self.diverged, k, np.minimum(k + 1, self.n_steps)))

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


def failure_tests(q_end, v_end, forces, counts, counts0, pitch_limit: float):
    """The failure rule's tests on states after control steps, leading dims (N, P): q_end, v_end
    (N, P, 5), termination-body contact forces (N, P, bodies, 3), MuJoCo warning counters (N, P, w)
    against their values before the rollout counts0 (P,). Returns (failed, diverged, hit, warned):
    (N, P), (N, P), (N, P, bodies) and (N, P) bool. One compiled pass (:func:`_failure_pass`)."""
    N, P = forces.shape[:2]
    out = (np.empty((N, P), bool), np.empty((N, P), bool), np.empty(forces.shape[:3], bool), np.empty((N, P), bool))
    _failure_pass(q_end, v_end, forces, counts, np.asarray(counts0), float(pitch_limit),
                  float(C.TERMINATION_FORCE) ** 2, *out)
    return out


@njit(cache=True, nogil=True)
def _failure_pass(q_end, v_end, forces, counts, counts0, pitch_limit, force_sq, failed, diverged, hit, warned):
    """The tests of :func:`failure_tests` at every (k, i), written into its four outputs. Written as one
    numba loop because numpy needs a dozen calls on these small arrays, each costing more than the
    arithmetic; the values are numpy's: a body's force hits when (f_x² + f_y²) + f_z² (numpy's
    order for a sum over three) exceeds the termination force squared, and every comparison with a
    NaN is false, as in numpy."""
    N, P, B = forces.shape[0], forces.shape[1], forces.shape[2]
    for k in range(N):
        for i in range(P):
            finite = True
            for j in range(q_end.shape[2]):
                if not np.isfinite(q_end[k, i, j]):
                    finite = False
            for j in range(v_end.shape[2]):
                if not np.isfinite(v_end[k, i, j]):
                    finite = False
            n = 0
            for j in range(counts.shape[2]):
                n += counts[k, i, j]
            warn = n > counts0[i]
            touched = False
            for b in range(B):
                f0, f1, f2 = forces[k, i, b, 0], forces[k, i, b, 1], forces[k, i, b, 2]
                h = (f0 * f0 + f1 * f1) + f2 * f2 > force_sq
                hit[k, i, b] = h
                touched = touched or h
            div = warn or not finite
            warned[k, i] = warn
            diverged[k, i] = div
            failed[k, i] = div or touched or abs(q_end[k, i, 2]) > pitch_limit


def detect_failures(tr: Trajectory, rec: dict, pitch_limit: float) -> None:
    """Flag, for each candidate, the first control step k after which it fell or diverged, with the
    reason (facts §1.4 and the module doc), from the state, contact forces and MuJoCo warning
    counters recorded at the end of every step (the same tests, on the same values, as a check
    at the end of each step)."""
    q_end, v_end = rec["q"][1:], rec["v"][1:]  # (N, P, 5): the state after step k
    forces, counts = rec["t"], rec["w"]  # (N, P, bodies, 3), (N, P, warnings)
    if forces.shape[0] == 0:
        return
    bad, diverged, hit, warned = failure_tests(q_end, v_end, forces, counts, rec["w0"], pitch_limit)
    for i in np.flatnonzero(bad.any(axis=0)):
        k = int(np.argmax(bad[:, i]))
        tr.fail_step[i] = k
        if diverged[k, i]:
            tr.diverged[i] = True
            tr.reason[i] = f"diverged at step {k}" + (" (MuJoCo warning)" if warned[k, i] else " (non-finite state)")
        else:
            tr.fell[i] = True
            bodies = [C.TERMINATION_BODIES[j] for j in np.flatnonzero(hit[k, i])]
            what = f"contact on {'+'.join(bodies)}" if bodies else f"pitch {q_end[k, i, 2]:+.2f} rad beyond the limit"
            tr.reason[i] = f"fell at step {k}: {what}"


def freeze_failed(tr: Trajectory) -> None:
    """From a failure on, repeat the last state before the failure and zero the actions, so that
    nothing downstream sees the motion after a fall or any diverged (possibly NaN) state."""
    if (tr.fail_step >= 0).any():
        _freeze_rows(tr.fail_step, tr.last_real, tr.base, tr.base_vel, tr.q, tr.qd, tr.com, tr.contact, tr.angmom,
                     tr.action, tr.tau_motor_sim, tr.tau_spring_sim)


@njit(cache=True, nogil=True)
def _freeze_rows(fail_step, last_real, base, base_vel, q, qd, com, contact, angmom, action, tau_motor, tau_spring):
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
