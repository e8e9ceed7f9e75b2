"""Tests of analysis/: metrics on hand-made records with known answers (incl. the problem /
method-variant split, BSF vs evaluations, bias sweeps, per-term costs, number formatting),
loading a synthetic sweep (with one failed, one running and one empty job), every figure, a
report on a surrogate-angle problem sweep, and the CLI end to end.

The synthetic sweep is written in the record format of docs/records.md by a small simulated ES
(no MuJoCo). Folder names are deliberately meaningless (Hydra multirun job numbers), so nothing
can be inferred from them.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf
from scipy import stats

from analysis import (
    fig_bias,
    fig_bsf,
    fig_ecdf,
    fig_landscape,
    fig_params,
    fig_spring,
    fig_terms,
    load,
    metrics,
    naming,
    report,
    style,
    table,
)
from surge_bench.records.heartbeat import heartbeat

REPO = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------- synthetic records

SPACES = {
    "mups": dict(params=("k_s", "l_0", "l_r", "l_c"), units=("N/m", "m", "m", "m"),
                 nominal=(4115.0, 0.138, 0.10, 0.02), lower=(0.2, 0.7, 0.8, 1.0), upper=(2.2, 1.2, 1.4, 2.0),
                 x0=(1.94411, 0.79710, 1.3, 1.0), xstar=(1.2, 0.98, 1.0, 1.3)),
    "mups_slice": dict(params=("k_s", "l_0"), units=("N/m", "m"), nominal=(4115.0, 0.138),
                       lower=(0.2, 0.7), upper=(2.2, 1.2), x0=(1.94411, 0.72464), xstar=(1.1, 0.98)),
    "sphere": dict(params=("x0", "x1"), units=("", ""), nominal=(1.0, 1.0), lower=(-3.0, -3.0),
                   upper=(3.0, 3.0), x0=(2.0, 2.0), xstar=(0.0, 0.0)),
}
RATES = {"cmaes": 0.15, "gd": 0.3, "guided_es": 0.2, "surge_nodecay": 0.22, "surge": 0.27, "random_search": 0.08}


def true_objective(X, space):
    X = np.atleast_2d(X)
    d = (X - np.asarray(space["xstar"])) * np.array([1.0, 4.0, 2.0, 2.0])[: X.shape[1]]
    return 26.9 + 10.0 * (d ** 2).sum(axis=1)


def write_run(run_dir: Path, optimizer: str, objective: str, seed: int, generations: int = 10, popsize: int = 6,
              status: str = "complete", stop_after: int | None = None, error: str | None = None,
              extra_optimizer: dict | None = None, extra_objective: dict | None = None, terms: bool = True) -> Path:
    """Write one run folder (records + .hydra/) as the harness does; return it."""
    space = SPACES[objective]
    params, n = space["params"], len(space["params"])
    nom, lo, hi = (np.asarray(space[k]) for k in ("nominal", "lower", "upper"))
    rng = np.random.default_rng(1000 * seed + sum(map(ord, optimizer + objective)))
    rate = RATES[optimizer] * (1.0 + (extra_optimizer or {}).get("eta0", 0.1))
    angle = ((extra_objective or {}).get("surrogate") or {}).get("angle_deg", 0)
    if optimizer != "cmaes":  # a biased surrogate slows the gradient methods down
        rate *= 1.0 - angle / 180.0
    is_gd = optimizer == "gd"
    has_grad = optimizer in ("gd", "surge", "surge_nodecay", "guided_es")
    P = 1 if is_gd else popsize
    mean = np.asarray(space["x0"], float)
    sigma = 0.01 if is_gd else 0.2
    bsf, bsf_x, evals = np.inf, mean.copy(), 0
    gen_rows, pop_rows = [], []
    done = generations if stop_after is None else stop_after
    for g in range(done):
        X = mean[None, :] if is_gd else np.clip(mean + sigma * rng.standard_normal((P, n)), lo, hi)
        f = true_objective(X, space)
        flagged = (rng.random(P) < 0.05).astype(int)
        f = np.where(flagged == 1, f + 50.0, f)
        evals += P + (1 if has_grad else 0)
        if f.min() < bsf:
            bsf, bsf_x = float(f.min()), X[np.argmin(f)].copy()
        t_grad = 0.6 + 0.02 * rng.random() if has_grad else 0.0
        t_eval = (0.05 if is_gd else 0.5) + 0.02 * rng.random()
        row = dict(generation=g, evaluations=evals, gen_best=float(f.min()), bsf=bsf,
                   pop_mean_fitness=float(f.mean()), pop_std_fitness=float(f.std()), n_flagged=int(flagged.sum()),
                   sigma=sigma, eta=0.1 if "surge" in optimizer else 0.0,
                   grad_norm=1.3 if has_grad else np.nan, grad_norm_clipped=1.0 if has_grad else np.nan,
                   shift_norm=0.04 if "surge" in optimizer else 0.0, grad_skipped=0,
                   surrogate_value=float(true_objective(mean, space)[0]) if has_grad else np.nan)
        row.update({f"mean_{p}": float(v) for p, v in zip(params, mean * nom)})
        row.update({f"bsf_{p}": float(v) for p, v in zip(params, bsf_x * nom)})
        row.update({f"x_mean_{p}": float(v) for p, v in zip(params, mean)})
        row.update(time_s=t_grad + t_eval + 0.01, time_grad_s=t_grad, time_eval_s=t_eval, time_update_s=0.01)
        gen_rows.append(row)
        for i in range(P):
            cand = dict(generation=g, index=i)
            cand.update({p: float(v) for p, v in zip(params, X[i] * nom)})
            cand.update({f"x_{p}": float(v) for p, v in zip(params, X[i])})
            cand.update(fitness=float(f[i]), flagged=int(flagged[i]))
            if terms:
                cand.update(term_height=float(f[i]) * 0.9, term_heat=float(f[i]) * 0.1)
            cand.update(reason="fall" if flagged[i] else "")
            pop_rows.append(cand)
        mean = np.clip(mean + rate * (np.asarray(space["xstar"]) - mean) + 0.02 * rng.standard_normal(n), lo, hi)
        sigma *= 0.93
    (run_dir / ".hydra").mkdir(parents=True, exist_ok=True)
    cfg = dict(seed=seed, generations=generations,
               optimizer=dict(name=optimizer, _target_=f"optimizers.{optimizer}.Optimizer", sigma0=0.2,
                              popsize=popsize, **(extra_optimizer or {})),
               objective=dict(name=objective, params=list(params), nominal=list(space["nominal"]),
                              **(extra_objective or {})),
               record=dict(gradient_check=False))
    from omegaconf import OmegaConf

    OmegaConf.save(OmegaConf.create(cfg), run_dir / ".hydra" / "config.yaml")
    (run_dir / ".hydra" / "overrides.yaml").write_text(f"- optimizer={optimizer}\n- seed={seed}\n")
    (run_dir / ".hydra" / "hydra.yaml").write_text("hydra:\n  mode: MULTIRUN\n")
    pd.DataFrame(gen_rows).to_csv(run_dir / "generations.csv", index=False)
    pd.DataFrame(pop_rows).to_csv(run_dir / "population.csv", index=False)
    last = gen_rows[-1]
    summary = dict(status=status, error=error, optimizer=optimizer, optimizer_target=cfg["optimizer"]["_target_"],
                   objective=objective, seed=seed, generations=generations, generations_done=done,
                   params=list(params), units=list(space["units"]), final_bsf=bsf,
                   best_design={p: float(v) for p, v in zip(params, bsf_x * nom)}, best_x=list(map(float, bsf_x)),
                   final_population_gap=last["pop_mean_fitness"] - bsf,
                   median_time_per_generation_s=float(np.median([r["time_s"] for r in gen_rows])),
                   evaluations=evals, versions=dict(python="3.11"), git_commit="0" * 40,
                   start_time="2026-01-01T00:00:00Z", end_time=None if status == "running" else "2026-01-01T00:01:00Z",
                   heartbeat=heartbeat())  # this process: a live writer, so "running" stays running
    (run_dir / "summary.json").write_text(json.dumps(summary))
    return run_dir


def write_refs(path: Path, problems) -> Path:
    """A references.csv (python -m analysis.references' columns that the suite reads) for the fake problems,
    whose optimum is 26.9 (:func:`true_objective`)."""
    pd.DataFrame([dict(problem=p, f_ref=26.9, f_x0=200.0, resolution=0.01) for p in problems]).to_csv(path, index=False)
    return path


def write_landscape(land_dir: Path, objective: str = "mups_slice", nx: int = 16, ny: int = 12) -> Path:
    space = SPACES[objective]
    (p0, p1), nom = space["params"], np.asarray(space["nominal"])
    xs = np.linspace(space["lower"][0], space["upper"][0], nx)
    ys = np.linspace(space["lower"][1], space["upper"][1], ny)
    rows = []
    eps = 1e-4
    for iy, y in enumerate(ys):
        for ix, x in enumerate(xs):
            X = np.array([x, y])
            f = float(true_objective(X, space)[0])
            fd = [(true_objective(X + eps * e, space) - true_objective(X - eps * e, space))[0] / (2 * eps)
                  for e in np.eye(2)]
            ad = np.array(fd) + np.array([0.3, -0.2]) * np.linalg.norm(fd)  # a biased "surrogate"
            rows.append({"ix": ix, "iy": iy, p0: x * nom[0], p1: y * nom[1], f"x_{p0}": x, f"x_{p1}": y,
                         "objective": f, "term_height": 0.9 * f, "term_heat": 0.1 * f, "flagged": int(f > 60),
                         f"grad_ad_{p0}": ad[0], f"grad_ad_{p1}": ad[1],
                         f"grad_fd_{p0}": fd[0], f"grad_fd_{p1}": fd[1]})
    (land_dir / ".hydra").mkdir(parents=True, exist_ok=True)
    (land_dir / ".hydra" / "config.yaml").write_text(f"seed: 1\nobjective:\n  name: {objective}\n")
    (land_dir / "summary.json").write_text(json.dumps({"kind": "landscape", "status": "complete",
                                                        "objective": objective}))
    pd.DataFrame(rows).to_csv(land_dir / "landscape.csv", index=False)
    return land_dir


def make_sweep(root: Path) -> Path:
    """A sweep over three objectives: methods × seeds, an eta0 ablation, an unknown method,
    one failed run, one running run, one job that wrote nothing, and a landscape record."""
    jobs = []
    for opt in ("cmaes", "gd", "surge_nodecay", "surge"):
        for seed in (1, 2, 3):
            jobs.append(dict(optimizer=opt, objective="mups", seed=seed))
    for opt in ("cmaes", "surge"):
        for seed in (1, 2):
            jobs.append(dict(optimizer=opt, objective="mups_slice", seed=seed, generations=8))
    for seed in (1, 2):
        jobs.append(dict(optimizer="cmaes", objective="sphere", seed=seed))
        jobs.append(dict(optimizer="random_search", objective="sphere", seed=seed))
        for eta0 in (0.1, 0.3):
            jobs.append(dict(optimizer="surge", objective="sphere", seed=seed, extra_optimizer=dict(eta0=eta0)))
    jobs.append(dict(optimizer="surge", objective="mups", seed=4, status="failed", stop_after=3,
                     error="FloatingPointError: simulator diverged"))
    jobs.append(dict(optimizer="cmaes", objective="mups", seed=5, status="running", stop_after=5))
    sweep = root / "multirun" / "2026-01-01" / "12-00-00"
    for i, job in enumerate(jobs):
        write_run(sweep / str(i), **job)
    (sweep / str(len(jobs)) / ".hydra").mkdir(parents=True)  # a job killed before its first record
    (sweep / str(len(jobs)) / ".hydra" / "config.yaml").write_text(
        "seed: 9\ngenerations: 10\noptimizer:\n  name: surge\nobjective:\n  name: mups\n")
    (sweep / "multirun.yaml").write_text("hydra: {}\n")
    write_landscape(root / "runs" / "2026-01-02" / "09-30-00")
    return root


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    return make_sweep(tmp_path_factory.mktemp("outputs"))


@pytest.fixture(scope="module")
def records(sweep) -> load.Records:
    return load.load([sweep])


# ---------------------------------------------------------------- metrics with known answers


def hand_generations() -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """Two runs of method A and two of B on objective "f" (3 generations each)."""
    g = pd.DataFrame({
        "run_id": ["a1"] * 3 + ["a2"] * 3 + ["b1"] * 3 + ["b2"] * 3,
        "generation": [0, 1, 2] * 4,
        "evaluations": [4, 8, 12] * 2 + [1, 2, 3] * 2,
        "bsf": [3, 2, 1, 5, 3, 3, 9, 8, 7, 9, 9, 9],
        "pop_mean_fitness": [5, 4, 4, 8, 6, 5, 9, 8, 7, 9, 9, 9],
        "time_s": [1, 2, 3, 1, 1, 1, 5, 5, 6, 4, 4, 4],
        "time_grad_s": [0.0] * 6 + [1.0] * 6,
        "time_eval_s": [1, 2, 3, 1, 1, 1, 4, 4, 5, 3, 3, 3],
    }).astype({"time_s": float, "time_eval_s": float})
    runs = pd.DataFrame({
        "run_id": ["a1", "a2", "b1", "b2"], "objective": ["f"] * 4,
        "method": ["cmaes", "cmaes", "gd", "gd"], "variant": [""] * 4,
        "label": ["CMA-ES", "CMA-ES", "GD", "GD"],
    })
    pop = pd.DataFrame({"run_id": ["a1", "a1", "a2", "a2", "b1", "b2"], "generation": [2, 2, 2, 2, 2, 2],
                        "fitness": [1.0, 7.0, 3.0, 7.0, 7.0, 9.0]})
    return g, runs, pop


def test_bsf_curves_known_answer():
    g, runs, _ = hand_generations()
    c = metrics.bsf_curves(g, runs)
    a = c[c["label"] == "CMA-ES"].sort_values("generation")
    np.testing.assert_allclose(a["mean"], [4.0, 2.5, 2.0])
    np.testing.assert_allclose(a["std"], [np.sqrt(2), np.sqrt(0.5), np.sqrt(2)])  # sample std, ddof=1
    np.testing.assert_allclose(a["median"], [4.0, 2.5, 2.0])
    np.testing.assert_allclose(a["q75"] - a["q25"], [1.0, 0.5, 1.0])  # IQR of two values = half the range
    assert (a["n"] == 2).all()


def test_run_finals_gap_time_and_gd_without_population_gap():
    g, _, pop = hand_generations()
    f = metrics.run_finals(g, pop).set_index("run_id")
    assert f.loc["a1", "final_bsf"] == 1 and f.loc["a2", "final_bsf"] == 3
    assert f.loc["a1", "final_gap"] == 3 and f.loc["a2", "final_gap"] == 2  # pop mean − bsf, last generation
    assert np.isnan(f.loc["b1", "final_gap"])  # one candidate in the final generation: undefined
    assert f.loc["a1", "time_s"] == 2 and f.loc["b1", "time_s"] == 5  # median over generations
    assert f.loc["a1", "evaluations"] == 12 and f.loc["b1", "evaluations"] == 3
    assert f.loc["a1", "start_bsf"] == 3


def test_summary_mean_std_gap_p_and_times():
    g, runs, pop = hand_generations()
    s = metrics.summarise(runs, metrics.run_finals(g, pop), n_boot=2000).set_index("method")
    assert s.loc["cmaes", "bsf_mean"] == 2.0 and s.loc["cmaes", "bsf_std"] == pytest.approx(np.sqrt(2))
    assert s.loc["cmaes", "gap_mean"] == 2.5 and np.isnan(s.loc["gd", "gap_mean"])
    assert s.loc["cmaes", "time_s"] == pytest.approx(1.5)  # median of the run medians 2 and 1
    assert s.loc["gd", "time_grad_s"] == 1.0 and s.loc["gd", "evaluations"] == 3
    assert s.loc["cmaes", "seeds"] == 2
    assert np.isnan(s.loc["cmaes", "p_value"])  # the baseline itself
    expected = stats.mannwhitneyu([7, 9], [1, 3], alternative="two-sided").pvalue
    assert s.loc["gd", "p_value"] == pytest.approx(expected)
    assert s.loc["gd", "bsf_ci_lo"] == 7.0 and s.loc["gd", "bsf_ci_hi"] == 9.0


def test_bsf_at_generations_known_answer():
    """Per generation asked for: mean/std over runs, Mann–Whitney against the baseline at that generation, BH."""
    g, runs, _ = hand_generations()
    at = metrics.bsf_at_generations(g, runs, [0, 2, 7]).set_index(["method", "generation"])
    assert sorted(at.index) == [("cmaes", 0), ("cmaes", 2), ("gd", 0), ("gd", 2)]  # no run reached generation 7
    assert at.loc[("cmaes", 0), "bsf_mean"] == 4.0 and at.loc[("gd", 2), "bsf_mean"] == 8.0
    assert at.loc[("cmaes", 2), "bsf_std"] == pytest.approx(np.sqrt(2)) and at.loc[("gd", 0), "bsf_std"] == 0.0
    assert np.isnan(at.loc[("cmaes", 2), "p_value"]) and at.loc[("gd", 2), "seeds"] == 2
    p0 = stats.mannwhitneyu([9, 9], [3, 5], alternative="two-sided").pvalue
    p2 = stats.mannwhitneyu([7, 9], [1, 3], alternative="two-sided").pvalue
    assert at.loc[("gd", 0), "p_value"] == pytest.approx(p0) and at.loc[("gd", 2), "p_value"] == pytest.approx(p2)
    np.testing.assert_allclose(at.loc[[("gd", 0), ("gd", 2)], "p_bh"],
                               stats.false_discovery_control([p0, p2], method="bh"))
    text = table.at_generations_to_markdown(at.reset_index(), "f")
    assert "| Method | generation 0 | generation 2 |" in text
    assert "| CMA-ES | 4.000 ± 1.4 | 2.000 ± 1.4 |" in text and f"(p {table.fmt_p(p2)}, BH " in text


FINAL_BSF = [5, 6, 1, 2, 3, 4, 3, 4]  # CMA-ES runs a-d, SurGE runs e-h, two per variant


def _two_method_runs(variants: list[str], **columns) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(runs, finals) of 4 CMA-ES and 4 SurGE runs on one objective with the given 8 variants and
    final BSFs :data:`FINAL_BSF`; ``columns``: more runs columns (e.g. generations_planned)."""
    runs = pd.DataFrame({"run_id": list("abcdefgh"), "objective": ["f"] * 8,
                         "method": ["cmaes"] * 4 + ["surge"] * 4, "variant": variants, **columns})
    runs["label"] = [style.run_label(m, v) for m, v in zip(runs["method"], runs["variant"])]
    finals = pd.DataFrame({"run_id": list("abcdefgh"), "final_bsf": FINAL_BSF,
                           "final_gap": 1.0, "time_s": 1.0, "time_grad_s": 0.0, "time_eval_s": 1.0,
                           "evaluations": 10.0})
    return runs, finals


def test_p_value_compares_with_the_baseline_of_the_same_variant():
    runs, finals = _two_method_runs(["angle_deg=0", "angle_deg=0", "angle_deg=90", "angle_deg=90"] * 2)
    s = metrics.summarise(runs, finals, n_boot=100).set_index("label")
    assert s.loc["SurGE (angle_deg=0)", "p_value"] == pytest.approx(metrics.rank_sum_p([3, 4], [5, 6]))
    assert s.loc["SurGE (angle_deg=90)", "p_value"] == pytest.approx(metrics.rank_sum_p([3, 4], [1, 2]))


def test_p_value_compares_with_the_baseline_at_the_same_budget():
    """A suite sweep: CMA-ES's variants are its budgets ("generations=10"), SurGE's also name the
    schedule's horizon ("generations=50, optimizer.generations=50"): SurGE at G 50 is compared with
    CMA-ES at G 50, in the main table and in the robust table, never with CMA-ES's first variant."""
    g = [10, 10, 50, 50] * 2
    runs, finals = _two_method_runs([f"generations={b}" for b in g[:4]]
                                    + [f"generations={b}, optimizer.generations={b}" for b in g[4:]],
                                    generations_planned=g)
    s = metrics.summarise(runs, finals, n_boot=100).set_index("variant")
    assert s.loc["generations=10, optimizer.generations=10", "p_value"] == pytest.approx(metrics.rank_sum_p([3, 4], [5, 6]))
    assert s.loc["generations=50, optimizer.generations=50", "p_value"] == pytest.approx(metrics.rank_sum_p([3, 4], [1, 2]))
    robust = pd.DataFrame({"run_id": list("abcdefgh"), "robust_mean": FINAL_BSF,
                           "robust_std": 0.1, "robust_worst": 7.0, "robust_raw": FINAL_BSF,
                           "robust_raw_matches_record": True})
    r = metrics.robust_summary(runs, finals, robust).set_index("variant")
    assert r.loc["generations=50, optimizer.generations=50", "p_robust"] == pytest.approx(metrics.rank_sum_p([3, 4], [1, 2]))


def test_rank_sum_p_known_answer_and_nan_cases():
    assert metrics.rank_sum_p([1, 2, 3], [4, 5, 6]) == pytest.approx(0.1)  # exact two-sided: 2/20
    assert np.isnan(metrics.rank_sum_p([1.0], [4, 5, 6]))
    assert np.isnan(metrics.rank_sum_p([1, 2], []))


# Final BSF of CMA-ES on the 4-D mups problem, seeds 0-4 (an early docs/results/paper_table/finals.csv, before the physics corrections).
CMAES_FINALS = [18.74213082777748, 18.504036639080795, 18.7413088625458, 18.652475088284888, 18.683892582348818]


def test_bootstrap_ci_is_bca_known_answer_and_deterministic():
    x = [1.0, 2.0, 3.0, 4.0, 5.0]
    lo, hi = metrics.bootstrap_ci(x, n_boot=20_000, seed=3)
    # the mean of 5 draws has sd sqrt(2/5) = 0.632, so the 95 % interval is about 3 ± 1.24
    assert lo == pytest.approx(1.8, abs=0.15) and hi == pytest.approx(4.2, abs=0.15)
    assert metrics.bootstrap_ci(x, n_boot=20_000, seed=3) == (lo, hi)
    assert metrics.bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0)  # degenerate: no bootstrap, no warning
    assert all(np.isnan(metrics.bootstrap_ci([1.0])))
    # BCa vs percentile on 5 skewed values (one low seed): BCa [18.56, 18.72], percentile [18.58, 18.73]
    lo, hi = metrics.bootstrap_ci(CMAES_FINALS, n_boot=10_000, seed=0)
    assert (round(lo, 2), round(hi, 2)) == (18.56, 18.72)
    rng = np.random.default_rng(0)
    a = np.asarray(CMAES_FINALS)
    pct = np.quantile(a[rng.integers(0, 5, (10_000, 5))].mean(axis=1), [0.025, 0.975])
    assert tuple(np.round(pct, 2)) == (18.58, 18.73)
    # BCa's bias correction: on right-skewed data the interval shifts right of the percentile one
    skewed = [1.0, 1.1, 1.2, 1.3, 5.0, 1.05, 1.15, 1.25]
    b_lo, b_hi = metrics.bootstrap_ci(skewed, n_boot=10_000, seed=0)
    p_lo, p_hi = np.quantile(np.asarray(skewed)[rng.integers(0, 8, (10_000, 8))].mean(axis=1), [0.025, 0.975])
    assert b_lo > p_lo and b_hi > p_hi


