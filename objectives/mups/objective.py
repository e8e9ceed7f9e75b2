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

from collections.abc import Mapping, Sequence

import numpy as np

from objectives import validate
from objectives.base import Evaluation, Objective, SurrogateResult
from objectives.mups import constants as C
from objectives.mups import policy
from objectives.mups.cost import CostSettings, pd_torque, step_costs
from objectives.mups.sim import SimSettings, Simulator, Trajectory
from objectives.mups.surrogate import SurrogatePass, SurrogateSettings, srb_params_for, surrogate_pass
from objectives.space import ConfigError, DesignSpace

PHYSICAL_LOWER = C.BOUNDS_LOWER * C.DESIGN_NOMINAL
PHYSICAL_UPPER = C.BOUNDS_UPPER * C.DESIGN_NOMINAL
FIXED_PRESETS = {
    "nominal": dict(zip(C.PARAM_NAMES, C.DESIGN_NOMINAL)),  # the original code and the hardware
    "centre": dict(zip(C.PARAM_NAMES, 0.5 * (PHYSICAL_LOWER + PHYSICAL_UPPER))),  # the paper's figure
}


class MupsObjective(Objective):
    has_surrogate = True

    def __init__(self, name: str = "mups", active: Sequence[str] = C.PARAM_NAMES,
                 fixed: str | Mapping[str, float] = "nominal", x0_physical: Sequence[float] | None = None,
                 cost: Mapping | None = None, sim: Mapping | None = None, policy_params: Mapping | None = None,
                 threads: int | None = None, n_steps: int = C.N_STEPS, fall_penalty_per_step: float = 10.0,
                 diverged_penalty: float = 1.0e4, rng=None, surrogate: Mapping | None = None):
        self.name = name
        self.active = tuple(active)
        unknown = [p for p in self.active if p not in C.PARAM_NAMES]
        if unknown or not self.active or len(set(self.active)) != len(self.active):
            raise ConfigError(f"objective.active: expected distinct names from {list(C.PARAM_NAMES)}, got {list(active)}")
        self._idx = np.array([C.PARAM_NAMES.index(p) for p in self.active])
        self.base_design = _fixed_design(fixed)
        x0 = self.base_design[self._idx] if x0_physical is None else np.asarray(x0_physical, dtype=float)
        if x0.shape != (len(self.active),):
            raise ConfigError(f"objective.x0_physical: expected {len(self.active)} values for {list(self.active)}, got {list(x0_physical)}")
        nominal = C.DESIGN_NOMINAL[self._idx]
        self.space = DesignSpace(names=self.active, nominal=nominal, lower=C.BOUNDS_LOWER[self._idx],
                                 upper=C.BOUNDS_UPPER[self._idx], x0=x0 / nominal,
                                 units=tuple(C.PARAM_UNITS[i] for i in self._idx))
        self.cost_settings = CostSettings(**dict(cost or {}))
        self.sim_settings = SimSettings(**_tuples(dict(sim or {})))
        kp, kd = self.sim_settings.kp_kd
        task = dict(apex_height=self.cost_settings.z_des, forward_speed=self.cost_settings.v_des, kp=kp, kd=kd)
        self.policy_params = policy.PolicyParams(**{**task, **dict(policy_params or {})})
        self.simulator = Simulator(self.sim_settings, threads=validate.optional_integer("objective.threads", threads, 1))
        self.n_steps = validate.integer("objective.n_steps", n_steps, minimum=1)
        self.fall_penalty_per_step = validate.non_negative("objective.fall_penalty_per_step", fall_penalty_per_step)
        self.penalty = validate.positive("objective.diverged_penalty", diverged_penalty)
        self.surrogate_settings = SurrogateSettings(**dict(surrogate or {}))
        self.srb_params = srb_params_for(self.surrogate_settings.srb, self.simulator.model, self.sim_settings.spring)

    def full_design(self, X: np.ndarray) -> np.ndarray:
        """Normalised active parameters (P, n) -> physical (P, 4) with the fixed ones filled in."""
        X = self.space.check_batch(X)
        d = np.repeat(self.base_design[None], X.shape[0], axis=0)
        d[:, self._idx] = self.space.to_physical(X)
        return d

    def controller(self, obs, design):
        """The reference policy with this objective's parameters (numpy in, numpy out)."""
        return policy.action(obs, design, self.policy_params)

    def rollout(self, X: np.ndarray) -> Trajectory:
        return self.simulator.rollout(self.full_design(X), self.controller, self.n_steps)

    def evaluate_detailed(self, X: np.ndarray) -> Evaluation:
        return self.evaluation_from(self.rollout(X))

    def motor_torque(self, tr: Trajectory) -> np.ndarray:
        """(P, N, 2) torque of the heat term, as chosen by cost.torque."""
        if self.cost_settings.torque == "sim_motor":
            return tr.tau_motor_sim
        s = self.cost_settings
        return pd_torque(tr.q[:, :-1], tr.qd[:, :-1], tr.action, s.kp, s.kd)

    def evaluation_from(self, tr: Trajectory) -> Evaluation:
        """Fitness, flags, per-term totals and reasons of a recorded rollout (rule in the module doc)."""
        terms = step_costs(self.motor_torque(tr), tr.z_next, tr.base_vel[:, 1:, 0], tr.qd[:, 1:], self.cost_settings)
        counted = tr.counted
        totals = {k: np.where(counted, v, 0.0).sum(axis=1) for k, v in terms.items()}
        totals["fall_penalty"] = self.fall_penalty_per_step * tr.steps_lost
        fitness = sum(totals.values())
        fitness = np.where(tr.diverged, self.penalty, fitness)
        for v in totals.values():
            v[tr.diverged] = 0.0
        return Evaluation(fitness=fitness, flagged=tr.failed, terms=totals, reasons=list(tr.reason))

    # ------------------------------------------------------------------ surrogate (SurGE, GD)

    def surrogate_batch_detailed(self, X: np.ndarray, detail: bool | None = None) -> tuple[SurrogatePass, Evaluation]:
        """One no-grad rollout of all P designs (the evaluate path) + one batched torch pass.

        Returns the pass (values (P,), grads (P, n), per-path and, with detail, per-term gradients)
        and the rollout's Evaluation (identical to ``evaluate_detailed(X)``)."""
        X = self.space.check_batch(X)
        tr = self.rollout(X)
        detail = self.surrogate_settings.detail if detail is None else bool(detail)
        return surrogate_pass(self, tr, X, detail=detail), self.evaluation_from(tr)

    def surrogate_detailed(self, x: np.ndarray) -> SurrogateResult:
        X = self.space.check_batch(np.asarray(x, dtype=float).reshape(1, -1))
        res, ev = self.surrogate_batch_detailed(X)
        return SurrogateResult(value=float(res.values[0]), grad=res.grads[0].copy(), evaluation=ev, info=res.row(0))

    def surrogate_batch(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        res, _ = self.surrogate_batch_detailed(X, detail=False)
        return res.values, res.grads

    def describe(self) -> dict:
        return {**super().describe(), "fixed": {C.PARAM_NAMES[i]: float(self.base_design[i])
                                               for i in range(4) if i not in self._idx},
                "gains": self.sim_settings.gains, "threads": self.simulator.threads,
                "surrogate": {"srb": self.surrogate_settings.srb, "contact": self.surrogate_settings.contact,
                              "mass": self.srb_params.mass, "pitch_inertia": self.srb_params.pitch_inertia}}


def _fixed_design(fixed) -> np.ndarray:
    """Physical (4,) design holding the inactive parameters' values."""
    if isinstance(fixed, str):
        if fixed not in FIXED_PRESETS:
            raise ConfigError(f"objective.fixed: expected one of {sorted(FIXED_PRESETS)} or a mapping, got {fixed!r}")
        values = FIXED_PRESETS[fixed]
    elif isinstance(fixed, Mapping):
        bad = [k for k in fixed if k not in C.PARAM_NAMES]
        if bad:
            raise ConfigError(f"objective.fixed: unknown parameter(s) {bad}; expected names from {list(C.PARAM_NAMES)}")
        values = {**FIXED_PRESETS["nominal"], **{k: validate.positive(f"objective.fixed.{k}", v) for k, v in fixed.items()}}
    else:
        raise ConfigError(f"objective.fixed: expected 'nominal', 'centre' or a mapping, got {fixed!r}")
    return np.array([values[p] for p in C.PARAM_NAMES], dtype=float)


def _tuples(d: dict) -> dict:
    """YAML lists -> tuples for the frozen settings dataclasses."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
