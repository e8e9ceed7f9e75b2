"""Batched MuJoCo closed loop: determinism, hopping, failure flags and their costs (kept short)."""
from __future__ import annotations

import numpy as np
import pytest

from objectives.mups import constants as C
from objectives.mups.formulas.cost import CostSettings, pd_torque, step_costs
from objectives.mups.objective import MupsObjective
from objectives.mups.policy_api import FunctionPolicy

NOMINAL = np.ones(4)
OTHER = np.array([1.5, 0.9, 1.2, 1.5])


@pytest.fixture(scope="module")
def objective():
    return MupsObjective(threads=1)


def test_same_design_same_fitness_in_any_batch_position_size_and_thread_count(objective):
    alone = objective.evaluate_detailed(NOMINAL[None])
    batch = objective.evaluate_detailed(np.stack([OTHER, OTHER * 0.9, NOMINAL]))
    two_threads = MupsObjective(threads=2).evaluate_detailed(np.stack([NOMINAL, OTHER, OTHER * 0.9]))
    assert alone.fitness[0] == batch.fitness[2] == two_threads.fitness[0]
    assert batch.fitness[0] == two_threads.fitness[1]
    for term, v in alone.terms.items():
        assert v[0] == batch.terms[term][2]


def test_learned_policy_fitness_ignores_batch_order_size_and_threads():
    """The default (learned) policy: a design's fitness is the same bits in any position of any even-sized
    batch and at 1 or 2 threads. The last row of an odd batch and a batch of one differ by rounding only
    (the privileged encoder's latent is one numpy matmul per rollout, and OpenBLAS computes those rows with
    another kernel): within 1e-13 relative."""
    from objectives.mups.learned.policy import LearnedPolicy

    one, two = (MupsObjective(threads=t, policy=LearnedPolicy.from_task, n_steps=40) for t in (1, 2))
    rng = np.random.default_rng(1)
    X = rng.uniform(one.space.lower, one.space.upper, (8, 4))
    ref = one.evaluate(X)
    perm = rng.permutation(8)
    shuffled = np.empty(8)
    shuffled[perm] = one.evaluate(X[perm])
    assert ref.tobytes() == shuffled.tobytes() == two.evaluate(X).tobytes()
    assert ref.tobytes() == one.evaluate(np.vstack([X, X[:2]]))[:8].tobytes()
    odd = one.evaluate(X[:7])
    np.testing.assert_allclose(odd, ref[:7], rtol=1e-13, atol=0)
    np.testing.assert_allclose(one.evaluate(X[3:4]), ref[3:4], rtol=1e-13, atol=0)


def test_short_rollout_is_finite_and_hops(objective):
    objective_short = MupsObjective(threads=1, n_steps=60)
    tr = objective_short.rollout(np.stack([NOMINAL, OTHER]))
    assert not tr.failed.any()
    for arr in (tr.base, tr.base_vel, tr.q, tr.qd, tr.action):
        assert np.isfinite(arr).all()
    assert tr.base.shape == (2, 61, 3) and tr.action.shape == (2, 60, 2) and tr.contact.shape == (2, 61)
    z = tr.base[:, :, 1]
    assert (z.max(axis=1) > 0.45).all()  # it leaves the ground well above standing height (0.278)
    touchdowns = (np.diff(tr.contact, axis=1) > 0).sum(axis=1)
    assert (touchdowns >= 2).all()
    assert (np.abs(tr.base[:, :, 2]).max(axis=1) < 0.5).all()


def test_fall_is_flagged_and_costed_not_raised(objective):
    collapse = FunctionPolicy(lambda obs, design: np.tile([6.0, -6.0], (design.shape[0], 1)), traceable=False)
    tr = objective.simulator.rollout(objective.full_design(np.stack([NOMINAL, OTHER])), collapse)
    assert tr.fell.all() and not tr.diverged.any()
    assert all(r.startswith("fell at step") for r in tr.reason)
    ev = objective.evaluation_from(tr)
    assert ev.flagged.all() and np.isfinite(ev.fitness).all()
    k = tr.fail_step
    assert ev.terms["fall_penalty"] == pytest.approx(objective.fall_penalty_per_step * (tr.n_steps - 1 - k))
    assert ev.fitness == pytest.approx(sum(ev.terms.values()))
    assert (k < 60).all() and (ev.fitness > objective.fall_penalty_per_step * 40).all()  # held by the joint limits, it folds over within 60 steps


def test_diverged_candidate_is_flagged_and_others_unaffected(objective):
    """The rollout of a diverging design (outside the box: ``evaluate`` flags it before any rollout,
    design_check.py) is flagged diverged and penalised by the cost rule; the batch's other row is unaffected."""
    broken = np.array([1.0, 1.0, 0.1, 1.0])  # l_r = 0.01 m: the slider-crank root goes imaginary
    ev = objective.evaluation_from(objective.rollout(np.stack([broken, NOMINAL])))
    assert ev.flagged[0] and "diverged" in ev.reasons[0]
    assert ev.fitness[0] == objective.penalty and np.isfinite(ev.fitness).all()
    assert not ev.flagged[1] and ev.fitness[1] == objective.evaluate_detailed(NOMINAL[None]).fitness[0]
    checked = objective.evaluate_detailed(np.stack([broken, NOMINAL]))
    assert checked.flagged[0] and checked.reasons[0].startswith("outside the box: l_r = 0.01")
    assert checked.fitness[0] == objective.penalty and checked.fitness[1] == ev.fitness[1]


def test_cost_example_from_the_facts():
    tau = pd_torque(np.asarray(C.Q0)[None], np.zeros((1, 2)), np.array([[1.0, -1.0]]), 40.0, 1.0)
    assert np.allclose(tau, [[10.0, -10.0]])
    terms = step_costs(tau[None], np.array([[0.5]]), np.zeros((1, 1)), np.zeros((1, 1, 2)), CostSettings())
    assert terms["heat"][0, 0] == pytest.approx(0.5661, abs=1e-4)
    assert terms["height"][0, 0] == 0.0


def test_simulator_torque_option_and_original_gains():
    obj = MupsObjective(threads=1, n_steps=20, cost={"torque": "sim_motor"}, sim={"gains": "original"})
    assert obj.policy.params.kp == 35.0 and obj.policy.params.kd == 1.5
    tr = obj.rollout(NOMINAL[None])
    assert np.isfinite(obj.evaluation_from(tr).fitness).all()
    assert np.array_equal(obj.motor_torque(tr), tr.tau_motor_sim)


def test_slice_space_and_fixed_values():
    obj = MupsObjective(name="mups_slice", active=["k_s", "l_0"], x0_physical=[8000.0, 0.10], threads=1)
    assert obj.space.names == ("k_s", "l_0")
    assert np.allclose(obj.space.x0, [8000 / 4115, 0.10 / 0.138])
    assert np.allclose(obj.full_design(obj.space.x0[None]), [[8000.0, 0.10, 0.10, 0.02]])
    centre = MupsObjective(active=["k_s", "l_0"], fixed="centre", threads=1)
    assert np.allclose(centre.base_design[2:], [0.11, 0.03])
    x0_4d = MupsObjective(x0_physical=[8000.0, 0.11, 0.13, 0.02], threads=1).space.x0
    assert np.allclose(x0_4d, [1.94411, 0.79710, 1.3, 1.0], atol=1e-5)
