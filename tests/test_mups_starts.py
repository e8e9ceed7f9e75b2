"""The start-averaged MUPS objective (objectives/mups/starts.py): mean over K fixed initial heights."""
from __future__ import annotations

import numpy as np
import pytest

from objectives.mups import constants as C
from objectives.mups.objective import MupsObjective
from objectives.mups.starts import start_offsets
from objectives.space import ConfigError

FALLS_4D = np.array([1.4404269, 1.19754825, 1.3693662, 1.46004514])  # falls (reference policy, single start)


@pytest.fixture(scope="module")
def designs():
    X = np.random.default_rng(3).uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, (3, 4))
    return np.vstack([X, FALLS_4D])


def test_offsets_are_evenly_spaced_and_one_start_is_the_facts_start():
    assert start_offsets(1, 0.01) == (0.0,)
    assert np.allclose(start_offsets(3, 0.01), [-0.01, 0.0, 0.01])
    assert np.allclose(np.diff(start_offsets(5, 0.02)), 0.01)


def test_count_one_is_bit_identical_to_the_default(designs):
    plain = MupsObjective(threads=1).evaluate_detailed(designs)
    one = MupsObjective(threads=1, starts={"count": 1, "height": 0.05}).evaluate_detailed(designs)
    assert np.array_equal(plain.fitness, one.fitness)


def test_fitness_is_the_mean_over_the_starts_and_a_fall_in_one_start_flags(designs):
    K, h = 3, 0.01
    avg = MupsObjective(threads=1, starts={"count": K, "height": h})
    single = MupsObjective(threads=1)
    per_start = []
    for dz in start_offsets(K, h):
        tr = single.simulator.rollout(single.full_design(designs), single.policy, single.n_steps,
                                      np.full(len(designs), dz))
        per_start.append(single.evaluation_from(tr))
    ev = avg.evaluate_detailed(designs)
    assert np.allclose(ev.fitness, np.mean([e.fitness for e in per_start], axis=0), rtol=0, atol=1e-12)
    assert np.array_equal(ev.flagged, np.any([e.flagged for e in per_start], axis=0))
    assert ev.flagged[-1] and "of 3" in ev.reasons[-1]
    # a different start height gives a different rollout: the average is not the single start
    assert not np.allclose(ev.fitness, per_start[1].fitness)
    tr = avg.rollout(designs)
    assert tr.action.shape[0] == K * len(designs)
    dz = tr.base[0::K, 0, 1] - tr.base[1::K, 0, 1]  # after the warm-up step: the starts still differ by ≈ h
    assert np.all((dz < -0.5 * h) & (dz > -1.5 * h))


def test_surrogate_value_is_the_averaged_objective_and_its_gradient_the_mean(designs):
    K = 2
    avg = MupsObjective(threads=1, starts={"count": K, "height": 0.01})
    sp, ev = avg.surrogate_batch_detailed(designs[:2])
    assert np.allclose(sp.values, avg.evaluate(designs[:2]), rtol=0, atol=1e-12)  # state alignment holds
    assert np.allclose(sp.values, ev.fitness, rtol=0, atol=1e-12)
    single = MupsObjective(threads=1)
    from objectives.mups.surrogate import surrogate_pass

    grads = []
    for dz in start_offsets(K, 0.01):
        tr = single.simulator.rollout(single.full_design(designs[:2]), single.policy, single.n_steps, np.full(2, dz))
        grads.append(surrogate_pass(single.model, tr, designs[:2]).grads)
    assert np.allclose(sp.grads, np.mean(grads, axis=0), rtol=1e-10, atol=1e-12)
    assert np.allclose(sum(sp.grad_paths.values()), sp.grads, atol=1e-12)


def test_start_averaged_runs_are_deterministic(designs):
    a = MupsObjective(threads=1, starts={"count": 3, "height": 0.01}).evaluate(designs)
    b = MupsObjective(threads=2, starts={"count": 3, "height": 0.01}).evaluate(designs)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("starts, field", [({"count": 0}, "objective.starts.count"),
                                           ({"count": 2.5}, "objective.starts.count"),
                                           ({"count": 2, "height": -0.1}, "objective.starts.height"),
                                           ({"cnt": 2}, "objective.starts")])
def test_bad_start_settings_name_the_field(starts, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        MupsObjective(threads=1, starts=starts)


def test_heldout_offsets_are_fixed_inside_the_range_and_never_an_optimisation_start():
    from objectives.mups.starts import heldout_offsets, offsets_from

    for starts in ({"count": 1, "height": 0.01}, {"count": 5, "height": 0.02}, None):
        held = heldout_offsets(starts, 8, seed=0)
        h = (starts or {}).get("height", 0.01)
        assert len(set(held)) == 8 and all(-h <= v <= h for v in held)
        assert not set(held) & set(offsets_from(starts))  # held out: none is a start the optimisation used
        assert held == heldout_offsets(starts, 8, seed=0) != heldout_offsets(starts, 8, seed=1)
        assert heldout_offsets(starts, 4, seed=0) == held[:4]  # the first H of a larger H
    with pytest.raises(ConfigError, match="objective.starts.height"):
        heldout_offsets({"count": 1, "height": 0.0}, 8, seed=0)


def test_with_starts_evaluates_from_the_given_offsets_and_leaves_the_objective_alone(designs):
    plain = MupsObjective(threads=1)
    three = MupsObjective(threads=1, starts={"count": 3, "height": 0.01}).evaluate_detailed(designs)
    moved = plain.with_starts(start_offsets(3, 0.01)).evaluate_detailed(designs)
    assert np.array_equal(moved.fitness, three.fitness)
    assert plain.model.starts == (0.0,)