def test_benjamini_hochberg_known_answer_and_min_p():
    # step-up: p_(i) * m / i, then the running minimum from the largest p down
    adj = metrics.bh_adjust([0.01, 0.04, 0.03, 0.20, np.nan])
    np.testing.assert_allclose(adj[:4], [0.04, 0.16 / 3, 0.16 / 3, 0.20])
    assert np.isnan(adj[4])  # not part of the family
    np.testing.assert_allclose(metrics.bh_adjust([0.01] * 5), [0.01] * 5)
    assert metrics.min_rank_sum_p(5, 5) == pytest.approx(2 / 252)  # 0.0079: 5 seeds can do no better
    assert metrics.rank_sum_p([1, 2, 3, 4, 5], [6, 7, 8, 9, 10]) == pytest.approx(metrics.min_rank_sum_p(5, 5))


def test_std_of_identical_values_is_exactly_zero():
    assert metrics.sample_std([0.1] * 3) == 0.0
    assert np.std([0.1] * 3, ddof=1) != 0.0  # 1.7e-17 of round-off, which a table would print
    assert metrics.sample_std([1.0, 3.0]) == pytest.approx(np.sqrt(2)) and np.isnan(metrics.sample_std([1.0]))


def test_bold_marks_best_and_not_significantly_worse_only_where_lower_is_better():
    runs = pd.DataFrame({"run_id": [f"{m}{i}" for m in "abc" for i in range(5)], "objective": "f",
                         "method": ["cmaes"] * 5 + ["surge"] * 5 + ["gd"] * 5, "variant": ""})
    runs["label"] = [style.run_label(m) for m in runs["method"]]
    finals = pd.DataFrame({
        "run_id": runs["run_id"],
        "final_bsf": [1.0, 1.1, 1.2, 1.3, 1.4] + [1.05, 1.15, 1.25, 1.35, 1.45] + [9.0] * 5,  # gd: far worse
        "final_gap": [1.0] * 10 + [np.nan] * 5, "time_s": [1.0] * 5 + [2.0] * 5 + [0.1] * 5,
        "time_grad_s": [1e-6] * 5 + [0.5] * 5 + [0.01] * 5, "time_eval_s": 1.0,
        "evaluations": [80.0] * 5 + [85.0] * 5 + [5.0] * 5,
        "uses_gradient": [False] * 5 + [True] * 10})
    s = metrics.summarise(runs, finals, n_boot=200).set_index("method")
    assert s.loc["cmaes", "bold_bsf"] and s.loc["surge", "bold_bsf"] and not s.loc["gd", "bold_bsf"]
    assert np.isnan(s.loc["cmaes", "time_grad_s"])  # CMA-ES computes no gradient: no t_grad, never bold
    assert s.loc["gd", "bold_time_grad"] and not s.loc["surge", "bold_time_grad"]
    assert s.loc["gd", "p_bh"] == pytest.approx(metrics.bh_adjust(s["p_value"].to_numpy())[list(s.index).index("gd")])
    md = table.to_markdown(s.reset_index(), "f")
    gd = next(line for line in md.splitlines() if line.startswith("| GD"))
    assert "**5**" not in gd and "| 5 |" in gd  # the smallest budget is not a win
    assert "9.000 ± 0 |" in gd  # identical seeds: std exactly 0
    cma = next(line for line in md.splitlines() if line.startswith("| CMA-ES"))
    assert "| — |" in cma  # no t_grad for a gradient-free method


