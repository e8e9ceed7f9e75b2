"""The morphology parameters of problem ``mups_leg`` (docs/objectives.md "mups_leg"): four physical
parameters that change the MuJoCo model per design, after the spring's four (facts §4).

| name | what | hardware (facts §1.2, §1.3) | box (normalised) |
|---|---|---|---|
| ``l_shank`` | knee → foot-centre length, the Shank and Foot scaled along it | 0.22 m | [0.8, 1.2] |
| ``r_foot`` | foot (wheel) radius | 0.02 m | [0.75, 1.5] |
| ``m_weight`` | mass of each of the two torso weights | 0.252 kg | [0.5, 1.5] |
| ``x_weight`` | distance of each weight from the hip along the bar | 0.30 m | [0.7, 1.05] |

How a design edits ``mups_v2.xml`` (:func:`edit`, a ``mujoco.MjSpec`` of it, never its text), with
s = l_shank / 0.22 and ρ = r_foot / 0.02:
- Shank: the Foot body position, the shank box's half-length and position, its CoM × s; its mass × s and
  inertia (I_xx, I_yy) × s³, I_zz × s (a uniform tube of the same section);
- Foot: the cylinder's radius × ρ; its mass × ρ² and inertia × ρ⁴ (the same width, the same material);
- weights: mass m_weight and inertia × m_weight / 0.252 each (the same discs, another density) at
  (± x_weight, 0, 0.08).
The Torso, the Thigh (its length is the UPS parallelogram's long side l3, facts §3.2, so it stays
0.22 m and the spring formula stays the facts'), joints, actuators and sensors are the hardware's.

The Kino-SRB follows the design (facts §6, :func:`srb_mass_inertia`): total mass, pitch inertia about
the CoM at the default pose (the formula of :func:`srb.model_inertia_at_default_pose`, written in
torch over the bodies above so it is differentiable in the design; tests check it against MuJoCo's
numbers of each design's model) and the leg's L2 = l_shank.

Every design starts at the same height above its standing height as the hardware (facts §1.6: the
robot drops ≈ 2 cm at reset), :func:`start_offset`.
"""
from __future__ import annotations

import copy

import mujoco
import numpy as np

from objectives.mups import constants as C
from objectives.mups.sim import configure

NAMES = ("l_shank", "r_foot", "m_weight", "x_weight")
UNITS = ("m", "m", "kg", "m")
LABELS = ("$l_{shank}$", "$r_{foot}$", "$m_w$", "$x_w$")
NOMINAL = np.array([0.22, 0.02, 0.252, 0.30])
LOWER = np.array([0.8, 0.75, 0.5, 0.7])
UPPER = np.array([1.2, 1.5, 1.5, 1.05])
WEIGHT_Z = 0.08  # m, the weights' height on the bar (facts §1.1)

# hardware values of the edited bodies (mups_v2.xml, facts §1.2 / §1.3)
FOOT_POS = np.array([0.019174, 0.0, -0.21916])
SHANK_GEOM_POS, SHANK_GEOM_HALF = np.array([0.01, 0.0, -0.11]), 0.085


def _hardware():
    """Masses, CoMs and inertias of the edited bodies in the unedited XML (read once)."""
    m = mujoco.MjModel.from_xml_path(str(C.MODEL_XML))
    out = {}
    for name in ("Torso", "Front_Weight", "Back_Weight", "Thigh", "Shank", "Foot"):
        b = m.body(name)
        out[name] = (float(b.mass[0]), b.ipos.copy(), b.inertia.copy(), b.pos.copy())
    return out


_HW = _hardware()


