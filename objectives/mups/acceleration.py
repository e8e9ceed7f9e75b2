"""The simulator's accelerated forms of a policy, registered per policy type: a policy only acts.

A :class:`policy_api.Policy` implements acting (``act``, the simulator's numpy step) and its torch
``forward`` (the surrogate's ∂a/∂d). How the simulator and the surrogate may run a policy faster is not
part of it: the module that writes a policy type's fast forms registers them here with :func:`register`,
and the simulator (:mod:`sim`) and the compiled surrogate pass (:mod:`surrogate_adjoint`) ask through
:func:`compiled_step`, :func:`compiled_kernel` and :func:`actor_adjoint`:

- ``step(policy) -> CompiledStep``: the step as one numpy formula with state buffers, for the tracer of
  :mod:`numpy_program` (the Python loop); without one, a ``traceable`` policy's ``act`` itself;
- ``kernel(policy) -> CompiledKernel``: a numba kernel for the C loop (:mod:`compiled`);
- ``adjoint(policy) -> surrogate_adjoint.ActorAdjoint | None``: what the compiled surrogate pass needs.

The project's registrations sit beside each policy class, so they are made whenever the type exists:
``reference`` at the end of :mod:`policy_api` (its kernel, written in :mod:`compiled_kernels`),
``learned`` at the end of :mod:`learned.policy` (its step, kernel and adjoint, written in
:mod:`learned.acceleration`). The lookup
is by the exact type: a subclass that acts differently must never inherit its base's kernel, so a type
without an entry (a new policy, a subclass) runs the Python loop and the torch pass, and ``summary.json``
says so (``objective_info.sim_path``/``surrogate_path``, :meth:`objective.MupsObjective.describe`).
Every hook is asked after :meth:`Policy.reset`.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class CompiledStep:
    """How the simulator may compile a policy that keeps per-step state (:func:`compiled_step`):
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


@dataclass(frozen=True)
class Accelerators:
    """A policy type's registered fast forms, each ``f(policy)`` or None (see the module doc)."""

    step: Callable | None = None
    kernel: Callable | None = None
    adjoint: Callable | None = None


_REGISTRY: dict[type, Accelerators] = {}


def register(policy_type: type, *, step: Callable | None = None, kernel: Callable | None = None,
             adjoint: Callable | None = None) -> None:
    """Register the fast forms of ``policy_type`` (its instances exactly, not its subclasses')."""
    _REGISTRY[policy_type] = Accelerators(step, kernel, adjoint)


def _of(policy) -> Accelerators:
    return _REGISTRY.get(type(policy), Accelerators())


def compiled_step(policy) -> CompiledStep | None:
    """The policy's step for the tracer (:mod:`numpy_program`): its registered one, else a ``traceable``
    policy's ``act`` without state, else None (the loop calls ``act`` per step)."""
    step = _of(policy).step
    if step is not None:
        return step(policy)
    if not policy.traceable:
        return None
    return CompiledStep(lambda obs, design: policy.act(obs, design, None), (), None)


def compiled_kernel(policy) -> CompiledKernel | None:
    """The policy's numba kernel for the C loop, or None: the simulator runs the Python loop."""
    kernel = _of(policy).kernel
    return None if kernel is None else kernel(policy)


def actor_adjoint(policy):
    """What the compiled surrogate pass needs of the policy, or None: the surrogate runs the torch pass."""
    adjoint = _of(policy).adjoint
    return None if adjoint is None else adjoint(policy)
