"""The render tool end to end (offscreen MuJoCo: EGL, or OSMesa as its fallback)."""
from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest
from conftest import run_cli

SMALL = ["width=96", "height=72", "fps=25"]


def render_cli(args, tmp_path, name="r", env=None):
    out = tmp_path / name
    res = run_cli([*args, f"hydra.run.dir={out}"], cwd=tmp_path, module="mups_tools.render", env=env)
    return res, out


def require_ok(res):
    """Fail (never skip) with the tool's own line when no OpenGL backend could render."""
    if res.returncode == 3:
        line = next((l for l in res.stderr.splitlines() if l.startswith("surge-bench: render error:")), res.stderr[-2000:])
        pytest.fail(f"offscreen rendering is unavailable on this machine (EGL and OSMesa both failed): {line}")
    assert res.returncode == 0, res.stderr[-4000:]


def test_render_writes_a_moving_gif_a_timeseries_and_a_summary(tmp_path):
    res, out = render_cli(["objective=mups", "steps=10", "max_frames=4", *SMALL], tmp_path)
    require_ok(res)
    frames = iio.imread(out / "rollout.gif", index=None)
    assert frames.shape[0] == 4 and frames.shape[1:3] == (72, 96)
    assert frames[0].std() > 5  # floor, sky and robot, not a blank buffer
    assert np.abs(frames[-1].astype(int) - frames[0].astype(int)).max() > 50  # the robot moved
    png = iio.imread(out / "timeseries.png")
    assert png.ndim == 3 and png.shape[0] > 500 and png[..., :3].std() > 5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kind"] == "render" and summary["status"] == "complete" and summary["objective"] == "mups"
    assert summary["design"] == {"k_s": 8000.0, "l_0": 0.11, "l_r": 0.13, "l_c": 0.02}  # design=null: the x0
    assert summary["steps"] == 10 and summary["frames"] == 4 and not summary["flagged"]
    assert np.isfinite(summary["fitness"]) and summary["gl"] in ("egl", "osmesa")
    assert summary["files"]["gif"] == str(out / "rollout.gif")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]  # nothing written into the cwd


def test_a_fall_ends_the_gif_and_is_reported(tmp_path):
    # with the reference controller a pitch limit below the start design's peak pitch (0.14 rad) makes it
    # fall at step 36
    res, out = render_cli(["objective=mups", "objective/policy=reference", "steps=50", "objective.sim.pitch_limit=0.1",
                           *SMALL], tmp_path)
    require_ok(res)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fell"] and summary["fail_step"] == 36 and "pitch" in summary["reason"]
    assert summary["frames"] == 20  # states 0, 2, ..., 36 and 37 (the landing state after the fall)
    assert iio.imread(out / "rollout.gif", index=None).shape[0] == 20
    assert (out / "timeseries.png").stat().st_size > 10_000


def test_wrong_length_design_is_a_one_line_config_error(tmp_path):
    res, out = render_cli(["objective=mups", "design=[8000,0.11]", *SMALL], tmp_path)
    assert res.returncode == 2
    lines = [l for l in res.stderr.splitlines() if l.startswith("surge-bench: config error:")]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("surge-bench: config error: design: expected a list of 4 physical values")
    assert "['k_s', 'l_0', 'l_r', 'l_c']" in lines[0] and "got 2 value(s)" in lines[0]
    assert not (out / "rollout.gif").exists()


def test_mups_slice_design_in_its_own_order(tmp_path):
    res, out = render_cli(["objective=mups_slice", "design=[5000,0.13]", "steps=4", "max_frames=2", *SMALL],
                          tmp_path)
    require_ok(res)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["design"] == {"k_s": 5000.0, "l_0": 0.13}
    assert summary["full_design"] == {"k_s": 5000.0, "l_0": 0.13, "l_r": 0.10, "l_c": 0.02}


def test_egl_failure_falls_back_to_osmesa_or_names_both_backends(tmp_path):
    # an EGL device id that does not exist makes EGL fail; the tool retries once with OSMesa
    env = {"MUJOCO_GL": "egl", "MUJOCO_EGL_DEVICE_ID": "999"}
    res, out = render_cli(["objective=mups", "steps=4", "max_frames=2", *SMALL], tmp_path, env=env)
    assert "retrying with OSMesa" in res.stderr
    if res.returncode == 0:  # libosmesa6 is installed
        assert json.loads((out / "summary.json").read_text())["gl"] == "osmesa"
        assert iio.imread(out / "rollout.gif", index=None).shape[0] == 2
    else:
        assert res.returncode == 3, res.stderr[-4000:]
        lines = [l for l in res.stderr.splitlines() if l.startswith("surge-bench: render error:")]
        assert len(lines) == 1, res.stderr
        assert "MUJOCO_GL=egl" in lines[0] and "MUJOCO_GL=osmesa" in lines[0] and "libosmesa6" in lines[0]


def test_visual_model_keeps_the_physics_models_bodies_masses_and_qpos_layout():
    """objectives.mups.visual adds geoms in group 2 only: no mass, no contact, same qpos layout."""
    import mujoco

    from objectives.mups import constants as C
    from objectives.mups.visual import QPOS_JOINTS, VISUAL_GROUP, state_qpos, visual_model

    physics = mujoco.MjModel.from_xml_path(str(C.MODEL_XML))
    vis = visual_model(96, 72, target_height=0.5)
    assert vis.nq == physics.nq == len(QPOS_JOINTS) and vis.nbody == physics.nbody
    np.testing.assert_array_equal(vis.body_mass, physics.body_mass)
    added = [i for i in range(vis.ngeom) if vis.geom(i).name not in {physics.geom(j).name for j in range(physics.ngeom)}]
    assert {vis.geom(i).name for i in added} >= {"target_height", "link_thigh", "joint_shank"}
    assert all(vis.geom_group[i] == VISUAL_GROUP and vis.geom_contype[i] == 0 and vis.geom_conaffinity[i] == 0
               for i in added)
    plain = visual_model(96, 72)
    assert "target_height" not in {plain.geom(i).name for i in range(plain.ngeom)}
    np.testing.assert_array_equal(state_qpos([0.1, 0.3, 0.0], [0.9, -1.8]), [0.1, 0.3, 0.0, 0.9, -1.8])
