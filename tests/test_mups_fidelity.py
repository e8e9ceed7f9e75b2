"""MUPS physics fidelity (issue #12): joint limits that hold, foot penetration bounded, settings in the MJCF."""
from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml
from conftest import NUMPY_MATCHES_LIBM, compose_cfg, run_cli
from omegaconf import OmegaConf

from objectives.mups import constants as C
from objectives.mups.diagnostics import fidelity as F
from objectives.mups.objective import MupsObjective
from objectives.mups.sim import SimSettings, load_model
from surge_bench.cli import RENAMED_KEYS

# Of the survey's 256 designs (seed 0), the worst under MuJoCo's default soft limits: knee overshoot
# 0.156 / 0.140 rad (207, 238), hip 0.058 / 0.038 rad (51, 177), foot penetration 13.9 / 13.6 mm (34, 178).
STRESS = [207, 238, 51, 177, 34, 178]
LIMIT_TOL = 0.02  # rad, the issue's bound on the 256-design survey
PENETRATION_MM = 16.0  # the reactive-contact floor at dt 0.005: max 14.5 mm over the 256 designs


@pytest.fixture(scope="module")
def replay():
    obj = MupsObjective(threads=1)
    X = np.vstack([F.survey_designs(256, 0)[STRESS], np.ones((1, 4))])
    tr = obj.rollout(X)
    return obj, tr, F.physics_step_replay(obj, X, tr)


def test_limits_hold_and_nothing_diverges_on_the_stress_designs(replay):
    obj, tr, ps = replay
    assert not tr.failed.any(), tr.reason
    # the serial MjData replay is the simulator's closed loop, bit for bit (to rounding where numpy's
    # float64 exp/log1p are not libm's, which the compiled loop calls: conftest.NUMPY_MATCHES_LIBM)
    assert ps["replay_max_dq"] == 0.0 if NUMPY_MATCHES_LIBM else ps["replay_max_dq"] < 1e-10
    over = np.where(ps["valid"][..., None], ps["over"], 0.0)
    assert over[..., 0].max() <= LIMIT_TOL and over[..., 1].max() <= LIMIT_TOL
    # the limit is not a narrower range: the knee still reaches its upper limit to within 0.02 rad
    assert (tr.q[:, :, 1].max(axis=1) > obj.simulator.model.jnt_range[obj.simulator.model.joint("Knee").id, 1] - 0.02).all()
    assert np.isfinite(tr.q).all() and np.isfinite(tr.qd).all()


def test_foot_penetration_and_speed_bounds(replay):
    _, _, ps = replay
    pen = np.where(ps["valid"], ps["pen"], 0.0) * 1e3
    assert 0.0 < pen.max() <= PENETRATION_MM
    loaded = ps["valid"] & (ps["load"] > C.FOOT_CONTACT_FORCE)
    assert loaded.any() and (ps["dist"][loaded] <= 0.0).all()  # a loaded foot stands on the floor, never above it
    assert np.where(ps["valid"][..., None], ps["speed"], 0.0).max() < F.SPEED_LIMIT


def test_limit_and_contact_settings_live_in_the_mjcf():
    root = ET.parse(C.MODEL_XML).getroot()
    leg = root.find(".//default[@class='leg_joint']/joint")
    assert leg is not None and {"margin", "solreflimit", "solimplimit"} <= set(leg.attrib)
    joints = {j.get("name"): j for j in root.iter("joint")}
    assert joints["Hip"].get("class") == joints["Knee"].get("class") == "leg_joint"
    geom = root.find("default/geom")
    assert {"solref", "solimp"} <= set(geom.attrib)
    xml_model = mujoco.MjModel.from_xml_path(str(C.MODEL_XML))
    sim_model = load_model(SimSettings())  # the default settings leave the model's own contact and limits alone
    np.testing.assert_array_equal(sim_model.geom_solref, xml_model.geom_solref)
    np.testing.assert_array_equal(sim_model.geom_solimp, xml_model.geom_solimp)
    for name in F.JOINTS:
        j = xml_model.joint(name).id
        assert xml_model.jnt_margin[j] == pytest.approx(float(leg.get("margin")))
        np.testing.assert_allclose(xml_model.jnt_solref[j], [float(v) for v in leg.get("solreflimit").split()])
        np.testing.assert_allclose(xml_model.jnt_solimp[j], [float(v) for v in leg.get("solimplimit").split()])
        assert sim_model.jnt_margin[j] == xml_model.jnt_margin[j]
    override = load_model(SimSettings(contact_solref=(0.02, 1.0)))  # the setting still overrides when given
    assert (override.geom_solref == (0.02, 1.0)).all()


def test_soft_limits_variant_is_mujocos_default_the_model_before_issue_12():
    model = load_model()
    F.apply_variant(model, "soft_limits")
    gantry = model.joint("root_x").id  # no class: MuJoCo's default limit settings
    for name in F.JOINTS:
        j = model.joint(name).id
        np.testing.assert_array_equal(model.jnt_solref[j], model.jnt_solref[gantry])
        np.testing.assert_array_equal(model.jnt_solimp[j], model.jnt_solimp[gantry])
        assert model.jnt_margin[j] == model.jnt_margin[gantry] == 0.0


def test_overshoot_is_the_distance_beyond_the_range():
    ranges = np.array([[-0.6, 1.57], [-2.6, -1.3]])
    q = np.array([[0.0, -2.0], [1.60, -1.25], [-0.7, -2.65]])
    np.testing.assert_allclose(F.overshoot(q, ranges), [[0, 0], [0.03, 0.05], [0.1, 0.05]], atol=1e-12)