def test_evaluations_to_target_and_ecdf_known_answer():
    g, runs, pop = hand_generations()
    finals = metrics.run_finals(g, pop)
    targets = {"f": np.array([3.0, 1.0])}
    hits = metrics.evaluations_to_target(g, runs, targets).set_index(["run_id", "target"])["evaluations"]
    assert hits[("a1", 3.0)] == 4 and hits[("a1", 1.0)] == 12
    assert hits[("a2", 3.0)] == 8 and np.isinf(hits[("a2", 1.0)])
    assert np.isinf(hits[("b1", 3.0)])
    e = metrics.ecdf(metrics.evaluations_to_target(g, runs, targets))
    a = e[e["label"] == "CMA-ES"]
    np.testing.assert_allclose(a["evaluations"], [4, 8, 12])
    np.testing.assert_allclose(a["fraction"], [0.25, 0.5, 0.75])  # 3 of 4 (run, target) pairs
    assert e[e["label"] == "GD"]["fraction"].max() == 0.0
    t = metrics.ecdf_targets(finals, runs)["f"]
    # best final 1, median start bsf over runs (3, 5, 9, 9) = 7: 1 + 6·10^k
    np.testing.assert_allclose(t, 1 + 6 * 10.0 ** np.array(metrics.TARGET_EXPONENTS))


