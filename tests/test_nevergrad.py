"""The Nevergrad peer plugin (optimizers/ng.py) with the real nevergrad: records, determinism
(the run's generator alone decides the candidates; numpy's global RNG is left as it was), bounds,
evaluation counts, the recommendation as the sampling mean, and every documented error."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from conftest import ROOT, compose_cfg, run_cli

from objectives.space import ConfigError
from optimizers import ng as ng_plugin
from surge_bench.records import strip_timing
from surge_bench.run import build, run

PEERS = ["ng_de", "ng_ngopt", "ng_cma"]


def make(optimizer: str, objective: str = "rosenbrock", seed: int = 1, extra=()):
    return build(compose_cfg([f"optimizer={optimizer}", f"objective={objective}", f"seed={seed}", *extra]))


def steps(optimizer, generations=4, seed=1, objective="rosenbrock", extra=()):
    obj, opt = make(optimizer, objective, seed, [f"generations={generations}", *extra])
    return opt, [opt.step(obj, g) for g in range(generations)]


def global_state():
    state = np.random.get_state()
    return state[1].copy(), state[2:]


@pytest.mark.parametrize("optimizer", PEERS)
def test_peer_is_deterministic_and_leaves_the_global_rng_alone(optimizer):
    np.random.seed(7)
    before = global_state()
    _, a = steps(optimizer, seed=3)
    after = global_state()
    assert np.array_equal(before[0], after[0]) and before[1] == after[1]  # NgIohTuned draws globally inside
    np.random.seed(99)  # a different global state must not change the run either
    _, b = steps(optimizer, seed=3)
    _, c = steps(optimizer, seed=4)
    for ga, gb in zip(a, b):
        assert np.array_equal(ga.candidates, gb.candidates) and np.array_equal(ga.mean, gb.mean)
        assert ga.sigma == gb.sigma
    assert not np.array_equal(a[0].candidates, c[0].candidates)


@pytest.mark.parametrize("optimizer", ["ng_de", "ng_cma"])
def test_candidates_respect_the_bounds_and_evaluations_are_counted(optimizer):
    # start at 1.8, optimum at 3 outside the box [-2, 2]: the search presses against the upper bound
    opt, gens = steps(optimizer, generations=6, objective="sphere", extra=["objective.center=3.0", "objective.x0=1.8"])
    for gen in gens:
        assert gen.candidates.shape == (16, 4) and gen.evaluations == 16
        assert np.all(gen.candidates >= -2.0) and np.all(gen.candidates <= 2.0)
        assert np.all(gen.mean >= -2.0) and np.all(gen.mean <= 2.0)
        assert np.isfinite(gen.sigma) and gen.sigma > 0
    assert opt.budget == 16 * 6
    assert max(g.candidates.max() for g in gens) > 1.95  # it does reach the bound
    _, small = steps(optimizer, generations=2, objective="sphere", extra=["optimizer.popsize=6"])
    assert [g.evaluations for g in small] == [6, 6] and small[0].candidates.shape == (6, 4)


def test_sampling_mean_is_the_recommendation_of_what_was_told():
    """DE recommends the best candidate told so far; the first generation is centred on x0."""
    obj, opt = make("ng_de", "sphere", 2, ["generations=5"])
    gens = [opt.step(obj, g) for g in range(5)]
    assert np.array_equal(gens[0].mean, obj.space.x0)
    for g in range(1, 5):
        pool = np.concatenate([x.candidates for x in gens[:g]])
        f = np.concatenate([x.evaluation.fitness for x in gens[:g]])
        assert np.allclose(gens[g].mean, pool[np.argmin(f)])


def test_records_of_a_peer_run_and_byte_identical_reruns(tmp_path):
    cfg = compose_cfg(["optimizer=ng_ngopt", "objective=rosenbrock", "seed=5", "generations=4"])
    a, b = tmp_path / "a", tmp_path / "b"
    summary = run(cfg, a)
    run(cfg, b)
    assert summary["status"] == "complete" and summary["optimizer"] == "ng_ngopt" and summary["evaluations"] == 64
    lines = (a / "generations.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert len(lines) == 5
    assert [int(row.split(",")[header.index("evaluations")]) for row in lines[1:]] == [16, 32, 48, 64]
    assert len((a / "population.csv").read_text().splitlines()) == 1 + 64
    assert strip_timing(a / "generations.csv") == strip_timing(b / "generations.csv")
    assert (a / "population.csv").read_bytes() == (b / "population.csv").read_bytes()
    assert json.loads((a / "summary.json").read_text())["final_bsf"] == summary["final_bsf"]


def test_any_registered_name_through_the_generic_config():
    opt, gens = steps("nevergrad", generations=2, extra=["optimizer.method=PSO"])
    assert opt.method == "PSO" and "PSO" in opt.selected and len(gens) == 2


def test_unknown_method_lists_close_matches():
    with pytest.raises(ConfigError, match=r"optimizer.method: unknown Nevergrad optimizer 'TwoPointDE'; "
                                          r"close matches: TwoPointsDE"):
        make("nevergrad", extra=["optimizer.method=TwoPointDE"])
    with pytest.raises(ConfigError, match="close matches: TwoPointsDE"):  # wrong case
        make("nevergrad", extra=["optimizer.method=twopointsde"])


def test_unknown_method_on_the_command_line_is_one_line_and_exit_2(tmp_path):
    res = run_cli(["optimizer=nevergrad", "optimizer.method=NotAnOptimizer", "objective=sphere",
                   f"hydra.run.dir={tmp_path / 'run'}"], cwd=ROOT, in_process=True)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1].startswith(
        "surge-bench: config error: optimizer.method: unknown Nevergrad optimizer 'NotAnOptimizer'")
    assert "Traceback" not in res.stderr


def test_missing_extra_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "nevergrad", None)  # as if nevergrad were not installed
    with pytest.raises(ConfigError, match=r"optional extra 'peers': pip install -e '\.\[peers\]'"):
        make("ng_de")


def test_metamodel_without_scikit_learn_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "sklearn", None)
    with pytest.raises(ConfigError, match=r"needs scikit-learn: pip install -e '\.\[peers\]'"):
        make("nevergrad", extra=["optimizer.method=MetaModel"])


def test_metamodel_under_numpy_2_4_fails_before_the_run_with_the_reason():
    if not ng_plugin.metamodel_broken_by_numpy():  # an older numpy: NGOpt's MetaModel just runs
        _, gens = steps("nevergrad", generations=3, extra=["optimizer.method=NGOpt"])
        assert len(gens) == 3
        return
    for method in ("NGOpt", "MetaModel", "NGOptRW"):  # NGOptRW: a MetaModel inside its portfolio
        with pytest.raises(ConfigError, match=rf"'{method}' selects a MetaModel .*facebookresearch/nevergrad#1612"):
            make("nevergrad", extra=[f"optimizer.method={method}"])


def test_method_that_cannot_take_a_batch_says_so_quietly(capfd):
    with pytest.raises(ConfigError, match=r"'BFGS' cannot run with 16 candidates per generation"):
        make("nevergrad", extra=["optimizer.method=BFGS"])
    assert "Exception ignored" not in capfd.readouterr().err  # nevergrad's __del__ complaint is swallowed


def test_settings_are_checked():
    with pytest.raises(ConfigError, match="optimizer.sigma0"):
        make("ng_de", extra=["optimizer.sigma0=-1"])
    with pytest.raises(ConfigError, match="optimizer.popsize"):
        make("ng_de", extra=["optimizer.popsize=1"])
    opt, _ = steps("ng_de", generations=1, extra=["optimizer.sigma0=null"])  # nevergrad's own scale
    assert opt.sigma0 is None
    space = opt.space  # nevergrad's default for a bounded Array: (upper - lower) / 6 per axis, not 1.0
    np.testing.assert_allclose(opt.opt.parametrization.sigma.value, (space.upper - space.lower) / 6)
    opt, _ = steps("ng_de", generations=1)
    assert opt.opt.parametrization.sigma.value == 0.2


def test_a_metamodel_failing_mid_run_becomes_the_clear_error():
    """A MetaModel nested where the up-front check cannot see it fails inside nevergrad's metamodel
    module; the plugin turns that TypeError into the same one-line reason."""
    _, opt = make("ng_de")
    namespace = {"np": np}
    exec(compile("def predict():\n    return float(np.ones(2))\n",  # the failing call, as nevergrad makes it
                 "site-packages/nevergrad/optimization/metamodel.py", "exec"), namespace)
    with pytest.raises(ConfigError, match=r"'TwoPointsDE' ran into a MetaModel, .*facebookresearch/nevergrad#1612"):
        with opt._nevergrad():
            namespace["predict"]()
    with pytest.raises(TypeError):  # any other TypeError passes through unchanged
        with opt._nevergrad():
            float(np.ones(2))


def test_the_real_metamodel_failure_is_caught_where_it_happens(monkeypatch):
    if not ng_plugin.metamodel_broken_by_numpy():
        pytest.skip("numpy < 2.4: nevergrad's MetaModel works here")
    monkeypatch.setattr(ng_plugin, "metamodel_broken_by_numpy", lambda: False)  # skip the up-front check
    with pytest.raises(ConfigError, match=r"'NGOpt' ran into a MetaModel, .*#1612"):
        steps("nevergrad", generations=4, extra=["optimizer.method=NGOpt"])
