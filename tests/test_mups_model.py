"""The MJCF against the fact sheet (§1): masses, lengths, joint ranges, armature, rates, gantry."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from objectives.mups import constants as C
from objectives.mups.sim import SimSettings, load_model


@pytest.fixture(scope="module")
def model():
    return load_model(SimSettings())


def test_total_mass_and_no_gantry_mass(model):
    torso = model.body("Torso").id
    assert model.body_subtreemass[torso] == pytest.approx(C.TOTAL_MASS, abs=1e-4)
    assert model.body_subtreemass[0] == pytest.approx(C.TOTAL_MASS, abs=1e-4)  # nothing else moves
    masses = {b: model.body(b).mass[0] for b in ("Torso", "Front_Weight", "Back_Weight", "Thigh", "Shank", "Foot")}
    assert masses == pytest.approx({"Torso": 0.691606304, "Front_Weight": 0.252, "Back_Weight": 0.252,
                                    "Thigh": 0.680521374, "Shank": 0.061349377, "Foot": 0.012296155})


def test_link_lengths(model):
    assert np.allclose(model.body("Shank").pos, [0, 0, -0.22])
    assert np.linalg.norm(model.body("Foot").pos) == pytest.approx(0.22, abs=1e-5)
    tilt = np.arctan2(-model.body("Foot").pos[0], -model.body("Foot").pos[2])
    assert tilt == pytest.approx(C.FOOT_OFFSET_ANGLE, abs=1e-4)
    assert np.allclose(model.body("Front_Weight").pos, [0.30, 0, 0.08])
    assert np.allclose(model.body("Back_Weight").pos, [-0.30, 0, 0.08])


def test_joints_ranges_and_armature(model):
    hip, knee = model.joint("Hip"), model.joint("Knee")
    assert np.allclose(hip.range, [-0.60, 1.57]) and np.allclose(knee.range, [-2.6, -1.3])
    assert hip.armature[0] == knee.armature[0] == C.ARMATURE
    for name in ("root_x", "root_z", "root_pitch"):
        j = model.joint(name)
        assert j.armature[0] == 0 and j.damping[0] == 0 and not model.jnt_limited[j.id]
    assert model.jnt_bodyid[model.joint("root_pitch").id] == model.body("Torso").id


def test_rates_and_integrator(model):
    assert model.opt.timestep == C.PHYSICS_DT == 0.005
    assert C.DECIMATION == 4 and C.CONTROL_DT == pytest.approx(0.02)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_standing_height_at_default_pose(model):
    data = mujoco.MjData(model)
    data.qpos[:] = (0.0, 0.0, 0.0, *C.Q0)
    mujoco.mj_forward(model, data)
    foot_bottom = data.xpos[model.body("Foot").id][2] - C.FOOT_RADIUS
    assert -foot_bottom == pytest.approx(0.278, abs=1e-3)


def test_gain_choice_sets_the_pd_actuators():
    model = load_model(SimSettings(gains="original"))
    knee = model.actuator("knee_pd").id
    assert model.actuator_gainprm[knee, 0] == 35.0
    assert np.allclose(model.actuator_biasprm[knee, 1:3], [-35.0, -1.5])
    assert np.allclose(model.actuator_forcerange[knee], [-35, 35])