def test_variant_labels_from_differing_config_keys():
    configs = {
        "r1": {"seed": 1, "optimizer.name": "surge", "optimizer.eta0": 0.1, "hydra.job.num": 0},
        "r2": {"seed": 2, "optimizer.name": "surge", "optimizer.eta0": 0.1, "hydra.job.num": 1},
        "r3": {"seed": 1, "optimizer.name": "surge", "optimizer.eta0": 0.3, "hydra.job.num": 2},
        "c1": {"seed": 1, "optimizer.name": "cmaes"},
        "c2": {"seed": 2, "optimizer.name": "cmaes"},
    }
    groups = {"r1": ("f", "surge"), "r2": ("f", "surge"), "r3": ("f", "surge"), "c1": ("f", "cmaes"), "c2": ("f", "cmaes")}
    v = load.variant_labels(configs, groups)
    assert v == {"r1": "eta0=0.1", "r2": "eta0=0.1", "r3": "eta0=0.3", "c1": "", "c2": ""}
    assert style.run_label("surge", v["r3"]) == "SurGE (eta0=0.3)"


def test_objective_keys_make_problems_and_other_keys_make_method_variants():
    """objective.* keys that differ define the problem (pooled over methods); optimizer.* and other
    top-level keys (generations) make method variants; seed and hydra.* make neither."""
    def cfg(method, angle, seed, **extra):
        c = {"seed": seed, "generations": 50, "optimizer.name": method, "objective.name": "rosenbrock",
             "objective.surrogate.angle_deg": angle, "objective.surrogate.kind": "rotated", "hydra.job.num": seed}
        c.update(extra)
        return c

    configs = {
        "c0": cfg("cmaes", 0, 1), "c30": cfg("cmaes", 30, 1),
        "s0a": cfg("surge", 0, 1, **{"optimizer.eta0": 0.1}), "s0b": cfg("surge", 0, 1, **{"optimizer.eta0": 0.3}),
        "s30a": cfg("surge", 30, 2, **{"optimizer.eta0": 0.1}), "s30b": cfg("surge", 30, 2, **{"optimizer.eta0": 0.3}),
        "g0": cfg("gd", 0, 1), "g0long": cfg("gd", 0, 1, generations=100),
        "p1": {"seed": 1, "optimizer.name": "cmaes", "objective.name": "sphere", "objective.dim": 4},
        "p2": {"seed": 2, "optimizer.name": "cmaes", "objective.name": "sphere", "objective.dim": 4},
    }
    objectives = {rid: c["objective.name"] for rid, c in configs.items()}
    methods = {rid: c["optimizer.name"] for rid, c in configs.items()}
    split = load.split_configs(configs, objectives, methods)
    problem = {rid: v["problem"] for rid, v in split.items()}
    variant = {rid: v["variant"] for rid, v in split.items()}
    assert problem["c0"] == problem["s0a"] == problem["g0long"] == "rosenbrock (surrogate.angle_deg=0)"
    assert problem["c30"] == problem["s30b"] == "rosenbrock (surrogate.angle_deg=30)"
    assert problem["p1"] == problem["p2"] == "sphere"  # nothing differs: the plain objective name
    assert split["c30"]["problem_config"] == {"surrogate.angle_deg": 30}
    assert split["c30"]["problem_variant"] == "surrogate.angle_deg=30" and split["p1"]["problem_config"] == {}
    assert variant["c0"] == variant["c30"] == ""  # the angle no longer makes a CMA-ES variant
    assert variant["s0a"] == variant["s30a"] == "eta0=0.1" and variant["s30b"] == "eta0=0.3"
    assert variant["g0"] == "generations=50" and variant["g0long"] == "generations=100"
    assert style.run_label("surge", variant["s0b"]) == "SurGE (eta0=0.3)"
    # a key that differs only in some runs, the others lacking it, does not split them
    partial = {"a": {"objective.name": "f", "objective.w": 1.0}, "b": {"objective.name": "f"}}
    assert load.problem_configs(partial, {"a": "f", "b": "f"}) == {"a": {}, "b": {}}
    two = {"a": {"objective.w": 1.0}, "b": {"objective.w": 2.0}, "c": {}}
    assert load.problem_configs(two, {"a": "f", "b": "f", "c": "f"})["c"] == {"w": None}
    assert load.problem_variant({"w": None}) == "w=unset"


