"""The visual model of MUPS v2: the objective's MJCF (``mups_v2.xml``) plus visual-only additions,
for rendering a recorded rollout (``mups_tools.render``). It lives beside the MJCF because it
knows the model's geoms, bodies and qpos layout; the harness only calls it.

Made with MuJoCo's own MjSpec (no XML string editing): a checker floor, a sky, colours per link,
thin capsule "bones" and joint markers (the URDF collision boxes leave gaps at the joints), a key
light, and optionally a faint line at the task's target hip height. Every addition is in geom
group 2, with no contact and no mass (every body has an explicit ``<inertial>``), so the bodies,
joints, masses and qpos layout are those of the physics model; the objective's own model is never
touched (a fresh spec is compiled here).
"""
from __future__ import annotations

import numpy as np

from objectives.mups import constants as C

# The Trajectory's base (x, z, pitch) and joint angles (hip, knee) are the model's qpos in this order.
QPOS_JOINTS = ("root_x", "root_z", "root_pitch", "Hip", "Knee")
VISUAL_GROUP = 2  # geom group of every visual-only addition (enable it in MjvOption.geomgroup)


def state_qpos(base, q) -> np.ndarray:
    """(5,) qpos of one recorded state: base (x, z, pitch) followed by the joints (hip, knee)."""
    return np.concatenate([np.asarray(base, dtype=float), np.asarray(q, dtype=float)])


def visual_model(width: int = 640, height: int = 480, target_height: float | None = None):
    """Compiled ``mujoco.MjModel`` for offscreen rendering at (at least) width × height pixels.

    ``target_height``: z in m of a faint horizontal target line (None: no line). Raises
    RuntimeError if the MJCF's qpos layout is not :data:`QPOS_JOINTS`."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(C.MODEL_XML))
    floor = spec.geom("floor")
    if floor is not None and not floor.material:
        spec.add_texture(name="floor_checker", type=mujoco.mjtTexture.mjTEXTURE_2D,
                         builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=256, height=256,
                         rgb1=[0.62, 0.66, 0.70], rgb2=[0.48, 0.52, 0.57],
                         mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=[0.75, 0.78, 0.8])
        mat = spec.add_material(name="floor_checker", texrepeat=[10, 10], texuniform=True, reflectance=0.0)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_checker"
        floor.material = "floor_checker"
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     width=64, height=64, rgb1=[0.75, 0.82, 0.9], rgb2=[0.97, 0.98, 1.0])
    for geom, rgba in (("torso", (0.85, 0.45, 0.15, 1)), ("front_weight", (0.35, 0.35, 0.4, 1)),
                       ("back_weight", (0.35, 0.35, 0.4, 1)), ("thigh", (0.2, 0.45, 0.8, 1)),
                       ("shank", (0.2, 0.65, 0.45, 1)), ("foot", (0.15, 0.15, 0.15, 1))):
        g = spec.geom(geom)
        if g is not None:
            g.rgba = rgba
    # thin visual-only links show the chain torso - hip - knee - foot
    bone = dict(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.005, 0, 0], rgba=[0.15, 0.15, 0.18, 1], contype=0,
                conaffinity=0, group=VISUAL_GROUP, mass=0)
    links = {"Torso": [(0, 0, 0), (0, 0, 0.0525)], "Thigh": [(0, 0, 0), (0, 0, -C.THIGH_LENGTH)],
             "Shank": [(0, 0, 0), tuple(_child_pos(spec, "Shank", "Foot"))]}
    for body, (a, b) in links.items():
        spec.body(body).add_geom(name=f"link_{body.lower()}", fromto=[*a, *b], **bone)
    for body in ("Thigh", "Shank"):  # joint markers at the hip and the knee
        spec.body(body).add_geom(name=f"joint_{body.lower()}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.011, 0, 0],
                                 rgba=[0.9, 0.9, 0.9, 1], contype=0, conaffinity=0, group=VISUAL_GROUP, mass=0)
    spec.worldbody.add_light(name="key", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, -1.0, 3.0],
                             dir=[0.0, 0.3, -1.0], diffuse=[0.6, 0.6, 0.6], specular=[0.1, 0.1, 0.1], castshadow=True)
    if target_height is not None:
        spec.worldbody.add_geom(name="target_height", type=mujoco.mjtGeom.mjGEOM_BOX, size=[3.0, 0.0015, 0.0015],
                                pos=[0, 0.05, float(target_height)], rgba=[0.1, 0.65, 0.1, 0.8], contype=0,
                                conaffinity=0, group=VISUAL_GROUP, mass=0)
    vis = spec.visual
    vis.global_.offwidth = max(int(width), 640)
    vis.global_.offheight = max(int(height), 480)
    vis.quality.shadowsize = 2048
    model = spec.compile()
    adr = [int(model.jnt_qposadr[model.joint(j).id]) for j in QPOS_JOINTS]
    if adr != list(range(5)) or model.nq != 5:
        raise RuntimeError(f"mups_v2.xml: expected qpos ordered {QPOS_JOINTS}, got addresses {adr} (nq {model.nq})")
    return model


def _child_pos(spec, parent: str, child: str) -> np.ndarray:
    """Position of a child body in its parent's frame, as the MJCF gives it."""
    body = spec.body(child)
    if body is None or body.parent.name != parent:
        raise RuntimeError(f"mups_v2.xml: expected body {child!r} inside {parent!r}")
    return np.asarray(body.pos, dtype=float)
