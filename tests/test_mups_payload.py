"""mups_payload (objectives/mups/payload.py): the MjSpec-built payload model, the privileged mass/CoM
entries, per-env payload models in the training env, and the surrogate on the payload problem
(state alignment, AD = FD of the surrogate for every design parameter)."""
from __future__ import annotations

from functools import partial

import mujoco
import numpy as np
import pytest

from objectives.mups import constants as C
from objectives.mups.formulas.frame import privileged
from objectives.mups.learned.env import HopperEnv
from objectives.mups.learned.policy import LearnedPolicy
from objectives.mups.objective import MupsObjective
from objectives.mups.payload import Payload, PayloadRange, payload_model, payload_models, privileged_entries
from objectives.mups.sim import SimSettings, load_model
from objectives.mups.surrogate import surrogate_pass
from objectives.space import ConfigError

PAYLOAD = {"mass": 0.5, "x": 0.03, "z": 0.075}
SHIPPED = partial(LearnedPolicy.from_task, checkpoint=None)  # the machinery, whatever policy drives it
X3 = np.array([[1.94411, 0.79710, 1.3, 1.0], [1.0, 1.0, 1.0, 1.0], [0.5, 1.1, 0.9, 1.8]])


@pytest.fixture(scope="module")
def obj():
    return MupsObjective(threads=1, policy=SHIPPED, payload=PAYLOAD, n_steps=60)


def test_payload_model_mass_and_position_follow_the_payload():
    base = load_model()
    m = payload_model(SimSettings(), Payload(**PAYLOAD))
    torso = base.body("Torso").id
    assert m.body_subtreemass[torso] == pytest.approx(base.body_subtreemass[torso] + 0.5, abs=1e-12)
    assert m.nq == base.nq and m.nv == base.nv and m.nu == base.nu and m.nsensordata == base.nsensordata
    np.testing.assert_allclose(m.body("Payload").pos, [0.03, 0.0, 0.075])
    np.testing.assert_allclose(m.actuator_gainprm[:2, 0], [40.0, 40.0])  # sim.configure applied
    g = m.geom("payload")
    assert g.contype[0] == 0 and g.conaffinity[0] == 0  # never a contact (facts §1.4 termination bodies unchanged)
    a, b = payload_models(SimSettings(), [Payload(0.2, 0.0, 0.075), Payload(0.9, -0.05, 0.1)])
    assert a is not b and a.body("Payload").mass[0] == 0.2 and b.body("Payload").mass[0] == 0.9


def test_privileged_entries_are_the_torso_com_shift_and_zero_without_payload():
    np.testing.assert_array_equal(privileged_entries(None), 0.0)
    base = mujoco.MjModel.from_xml_path(str(C.MODEL_XML))
    M, c = base.body("Torso").mass[0], base.body("Torso").ipos[[0, 2]]
    m, cx, cz = privileged_entries(Payload(**PAYLOAD))
    np.testing.assert_allclose([cx, cz], 0.5 * (np.array([0.03, 0.075]) - c) / (M + 0.5), rtol=1e-14)
    assert m == 0.5
    d = np.array([[1.0, 1.0, 1.0, 1.0], [2.0, 0.8, 1.3, 1.5]])
    np.testing.assert_array_equal(privileged(d), privileged(d, mass_com=None))
    np.testing.assert_array_equal(privileged(d)[:, :4], 0.0)
    filled = privileged(d, mass_com=(m, cx, cz))
    np.testing.assert_array_equal(filled[:, :4], [[m, cx, 0.0, cz]] * 2)
    np.testing.assert_array_equal(filled[:, 4:], privileged(d)[:, 4:])


def test_mups_has_no_payload_and_the_policy_no_entries():
    o = MupsObjective(threads=1, policy=SHIPPED)
    assert o.payload is None and o.model.policy.mass_com is None and o.simulator.model.nbody == 7
    assert "payload" not in o.describe()


def test_payload_objective_srb_mass_policy_entries_and_loops_agree(obj):
    assert obj.srb_params.mass == pytest.approx(C.TOTAL_MASS + 0.5, abs=1e-3)
    assert obj.model.policy.mass_com == tuple(privileged_entries(Payload(**PAYLOAD)))
    assert obj.describe()["payload"] == PAYLOAD
    ev = obj.evaluate_detailed(X3)
    slow = MupsObjective(threads=1, policy=SHIPPED, payload=PAYLOAD, n_steps=60, sim={"compiled": False})
    np.testing.assert_allclose(slow.evaluate_detailed(X3).fitness, ev.fitness, rtol=1e-9)
    plain = MupsObjective(threads=1, policy=SHIPPED, n_steps=60).evaluate_detailed(X3)
    assert np.all(np.isfinite(ev.fitness)) and not np.array_equal(plain.fitness, ev.fitness)


