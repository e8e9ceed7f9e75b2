"""mups_leg (objectives/mups/leg.py, parameters.py): per-design MjSpec models, the SRB following the
design (mass, pitch inertia, L2), state alignment and AD = FD of the surrogate for all 8 parameters,
the box's corners, and the leg's policy inputs."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from objectives.mups import constants as C
from objectives.mups import leg
from objectives.mups.formulas.frame import FRAME_SIZE, PRIVILEGED_SIZE, privileged
from objectives.mups.formulas.srb_step import model_inertia_at_default_pose
from objectives.mups.learned.networks import PrivilegedActor
from objectives.mups.learned.policy import LearnedPolicy
from objectives.mups.objective import MupsObjective
from objectives.mups.parameters import parameter_set
from objectives.mups.policy_api import ReferencePolicy
from objectives.mups.sim import SimSettings, load_model
from objectives.mups.surrogate import surrogate_pass
from objectives.space import ConfigError

NAMES = list(parameter_set("leg").names)
X0 = [8000.0, 0.11, 0.13, 0.02, 0.22, 0.02, 0.252, 0.30]


def _random_actor_policy(task):
    torch.manual_seed(0)
    actor = PrivilegedActor(FRAME_SIZE + PRIVILEGED_SIZE + 4, 2)
    with torch.no_grad():
        actor.output_layer.weight.mul_(50.0)  # actions that depend on every input, the design's included
    return LearnedPolicy(actor, "random-leg-actor")


def _leg(policy=ReferencePolicy.from_task, **kw):
    return MupsObjective(threads=1, parameters="leg", active=NAMES, x0_physical=X0, policy=policy, **kw)


@pytest.fixture(scope="module")
def designs():
    ps = parameter_set("leg")
    X = np.random.default_rng(1).uniform(ps.lower, ps.upper, (3, 8))
    X[0] = np.array(X0) / ps.nominal
    return X


def test_compiled_model_follows_the_design():
    base = load_model()
    builder = leg.LegModels(SimSettings())
    morph = np.array([0.25, 0.028, 0.3, 0.24])
    m = builder.model(morph)
    s = 0.25 / 0.22
    np.testing.assert_allclose(m.body("Foot").pos, leg.FOOT_POS * s, rtol=1e-12)
    np.testing.assert_allclose(m.body("Shank").mass, base.body("Shank").mass * s, rtol=1e-12)
    np.testing.assert_allclose(m.body("Foot").mass, base.body("Foot").mass * (0.028 / 0.02) ** 2, rtol=1e-12)
    assert m.geom("foot").size[0] == 0.028
    assert m.geom("shank").size[2] == pytest.approx(0.085 * s, rel=1e-12)
    np.testing.assert_allclose(m.body("Front_Weight").pos, [0.24, 0, 0.08])
    np.testing.assert_allclose(m.body("Back_Weight").pos, [-0.24, 0, 0.08])
    assert m.body("Back_Weight").mass[0] == 0.3
    assert (m.nq, m.nv, m.nu, m.nbody, m.nsensordata) == (base.nq, base.nv, base.nu, base.nbody, base.nsensordata)
    np.testing.assert_allclose(m.actuator_gainprm[:2, 0], [40.0, 40.0])  # sim.configure applied
    # the hardware morphology compiles to the XML's numbers, and its start is the facts' (offset 0)
    hw = builder.model(leg.NOMINAL)
    for name in ("Shank", "Foot", "Front_Weight", "Back_Weight"):
        np.testing.assert_allclose(hw.body(name).pos, base.body(name).pos, atol=1e-15)
        np.testing.assert_allclose(hw.body(name).mass, base.body(name).mass, rtol=1e-15)
    assert leg.start_offset(hw) == pytest.approx(0.0, abs=1e-15)


def test_models_are_cached_by_value_but_every_row_gets_its_own_object():
    builder = leg.LegModels(SimSettings())
    rows = np.array([leg.NOMINAL, leg.NOMINAL, leg.NOMINAL * 1.1])
    ms = builder.models(rows)
    assert builder.compiled == 2 and len({id(m) for m in ms}) == 3


def test_srb_mass_and_inertia_are_those_of_each_designs_model():
    builder = leg.LegModels(SimSettings())
    rng = np.random.default_rng(0)
    for row in [leg.NOMINAL, *(rng.uniform(leg.LOWER, leg.UPPER, (5, 4)) * leg.NOMINAL)]:
        M, inertia, _ = model_inertia_at_default_pose(builder.model(row))
        tm, ti = leg.srb_mass_inertia(torch.tensor(row))
        assert float(tm) == pytest.approx(M, rel=1e-13) and float(ti) == pytest.approx(inertia, rel=1e-12)
    mass, inertia = leg.srb_mass_inertia(torch.tensor(leg.NOMINAL))
    assert float(mass) == pytest.approx(C.TOTAL_MASS, abs=1e-3) and 0.05 < float(inertia) < 0.065


@pytest.mark.parametrize("policy", [ReferencePolicy.from_task, _random_actor_policy], ids=["reference", "learned"])
def test_state_alignment_and_autodiff_equals_fd_for_every_design_parameter(designs, policy):
    obj = _leg(policy, n_steps=50)
    tr = obj.rollout(designs)
    res = surrogate_pass(obj.model, tr, designs)
    ev = obj.evaluation_from(tr)
    np.testing.assert_allclose(res.values, ev.fitness, rtol=1e-12, atol=0)  # state alignment
    F = lambda Y: surrogate_pass(obj.model, tr, Y, anchor=designs, backward=False).detach().numpy()
    h, fd = 1e-6, np.zeros_like(designs)
    for i in range(8):
        e = np.zeros(8)
        e[i] = h
        fd[:, i] = (F(designs + e) - F(designs - e)) / (2 * h)
    np.testing.assert_allclose(res.grads, fd, rtol=1e-6, atol=1e-6)
    live = ~tr.diverged
    # the morphology reaches the surrogate: the shank length (L2, mass) always; with the learned
    # policy every parameter through its privileged input
    assert np.all(res.grads[live, 4] != 0)
    if policy is _random_actor_policy:
        assert np.all(res.grads[live] != 0)


def test_srb_follows_the_design_in_the_pass():
    obj = _leg(n_steps=5)
    d = torch.tensor(np.array(X0) * np.array([1, 1, 1, 1, 1.1, 1.2, 1.3, 0.9]))[None]
    srb = obj.model.srb_for(d)
    mass, inertia = leg.srb_mass_inertia(d[..., 4:])
    assert float(srb.mass) == float(mass) and float(srb.pitch_inertia) == float(inertia)
    assert float(srb.shank_length) == pytest.approx(0.242)
    original = MupsObjective(threads=1, parameters="leg", active=NAMES, x0_physical=X0, policy=ReferencePolicy.from_task,
                             surrogate={"srb": "original"}).model.srb_for(d)
    assert (original.mass, original.pitch_inertia) == (2.5, 0.05) and float(original.shank_length) == pytest.approx(0.242)


def test_compiled_and_python_loops_agree_on_per_design_models(designs):
    fast = _leg(n_steps=40).evaluate_detailed(designs)
    slow = _leg(n_steps=40, sim={"compiled": False}).evaluate_detailed(designs)
    np.testing.assert_allclose(slow.fitness, fast.fitness, rtol=1e-9)
    assert list(slow.flagged) == list(fast.flagged)


def test_box_corners_simulate_without_nan():
    obj = _leg()
    ps = parameter_set("leg")
    corners = np.array(list(itertools.product(*zip(ps.lower, ps.upper))))
    ev = obj.evaluate_detailed(corners)
    assert corners.shape == (256, 8)
    assert np.all(np.isfinite(ev.fitness))
    diverged = [r for r in ev.reasons if r.startswith("diverged")]
    assert all(ev.fitness[i] == obj.penalty for i, r in enumerate(ev.reasons) if r.startswith("diverged"))
    assert len(diverged) == 0  # none of the 256 corners diverges (the reference policy; falls are flagged)


def test_privileged_vector_appends_the_morphology():
    d = np.array([[1.0, 1.0, 1.0, 1.0, 1.1, 0.9, 1.2, 0.8]])
    p = privileged(d)
    assert p.shape == (1, 17)
    np.testing.assert_array_equal(p[:, :13], privileged(d[:, :4]))
    np.testing.assert_array_equal(p[:, 13:], d[:, 4:])


def test_a_4d_checkpoint_on_the_leg_problem_is_one_config_error():
    obj = _leg(policy=lambda task: LearnedPolicy.from_task(task), n_steps=3)
    with pytest.raises(ConfigError, match="trained for designs of 4 parameters, the problem's have 8"):
        obj.evaluate(np.ones((1, 8)))


def test_bad_parameter_set_and_a_payload_with_the_leg_are_config_errors():
    with pytest.raises(ConfigError, match=r"objective.parameters: expected one of \['leg', 'spring'\], got 'arm'"):
        MupsObjective(threads=1, parameters="arm", policy=ReferencePolicy.from_task)
    with pytest.raises(ConfigError, match="objective.active: expected distinct names from"):
        MupsObjective(threads=1, active=["k_s", "l_shank"], policy=ReferencePolicy.from_task)
    with pytest.raises(ConfigError, match="a payload is not available with objective.parameters=leg"):
        _leg(payload={"mass": 0.5, "x": 0.0, "z": 0.075})


def test_gait_correlation_takes_the_apex_above_each_designs_standing_height():
    """The spring's ρ with the apex is the hop's (gait_metrics.spring_correlation): a longer shank stands higher,
    and its standing height is taken off the hip apex; a 4-D objective's offsets are all 0."""
    from scipy import stats

    from objectives.mups.diagnostics import gait_metrics as G

    obj = _leg()
    X = G.latin_hypercube(12, 0, obj.space.lower, obj.space.upper)
    tr = obj.rollout(X)
    offsets = obj.standing_offsets(tr.design)
    shank = np.asarray(tr.design)[:, 4]
    assert np.ptp(offsets) > 0.02 and stats.spearmanr(shank, offsets).statistic > 0.9  # (and the foot radius)
    r = G.spring_correlation(obj, X)
    m = G.hop_metrics(tr)
    ok = np.isfinite(m["apex"]) & ~m["failed"]
    assert ok.sum() >= 6
    want = stats.spearmanr(G.spring_probe(tr.design)[ok], (m["apex"] - offsets)[ok]).statistic
    assert r["apex"]["rho"] == pytest.approx(want, abs=1e-12)
    lo, hi = r["apex"]["rho_5_95"]
    assert -1 <= lo <= hi <= 1 and len(r["apex"]["rho_others"]) == 4
    flat = MupsObjective(threads=1, policy=ReferencePolicy.from_task)
    assert np.array_equal(flat.standing_offsets(np.tile(C.X0_PHYSICAL_4D, (3, 1))), np.zeros(3))


