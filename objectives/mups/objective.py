"""The MUPS v2 co-design objective (facts §4, §5) on the MuJoCo simulator with the reference policy.

`evaluate_detailed(X)` rolls all P designs out in one batched closed loop and returns the summed
per-step cost of :mod:`cost`. Failure rule (documented in NOTES.md):
- a fall after step k (termination contact or pitch limit): the cost of steps 0..k plus
  ``fall_penalty_per_step`` for each of the N − 1 − k remaining steps. The penalty exceeds any
  step's cost (≤ ~3.6), so an earlier fall always costs more; the result stays finite.
- a diverged state: the fixed ``diverged_penalty``, above any fall.
Both are flagged, with the reason, and never raise.

The surrogate (`surrogate_detailed(x)`, `surrogate_batch(X)`; the pipeline is in :mod:`surrogate`,
measured in SURROGATE.md) is one no-grad rollout through the same path as `evaluate` plus one
batched torch pass over all its control steps; its value equals `evaluate` (state alignment).
Settings under `surrogate:` (srb: model | original, contact: sim | srb, detail: false).
"""
from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace

import numpy as np

from objectives import validate
from objectives.base import Evaluation, Objective, SurrogateResult
from objectives.mups import constants as C
from objectives.mups import design_check
from objectives.mups.formulas.cost import COST_TERMS, CostSettings, step_costs
from objectives.mups.leg import LegModels
from objectives.mups.model import MupsModel
from objectives.mups.parameters import parameter_set
from objectives.mups.payload import Payload, payload_model, privileged_entries
from objectives.mups.policy_api import Policy, ReferencePolicy
from objectives.mups.sim import SimSettings, Simulator
from objectives.mups.starts import average_evaluation, average_pass, expand, offsets_from
from objectives.mups.surrogate import SurrogatePass, SurrogateSettings, srb_params_for, surrogate_pass, surrogate_path
from objectives.mups.surrogate_adjoint import supported
from objectives.mups.trajectory import Trajectory
from objectives.space import ConfigError, DesignSpace, as_floats


