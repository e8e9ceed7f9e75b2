"""The compiled surrogate pass (objectives/mups/surrogate_adjoint.py) against the torch pass it stands in for.

The torch pass is the reference: its autograd is checked against finite differences of the anchored
surrogate in tests/test_mups_surrogate.py and tests/test_learned_policy.py. Here the compiled pass must give
its value, both paths' gradients and the per-term totals to 1e-11 relative, on designs that stand, fall, clip
their torques or diverge, on every problem it serves; and the same bits whether the rollout kept the actor's
activations or the pass recomputes them (compiled loop or Python loop)."""
from __future__ import annotations

import copy

import numpy as np
import pytest
from conftest import compose_cfg
from omegaconf import OmegaConf

from objectives.mups.acceleration import actor_adjoint
from objectives.mups.learned.policy import LearnedPolicy
from objectives.mups.objective import MupsObjective
from objectives.mups.surrogate import surrogate_pass, torch_pass
from objectives.mups.surrogate_adjoint import _actor_forward, adjoint_pass, supported
from objectives.space import ConfigError
from surge_bench.run import instantiate_plugin

START_4D = np.array([8000.0, 0.11, 0.13, 0.02]) / np.array([4115.0, 0.138, 0.10, 0.02])
FALLS_4D = np.array([1.4404269, 1.19754825, 1.3693662, 1.46004514])  # falls at step 97 with the reference policy


def _learned(**kw) -> MupsObjective:
    return MupsObjective(policy=LearnedPolicy.from_task, threads=1, **kw)


def _composed(*overrides) -> object:
    node = compose_cfg(["objective.threads=1", *overrides]).objective
    return instantiate_plugin(OmegaConf.create(OmegaConf.to_container(node)), "objective")


def _designs(obj, n_random: int = 8, seed: int = 0) -> np.ndarray:
    lo, hi = obj.space.lower, obj.space.upper
    rand = np.random.default_rng(seed).uniform(lo, hi, (n_random, lo.size))
    return np.vstack([obj.space.x0, lo, hi, rand])


def _assert_same_pass(fast, ref, rtol=1e-11):
    """Value, both paths and the per-term totals of two passes, each to rtol relative (per design for the paths)."""
    np.testing.assert_allclose(fast.values, ref.values, rtol=rtol, atol=0)
    for path in ("spring", "policy"):
        a, b = fast.grad_paths[path], ref.grad_paths[path]
        for p in range(b.shape[0]):
            np.testing.assert_allclose(a[p], b[p], rtol=rtol, atol=rtol * np.abs(b[p]).max(), err_msg=f"{path}, design {p}")
    np.testing.assert_allclose(fast.grads, fast.grad_paths["spring"] + fast.grad_paths["policy"], rtol=1e-14, atol=1e-14)
    for term, v in ref.terms.items():
        np.testing.assert_allclose(fast.terms[term], v, rtol=rtol, atol=0, err_msg=term)


@pytest.fixture(scope="module")
def learned4():
    return _learned()


def test_the_compiled_pass_is_the_torch_pass_on_standing_falling_clipped_and_diverged_designs(learned4):
    obj = learned4
    assert supported(obj.model) is None
    X = np.vstack([_designs(obj), START_4D, FALLS_4D])
    tr = copy.deepcopy(obj.rollout(X))
    tr.diverged[3], tr.fail_step[3] = True, 40  # doctored, as tests/test_mups_surrogate.py does
    tr.base[3, 42:] = np.nan  # whatever follows a divergence must not leak into the pass
    # doctored actions: at the ±6 clip (both ends count as inside), beyond it, and PD torques past ±35
    tr.action[4, 10:20] = 6.0
    tr.action[5, 30:40, 1] = -7.5
    tr.action[6, 50:60, 0] = 5.0
    torque = obj.model.heat_torque(tr)[tr.counted]
    assert tr.fell.sum() >= 1 and not tr.fell.all()  # designs that fall and designs that stand
    assert np.sum(np.abs(torque) == 35.0) >= 10  # PD torques at the clip (their gradient is cut there)
    fast, ref = adjoint_pass(obj.model, tr, X), torch_pass(obj.model, tr, X)
    _assert_same_pass(fast, ref)
    assert fast.values[3] == obj.penalty and np.all(fast.grads[3] == 0.0)
    np.testing.assert_allclose(fast.values, obj.evaluation_from(tr).fitness, rtol=1e-12)  # state alignment
    assert np.all(np.abs(fast.grad_paths["policy"]).sum(1)[tr.counted.any(1)] > 0)


def test_a_fall_early_in_the_rollout_counts_only_its_real_steps():
    obj = _learned(sim={"pitch_limit": 0.1}, n_steps=60)
    X = np.array([START_4D, np.ones(4), FALLS_4D])
    tr = obj.rollout(X)
    assert tr.fell.sum() >= 2 and (tr.fail_step[tr.fell] < 50).all()
    _assert_same_pass(adjoint_pass(obj.model, tr, X), torch_pass(obj.model, tr, X))


