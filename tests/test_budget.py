"""``budget`` in objective evaluations (surge_bench/budget.py): every method spends at most B and
more than B minus one generation, GD takes B steps, the records are those of the generations the
budget buys, and no budget changes nothing."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg
from omegaconf import OmegaConf

from surge_bench.records import Recorder, strip_timing
from surge_bench.run import build, run
from surge_bench.run_dir import config_hash

# method -> evaluations per generation at the default popsize 16 (candidates + surrogate rollouts)
PER_GENERATION = {"cmaes": 16, "surge": 17, "surge_nodecay": 17, "gd": 1, "guided_es": 17, "random_search": 16,
                  "ng_de": 16}


@pytest.mark.parametrize("method", sorted(PER_GENERATION))
@pytest.mark.parametrize("budget", [40, 51])
def test_every_method_spends_at_most_the_budget_and_less_than_one_generation_fewer(method, budget, tmp_path):
    summary = run(compose_cfg([f"optimizer={method}", "objective=sphere", "seed=1", f"budget={budget}"]), tmp_path)
    per = PER_GENERATION[method]
    gens = pd.read_csv(tmp_path / "generations.csv")
    spent = int(gens["evaluations"].iloc[-1])
    assert budget - per < spent <= budget
    assert spent == summary["evaluations"] == per * summary["generations_done"]
    assert summary["generations"] == summary["generations_done"] == budget // per == len(gens)
    assert summary["budget"] == budget and summary["config"]["generations"] == budget // per
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["budget"] == budget and on_disk["evaluations"] == spent
    assert (gens["evaluations"].diff().dropna() == per).all()


def test_gd_takes_as_many_steps_as_the_budget_affords(tmp_path):
    summary = run(compose_cfg(["optimizer=gd", "objective=sphere", "budget=37"]), tmp_path)
    pop = pd.read_csv(tmp_path / "population.csv")
    assert summary["generations_done"] == summary["evaluations"] == 37 == len(pop)


def test_the_surge_schedule_spans_the_generations_the_budget_buys():
    cfg = compose_cfg(["optimizer=surge", "objective=sphere", "budget=170"])
    _, optimizer = build(cfg)
    assert cfg.generations == optimizer.generations == 10


@pytest.mark.parametrize("method", ["surge", "gd", "cmaes"])
def test_a_budget_run_records_what_the_generations_it_buys_record(method, tmp_path):
    run(compose_cfg([f"optimizer={method}", "objective=rosenbrock", "seed=3", "budget=60"]), tmp_path / "budget")
    generations = 60 // PER_GENERATION[method]
    run(compose_cfg([f"optimizer={method}", "objective=rosenbrock", "seed=3", f"generations={generations}"]),
        tmp_path / "plain")
    assert strip_timing(tmp_path / "budget" / "generations.csv") == strip_timing(tmp_path / "plain" / "generations.csv")
    assert (tmp_path / "budget" / "population.csv").read_bytes() == (tmp_path / "plain" / "population.csv").read_bytes()


def test_no_budget_keeps_the_config_hash_and_the_generations(tmp_path):
    cfg = compose_cfg(["optimizer=cmaes", "objective=sphere", "generations=3"])
    without_key = OmegaConf.to_container(cfg, resolve=True)
    del without_key["budget"]
    assert config_hash(cfg) == config_hash(without_key)  # resume still matches runs recorded before the key
    summary = run(cfg, tmp_path)
    assert summary["budget"] is None and summary["generations_done"] == 3 and summary["evaluations"] == 48


@pytest.mark.parametrize("method", ["surge", "guided_es", "gd", "cmaes"])
def test_the_population_evaluation_index_is_the_order_of_evaluation(method, tmp_path):
    """docs/records.md: row (g, index) is evaluation evaluations[g] - rows(g) + index + 1, the
    surrogate rollouts (no row) counted; checked against the order the objective saw its points."""
    objective, optimizer = build(compose_cfg([f"optimizer={method}", "objective=sphere", "budget=60"]))
    seen = []

    class Logged(type(objective)):  # the real objective, which notes each point it is asked for
        def evaluate_detailed(self, X):
            seen.extend(np.array(X, dtype=float))
            return super().evaluate_detailed(X)

    objective.__class__ = Logged
    recorder = Recorder(tmp_path, objective.space, {})
    for g in range(60 // PER_GENERATION[method]):
        recorder.write(g, optimizer.step(objective, g))
    pop = pd.read_csv(tmp_path / "population.csv")
    evals = pd.read_csv(tmp_path / "generations.csv")["evaluations"].to_numpy()
    rows = pop.groupby("generation")["index"].transform("size").to_numpy()
    index = evals[pop["generation"]] - rows + pop["index"].to_numpy() + 1
    assert len(seen) == evals[-1]
    x = pop[[f"x_{p}" for p in objective.space.names]].to_numpy()
    np.testing.assert_array_equal(np.stack(seen)[index - 1], x)


@pytest.mark.parametrize("objective", ["sphere", "rosenbrock"])
def test_lq_cmaes_spends_the_budget_in_true_evaluations_not_in_generations(objective, tmp_path):
    """lq-CMA-ES evaluates 1 to popsize members per generation: the budget stops it before a generation
    that could overrun B, so it spends B - 15 to B like the others, not (B // 16) generations' worth."""
    budget = 160
    summary = run(compose_cfg(["optimizer=lq_cmaes", f"objective={objective}", "seed=3", f"budget={budget}"]), tmp_path)
    gens = pd.read_csv(tmp_path / "generations.csv")
    pop = pd.read_csv(tmp_path / "population.csv")
    spent = int(gens["evaluations"].iloc[-1])
    assert budget - 16 < spent <= budget and spent == summary["evaluations"] == len(pop)
    assert len(gens) > budget // 16 and (gens["lq_true_evaluations"] < 16).any()  # fewer than 16 per generation
    assert summary["status"] == "complete" and summary["generations"] == summary["generations_done"] == len(gens)
