"""A payload on the torso of MUPS v2 (problem ``mups_payload``, docs/objectives.md "mups_payload").

The payload is a rigid box welded to the Torso (facts §1.1: the torso bar is the body every other
body hangs from), added to a spec of ``mups_v2.xml`` by :func:`add_payload` (``mujoco.MjSpec``, never
an XML string edit) as a body ``Payload`` at (x, 0, z) of the Torso frame with an explicit inertial:
mass m and the inertia of a uniform box of :data:`BOX_HALF` half-extents. Its visual geom does not
collide (contype/conaffinity 0): the torso bar it sits on stays the termination body of facts §1.4.

What the policy observes (facts §9.2: the privileged vector's "added torso mass and CoM offset
(x, 0, z)" entries, always 0 in the original): :func:`privileged_entries` gives (Δm, Δc_x, Δc_z) with
Δm = m and Δc the shift of the Torso body's own CoM that the payload causes,
Δc = m (p − c_T) / (M_T + m), M_T and c_T the Torso's mass and CoM (facts §1.2): exactly the
original's mass/CoM randomisation of the base link, which a payload of m at p is physically.

Settings (``objective.payload`` of one problem; a recipe's ``payload`` for training): ``mass`` (kg),
``x`` and ``z`` (m, Torso frame); in a training range each may be ``[low, high]`` (drawn uniformly per
env, :class:`PayloadRange`). Allowed: 0 ≤ m ≤ :data:`MASS_MAX` (the robot's own mass), |x| ≤ the bar's
half-length 0.325 m, z in [:data:`Z_MIN`, :data:`Z_MAX`] (on top of the bar, facts §1.3).
"""
from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np

from objectives.mups import constants as C
from objectives.mups.sim import configure
from objectives.space import ConfigError

BOX_HALF = (0.03, 0.02, 0.0075)  # m, half-extents of the payload box (a 6 × 4 × 1.5 cm plate)
MASS_MAX = 2.0  # kg, about the robot's own 1.95 kg (facts §1.2)
X_MAX = 0.325  # m, half-length of the torso bar (facts §1.3)
Z_MIN = 0.075  # m, the bar's top face (0.060 + 0.0075) plus the plate's half-thickness
Z_MAX = 0.20  # m
FIELDS = ("mass", "x", "z")
LIMITS = {"mass": (0.0, MASS_MAX), "x": (-X_MAX, X_MAX), "z": (Z_MIN, Z_MAX)}


def _value(where: str, key: str, v) -> float:
    lo, hi = LIMITS[key]
    try:
        f = float(v)
    except (TypeError, ValueError):
        f = float("nan")
    if isinstance(v, bool) or not (lo <= f <= hi):
        raise ConfigError(f"{where}.{key}: expected a number in [{lo:g}, {hi:g}], got {v!r}")
    return f


def _mapping(where: str, cfg) -> Mapping:
    if not isinstance(cfg, Mapping) or set(cfg) - set(FIELDS) or not set(FIELDS) <= set(cfg):
        raise ConfigError(f"{where}: expected a mapping with the keys {list(FIELDS)}, got {cfg!r}")
    return cfg


@dataclass(frozen=True)
class Payload:
    """One payload: mass (kg) at (x, 0, z) of the Torso frame (m)."""

    mass: float
    x: float
    z: float

    @classmethod
    def from_config(cls, cfg, where: str = "objective.payload") -> "Payload | None":
        """``objective.payload``: None (no payload: the XML's own model) or {mass, x, z}."""
        if cfg is None:
            return None
        cfg = _mapping(where, cfg)
        return cls(*(_value(where, k, cfg[k]) for k in FIELDS))

    def as_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in FIELDS}


@dataclass(frozen=True)
class PayloadRange:
    """A training range: each field a (low, high) interval (equal ends: fixed), drawn uniformly."""

    low: tuple[float, float, float]
    high: tuple[float, float, float]

    @classmethod
    def from_config(cls, cfg, where: str = "payload") -> "PayloadRange | None":
        if cfg is None:
            return None
        cfg = _mapping(where, cfg)
        low, high = [], []
        for k in FIELDS:
            v = cfg[k]
            pair = list(v) if isinstance(v, (list, tuple)) or (hasattr(v, "__len__") and not isinstance(v, str)) else [v, v]
            if len(pair) != 2:
                raise ConfigError(f"{where}.{k}: expected a number or [low, high], got {v!r}")
            lo, hi = (_value(where, k, p) for p in pair)
            if lo > hi:
                raise ConfigError(f"{where}.{k}: expected low <= high, got {v!r}")
            low.append(lo)
            high.append(hi)
        return cls(tuple(low), tuple(high))

    def draw(self, rng: np.random.Generator, n: int) -> list[Payload]:
        values = rng.uniform(self.low, self.high, (n, 3))
        return [Payload(*map(float, row)) for row in values]

    def centre(self) -> Payload:
        return Payload(*(0.5 * (a + b) for a, b in zip(self.low, self.high)))


def box_inertia(mass: float) -> list[float]:
    """Principal inertia (kg·m²) of the uniform payload box: m/3 (b² + c²) etc. for half-extents a, b, c."""
    a, b, c = BOX_HALF
    return [mass / 3 * (b * b + c * c), mass / 3 * (a * a + c * c), mass / 3 * (a * a + b * b)]


def add_payload(spec: mujoco.MjSpec, payload: Payload) -> mujoco.MjSpec:
    """Add the payload body to a spec of mups_v2.xml (in place; returns it)."""
    body = spec.body("Torso").add_body(name="Payload", pos=[payload.x, 0.0, payload.z])
    body.explicitinertial = True
    body.mass = payload.mass
    body.ipos = [0.0, 0.0, 0.0]
    body.inertia = box_inertia(payload.mass)
    body.add_geom(name="payload", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(BOX_HALF), contype=0, conaffinity=0,
                  group=1, mass=0.0, rgba=[0.85, 0.55, 0.1, 1.0])
    return spec


@functools.lru_cache(maxsize=1)
def torso_inertial() -> tuple[float, np.ndarray]:
    """(mass, CoM (x, z)) of the Torso body alone, from mups_v2.xml (facts §1.2)."""
    m = mujoco.MjModel.from_xml_path(str(C.MODEL_XML))
    t = m.body("Torso")
    return float(t.mass[0]), np.array([t.ipos[0], t.ipos[2]])


def privileged_entries(payload: Payload | None) -> np.ndarray:
    """(Δm, Δc_x, Δc_z) of the privileged vector (module doc); zeros without a payload."""
    if payload is None or payload.mass == 0.0:
        return np.zeros(3)
    M, c = torso_inertial()
    shift = payload.mass * (np.array([payload.x, payload.z]) - c) / (M + payload.mass)
    return np.array([payload.mass, shift[0], shift[1]])


def payload_model(settings, payload: Payload) -> mujoco.MjModel:
    """The configured model (sim.configure) of mups_v2.xml with the payload added."""
    return payload_models(settings, [payload])[0]


def payload_models(settings, payloads: list[Payload]) -> list[mujoco.MjModel]:
    """One configured model per payload: one spec, its payload body edited and compiled for each
    (every model a separate object: the compiled loop finds a simulation's row by its model pointer)."""
    spec = add_payload(mujoco.MjSpec.from_file(str(C.MODEL_XML)), payloads[0] if payloads else Payload(0.0, 0.0, Z_MIN))
    body = spec.body("Payload")
    models = []
    for p in payloads:
        body.pos = [p.x, 0.0, p.z]
        body.mass = p.mass
        body.inertia = box_inertia(p.mass)
        models.append(configure(spec.compile(), settings))
    return models
