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
compiles (:func:`learned.acceleration.compiled_step`: the design-only privileged encoder and frame entries
once per rollout), so the surrogate's torch forward recomputes the simulator's actions to rounding
(``action_recompute_max_err``). The checkpoint (:mod:`learned.checkpoint`) is loaded with ``weights_only=True``.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from objectives.mups import acceleration
from objectives.mups.formulas.actor import NumpyActor
from objectives.mups.formulas.actuation import clip_action
from objectives.mups.formulas.frame import PRIVILEGED_SIZE, clock, frame, privileged
from objectives.mups.learned import acceleration as fast
from objectives.mups.learned import checkpoint as ckpt
from objectives.mups.learned.commands import CommandSettings
from objectives.mups.parameters import ParameterSet, nominal_of
from objectives.mups.policy_api import Policy
from objectives.space import ConfigError

_SPRING = ParameterSet.spring.stop  # the spring's design columns (the actor's design inputs beyond them: mups_leg)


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
        self.numpy_actor = NumpyActor(self.actor)  # the same weights for the numpy step
        self._last = np.zeros((0, 2))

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

    @property
    def batch_size(self) -> int:
        """The number of designs of the rollout :meth:`reset` started."""
        return self._last.shape[0]

    def normalised(self, design):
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

    def step_actions(self, obs, design, last, clock_values):
        """The one numpy formula of the policy's step, for ``act``, ``query`` and the compiled step:
        [clipped frame | latent | 0] → actor, with the frame's constant entries and the latent
        depending on the design only (a compiled program computes them once per rollout)."""
        zero = design[:, 0] * 0.0
        f = frame(obs, last, None, self.commands, clock_values=clock_values, zero=zero)
        latent = self.numpy_actor.latent(privileged(self.normalised(design), mass_com=self.mass_com))
        return self.numpy_actor.action(np.concatenate([f, latent, zero[:, None]], axis=1))

    def act(self, obs, design, k):
        a = self.step_actions(obs, np.asarray(design, dtype=float), self._last, clock(k + 1))
        self._last = clip_action(a)
        return a

    def query(self, obs, design, k, last_action):
        return self.step_actions(obs, np.asarray(design, dtype=float), np.asarray(last_action, dtype=float), clock(k + 1))

    def forward(self, obs, actions, design):
        P, N = actions.shape[:2]
        last = torch.cat([torch.zeros_like(actions[:, :1]), actions[:, :-1]], dim=1)
        f = frame(obs, last, np.arange(1, N + 1), self.commands)
        priv = privileged(self.normalised(design), mass_com=self.mass_com)
        return self.actor(torch.cat([f, priv.expand(P, N, priv.shape[-1])], dim=-1))


acceleration.register(LearnedPolicy, step=fast.compiled_step, kernel=fast.compiled_kernel, adjoint=fast.actor_adjoint)
