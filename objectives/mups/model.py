"""`MupsModel`: everything the MUPS evaluation and its surrogate share, in one frozen object.

The objective (:mod:`objective`) builds one from its config; the simulator path (``evaluate``) and
the surrogate pass (:func:`surrogate.surrogate_pass`) both read it, so neither reaches into the
other's state. It holds the simulator settings (model, gains, spring), the cost settings (facts §5),
the policy (:mod:`policy_api`), the SRB constants and surrogate options (facts §6), the design
mapping (normalised active parameters → physical design with the fixed ones filled in, facts §4)
the failure penalties and the start offsets of the start-averaged objective (:mod:`starts`), with
the two formulas they define:

- :meth:`physical`: d = x ⊙ nominal in the active slots, the fixed values elsewhere (numpy or torch);
- :meth:`penalised`: the fitness of a rollout from its per-term totals: their sum plus
  ``fall_penalty_per_step`` for every control step a fallen candidate did not take, or the fixed
  ``diverged_penalty`` for a diverged one (the objective's rule; the surrogate's value is the same).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from objectives.mups.formulas.cost import CostSettings, pd_torque
from objectives.mups.formulas.srb_step import SrbParams
from objectives.mups.policy_api import Policy
from objectives.mups.sim import SimSettings
from objectives.mups.trajectory import Trajectory


@dataclass(frozen=True, eq=False)
class MupsModel:
    sim: SimSettings
    cost: CostSettings
    policy: Policy
    srb: SrbParams
    surrogate: object  # surrogate.SurrogateSettings
    base_design: np.ndarray  # (ndesign,) physical, holds the fixed parameters (4: the spring's, facts §4; 8: mups_leg)
    active: tuple[int, ...]  # slots of the active parameters in the design vector
    nominal: np.ndarray  # (n,) nominal values of the active parameters (physical = x · nominal)
    n_steps: int
    fall_penalty_per_step: float
    diverged_penalty: float
    starts: tuple[float, ...] = (0.0,)  # initial hip-height offsets of the start-averaged objective (starts.py)
    morphology: object = None  # parameters.ParameterSet.srb_for: the SRB of each design (mups_leg), None: srb for all

    def srb_for(self, design):
        """The Kino-SRB constants of physical designs (torch (..., ndesign)): ``srb`` itself unless the
        design changes the model (mups_leg: mass, pitch inertia and L2 per design, leg.py)."""
        return self.srb if self.morphology is None else self.morphology(self.srb, design, self.surrogate.srb)

    def physical(self, X):
        """Normalised active parameters (P, n) -> physical designs (P, ndesign); numpy in, numpy out, a
        torch tensor gives a tensor differentiable in X."""
        if isinstance(X, np.ndarray):
            d = np.repeat(self.base_design[None], X.shape[0], axis=0)
            d[:, list(self.active)] = X * self.nominal
            return d
        import torch

        slot = {i: j for j, i in enumerate(self.active)}
        base = torch.as_tensor(self.base_design, dtype=X.dtype)
        cols = [X[:, slot[i]] * float(self.nominal[slot[i]]) if i in slot else base[i].expand(X.shape[0])
                for i in range(base.shape[0])]
        return torch.stack(cols, dim=-1)

    def heat_torque(self, tr: Trajectory) -> np.ndarray:
        """(P, N, 2) torque of the heat term as ``cost.torque`` chooses (numpy, from the records)."""
        if self.cost.torque == "sim_motor":
            return tr.tau_motor_sim
        return pd_torque(tr.q[:, :-1], tr.qd[:, :-1], tr.action, self.cost.kp, self.cost.kd)

    def fall_penalty(self, tr: Trajectory) -> np.ndarray:
        """(P,) the constant cost of the steps a fallen candidate did not take."""
        return self.fall_penalty_per_step * tr.steps_lost

    def penalised(self, step_total, fall_penalty, diverged):
        """Fitness (P,) from the summed per-step costs (P,), the fall penalty (P,) and the diverged
        flags (P,); numpy or torch (the surrogate's value is the same expression)."""
        total = step_total + fall_penalty
        if isinstance(total, np.ndarray):
            return np.where(diverged, self.diverged_penalty, total)
        import torch

        return torch.where(torch.as_tensor(diverged), torch.tensor(float(self.diverged_penalty), dtype=total.dtype),
                           total)
