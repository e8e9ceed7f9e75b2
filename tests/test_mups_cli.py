"""The CLI on the MuJoCo objectives: short studies leave complete records."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg, run_cli

from surge_bench.run import run


@pytest.mark.parametrize("objective, params", [("mups", ["k_s", "l_0", "l_r", "l_c"]), ("mups_slice", ["k_s", "l_0"])])
def test_cli_runs_two_generations_of_cmaes(tmp_path, objective, params):
    out = tmp_path / objective
    res = run_cli(["optimizer=cmaes", f"objective={objective}", "generations=2", "seed=0", f"hydra.run.dir={out}"],
                  cwd=tmp_path, in_process=True)
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["params"] == params and summary["evaluations"] == 32
    pop = pd.read_csv(out / "population.csv")
    assert len(pop) == 32 and {"term_heat", "term_height", "flagged", "reason"} <= set(pop.columns)
    np.testing.assert_allclose(pop[[f"term_{t}" for t in ("heat", "height", "mech", "speed", "fall_penalty")]].sum(axis=1),
                               pop.fitness, rtol=1e-12)
    gens = pd.read_csv(out / "generations.csv")
    assert {f"mean_{p}" for p in params} <= set(gens.columns)
    # physical units: k_s around the 8000 N/m start
    assert 4000 < gens.mean_k_s.iloc[0] < 9100


@pytest.mark.parametrize("optimizer", ["surge_nodecay", "gd", "guided_es"])
def test_gradient_optimizers_run_on_the_4d_problem_unchanged(tmp_path, optimizer):
    summary = run(compose_cfg([f"optimizer={optimizer}", "objective=mups", "generations=2"]), tmp_path)
    assert summary["status"] == "complete" and np.isfinite(summary["final_bsf"])
    gens = pd.read_csv(tmp_path / "generations.csv")
    assert np.all(np.isfinite(gens.grad_norm)) and np.all(gens.grad_norm > 0)
