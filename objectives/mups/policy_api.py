"""The policy seam of the MUPS objective: π(observation, design), a Hydra group ``objective/policy``.

A :class:`Policy` gives the two views the paper's pipeline needs of one controller (Sec. III):
- ``act(obs, design, k)``: numpy actions (P, 2) at control step k, called by the simulator once per
  control step for the whole batch (:mod:`sim`); stateful policies clear their memory in ``reset``;
- ``forward(obs, actions, design)``: torch actions (P, N, 2) for all N recorded steps of a rollout at
  once, differentiable with respect to the physical design (P, 1, 4), for the surrogate's ∂a/∂d
  (:mod:`surrogate`). ``obs`` holds the recorded observations at the start of every step and
  ``actions`` the recorded (clipped) actions, constants of the rollout (state alignment).

A policy only acts: ``traceable`` marks a pure function of (obs, design), written against
:mod:`arraymath`, which the simulator may trace into a replayed program (:mod:`numpy_program`); every
other fast form (a policy with memory traced with its state, a numba kernel for the C loop, the compiled
surrogate adjoint) is registered per policy type in the simulator's layer (:mod:`acceleration`), so a
policy without one still runs, on the Python loop and the torch pass. The simulator, the surrogate and
the optimizers know only this interface.

A policy is one class and one YAML, ``conf/objective/policy/<name>.yaml``: its ``_target_`` is a
factory ``factory(task, **settings) -> Policy`` with ``_partial_: true``; the objective calls it with
the task settings (apex height, commanded speed and the simulator's PD gains). The project's two:
``reference`` (:meth:`ReferencePolicy.from_task`, the analytic controller of :mod:`policy`, the
default) and ``learned`` (:meth:`objectives.mups.learned.policy.LearnedPolicy.from_task`, the
paper's design-conditioned PPO policy).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping

import numpy as np

from objectives.mups import acceleration
from objectives.mups import policy as reference
from objectives.mups.compiled_kernels import reference_compiled_kernel
from objectives.mups.trajectory import Observation


class Policy(ABC):
    """π(obs, design) for the simulator (numpy) and the surrogate (torch)."""

    name: str = "policy"
    traceable: bool = False  # a pure numpy function of (obs, design) that the simulator may compile

    def reset(self, design: np.ndarray) -> None:
        """Start of a rollout of the physical designs (P, 4); memoryless policies ignore it."""

    @abstractmethod
    def act(self, obs: Observation, design: np.ndarray, k: int | None) -> np.ndarray:
        """Actions (P, 2) at control step k (0 = the first step after the warm-up; None for a
        traceable policy, which must not depend on it)."""

    @abstractmethod
    def forward(self, obs: Observation, actions, design):
        """Actions (P, N, 2) for the N recorded steps (torch float64), differentiable in design (P, 1, 4)."""

    def query(self, obs: Observation, design: np.ndarray, k: int, last_action: np.ndarray) -> np.ndarray:
        """Actions (P, 2) for observations at control step k whose previous applied action was
        ``last_action`` (P, 2), without touching the policy's rollout memory (diagnostics: the same
        state under other designs). Memoryless policies ignore k and last_action."""
        return self.act(obs, design, None if self.traceable else k)

    def describe(self) -> dict:
        return {"name": self.name}


class ReferencePolicy(Policy):
    """The design-aware analytic controller (:func:`policy.action`): memoryless, traceable."""

    name = "reference"
    traceable = True

    def __init__(self, params: reference.PolicyParams):
        self.params = params

    @classmethod
    def from_task(cls, task: Mapping, **settings) -> "ReferencePolicy":
        """``objective/policy=reference``: the PolicyParams fields in ``settings`` over the task settings
        (an unknown key: the harness's TypeError rule names it and the allowed ones)."""
        task = {k: v for k, v in task.items() if k != "payload"}  # the analytic controller ignores a payload
        return cls(reference.PolicyParams(**{**task, **settings}))

    def act(self, obs, design, k=None):
        return reference.action(obs, design, self.params)

    def forward(self, obs, actions, design):
        return reference.action(obs, design, self.params)


class FunctionPolicy(Policy):
    """A memoryless policy from a plain function fn(obs, design) -> actions written against
    :mod:`arraymath` (numpy and torch alike); e.g. a scripted test controller."""

    def __init__(self, fn, name: str = "function", traceable: bool = True):
        self.fn, self.name, self.traceable = fn, name, traceable

    def act(self, obs, design, k=None):
        return self.fn(obs, design)

    def forward(self, obs, actions, design):
        return self.fn(obs, design)


acceleration.register(ReferencePolicy, kernel=reference_compiled_kernel)  # its numba kernel for the C loop