def test_payload_surrogate_value_equals_evaluate_and_autodiff_equals_fd(obj):
    tr = obj.rollout(X3)
    res = surrogate_pass(obj.model, tr, X3)
    ev = obj.evaluation_from(tr)
    np.testing.assert_allclose(res.values, ev.fitness, rtol=1e-12, atol=0)
    assert res.diagnostics["action_recompute_max_err"] < 1e-9
    F = lambda Y: surrogate_pass(obj.model, tr, Y, anchor=X3, backward=False).detach().numpy()
    h, fd = 1e-6, np.zeros_like(X3)
    for i in range(X3.shape[1]):
        e = np.zeros(X3.shape[1])
        e[i] = h
        fd[:, i] = (F(X3 + e) - F(X3 - e)) / (2 * h)
    np.testing.assert_allclose(res.grads, fd, rtol=1e-6, atol=1e-7)
    assert np.all(np.linalg.norm(res.grads, axis=1) > 0)


def test_training_env_gives_each_env_its_own_payload_model_and_entries():
    rng = PayloadRange.from_config({"mass": [0.0, 1.0], "x": [-0.05, 0.05], "z": 0.075})
    env = HopperEnv(6, seed=3, payload=rng)
    masses = [m.body("Payload").mass[0] for m in env.ws.models]
    np.testing.assert_allclose(masses, env.mass_com[:, 0])
    assert len({id(m) for m in env.ws.models}) == 6 and len(set(masses)) == 6
    obs = env.get_observations()["privileged"].numpy()
    np.testing.assert_allclose(obs[:, [0, 1, 3]], env.mass_com, rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(obs[:, 2], 0.0)
    # the compiled step (one model per env, found by its pointer) = the Python loop on the same models
    slow = HopperEnv(6, seed=3, payload=rng, sim=SimSettings(compiled=False))
    for _ in range(30):
        a = np.full((6, 2), 0.5)
        env.step(a)
        slow.step(a)
    np.testing.assert_allclose(env.ws.qpos, slow.ws.qpos, rtol=1e-9, atol=1e-12)


def test_env_without_payload_draws_what_it_always_drew():
    a, b = HopperEnv(4, seed=5), HopperEnv(4, seed=5, payload=None)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.mass_com is None and a.ws.models is None
    np.testing.assert_array_equal(a.get_observations()["privileged"][:, :4].numpy(), 0.0)


def test_set_models_refuses_shared_model_objects():
    env = HopperEnv(2, seed=0)
    m = load_model()
    with pytest.raises(ConfigError, match="distinct models"):
        env.ws.set_models([m, m])


@pytest.mark.parametrize("cfg,match", [({"mass": -1, "x": 0, "z": 0.075}, "objective.payload.mass"),
                                       ({"mass": 0.5, "x": 0.0}, "expected a mapping with the keys"),
                                       ({"mass": 0.5, "x": 0.4, "z": 0.075}, "objective.payload.x")])
def test_bad_payload_is_one_config_error(cfg, match):
    with pytest.raises(ConfigError, match=match):
        MupsObjective(threads=1, policy=SHIPPED, payload=cfg)
    with pytest.raises(ConfigError, match="payload.mass: expected low <= high"):
        PayloadRange.from_config({"mass": [1.0, 0.5], "x": 0.0, "z": 0.075})


def test_committed_report_meets_the_problems_bars():
    """docs/objectives.md: mups_payload's policy meets survival ≥ 95 %, leakage ≥ 0.3 and |ρ| ≥ 0.5."""
    import json
    from pathlib import Path

    from mups_tools.policy_bars import check

    report = json.loads((Path(__file__).resolve().parents[1] / "docs/results/policy_report_payload.json").read_text())
    rows = {r["name"]: r for r in check(report)}
    assert all(rows[n]["met"] for n in ("survival_4d", "leakage_min", "abs_rho_max", "diverged"))
    assert report["problem"]["name"] == "mups_payload" and report["problem"]["payload"] == PAYLOAD
    assert not report["git_commit"].endswith("-dirty")