def _problem_runs():
    """CMA-ES and SurGE on two problems of "f" (angle 0 and 90), two seeds each."""
    runs = pd.DataFrame({
        "run_id": [f"{m}{a}_{s}" for m in ("c", "s") for a in (0, 90) for s in (1, 2)],
        "objective": "f", "method": ["cmaes"] * 4 + ["surge"] * 4, "variant": "",
        "seed": [1, 2] * 4,
    })
    runs["label"] = runs["method"].map(style.method_label)
    angles = [0, 0, 90, 90] * 2
    runs["problem_config"] = [{"surrogate.angle_deg": a} for a in angles]
    runs["problem_variant"] = [load.problem_variant(c) for c in runs["problem_config"]]
    runs["problem"] = [style.problem_label("f", v) for v in runs["problem_variant"]]
    finals = pd.DataFrame({"run_id": runs["run_id"], "final_bsf": [5.0, 6.0, 5.0, 6.0, 1.0, 2.0, 8.0, 9.0],
                           "start_bsf": 10.0, "final_gap": 1.0, "time_s": 1.0, "time_grad_s": 0.0,
                           "time_eval_s": 1.0, "evaluations": 10.0})
    return runs, finals


def test_p_values_and_targets_are_per_problem():
    runs, finals = _problem_runs()
    s = metrics.summarise(runs, finals, n_boot=100).set_index(["problem", "label"])
    p0, p90 = "f (surrogate.angle_deg=0)", "f (surrogate.angle_deg=90)"
    assert s.loc[(p0, "SurGE"), "p_value"] == pytest.approx(metrics.rank_sum_p([1, 2], [5, 6]))
    assert s.loc[(p90, "SurGE"), "p_value"] == pytest.approx(metrics.rank_sum_p([8, 9], [5, 6]))
    assert np.isnan(s.loc[(p0, "CMA-ES"), "p_value"])
    t = metrics.ecdf_targets(finals, runs)
    assert set(t) == {p0, p90}
    assert t[p0][0] == pytest.approx(1 + 9 * 10 ** -0.5) and t[p90][0] == pytest.approx(5 + 5 * 10 ** -0.5)


def test_problem_sweeps_and_bias_points_known_answer():
    runs, finals = _problem_runs()
    assert metrics.problem_sweeps(runs) == {"f": "surrogate.angle_deg"}
    b = metrics.bias_points(finals, runs).set_index(["label", "value"])
    assert b.loc[("SurGE", 90.0), "median"] == 8.5 and b.loc[("SurGE", 90.0), "n"] == 2
    assert b.loc[("SurGE", 90.0), "q25"] == 8.25 and b.loc[("SurGE", 90.0), "q75"] == 8.75
    assert b.loc[("CMA-ES", 0.0), "median"] == 5.5
    # not applicable: no problem keys, two keys, a non-numeric key
    plain = runs.assign(problem_config=[{}] * len(runs))
    two = runs.assign(problem_config=[{"a": 1, "b": i} for i in range(len(runs))])
    text = runs.assign(problem_config=[{"kind": k} for k in ["x", "y"] * 4])
    assert metrics.problem_sweeps(plain) == metrics.problem_sweeps(two) == metrics.problem_sweeps(text) == {}
    assert metrics.bias_points(finals, plain).empty
    with pytest.raises(style.SkipFigure):
        fig_bias.plot_bias(metrics.bias_points(finals, plain), plain, Path("/nonexistent"))


