"""MUPS surrogate (objectives/mups/surrogate.py): state alignment, exact autodiff, batching, CLI."""
from __future__ import annotations

import copy
import json

import numpy as np
import pandas as pd
import pytest
from conftest import run_cli

from objectives.mups.formulas import cost
from objectives.mups.objective import MupsObjective
from objectives.mups.surrogate import surrogate_pass
from objectives.space import ConfigError

START_4D = np.array([8000.0, 0.11, 0.13, 0.02]) / np.array([4115.0, 0.138, 0.10, 0.02])
FALLS_4D = np.array([1.4404269, 1.19754825, 1.3693662, 1.46004514])  # falls at step 97 (shank contact)


@pytest.fixture(scope="module")
def obj4():
    return MupsObjective(threads=1)


@pytest.fixture(scope="module")
def slice_obj():
    return MupsObjective(name="mups_slice", active=("k_s", "l_0"), x0_physical=(8000.0, 0.10), threads=1)


def _fd_of_surrogate(obj, tr, X, h):
    """Central FD of F(X; X₀) = the pass with the trajectory and the stop-gradient anchor held at X₀."""
    F = lambda Y: surrogate_pass(obj.model, tr, Y, anchor=X, backward=False).detach().numpy()
    g = np.zeros_like(X)
    for i in range(X.shape[1]):
        e = np.zeros(X.shape[1])
        e[i] = h
        g[:, i] = (F(X + e) - F(X - e)) / (2 * h)
    return g


