"""Experiment tracking: SQL over records (DuckDB), MLflow, the HTML report, a quiet console.

One small real sweep (synthetic sphere, joblib, 2 workers) serves the query, console and report
tests; MLflow gets its own sweep on a fresh store with two parallel workers.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import compose_cfg, run_cli

from analysis import query, report
from surge_bench.run import run

SWEEP_ARGS = ["-m", "optimizer=cmaes,surge", "objective=sphere", "objective.surrogate.kind=rotated",
              "objective.surrogate.angle_deg=0,30", "seed=0,1",
              "generations=3", "hydra.launcher.n_jobs=2"]
N_JOBS, GENERATIONS, POPSIZE = 8, 3, 16


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    root = tmp_path_factory.mktemp("tracking")
    res = run_cli([*SWEEP_ARGS, f"hydra.sweep.dir={root / 'sweep'}"], cwd=root)
    assert res.returncode == 0, res.stderr
    return root / "sweep", res


# ---------------------------------------------------------------- records carry the flattened config


def test_summary_holds_the_flattened_resolved_config(sweep):
    sweep_dir, _ = sweep
    summary = json.loads(next(sweep_dir.glob("*_surge_*/summary.json")).read_text())
    cfg = summary["config"]
    assert cfg["optimizer.eta0"] == 0.1 and cfg["optimizer.name"] == "surge"
    assert cfg["objective.surrogate.angle_deg"] in (0, 30) and cfg["generations"] == GENERATIONS
    assert cfg["optimizer.generations"] == GENERATIONS  # resolved, not "${generations}"
    assert not any(k.startswith("hydra") for k in cfg)


# ---------------------------------------------------------------- analysis.query


def test_query_counts_filters_on_swept_keys_and_joins(sweep):
    sweep_dir, _ = sweep
    runs = query.sql("SELECT * FROM runs", [sweep_dir])
    assert len(runs) == N_JOBS and set(runs["status"]) == {"complete"}
    assert {"optimizer.eta0", "objective.surrogate.angle_deg", "final_bsf", "final_gap", "time_s", "evaluations",
            "git_commit"} <= set(runs.columns)
    n = query.sql("SELECT count(*) AS n FROM runs WHERE objective.surrogate.angle_deg = 30", [sweep_dir])
    assert n["n"].item() == N_JOBS // 2
    n = query.sql("SELECT count(*) AS n FROM runs WHERE optimizer = 'surge' AND optimizer.eta0 = 0.1 "
                  "AND objective.surrogate.angle_deg = 30", [sweep_dir])
    assert n["n"].item() == 2
    assert query.sql("SELECT count(*) AS n FROM runs WHERE optimizer.eta0 = 0.1", [sweep_dir])["n"].item() == 4
    # a join: per run, the generations and the BSF they end on agree with the runs table and the CSVs
    j = query.sql("SELECT r.run_id, r.optimizer, r.final_bsf, count(*) AS n, min(g.bsf) AS min_bsf "
                  "FROM runs r JOIN generations g USING (run_id) GROUP BY ALL ORDER BY r.run_id", [sweep_dir])
    assert len(j) == N_JOBS and (j["n"] == GENERATIONS).all()
    np.testing.assert_array_equal(j["min_bsf"], j["final_bsf"])
    for _, row in j.iterrows():
        assert row["final_bsf"] == pd.read_csv(Path(row["run_id"]) / "generations.csv")["bsf"].iloc[-1]
    pop = query.sql("SELECT optimizer, count(*) AS n FROM population JOIN runs USING (run_id) GROUP BY 1", [sweep_dir])
    assert dict(zip(pop["optimizer"], pop["n"])) == {"cmaes": 4 * GENERATIONS * POPSIZE, "surge": 4 * GENERATIONS * POPSIZE}


def test_query_tables_for_pandas_and_string_literals_left_alone(sweep):
    sweep_dir, _ = sweep
    t = query.tables([sweep_dir])
    assert len(t["runs"]) == N_JOBS and len(t["generations"]) == N_JOBS * GENERATIONS
    assert len(t["population"]) == N_JOBS * GENERATIONS * POPSIZE
    assert query.quote_keys("SELECT 'optimizer.eta0', r.optimizer.eta0 FROM runs r", ["optimizer.eta0"]) == \
        "SELECT 'optimizer.eta0', r.\"optimizer.eta0\" FROM runs r"


def test_query_cli_prints_writes_csv_and_rejects_bad_sql(sweep, tmp_path):
    sweep_dir, _ = sweep
    out = tmp_path / "q.csv"
    res = run_cli(["SELECT optimizer, objective.surrogate.angle_deg AS angle, count(*) AS n FROM runs "
                   "GROUP BY ALL ORDER BY 1, 2", str(sweep_dir), "--csv", str(out)], cwd=tmp_path, module="analysis.query")
    assert res.returncode == 0, res.stderr
    assert "surge" in res.stdout and "cmaes" in res.stdout
    assert pd.read_csv(out).to_dict("list") == {"optimizer": ["cmaes", "cmaes", "surge", "surge"],
                                                "angle": [0.0, 30.0, 0.0, 30.0], "n": [2, 2, 2, 2]}
    res = run_cli(["SELECT no_such_column FROM runs", str(sweep_dir)], cwd=tmp_path, module="analysis.query")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().startswith("analysis.query: SQL error:") and len(res.stderr.strip().splitlines()) == 1


def test_analysis_where_selects_runs(sweep, tmp_path):
    sweep_dir, _ = sweep
    res = run_cli([str(sweep_dir), "--out", str(tmp_path / "rep"), "--bootstrap", "200",
                   "--where", "objective.surrogate.angle_deg = 30"], cwd=tmp_path, module="analysis")
    assert res.returncode == 0, res.stderr
    assert "4 runs (4 used)" in res.stdout
    assert len(pd.read_csv(tmp_path / "rep" / "runs.csv")) == 4
    res = run_cli([str(sweep_dir), "--out", str(tmp_path / "bad"), "--where", "nope = 1"], cwd=tmp_path,
                  module="analysis")
    assert res.returncode == 2 and res.stderr.startswith("analysis: --where:") and "Traceback" not in res.stderr
    assert not (tmp_path / "bad").exists()  # nothing written for a bad selection


# ---------------------------------------------------------------- console


def test_sweep_console_is_a_few_lines_per_job_and_ends_with_a_summary(sweep):
    sweep_dir, res = sweep
    lines = (res.stdout + res.stderr).strip().splitlines()
    assert len(lines) <= 4 * N_JOBS + 6, "\n".join(lines)
    assert not any(" gen " in line for line in lines)  # per-generation lines are in the log files
    assert any(re.search(rf"Done +{N_JOBS} out of +{N_JOBS}", line) for line in lines)  # joblib's progress
    assert any(re.search(r"Done +1 out of +\d+ \| elapsed: .* remaining: ", line) for line in lines)
    summary = [line for line in lines if line.startswith("surge-bench: sweep ")]
    assert summary == [f"surge-bench: sweep {sweep_dir}: {N_JOBS} jobs: {N_JOBS} complete (0 skipped as already "
                       "complete), 0 failed, 0 without records"]
    log = next(sweep_dir.glob("0_*/surge_bench.log")).read_text()
    assert sum("[DEBUG] - gen " in line for line in log.splitlines()) == GENERATIONS


def test_sweep_summary_counts_failed_jobs(tmp_path):
    res = run_cli(["-m", "optimizer=cmaes", "objective=sphere", "generations=2", "seed=0,1",
                   "objective.surrogate.kind=exact,nope", f"hydra.sweep.dir={tmp_path / 'sw'}",
                   "hydra.launcher.n_jobs=2"], cwd=tmp_path)
    assert res.returncode == 2  # the bad jobs are config errors, recorded as failed
    summary = [line for line in res.stderr.splitlines() if line.startswith("surge-bench: sweep ")]
    assert len(summary) == 1 and summary[0].startswith(
        f"surge-bench: sweep {tmp_path / 'sw'}: 4 jobs: 2 complete (0 skipped as already complete), 2 failed")


def test_single_run_progress_bar_shows_bsf_and_sigma(tmp_path, capsys):
    cfg = compose_cfg(["optimizer=cmaes", "objective=sphere", "generations=3"])
    run(cfg, tmp_path / "run", progress=True)
    err = capsys.readouterr().err
    assert "cmaes/sphere" in err and "bsf=" in err and "sigma=" in err and "3/3" in err


# ---------------------------------------------------------------- MLflow


def test_mlflow_callback_logs_every_run_from_two_parallel_workers(tmp_path):
    mlflow = pytest.importorskip("mlflow")
    res = run_cli(["-m", "hydra/callbacks=mlflow", "optimizer=cmaes,surge", "objective=sphere", "generations=3",
                   "seed=0,1", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={tmp_path / 'sw'}"], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "outputs" / "mlflow.db").is_file()  # the default store, relative to the cwd
    assert not (tmp_path / "mlruns").exists()  # artifacts under outputs/, nothing else in the cwd
    client = mlflow.tracking.MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'outputs' / 'mlflow.db'}")
    exp = client.get_experiment_by_name("surge-bench")
    found = client.search_runs([exp.experiment_id])
    assert len(found) == 4  # none lost
    by_name = {r.info.run_name: r for r in found}
    assert set(by_name) == {p.name for p in (tmp_path / "sw").iterdir() if (p / "summary.json").is_file()}
    for name, r in by_name.items():
        summary = json.loads((tmp_path / "sw" / name / "summary.json").read_text())
        assert r.info.status == "FINISHED" and r.data.tags["status"] == "complete"
        assert r.data.params["optimizer.name"] == summary["optimizer"]
        assert r.data.params["objective.surrogate.angle_deg"] == "0.0"
        assert r.data.metrics["final_bsf"] == pytest.approx(summary["final_bsf"])
        history = client.get_metric_history(r.info.run_id, "bsf")
        assert sorted(m.step for m in history) == [0, 1, 2]
        assert len(client.get_metric_history(r.info.run_id, "sigma")) == 3
        artifacts = {a.path for a in client.list_artifacts(r.info.run_id)}
        assert {"summary.json", "generations.csv", "population.csv", ".hydra"} <= artifacts
    assert "eta0" in " ".join(by_name["2_surge_sphere_s0"].data.params)


def test_mlflow_resume_logs_only_the_jobs_it_reruns(tmp_path):
    mlflow = pytest.importorskip("mlflow")
    store = tmp_path / "mlflow.db"
    args = ["-m", "hydra/callbacks=mlflow", "optimizer=cmaes", "objective=sphere", "generations=2", "seed=0,1",
            f"hydra.sweep.dir={tmp_path / 'sw'}", f"hydra.callbacks.mlflow.tracking_uri=sqlite:///{store}",
            f"hydra.callbacks.mlflow.artifact_root={tmp_path / 'art'}"]
    res = run_cli([*args, "hydra/launcher=basic"], cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    skipped, rerun = sorted(p for p in (tmp_path / "sw").iterdir() if p.is_dir())
    summary = json.loads((rerun / "summary.json").read_text())
    (rerun / "summary.json").write_text(json.dumps({**summary, "status": "failed", "error": "RuntimeError: boom"}))
    res = run_cli([*args, "resume=true", "hydra.launcher.n_jobs=2"], cwd=tmp_path)  # loky workers
    assert res.returncode == 0, res.stderr
    assert "1 skipped as already complete" in res.stderr
    client = mlflow.tracking.MlflowClient(tracking_uri=f"sqlite:///{store}")
    found = client.search_runs([client.get_experiment_by_name("surge-bench").experiment_id])
    per_folder = {}
    for r in found:
        per_folder.setdefault(r.data.tags["run_dir"], []).append(r.data.tags["status"])
    assert per_folder == {str(skipped): ["complete"], str(rerun): ["complete", "complete"]}  # not 4 runs


# ---------------------------------------------------------------- HTML report in headless Chromium

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _chromium(args, profile: Path) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", *args], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_html_report_renders_in_headless_chromium(sweep, tmp_path):
    from PIL import Image

    sweep_dir, _ = sweep
    data = tmp_path / "data"
    shutil.copytree(sweep_dir, data / "sweep")
    failed = data / "sweep" / "0_cmaes_sphere_s0"
    summary = json.loads((failed / "summary.json").read_text())
    (failed / "summary.json").write_text(json.dumps({**summary, "status": "failed", "error": "RuntimeError: boom"}))
    missing = data / "missing_job"
    shutil.copytree(failed / ".hydra", missing / ".hydra")  # a job that never wrote its records
    out = tmp_path / "report"
    rep = report.build([data], out, n_boot=200)
    index = out / "index.html"
    html = index.read_text()
    assert "http://" not in html and "https://" not in html  # self-contained: nothing to fetch
    assert html.count("data:image/png;base64,") == len(rep.figures) > 0
    profile = Path(tempfile.mkdtemp(dir=tmp_path))
    dom = _chromium(["--dump-dom", index.as_uri()], profile)
    assert dom.returncode == 0, dom.stderr
    assert '<table class="results">' in dom.stdout and "<strong>" in dom.stdout
    assert "CMA-ES" in dom.stdout and "SurGE" in dom.stdout and "BCa" in dom.stdout
    assert 'class="status-failed"' in dom.stdout and "RuntimeError: boom" in dom.stdout
    assert 'class="status-no_records"' in dom.stdout
    assert "git commit" in dom.stdout and "duckdb" in dom.stdout  # the environment section
    shot = tmp_path / "shot.png"
    res = _chromium(["--window-size=1280,1600", f"--screenshot={shot}", index.as_uri()], profile)
    assert res.returncode == 0 and shot.is_file(), res.stderr
    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.shape == (1600, 1280)
    assert (pixels < 200).mean() > 0.01 and pixels.std() > 10  # text, tables and figures, not a blank page
