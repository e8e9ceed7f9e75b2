"""Suite-level comparison (issue 19 §3): f(x0) in summary.json, the target ladder, runtime ECDF,
ERT, leaderboard and noise floor (analysis/suite.py), and ``+experiment=suite`` end to end."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg
from omegaconf import OmegaConf

from analysis import metrics, suite, suite_table, table
from surge_bench import robustness
from surge_bench.records import Recorder, strip_timing
from surge_bench.run import build, run


def test_f_x0_is_recorded_and_the_records_are_unchanged(tmp_path):
    cfg = compose_cfg(["optimizer=cmaes", "objective=rosenbrock", "seed=2", "generations=3"])
    summary = run(cfg, tmp_path / "run")
    objective, optimizer = build(cfg)
    assert summary["f_x0"] == float(objective.evaluate(objective.space.x0[None])[0]) > summary["final_bsf"]
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["f_x0"] == summary["f_x0"]
    # the same loop without f(x0): generations.csv and population.csv byte for byte (timings aside)
    recorder = Recorder(tmp_path / "plain", objective.space, {})
    for g in range(3):
        recorder.write(g, optimizer.step(objective, g))
    assert strip_timing(tmp_path / "run" / "generations.csv") == strip_timing(tmp_path / "plain" / "generations.csv")
    assert (tmp_path / "run" / "population.csv").read_bytes() == (tmp_path / "plain" / "population.csv").read_bytes()


# ---------------------------------------------------------------- the suite numbers, by hand
# Two problems x two entrants x two seeds, popsize 10, G 2 (evaluations 10, 20). p1 records
# f(x0) = 10; p2 does not (older records): its ladder starts at the median generation-0 BSF.
BSF = {("p1", "cmaes", 0): [6, 2], ("p1", "cmaes", 1): [8, 4],
       ("p1", "random_search", 0): [9, 7], ("p1", "random_search", 1): [11, 9],
       ("p2", "cmaes", 0): [5, 1], ("p2", "cmaes", 1): [3, 3],
       ("p2", "random_search", 0): [4, 4], ("p2", "random_search", 1): [6, 2]}
ROBUST_STD = {("p1", "cmaes", 0): 0.1, ("p1", "cmaes", 1): 0.3, ("p1", "random_search", 0): 0.2}
LABELS = {"cmaes": "CMA-ES", "random_search": "Random search"}


def hand_made(tmp_path, bsf=BSF, generations_planned=2, variant="generations=2"):
    key = robustness.settings_key(**{k: robustness.defaults()[k] for k in ("k", "sigma", "seed")})
    runs, gens = [], []
    for (problem, method, seed), curve in bsf.items():
        run_id = f"{problem}_{method}_s{seed}"
        path = tmp_path / run_id
        path.mkdir()
        summary = {"f_x0": 10.0} if problem == "p1" else {}
        (path / "summary.json").write_text(json.dumps(summary))
        if (problem, method, seed) in ROBUST_STD:
            (path / "robustness.json").write_text(json.dumps({"scores": {key: {"std": ROBUST_STD[problem, method, seed]}}}))
        runs.append(dict(run_id=run_id, path=str(path), method=method, variant=variant,
                         label=f"{LABELS[method]} ({variant})", objective=problem, problem=problem,
                         generations_planned=generations_planned, seed=seed))
        gens += [dict(run_id=run_id, generation=g, bsf=float(b), evaluations=10 * (g + 1)) for g, b in enumerate(curve)]
    return pd.DataFrame(runs), pd.DataFrame(gens), key


def test_ladder_runtimes_ert_ecdf_ranks_and_noise_floor_by_hand(tmp_path):
    runs, gens, key = hand_made(tmp_path)
    s = suite.build(runs, gens, metrics.run_finals(gens), key)
    lad = s.ladder.set_index(["problem", "level"])["target"]
    # p1: f_best 2, f(x0) 10 recorded; p2: f_best 1, f(x0) unrecorded -> median start BSF 4.5
    np.testing.assert_allclose(lad["p1"].sort_index(ascending=False), [10, 4.4, 2.8, 2.24, 2.08])
    np.testing.assert_allclose(lad["p2"].sort_index(ascending=False), [4.5, 2.05, 1.35, 1.105, 1.035])
    assert set(s.ladder[s.ladder.problem == "p2"]["f_x0_source"]) == {"generation-0 BSF (no f_x0 recorded)"}
    # runtimes: p1 CMA-ES seed 1 reaches 10 at 10 evaluations, 4.4 at 20, never 2.8
    h = s.hits.set_index(["run_id", "level"])["evaluations"]
    assert [h["p1_cmaes_s1", lv] for lv in (1.0, 0.3, 0.1)] == [10, 20, np.inf]
    assert [h["p2_random_search_s1", lv] for lv in (1.0, 0.3, 0.1)] == [20, 20, np.inf]
    assert set(s.hits["entrant"]) == {"CMA-ES", "Random search"}  # the budget is not part of the entrant
    # ERT = (evaluations of the successful runs + whole budgets of the others) / successes
    e = s.ert.set_index(["problem", "entrant", "level"])
    assert e.loc[("p1", "CMA-ES", 1.0), "ert"] == 10 and e.loc[("p1", "CMA-ES", 0.3), "ert"] == 20
    assert e.loc[("p1", "CMA-ES", 0.1), "ert"] == 40 and e.loc[("p1", "CMA-ES", 0.1), "successes"] == 1
    assert e.loc[("p1", "Random search", 1.0), "ert"] == 15
    assert e.loc[("p1", "Random search", 0.3), "ert"] == np.inf
    # ECDF: p1 CMA-ES 2/10 pairs at 10 and 7/10 at 20, p2 1/10 and 6/10; the suite averages the problems
    ecdf = suite.ecdf(s.hits).set_index(["entrant", "evaluations"])["fraction"]
    assert ecdf["CMA-ES"].to_dict() == pytest.approx({10.0: 0.15, 20.0: 0.65})
    assert ecdf["Random search"].to_dict() == pytest.approx({10.0: 0.1, 20.0: 0.25})
    p1 = suite.ecdf(s.hits, "p1").set_index(["entrant", "evaluations"])["fraction"]
    assert p1["CMA-ES"].to_dict() == pytest.approx({10.0: 0.2, 20.0: 0.7})
    # ranks of the mean final BSF per cell, the leaderboard, no wins with 2 seeds (p >= 1/3)
    r = s.ranks.set_index(["cell", "entrant"])
    assert r.loc[("p1, G 2", "Random search"), "delta"] == 5 and r.loc[("p2, G 2", "Random search"), "delta"] == 1
    raw = [metrics.rank_sum_p([2, 4], [7, 9]), metrics.rank_sum_p([1, 3], [4, 2])]  # one pair per cell
    assert raw[0] == pytest.approx(2 / 6)  # fully apart, 2 vs 2 seeds: the smallest p there is
    assert r.loc[("p1, G 2", "Random search"), "p_bh_vs_best"] == pytest.approx(metrics.bh_adjust(raw)[0])
    board = s.leaderboard.set_index("entrant")
    assert board.loc["CMA-ES", "mean_rank"] == 1 and board.loc["Random search", "mean_rank"] == 2
    assert board["won"].sum() == 0
    # noise floor: median robustness std of p1's scored runs; p2 has none
    assert s.noise["p1"] == pytest.approx(0.2) and np.isnan(s.noise["p2"])
    md = suite_table.to_markdown(s)
    bh = table.fmt_p(metrics.bh_adjust(raw)[0])
    assert f"| Random search | 2 | 8.000 ± 1.4 | 2 | 5.000 | 0.2000 | 25 | {bh} | — |" in md
    assert f"| Random search | 2 | 3.000 ± 1.4 | 2 | 1.000 | n/a | — | {bh} | — |" in md
    assert f"| CMA-ES | 2 | 3.000 ± 1.4 | 1 | 0 | 0.2000 | 0 | — | {bh} |" in md  # vs the random-search floor
    assert "| CMA-ES | 10 (2/2) | 20 (2/2) | 40 (1/2) | 40 (1/2) | 40 (1/2) |" in md


def test_the_budget_is_not_part_of_the_entrant():
    assert suite.suite_variant("generations=10, optimizer.generations=10") == ""  # surge: both keys, in full
    assert suite.suite_variant("eta0=0.3, generations=50") == "eta0=0.3"
    assert suite.suite_variant("") == "" and suite.suite_variant("eta0=0.3") == "eta0=0.3"


@pytest.mark.parametrize("p2_random_search, wins", [
    ([1, 2, 3, 4], {"CMA-ES": "p1, G 2", "Random search": "p2, G 2"}),  # both cells apart: BH p 0.029 each
    ([4, 6, 8, 10], {"CMA-ES": "", "Random search": ""}),  # p1 raw p 0.029 < 0.05, BH over 2 pairs 0.057
])
def test_a_cell_is_won_only_at_bh_adjusted_p_below_alpha(tmp_path, p2_random_search, wins):
    bsf = {("p1", "cmaes", s): [9, 1 + 0.1 * s] for s in range(4)}
    bsf.update({("p1", "random_search", s): [9, 5 + s] for s in range(4)})
    bsf.update({("p2", "cmaes", s): [9, 5 + s] for s in range(4)})
    bsf.update({("p2", "random_search", s): [9, v] for s, v in enumerate(p2_random_search)})
    runs, gens, key = hand_made(tmp_path, bsf, variant="")
    s = suite.build(runs, gens, metrics.run_finals(gens), key)
    raw = [metrics.rank_sum_p([1, 1.1, 1.2, 1.3], [5, 6, 7, 8]), metrics.rank_sum_p([5, 6, 7, 8], p2_random_search)]
    assert raw[0] == pytest.approx(2 / 70)  # 4 vs 4 seeds fully apart: 2 / C(8, 4)
    p = s.ranks.set_index(["cell", "entrant"])["p_bh_vs_best"]
    assert p["p1, G 2", "Random search"] == pytest.approx(metrics.bh_adjust(raw)[0])
    board = s.leaderboard.set_index("entrant")
    assert board["won_cells"].to_dict() == wins
    assert board["won"].to_dict() == {e: int(bool(c)) for e, c in wins.items()}


# ---------------------------------------------------------------- +experiment=suite end to end


def test_the_suite_preset_sweeps_problems_budgets_methods_and_seeds():
    from conftest import CONF
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(config_name="config", overrides=["+experiment=suite"], return_hydra_config=True)
    params = cfg.hydra.sweeper.params
    assert params.objective.split(",") == ["mups", "mups_slice", "mups_forward", "mups_payload", "mups_leg"]
    assert params.generations.split(",") == ["10", "50"]
    assert params.optimizer.split(",") == ["cmaes", "surge", "surge_nodecay", "gd", "guided_es", "ng_de", "ng_ngopt",
                                           "random_search"]
    assert params.seed == "range(10)" and "experiments/suite" in cfg.hydra.sweep.dir


def test_tiny_suite_through_the_cli_then_the_analysis(tmp_path):
    from conftest import run_cli

    from analysis.__main__ import main as analysis_main

    sweep = tmp_path / "sweep"
    res = run_cli(["-m", "+experiment=suite", "objective=sphere,rosenbrock", "optimizer=cmaes,random_search",
                   "seed=0,1", "generations=3", f"hydra.sweep.dir={sweep}", "hydra/launcher=basic"], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    dirs = sorted(p.parent for p in sweep.glob("*/summary.json"))
    assert len(dirs) == 8 and all("_G3_" in d.name for d in dirs)
    assert robustness.main([str(sweep), "--k", "4"]) == 0  # the noise floor at the optima
    report = tmp_path / "report"
    assert analysis_main([str(sweep), "--out", str(report), "--bootstrap", "100", "--robust-k", "4"]) == 0

    # recompute everything from the records, independently of analysis/suite.py
    runs = []
    for d in dirs:
        s = json.loads((d / "summary.json").read_text())
        g = pd.read_csv(d / "generations.csv")
        robust_std = next(iter(json.loads((d / "robustness.json").read_text())["scores"].values()))["std"]
        runs.append(dict(path=str(d), problem=s["objective"], method=s["optimizer"], f_x0=s["f_x0"],
                         final=s["final_bsf"], bsf=g["bsf"].to_numpy(), evals=g["evaluations"].to_numpy(),
                         robust_std=robust_std))
    runs = pd.DataFrame(runs)
    x0 = {"sphere": 4.0, "rosenbrock": 3.0}  # f(x0) of conf/objective: sphere 4 · 1², rosenbrock 3 · 1 (x0 = 0)
    assert all(runs["f_x0"] == runs["problem"].map(x0))
    targets = pd.read_csv(report / "suite_targets.csv")
    assert len(targets) == 8 * 5
    ert = pd.read_csv(report / "suite_ert.csv").set_index(["problem", "entrant", "level"])
    ecdf = pd.read_csv(report / "suite_ecdf.csv")
    label = {"cmaes": "CMA-ES", "random_search": "Random search"}
    reached_fraction = {}
    for problem, part in runs.groupby("problem"):
        best = part["final"].min()
        for level in (1.0, 0.3, 0.1, 0.03, 0.01):
            target = best + level * (x0[problem] - best)
            got = targets[(targets.problem == problem) & (targets.level == level)]
            np.testing.assert_allclose(got["target"], target, rtol=1e-12)
            for method, runs_m in part.groupby("method"):
                hit = [r.evals[np.argmax(r.bsf <= target)] if (r.bsf <= target).any() else np.inf
                       for r in runs_m.itertuples()]
                spent = sum(h if np.isfinite(h) else r.evals[-1] for h, r in zip(hit, runs_m.itertuples()))
                succ = int(np.isfinite(hit).sum())
                row = ert.loc[(problem, label[method], level)]
                assert row["successes"] == succ and row["runs"] == 2
                assert row["ert"] == (spent / succ if succ else np.inf)
                reached_fraction.setdefault((method, problem), []).extend(np.isfinite(hit))
    for method in ("cmaes", "random_search"):
        final = ecdf[(ecdf.scope == "suite") & (ecdf.entrant == label[method])]["fraction"].max()
        expected = np.mean([np.mean(reached_fraction[method, p]) for p in x0])  # each problem weighs 1/2
        assert final == pytest.approx(expected) or (expected == 0 and np.isnan(final))
    # leaderboard: per problem rank of the mean final BSF, averaged
    means = runs.groupby(["problem", "method"])["final"].mean().unstack()
    mean_rank = means.rank(axis=1).mean()
    board = pd.read_csv(report / "suite_leaderboard.csv").set_index("entrant")
    for method in ("cmaes", "random_search"):
        assert board.loc[label[method], "mean_rank"] == pytest.approx(mean_rank[method])
        assert board.loc[label[method], "won"] == 0  # 2 seeds: p >= 1/3, nothing can be won
    # the noise floor beside every difference: the median robustness std of the problem's runs
    ranks = pd.read_csv(report / "suite_ranks.csv")
    floor = runs.groupby("problem")["robust_std"].median()
    np.testing.assert_allclose(ranks["noise_floor"], ranks["problem"].map(floor), rtol=1e-12)
    assert (floor > 0).all()
    md = (report / "suite_table.md").read_text()
    assert "### sphere, G 3: ERT in evaluations" in md and "| n/a |" not in md
    for stem in ("suite_ecdf", "suite_ecdf_sphere", "suite_ecdf_rosenbrock"):
        assert (report / f"{stem}.png").stat().st_size > 0
    html = (report / "index.html").read_text()
    assert 'id="suite"' in html and "Leaderboard" in html


# ---------------------------------------------------------------- issue 34: the suite protocol

def _sphere_runs(tmp_path, optimizers=("cmaes", "random_search"), seeds=(0, 1), generations=3):
    dirs = []
    for o in optimizers:
        for s in seeds:
            cfg = compose_cfg([f"optimizer={o}", "objective=sphere", f"seed={s}", f"generations={generations}"])
            run(cfg, tmp_path / f"{o}_s{s}")
            (tmp_path / f"{o}_s{s}" / ".hydra").mkdir()
            OmegaConf.save(cfg, tmp_path / f"{o}_s{s}" / ".hydra" / "config.yaml", resolve=True)
            dirs.append(tmp_path / f"{o}_s{s}")
    return dirs


def test_references_hold_the_best_run_its_design_and_the_measured_resolution(tmp_path):
    from analysis import references

    _sphere_runs(tmp_path / "runs")
    refs = references.build([tmp_path / "runs"], k=8, sigma=1e-3, seed=0, command="cmd", include_known=True)
    assert list(refs["problem"]) == ["sphere"] and list(refs.columns) == references.COLUMNS
    row = refs.iloc[0]
    finals = {d.name: json.loads((d / "summary.json").read_text()) for d in (tmp_path / "runs").iterdir()}
    best = min(finals, key=lambda n: finals[n]["final_bsf"])
    assert row["f_ref"] == finals[best]["final_bsf"] == row["f_ref_reevaluated"] and row["run"].endswith(best)
    assert json.loads(row["design"]) == finals[best]["best_design"] and row["runs"] == 4
    assert row["commits"] == finals[best]["git_commit"] and row["f_x0"] == 4.0
    x = np.asarray(finals[best]["best_x"])  # sphere: sum of squares (lower 0, upper box of conf/objective)
    objective, _ = build(compose_cfg(["objective=sphere"]))
    z = robustness.perturbations(x.size, 8, 0)
    f = objective.evaluate(robustness.perturbed_designs(objective.space, x, z, 1e-3))
    assert row["resolution"] == pytest.approx(np.std(f, ddof=1), rel=1e-12)
    # the known-optimum problems need no row by default (their targets are COCO's f_opt + 10^k)
    assert references.build([tmp_path / "runs"], k=8, sigma=1e-3, seed=0, command="cmd").empty
    assert references.main([str(tmp_path / "nope"), "--out", str(tmp_path / "r.csv")]) == 2