def test_cost_formulas_give_the_same_numbers_in_torch_and_numpy(obj4):
    tr = obj4.rollout(START_4D[None])
    q, qd, a = tr.q[:, :-1], tr.qd[:, :-1], tr.action
    import torch
    T = lambda v: torch.as_tensor(v, dtype=torch.float64)
    np.testing.assert_allclose(cost.pd_torque(T(q), T(qd), T(a), 40.0, 1.0).numpy(), cost.pd_torque(q, qd, a, 40.0, 1.0),
                               rtol=0, atol=1e-12)
    tau = cost.pd_torque(q, qd, a, 40.0, 1.0)
    s = cost.CostSettings(w_mech=0.3, w_speed=2.0)
    ref = cost.step_costs(tau, tr.z_next, tr.base_vel[:, 1:, 0], tr.qd[:, 1:], s)
    got = cost.step_costs(T(tau), T(tr.z_next), T(tr.base_vel[:, 1:, 0]), T(tr.qd[:, 1:]), s)
    for k in ref:
        np.testing.assert_allclose(got[k].numpy(), ref[k], rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("x", [START_4D, np.ones(4), FALLS_4D], ids=["start", "nominal", "falls"])
def test_value_equals_evaluate_under_alignment(obj4, x):
    res = obj4.surrogate_detailed(x)
    ev = obj4.evaluate_detailed(x[None])
    assert res.value == pytest.approx(ev.fitness[0], rel=1e-12, abs=0)
    np.testing.assert_array_equal(res.evaluation.fitness, ev.fitness)
    assert list(res.evaluation.flagged) == list(ev.flagged)
    assert res.info["action_recompute_max_err"] < 1e-9
    assert np.all(np.isfinite(res.grad)) and np.linalg.norm(res.grad) > 0
    if x is FALLS_4D:
        assert ev.flagged[0] and ev.reasons[0].startswith("fell")


def test_forced_early_fall_counts_only_real_steps_and_the_penalty_has_no_gradient():
    obj = MupsObjective(threads=1, sim={"pitch_limit": 0.1}, n_steps=60)  # falls within ~15-45 steps
    X = np.array([START_4D, np.ones(4)])
    tr = obj.rollout(X)
    assert tr.fell.all() and (tr.fail_step < 50).all()
    res = surrogate_pass(obj.model, tr, X)
    ev = obj.evaluation_from(tr)
    np.testing.assert_allclose(res.values, ev.fitness, rtol=1e-12)
    assert (ev.terms["fall_penalty"] > 0).all()
    np.testing.assert_allclose(res.grads, _fd_of_surrogate(obj, tr, X, 1e-6), rtol=1e-6, atol=1e-6)
    # the gradient is that of the steps up to the fall only: truncating the rollout there changes nothing
    k = int(tr.fail_step[0])
    short = MupsObjective(threads=1, sim={"pitch_limit": 0.1}, n_steps=k + 1)
    tr_short = short.rollout(X[:1])
    np.testing.assert_allclose(surrogate_pass(short.model, tr_short, X[:1]).grads[0], res.grads[0], rtol=1e-9, atol=1e-12)


def test_diverged_candidate_is_the_constant_penalty_with_zero_gradient(obj4):
    X = np.array([START_4D, np.ones(4)])
    tr = copy.deepcopy(obj4.rollout(X))
    tr.diverged[1], tr.fail_step[1] = True, 40  # doctored: the evaluation rule reads only the flags
    tr.base[1, 42:] = np.nan  # whatever follows a divergence must not leak into the pass
    res = surrogate_pass(obj4.model, tr, X)
    ev = obj4.evaluation_from(tr)
    assert res.values[1] == ev.fitness[1] == obj4.penalty
    np.testing.assert_array_equal(res.grads[1], 0.0)
    assert np.all(np.isfinite(res.grads[0])) and np.linalg.norm(res.grads[0]) > 0


@pytest.mark.parametrize("contact,srb,torque", [("sim", "model", "surrogate_pd"), ("srb", "original", "surrogate_pd"),
                                                ("sim", "model", "sim_motor")])
def test_autodiff_equals_fd_of_the_same_surrogate_with_the_trajectory_fixed(contact, srb, torque):
    obj = MupsObjective(threads=1, n_steps=60, surrogate={"contact": contact, "srb": srb}, cost={"torque": torque},
                        sim={"gains": "original"} if torque == "sim_motor" else None)
    X = np.array([START_4D, [0.5, 1.1, 0.9, 1.8], [2.1, 0.75, 1.35, 1.9]])
    tr = obj.rollout(X)
    res = surrogate_pass(obj.model, tr, X, detail=True)
    ev = obj.evaluation_from(tr)
    np.testing.assert_allclose(res.values, ev.fitness, rtol=1e-12)
    np.testing.assert_allclose(res.grads, _fd_of_surrogate(obj, tr, X, 1e-6), rtol=1e-6, atol=1e-7)


def test_terms_and_paths_sum_to_the_total(obj4):
    X = np.array([START_4D, [0.5, 1.1, 0.9, 1.8]])
    tr = obj4.rollout(X)
    plain = surrogate_pass(obj4.model, tr, X)
    det = surrogate_pass(obj4.model, tr, X, detail=True)
    np.testing.assert_allclose(det.grads, plain.grads, rtol=1e-10, atol=1e-12)
    assert set(det.grad_terms) == {"heat", "height"}  # the non-zero weights
    np.testing.assert_allclose(sum(det.grad_terms.values()), plain.grads, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(sum(plain.grad_paths.values()), plain.grads, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sum(det.grad_paths.values()), plain.grads, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(det.grad_term_paths["heat/spring"], 0.0)  # heat: the policy's input only


def test_slice_corners_and_4d_start_have_finite_gradients(obj4, slice_obj):
    lo, hi = slice_obj.space.lower, slice_obj.space.upper
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [lo[0], hi[1]], [hi[0], hi[1]]])
    values, grads = slice_obj.surrogate_batch(corners)
    assert np.all(np.isfinite(values)) and np.all(np.isfinite(grads))
    assert np.all(np.linalg.norm(grads, axis=1) > 0)
    r = obj4.surrogate_detailed(START_4D)
    assert np.all(np.isfinite(r.grad)) and r.grad.shape == (4,)


def test_batch_equals_per_design(slice_obj):
    X = np.array([slice_obj.space.x0, [1.0, 1.0], [0.3, 1.15], [2.2, 0.7]])
    values, grads = slice_obj.surrogate_batch(X)
    for p, x in enumerate(X):
        r = slice_obj.surrogate_detailed(x)
        assert r.value == pytest.approx(values[p], rel=1e-12)
        np.testing.assert_allclose(r.grad, grads[p], rtol=1e-10, atol=1e-12)


def test_surrogate_settings_are_validated():
    with pytest.raises(ConfigError, match="surrogate.srb"):
        MupsObjective(threads=1, surrogate={"srb": "urdf"})
    with pytest.raises(ConfigError, match="surrogate.contact"):
        MupsObjective(threads=1, surrogate={"contact": "force"})


def test_srb_model_choice_uses_the_models_mass():
    a = MupsObjective(threads=1)
    b = MupsObjective(threads=1, surrogate={"srb": "original"})
    assert a.srb_params.mass == pytest.approx(1.9498, abs=1e-3) and 0.05 < a.srb_params.pitch_inertia < 0.065
    assert (b.srb_params.mass, b.srb_params.pitch_inertia) == (2.5, 0.05)


@pytest.mark.parametrize("optimizer", ["surge", "gd"])
def test_cli_gradient_optimizers_complete_on_the_slice(tmp_path, optimizer):
    out = tmp_path / optimizer
    res = run_cli([f"optimizer={optimizer}", "objective=mups_slice", "generations=2", "objective.threads=1",
                   f"hydra.run.dir={out}"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0, res.stderr[-3000:]
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"
    gens = pd.read_csv(out / "generations.csv")
    assert len(gens) == 2 and np.all(np.isfinite(gens.grad_norm)) and (gens.grad_norm > 0).all()


def test_gradquality_cli_on_the_slice_writes_rows_and_quartiles(tmp_path):
    out = tmp_path / "gq"
    res = run_cli(["objective=mups_slice", "grid=3", "objective.threads=1", "compare_steps=[0.01,0.02]",
                   f"hydra.run.dir={out}"], cwd=tmp_path, module="surge_bench.gradquality", in_process=True)
    assert res.returncode == 0, res.stderr[-3000:]
    frame = pd.read_csv(out / "gradquality.csv")
    assert len(frame) == 9
    assert {"k_s", "l_0", "x_k_s", "x_l_0", "objective", "cos", "norm_ratio", "cos_heat", "cos_height",
            "cos_path_spring", "cos_path_policy", "cos_height_spring", "cos_h0.01", "agree_h0.02"} <= set(frame.columns)
    np.testing.assert_allclose(frame["agree_h0.02"], 1.0)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kind"] == "gradquality" and summary["fd"]["step"] == 0.02
    assert set(summary["stats"]["cos"]) == {"q25", "median", "q75", "n", "n_nan"}


def test_gradquality_random_designs_on_a_4d_synthetic_objective(tmp_path):
    out = tmp_path / "gq"
    res = run_cli(["objective=sphere", "n_random=5", "step=1e-4", f"hydra.run.dir={out}"], cwd=tmp_path,
                  module="surge_bench.gradquality", in_process=True)
    assert res.returncode == 0, res.stderr[-3000:]
    frame = pd.read_csv(out / "gradquality.csv")
    assert len(frame) == 5
    np.testing.assert_allclose(frame["cos"], 1.0, atol=1e-6)


# ---------------------------------------------------------------- mups_forward (issue 19 §2): the speed term

def _forward(**cost):
    """objective=mups_forward as composed (its forward policy commanded v_des), 60 steps, one thread."""
    from conftest import compose_cfg
    from omegaconf import OmegaConf

    from surge_bench.run import instantiate_plugin

    node = compose_cfg(["objective=mups_forward", "objective.threads=1", "objective.n_steps=60",
                        *(f"objective.cost.{k}={v}" for k, v in cost.items())]).objective
    return instantiate_plugin(OmegaConf.create(OmegaConf.to_container(node)), "objective")


def test_mups_forward_value_equals_evaluate_and_the_speed_term_counts():
    obj = _forward()
    assert obj.cost_settings.w_speed > 0 and obj.cost_settings.v_des == 0.3 and obj.policy.commands == (0.3, 0.0, 0.0)
    X = np.array([START_4D, [0.5, 1.1, 0.9, 1.8]])
    res, ev = obj.surrogate_batch_detailed(X, detail=True)
    np.testing.assert_allclose(res.values, ev.fitness, rtol=1e-12, atol=0)
    assert np.all(np.isfinite(ev.fitness)) and np.all(ev.terms["speed"] > 0)
    np.testing.assert_allclose(res.terms["speed"], ev.terms["speed"], rtol=1e-12)
    assert np.all(np.isfinite(res.grad_terms["speed"])) and np.linalg.norm(res.grad_terms["speed"]) > 0


def test_speed_term_gradient_equals_fd_of_the_surrogate():
    """AD = FD of F(X; X₀) with only the speed term weighted: its SRB ẋ path and its policy path."""
    obj = _forward(w_heat=0.0, w_height=0.0, w_speed=1.0)
    X = np.array([START_4D, [0.5, 1.1, 0.9, 1.8], [2.1, 0.75, 1.35, 1.9]])
    tr = obj.rollout(X)
    res = surrogate_pass(obj.model, tr, X)
    np.testing.assert_allclose(res.values, obj.evaluation_from(tr).fitness, rtol=1e-12)
    assert np.all(np.abs(res.grad_paths["spring"]).sum(1) > 0) and np.all(np.abs(res.grad_paths["policy"]).sum(1) > 0)
    np.testing.assert_allclose(res.grads, _fd_of_surrogate(obj, tr, X, 1e-6), rtol=1e-6, atol=1e-7)


def test_the_pass_runs_on_one_torch_thread_and_gives_the_callers_setting_back(obj4, monkeypatch):
    """OpenMP threads left spinning by a pass slowed the next evaluate by a third (surrogate.torch_single_thread):
    inside the pass torch has one thread, afterwards the caller's count, also when the pass raises."""
    import torch

    from objectives.mups import surrogate as S
    from objectives.mups.torch_threads import torch_single_thread

    seen = []
    real_step = S.srb_step

    def spy(*args, **kwargs):
        seen.append(torch.get_num_threads())
        return real_step(*args, **kwargs)

    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        monkeypatch.setattr(S, "srb_step", spy)
        value = obj4.surrogate_detailed(obj4.space.x0).value
        assert seen == [1] and torch.get_num_threads() == 2
        assert value == pytest.approx(obj4.evaluate(obj4.space.x0[None])[0], rel=1e-12)
        with pytest.raises(RuntimeError, match="inside"):
            with torch_single_thread():
                assert torch.get_num_threads() == 1
                raise RuntimeError("inside")
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