def test_landscape_paths_come_from_the_landscape_problem():
    runs, _ = _problem_runs()
    runs = runs.assign(path=runs["run_id"], params=[("x0", "x1")] * len(runs))
    land = lambda cfg: load.Landscape(path=Path("l"), objective="f", params=("x0", "x1"), frame=pd.DataFrame(),
                                      config=cfg)
    assert fig_landscape.pick_path_runs(runs, land({"objective.surrogate.angle_deg": 90})) == ["c90_1", "s90_1"]
    assert fig_landscape.pick_path_runs(runs, land({})) == ["c0_1", "s0_1"]  # unknown: the first problem


def test_bsf_vs_evaluations_reads_each_run_as_a_step_function():
    g = pd.DataFrame({"run_id": ["b1"] * 3 + ["b2"] * 3, "generation": [0, 1, 2] * 2,
                      "evaluations": [1, 2, 3, 2, 4, 6], "bsf": [9.0, 8.0, 7.0, 9.0, 6.0, 5.0]})
    runs = pd.DataFrame({"run_id": ["b1", "b2"], "objective": "f", "method": "gd", "variant": "", "label": "GD"})
    c = metrics.bsf_vs_evaluations(g, runs).set_index("evaluations")
    assert list(c.index) == [1, 2, 3, 4, 6]
    np.testing.assert_allclose(c["n"], [1, 2, 2, 1, 1])  # b2 starts at 2, b1 ends at 3
    np.testing.assert_allclose(c["mean"], [9.0, 8.5, 8.0, 6.0, 5.0])
    assert np.isnan(c.loc[1, "std"]) and c.loc[2, "std"] == pytest.approx(np.sqrt(0.5))
    # equal evaluations per generation: the same numbers as the per-generation curves
    h, hruns, _ = hand_generations()
    e = metrics.bsf_vs_evaluations(h, hruns)
    a = e[e["label"] == "CMA-ES"]
    np.testing.assert_allclose(a["mean"], metrics.bsf_curves(h, hruns).query("label == 'CMA-ES'")["mean"])


def test_best_terms_and_term_summary_known_answer():
    pop = pd.DataFrame({"run_id": ["a1"] * 3 + ["a2"] * 2, "generation": [0, 1, 1, 0, 1], "index": [0, 0, 1, 0, 0],
                        "fitness": [3.0, 1.0, 1.0, 2.0, 4.0], "term_heat": [1.0, 0.2, 0.9, 0.5, 1.0],
                        "term_height": [2.0, 0.8, 0.1, 1.5, 3.0], "term_zz": np.nan})
    runs = pd.DataFrame({"run_id": ["a1", "a2"], "objective": "f", "method": "surge", "variant": "",
                         "label": "SurGE", "seed": [1, 2]})
    assert metrics.term_columns(pop) == ["term_heat", "term_height"]  # all-NaN columns are left out
    best = metrics.best_terms(pop, runs).set_index("run_id")
    assert best.loc["a1", "index"] == 0 and best.loc["a1", "term_heat"] == 0.2  # tie: lowest index
    assert best.loc["a2", "generation"] == 0 and best.loc["a2", "term_height"] == 1.5
    t = metrics.term_summary(best.reset_index(), ["term_heat", "term_height"]).iloc[0]
    assert t["seeds"] == 2 and t["fitness"] == 1.5
    assert t["term_heat"] == pytest.approx(0.35) and t["term_height"] == pytest.approx(1.15)
    md = table.terms_to_markdown(metrics.term_summary(best.reset_index(), ["term_heat", "term_height"]),
                                 ["term_heat", "term_height"], "f")
    assert "| SurGE | 2 | 1.500 | 0.3500 | 1.150 |" in md and "| Method | Seeds | fitness | heat | height |" in md


def test_fmt_num_significant_digits_and_scientific_ends():
    assert table.fmt_num(1.0022) == "1.002" and table.fmt_num(26.9012) == "26.90" and table.fmt_num(1234.5) == "1234"
    assert table.fmt_num(0.0123456) == "0.01235" and table.fmt_num(0.001) == "0.001000"
    assert table.fmt_num(1.53e-4) == "1.530e-04" and table.fmt_num(-2.5e-9) == "-2.500e-09"
    assert table.fmt_num(123456.0) == "1.235e+05" and table.fmt_num(99999.6) == "1.000e+05"  # rounds up to 1e5
    assert table.fmt_num(0) == "0" and table.fmt_num(np.nan) == table.fmt_num(None) == "—"
    runs = pd.DataFrame({"run_id": list("abcd"), "objective": "f", "method": ["cmaes"] * 2 + ["surge"] * 2,
                         "variant": "", "label": ["CMA-ES"] * 2 + ["SurGE"] * 2})
    finals = pd.DataFrame({"run_id": list("abcd"), "final_bsf": [1e-9, 3e-9, 2.0e-7, 2.2e-7], "final_gap": 1e-8,
                           "time_s": 1e-4, "time_grad_s": 0.0, "time_eval_s": 1e-4, "evaluations": 10.0})
    s = metrics.summarise(runs, finals, n_boot=100)
    md, tex = table.to_markdown(s, "f"), table.to_latex(s, "f")
    assert "| CMA-ES | **2.000e-09 ± 1.4e-09** |" in md and "0.000000" not in md  # never all zeros; std: 2 digits
    assert r"\textbf{2.000e-09 $\pm$ 1.4e-09}" in tex and "2.100e-07" in md and "2.100e-07" in tex


def test_style_order_colours_and_fallback():
    """Labels, colours and order come from the packaged optimizer YAMLs' display blocks; an
    unknown method gets a fallback colour no other method of the report has."""
    naming.clear_registered()
    runs = pd.DataFrame({"method": ["surge", "zzz", "cmaes", "surge", "gd"],
                         "variant": ["eta0=0.3", "", "", "eta0=0.1", ""]})
    pal = style.palette(runs)
    assert list(pal) == ["CMA-ES", "GD", "SurGE (eta0=0.1)", "SurGE (eta0=0.3)", "zzz"]
    cmaes_yaml = OmegaConf.load(REPO / "conf" / "optimizer" / "cmaes.yaml").display
    surge_yaml = OmegaConf.load(REPO / "conf" / "optimizer" / "surge.yaml").display
    assert pal["CMA-ES"].colour == cmaes_yaml.colour and style.method_label("cmaes") == cmaes_yaml.label
    assert pal["SurGE (eta0=0.1)"].colour == surge_yaml.colour
    assert pal["SurGE (eta0=0.3)"].colour != pal["SurGE (eta0=0.1)"].colour
    assert pal["zzz"].colour == style.method_colour("zzz") == style.palette(runs.iloc[::-1])["zzz"].colour
    styles = [pal[k].linestyle for k in ("CMA-ES", "GD", "SurGE (eta0=0.1)")]
    assert len({repr(x) for x in styles}) == 3  # every method its own line style, not only a colour
    assert pal["SurGE (eta0=0.3)"].linestyle == pal["SurGE (eta0=0.1)"].linestyle  # variants: shade + marker
    assert pal["SurGE (eta0=0.3)"].marker and not pal["SurGE (eta0=0.1)"].marker
    base = {pal[label].colour for label in ("CMA-ES", "GD", "SurGE (eta0=0.1)")}
    assert pal["zzz"].colour not in base