def test_cli_writes_the_report_and_rejects_bad_input(tmp_path):
    out = tmp_path / "fidelity.json"
    proc = run_cli(["--random", "3", "--threads", "1", "--json", str(out)], tmp_path, module="objectives.mups.diagnostics.fidelity",
                   in_process=True)
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(out.read_text())
    assert rep["n_designs"] == 3 and "knee_overshoot_rad" in rep["physics_steps"]
    assert rep["replay_max_dq"] == 0.0 if NUMPY_MATCHES_LIBM else rep["replay_max_dq"] < 1e-10
    assert "foot_penetration_mm" in proc.stdout
    bad = run_cli(["--random", "0"], tmp_path, module="objectives.mups.diagnostics.fidelity", in_process=True)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0 and "--random" in bad.stderr
    bad = run_cli(["--variant", "hard"], tmp_path, module="objectives.mups.diagnostics.fidelity", in_process=True)
    assert bad.returncode == 2 and "--variant" in bad.stderr and "soft_limits" in bad.stderr


# --------------------------------------------------------------------------- docs/deviations.md, "The table"
DEVIATIONS = Path(__file__).resolve().parents[1] / "docs" / "deviations.md"
MUPS_YAML = Path(__file__).resolve().parents[1] / "conf" / "objective" / "mups.yaml"
# the rows the issue asks for, by a word of their first cell
DEVIATION_ROWS = ("joint limits", "foot penetration", "restitution", "velocity", "gains", "fall", "gantry", "srb",
                  "fixed", "contact flag", "pd formula", "policy")
SETTING = re.compile(r"`(objective\.[A-Za-z_.]+)(?:=([^`]+))?`")


def _deviations_section() -> str:
    text = DEVIATIONS.read_text()
    start = text.index("\n## The table\n")
    end = text.index("\n## Why, item by item\n")
    assert start < end, "the table comes before the item-by-item reasons"
    return text[start:end]


def _table_rows(section: str) -> list[list[str]]:
    lines = [ln for ln in section.splitlines() if ln.startswith("|")]
    header, rule, *rows = lines
    assert set(rule.replace("|", "").strip()) <= {"-", " "}
    cells = [[c.strip() for c in re.split(r"(?<!\\)\|", ln)[1:-1]] for ln in rows]
    assert all(len(c) == len(header.split("|")) - 2 for c in cells), "every row has one cell per column"
    return cells


def test_readme_deviations_table_has_every_row_with_a_measured_size():
    rows = _table_rows(_deviations_section())
    firsts = [r[0].lower() for r in rows]
    for word in DEVIATION_ROWS:
        assert any(word in f for f in firsts), f"no deviations row for {word!r}"
    for r in rows:
        if not r[0].lower().startswith("policy"):  # the policy row points to its own section
            assert re.search(r"\d", r[3]), f"row {r[0]!r} has no measured number"


def test_readme_deviations_settings_are_in_the_table_and_exist_in_the_mups_config():
    section = _deviations_section()
    rows = _table_rows(section)
    table = "\n".join("|".join(r) for r in rows)
    named = SETTING.findall(section)
    keys = {k for k, _ in named if k.split(".")[1] in ("sim", "surrogate")}
    assert {"objective.sim.gains", "objective.surrogate.srb", "objective.sim.contact_solref"} <= keys
    conf = compose_cfg(["objective=mups"]).objective  # with the objective/policy group
    for key, value in named:
        assert f"`{key}" in table, f"{key} is named in the section but not in the table"
        path = ".".join(RENAMED_KEYS.get(p, p) for p in key.split(".")[1:])  # policy_params: the policy group's (issue 22)
        assert OmegaConf.select(conf, path, default="<missing>") != "<missing>", f"{key} not in conf/objective/mups.yaml"
        if value and path != "policy":  # a named value is one the objective accepts (the learned policy: its tests)
            *parents, leaf = path.split(".")
            settings = {leaf: yaml.safe_load(value)}
            for p in reversed(parents):
                settings = {p: settings}
            MupsObjective(threads=1, **settings)
    assert ("objective.sim.gains", "original") in named and ("objective.surrogate.srb", "original") in named
    assert ("objective.fixed", "centre") in named


def test_deviation_measurements():
    obj = MupsObjective(threads=1)
    standing = F.standing_cost(obj)
    assert 0 < standing["steps_counted"] <= obj.n_steps and 0.1 < standing["per_step_total"] < 1.0
    assert standing["penalty_over_standing"] == pytest.approx(obj.fall_penalty_per_step / standing["per_step_total"])
    srb = F.srb_constants(1)
    assert srb["original"] == {"mass_kg": 2.5, "pitch_inertia_kg_m2": 0.05}
    assert srb["model"]["mass_kg"] == pytest.approx(1.9498, abs=1e-4) and 0.055 < srb["model"]["pitch_inertia_kg_m2"] < 0.063
    X = F.survey_designs(4, 0)
    gains = F.gains_comparison(X, 1)
    assert gains["consistent"]["fitness_x0"] != gains["original"]["fitness_x0"]  # the setting reaches the simulator
    fixed = F.fixed_comparison(2, 1)
    assert fixed["nominal"]["fixed_l_r_l_c"] == [0.10, 0.02] and fixed["centre"]["fixed_l_r_l_c"] == [0.11, 0.03]
    assert fixed["nominal"]["fitness_x0"] != fixed["centre"]["fitness_x0"]


def test_cli_deviations_writes_json(tmp_path):
    out = tmp_path / "dev.json"
    proc = run_cli(["--deviations", "--random", "2", "--threads", "1", "--json", str(out)], tmp_path,
                   module="objectives.mups.diagnostics.fidelity", in_process=True)
    assert proc.returncode == 0, proc.stderr
    rep = json.loads(out.read_text())
    assert {"standing", "gains", "fixed", "srb", "gait_period_s"} <= set(rep) and rep["variant"] == "model"
