"""The learned-surrogate and Bayesian-optimization peers (optimizers/lq_cmaes.py,
optimizers/optuna_peer.py) against their libraries driven directly on the same seed, bit for bit;
their records (only truly evaluated designs) and their errors."""
from __future__ import annotations

import sys
import warnings

import cma
import numpy as np
import pytest
from cma.fitness_models import SurrogatePopulation
from conftest import compose_cfg

from objectives.base import rank_flagged_last
from objectives.space import ConfigError
from surge_bench.run import build, run
from surge_bench.seeding import generators


def make(optimizer: str, objective: str = "rosenbrock", seed: int = 1, extra=()):
    return build(compose_cfg([f"optimizer={optimizer}", f"objective={objective}", f"seed={seed}", *extra]))


def true_fitness(objective, x) -> float:
    return float(rank_flagged_last(objective.evaluate_detailed(np.asarray(x, float)[None, :]), objective.penalty).fitness[0])


def pycma_lq_loop(objective, seed: int, generations: int):
    """pycma's fmin_lq_surr2 loop (ask -> SurrogatePopulation -> tell -> inject model.xopt), the
    CMA-ES options of optimizers/cmaes.py, the run's optimizer generator as randn."""
    rng, space = generators(seed)["optimizer"], objective.space
    options = {"seed": np.nan, "randn": lambda *shape: rng.standard_normal(shape),
               "bounds": [space.lower.tolist(), space.upper.tolist()], "popsize": 16, "verbose": -9,
               "verb_log": 0, "verb_disp": 0, "verb_filenameprefix": "", "signals_filename": "", "maxiter": np.inf}
    evaluated = []

    def fitness(x):
        evaluated.append((np.array(x, float), true_fitness(objective, x)))
        return evaluated[-1][1]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        es = cma.CMAEvolutionStrategy(space.x0.tolist(), 0.2, options)
        surrogate = SurrogatePopulation(fitness)
        per_generation = []
        for _ in range(generations):
            before = len(evaluated)
            X = es.ask()
            F = surrogate(X)
            es.tell(X, F)
            es.inject([surrogate.model.xopt])
            per_generation.append(evaluated[before:])
    return per_generation


def test_lq_cmaes_equals_pycmas_own_lq_loop_bit_for_bit():
    obj, opt = make("lq_cmaes", seed=3)
    gens = [opt.step(obj, g) for g in range(12)]
    reference = pycma_lq_loop(make("lq_cmaes", seed=3)[0], seed=3, generations=12)
    for gen, ref in zip(gens, reference):
        assert gen.evaluations == len(ref) == gen.candidates.shape[0] == gen.evaluation.fitness.shape[0]
        assert np.array_equal(gen.candidates, np.stack([x for x, _ in ref]))
        assert np.array_equal(gen.evaluation.fitness, np.array([f for _, f in ref]))
        assert gen.extras["lq_true_evaluations"] == len(ref)
    counts = [g.evaluations for g in gens]
    assert counts[0] >= 1 and min(counts) < 16  # the model saves true evaluations


def test_lq_cmaes_records_only_true_evaluations(tmp_path):
    cfg = compose_cfg(["optimizer=lq_cmaes", "objective=rosenbrock", "seed=2", "generations=6"])
    summary = run(cfg, tmp_path / "a")
    population = (tmp_path / "a" / "population.csv").read_text().splitlines()
    generations = (tmp_path / "a" / "generations.csv").read_text().splitlines()
    header = generations[0].split(",")
    counted = [int(r.split(",")[header.index("evaluations")]) for r in generations[1:]]
    true = [int(r.split(",")[header.index("lq_true_evaluations")]) for r in generations[1:]]
    assert summary["status"] == "complete" and summary["evaluations"] == counted[-1] == len(population) - 1
    assert np.array_equal(np.diff([0, *counted]), true)
    assert header[-1] == "time_update_s" and "lq_true_evaluations" in header


def optuna_direct(objective, seed: int, sampler: str, generations: int, popsize: int):
    """Optuna driven directly: same seeded sampler, x0 enqueued, popsize asks then the tells."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    space = objective.space
    study_seed = int(generators(seed)["optimizer"].integers(0, 2**32))
    samplers = {"gp": lambda: optuna.samplers.GPSampler(seed=study_seed, warn_independent_sampling=False),
                "tpe": lambda: optuna.samplers.TPESampler(seed=study_seed)}
    dists = {n: optuna.distributions.FloatDistribution(float(lo), float(hi))
             for n, lo, hi in zip(space.names, space.lower, space.upper)}
    study = optuna.create_study(direction="minimize", sampler=samplers[sampler]())
    study.enqueue_trial(dict(zip(space.names, space.x0.tolist())))
    out = []
    for _ in range(generations):
        trials = [study.ask(dists) for _ in range(popsize)]
        X = np.array([[t.params[n] for n in space.names] for t in trials])
        f = rank_flagged_last(objective.evaluate_detailed(X), objective.penalty).fitness
        for t, v in zip(trials, f.tolist()):
            study.tell(t, v)
        out.append((X, f))
    return out


# popsize 6 x 2 for the GP: trials 11 and 12 come from the GP (10 start-up trials), the 12th
# with the 11th still running (qLogEI); a 16-trial GP batch takes a minute here
@pytest.mark.parametrize("optimizer,sampler,generations,popsize", [("optuna_tpe", "tpe", 3, 16), ("optuna_gp", "gp", 2, 6)])
def test_optuna_peer_equals_optuna_driven_directly(optimizer, sampler, generations, popsize):
    pop = [f"optimizer.popsize={popsize}"]
    obj, opt = make(optimizer, seed=4, extra=pop)
    gens = [opt.step(obj, g) for g in range(generations)]
    reference = optuna_direct(make(optimizer, seed=4)[0], 4, sampler, generations, popsize)
    assert np.array_equal(gens[0].candidates[0], obj.space.x0)  # the start design is the first trial
    assert np.array_equal(gens[0].mean, obj.space.x0)
    for gen, (X, f) in zip(gens, reference):
        assert np.array_equal(gen.candidates, X) and np.array_equal(gen.evaluation.fitness, f)
        assert gen.evaluations == popsize and gen.timings["update_s"] > 0
    pool = np.concatenate([g.candidates for g in gens[:-1]])
    fit = np.concatenate([g.evaluation.fitness for g in gens[:-1]])
    assert np.array_equal(gens[-1].mean, pool[np.argmin(fit)])  # the best trial so far
    other = make(optimizer, seed=5, extra=pop)
    assert not np.array_equal(gens[0].candidates, other[1].step(other[0], 0).candidates)  # the seed decides


def test_optuna_peer_is_quiet(capfd):
    obj, opt = make("optuna_tpe", seed=1)
    opt.step(obj, 0)
    out = capfd.readouterr()
    assert "[I " not in out.err + out.out and "[W " not in out.err + out.out


def test_optuna_errors_name_the_field_and_the_extra(monkeypatch):
    with pytest.raises(ConfigError, match=r"optimizer.sampler: must be one of gp, tpe, got 'cmaes'"):
        make("optuna_gp", extra=["optimizer.sampler=cmaes"])
    monkeypatch.setitem(sys.modules, "optuna", None)
    with pytest.raises(ConfigError, match=r"optional extra 'peers': pip install -e '\.\[peers\]' \(optuna\)"):
        make("optuna_tpe")
