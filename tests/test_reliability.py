"""Sweeps you can trust: folders that never collide or get reused silently, kill-and-resume,
NaN kept out of the optimizers, heartbeats, and an analysis that survives bad records."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import compose_cfg, run_cli

from analysis import load
from objectives.base import Evaluation, rank_flagged_last
from objectives.space import ConfigError, box_space
from optimizers.base import CountingObjective
from surge_bench import resources
from surge_bench.records import heartbeat, strip_timing, write_json
from surge_bench.run import instantiate_plugin, run
from surge_bench.seeding import generators

FAST = ["objective=rosenbrock", "generations=3"]


def snapshot(root: Path) -> dict:
    """Every file under root with its bytes and mtime (to prove nothing changed)."""
    return {str(p.relative_to(root)): (p.read_bytes(), p.stat().st_mtime_ns) for p in sorted(root.rglob("*")) if p.is_file()}


def records(run_dir: Path) -> tuple[bytes, bytes]:
    return strip_timing(run_dir / "generations.csv"), (run_dir / "population.csv").read_bytes()


# ---------------------------------------------------------------- folders


def test_two_runs_started_together_get_two_folders_with_unmixed_records(tmp_path):
    env = dict(os.environ, PYTHONHASHSEED="0")
    cmd = [sys.executable, "-m", "surge_bench", *FAST, "optimizer=cmaes"]
    procs = [subprocess.Popen([*cmd, f"optimizer.sigma0={s}"], cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for s in (0.2, 0.5)]
    assert [p.wait(timeout=300) for p in procs] == [0, 0]
    dirs = sorted((tmp_path / "outputs" / "runs").iterdir())
    assert len(dirs) == 2
    sigmas = set()
    for d in dirs:
        summary = json.loads((d / "summary.json").read_text())
        assert summary["status"] == "complete" and summary["generations_done"] == 3
        gens = (d / "generations.csv").read_text().splitlines()
        assert [line.split(",")[0] for line in gens[1:]] == ["0", "1", "2"]
        sigmas.add(float(gens[1].split(",")[gens[0].split(",").index("sigma")]))
    assert sigmas == {0.2, 0.5}


def test_two_runs_aimed_at_one_folder_one_is_refused(tmp_path):
    env = dict(os.environ, PYTHONHASHSEED="0")
    out = tmp_path / "same"
    cmd = [sys.executable, "-m", "surge_bench", *FAST, f"hydra.run.dir={out}"]
    procs = [subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    codes = sorted(p.wait(timeout=300) for p in procs)
    assert codes == [0, 2]
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"
    assert len((out / "generations.csv").read_text().splitlines()) == 1 + 3


def test_rerun_without_a_switch_is_refused_and_changes_nothing(tmp_path):
    out = tmp_path / "run"
    assert run_cli([*FAST, f"hydra.run.dir={out}"], cwd=tmp_path, in_process=True).returncode == 0
    before = snapshot(out)
    res = run_cli([*FAST, "optimizer.sigma0=0.5", f"hydra.run.dir={out}"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert f"hydra.run.dir: {out} already holds a run (status complete); pass resume=true" in res.stderr
    assert "overwrite=true" in res.stderr
    assert snapshot(out) == before


def test_resume_skips_a_complete_run_refuses_a_changed_one_and_overwrite_replaces(tmp_path):
    out = tmp_path / "run"
    assert run_cli([*FAST, f"hydra.run.dir={out}"], cwd=tmp_path, in_process=True).returncode == 0
    first = records(out)
    summary = json.loads((out / "summary.json").read_text())
    res = run_cli([*FAST, f"hydra.run.dir={out}", "resume=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0 and "skipped" in res.stdout + res.stderr
    assert json.loads((out / "summary.json").read_text()) == summary  # untouched
    res = run_cli([*FAST, "optimizer.sigma0=0.5", f"hydra.run.dir={out}", "resume=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "holds a complete run of a different config" in res.stderr
    assert records(out) == first
    res = run_cli([*FAST, "optimizer.sigma0=0.5", f"hydra.run.dir={out}", "overwrite=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0
    assert records(out) != first and json.loads((out / "summary.json").read_text())["config_hash"] != summary["config_hash"]


def test_run_refuses_a_folder_with_records_when_called_directly(tmp_path):
    cfg = compose_cfg(FAST)
    run(cfg, tmp_path / "r")
    before = snapshot(tmp_path / "r")
    with pytest.raises(ConfigError, match="already holds a run"):
        run(cfg, tmp_path / "r")
    assert snapshot(tmp_path / "r") == before


def test_concurrent_summary_writers_never_collide_on_a_temp_file(tmp_path):
    path, errors = tmp_path / "summary.json", []

    def writer(k):
        try:
            for i in range(200):
                write_json(path, {"writer": k, "i": i})
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
    [t.start() for t in threads]
    [t.join() for t in threads]
    assert errors == [] and json.loads(path.read_text())["i"] == 199
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


# ---------------------------------------------------------------- kill and resume


SWEEP = ["-m", "hydra/launcher=basic", "objective=rosenbrock", "generations=150", "optimizer=cmaes,surge", "seed=0,1"]


def test_sweep_killed_partway_and_resumed_equals_an_uninterrupted_sweep(tmp_path):
    killed, clean = tmp_path / "killed", tmp_path / "clean"
    env = dict(os.environ, PYTHONHASHSEED="0")
    proc = subprocess.Popen([sys.executable, "-m", "surge_bench", *SWEEP, f"hydra.sweep.dir={killed}"], cwd=tmp_path,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 240
    while time.time() < deadline and not list(killed.glob("1_*/generations.csv")):
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    job1 = next(killed.glob("1_*"))
    assert json.loads((job1 / "summary.json").read_text())["status"] == "running"

    recs = load.load([killed])  # before the resume: what analysis makes of the killed sweep
    status = dict(zip(recs.runs["path"], recs.runs["status"]))
    assert status[str(job1)] == "interrupted" and "is gone" in recs.runs.set_index("path").loc[str(job1), "error"]
    missing = [what for _, what in recs.record_issues if "has no records" in what]
    assert len(missing) == 2 and missing[-1].startswith("planned job 3 (") and "optimizer=surge seed=1) has no" in missing[-1]

    res = run_cli([*SWEEP, f"hydra.sweep.dir={killed}", "resume=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0, res.stderr
    assert "4 jobs: 4 complete (1 skipped as already complete)" in res.stderr
    assert run_cli([*SWEEP, f"hydra.sweep.dir={clean}"], cwd=tmp_path, in_process=True).returncode == 0
    for job in sorted(p.name for p in clean.iterdir() if p.is_dir()):
        assert records(killed / job) == records(clean / job), job
        assert json.loads((killed / job / "summary.json").read_text())["status"] == "complete"
    assert not [w for w in load.load([killed]).record_issues]


def test_resumed_sweep_keeps_the_earlier_plan_and_refuses_without_a_switch(tmp_path):
    sweep = tmp_path / "s"
    args = ["-m", "hydra/launcher=basic", *FAST, "seed=0,1", f"hydra.sweep.dir={sweep}"]
    assert run_cli(args, cwd=tmp_path, in_process=True).returncode == 0
    before = snapshot(sweep)
    res = run_cli(args, cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "hydra.sweep.dir" in res.stderr and snapshot(sweep) == before
    res = run_cli([*args, "resume=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0 and "2 jobs: 2 complete (2 skipped as already complete)" in res.stderr
    assert len(list(sweep.glob("multirun.*.yaml"))) == 1  # the earlier multirun.yaml, kept
    before = snapshot(sweep)
    res = run_cli([*args, "optimizer.sigma0=0.3", "resume=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert "resume: " in res.stderr and "holds 2 complete job(s) of a different config" in res.stderr
    assert snapshot(sweep) == before  # refused up front: the plan (multirun.yaml) and the records untouched


# ---------------------------------------------------------------- NaN never reaches an optimizer


def test_non_finite_fitness_is_flagged_penalised_and_ranked_last():
    ev = Evaluation(fitness=[np.nan, np.inf, 1e35, 1.0, -np.inf], flagged=[False, False, False, False, False])
    out = rank_flagged_last(ev, penalty=1e30)
    assert np.all(np.isfinite(out.fitness))
    assert out.flagged.tolist() == [True, True, False, False, True]
    assert np.all(out.fitness[out.flagged] > 1e35)  # a penalty below finite values still ranks last
    assert "non-finite fitness (nan)" in out.reasons[0]
    assert np.isnan(ev.fitness[0])  # the input is left as it was


def test_flagged_candidates_rank_after_unflagged_ones():
    out = rank_flagged_last(Evaluation(fitness=[5.0, 1.0, 3.0], flagged=[False, True, False]), penalty=1e6)
    assert out.fitness[1] > 5.0 and np.argsort(out.fitness).tolist() == [2, 0, 1]


class Overflowing:
    """An objective whose values overflow or turn NaN for part of every batch."""

    penalty = 1e30

    def __init__(self):
        self.space = box_space(2, -2.0, 2.0, 0.0)

    def evaluate_detailed(self, X):
        f = np.sum(X * X, axis=1) * 1e300 * 1e10  # inf beyond |x| ~ 0
        f[::3] = np.nan
        f[1::3] = np.sum(X[1::3] ** 2, axis=1)
        return Evaluation(fitness=f, flagged=None)

    def surrogate_detailed(self, x):
        from objectives.base import SurrogateResult
        return SurrogateResult(value=np.nan, grad=np.array([np.nan, 1.0]), evaluation=self.evaluate_detailed(x[None]))

    has_surrogate = True
    name = "overflowing"


@pytest.mark.parametrize("optimizer", ["cmaes", "surge", "gd", "guided_es"])
def test_optimizers_never_see_nan_from_an_overflowing_objective(optimizer):
    cfg = compose_cfg([f"optimizer={optimizer}", "objective=sphere", "objective.dim=2"])
    objective = Overflowing()
    opt = instantiate_plugin(cfg.optimizer, "optimizer", space=objective.space, rng=generators(0)["optimizer"])
    seen = []
    tell = opt._tell
    opt._tell = lambda X, ev: (seen.append(ev.fitness.copy()), tell(X, ev))[1]
    for g in range(4):
        gen = opt.step(objective, g)
        assert np.all(np.isfinite(gen.evaluation.fitness)) and np.all(np.isfinite(gen.mean))
    assert seen and all(np.all(np.isfinite(f)) for f in seen)


def test_counting_objective_zeroes_a_non_finite_gradient():
    res = CountingObjective(Overflowing()).surrogate_detailed(np.zeros(2))
    assert np.isfinite(res.value) and res.grad.tolist() == [0.0, 0.0]


# ---------------------------------------------------------------- heartbeat and threads


def test_stale_heartbeat_reads_as_interrupted_and_a_fresh_one_as_running():
    beat = heartbeat.heartbeat()
    live = {"status": "running", "heartbeat": beat}
    assert heartbeat.live_status(live) == ("running", None)
    old = {"status": "running", "heartbeat": {**beat, "host": "elsewhere", "unix": beat["unix"] - 3600}}
    status, why = heartbeat.live_status(old)
    assert status == "interrupted" and "old" in why
    gone = {"status": "running", "heartbeat": {**beat, "pid": 2 ** 22 + 12345}}
    assert heartbeat.live_status(gone)[0] == "interrupted"
    assert heartbeat.live_status({"status": "complete"}) == ("complete", None)


def test_thread_defaults_never_oversubscribe(monkeypatch):
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "6")
    assert resources.cores() == 6
    joblib = {"_target_": "hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher", "n_jobs": -1}
    assert resources.parallel_jobs(joblib) == 6 and resources.simulator_threads(6) == 1
    assert resources.parallel_jobs({**joblib, "n_jobs": 2}) == 2 and resources.simulator_threads(2) == 3
    assert resources.parallel_jobs({"_target_": "hydra_plugins.hydra_submitit_launcher.SlurmLauncher"}) == 1
    for jobs in range(1, 9):
        assert resources.simulator_threads(jobs) * min(jobs, 6) <= 6 or resources.simulator_threads(jobs) == 1
    monkeypatch.delenv("SLURM_CPUS_PER_TASK")
    assert resources.cores() == len(os.sched_getaffinity(0))


def test_mups_run_gets_threads_from_the_allocation(tmp_path, monkeypatch):
    monkeypatch.setenv("SLURM_CPUS_PER_TASK", "4")
    summary = run(compose_cfg(["objective=mups_slice", "generations=1", "objective.n_steps=5"]), tmp_path / "r",
                  parallel_jobs=2)
    assert summary["objective_info"]["threads"] == 2


# ---------------------------------------------------------------- analysis of bad records


def _good_run(root: Path, name: str, seed: int = 0) -> Path:
    d = root / name
    run(compose_cfg([*FAST, "optimizer=cmaes", f"seed={seed}"]), d)
    (d / ".hydra").mkdir()
    (d / ".hydra" / "config.yaml").write_text(f"seed: {seed}\noptimizer: {{name: cmaes}}\nobjective: {{name: rosenbrock}}\n")
    return d


def test_analysis_drops_a_torn_last_row_and_lists_corrupt_folders(tmp_path):
    torn = _good_run(tmp_path, "torn", 0)
    text = (torn / "generations.csv").read_text()
    header = text.splitlines()[0].split(",")
    last = text.splitlines()[-1].split(",")
    cut = header.index("bsf")
    body = text.rstrip("\n")
    (torn / "generations.csv").write_text(body[: body.rindex("\n") + 1] + ",".join(last[:cut]) + ",0.0")  # cut in bsf
    bad_yaml = _good_run(tmp_path, "bad_yaml", 1)
    (bad_yaml / ".hydra" / "config.yaml").write_text("seed: [1, 2\n")
    list_summary = _good_run(tmp_path, "list_summary", 2)
    (list_summary / "summary.json").write_text("[]")
    text_cell = _good_run(tmp_path, "text_cell", 3)
    g = (text_cell / "generations.csv").read_text().splitlines()
    row = g[2].split(",")
    row[header.index("bsf")] = "oops"
    g[2] = ",".join(row)
    (text_cell / "generations.csv").write_text("\n".join(g) + "\n")
    recs = load.load([tmp_path])
    runs = recs.runs.set_index("path")
    assert runs.loc[str(torn), "status"] == "complete" and runs.loc[str(torn), "generations_done"] == 2
    assert recs.generations[recs.generations.run_id == str(torn)]["bsf"].notna().all()
    assert "torn last row dropped" in runs.loc[str(torn), "issues"]
    assert runs.loc[str(bad_yaml), "status"] == "corrupt" and "invalid YAML" in runs.loc[str(bad_yaml), "error"]
    assert "summary.json: expected a JSON object, got list" in runs.loc[str(list_summary), "error"]
    assert "non-numeric value 'oops' in column 'bsf'" in runs.loc[str(text_cell), "error"]
    listed = {where for where, _ in recs.record_issues}
    assert {str(torn), str(bad_yaml), str(list_summary), str(text_cell)} <= listed


def test_analysis_report_goes_on_past_corrupt_folders(tmp_path):
    _good_run(tmp_path, "a", 0)
    _good_run(tmp_path, "b", 1)
    (_good_run(tmp_path, "c", 2) / "summary.json").write_text("[]")
    res = run_cli([str(tmp_path), "--out", str(tmp_path / "report"), "--bootstrap", "50"], cwd=tmp_path, module="analysis", in_process=True)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "record issue:" in res.stdout and "expected a JSON object" in res.stdout
    assert "Record issues" in (tmp_path / "report" / "runs.md").read_text()


@pytest.mark.parametrize("damage", ["header only", "cut in the header", "garbage"])
def test_analysis_lists_a_run_with_a_damaged_csv_header_and_writes_the_report(tmp_path, damage, capsys):
    from analysis.__main__ import main
    _good_run(tmp_path, "a", 0)
    _good_run(tmp_path, "b", 1)
    bad = _good_run(tmp_path, "bad", 2)
    header = (bad / "generations.csv").read_text().splitlines()[0]
    text = {"header only": header + "\n", "cut in the header": header[:25],
            "garbage": "\x00\x01garbage\xff\n\n,,,\n\"unterminated\n"}[damage]
    (bad / "generations.csv").write_text(text)
    recs = load.load([tmp_path])
    runs = recs.runs.set_index("path")
    assert runs.loc[str(bad), "status"] == ("unreadable" if damage == "header only" else "corrupt")
    assert str(bad) in {where for where, _ in recs.record_issues}
    assert set(runs["status"]) - {"unreadable", "corrupt"} == {"complete"}
    assert main([str(tmp_path), "--out", str(tmp_path / "report"), "--bootstrap", "20"]) == 0
    out = capsys.readouterr().out
    assert "2 used" in out and any(str(bad) in line and "generations.csv" in line for line in out.splitlines())
    assert (tmp_path / "report" / "table.md").is_file() and str(bad) in (tmp_path / "report" / "runs.md").read_text()


def test_query_leaves_damaged_runs_out_of_the_views_and_lists_them(tmp_path, capsys):
    from analysis import query
    good = [_good_run(tmp_path, name, i) for i, name in enumerate("ab")]
    garbage, text_cell, header_only = (_good_run(tmp_path, name, 2 + i) for i, name in enumerate("cde"))
    (garbage / "generations.csv").write_text("\x00garbage\xff\n,,,\n")
    lines = (text_cell / "generations.csv").read_text().splitlines()
    bsf = lines[0].split(",").index("bsf")
    lines[2] = ",".join("oops" if i == bsf else v for i, v in enumerate(lines[2].split(",")))
    (text_cell / "generations.csv").write_text("\n".join(lines) + "\n")
    (header_only / "generations.csv").write_text(lines[0] + "\n")
    damaged = []
    g = query.sql("SELECT run_id, count(*) AS n, typeof(min(bsf)) AS t FROM generations GROUP BY ALL ORDER BY 1",
                  [tmp_path], damaged)
    assert g["run_id"].tolist() == [str(d) for d in good] and set(g["n"]) == {3} and set(g["t"]) == {"DOUBLE"}
    assert [where for where, _ in damaged] == [str(garbage), str(text_cell)]
    status = query.sql("SELECT run_id, status, error FROM runs", [tmp_path]).set_index("run_id")
    assert status.loc[str(garbage), "status"] == "corrupt" and "no 'generation' column" in status.loc[str(garbage), "error"]
    assert "non-numeric value 'oops' in column 'bsf'" in status.loc[str(text_cell), "error"]
    assert status.loc[str(header_only), "status"] == "unreadable"  # the analysis's word, not summary.json's
    pop = query.sql("SELECT DISTINCT run_id FROM population ORDER BY 1", [tmp_path])["run_id"].tolist()
    assert pop == [str(d) for d in [*good, header_only]]
    assert query.main(["SELECT count(*) AS n FROM generations", str(tmp_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert [line.split(":")[1].strip() for line in err] == [f"left out corrupt run {garbage}",
                                                           f"left out corrupt run {text_cell}"]


def test_analysis_flags_runs_with_more_generations_than_planned(tmp_path):
    d = _good_run(tmp_path, "long", 0)
    summary = json.loads((d / "summary.json").read_text())
    (d / "summary.json").write_text(json.dumps({**summary, "generations": 2}))
    recs = load.load([tmp_path])
    assert recs.runs["status"].tolist() == ["over-long"]
    assert ("3 generations recorded, 2 planned") in recs.runs["error"][0]