def test_new_methods_never_share_a_colour():
    """Two methods with no display colour, or one whose colour an earlier method already has,
    each get a colour of their own, independent of the row order."""
    naming.clear_registered()
    naming.register("mine_a", naming.Display("Mine A", colour=None, order=5))
    naming.register("mine_b", naming.Display("Mine B", colour="#0072B2", order=60))  # CMA-ES's colour
    methods = ["cmaes", "mine_a", "mine_b", "surge"] + [f"new{i}" for i in range(20)]
    colours = style.method_colours(methods)
    hexes = [mcolors.to_hex(c) for c in colours.values()]
    assert len(set(hexes)) == len(methods)
    assert colours == style.method_colours(methods[::-1])
    assert colours["cmaes"] == "#0072B2" and colours["mine_b"] != "#0072B2"
    runs = pd.DataFrame({"method": ["surge", "mine_b", "mine_a", "cmaes"], "variant": [""] * 4})
    assert list(style.palette(runs)) == ["Mine A", "CMA-ES", "SurGE", "Mine B"]
    # a YAML that inherits SurGE's display block: its own method, its own label and colour
    naming.register("my_surge", naming.display("surge"))
    naming.disambiguate(["surge", "my_surge"])
    pal = style.palette(pd.DataFrame({"method": ["surge", "my_surge"], "variant": [""] * 2}))
    assert set(pal) == {"SurGE", "SurGE [my_surge]"} and pal["SurGE"].colour != pal["SurGE [my_surge]"].colour
    naming.clear_registered()


def test_table_marks_best_and_formats():
    g, runs, pop = hand_generations()
    s = metrics.summarise(runs, metrics.run_finals(g, pop), n_boot=500)
    md = table.to_markdown(s, "f", ("a",))
    lines = [l for l in md.splitlines() if l.startswith("| CMA-ES") or l.startswith("| GD")]
    assert lines[0].startswith("| CMA-ES | **2.000 ± 1.4** | **2.500** | **1.500**")
    assert "| — |" in lines[1]  # GD has no population gap
    assert "**3**" not in lines[1] and "| 3 |" in lines[1]  # fewest evaluations: the budget, never bold
    tex = table.to_latex(s, "f")
    assert r"\textbf{2.000 $\pm$ 1.4}" in tex and r"\toprule" in tex and "---" in tex


def test_table_names_the_actual_rank_test_baseline():
    g, runs, pop = hand_generations()
    finals = metrics.run_finals(g, pop)
    s = metrics.summarise(runs, finals, baseline="gd", n_boot=200)
    md, tex = table.to_markdown(s, "f", baseline="gd"), table.to_latex(s, "f", baseline="gd")
    assert "| p vs GD |" in md and "p vs CMA-ES" not in md
    assert r"$p$ vs GD" in tex and "CMA-ES" not in tex.split(r"\midrule")[0]
    assert "| p vs CMA-ES |" in table.to_markdown(metrics.summarise(runs, finals, n_boot=200), "f")
    html = table.to_html(s, "f", baseline="gd")  # the HTML page names it too (it printed "{baseline}")
    assert "<th>p vs GD</th>" in html and "{baseline}" not in html
    at = metrics.bsf_at_generations(g, runs, [1], baseline="gd")
    at_html = table.at_generations_to_html(at, "f", baseline="gd")
    assert "<th>generation 1</th>" in at_html and "against GD" in at_html and "(p " in at_html


def test_load_does_not_import_the_plotting_style():
    """analysis.load sets no matplotlib backend: it imports neither analysis.style nor pyplot."""
    code = ("import sys, analysis.load; bad = [m for m in ('analysis.style', 'matplotlib.pyplot', 'seaborn') "
            "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.returncode == 0, out.stdout + out.stderr


# ---------------------------------------------------------------- loading a sweep


def test_load_lists_failed_incomplete_and_empty_runs(records):
    runs = records.runs
    assert len(runs) == 12 + 4 + 8 + 2 + 1
    left = records.not_selected().set_index("status")
    assert set(left.index) == {"failed", "running", "no records"}
    assert left.loc["failed", "error"] == "FloatingPointError: simulator diverged"
    assert left.loc["failed", "generations_done"] == 3 and left.loc["running", "generations_done"] == 5
    sel = records.selected()
    assert (sel.runs["status"] == "complete").all() and len(sel.runs) == 24
    assert set(sel.generations["run_id"]) == set(sel.runs["run_id"])
    assert len(records.landscapes) == 1 and records.landscapes[0].objective == "mups_slice"
    assert records.landscapes[0].params == ("k_s", "l_0")


def test_load_labels_runs_by_config_not_folder(records):
    runs = records.selected().runs
    assert set(runs[runs["objective"] == "mups"]["label"]) == {"CMA-ES", "GD", "SurGE w/o decay", "SurGE"}
    sphere = set(runs[runs["objective"] == "sphere"]["label"])
    assert sphere == {"CMA-ES", "SurGE (eta0=0.1)", "SurGE (eta0=0.3)", "Random search"}  # a packaged method: its YAML label
    gens = records.generations
    assert {"run_id", "generation", "bsf", "mean_k_s", "time_grad_s"} <= set(gens.columns)
    assert len(records.population) > len(gens)


def test_load_never_drops_broken_records_silently(tmp_path):
    ok = write_run(tmp_path / "a", "cmaes", "sphere", 1, generations=3)
    broken = write_run(tmp_path / "b", "cmaes", "sphere", 2, generations=3)
    (broken / "generations.csv").unlink()  # says complete, but its generations are gone
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / "summary.json").write_text(json.dumps({"kind": "landscape", "status": "failed",
                                                               "error": "RuntimeError: boom"}))
    rec = load.load([tmp_path])
    status = dict(zip(rec.runs["path"], rec.runs["status"]))
    assert status == {str(ok): "complete", str(broken): "unreadable"}
    assert rec.landscape_issues and "RuntimeError: boom" in rec.landscape_issues[0][1]
    assert not rec.landscapes


# ---------------------------------------------------------------- figures


def _check(written: style.Written):
    assert [p.suffix for p in written.paths] == [".png", ".pdf"]
    for path in written.paths:
        assert path.is_file() and path.stat().st_size > 1000, path
    assert written.caption


def test_every_figure_function_writes_png_and_pdf(records, tmp_path):
    sel = records.selected()
    finals = metrics.run_finals(sel.generations, sel.population)
    curves = metrics.bsf_curves(sel.generations, sel.runs)
    targets = metrics.ecdf_targets(finals, sel.runs)
    ecdf = metrics.ecdf(metrics.evaluations_to_target(sel.generations, sel.runs, targets))
    mups = sel.runs[sel.runs["objective"] == "mups"]
    pcurves = metrics.param_curves(sel.generations, mups, SPACES["mups"]["params"])
    land = records.landscapes[0]
    _check(fig_bsf.plot_bsf(curves, records.runs, "mups", tmp_path))
    ecurves = metrics.bsf_vs_evaluations(sel.generations, sel.runs)
    written = fig_bsf.plot_bsf(ecurves, records.runs, "mups", tmp_path, x="evaluations", logx=True)
    _check(written)
    assert written.stem == "bsf_evals_mups" and "GD 20" in written.caption  # budgets: 1 candidate + 1 gradient
    _check(fig_terms.plot_terms(sel.population, sel.runs, "mups", tmp_path, records.runs))
    _check(fig_params.plot_params(pcurves, records.runs, "mups", SPACES["mups"]["params"],
                                  SPACES["mups"]["units"], tmp_path))
    _check(fig_ecdf.plot_ecdf(ecdf, records.runs, "mups", targets["mups"], tmp_path))
    _check(fig_spring.plot_spring(sel.runs, sel.generations, finals, "mups", tmp_path, records.runs))
    _check(fig_landscape.plot_landscape(land, sel.generations, sel.runs, tmp_path, records.runs))
    _check(fig_landscape.plot_gradient_fields(land, tmp_path))
    assert fig_landscape.pick_path_runs(sel.runs, land) and len(fig_landscape.pick_path_runs(sel.runs, land)) == 2
    with pytest.raises(style.SkipFigure):
        fig_spring.plot_spring(sel.runs, sel.generations, finals, "sphere", tmp_path)
    no_terms = sel.population.drop(columns=[c for c in sel.population if c.startswith("term_")])
    with pytest.raises(style.SkipFigure, match="no term_"):
        fig_terms.plot_terms(no_terms, sel.runs, "mups", tmp_path)
    with pytest.raises(style.SkipFigure):
        fig_bias.plot_bias(metrics.bias_points(finals, sel.runs), records.runs, tmp_path)  # no problem sweep


