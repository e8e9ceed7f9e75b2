"""Scoring what gets built (surge_bench.recommendation via python -m surge_bench.robustness --tolerance): the
best design and final mean under a manufacturing tolerance with common draws, K >= 32, a method without a
mean, held-out MUPS starts that the optimisation never used, and recommendation.json on disk."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg, run_cli
from omegaconf import OmegaConf
from test_robustness import save_config, write_run

from objectives.mups.starts import heldout_offsets
from surge_bench import recommendation, robustness
from surge_bench.run import instantiate_plugin, run


@pytest.fixture(scope="module")
def sphere_runs(tmp_path_factory) -> Path:
    """CMA-ES seeds 0 and 1 and random search on the sphere, 3 generations each."""
    root = tmp_path_factory.mktemp("rec_runs")
    for optimizer, seed in (("cmaes", 0), ("cmaes", 1), ("random_search", 0)):
        cfg = compose_cfg([f"optimizer={optimizer}", "objective=sphere", "generations=3", f"seed={seed}"])
        run(cfg, root / f"{optimizer}_{seed}")
        save_config(cfg, root / f"{optimizer}_{seed}")
    return root


def score(args, cwd):
    return run_cli(args, cwd, module="surge_bench.robustness", in_process=True)


def test_common_draws_default_k_and_a_run_without_a_mean(sphere_runs, tmp_path):
    res = score([str(sphere_runs), "--tolerance", "0.01"], tmp_path)  # --draws left out: the protocol's 32
    assert res.returncode == 0, res.stderr
    assert "3 runs scored" in res.stdout and "random_search has no mean of its own" in res.stdout
    cfg = compose_cfg(["objective=sphere"])
    objective = instantiate_plugin(cfg.objective, "objective", rng=np.random.default_rng(0))
    z = robustness.perturbations(objective.space.dim, 32, 0)
    for name in ("cmaes_0", "cmaes_1", "random_search_0"):
        doc = json.loads((sphere_runs / name / recommendation.FILENAME).read_text())
        summary = json.loads((sphere_runs / name / "summary.json").read_text())
        assert doc["kind"] == "recommendation" and doc["draws"] == 32 and doc["tolerance"] == 0.01
        best = doc["best"]
        assert best["f_nominal"] == summary["final_bsf"] == best["f_recorded"] and best["nominal_matches_record"]
        assert best["design"] == summary["best_design"]
        # the same 32 draws for every run of the problem: f at Π(x + 0.01 z_k) with z from the seed alone
        want = objective.evaluate_detailed(robustness.perturbed_designs(objective.space, best["x"], z, 0.01)).fitness
        np.testing.assert_array_equal(best["f_tolerance_values"], want)
        assert best["f_tolerance_mean"] == pytest.approx(np.mean(want), rel=1e-12)
        assert best["f_tolerance_std"] == pytest.approx(np.std(want, ddof=1), rel=1e-12)
        assert best["f_heldout_mean"] is None and doc["heldout_missing"] == "objective sphere has no start states"
        if name.startswith("random_search"):
            assert doc["mean"] is None and "has no mean" in doc["mean_missing"]
            continue
        gens = pd.read_csv(sphere_runs / name / "generations.csv")
        mean_x = gens[[f"x_mean_x{i}" for i in range(4)]].iloc[-1].to_numpy()
        np.testing.assert_array_equal(doc["mean"]["x"], mean_x)  # the final generation's sampling mean
        assert doc["mean"]["f_nominal"] == objective.evaluate_detailed(mean_x[None]).fitness[0]
        assert doc["mean_missing"] is None
    again = score([str(sphere_runs), "--tolerance", "0.01"], tmp_path)
    assert again.returncode == 0 and "0 runs scored, 3 already had recommendation.json" in again.stdout


@pytest.mark.parametrize("args, needle", [
    (["--draws", "31"], "draws: must be an integer >= 32"),
    (["--tolerance", "0"], "tolerance: must be a fraction of the nominal in (0, 1)"),
    (["--tolerance", "1.5"], "tolerance: must be a fraction"),
    (["--heldout-starts", "-1"], "heldout_starts: must be an integer >= 0"),
])
def test_settings_out_of_range_are_one_line_and_exit_2(sphere_runs, tmp_path, args, needle):
    full = [str(sphere_runs), *(["--tolerance", "0.01"] if "--tolerance" not in args else []), *args, "--force"]
    res = score(full, tmp_path)
    assert res.returncode == 2 and res.stderr.strip().count("\n") == 0 and needle in res.stderr, res.stderr


def test_mups_recommendation_from_heldout_starts_the_optimisation_never_used(tmp_path):
    cfg = compose_cfg(["objective=mups_slice", "objective/policy=reference", "objective.threads=1",
                      "objective.sim.compiled=false"])  # the Python loop: no compile in a short test
    objective_cfg = OmegaConf.to_container(cfg.objective, resolve=True)
    objective = instantiate_plugin(cfg.objective, "objective", rng=np.random.default_rng(0))
    x = objective.space.x0 * np.array([0.97, 1.02])
    f = float(objective.evaluate_detailed(x[None]).fitness[0])
    run_dir = write_run(tmp_path / "mups", objective_cfg, x, f, optimizer="cmaes")
    res = score([str(run_dir), "--tolerance", "0.01", "--heldout-starts", "4"], tmp_path)
    assert res.returncode == 0, res.stderr
    doc = json.loads((run_dir / recommendation.FILENAME).read_text())
    held = doc["heldout_starts"]
    assert held == list(heldout_offsets(objective_cfg["starts"], 4, 0)) and 0.0 not in held  # the run's start: 0
    assert all(abs(v) <= objective_cfg["starts"]["height"] for v in held)
    want = [objective.with_starts((v,)).evaluate_detailed(x[None]).fitness[0] for v in held]
    best = doc["best"]
    assert best["f_heldout_values"] == want and best["f_heldout_mean"] == pytest.approx(np.mean(want), rel=1e-12)
    assert best["f_nominal"] == f and best["nominal_matches_record"]
    assert best["design"] == pytest.approx(dict(zip(objective.space.names, x * objective.space.nominal)))
    assert len(best["f_tolerance_values"]) == 32 and doc["mean"] is None  # this record has no generations.csv


def test_the_analysis_reads_the_scores_back(sphere_runs, tmp_path):
    from analysis import load

    assert score([str(sphere_runs), "--tolerance", "0.01"], tmp_path).returncode == 0
    records = load.load([sphere_runs])
    frame = load.load_recommendations(records.runs).set_index("run_id")
    assert len(frame) == 3 and set(frame["draws"]) == {32} and set(frame["n_heldout"]) == {0}
    for run_id, path in zip(records.runs["run_id"], records.runs["path"]):
        doc = json.loads((Path(path) / recommendation.FILENAME).read_text())
        assert frame.loc[run_id, "best_f_tolerance_mean"] == doc["best"]["f_tolerance_mean"]
        assert np.isnan(frame.loc[run_id, "best_f_heldout_mean"])
        assert np.isnan(frame.loc[run_id, "mean_f_nominal"]) == (doc["mean"] is None)