def test_foot_clearance_is_each_designs_foot_in_mujoco():
    """gait_metrics.foot_clearance (stance and flight times, lift-offs) follows each design's shank and foot: on
    recorded mups_leg states it is MuJoCo's own foot cylinder (its centre's height less its radius, mj_kinematics
    of the design's model) to 1e-5 m, where the hardware's equal-link formula was up to 3 cm off; every design then
    has its stances. A spring-only trajectory keeps the hardware formula bit for bit."""
    import mujoco

    from objectives.mups.diagnostics import gait_metrics as G
    from objectives.mups.policy import leg_length

    obj = _leg()
    X = G.latin_hypercube(8, 3, obj.space.lower, obj.space.upper)
    tr = obj.rollout(X)
    h = G.foot_clearance(tr)
    errors = []
    for i, m in enumerate(obj.models_for(tr.design)):
        d, foot = mujoco.MjData(m), mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "foot")
        for k in range(0, tr.last_real[i] + 1, 9):
            d.qpos[:] = np.concatenate([tr.base[i, k], tr.q[i, k]])
            mujoco.mj_kinematics(m, d)
            errors.append(h[i, k] - (d.geom_xpos[foot][2] - m.geom_size[foot][0]))
    assert np.max(np.abs(errors)) < 1e-5 and len(errors) > 50
    assert np.ptp(np.asarray(tr.design)[:, 4]) > 0.03  # shanks of several lengths
    stance = G.hop_metrics(tr)["stance_time"]
    assert np.isfinite(stance[~tr.failed]).all()

    flat = MupsObjective(threads=1, policy=ReferencePolicy.from_task)
    tr4 = flat.rollout(G.latin_hypercube(3, 0)[:, :flat.space.dim])
    ell, _ = leg_length(tr4.q[:, :, 1], np)
    psi = tr4.base[:, :, 2] + tr4.q[:, :, 0] + 0.5 * (tr4.q[:, :, 1] + C.FOOT_OFFSET_ANGLE)
    assert np.array_equal(G.foot_clearance(tr4), tr4.base[:, :, 1] - ell * np.cos(psi) - C.FOOT_RADIUS)


