"""random_search (optimizers/random_search.py): uniform in the box (finite by DesignSpace), blind to fitness, the same
budget accounting as every other optimizer, deterministic per seed."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg
from scipy import stats

from objectives.base import Evaluation
from objectives.space import box_space
from optimizers.random_search import RandomSearch
from surge_bench.run import run

SPACE = box_space(3, [-1.0, 0.0, 2.0], [1.0, 5.0, 2.5], [0.0, 1.0, 2.2])


class Fixed:
    """An objective with a given fitness function on SPACE."""

    has_surrogate, name = False, "fixed"

    def __init__(self, f):
        self.space, self.f = SPACE, f

    def evaluate_detailed(self, X):
        return Evaluation(self.f(X), None)


def candidates(seed: int, f, generations: int = 40) -> np.ndarray:
    opt, obj = RandomSearch(SPACE, np.random.default_rng(seed), popsize=8), Fixed(f)
    return np.concatenate([opt.step(obj, g).candidates for g in range(generations)])


def test_uniform_in_the_box_and_blind_to_fitness():
    X = candidates(0, lambda X: (X ** 2).sum(1), generations=200)
    assert np.all(X >= SPACE.lower) and np.all(X <= SPACE.upper)
    for j in range(SPACE.dim):  # each axis is U[lower, upper] (Kolmogorov–Smirnov, 1600 draws)
        width = SPACE.upper[j] - SPACE.lower[j]
        assert stats.kstest(X[:, j], "uniform", args=(SPACE.lower[j], width)).pvalue > 1e-3
    # another fitness, the same seed: the same draws (nothing is learned from the values)
    np.testing.assert_array_equal(X, candidates(0, lambda X: -np.abs(X).sum(1), generations=200))


def test_deterministic_per_seed():
    f = lambda X: X.sum(1)  # noqa: E731
    np.testing.assert_array_equal(candidates(3, f), candidates(3, f))
    assert not np.array_equal(candidates(3, f), candidates(4, f))


def test_record_mean_and_sigma_describe_the_sampling_distribution():
    gen = RandomSearch(SPACE, np.random.default_rng(0), popsize=4).step(Fixed(lambda X: X.sum(1)), 0)
    np.testing.assert_allclose(gen.mean, (SPACE.lower + SPACE.upper) / 2)
    assert gen.sigma == pytest.approx(np.sqrt(np.mean(((SPACE.upper - SPACE.lower) / np.sqrt(12)) ** 2)))
    assert gen.evaluations == 4


def test_same_budget_as_cmaes_through_the_harness(tmp_path):
    summaries = {}
    for method in ("random_search", "cmaes"):
        cfg = compose_cfg([f"optimizer={method}", "objective=sphere", "seed=1", "generations=3"])
        summaries[method] = run(cfg, tmp_path / method)
        gens = pd.read_csv(tmp_path / method / "generations.csv")
        assert list(gens["evaluations"]) == [16, 32, 48]
    rs = json.loads((tmp_path / "random_search" / "summary.json").read_text())
    assert rs["status"] == "complete" and rs["evaluations"] == summaries["cmaes"]["evaluations"] == 48
    assert rs["display"] == {"label": "Random search", "colour": "#000000", "order": 90}

