"""The robust score (surge_bench.robustness) and its columns in the analysis: a landscape with a
known step, common random numbers, nothing recorded is replaced, the command line, MUPS, and the
raw-vs-robust ranking of the report."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg
from omegaconf import OmegaConf

from analysis import load, metrics, report
from objectives.base import Evaluation, Objective
from objectives.space import ConfigError, box_space
from surge_bench import robustness
from surge_bench.run import run

STEP_AT, STEP_HEIGHT = 0.5, 1.0


class StepObjective(Objective):
    """f(x) = 0.01 ‖x‖² + 1·[x_0 ≥ 0.5] on [−2, 2]²: a jump of 1 at x_0 = 0.5."""

    name = "step"

    def __init__(self, rng=None, name: str = "step"):
        self.space = box_space(2, -2.0, 2.0, [0.0, 0.0])

    def evaluate_detailed(self, X):
        X = np.atleast_2d(np.asarray(X, dtype=float))
        f = 0.01 * np.sum(X**2, axis=1) + STEP_HEIGHT * (X[:, 0] >= STEP_AT)
        return Evaluation(fitness=f, flagged=np.zeros(len(X), bool))


def write_run(run_dir: Path, objective_cfg: dict, best_x, final_bsf, optimizer="cmaes", seed=0,
              status="complete") -> Path:
    """A run folder as the harness leaves it (only what the robust score reads)."""
    (run_dir / ".hydra").mkdir(parents=True, exist_ok=True)
    OmegaConf.save(OmegaConf.create({"seed": seed, "objective": objective_cfg}), run_dir / ".hydra" / "config.yaml")
    (run_dir / "summary.json").write_text(json.dumps({
        "status": status, "optimizer": optimizer, "objective": objective_cfg.get("name"), "seed": seed,
        "best_x": list(map(float, best_x)), "final_bsf": final_bsf}))
    return run_dir


def save_config(cfg, run_dir: Path) -> None:
    """.hydra/config.yaml as Hydra writes it beside the records (run() alone does not)."""
    (run_dir / ".hydra").mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, run_dir / ".hydra" / "config.yaml")


STEP_CFG = {"_target_": "test_robustness.StepObjective", "name": "step"}


def test_a_point_just_below_a_step_scores_worse_than_its_raw_value(tmp_path):
    below = np.array([STEP_AT - 2e-5, 0.3])  # 0.2 σ below the jump at σ = 1e-4
    far = np.array([-1.0, 0.3])
    f = StepObjective().evaluate(np.stack([below, far]))
    write_run(tmp_path / "below", STEP_CFG, below, float(f[0]))
    write_run(tmp_path / "far", STEP_CFG, far, float(f[1]), seed=1)
    result = robustness.score_runs([tmp_path], k=32, sigma=1e-4, seed=0)
    assert len(result["scored"]) == 2
    key = robustness.settings_key(32, 1e-4, 0)
    b, r = robustness.read_scores(tmp_path / "below")[key], robustness.read_scores(tmp_path / "far")[key]
    assert b["raw"] == pytest.approx(f[0]) and b["raw_matches_record"]
    assert b["mean"] > b["raw"] + 0.3 * STEP_HEIGHT  # about half of the perturbations land on the high side
    assert b["worst"] == pytest.approx(b["raw"] + STEP_HEIGHT, abs=1e-4) and b["std"] > 0.3
    assert abs(r["mean"] - r["raw"]) < 1e-6 and r["std"] < 1e-5  # smooth there: robust = raw
    expected = StepObjective().evaluate(robustness.perturbed_designs(
        StepObjective().space, below, robustness.perturbations(2, 32, 0), 1e-4))
    assert np.array_equal(b["values"], expected) and len(b["values"]) == 32


def test_common_random_numbers_and_nested_draws():
    z = robustness.perturbations(4, 32, 0)
    assert np.array_equal(z, robustness.perturbations(4, 32, 0))
    assert np.array_equal(robustness.perturbations(4, 8, 0), z[:8])  # a larger K extends the same draws
    assert not np.array_equal(robustness.perturbations(4, 32, 1), z)
    space = box_space(4, -2.0, 2.0, [0.0] * 4)
    on_bound = np.array([2.0, 0.0, 0.0, 0.0])
    X = robustness.perturbed_designs(space, on_bound, z, 1e-4)
    assert X.max() <= 2.0 and np.any(X[:, 0] == 2.0)  # projected onto the box


def test_scores_are_kept_added_beside_and_only_recomputed_on_force(tmp_path):
    f = float(StepObjective().evaluate(np.array([[0.1, 0.1]]))[0])
    run_dir = write_run(tmp_path / "r", STEP_CFG, [0.1, 0.1], f)
    write_run(tmp_path / "failed", STEP_CFG, [0.1, 0.1], f, status="failed")
    first = robustness.score_runs([tmp_path], k=4, sigma=1e-4)
    assert len(first["scored"]) == 1 and any("not complete" in why for _, why in first["skipped"])
    stamp = robustness.read_scores(run_dir)[robustness.settings_key(4, 1e-4, 0)]["time"]
    again = robustness.score_runs([tmp_path], k=4, sigma=1e-4)
    assert not again["scored"] and len(again["kept"]) == 1
    robustness.score_runs([tmp_path], k=8, sigma=1e-3)
    scores = robustness.read_scores(run_dir)
    assert set(scores) == {robustness.settings_key(4, 1e-4, 0), robustness.settings_key(8, 1e-3, 0)}
    assert scores[robustness.settings_key(4, 1e-4, 0)]["time"] == stamp
    forced = robustness.score_runs([tmp_path], k=4, sigma=1e-4, force=True)
    assert len(forced["scored"]) == 1 and len(robustness.read_scores(run_dir)) == 2
    write_run(tmp_path / "gone", {"_target_": "test_robustness.NoSuchObjective", "name": "gone"}, [0.1, 0.1], f)
    mixed = robustness.score_runs([tmp_path], k=4, sigma=1e-4)  # an objective that no longer builds
    assert any(p.endswith("gone") and "does not build" in why for p, why in mixed["skipped"])
    assert len(mixed["kept"]) == 1 and not (tmp_path / "gone" / robustness.FILENAME).exists()


def test_settings_are_checked_and_the_cli_says_which(tmp_path, capsys):
    for bad in (dict(k=0, sigma=1e-4), dict(k=4, sigma=0.0), dict(k=4, sigma=float("nan"))):
        with pytest.raises(ConfigError, match="^(k|sigma): must be"):
            robustness.score_runs([tmp_path], **bad)
    assert robustness.main([str(tmp_path), "--k", "0"]) == 2
    assert capsys.readouterr().err.strip() == "surge-bench: config error: k: must be an integer >= 1, got 0"
    assert robustness.main([str(tmp_path / "missing")]) == 2
    assert "RUN_OR_SWEEP_DIRS: not a folder" in capsys.readouterr().err
    assert robustness.main([str(tmp_path)]) == 1  # no runs
    d = robustness.defaults()
    assert (d["k"], d["sigma"], d["seed"]) == (32, 1e-4, 0)


def test_mups_best_design_re_evaluates_to_its_record_and_is_scored(tmp_path):
    cfg = compose_cfg(["optimizer=ng_de", "objective=mups", "objective.threads=1", "generations=2", "seed=0"])
    run_dir = tmp_path / "mups_run"
    summary = run(cfg, run_dir)
    save_config(cfg, run_dir)
    assert robustness.main([str(tmp_path), "--k", "4"]) == 0
    entry = robustness.read_scores(run_dir)[robustness.settings_key(4, 1e-4, 0)]
    # the best candidate, re-evaluated in another batch, gives the recorded BSF bit for bit
    assert entry["raw"] == summary["final_bsf"] and entry["raw_matches_record"]
    assert len(entry["values"]) == 4 and entry["best"] <= entry["mean"] <= entry["worst"]
    assert entry["objective"] == "mups" and np.all(np.isfinite(entry["values"]))


def test_a_record_with_the_old_flat_policy_keys_is_scored_as_it_ran(tmp_path):
    """Runs recorded before the objective/policy group (``policy: reference``, ``policy_params``,
    ``policy_checkpoint``) build again through surge_bench.records.upgrade_objective."""
    from surge_bench.records import upgrade_objective

    cfg = compose_cfg(["optimizer=cmaes", "objective=mups_slice", "objective/policy=reference", "objective.threads=1",
                       "generations=1", "optimizer.popsize=4", "objective.n_steps=20", "seed=0"])
    run_dir = tmp_path / "old_run"
    summary = run(cfg, run_dir)
    old = OmegaConf.to_container(cfg, resolve=True)
    old["objective"].update(policy="reference", policy_params={}, policy_checkpoint=None)
    save_config(OmegaConf.create(old), run_dir)
    assert upgrade_objective({"policy": "learned", "policy_params": {}, "policy_checkpoint": "p.pt"})["policy"] == {
        "_target_": "objectives.mups.learned.policy.LearnedPolicy.from_task", "_partial_": True, "checkpoint": "p.pt"}
    assert robustness.main([str(tmp_path), "--k", "2"]) == 0
    entry = robustness.read_scores(run_dir)[robustness.settings_key(2, 1e-4, 0)]
    assert entry["raw"] == summary["final_bsf"] and entry["raw_matches_record"]


def test_robust_ranking_can_differ_from_the_raw_one():
    runs = pd.DataFrame({"run_id": ["a0", "a1", "b0", "b1"], "objective": "step", "problem": "step",
                         "method": ["cmaes", "cmaes", "ng_de", "ng_de"], "variant": "",
                         "label": ["CMA-ES", "CMA-ES", "ng_de", "ng_de"]})
    finals = pd.DataFrame({"run_id": ["a0", "a1", "b0", "b1"], "final_bsf": [1.0, 1.1, 1.2, 1.3]})
    robust = pd.DataFrame({"run_id": ["a0", "a1", "b0", "b1"], "robust_raw": [1.0, 1.1, 1.2, 1.3],
                           "robust_mean": [1.6, 1.5, 1.2, 1.3], "robust_std": [0.5, 0.4, 0.001, 0.002],
                           "robust_worst": [2.0, 2.1, 1.21, 1.31], "robust_k": 32, "robust_sigma": 1e-4,
                           "robust_raw_matches_record": True})
    s = metrics.robust_summary(runs, finals, robust).set_index("method")
    assert (s.loc["cmaes", "rank_raw"], s.loc["ng_de", "rank_raw"]) == (1, 2)
    assert (s.loc["cmaes", "rank_robust"], s.loc["ng_de", "rank_robust"]) == (2, 1)
    assert s.loc["cmaes", "robust_mean"] == pytest.approx(1.55) and s.loc["cmaes", "excess_mean"] == pytest.approx(0.5)
    assert s.loc["ng_de", "perturbation_std"] == pytest.approx(0.0015) and s.loc["cmaes", "seeds"] == 2
    assert np.isnan(s.loc["cmaes", "p_robust"]) and 0 < s.loc["ng_de", "p_robust"] <= 1


def test_report_shows_the_robust_mean_beside_the_raw_bsf(tmp_path):
    sweep = tmp_path / "sweep"
    for i, (optimizer, seed) in enumerate([("cmaes", 0), ("cmaes", 1), ("ng_de", 0), ("ng_de", 1)]):
        cfg = compose_cfg([f"optimizer={optimizer}", "objective=sphere", f"seed={seed}", "generations=3"])
        run_dir = sweep / str(i)
        run(cfg, run_dir)
        save_config(cfg, run_dir)
    before = report.build([sweep], tmp_path / "r0", n_boot=50)
    assert before.robust.empty and "No robust scores" in (tmp_path / "r0" / "table.md").read_text()
    robustness.score_runs([sweep], k=8, sigma=1e-4)
    rep = report.build([sweep], tmp_path / "r1", n_boot=50, robust={"k": 8, "sigma": 1e-4, "seed": 0})
    md = (tmp_path / "r1" / "table.md").read_text()
    assert "#### Robust score of the best designs, `sphere`" in md and "K = 8 perturbations" in md
    assert "rank (robust)" in md and "\\label{tab:robust_sphere}" in (tmp_path / "r1" / "table.tex").read_text()
    frame = pd.read_csv(tmp_path / "r1" / "robust.csv")
    assert sorted(frame["method"]) == ["cmaes", "ng_de"] and set(frame["seeds"]) == {2}
    assert set(frame["rank_raw"]) == {1.0, 2.0} and (frame["raw_mismatches"] == 0).all()
    scores = load.load_robustness(rep.records.runs, robustness.settings_key(8, 1e-4, 0))
    assert len(scores) == 4
    assert load.load_robustness(rep.records.runs, robustness.settings_key(32, 1e-4, 0)).empty
