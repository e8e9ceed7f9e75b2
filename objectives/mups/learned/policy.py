"""`objective.policy=learned`: the trained design-conditioned policy as a :class:`policy_api.Policy`.

Co-design inference as the original (facts §9.3, §9.5): the mean action of the actor with the
*privileged* encoder, zero commands, no noise, no randomisation. The actor observes the current
21-value frame (:mod:`learned.frame`) — state, last applied action and the 0.4 s phase clock — and
the privileged vector whose last 4 entries are the normalised design, so

- ``act`` (simulator): one batched no-grad forward per control step, keeping the last clipped action
  and counting steps (the clock starts at t = 1 after the warm-up step, facts §10.10);
- ``forward`` (surrogate): all N recorded steps at once, the last actions and clock taken from the
  recording, differentiable in the design through the privileged encoder (the paper's ∂a/∂d).

Both run the same float64 weights; the per-step numpy forward (:class:`_NumpyActor`) evaluates the
design-only privileged encoder once per rollout and the actor body with numpy matmuls (per-call
overhead of torch would otherwise dominate a 16-design control step), so the surrogate's torch
forward recomputes the simulator's actions to rounding (``action_recompute_max_err``). The checkpoint (:mod:`learned.checkpoint`) is loaded with ``weights_only=True``.
"""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from objectives.mups import constants as C
from objectives.mups.actuation import clip_action
from objectives.mups.learned import checkpoint as ckpt
from objectives.mups.learned.frame import FRAME_SIZE, OBS_CLIP, clock, frame, frame_columns, privileged
from objectives.mups.policy_api import CompiledStep, Policy
from objectives.space import ConfigError


