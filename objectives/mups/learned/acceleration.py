"""The learned policy's fast forms for the simulator and the compiled surrogate pass (:mod:`acceleration`).

:class:`learned.policy.LearnedPolicy` only acts; these three, registered against its type at the end of
:mod:`learned.policy`, let the simulator run it faster and the surrogate differentiate it in one pass:

- :func:`compiled_step`: its step as one formula with the last action and the clock as state buffers,
  for the tracer of :mod:`numpy_program` (the Python loop);
- :func:`compiled_kernel`: the actor's body with the checkpoint's weights compiled in for the C loop
  (:func:`formulas.actor.learned_kernel`, one cfunc per checkpoint and process);
- :func:`actor_adjoint`: what :mod:`surrogate_adjoint` needs of the actor (:class:`ActorAdjoint`).

Each keeps what it built per policy (a weak map: a policy's cache goes with it).
"""
from __future__ import annotations

import hashlib
import weakref

import numpy as np

from objectives.mups.acceleration import CompiledKernel, CompiledStep
from objectives.mups.formulas.actor import elu_mode, learned_kernel, learned_layout
from objectives.mups.formulas.frame import FRAME_SIZE, PRIVILEGED_SIZE, clock, privileged
from objectives.mups.learned.networks import LATENT_SIZE
from objectives.mups.parameters import ParameterSet, nominal_of
from objectives.mups.surrogate_adjoint import ActorAdjoint
from objectives.space import ConfigError

_SPRING = ParameterSet.spring.stop  # the spring's design columns (the actor's design inputs beyond them: mups_leg)
_KERNELS: dict = {}  # (weights' digest, commands, ELU mode) -> learned_kernel's (kernel, aux width), per process


class _Built:
    """What the fast forms built for one policy: the step's state buffers per batch size, the kernel
    (numba kernel, aux width, weights' digest), its hidden layers' aux offsets and end, the clock rows
    per rollout length, the adjoint (False: none)."""

    def __init__(self):
        self.state: dict[int, tuple] = {}
        self.kernel = None
        self.hidden = None
        self.clock_rows: dict[int, np.ndarray] = {}
        self.adjoint = None


_BUILT: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _built(policy) -> _Built:
    b = _BUILT.get(policy)
    if b is None:
        b = _BUILT[policy] = _Built()
    return b


def compiled_step(policy) -> CompiledStep:
    """The step of ``act`` as one formula of (live observation, design, last applied action, clock) for
    the simulator to compile: the state buffers (P, 2) persist per batch size, so the traced program is
    reused across rollouts; ``advance`` writes the clipped action applied at step k − 1 and the clock of
    step counter k + 1 (facts §10.10) before step k."""
    state = _built(policy).state
    P = policy.batch_size
    if P not in state:
        state[P] = (np.zeros((P, 2)), np.zeros((P, 2)))
    last, clock_buf = state[P]
    last.fill(0.0)

    def advance(k: int, applied: np.ndarray) -> None:
        np.copyto(last, applied)
        clock_buf[...] = clock(k + 1)

    return CompiledStep(lambda obs, design, last, clk: policy.step_actions(obs, design, last, (clk[:, 0], clk[:, 1])),
                        (last, clock_buf), advance)


def compiled_kernel(policy) -> CompiledKernel:
    """The step for the C loop (:mod:`compiled`): the actor's body with this checkpoint's weights compiled
    in (:func:`formulas.actor.learned_kernel`, one cfunc per checkpoint and process), the latent of each
    design computed once per rollout by the numpy encoder (the Python path's very call), the clock of
    step k from the counter k + 1 (facts §10.10)."""
    b = _built(policy)
    actor = policy.numpy_actor
    if b.kernel is None:
        try:
            layers = [*actor.body, actor.out]
            digest = hashlib.sha256(b"".join(a.tobytes() for wb in layers for a in wb)).hexdigest()
            shared = (digest, policy.commands, elu_mode())  # the weights' own key: one numba kernel per process
            if shared not in _KERNELS:
                _KERNELS[shared] = learned_kernel(actor.body, actor.out, policy.commands)
            b.kernel = (*_KERNELS[shared], digest)
            b.hidden = learned_layout(actor.body[0][0].shape[0], [w.shape[1] for w, _ in actor.body], LATENT_SIZE)[1:5]
        except ValueError as exc:  # an actor of another shape: one line, not a traceback
            raise ConfigError(f"objective.sim.compiled: the learned policy {policy.source!r} has no compiled "
                              f"kernel ({exc}); objective.sim.compiled=false runs the Python loop") from None
    kernel, width, digest = b.kernel
    key = ("learned", digest, width, elu_mode(), policy.commands)  # the ELU's expm1 is compiled in too

    def aux(design):
        rows = np.zeros((design.shape[0], width))
        rows[:, :LATENT_SIZE] = actor.latent(privileged(policy.normalised(design), mass_com=policy.mass_com))
        return rows

    def step(N):
        rows = b.clock_rows.get(N)
        if rows is None:  # the same N every rollout: built once (the batch copies them in)
            rows = b.clock_rows[N] = np.array([clock(k + 1) for k in range(N)], dtype=float).reshape(N, 2)
            rows.flags.writeable = False
        return rows

    s0, _, _, end = b.hidden  # the three hidden layers' activations: one block of the aux row
    return CompiledKernel(key, lambda: kernel, aux, step, activations=(s0, end - s0))


def actor_adjoint(policy) -> ActorAdjoint | None:
    """What the compiled surrogate pass (:mod:`surrogate_adjoint`) needs of the policy: the simulator's
    compiled actor step and its aux layout, the weights its backward multiplies by, the privileged vector's
    template and design slots (:func:`frame.privileged` is affine in the normalised design: checked here on
    two designs), the clock rows. None for an actor of more design inputs (mups_leg) or one the compiled
    kernel does not take (another shape): the surrogate then runs the torch pass."""
    b = _built(policy)
    if policy.actor.privileged_size != PRIVILEGED_SIZE or b.adjoint is False:
        return None
    if b.adjoint is None:
        try:
            ck = compiled_kernel(policy)  # builds b.kernel
        except ConfigError:  # an actor of another shape: no kernel, so no compiled pass either
            b.adjoint = False
            return None
        kernel, width, _ = b.kernel
        s0, s1, s2, _ = b.hidden
        body, out = policy.numpy_actor.body, policy.numpy_actor.out
        template = privileged(np.zeros((1, _SPRING)), mass_com=policy.mass_com)[0]
        probe = np.array([[0.5, 1.25, 2.0, 3.0]])
        probed = privileged(probe, mass_com=policy.mass_com)[0]
        cols = np.flatnonzero(probed != template)
        if cols.size != 4 or not np.array_equal(probed[cols] - template[cols], probe[0]):
            raise ValueError("actor_adjoint: the privileged vector's design slots are not what the compiled "
                             "pass assumes")
        f = FRAME_SIZE
        b.adjoint = ActorAdjoint(
            kernel=kernel, width=width, hidden=(s0, s1, s2), latent=LATENT_SIZE,
            layers=tuple(np.ascontiguousarray(w.T) for w in (body[1][0], body[2][0], out[0])),
            first_latent=np.ascontiguousarray(body[0][0][f:f + LATENT_SIZE]),
            out_bias=np.ascontiguousarray(out[1], dtype=float),
            encoder=tuple(policy.numpy_actor.encoder), privileged=template, design_columns=cols,
            nominal=np.asarray(nominal_of(_SPRING), dtype=float), clock=ck.step, latent_rows=ck.aux)
    return b.adjoint
