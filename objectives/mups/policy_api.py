"""The policy seam of the MUPS objective: π(observation, design), a Hydra group ``objective/policy``.

A :class:`Policy` gives the two views the paper's pipeline needs of one controller (Sec. III):
- ``act(obs, design, k)``: numpy actions (P, 2) at control step k, called by the simulator once per
  control step for the whole batch (:mod:`sim`); stateful policies clear their memory in ``reset``;
- ``forward(obs, actions, design)``: torch actions (P, N, 2) for all N recorded steps of a rollout at
  once, differentiable with respect to the physical design (P, 1, 4), for the surrogate's ∂a/∂d
  (:mod:`surrogate`). ``obs`` holds the recorded observations at the start of every step and
  ``actions`` the recorded (clipped) actions, constants of the rollout (state alignment).

``traceable`` policies are pure functions of (obs, design), written against :mod:`arraymath`; the
simulator compiles their numpy step into a replayed program (:mod:`numpy_program`); a policy with
per-step memory can still be compiled through :meth:`Policy.compiled_step`. The simulator,
the surrogate and the optimizers know only this interface.

A policy is one class and one YAML, ``conf/objective/policy/<name>.yaml``: its ``_target_`` is a
factory ``factory(task, **settings) -> Policy`` with ``_partial_: true``; the objective calls it with
the task settings (apex height, commanded speed and the simulator's PD gains). The project's two:
``reference`` (:meth:`ReferencePolicy.from_task`, the analytic controller of :mod:`policy`, the
default) and ``learned`` (:meth:`objectives.mups.learned.policy.LearnedPolicy.from_task`, the
paper's design-conditioned PPO policy).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from objectives.mups import policy as reference
from objectives.mups.trajectory import Observation


@dataclass(frozen=True)
class CompiledStep:
    """How the simulator may compile a policy that keeps per-step state (:meth:`Policy.compiled_step`):
    ``formula(obs, design, *state)`` gives the actions (P, 2) from the live observation, the designs and
    the ``state`` buffers; ``advance(k, applied)`` refills those buffers before control step k, from
    the clipped action the simulator applied at step k − 1 (zeros at k = 0)."""

    formula: Callable
    state: tuple
    advance: Callable | None


@dataclass(frozen=True)
class CompiledKernel:
    """How the C loop (:mod:`compiled`) runs a policy: ``key`` names the compiled kernel (one cfunc per
    key and process), ``build()`` returns the numba kernel (:mod:`compiled_kernels` calling convention);
    ``aux(design)`` gives the per-design rows (P, w) of a rollout (or None) and ``step(N)`` the per-step
    rows (N, w) (or None); ``activations`` (offset, count): the slice of a design's aux row that holds the
    policy's activations after its step, which a rollout may keep for the surrogate (or None)."""

    key: tuple
    build: Callable
    aux: Callable | None = None
    step: Callable | None = None
    activations: tuple[int, int] | None = None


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

    def compiled_step(self) -> CompiledStep | None:
        """A :class:`CompiledStep` whose formula gives exactly the actions of :meth:`act`, for the
        simulator to compile (:mod:`numpy_program`), or None (it then calls :meth:`act` per step).
        Called after :meth:`reset`. The default: a ``traceable`` policy's ``act`` itself, without
        state; a policy with rollout memory overrides it."""
        if not self.traceable:
            return None
        return CompiledStep(lambda obs, design: self.act(obs, design, None), (), None)

    def compiled_kernel(self) -> CompiledKernel | None:
        """The policy's step as a numba kernel for the C loop (:mod:`compiled`), or None: the simulator
        then runs the Python loop (:meth:`compiled_step` / :meth:`act`). Called after :meth:`reset`."""
        return None

    def actor_adjoint(self):
        """What the compiled surrogate pass needs of the policy (:class:`surrogate_adjoint.ActorAdjoint`), or None:
        the surrogate then runs the torch pass (:func:`surrogate.torch_pass`). Only the learned policy has one."""
        return None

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

    def compiled_kernel(self) -> CompiledKernel:
        from objectives.mups.compiled_kernels import reference_kernel

        return CompiledKernel(("reference", self.params), lambda: reference_kernel(self.params))


class FunctionPolicy(Policy):
    """A memoryless policy from a plain function fn(obs, design) -> actions written against
    :mod:`arraymath` (numpy and torch alike); e.g. a scripted test controller."""

    def __init__(self, fn, name: str = "function", traceable: bool = True):
        self.fn, self.name, self.traceable = fn, name, traceable

    def act(self, obs, design, k=None):
        return self.fn(obs, design)

    def forward(self, obs, actions, design):
        return self.fn(obs, design)