class MupsObjective(Objective):
    has_surrogate = True
    cost_terms = (*COST_TERMS, "fall_penalty")  # Evaluation.terms of evaluation_from

    def __init__(self, name: str = "mups", active: Sequence[str] = C.PARAM_NAMES,
                 fixed: str | Mapping[str, float] = "nominal", x0_physical: Sequence[float] | None = None,
                 cost: Mapping | None = None, sim: Mapping | None = None,
                 policy: Callable[[Mapping], Policy] = ReferencePolicy.from_task, threads: int | None = None, n_steps: int = C.N_STEPS,
                 fall_penalty_per_step: float = 10.0, diverged_penalty: float = 1.0e4, rng=None,
                 surrogate: Mapping | None = None, starts: Mapping | None = None, payload: Mapping | None = None,
                 parameters: str = "spring"):
        self.name = name
        self.active = tuple(active)
        ps = parameter_set(parameters)
        unknown = [p for p in self.active if p not in ps.names]
        if unknown or not self.active or len(set(self.active)) != len(self.active):
            raise ConfigError(f"objective.active: expected distinct names from {list(ps.names)}, got {list(active)}")
        idx = tuple(ps.names.index(p) for p in self.active)
        base_design = _fixed_design(fixed, ps)
        x0 = base_design[list(idx)] if x0_physical is None else as_floats("objective.x0_physical", x0_physical)
        if x0.shape != (len(self.active),):
            raise ConfigError(f"objective.x0_physical: expected {len(self.active)} values for {list(self.active)}, got {list(x0_physical)}")
        nominal = ps.nominal[list(idx)]
        if x0_physical is not None:
            design_check.start_in_box(self.active, x0 / nominal, ps.lower[list(idx)], ps.upper[list(idx)], nominal)
        self.space = DesignSpace(names=self.active, nominal=nominal, lower=ps.lower[list(idx)],
                                 upper=ps.upper[list(idx)], x0=x0 / nominal,
                                 units=tuple(ps.units[i] for i in idx),
                                 labels=tuple(ps.labels[i] for i in idx))
        self.parameters = ps
        cost_settings = CostSettings(**dict(cost or {}))
        sim_settings = SimSettings(**_tuples(dict(sim or {})))
        kp, kd = sim_settings.kp_kd
        task = dict(apex_height=cost_settings.z_des, forward_speed=cost_settings.v_des, kp=kp, kd=kd)
        self.payload, model = _payload(payload, sim_settings, task)
        self.simulator = Simulator(sim_settings, threads=validate.optional_integer("objective.threads", threads, 1),
                                   model=model, ndesign=len(ps.names))
        self.leg_models = _leg_models(ps, sim_settings, self.payload)
        surrogate_settings = SurrogateSettings(**dict(surrogate or {}))
        self.model = MupsModel(
            sim=sim_settings, cost=cost_settings, policy=_policy(policy, task),
            srb=srb_params_for(surrogate_settings.srb, self.simulator.model, sim_settings.spring),
            surrogate=surrogate_settings, base_design=base_design, active=idx, nominal=nominal,
            n_steps=validate.integer("objective.n_steps", n_steps, minimum=1),
            fall_penalty_per_step=validate.non_negative("objective.fall_penalty_per_step", fall_penalty_per_step),
            diverged_penalty=validate.positive("objective.diverged_penalty", diverged_penalty),
            starts=offsets_from(starts), morphology=ps.srb_for)
        self.penalty = self.model.diverged_penalty

    # views of the model, for callers that read one setting
    cost_settings = property(lambda self: self.model.cost)
    sim_settings = property(lambda self: self.model.sim)
    surrogate_settings = property(lambda self: self.model.surrogate)
    srb_params = property(lambda self: self.model.srb)
    policy = property(lambda self: self.model.policy)
    base_design = property(lambda self: self.model.base_design)
    n_steps = property(lambda self: self.model.n_steps)
    fall_penalty_per_step = property(lambda self: self.model.fall_penalty_per_step)

    def with_starts(self, offsets: Sequence[float]) -> MupsObjective:
        """This objective evaluated from other start states: the initial hip-height offsets ``offsets`` (m)
        instead of ``objective.starts``'s (held-out starts, ``python -m surge_bench.robustness --tolerance``)."""
        other = copy.copy(self)
        other.model = replace(self.model, starts=tuple(float(v) for v in offsets))
        return other

    def full_design(self, X: np.ndarray) -> np.ndarray:
        """Normalised active parameters (P, n) -> physical (P, 4) with the fixed ones filled in."""
        return self.model.physical(self.space.check_batch(X))

    def rollout(self, X: np.ndarray) -> Trajectory:
        """The rollouts of designs X (P, n): P rows, or P·K design-major rows with ``starts.count`` K > 1."""
        return self._rollout(self.space.check_batch(X))

    def _rollout(self, X: np.ndarray, activations: bool = False) -> Trajectory:
        """Rollout of checked designs X (P, n), one row per design and start (starts.py); ``activations``:
        keep the policy's per-step activations (Simulator.rollout) for the surrogate's pass."""
        design, heights = expand(self.model.physical(X), self.model.starts)
        models = None
        if self.leg_models is not None:  # mups_leg: one model per design row (leg.py), each starting as high above its standing height
            models, offsets = self.leg_models.models_and_offsets(design[:, self.parameters.morphology])
            heights = offsets if heights is None else heights + offsets
        return self.simulator.rollout(design, self.model.policy, self.model.n_steps, heights, models, activations)

    def standing_offsets(self, design: np.ndarray) -> np.ndarray:
        """(P,) standing hip height of each physical design (P, ndesign) minus the hardware's (m): mups_leg's
        morphology moves it (leg.start_offset), every other problem's is 0."""
        design = np.asarray(design, dtype=float)
        if self.leg_models is None:
            return np.zeros(design.shape[0])
        return self.leg_models.offsets(design[:, self.parameters.morphology])

    def models_for(self, design: np.ndarray):
        """Per-design MjModels of physical designs (P, ndesign) (mups_leg), None where every design has the
        simulator's model."""
        return None if self.leg_models is None else self.leg_models.models(design[:, self.parameters.morphology])

    def evaluate_detailed(self, X: np.ndarray) -> Evaluation:
        """A candidate that cannot be evaluated (non-finite, outside the box, a morphology MjSpec
        cannot compile) is flagged with its reason, not an error (design_check.py)."""
        return design_check.evaluate_valid(self, self.space.check_batch(X), lambda X: self.evaluation_from(self.rollout(X)))

    def motor_torque(self, tr: Trajectory) -> np.ndarray:
        """(P, N, 2) torque of the heat term, as chosen by cost.torque."""
        return self.model.heat_torque(tr)

    def evaluation_from(self, tr: Trajectory) -> Evaluation:
        """Fitness, flags, per-term totals and reasons of a recorded rollout (rule in the module doc)."""
        m = self.model
        terms = step_costs(m.heat_torque(tr), tr.z_next, tr.base_vel[:, 1:, 0], tr.qd[:, 1:], m.cost)
        counted = tr.counted
        totals = {k: np.where(counted, v, 0.0).sum(axis=1) for k, v in terms.items()}
        fitness = m.penalised(sum(totals.values()), m.fall_penalty(tr), tr.diverged)
        totals["fall_penalty"] = m.fall_penalty(tr)
        for v in totals.values():
            v[tr.diverged] = 0.0
        ev = Evaluation(fitness=fitness, flagged=tr.failed, terms=totals, reasons=list(tr.reason))
        return average_evaluation(ev, len(m.starts))  # per design over its starts (starts.py)

    # ------------------------------------------------------------------ surrogate (SurGE, GD)

    def surrogate_batch_detailed(self, X: np.ndarray, detail: bool | None = None,
                                 evaluation: bool = True) -> tuple[SurrogatePass, Evaluation | None]:
        """One no-grad rollout of all P designs (the evaluate path) + one batched pass (surrogate.surrogate_pass).

        Returns the pass (values (P,), grads (P, n), per-path and, with detail, per-term gradients)
        and the rollout's Evaluation (identical to ``evaluate_detailed(X)``; None with ``evaluation=False``,
        for callers that need only values and gradients: right after a rollout its numpy costs several times
        its warm time, ``scripts/after_rollout_cost.py``)."""
        X = self.space.check_batch(X)  # the one input check of a surrogate call
        design_check.require_finite(self, X)
        detail = self.model.surrogate.detail if detail is None else bool(detail)
        tr = self._rollout(X, activations=not detail and supported(self.model) is None)  # the compiled pass's
        rows, _ = expand(X, self.model.starts)  # the rollout's rows: each design once per start
        return (average_pass(surrogate_pass(self.model, tr, rows, detail=detail), len(self.model.starts)),
                self.evaluation_from(tr) if evaluation else None)

    def surrogate_detailed(self, x: np.ndarray) -> SurrogateResult:
        res, ev = self.surrogate_batch_detailed(np.asarray(x, dtype=float).reshape(1, -1))
        return SurrogateResult(value=float(res.values[0]), grad=res.grads[0].copy(), evaluation=ev, info=res.row(0))

    def surrogate(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        res, _ = self.surrogate_batch_detailed(np.asarray(x, dtype=float).reshape(1, -1), detail=False, evaluation=False)
        return float(res.values[0]), res.grads[0].copy()

    def surrogate_batch(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        res, _ = self.surrogate_batch_detailed(X, detail=False, evaluation=False)
        return res.values, res.grads

    def paths(self) -> dict:
        """Which simulator loop and surrogate pass this objective runs (summary.json's objective_info,
        docs/records.md): ``sim_path`` compiled | python and ``surrogate_path`` adjoint | torch, each with
        its ``*_reason`` where it falls back (None where it does not)."""
        sim_path, sim_reason = self.simulator.path(self.model.policy, self.base_design[None])
        surrogate, surrogate_reason = surrogate_path(self.model)
        return {"sim_path": sim_path, "sim_path_reason": sim_reason,
                "surrogate_path": surrogate, "surrogate_path_reason": surrogate_reason}

    def describe(self) -> dict:
        names = self.parameters.names
        return {**super().describe(), **self.paths(), "fixed": {names[i]: float(self.base_design[i])
                                               for i in range(len(names)) if i not in self.model.active},
                "policy": self.model.policy.describe(),
                **({"payload": self.payload.as_dict()} if self.payload is not None else {}),
                "gains": self.sim_settings.gains, "threads": self.simulator.threads,
                "surrogate": {"srb": self.surrogate_settings.srb, "contact": self.surrogate_settings.contact,
                              "mass": self.srb_params.mass, "pitch_inertia": self.srb_params.pitch_inertia}}


def _payload(cfg, sim_settings: SimSettings, task: dict):
    """(Payload or None, its configured MjModel or None) of ``objective.payload`` (:mod:`payload`,
    problem mups_payload); with a payload the policy's task gets its privileged entries."""
    payload = Payload.from_config(cfg)
    if payload is None:
        return None, None
    task["payload"] = tuple(float(v) for v in privileged_entries(payload))
    return payload, payload_model(sim_settings, payload)


def _policy(factory, task: dict) -> Policy:
    """The policy ``factory(task)`` builds (``objective/policy=<name>``, conf/objective/policy/: a
    ``_partial_`` factory; policy_api's module doc)."""
    if isinstance(factory, str):  # `objective.policy=learned` replaced the group's node by a string
        raise ConfigError(f"objective.policy: the policy is a config group now: objective/policy={factory} "
                          f"(conf/objective/policy/)")
    if not callable(factory):
        raise ConfigError(f"objective.policy: expected a policy factory (choose one with objective/policy=<name>, "
                          f"conf/objective/policy/), got {factory!r}")
    try:
        policy = factory(task)
    except TypeError as exc:  # a key of conf/objective/policy/<name>.yaml the factory does not take
        unknown = _unknown_factory_key(factory, exc)
        if unknown is None:
            raise
        raise ConfigError(f"objective.policy: {unknown}") from None
    if not isinstance(policy, Policy):
        raise ConfigError(f"objective.policy: the factory gave a {type(policy).__name__}, not a "
                          f"objectives.mups.policy_api.Policy")
    return policy


def _unknown_factory_key(factory, exc: TypeError) -> str | None:
    """"unknown key 'foo' for LearnedPolicy.from_task; allowed: checkpoint" when ``exc`` is the factory's
    own signature refusing a keyword (a settings class inside it has the harness's rule, surge_bench.run)."""
    import inspect
    import re

    func = getattr(factory, "func", factory)
    name = getattr(func, "__qualname__", "")
    match = re.search(r"got an unexpected keyword argument '(\w+)'", str(exc))
    if not match or not str(exc).startswith(f"{name}()"):
        return None
    params = list(inspect.signature(func).parameters.values())[1:]  # the first one is the task
    allowed = [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    return f"unknown key '{match[1]}' for {name}; allowed: {', '.join(allowed) or 'none'}"


def _fixed_design(fixed, ps=None) -> np.ndarray:
    """Physical (ndesign,) design holding the inactive parameters' values."""
    ps = ps or parameter_set("spring")
    presets = ps.presets()
    if isinstance(fixed, str):
        if fixed not in presets:
            raise ConfigError(f"objective.fixed: expected one of {sorted(presets)} or a mapping, got {fixed!r}")
        values = presets[fixed]
    elif isinstance(fixed, Mapping):
        bad = [k for k in fixed if k not in ps.names]
        if bad:
            raise ConfigError(f"objective.fixed: unknown parameter(s) {bad}; expected names from {list(ps.names)}")
        values = {**presets["nominal"], **{k: validate.positive(f"objective.fixed.{k}", v) for k, v in fixed.items()}}
    else:
        raise ConfigError(f"objective.fixed: expected 'nominal', 'centre' or a mapping, got {fixed!r}")
    return np.array([values[p] for p in ps.names], dtype=float)


def _leg_models(ps, sim_settings: SimSettings, payload):
    """The per-design model builder of the leg's parameter set (leg.LegModels), None for the spring's."""
    if ps.key != "leg":
        return None
    if payload is not None:
        raise ConfigError("objective.payload: a payload is not available with objective.parameters=leg")
    return LegModels(sim_settings)


def _tuples(d: dict) -> dict:
    """YAML lists -> tuples for the frozen settings dataclasses."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
