"""The CLI end to end: records on disk, multiruns, determinism, clear errors, failure traces."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg, run_cli

from objectives.space import ConfigError
from surge_bench.records import strip_timing
from surge_bench.run import build, run

SMALL = ["objective=rosenbrock", "generations=4"]


def run_dirs(root):
    return sorted(p.parent for p in root.rglob("summary.json"))


def test_single_run_writes_complete_records(tmp_path):
    out = tmp_path / "run"
    res = run_cli(["optimizer=surge", *SMALL, "seed=0", f"hydra.run.dir={out}"], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["generations_done"] == 4 and summary["seed"] == 0
    assert summary["optimizer"] == "surge" and summary["objective"] == "rosenbrock"
    assert set(summary["versions"]) >= {"python", "torch", "mujoco", "cma", "hydra-core"}
    gens = pd.read_csv(out / "generations.csv")
    pop = pd.read_csv(out / "population.csv")
    assert list(gens.generation) == [0, 1, 2, 3]
    assert {"evaluations", "gen_best", "bsf", "pop_mean_fitness", "sigma", "eta", "grad_norm", "shift_norm",
            "time_s", "mean_x0", "bsf_x3"} <= set(gens.columns)
    assert list(gens.columns[-4:]) == ["time_s", "time_grad_s", "time_eval_s", "time_update_s"]
    assert np.all(np.diff(gens.bsf) <= 0) and gens.evaluations.iloc[-1] == 4 * 17 == summary["evaluations"]
    assert len(pop) == 4 * 16 and {"generation", "index", "x0", "x_x0", "fitness", "flagged"} <= set(pop.columns)
    assert summary["final_bsf"] == pytest.approx(pop.fitness.min())
    assert summary["final_population_gap"] == pytest.approx(pop[pop.generation == 3].fitness.mean() - pop.fitness.min())
    assert (out / ".hydra" / "config.yaml").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # nothing written into the cwd
    assert "gen   3" in (out / "surge_bench.log").read_text()  # a log line per generation, in the run's log file
    assert "gen   3" not in res.stderr + res.stdout  # ... not on the console (DEBUG)


def test_multirun_of_all_optimizers_writes_complete_records(tmp_path):
    sweep = tmp_path / "sweep"
    res = run_cli(["-m", "optimizer=cmaes,surge,surge_nodecay,gd,guided_es", *SMALL, "seed=0,1",
                   f"hydra.sweep.dir={sweep}", "hydra/launcher=basic"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0, res.stderr
    dirs = run_dirs(sweep)
    assert len(dirs) == 10
    summaries = [json.loads((d / "summary.json").read_text()) for d in dirs]
    assert all(s["status"] == "complete" for s in summaries)
    assert {s["optimizer"] for s in summaries} == {"cmaes", "surge", "surge_nodecay", "gd", "guided_es"}
    assert all(len(pd.read_csv(d / "generations.csv")) == 4 for d in dirs)


def _records(run_dir):
    return strip_timing(run_dir / "generations.csv"), (run_dir / "population.csv").read_bytes()


def test_same_seed_gives_identical_records_alone_serial_and_under_joblib(tmp_path):
    args = ["optimizer=surge", "objective=rastrigin", "objective.surrogate.kind=noisy",
            "objective.surrogate.relative_noise=0.5", "generations=5"]
    alone = tmp_path / "alone"
    assert run_cli([*args, "seed=3", f"hydra.run.dir={alone}"], cwd=tmp_path, in_process=True).returncode == 0
    found = {}
    for launcher, extra in (("basic", []), ("cores", ["hydra.launcher.n_jobs=2"])):
        sweep = tmp_path / launcher
        res = run_cli(["-m", *args, "seed=2,3", f"hydra/launcher={launcher}", *extra, f"hydra.sweep.dir={sweep}"],
                      cwd=tmp_path, in_process=True)
        assert res.returncode == 0, res.stderr
        found[launcher] = next(d for d in run_dirs(sweep) if json.loads((d / "summary.json").read_text())["seed"] == 3)
    ref = _records(alone)
    assert _records(found["basic"]) == ref
    assert _records(found["cores"]) == ref
    other = next(d for d in run_dirs(tmp_path / "cores") if d != found["cores"])
    assert _records(other) != ref


@pytest.mark.parametrize("override, field", [
    ("optimizer.popsize=1", "optimizer.popsize"),
    ("optimizer.sigma0=0", "optimizer.sigma0"),
    ("optimizer.sigma0=-0.1", "optimizer.sigma0"),
    ("optimizer.eta0=-0.1", "optimizer.eta0"),
    ("optimizer.schedule=exponential", "optimizer.schedule"),
    ("objective.x0=3.0", "objective.x0"),
    ("objective.lower=2.0", "objective.bounds"),
    ("objective.x0=[0.0,0.0]", "objective.x0"),
    ("generations=0", "generations"),
    ("seed=-1", "seed"),
])
def test_invalid_settings_fail_before_the_run_with_one_clear_line(override, field):
    cfg = compose_cfg(["optimizer=surge", "objective=sphere", override])
    with pytest.raises(ConfigError) as err:
        build(cfg)
    message = str(err.value)
    assert message.startswith(field) and "\n" not in message
    assert any(word in message for word in ("must", "allowed", "outside", "expected", "lower"))


def test_unknown_schedule_lists_the_allowed_values():
    with pytest.raises(ConfigError, match="allowed: cosine, constant, linear"):
        build(compose_cfg(["optimizer=surge", "objective=sphere", "optimizer.schedule=exp"]))


def test_gradient_optimizer_on_value_only_objective_is_a_clear_error(tmp_path):
    out = tmp_path / "bad"
    res = run_cli(["optimizer=surge", "objective=bbob", f"hydra.run.dir={out}"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2
    lines = [l for l in res.stderr.splitlines() if l.startswith("surge-bench: config error:")]
    assert len(lines) == 1 and "surrogate" in lines[0]
    assert json.loads((out / "summary.json").read_text())["status"] == "failed"


def test_cli_config_error_exit_code_and_message(tmp_path):
    res = run_cli(["optimizer=cmaes", "objective=sphere", "optimizer.popsize=1", f"hydra.run.dir={tmp_path / 'r'}"],
                  cwd=tmp_path, in_process=True)
    assert res.returncode == 2
    assert "surge-bench: config error: optimizer.popsize: must be an integer >= 2, got 1" in res.stderr


def test_a_run_that_dies_leaves_its_records_and_says_failed(tmp_path, monkeypatch):
    cfg = compose_cfg(["optimizer=cmaes", "objective=sphere", "generations=6"])
    from optimizers.cmaes import CMAES

    real = CMAES._tell
    calls = {"n": 0}

    def dying_tell(self, X, ev):
        calls["n"] += 1
        if calls["n"] == 4:
            raise RuntimeError("simulated crash")
        return real(self, X, ev)

    monkeypatch.setattr(CMAES, "_tell", dying_tell)
    with pytest.raises(RuntimeError):
        run(cfg, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "simulated crash" in summary["error"]
    assert len(pd.read_csv(tmp_path / "generations.csv")) == 3
    assert len(pd.read_csv(tmp_path / "population.csv")) == 3 * 16


def test_summary_says_running_while_the_run_goes(tmp_path, monkeypatch):
    cfg = compose_cfg(["optimizer=cmaes", "objective=sphere", "generations=3"])
    seen = []
    from surge_bench import records

    real = records.Recorder.write

    def spying_write(self, g, gen):
        row = real(self, g, gen)
        seen.append(json.loads(self.summary_path.read_text())["status"])
        return row

    monkeypatch.setattr(records.Recorder, "write", spying_write)
    run(cfg, tmp_path)
    assert seen == ["running"] * 3
    assert json.loads((tmp_path / "summary.json").read_text())["status"] == "complete"