def test_report_on_a_problem_sweep_facets_by_problem(tmp_path):
    """A surrogate-angle sweep: the angle makes problems (sections, figures, targets), not variants."""
    root = tmp_path / "multirun"
    i = 0
    for opt in ("cmaes", "surge"):
        for angle in (0, 60):
            for seed in (1, 2):
                write_run(root / str(i), opt, "sphere", seed, generations=4, terms=False,
                          extra_objective=dict(surrogate=dict(kind="rotated", angle_deg=angle)))
                i += 1
    refs = write_refs(tmp_path / "refs.csv", ["sphere (surrogate.angle_deg=0)", "sphere (surrogate.angle_deg=60)"])
    rep = report.build([root], tmp_path / "report", n_boot=200, references=refs)
    assert not rep.failed, rep.failed
    runs = rep.records.runs
    assert set(runs["label"]) == {"CMA-ES", "SurGE"}
    assert set(runs["problem"]) == {"sphere (surrogate.angle_deg=0)", "sphere (surrogate.angle_deg=60)"}
    assert len(rep.summary) == 4 and rep.summary["p_value"].notna().sum() == 2  # SurGE vs CMA-ES, per problem
    out = tmp_path / "report"
    table_md = (out / "table.md").read_text()
    assert "### Objective `sphere`, surrogate.angle_deg=0 " in table_md
    assert "### Objective `sphere`, surrogate.angle_deg=60 " in table_md and "angle_deg=60)" not in table_md
    assert "Per-term cost" not in table_md
    for stem in ("bsf_sphere_surrogate.angle_deg_60", "bsf_evals_sphere_surrogate.angle_deg_0",
                 "suite_ecdf_sphere_surrogate.angle_deg_60", "params_sphere_surrogate.angle_deg_0", "bias_surrogate.angle_deg"):
        assert (out / f"{stem}.png").stat().st_size > 1000, stem
    figures_md = (out / "figures.md").read_text()
    assert "terms (sphere (surrogate.angle_deg=0)): no term_<t> columns" in figures_md
    assert "sphere (surrogate.angle_deg=60)" in (out / "runs.md").read_text()


def test_spring_designs_fill_inactive_parameters_with_nominal():
    d = fig_spring.full_design({"k_s": 8000.0, "l_0": 0.10})
    np.testing.assert_allclose(d, [8000.0, 0.10, 0.10, 0.02])
    q, tau = fig_spring.torque_curve(d, n=50)
    assert q.shape == tau.shape == (50,) and np.isfinite(tau).all()


def test_report_skips_landscape_figures_without_landscape(tmp_path):
    root = tmp_path / "out"
    for seed in (1, 2):
        write_run(root / f"job{seed}", "cmaes", "sphere", seed, generations=4)
    rep = report.build([root], tmp_path / "report", n_boot=200)
    assert not rep.failed
    figures_md = (tmp_path / "report" / "figures.md").read_text()
    assert "no landscape.csv" in figures_md and "spring (sphere)" in figures_md
    assert (tmp_path / "report" / "bsf_sphere.png").stat().st_size > 0
    assert "BSF at generations" not in (tmp_path / "report" / "table.md").read_text()  # only when asked
    assert not (tmp_path / "report" / "bsf_at_generations.csv").exists()


# ---------------------------------------------------------------- end to end


def test_cli_end_to_end(sweep, tmp_path, capsys):
    """`python -m analysis`'s main in-process (the fresh-process smoke is in tests/test_entries.py)."""
    from analysis.__main__ import main

    out = tmp_path / "report"
    refs = write_refs(tmp_path / "refs.csv", ["mups", "mups_slice", "sphere"])
    code = main([str(sweep), "--out", str(out), "--bootstrap", "200", "--at-generations", "2,5", "--references",
                 str(refs)])
    captured = capsys.readouterr()
    assert code == 0, captured.out + captured.err
    assert "left out [failed]" in captured.out and "left out [running]" in captured.out
    for name in ("table.md", "table.tex", "figures.md", "runs.md", "runs.csv", "summary.csv"):
        assert (out / name).stat().st_size > 0, name
    stems = ["bsf_mups", "bsf_evals_mups", "params_mups", "suite_ecdf_mups", "terms_mups", "spring_mups", "bsf_sphere",
             "landscape_mups_slice", "gradient_fields_mups_slice"]
    for stem in stems:
        for ext in ("png", "pdf"):
            assert (out / f"{stem}.{ext}").stat().st_size > 1000, stem
    figures_md = (out / "figures.md").read_text()
    assert all(f"**{stem}**" in figures_md for stem in stems) and "## Failed" not in figures_md
    table_md = (out / "table.md").read_text()
    assert "| SurGE w/o decay |" in table_md and "SurGE (eta0=0.3)" in table_md and "**" in table_md
    assert "#### Per-term cost of the best design, `mups`" in table_md and "| heat | height |" in table_md
    assert "bias (final BSF vs swept objective key): no objective" in figures_md  # no problem sweep here
    at = pd.read_csv(out / "bsf_at_generations.csv")  # --at-generations: the BSF at 2 and 5, compared
    assert set(at["generation"]) == {2, 5} and at["bsf_mean"].notna().all()
    assert "#### BSF at generations 2, 5, `mups`" in table_md
    assert "BSF at generations 2, 5, mups" in (out / "index.html").read_text()
    runs_md = (out / "runs.md").read_text()
    assert "Landscape records" in runs_md
    assert "FloatingPointError: simulator diverged" in runs_md and "running" in runs_md and "no records" in runs_md


def test_cli_rejects_bad_generations_before_any_work(sweep, tmp_path, capsys):
    from analysis.__main__ import main

    for bad in ("5,x", "-1", "2.5"):
        with pytest.raises(SystemExit) as exc:
            main([str(sweep), "--out", str(tmp_path / "bad"), "--at-generations", bad])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert "--at-generations: must be comma-separated integers >= 0" in err and "Traceback" not in err
        assert not (tmp_path / "bad").exists()


def test_cli_help_documents_usage(capsys):
    from analysis.__main__ import main

    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    stdout = capsys.readouterr().out
    assert exc.value.code == 0 and "RUN_OR_SWEEP_DIRS" in stdout and "--out" in stdout
    assert "PROBLEM" in stdout and "--evals-axis" in stdout and "--bsf-yscale" in stdout