def edit(spec: mujoco.MjSpec, morph) -> mujoco.MjSpec:
    """Set the four morphology parameters (physical, :data:`NAMES`) on a spec of mups_v2.xml (module doc)."""
    l_shank, r_foot, m_w, x_w = (float(v) for v in morph)
    s, rho = l_shank / NOMINAL[0], r_foot / NOMINAL[1]
    mS, cS, IS, _ = _HW["Shank"]
    shank = spec.body("Shank")
    shank.mass, shank.ipos = mS * s, (cS * s).tolist()
    shank.inertia = [IS[0] * s**3, IS[1] * s**3, IS[2] * s]
    g = spec.geom("shank")
    g.pos = (SHANK_GEOM_POS * s).tolist()
    g.size = [g.size[0], g.size[1], SHANK_GEOM_HALF * s]
    mF, cF, IF, _ = _HW["Foot"]
    foot = spec.body("Foot")
    foot.pos = (FOOT_POS * s).tolist()
    foot.mass, foot.inertia = mF * rho**2, (IF * rho**4).tolist()
    fg = spec.geom("foot")
    fg.size = [r_foot, fg.size[1], fg.size[2]]
    mW, _, IW, _ = _HW["Front_Weight"]
    for name, sign in (("Front_Weight", 1.0), ("Back_Weight", -1.0)):
        w = spec.body(name)
        w.mass, w.inertia, w.pos = m_w, (IW * m_w / mW).tolist(), [sign * x_w, 0.0, WEIGHT_Z]
    return spec


def shank_and_foot(morph) -> tuple[np.ndarray, np.ndarray]:
    """(P,) shank length l_shank (knee → foot centre, m) and foot radius r_foot (m) of the morphology columns
    (P, k) of physical designs (``design[:, ParameterSet.morphology]``, in :data:`NAMES`' order): a mups_leg
    design's, the hardware's (facts §1.2) for the spring-only designs of every other problem (k = 0)."""
    morph = np.atleast_2d(np.asarray(morph, dtype=float))
    if morph.shape[1] >= len(NAMES):
        return morph[:, NAMES.index("l_shank")].copy(), morph[:, NAMES.index("r_foot")].copy()
    return np.full(morph.shape[0], C.SHANK_FOOT_LENGTH), np.full(morph.shape[0], C.FOOT_RADIUS)


class LegModels:
    """Configured models (sim.configure) per morphology, from one spec of mups_v2.xml edited and
    compiled per design, cached by the design's values with their start-height offsets; every call
    returns distinct objects (the compiled loop finds a simulation's row by its model pointer)."""

    def __init__(self, settings, cache_size: int = 4096):
        self.settings, self.cache_size = settings, int(cache_size)
        self.spec = mujoco.MjSpec.from_file(str(C.MODEL_XML))
        for name in ("Shank", "Foot", "Front_Weight", "Back_Weight"):
            self.spec.body(name).explicitinertial = True
        self._cache: dict[tuple, tuple[mujoco.MjModel, float]] = {}
        self._data = None  # one MjData for the standing heights: every design's model has the XML's layout
        self.compiled = 0  # models compiled so far (a cache miss each)

    def _entry(self, morph) -> tuple[mujoco.MjModel, float]:
        """(the cached configured model, its start-height offset) of one morphology (physical (4,))."""
        key = tuple(float(v) for v in morph)
        entry = self._cache.get(key)
        if entry is None:
            if len(self._cache) >= self.cache_size:
                self._cache.clear()
            m = configure(edit(self.spec, key).compile(), self.settings)
            if self._data is None:
                self._data = mujoco.MjData(m)
            entry = self._cache[key] = (m, start_offset(m, self._data))
            self.compiled += 1
        return entry

    def model(self, morph) -> mujoco.MjModel:
        """The cached configured model of one morphology (physical (4,)); shared: copy before stepping."""
        return self._entry(morph)[0]

    def models(self, morph_rows) -> list[mujoco.MjModel]:
        """One distinct model per row of physical morphologies (P, 4)."""
        return [copy.copy(self.model(row)) for row in np.asarray(morph_rows, dtype=float).reshape(-1, 4)]

    def offsets(self, morph_rows) -> np.ndarray:
        """(P,) start-height offsets of physical morphologies (P, 4) (:func:`start_offset`)."""
        return np.array([self._entry(row)[1] for row in np.asarray(morph_rows, dtype=float).reshape(-1, 4)])

    def models_and_offsets(self, morph_rows) -> tuple[list[mujoco.MjModel], np.ndarray]:
        """:meth:`models` and their start-height offsets (:func:`start_offset`, cached with the models),
        from one cache lookup per row."""
        entries = [self._entry(row) for row in np.asarray(morph_rows, dtype=float).reshape(-1, 4)]
        return [copy.copy(m) for m, _ in entries], np.array([offset for _, offset in entries])


