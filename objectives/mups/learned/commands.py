"""The velocity commands of the training environment (facts §9.5, "Commands"; docs/policies.md).

Two modes (``commands.mode`` of ``python -m mups_tools.train_policy``):
- ``zero``: every command 0 (the original's co-design task; the shipped policy's training). It draws
  no random numbers, so a run in this mode is the run before commands existed, bit for bit;
- ``paper``: the original's training distribution: v_x ~ U[v_min, v_max] (−0.5, 0.5 m/s), resampled
  every ``resample_s`` (10 s) and at resets; |v_x| < ``deadband`` (0.2 m/s) is set to 0; with
  probability ``zero_probability`` (0.2) the command is zeroed entirely; v_y = ω_yaw = 0.

A policy trained this way is evaluated at the objective's commanded speed ``cost.v_des``, which must
be one it was trained on (:meth:`CommandSettings.check_speed`): 0, or |v| in [deadband, ...] inside
[v_min, v_max]. A checkpoint records its settings in its meta config (``commands``); one without
them (the shipped policy.pt) was trained at 0 only.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from objectives import validate
from objectives.mups import constants as C
from objectives.space import ConfigError

MODES = ("zero", "paper")


@dataclass(frozen=True)
class CommandSettings:
    mode: str = "zero"  # one of MODES
    v_min: float = -0.5  # m/s
    v_max: float = 0.5  # m/s
    deadband: float = 0.2  # m/s, |v_x| below it is set to 0
    zero_probability: float = 0.2  # share of commands zeroed entirely
    resample_s: float = 10.0  # s between resamples (and at every reset)

    def __post_init__(self):
        if self.mode not in MODES:
            raise ConfigError(f"commands.mode: expected one of {list(MODES)}, got {self.mode!r}")
        validate.fields(self, "commands", ("v_min", "v_max"), ("deadband",), ("resample_s",))
        if not self.v_min <= self.v_max:
            raise ConfigError(f"commands.v_min: must be <= commands.v_max, got {self.v_min} > {self.v_max}")
        if not 0.0 <= validate.finite("commands.zero_probability", self.zero_probability) <= 1.0:
            raise ConfigError(f"commands.zero_probability: expected a value in [0, 1], got {self.zero_probability!r}")

    @classmethod
    def from_meta(cls, meta: Mapping) -> "CommandSettings":
        """The settings a checkpoint was trained with (its meta config's ``commands``; none: zero)."""
        return cls(**dict((meta.get("config") or {}).get("commands") or {}))

    @property
    def resample_steps(self) -> int:
        """Control steps between resamples."""
        return max(1, int(round(self.resample_s / C.CONTROL_DT)))

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Commands (n, 3) = (v_x, v_y, ω_yaw) drawn from the mode's distribution (zero: no draw)."""
        out = np.zeros((n, 3))
        if self.mode == "zero" or n == 0:
            return out
        vx = rng.uniform(self.v_min, self.v_max, n)
        vx[np.abs(vx) < self.deadband] = 0.0
        vx[rng.random(n) < self.zero_probability] = 0.0
        out[:, 0] = vx
        return out

    def trained(self) -> str:
        """The commanded speeds this mode trains, as text: 0 (drawn in the deadband or zeroed; covers()
        admits it always, the co-design task) and the two bands outside the deadband."""
        if self.mode == "zero":
            return "{0} m/s"
        bands = [(self.v_min, min(self.v_max, -self.deadband)), (max(self.v_min, self.deadband), self.v_max)]
        return " ∪ ".join(["{0}"] + [f"[{lo:g}, {hi:g}]" for lo, hi in bands if lo <= hi]) + " m/s"

    def covers(self, v: float) -> bool:
        """Whether the commanded speed v was trained (0; or |v| ≥ deadband inside [v_min, v_max])."""
        if v == 0.0:
            return True
        return self.mode != "zero" and self.v_min <= v <= self.v_max and abs(v) >= self.deadband

    def check_speed(self, v: float, source: str = "") -> float:
        """v itself, or ConfigError naming ``objective.cost.v_des`` and the trained range."""
        if not self.covers(v):
            raise ConfigError(f"objective.cost.v_des: {v:g} m/s is outside the commands the policy {source!r} was "
                              f"trained on ({self.trained()}); choose v_des there, or train a policy with "
                              f"`python -m mups_tools.train_policy recipe=forward`")
        return v