def test_committed_report_bars_are_the_documented_ones():
    """docs/objectives.md: mups_leg's policy meets every bar on the report's 48 designs (ρ of the hop above the
    standing height +0.60, of the stance time −0.58) and on an independent 256-design check (stance time −0.705;
    every design's stance measured with its own shank and foot)."""
    import json
    from pathlib import Path

    from mups_tools.policy_bars import check

    results = Path(__file__).resolve().parents[1] / "docs/results"
    report = json.loads((results / "policy_report_leg.json").read_text())
    rows = {r["name"]: r for r in check(report)}
    assert all(r["met"] for r in rows.values() if r["kind"] == "bar"), [r for r in rows.values() if not r["met"]]
    assert rows["abs_rho_max"]["value"] == pytest.approx(0.602, abs=1e-3)
    assert report["problem"] == {"name": "mups_leg", "dim": 8, "names": NAMES}
    assert report["spring_correlation_spring_only"]["stance_time"]["rho"] == pytest.approx(-0.736, abs=1e-3)
    check256 = json.loads((results / "policy_report_leg_lhs256.json").read_text())
    assert report["spring_correlation"]["stance_time"]["rho"] == pytest.approx(-0.578, abs=1e-3)
    assert report["spring_correlation"]["stance_time"]["n"] == 48
    rows256 = {r["name"]: r for r in check(check256)}
    assert all(r["met"] for r in rows256.values() if r["kind"] == "bar")
    assert rows256["abs_rho_max"]["value"] == pytest.approx(0.705, abs=1e-3)
    assert check256["spring_correlation"]["stance_time"]["rho_5_95"][1] < -0.5  # the interval clears the bar
    assert check256["spring_correlation"]["apex"]["n"] == check256["spring_correlation"]["stance_time"]["n"] == 249
    for r in (report, check256):
        assert not r["git_commit"].endswith("-dirty")
