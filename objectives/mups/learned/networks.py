"""The networks of the paper's design-conditioned policy (facts §9.3), all with ELU activations.

- privileged encoder: 13 → 64 → 20 → 10 (no activation on the output);
- actor: [current frame 21 | latent 10 | estimate 1] = 32 → 128 → 64 → 32 → 2 (mean action);
- critic: [10-frame history and current frame 231 | privileged 13 | estimate 1] = 245 → 128 → 64 → 32 → 1.

The estimator's target is an all-zero buffer in the original (facts §9.3), so its input to the actor
and the critic is the constant 0 here, kept as an input so the shapes are the paper's.

:class:`PrivilegedActor` (the actor's torch form, written in :mod:`formulas.actor` beside its numpy,
compiled and adjoint forms, and named here for rsl-rl as ``objectives.mups.learned.networks:PrivilegedActor``)
plugs into rsl-rl-lib's ``MLPModel`` as its ``network_cfg`` network: the
model concatenates the observation groups ``frame`` (21) and ``privileged`` (13) and this network
splits them again. It is also the co-design policy's network (:mod:`learned.policy`), where the
gradient of the mean action with respect to the design flows through the privileged encoder.
"""
from __future__ import annotations

import torch
from torch import nn

from objectives.mups.formulas.actor import ESTIMATE_SIZE, LATENT_SIZE, PrivilegedActor, mlp  # noqa: F401

__all__ = ["ESTIMATE_SIZE", "LATENT_SIZE", "Critic", "PrivilegedActor", "mlp"]

class Critic(nn.Module):
    """Value of [history 231 | privileged 13] inputs (..., 244), with the zero estimate appended (245)."""

    def __init__(self, input_dim: int, output_dim: int = 1, hidden_dims=(128, 64, 32)):
        super().__init__()
        self.net = mlp([input_dim + ESTIMATE_SIZE, *hidden_dims, output_dim])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([x, torch.zeros_like(x[..., :ESTIMATE_SIZE])], dim=-1))