def standing_height(model: mujoco.MjModel, data: mujoco.MjData | None = None) -> float:
    """Hip height at which the foot touches flat ground at the default pose (facts §1.6); ``data``: an
    MjData of the model's layout to reuse (its kinematics are overwritten)."""
    data = mujoco.MjData(model) if data is None else data
    data.qpos[:] = (*C.BASE0, *C.Q0)
    mujoco.mj_kinematics(model, data)
    return float(data.xpos[model.body("Torso").id][2] - data.xpos[model.body("Foot").id][2]
                 + model.geom("foot").size[0])


_HW_STANDING = None


def _hardware_standing() -> float:
    """The hardware model's standing height (computed once)."""
    global _HW_STANDING
    if _HW_STANDING is None:
        _HW_STANDING = standing_height(mujoco.MjModel.from_xml_path(str(C.MODEL_XML)))
    return _HW_STANDING


def start_offset(model: mujoco.MjModel, data: mujoco.MjData | None = None) -> float:
    """Initial hip-height offset of a design's model: its standing height minus the hardware's, so every
    design drops as far as the hardware does at reset (``data``: as :func:`standing_height`)."""
    return standing_height(model, data) - _hardware_standing()


def _rot(q, x, z):
    """R_y(q)(x, z) = (x cos q + z sin q, −x sin q + z cos q) (facts §1.1), torch or numpy."""
    import torch

    c, s = torch.cos(torch.as_tensor(q, dtype=torch.float64)), torch.sin(torch.as_tensor(q, dtype=torch.float64))
    return x * c + z * s, -x * s + z * c


def srb_mass_inertia(morph):
    """(total mass, pitch inertia about the CoM at the default pose) of physical morphologies (..., 4),
    torch, differentiable: :func:`srb.model_inertia_at_default_pose`'s sum over the bodies, with the
    bodies edited as :func:`edit` edits them (pitch 0, hip 0.9, knee −1.8)."""
    import torch

    l_shank, r_foot, m_w, x_w = (morph[..., i] for i in range(4))
    s, rho = l_shank / float(NOMINAL[0]), r_foot / float(NOMINAL[1])
    q1, q12 = float(C.Q0[0]), float(C.Q0[0] + C.Q0[1])
    bodies = []  # (mass, x, z, I_yy)
    mT, cT, IT, _ = _HW["Torso"]
    one = s * 0.0 + 1.0
    bodies.append((mT * one, float(cT[0]) * one, float(cT[2]) * one, float(IT[1]) * one))
    mW, _, IW, _ = _HW["Front_Weight"]
    for sign in (1.0, -1.0):
        bodies.append((m_w, sign * x_w, WEIGHT_Z * one, float(IW[1]) / mW * m_w))
    mTh, cTh, ITh, _ = _HW["Thigh"]
    x, z = _rot(q1, float(cTh[0]), float(cTh[2]))
    bodies.append((mTh * one, x * one, z * one, float(ITh[1]) * one))
    kx, kz = _rot(q1, 0.0, -float(C.THIGH_LENGTH))
    mS, cS, IS, _ = _HW["Shank"]
    x, z = _rot(q12, float(cS[0]) * s, float(cS[2]) * s)
    bodies.append((mS * s, kx + x, kz + z, float(IS[1]) * s**3))
    mF, cF, IF, _ = _HW["Foot"]
    fx, fz = _rot(q12, float(FOOT_POS[0]) * s, float(FOOT_POS[2]) * s)
    x, z = _rot(q12, float(cF[0]), float(cF[2]))
    bodies.append((mF * rho**2, kx + fx + x, kz + fz + z, float(IF[1]) * rho**4))
    mass = sum(b[0] for b in bodies)
    cx = sum(b[0] * b[1] for b in bodies) / mass
    cz = sum(b[0] * b[2] for b in bodies) / mass
    inertia = sum(b[3] + b[0] * ((b[1] - cx) ** 2 + (b[2] - cz) ** 2) for b in bodies)
    return torch.as_tensor(mass), torch.as_tensor(inertia)
