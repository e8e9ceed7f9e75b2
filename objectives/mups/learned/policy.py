"""`objective/policy=learned`: the trained design-conditioned policy as a :class:`policy_api.Policy`.

Co-design inference as the original (facts §9.3, §9.5): the mean action of the actor with the
*privileged* encoder, no noise, no randomisation, and the command (v_x, 0, 0) with v_x the
objective's commanded speed ``cost.v_des`` (the task's ``forward_speed``; 0 in the original's
co-design). It must be a speed the checkpoint was trained on (:mod:`learned.commands`: the shipped
policy only 0, ``recipe=forward``'s 0 and 0.2 ≤ |v| ≤ 0.5 m/s), else a ConfigError names
``objective.cost.v_des`` and that range. The actor observes the current 21-value frame (:mod:`formulas.frame`) — state, last applied action and the 0.4 s phase clock — and
the privileged vector whose last 4 entries are the normalised design, so

- ``act`` (simulator): one batched no-grad forward per control step, keeping the last clipped action
  and counting steps (the clock starts at t = 1 after the warm-up step, facts §10.10);
- ``forward`` (surrogate): all N recorded steps at once, the last actions and clock taken from the
  recording, differentiable in the design through the privileged encoder (the paper's ∂a/∂d).

Both run the same float64 weights; the simulator's step is one numpy formula (:class:`formulas.actor.NumpyActor`,
numpy matmuls: the per-call overhead of torch would dominate a 16-design control step) that it
compiles (:meth:`LearnedPolicy.compiled_step`: the design-only privileged encoder and frame entries
once per rollout), so the surrogate's torch forward recomputes the simulator's actions to rounding
(``action_recompute_max_err``). The checkpoint (:mod:`learned.checkpoint`) is loaded with ``weights_only=True``.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from objectives.mups.formulas.actor import NumpyActor, elu_mode, learned_kernel, learned_layout
from objectives.mups.formulas.actuation import clip_action
from objectives.mups.formulas.frame import FRAME_SIZE, PRIVILEGED_SIZE, clock, frame, privileged
from objectives.mups.learned import checkpoint as ckpt
from objectives.mups.learned.commands import CommandSettings
from objectives.mups.learned.networks import LATENT_SIZE as _LATENT
from objectives.mups.parameters import ParameterSet, nominal_of
from objectives.mups.policy_api import CompiledKernel, CompiledStep, Policy
from objectives.space import ConfigError

_SPRING = ParameterSet.spring.stop  # the spring's design columns (the actor's design inputs beyond them: mups_leg)


_KERNELS: dict = {}  # (weights' digest, commands, ELU mode) -> learned_kernel's (kernel, aux width), per process


class LearnedPolicy(Policy):
    name = "learned"
    traceable = False

    def __init__(self, actor: torch.nn.Module, source: str = "", meta: dict | None = None, forward_speed: float = 0.0,
                 mass_com=None):
        self.mass_com = None if mass_com is None else tuple(float(v) for v in mass_com)  # payload entries (frame.privileged)
        self.actor = actor.double().eval()
        self.commands = (float(forward_speed), 0.0, 0.0)  # (v_x, v_y, ω_yaw) the frame observes (facts §9.1)
        for p in self.actor.parameters():
            p.requires_grad_(False)
        self.source, self.meta = source, dict(meta or {})
        self._np = NumpyActor(self.actor)
        self._last = np.zeros((0, 2))
        self._state: dict[int, tuple] = {}  # batch size -> (last action, clock) buffers of compiled_step
        self._kernel = None  # (numba kernel, aux width, weights' digest) of compiled_kernel, built on first use
        self._hidden = None  # the kernel's aux offsets of its three hidden layers and their end (learned_layout)
        self._clock_rows: dict[int, np.ndarray] = {}  # the compiled step's clock rows per rollout length
        self._adjoint = None  # surrogate_adjoint.ActorAdjoint of actor_adjoint, built on first use (False: none)

    @classmethod
    def from_task(cls, task: Mapping, checkpoint: str | None = None) -> "LearnedPolicy":
        """``objective/policy=learned``: the actor of ``checkpoint`` (None: the shipped one), commanded
        the task's ``forward_speed`` (``cost.v_des``), which its training must cover (module doc); the
        apex height is the one it was trained for (0.5 m), so it is not read; a problem with a payload
        (mups_payload) gives its privileged entries (:func:`objectives.mups.payload.privileged_entries`)."""
        path = checkpoint or ckpt.SHIPPED
        actor, meta = ckpt.load_actor(Path(path))
        speed = CommandSettings.from_meta(meta).check_speed(float(task.get("forward_speed", 0.0)), str(path))
        return cls(actor, str(path), meta, forward_speed=speed, mass_com=task.get("payload"))

    def describe(self) -> dict:
        speed = {"command_vx": self.commands[0]} if self.commands[0] else {}  # 0: as before commands existed
        payload = {"payload_entries": list(self.mass_com)} if self.mass_com is not None else {}
        return {"name": self.name, "checkpoint": self.source, **speed, **payload,
                **{k: self.meta[k] for k in ("commit", "sha256") if k in self.meta}}

    def _normalised(self, design):
        """design / nominal over its columns (facts §9.2: the spring's 4; mups_leg: + the morphology's)."""
        nominal = nominal_of(design.shape[-1])
        if isinstance(design, torch.Tensor):
            return design / torch.as_tensor(nominal, dtype=design.dtype)
        return design / nominal

    def reset(self, design: np.ndarray) -> None:
        extra = self.actor.privileged_size - PRIVILEGED_SIZE
        if np.shape(design)[-1] != _SPRING + extra:
            raise ConfigError(f"objective.policy.checkpoint: {self.source!r} was trained for designs of {_SPRING + extra} "
                              f"parameters, the problem's have {np.shape(design)[-1]} (mups_leg: policy_leg.pt)")
        self._last = np.zeros((np.shape(design)[0], 2))

    def compiled_step(self) -> CompiledStep:
        """The step of :meth:`act` as one formula of (live observation, design, last applied action,
        clock) for the simulator to compile: the state buffers (P, 2) persist per batch size, so the
        traced program is reused across rollouts; ``advance`` writes the clipped action applied at
        step k − 1 and the clock of step counter k + 1 (facts §10.10) before step k."""
        P = self._last.shape[0]
        if P not in self._state:
            self._state[P] = (np.zeros((P, 2)), np.zeros((P, 2)))
        last, clock_buf = self._state[P]
        last.fill(0.0)

        def advance(k: int, applied: np.ndarray) -> None:
            np.copyto(last, applied)
            clock_buf[...] = clock(k + 1)

        return CompiledStep(lambda obs, design, last, clk: self._actions(obs, design, last, (clk[:, 0], clk[:, 1])),
                            (last, clock_buf), advance)

    def compiled_kernel(self) -> CompiledKernel:
        """The step for the C loop (:mod:`compiled`): the actor's body with this checkpoint's weights
        compiled in (:func:`formulas.actor.learned_kernel`, one cfunc per checkpoint and process),
        the latent of each design computed once per rollout by the numpy encoder (the Python path's
        very call), the clock of step k from the counter k + 1 (facts §10.10)."""
        if self._kernel is None:
            try:
                import hashlib

                layers = [*self._np.body, self._np.out]
                digest = hashlib.sha256(b"".join(a.tobytes() for wb in layers for a in wb)).hexdigest()
                shared = (digest, self.commands, elu_mode())  # the weights' own key: one numba kernel per process
                if shared not in _KERNELS:
                    _KERNELS[shared] = learned_kernel(self._np.body, self._np.out, self.commands)
                self._kernel = (*_KERNELS[shared], digest)
                body = self._np.body
                self._hidden = learned_layout(body[0][0].shape[0], [w.shape[1] for w, _ in body], _LATENT)[1:5]
            except ValueError as exc:  # an actor of another shape: one line, not a traceback
                raise ConfigError(f"objective.sim.compiled: the learned policy {self.source!r} has no compiled "
                                  f"kernel ({exc}); objective.sim.compiled=false runs the Python loop") from None
        kernel, width, digest = self._kernel
        key = ("learned", digest, width, elu_mode(), self.commands)  # the ELU's expm1 is compiled in too

        def aux(design):
            rows = np.zeros((design.shape[0], width))
            rows[:, :_LATENT] = self._np.latent(privileged(self._normalised(design), mass_com=self.mass_com))
            return rows

        def step(N):
            rows = self._clock_rows.get(N)
            if rows is None:  # the same N every rollout: built once (the batch copies them in)
                rows = self._clock_rows[N] = np.array([clock(k + 1) for k in range(N)], dtype=float).reshape(N, 2)
                rows.flags.writeable = False
            return rows

        s0, _, _, end = self._hidden  # the three hidden layers' activations: one block of the aux row
        return CompiledKernel(key, lambda: kernel, aux, step, activations=(s0, end - s0))

    def actor_adjoint(self):
        """What the compiled surrogate pass (:mod:`surrogate_adjoint`) needs of this policy: the simulator's
        compiled actor step and its aux layout, the weights its backward multiplies by, the privileged
        vector's template and design slots (:func:`frame.privileged` is affine in the normalised design:
        checked here on two designs), the clock rows. None for an actor of more design inputs (mups_leg) or one
        the compiled kernel does not take (another shape): the surrogate then runs the torch pass."""
        if self.actor.privileged_size != PRIVILEGED_SIZE or self._adjoint is False:
            return None
        if self._adjoint is None:
            from objectives.mups.surrogate_adjoint import ActorAdjoint

            try:
                ck = self.compiled_kernel()  # builds self._kernel
            except ConfigError:  # an actor of another shape: no kernel, so no compiled pass either
                self._adjoint = False
                return None
            kernel, width, _ = self._kernel
            s0, s1, s2, _ = self._hidden
            body, out = self._np.body, self._np.out
            template = privileged(np.zeros((1, _SPRING)), mass_com=self.mass_com)[0]
            probe = np.array([[0.5, 1.25, 2.0, 3.0]])
            probed = privileged(probe, mass_com=self.mass_com)[0]
            cols = np.flatnonzero(probed != template)
            if cols.size != 4 or not np.array_equal(probed[cols] - template[cols], probe[0]):
                raise ValueError("actor_adjoint: the privileged vector's design slots are not what the compiled "
                                 "pass assumes")
            f = FRAME_SIZE
            self._adjoint = ActorAdjoint(
                kernel=kernel, width=width, hidden=(s0, s1, s2), latent=_LATENT,
                layers=tuple(np.ascontiguousarray(w.T) for w in (body[1][0], body[2][0], out[0])),
                first_latent=np.ascontiguousarray(body[0][0][f:f + _LATENT]),
                out_bias=np.ascontiguousarray(out[1], dtype=float),
                encoder=tuple(self._np.encoder), privileged=template, design_columns=cols,
                nominal=np.asarray(nominal_of(_SPRING), dtype=float), clock=ck.step, latent_rows=ck.aux)
        return self._adjoint

    def _actions(self, obs, design, last, clock_values):
        """The one numpy formula of the policy's step, for ``act``, ``query`` and the compiled step:
        [clipped frame | latent | 0] → actor, with the frame's constant entries and the latent
        depending on the design only (a compiled program computes them once per rollout)."""
        zero = design[:, 0] * 0.0
        f = frame(obs, last, None, self.commands, clock_values=clock_values, zero=zero)
        latent = self._np.latent(privileged(self._normalised(design), mass_com=self.mass_com))
        return self._np.action(np.concatenate([f, latent, zero[:, None]], axis=1))

    def act(self, obs, design, k):
        a = self._actions(obs, np.asarray(design, dtype=float), self._last, clock(k + 1))
        self._last = clip_action(a)
        return a

    def query(self, obs, design, k, last_action):
        return self._actions(obs, np.asarray(design, dtype=float), np.asarray(last_action, dtype=float), clock(k + 1))

    def forward(self, obs, actions, design):
        P, N = actions.shape[:2]
        last = torch.cat([torch.zeros_like(actions[:, :1]), actions[:, :-1]], dim=1)
        f = frame(obs, last, np.arange(1, N + 1), self.commands)
        priv = privileged(self._normalised(design), mass_com=self.mass_com)
        return self.actor(torch.cat([f, priv.expand(P, N, priv.shape[-1])], dim=-1))
