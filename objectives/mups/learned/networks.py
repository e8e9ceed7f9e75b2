"""The networks of the paper's design-conditioned policy (facts §9.3), all with ELU activations.

- privileged encoder: 13 → 64 → 20 → 10 (no activation on the output);
- actor: [current frame 21 | latent 10 | estimate 1] = 32 → 128 → 64 → 32 → 2 (mean action);
- critic: [10-frame history and current frame 231 | privileged 13 | estimate 1] = 245 → 128 → 64 → 32 → 1.

The estimator's target is an all-zero buffer in the original (facts §9.3), so its input to the actor
and the critic is the constant 0 here, kept as an input so the shapes are the paper's.

:class:`PrivilegedActor` plugs into rsl-rl-lib's ``MLPModel`` as its ``network_cfg`` network: the
model concatenates the observation groups ``frame`` (21) and ``privileged`` (13) and this network
splits them again. It is also the co-design policy's network (:mod:`learned.policy`), where the
gradient of the mean action with respect to the design flows through the privileged encoder.
"""
from __future__ import annotations

import torch
from torch import nn

from objectives.mups.learned.frame import FRAME_SIZE, PRIVILEGED_SIZE

LATENT_SIZE = 10
ESTIMATE_SIZE = 1


def mlp(sizes: list[int], last_activation: bool = False) -> nn.Sequential:
    """Linear layers of the given sizes with ELU between them (and after the last if asked)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or last_activation:
            layers.append(nn.ELU())
    return nn.Sequential(*layers)


class PrivilegedActor(nn.Module):
    """Mean action of [frame | privileged] inputs (..., 34) → (..., output_dim)."""

    def __init__(self, input_dim: int, output_dim: int, hidden_dims=(128, 64, 32), encoder_dims=(64, 20)):
        super().__init__()
        if input_dim < FRAME_SIZE + PRIVILEGED_SIZE:
            raise ValueError(f"PrivilegedActor expects {FRAME_SIZE} + {PRIVILEGED_SIZE} (+ morphology) inputs, got {input_dim}")
        self.privileged_size = input_dim - FRAME_SIZE  # 13, or 13 + 4 with mups_leg's morphology (frame.privileged)
        self.encoder = mlp([self.privileged_size, *encoder_dims, LATENT_SIZE])
        self.body = mlp([FRAME_SIZE + LATENT_SIZE + ESTIMATE_SIZE, *hidden_dims], last_activation=True)
        self.output_layer = nn.Linear(hidden_dims[-1], output_dim)
        with torch.no_grad():  # small initial actions, as a fresh PPO policy (and a clean start for cloning)
            self.output_layer.weight.mul_(0.01)
            self.output_layer.bias.zero_()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        frame, priv = x[..., :FRAME_SIZE], x[..., FRAME_SIZE:]
        latent = self.encoder(priv)
        estimate = torch.zeros_like(frame[..., :ESTIMATE_SIZE])
        return self.output_layer(self.body(torch.cat([frame, latent, estimate], dim=-1)))


class Critic(nn.Module):
    """Value of [history 231 | privileged 13] inputs (..., 244), with the zero estimate appended (245)."""

    def __init__(self, input_dim: int, output_dim: int = 1, hidden_dims=(128, 64, 32)):
        super().__init__()
        self.net = mlp([input_dim + ESTIMATE_SIZE, *hidden_dims, output_dim])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([x, torch.zeros_like(x[..., :ESTIMATE_SIZE])], dim=-1))
