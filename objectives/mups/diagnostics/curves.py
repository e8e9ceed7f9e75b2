"""Documented public curves of the MUPS objective, for tools outside the simulator (the analysis'
spring figure, paper Fig. 1c).

The analysis must not reach into the simulator's formulas; it asks here. Every number comes from
its one home: the spring formula from :mod:`objectives.mups.formulas.spring` (facts §3), the design
parameters and nominal values from :mod:`objectives.mups.constants` (facts §4), the knee range
from the MJCF's ``Knee`` joint (facts §1; read through MuJoCo itself).
"""
from __future__ import annotations

from functools import lru_cache
from typing import Mapping

import numpy as np

from objectives.mups import constants as C
from objectives.mups.formulas.spring import spring_torque

PARAM_NAMES: tuple[str, ...] = C.PARAM_NAMES  # (k_s, l_0, l_r, l_c), the spring's design vector


def nominal_design() -> dict[str, float]:
    """{param: nominal physical value} (facts §4: 4115 N/m, 0.138, 0.10, 0.02 m)."""
    return {p: float(v) for p, v in zip(PARAM_NAMES, C.DESIGN_NOMINAL)}


def full_design(values: Mapping[str, float]) -> np.ndarray:
    """(4,) physical design (k_s, l_0, l_r, l_c) from ``{param: value}``, nominal where missing.

    Raises ValueError for a name that is not a spring parameter."""
    unknown = set(values) - set(PARAM_NAMES)
    if unknown:
        raise ValueError(f"not spring design parameters: {sorted(unknown)}; allowed: {', '.join(PARAM_NAMES)}")
    nominal = nominal_design()
    return np.array([float(values.get(p, nominal[p])) for p in PARAM_NAMES])


@lru_cache(maxsize=1)
def knee_range() -> tuple[float, float]:
    """(lower, upper) knee angle in rad, the MJCF's joint range ([-2.6, -1.3])."""
    import mujoco

    lo, hi = mujoco.MjModel.from_xml_path(str(C.MODEL_XML)).joint("Knee").range
    return float(lo), float(hi)


def spring_torque_curve(design, q=None, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """UPS knee torque τ_s(q; d) in N·m of one physical design (4,) = (k_s, l_0, l_r, l_c).

    ``q``: knee angles in rad (default: ``n`` points over :func:`knee_range`). Returns (q, τ_s),
    the very torque the simulator applies (:func:`objectives.mups.formulas.spring.spring_torque`)."""
    design = np.asarray(design, dtype=float)
    if design.shape != (len(PARAM_NAMES),):
        raise ValueError(f"design: expected {len(PARAM_NAMES)} physical values {PARAM_NAMES}, got shape {design.shape}")
    q = np.linspace(*knee_range(), n) if q is None else np.asarray(q, dtype=float)
    return q, np.asarray(spring_torque(q, np.broadcast_to(design, q.shape + design.shape)), dtype=float)
