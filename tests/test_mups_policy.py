"""The reference policy: one formula, numpy in the loop and torch (batched, differentiable) after it."""
from __future__ import annotations

import numpy as np
import torch

from objectives.mups import policy
from objectives.mups.objective import MupsObjective
from objectives.mups.trajectory import Observation


def _torch_observation(tr) -> Observation:
    obs = tr.observation()
    return Observation(*(torch.as_tensor(getattr(obs, f), dtype=torch.float64) for f in obs.__dataclass_fields__))


def test_batched_torch_recomputation_equals_recorded_actions():
    obj = MupsObjective(threads=1, n_steps=50)
    X = np.array([[1.0, 1.0, 1.0, 1.0], [2.0, 0.75, 1.3, 1.0], [0.5, 1.1, 0.9, 1.8]])
    tr = obj.rollout(X)
    assert not tr.failed.any()
    design = torch.as_tensor(tr.design, dtype=torch.float64)[:, None, :].expand(-1, tr.n_steps, -1)
    a = policy.action(_torch_observation(tr), design, obj.policy.params)  # one call for all P×N steps
    assert a.shape == tr.action.shape and a.dtype == torch.float64
    assert np.allclose(a.numpy(), tr.action, rtol=0, atol=1e-9)


def test_actions_depend_differentiably_on_the_design():
    obj = MupsObjective(threads=1, n_steps=30)
    tr = obj.rollout(np.ones((1, 4)))
    design = torch.tensor(tr.design, dtype=torch.float64, requires_grad=True)
    a = policy.action(_torch_observation(tr), design[:, None, :], obj.policy.params)
    a.sum().backward()
    assert torch.isfinite(design.grad).all() and design.grad.abs().sum() > 0