def test_kept_activations_are_the_kernels_on_the_recorded_steps_and_change_nothing_else(learned4):
    obj = learned4
    X = _designs(obj, 4, seed=1)
    kept, plain = obj._rollout(X, activations=True), obj.rollout(X)
    assert plain.activations is None and kept.activations is not None
    for name, value in vars(plain).items():
        if name != "activations":
            assert np.array_equal(value, getattr(kept, name), equal_nan=True) if isinstance(value, np.ndarray) \
                else value == getattr(kept, name), name
    ad = actor_adjoint(obj.model.policy)
    again = np.zeros_like(kept.activations)
    design = obj.model.physical(X)
    _actor_forward(ad.kernel, plain.base, plain.base_vel, plain.q, plain.qd, plain.action, plain.fail_step,
                   plain.diverged, design, ad.latent_rows(design), np.array(ad.clock(plain.n_steps)),
                   ad.hidden[0], again)
    np.testing.assert_array_equal(again[plain.counted], kept.activations[plain.counted])
    assert adjoint_pass(obj.model, plain, X).diagnostics["action_recompute_max_err"] < 1e-12
    a, b = adjoint_pass(obj.model, kept, X), adjoint_pass(obj.model, plain, X)
    np.testing.assert_array_equal(a.grads, b.grads)
    np.testing.assert_array_equal(a.values, b.values)


def test_after_the_python_loop_the_pass_recomputes_the_activations():
    python = _learned(sim={"compiled": False}, n_steps=60)
    X = _designs(python, 3, seed=2)
    tr = python.rollout(X)
    assert tr.activations is None
    fast = adjoint_pass(python.model, tr, X)
    _assert_same_pass(fast, torch_pass(python.model, tr, X))
    assert fast.diagnostics["action_recompute_max_err"] < 1e-12  # the kernel's actions vs the numpy loop's


@pytest.mark.parametrize("problem", ["objective=mups_slice", "objective=mups_forward", "objective=mups_payload",
                                     "objective=mups starts.count=3"])
def test_every_problem_the_compiled_pass_serves(problem):
    obj = _composed(*problem.split()[:1], *(f"objective.{o}" for o in problem.split()[1:]), "objective.n_steps=60")
    assert supported(obj.model) is None
    X = _designs(obj, 3, seed=3)
    res, ev = obj.surrogate_batch_detailed(X)  # through the rollout that keeps the activations
    ref, _ = obj.surrogate_batch_detailed(X, detail=True)  # detail: the torch pass
    np.testing.assert_allclose(res.values, ev.fitness, rtol=1e-12)
    _assert_same_pass(res, ref)


@pytest.mark.parametrize("override,reason", [
    ({"surrogate": {"compiled": False}}, "compiled is false"),
    ({"surrogate": {"contact": "srb"}}, "contact"),
    ({"cost": {"torque": "sim_motor"}}, "torque"),
    ({"policy": None}, "'reference' policy"),
])
def test_what_the_compiled_pass_does_not_cover_runs_the_torch_pass(override, reason):
    kw = dict(override)
    if "policy" in kw:  # the reference controller (MupsObjective's default), through the Python loop
        obj = MupsObjective(threads=1, n_steps=30, sim={"compiled": False})
    else:
        obj = _learned(n_steps=30, **kw)
    assert reason in supported(obj.model)
    X = np.array([START_4D])
    tr = obj.rollout(X)
    np.testing.assert_array_equal(surrogate_pass(obj.model, tr, X).grads, torch_pass(obj.model, tr, X).grads)


def test_mups_leg_and_detail_run_the_torch_pass():
    leg = _composed("objective=mups_leg", "objective.n_steps=20")
    assert "depends on the design" in supported(leg.model)
    obj = _learned(n_steps=30)
    X = np.array([START_4D])
    tr = obj.rollout(X)
    det = surrogate_pass(obj.model, tr, X, detail=True)
    assert det.grad_terms is not None and det.grad_terms.keys() == {"heat", "height"}
    np.testing.assert_allclose(det.grads, adjoint_pass(obj.model, tr, X).grads, rtol=1e-10)


def test_the_compiled_switch_is_validated():
    with pytest.raises(ConfigError, match="objective.surrogate.compiled: expected true or false"):
        MupsObjective(threads=1, surrogate={"compiled": "yes"})


def test_a_learned_policy_gives_its_adjoint_once_and_none_for_more_design_inputs(learned4):
    ad = actor_adjoint(learned4.model.policy)
    assert ad is actor_adjoint(learned4.model.policy)
    assert list(ad.design_columns) == [9, 10, 11, 12]  # frame.privileged: the design's four slots
    assert actor_adjoint(LearnedPolicy.from_task({}, checkpoint="policy_leg.pt")) is None


def test_an_actor_the_kernel_does_not_take_runs_the_torch_pass():
    import torch

    from objectives.mups.learned.networks import PrivilegedActor

    torch.manual_seed(0)
    actor = PrivilegedActor(34, 2, hidden_dims=(64, 32))  # two hidden layers: the kernel takes three
    obj = MupsObjective(policy=lambda task: LearnedPolicy(actor), threads=1, n_steps=20, sim={"compiled": False})
    assert "no compiled adjoint" in supported(obj.model)
    res, ev = obj.surrogate_batch_detailed(np.array([START_4D]))
    np.testing.assert_allclose(res.values, ev.fitness, rtol=1e-12)
    assert np.all(np.isfinite(res.grads))


def test_a_compiled_pass_numba_cannot_build_is_one_line(learned4, monkeypatch):
    from numba.core.errors import TypingError

    import objectives.mups.surrogate_adjoint as SA

    def broken(*args):
        raise TypingError("No implementation of function for this signature\nmore lines")

    monkeypatch.setattr(SA, "_backward", broken)
    X = np.array([START_4D])
    tr = learned4.rollout(X)
    with pytest.raises(ConfigError, match=r"^objective.surrogate.compiled: the compiled pass could not be built "
                                          r"\(No implementation.*\); objective.surrogate.compiled=false runs the torch"):
        surrogate_pass(learned4.model, tr, X)