def _elu_inplace(x: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """ELU(x) = max(x, 0) + expm1(min(x, 0)) (facts §9.3), written into x; ``tmp`` is scratch.

    Computed as max(x, expm1(min(x, 0))) — three passes instead of four, and the same value bit for
    bit: for x ≥ 0 the second argument is expm1(0) = 0; for x < 0 expm1(x) > x (e^x − 1 − x ≈ x²/2),
    and rounding to nearest keeps fl(expm1(x)) ≥ x (tested over 10⁷ values from 1e−320 to 1e3,
    subnormals, ±0, ±inf and NaN)."""
    np.minimum(x, 0.0, out=tmp)
    np.expm1(tmp, out=tmp)
    np.maximum(x, tmp, out=x)
    return x


def _elu(x):
    """:func:`_elu_inplace` as one expression (the same three ufunc calls, so the same values), for
    the traced formula of :meth:`LearnedPolicy.compiled_step`."""
    return np.maximum(x, np.expm1(np.minimum(x, 0.0)))


class _NumpyActor:
    """The actor of :class:`networks.PrivilegedActor` in numpy float64 (same weights).

    The body's forward runs on preallocated buffers (:meth:`buffers`): the input [frame | latent |
    estimate 0] whose latent part is written once (per rollout for ``act``), the frame written into
    its first 21 columns, and one buffer per layer (no allocation per control step)."""

    def __init__(self, actor: torch.nn.Module):
        lin = lambda seq: [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
                           for m in seq if isinstance(m, torch.nn.Linear)]
        self.encoder, self.body = lin(actor.encoder), lin(actor.body)
        self.out = (actor.output_layer.weight.detach().numpy().T.copy(), actor.output_layer.bias.detach().numpy().copy())

    def latent(self, priv: np.ndarray) -> np.ndarray:
        x = priv
        for i, (w, b) in enumerate(self.encoder):
            x = x @ w + b
            if i < len(self.encoder) - 1:
                x = _elu_inplace(x, np.empty_like(x))
        return x

    def buffers(self, latent: np.ndarray) -> tuple:
        """(input, [(layer, scratch) ...], output) buffers for len(latent) rows, the latent written in;
        the caller writes the frame into ``input[:, :FRAME_SIZE]``."""
        B = latent.shape[0]
        x = np.zeros((B, FRAME_SIZE + latent.shape[1] + 1))
        x[:, FRAME_SIZE:FRAME_SIZE + latent.shape[1]] = latent
        hidden = [(np.empty((B, w.shape[1])), np.empty((B, w.shape[1]))) for w, _ in self.body]
        return x, hidden, np.empty((B, self.out[0].shape[1]))

    def forward(self, bufs: tuple) -> np.ndarray:
        """The action (a new array) of the input buffer of ``bufs``."""
        x, hidden, out = bufs
        for (w, b), (h, tmp) in zip(self.body, hidden):
            np.matmul(x, w, out=h)
            h += b
            x = _elu_inplace(h, tmp)
        np.matmul(x, self.out[0], out=out)
        out += self.out[1]
        return out.copy()

    def traced_latent(self, priv):
        """:meth:`latent` as expressions (traceable: no buffers)."""
        x = priv
        for i, (w, b) in enumerate(self.encoder):
            x = x @ w + b
            if i < len(self.encoder) - 1:
                x = _elu(x)
        return x

    def traced_action(self, x):
        """:meth:`forward` of an input (P, 32) as expressions (traceable): the same calls in order."""
        for w, b in self.body:
            x = _elu(x @ w + b)
        return x @ self.out[0] + self.out[1]

    def action(self, frame: np.ndarray, latent: np.ndarray) -> np.ndarray:
        """The action of frames (B, 21) with latents (B, 10), on buffers of their own."""
        bufs = self.buffers(latent)
        bufs[0][:, :FRAME_SIZE] = frame
        return self.forward(bufs)


class LearnedPolicy(Policy):
    name = "learned"
    traceable = False

    def __init__(self, actor: torch.nn.Module, source: str = "", meta: dict | None = None):
        self.actor = actor.double().eval()
        for p in self.actor.parameters():
            p.requires_grad_(False)
        self.source, self.meta = source, dict(meta or {})
        self._np = _NumpyActor(self.actor)
        self._last = np.zeros((0, 2))
        self._latent = np.zeros((0, 10))
        self._state: dict[int, tuple] = {}  # batch size -> (last action, clock) buffers of compiled_step

    @classmethod
    def from_settings(cls, params: Mapping, task: Mapping, checkpoint: str | None = None) -> "LearnedPolicy":
        if params:
            raise ConfigError(f"objective.policy_params: policy 'learned' takes no settings (its checkpoint is "
                              f"objective.policy_checkpoint), got {sorted(params)}")
        path = checkpoint or ckpt.SHIPPED
        actor, meta = ckpt.load_actor(Path(path))
        return cls(actor, str(path), meta)

    def describe(self) -> dict:
        return {"name": self.name, "checkpoint": self.source, **{k: self.meta[k] for k in ("commit", "sha256")
                                                                   if k in self.meta}}

    def reset(self, design: np.ndarray) -> None:
        design = np.asarray(design, dtype=float)
        self._last = np.zeros((design.shape[0], 2))
        self._latent = self._np.latent(privileged(design / C.DESIGN_NOMINAL))
        self._bufs = self._np.buffers(self._latent)
        self._fixed_written = False

    def compiled_step(self) -> CompiledStep:
        """The step of :meth:`act` as one formula of (live observation, design, last applied action,
        clock) for the simulator to compile: the state buffers (P, 2) persist per batch size, so the
        traced program is reused across rollouts; ``advance`` writes the clipped action applied at
        step k − 1 and the clock of step counter k + 1 (facts §10.10) before step k."""
        P = self._latent.shape[0]
        if P not in self._state:
            self._state[P] = (np.zeros((P, 2)), np.zeros((P, 2)))
        last, clock_buf = self._state[P]
        last.fill(0.0)

        def advance(k: int, applied: np.ndarray) -> None:
            np.copyto(last, applied)
            clock_buf[...] = clock(k + 1)

        return CompiledStep(self._step_formula, (last, clock_buf), advance)

    def _step_formula(self, obs, design, last, clock_buf):
        """:meth:`act` as an expression: [clipped frame | latent | 0] → actor, the same numpy calls on the
        same values (the fixed frame entries as 0 + c, the latent from the design: both once per rollout)."""
        zero = design[:, 0] * 0.0
        cols = frame_columns(obs, last, None, clock_values=(clock_buf[:, 0], clock_buf[:, 1]))
        cols = [zero + c if isinstance(c, float) else c for c in cols]
        f = np.minimum(np.maximum(np.stack(cols, axis=-1), -OBS_CLIP), OBS_CLIP)
        latent = self._np.traced_latent(privileged(design / C.DESIGN_NOMINAL))
        return self._np.traced_action(np.concatenate([f, latent, zero[:, None]], axis=1))

    def act(self, obs, design, k):
        frame(obs, self._last, k + 1, out=self._bufs[0][:, :FRAME_SIZE], fixed_written=self._fixed_written)
        self._fixed_written = True  # zero commands: the fixed entries stay as the first step wrote them
        a = self._np.forward(self._bufs)
        self._last = clip_action(a)
        return a

    def query(self, obs, design, k, last_action):
        latent = self._np.latent(privileged(np.asarray(design, dtype=float) / C.DESIGN_NOMINAL))
        return self._np.action(frame(obs, np.asarray(last_action, dtype=float), k + 1), latent)

    def forward(self, obs, actions, design):
        P, N = actions.shape[:2]
        last = torch.cat([torch.zeros_like(actions[:, :1]), actions[:, :-1]], dim=1)
        f = frame(obs, last, np.arange(1, N + 1))
        priv = privileged(design / torch.as_tensor(C.DESIGN_NOMINAL, dtype=design.dtype))
        return self.actor(torch.cat([f, priv.expand(P, N, priv.shape[-1])], dim=-1))
