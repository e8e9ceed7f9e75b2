"""The design vector's parameter sets (``objective.parameters``): ``spring`` — the UPS's four (facts §4),
the design of mups and mups_slice — and ``leg`` — those four and the four morphology parameters of
:mod:`leg` (mups_leg). A physical design is (P, ndesign), the spring's four always first (the
simulator's knee command and the spring formula read those columns). Its column groups are the named
slices :attr:`ParameterSet.spring` and :attr:`ParameterSet.morphology`: code that reads a group uses
them, never a column number.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from objectives.mups import constants as C
from objectives.mups import leg
from objectives.space import ConfigError


@dataclass(frozen=True, eq=False)
class ParameterSet:
    key: str
    names: tuple[str, ...]
    nominal: np.ndarray  # physical value of normalised 1
    lower: np.ndarray  # normalised box
    upper: np.ndarray
    units: tuple[str, ...]
    labels: tuple[str, ...]
    srb_for: Callable | None = None  # (SrbParams, physical designs (..., ndesign) torch, surrogate.srb) -> their SrbParams
    # the design vector's column groups, the same in every set (a spring-only design has no morphology columns)
    spring: ClassVar[slice] = slice(0, len(C.PARAM_NAMES))  # k_s, l_0, l_r, l_c (facts §4)
    morphology: ClassVar[slice] = slice(len(C.PARAM_NAMES), None)  # mups_leg's four (leg.NAMES), after the spring's

    def presets(self) -> dict[str, dict[str, float]]:
        """``objective.fixed`` presets, physical: nominal (the original code and the hardware) and centre
        (of the box: the paper's slice figure)."""
        centre = 0.5 * (self.lower * self.nominal + self.upper * self.nominal)  # the physical box's centre, as before
        return {"nominal": dict(zip(self.names, map(float, self.nominal))),
                "centre": dict(zip(self.names, map(float, centre)))}


def _leg_srb(srb, design, choice: str):
    """The Kino-SRB of leg designs (facts §6 with leg.py's bodies): mass and pitch inertia of each design
    (``surrogate.srb: model``; the original's constants stay with ``original``) and L2 = l_shank."""
    morph = design[..., ParameterSet.morphology]
    fields = {"shank_length": morph[..., 0]}
    if choice == "model":
        fields["mass"], fields["pitch_inertia"] = leg.srb_mass_inertia(morph)
    return dataclasses.replace(srb, **fields)


def _sets() -> dict[str, ParameterSet]:
    spring = ParameterSet("spring", C.PARAM_NAMES, C.DESIGN_NOMINAL, C.BOUNDS_LOWER, C.BOUNDS_UPPER, C.PARAM_UNITS,
                          C.PARAM_LABELS)
    leg_set = ParameterSet("leg", C.PARAM_NAMES + leg.NAMES, np.concatenate([C.DESIGN_NOMINAL, leg.NOMINAL]),
                           np.concatenate([C.BOUNDS_LOWER, leg.LOWER]), np.concatenate([C.BOUNDS_UPPER, leg.UPPER]),
                           C.PARAM_UNITS + leg.UNITS, C.PARAM_LABELS + leg.LABELS, _leg_srb)
    return {"spring": spring, "leg": leg_set}


_SETS: dict[str, ParameterSet] = {}


def parameter_set(key: str) -> ParameterSet:
    """The parameter set ``objective.parameters`` names; one ConfigError line for another value."""
    if not _SETS:
        _SETS.update(_sets())
    if key not in _SETS:
        raise ConfigError(f"objective.parameters: expected one of {sorted(_SETS)}, got {key!r}")
    return _SETS[key]


def nominal_of(ndesign: int) -> np.ndarray:
    """Nominal values of the first ``ndesign`` design columns (4: the spring's; 8: the leg's)."""
    if ndesign == len(C.PARAM_NAMES):
        return C.DESIGN_NOMINAL
    return parameter_set("leg").nominal[:ndesign]
