"""Suite-level comparison (issue 19 §3): f(x0) in summary.json, the target ladder, runtime ECDF,
ERT, leaderboard and noise floor (analysis/suite.py), and ``+experiment=suite`` end to end."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg
from omegaconf import OmegaConf

from analysis import metrics, suite, suite_stats, suite_table, suite_targets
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
# Two problems x two entrants x two seeds, two candidates per generation, G 2 (evaluations 2, 4).
# p1 has no known optimum: its targets come from the reference frame (f_ref 1, f(x0) 10,
# resolution 0.01); p2 has f_opt 0: COCO's 10^k.
POP = {("p1", "cmaes", 0): [[6, 9], [3, 2]], ("p1", "cmaes", 1): [[8, 12], [4, 5]],
       ("p1", "random_search", 0): [[9, 11], [7, 8]], ("p1", "random_search", 1): [[11, 12], [9, 9.5]],
       ("p2", "cmaes", 0): [[5, 0.5], [1e-3, 2]], ("p2", "cmaes", 1): [[3, 4], [3, 3]],
       ("p2", "random_search", 0): [[4, 5], [4, 6]], ("p2", "random_search", 1): [[6, 7], [2, 3]]}
ROBUST_STD = {("p1", "cmaes", 0): 0.1, ("p1", "cmaes", 1): 0.3, ("p1", "random_search", 0): 0.2}
LABELS = {"cmaes": "CMA-ES", "random_search": "Random search", "gd": "GD"}
REFS = pd.DataFrame([dict(problem="p1", f_ref=1.0, f_x0=10.0, resolution=0.01)]).set_index("problem")


def hand_made(tmp_path, pop=POP, variant="generations=2", budget=None, extra_evals=0):
    """Runs, generations and population frames of ``pop`` ({(problem, method, seed): [[f, ...] per
    generation]}); ``extra_evals``: evaluations per generation that population.csv does not list."""
    key = robustness.settings_key(**{k: robustness.defaults()[k] for k in ("k", "sigma", "seed")})
    runs, gens, pops = [], [], []
    for (problem, method, seed), curve in pop.items():
        run_id = f"{problem}_{method}_s{seed}"
        path = tmp_path / run_id
        path.mkdir(parents=True, exist_ok=True)
        summary = {"f_x0": 10.0} if problem == "p1" else {}
        if budget is not None:
            summary["budget"] = budget
        (path / "summary.json").write_text(json.dumps(summary))
        if (problem, method, seed) in ROBUST_STD:
            (path / "robustness.json").write_text(json.dumps({"scores": {key: {"std": ROBUST_STD[problem, method, seed]}}}))
        runs.append(dict(run_id=run_id, path=str(path), method=method, variant=variant,
                         label=f"{LABELS[method]} ({variant})", objective=problem, problem=problem,
                         generations_planned=len(curve), seed=seed, f_opt=np.nan if problem == "p1" else 0.0))
        done, best = 0, np.inf
        for g, values in enumerate(curve):
            done += len(values) + extra_evals
            best = min(best, *values)
            gens.append(dict(run_id=run_id, generation=g, bsf=float(best), evaluations=done))
            pops += [dict(run_id=run_id, generation=g, index=i, fitness=float(v)) for i, v in enumerate(values)]
    return pd.DataFrame(runs), pd.DataFrame(gens), pd.DataFrame(pops), key


def test_targets_come_from_the_references_and_f_opt_never_from_f_x0(tmp_path):
    runs, gens, pops, key = hand_made(tmp_path)
    s = suite.build(runs, gens, pops, key, REFS, n_boot=200)
    p1 = s.targets[s.targets.problem == "p1"].sort_values("level")
    deltas = np.geomspace(9.0, 0.01, suite_targets.N_TARGETS + 1)[1:]  # f(x0) − f_ref = 9 down to the resolution
    np.testing.assert_allclose(p1["target"], 1.0 + deltas, rtol=1e-12)
    assert (p1["target"] < 10.0).all() and p1["delta"].min() == pytest.approx(0.01)  # never f(x0), never finer
    p2 = s.targets[s.targets.problem == "p2"].sort_values("level")
    np.testing.assert_allclose(p2["target"], 10.0 ** np.arange(2, -8.01, -0.2), rtol=1e-9)
    assert set(p2["source"]) == {"known f_opt (COCO)"} and set(p1["source"]) == {"references.csv"}
    # a problem with neither has no targets, and the table says so
    none = suite.build(runs, gens, pops, key, REFS.iloc[0:0], n_boot=50)
    assert none.no_targets == ["p1"] and "no reference" in suite_table.to_markdown(none)


def test_targets_never_move_when_a_method_or_seed_is_added(tmp_path):
    runs, gens, pops, key = hand_made(tmp_path / "a")
    more = {**POP, ("p1", "gd", 0): [[0.5], [0.1]], ("p2", "gd", 0): [[1e-9], [0.0]], ("p1", "cmaes", 2): [[1.01, 1]]}
    runs2, gens2, pops2, _ = hand_made(tmp_path / "b", more)
    a = suite.build(runs, gens, pops, key, REFS, n_boot=50)
    b = suite.build(runs2, gens2, pops2, key, REFS, n_boot=50)
    pd.testing.assert_frame_equal(a.targets, b.targets)  # GD beats f_ref: the targets stay where they were
    ea = a.ert.set_index(["problem", "entrant", "level"])["ert"].sort_index()
    eb = b.ert.set_index(["problem", "entrant", "level"])["ert"].sort_index()
    np.testing.assert_array_equal(ea[("p2", "Random search")], eb[("p2", "Random search")])


def test_runtime_is_the_population_index_of_the_first_candidate_strictly_below(tmp_path):
    # p1 CMA-ES seed 0: f 6, 9 | 3, 2 at evaluations 1, 2 | 3, 4
    runs, gens, pops, key = hand_made(tmp_path)
    s = suite.build(runs, gens, pops, key, REFS, n_boot=50)
    h = s.hits[s.hits.run_id == "p1_cmaes_s0"].set_index("target")["evaluations"]
    for target, runtime in h.items():
        expected = next((i + 1 for i, f in enumerate([6, 9, 3, 2]) if f < target), np.inf)
        assert runtime == expected
    # strictly below: a value equal to the target does not reach it
    tie = {("p1", "cmaes", 0): [[9, 1.0 + float(np.geomspace(9.0, 0.01, suite_targets.N_TARGETS + 1)[1])]]}
    r2, g2, p2, _ = hand_made(tmp_path / "tie", {**tie, ("p2", "cmaes", 0): [[1.0]]})
    t = suite.build(r2, g2, p2, key, REFS, n_boot=50).hits
    first = t[(t.run_id == "p1_cmaes_s0") & (t.level == 0)].iloc[0]
    assert not first["reached"] and first["evaluations"] == np.inf
    # evaluations population.csv does not list (SurGE's rollouts) come before the generation's candidates
    r3, g3, p3, _ = hand_made(tmp_path / "extra", extra_evals=1)
    h3 = suite.build(r3, g3, p3, key, REFS, n_boot=50).hits
    h3 = h3[h3.run_id == "p1_cmaes_s0"].set_index("level")["evaluations"]
    h1 = s.hits[s.hits.run_id == "p1_cmaes_s0"].set_index("level")["evaluations"]
    assert h1[0] == 3 and h3[0] == 5 and h3.iloc[-1] == np.inf  # f 3 is candidate 1 of generation 1: 2 + 1, 4 + 1


def test_a_runtime_past_the_budget_is_not_a_success(tmp_path):
    runs, gens, pops, key = hand_made(tmp_path, budget=2)
    s = suite.build(runs, gens, pops, key, REFS, n_boot=50)
    assert s.hits["evaluations"].replace(np.inf, 0).max() <= 2 and (s.hits["spent"] == 2).all()
    assert set(s.runs["cell"]) == {"p1, 2 evals", "p2, 2 evals"}
    best = s.runs.set_index("run_id")["bsf_at_budget"]
    assert best["p1_cmaes_s0"] == 6 and best["p2_cmaes_s0"] == 0.5  # within the first 2 evaluations


def test_ert_is_cocos_and_its_interval_brackets_it(tmp_path):
    from cocopp import toolsstats

    runs, gens, pops, key = hand_made(tmp_path)
    s = suite.build(runs, gens, pops, key, REFS, n_boot=500)
    for row in s.ert.itertuples():
        part = s.hits[(s.hits.cell == row.cell) & (s.hits.entrant == row.entrant) & (s.hits.level == row.level)]
        data = np.where(part["reached"], part["evaluations"], part["spent"])
        assert row.ert == toolsstats.sp(data, issuccessful=part["reached"].to_numpy())[0]
        if row.successes:
            assert row.ert_lo <= row.ert <= row.ert_hi
        else:
            assert row.ert == row.ert_lo == row.ert_hi == np.inf
    # the vectorised bootstrap is cocopp.toolsstats.draw(func=sp) at the same np.random draws
    spent, reached = np.array([10, 20, 40, 40, 15, 80.0]), np.array([1, 1, 0, 1, 0, 1], bool)
    np.random.seed(3)
    _, drawn = toolsstats.draw(spent, [10, 90], samplesize=200, func=toolsstats.sp, args=[np.inf, reached])
    mine = suite_stats.bootstrap_ert(spent, reached, suite_stats.resample_indices(6, 200, 3))
    np.testing.assert_array_equal(np.asarray(drawn, float), mine)


def test_ecdf_band_brackets_the_curve_and_iqm_is_rliables(tmp_path):
    from rliable import metrics as rl_metrics

    runs, gens, pops, key = hand_made(tmp_path)
    s = suite.build(runs, gens, pops, key, REFS, n_boot=200)
    bands = suite.ecdf_bands(s.hits)
    assert ((bands["lo"] <= bands["fraction"] + 1e-12) & (bands["fraction"] <= bands["hi"] + 1e-12)).all()
    exact = suite.ecdf(s.hits).groupby("entrant")["fraction"].max()
    assert bands.groupby("entrant")["fraction"].max().to_dict() == pytest.approx(exact.to_dict())
    scores, problems = suite.score_matrices(s.runs, 4.0)
    assert problems == ["p1", "p2"] and scores["CMA-ES"].shape == (2, 2)
    board = s.leaderboard.set_index("entrant")
    assert board.loc["CMA-ES", "iqm"] == pytest.approx(rl_metrics.aggregate_iqm(scores["CMA-ES"]))
    assert (board["iqm_lo"] <= board["iqm"] + 1e-12).all() and (board["iqm"] <= board["iqm_hi"] + 1e-12).all()


def test_spreads_and_the_tables_without_and_with_recommendations(tmp_path):
    runs, gens, pops, key = hand_made(tmp_path)
    s = suite.build(runs, gens, pops, key, REFS, n_boot=50)
    assert s.spread.loc["p1", "perturbation_spread"] == pytest.approx(0.2)
    assert np.isnan(s.spread.loc["p2", "perturbation_spread"])
    # seed-to-seed: median over the cell's entrants of the std of the best value (p1: [2, 4] and [7, 9])
    assert s.spread.loc["p1", "seed_spread"] == pytest.approx(np.std([2, 4], ddof=1))
    md = suite_table.to_markdown(s)
    assert "no run has a recommendation.json" in md and "| noise floor |" not in md and "perturbation spread" in md
    # the file's layout as surge_bench.recommendation writes it (tests/test_recommendation.py runs the writer)
    for run_id, (v, held, mean) in {"p1_cmaes_s0": (3.0, 3.5, 6.0), "p1_cmaes_s1": (5.0, 5.5, 8.0),
                                    "p1_random_search_s0": (8.0, 8.5, None)}.items():
        doc = {"kind": "recommendation", "tolerance": 0.01, "draws": 32, "heldout_starts": [0.004],
               "best": {"f_nominal": v - 1, "f_tolerance_mean": v, "f_tolerance_std": 0.1, "f_heldout_mean": held},
               "mean": None if mean is None else {"f_nominal": mean - 1, "f_tolerance_mean": mean}}
        (tmp_path / run_id / "recommendation.json").write_text(json.dumps(doc))
    s = suite.build(runs, gens, pops, key, REFS, n_boot=50)
    rec = s.recommendation.set_index(["cell", "entrant"])
    cma, rs = rec.loc[("p1, 4 evals", "CMA-ES")], rec.loc[("p1, 4 evals", "Random search")]
    assert cma["mean"] == 4.0 and cma["with_file"] == 2 and cma["heldout"] == 4.5 and cma["mean_tolerance"] == 7.0
    assert rs["with_file"] == 1 and rs["mean"] == 8.0 and np.isnan(rs["mean_tolerance"])  # random search: no mean
    assert cma["rank"] == 1 and rs["rank"] == 2 and cma["tolerance"] == "0.01" and cma["draws"] == "32"
    md = suite_table.to_markdown(s)
    assert "p1, 4 evals: recommendation ranking, the best design under a tolerance of 0.01 of each nominal (32" in md


def test_the_budget_is_not_part_of_the_entrant():
    assert suite.suite_variant("generations=10, optimizer.generations=10") == ""  # surge: both keys, in full
    assert suite.suite_variant("eta0=0.3, generations=50") == "eta0=0.3"
    assert suite.suite_variant("") == "" and suite.suite_variant("eta0=0.3") == "eta0=0.3"


@pytest.mark.parametrize("p2_random_search, wins", [
    ([1, 2, 3, 4], {"CMA-ES": "p1, 2 evals", "Random search": "p2, 2 evals"}),  # both cells apart: BH p 0.029 each
    ([4, 6, 8, 10], {"CMA-ES": "", "Random search": ""}),  # p1 raw p 0.029 < 0.05, BH over 2 pairs 0.057
])
def test_a_cell_is_won_only_at_bh_adjusted_p_below_alpha(tmp_path, p2_random_search, wins):
    pop = {("p1", "cmaes", s): [[9], [1 + 0.1 * s]] for s in range(4)}
    pop.update({("p1", "random_search", s): [[9], [5 + s]] for s in range(4)})
    pop.update({("p2", "cmaes", s): [[9], [5 + s]] for s in range(4)})
    pop.update({("p2", "random_search", s): [[9], [v]] for s, v in enumerate(p2_random_search)})
    runs, gens, pops, key = hand_made(tmp_path, pop, variant="")
    s = suite.build(runs, gens, pops, key, REFS, n_boot=50)
    raw = [metrics.rank_sum_p([1, 1.1, 1.2, 1.3], [5, 6, 7, 8]), metrics.rank_sum_p([5, 6, 7, 8], p2_random_search)]
    assert raw[0] == pytest.approx(2 / 70)  # 4 vs 4 seeds fully apart: 2 / C(8, 4)
    p = s.ranks.set_index(["cell", "entrant"])["p_bh_vs_best"]
    assert p["p1, 2 evals", "Random search"] == pytest.approx(metrics.bh_adjust(raw)[0])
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
    assert params.budget.split(",") == ["160", "800"] and "generations" not in params
    assert "_B${budget}_" in OmegaConf.to_container(cfg.hydra.sweep)["subdir"]
    assert params.optimizer.split(",") == ["cmaes", "surge", "surge_nodecay", "gd", "guided_es", "ng_de", "ng_ngopt",
                                           "lq_cmaes", "optuna_tpe", "random_search"]
    assert params.seed == "range(10)" and "experiments/suite" in cfg.hydra.sweep.dir


def test_tiny_suite_through_the_cli_then_the_analysis(tmp_path):
    from conftest import run_cli

    from analysis.__main__ import main as analysis_main

    sweep = tmp_path / "sweep"
    res = run_cli(["-m", "+experiment=suite", "objective=sphere,rosenbrock", "optimizer=cmaes,random_search",
                   "seed=0,1", "budget=48", f"hydra.sweep.dir={sweep}", "hydra/launcher=basic"], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    dirs = sorted(p.parent for p in sweep.glob("*/summary.json"))
    assert len(dirs) == 8 and all("_B48_" in d.name for d in dirs)
    assert robustness.main([str(sweep), "--k", "4"]) == 0  # the noise floor at the optima
    report = tmp_path / "report"
    assert analysis_main([str(sweep), "--out", str(report), "--bootstrap", "100", "--robust-k", "4"]) == 0

    # recompute everything from the records, independently of analysis/suite.py
    runs = []
    for d in dirs:
        s = json.loads((d / "summary.json").read_text())
        g = pd.read_csv(d / "generations.csv")
        p = pd.read_csv(d / "population.csv")
        robust_std = next(iter(json.loads((d / "robustness.json").read_text())["scores"].values()))["std"]
        runs.append(dict(path=str(d), problem=s["objective"], method=s["optimizer"], f_x0=s["f_x0"],
                         final=s["final_bsf"], f=p["fitness"].to_numpy(), evals=g["evaluations"].to_numpy(),
                         robust_std=robust_std))
    runs = pd.DataFrame(runs)
    targets = pd.read_csv(report / "suite_targets.csv")
    assert len(targets) == 2 * 51 and set(targets["source"]) == {"known f_opt (COCO)"}  # f_opt 0: 10^2 ... 10^-8
    ert = pd.read_csv(report / "suite_ert.csv").set_index(["problem", "entrant", "level"])
    assert {"ert", "ert_lo", "ert_hi"} <= set(ert.columns)
    label = {"cmaes": "CMA-ES", "random_search": "Random search"}
    for problem, part in runs.groupby("problem"):
        got = targets[targets.problem == problem].sort_values("level")
        np.testing.assert_allclose(got["target"], 10.0 ** np.arange(2, -8.01, -0.2), rtol=1e-9)
        for level, target in zip(got["level"], got["target"]):
            for method, runs_m in part.groupby("method"):
                # cmaes / random_search log every evaluation: the runtime is the population row, 1-based
                hit = [float(np.argmax(r.f < target) + 1) if (r.f < target).any() else np.inf for r in runs_m.itertuples()]
                spent = sum(h if np.isfinite(h) else r.evals[-1] for h, r in zip(hit, runs_m.itertuples()))
                succ = int(np.isfinite(hit).sum())
                row = ert.loc[(problem, label[method], level)]
                assert row["successes"] == succ and row["runs"] == 2
                assert row["ert"] == pytest.approx(spent / succ) if succ else row["ert"] == np.inf
                assert row["ert_lo"] <= row["ert"] <= row["ert_hi"]
    board = pd.read_csv(report / "suite_leaderboard.csv")
    assert set(board["entrant"]) == {"CMA-ES", "Random search"} and (board["won"] == 0).all()  # 2 seeds: no wins
    ranks = pd.read_csv(report / "suite_ranks.csv")
    floor = runs.groupby("problem")["robust_std"].median()
    np.testing.assert_allclose(ranks["perturbation_spread"], ranks["problem"].map(floor), rtol=1e-12)
    md = (report / "suite_table.md").read_text()
    assert "### sphere, 48 evals: ERT in evaluations" in md and "no run has a recommendation.json" in md
    for stem in ("suite_ecdf", "suite_ecdf_sphere", "suite_ecdf_rosenbrock"):
        assert (report / f"{stem}.png").stat().st_size > 0
    assert not list(report.glob("ecdf_*.png"))  # one ECDF definition per folder: the suite's
    html = (report / "index.html").read_text()
    assert 'id="suite"' in html and "Leaderboard" in html


def test_the_resolution_is_a_robust_spread_that_a_cliff_does_not_swallow(tmp_path):
    from analysis import references

    rng = np.random.default_rng(0)
    smooth = 21.0 + 0.03 * rng.standard_normal(32)
    assert references.robust_spread(smooth) == pytest.approx(0.03, rel=0.35)
    cliff = np.concatenate([smooth[:18], 25.8 + 0.05 * rng.standard_normal(14)])  # 14 of 32 neighbours fall off
    assert cliff.std(ddof=1) > 2 and references.robust_spread(cliff) < 0.2
    # a real run: the row's spreads are what the K perturbations of its best design give
    cfg = compose_cfg(["optimizer=cmaes", "objective=rosenbrock", "seed=0", "generations=3"])
    run(cfg, tmp_path / "run")
    (tmp_path / "run" / ".hydra").mkdir()
    OmegaConf.save(cfg, tmp_path / "run" / ".hydra" / "config.yaml")  # what Hydra writes beside a run
    row = references.build([tmp_path], 8, 1e-4, 0, "test", include_known=True).iloc[0]
    spread = references.resolution(tmp_path / "run", 8, 1e-4, 0)
    assert row["resolution"] == spread["resolution"] > 0 and row["resolution_std"] == spread["std"] > 0
    assert row["f_ref_reevaluated"] == pytest.approx(row["f_ref"], rel=1e-12) and row["cliff_share"] == 0.0
    assert "median absolute deviation" in row["resolution_rule"]
