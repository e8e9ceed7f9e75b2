"""Sweeps through a real SLURM (hydra/launcher=slurm): the single-node test cluster that
``.ci/slurm_cluster.sh start`` brings up (``.ci/run`` does). Skipped, with the reason, where that
cluster is not running: the tests submit jobs and wait for them, which on a real cluster's queue
could take hours, so they run only against a cluster whose SLURM_CONF that script wrote."""
from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import run_cli
from filelock import FileLock

from surge_bench.records import strip_timing

SCRIPT = ".ci/slurm_cluster.sh"
#: one sweep for every test: 4 jobs of 200 generations (about a second each, after ~5 s of imports)
SWEEP = ["-m", "objective=sphere", "generations=200", "optimizer=cmaes,surge", "seed=0,1"]
#: the test cluster has 2 CPUs: 1 per job runs two at once; short polls so a lost job is reported in seconds
SLURM = ["hydra/launcher=slurm", "hydra.launcher.cpus_per_task=1", "hydra.launcher.mem_gb=1",
         "hydra.launcher.queue_poll_s=1", "hydra.launcher.result_grace_s=2"]
TIMEOUT = 240


NO_PLUGIN = ("hydra-submitit-launcher is not installed (pip install -e '.[cluster]')"
             if importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None else None)


def _no_cluster() -> str | None:
    """Why the tests cannot run here (None: the test cluster is up)."""
    if NO_PLUGIN:
        return NO_PLUGIN
    conf = os.environ.get("SLURM_CONF", "")
    if not conf or "written by .ci/slurm_cluster.sh" not in (Path(conf).read_text() if Path(conf).is_file() else ""):
        return f"no test SLURM cluster: run `{SCRIPT} start` (root) and export the SLURM_CONF it prints"
    if shutil.which("sinfo") is None:
        return "sinfo is not on PATH"
    out = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True, timeout=30)
    if out.returncode != 0 or not re.search(r"^(idle|mixed|allocated)", out.stdout, re.M):
        return f"the test SLURM cluster has no node up ({(out.stdout + out.stderr).strip()[:120]})"
    return None


NO_CLUSTER = _no_cluster()
needs_plugin = pytest.mark.skipif(NO_PLUGIN is not None, reason=str(NO_PLUGIN))
needs_cluster = pytest.mark.skipif(NO_CLUSTER is not None, reason=str(NO_CLUSTER))


@needs_plugin
def test_hydra_plugin_scan_imports_nothing_that_needs_the_cluster_extra():
    """Hydra imports every module of the hydra_plugins namespace whose name does not start with a single
    underscore, and prints a 'plugin is incompatible or buggy' warning for each one that fails: the
    modules it would import must not need the submitit plugin, which a base install lacks (the launcher
    class lives in _slurm_launcher.py and surge_bench.slurm_config registers it)."""
    root = Path(__file__).resolve().parents[1] / "hydra_plugins"
    scanned = [p for p in root.rglob("*.py") if not (p.stem.startswith("_") and not p.stem.startswith("__"))]
    assert scanned and all("hydra_submitit_launcher" not in p.read_text() for p in scanned), scanned
    assert "hydra_submitit_launcher" in (root / "surge_bench_slurm" / "_slurm_launcher.py").read_text()


def test_slurm_launcher_config_follows_the_objective_threads_and_refuses_unknown_keys(tmp_path):
    from conftest import CONF
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        def launcher(*overrides):
            return compose("config", overrides=["hydra/launcher=slurm", *overrides], return_hydra_config=True).hydra.launcher

        assert launcher().cpus_per_task == 2 and launcher("objective=sphere").cpus_per_task == 2
        assert launcher("objective.threads=3").cpus_per_task == 3  # the simulator threads' allocation
        assert launcher("objective.threads=3", "hydra.launcher.cpus_per_task=4").cpus_per_task == 4
        assert launcher()._target_ == "hydra_plugins.surge_bench_slurm._slurm_launcher.SlurmLauncher"
    res = run_cli(["-m", "hydra/launcher=slurm", "hydra.launcher.partiton=x", "objective=sphere"], cwd=tmp_path)
    assert res.returncode == 2 and "hydra.launcher.partiton" in res.stderr and "Traceback" not in res.stderr


def records(run_dir: Path) -> tuple[bytes, bytes]:
    return strip_timing(run_dir / "generations.csv"), (run_dir / "population.csv").read_bytes()


def jobs(sweep: Path) -> list[str]:
    return sorted(p.name for p in sweep.iterdir() if (p / "summary.json").is_file())


def summary(run_dir: Path) -> dict:
    return json.loads((run_dir / "summary.json").read_text())


def start_sweep(sweep: Path, cwd: Path, args: list[str] = SWEEP) -> subprocess.Popen:
    env = dict(os.environ, PYTHONHASHSEED="0")
    return subprocess.Popen([sys.executable, "-m", "surge_bench", *args, *SLURM, f"hydra.sweep.dir={sweep}"],
                            cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def running_job(run_dir: Path, deadline: float, ended_ok: bool = False) -> dict:
    """summary.json of run_dir as soon as the job has started its run (status running; or has
    already ended complete, where ``ended_ok``)."""
    while time.time() < deadline:
        try:
            s = summary(run_dir)
        except (OSError, ValueError):
            s = {}
        if s.get("status") == "running" or (ended_ok and s.get("status") == "complete"):
            return s
        assert s.get("status") in (None, "running"), f"{run_dir} ended ({s.get('status')}) before it was seen running"
        time.sleep(0.01)
    raise AssertionError(f"{run_dir} never ran")


def shared_sweep(tmp_path_factory, name: str, args: list[str]) -> tuple[Path, str]:
    """(sweep folder, stderr) of one sweep run once per test session, also under pytest -n
    (the folder above each xdist worker's temp root is shared; a file lock lets one worker run it)."""
    base = tmp_path_factory.getbasetemp()
    root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / f"slurm_{name}"
    root.mkdir(exist_ok=True)
    with FileLock(str(root) + ".lock"):
        if not (root / "stderr.txt").is_file():
            res = run_cli([*args, f"hydra.sweep.dir={root / 's'}"], cwd=root, timeout=TIMEOUT)
            assert res.returncode == 0, res.stderr
            (root / "stderr.txt").write_text(res.stderr)
    return root / "s", (root / "stderr.txt").read_text()


@pytest.fixture(scope="session")
def joblib_sweep(tmp_path_factory) -> Path:
    return shared_sweep(tmp_path_factory, "joblib", SWEEP)[0]


@pytest.fixture(scope="session")
def slurm_sweep(tmp_path_factory) -> tuple[Path, str]:
    return shared_sweep(tmp_path_factory, "slurm", [*SWEEP, *SLURM])


@needs_cluster
def test_slurm_sweep_is_one_array_with_records_identical_to_joblib(joblib_sweep, slurm_sweep):
    sweep, stderr = slurm_sweep
    assert "4 jobs: 4 complete (0 skipped as already complete), 0 failed, 0 without records" in stderr
    scripts = list((sweep / ".submitit").glob("*/*_submission.sh"))
    assert len(scripts) == 1 and "#SBATCH --array=0-3%4" in scripts[0].read_text()  # one submission
    assert "#SBATCH --cpus-per-task=1" in scripts[0].read_text()
    assert jobs(sweep) == jobs(joblib_sweep)
    for job in jobs(sweep):
        assert records(sweep / job) == records(joblib_sweep / job), job
        slurm = summary(sweep / job)["slurm"]
        assert slurm["cpus_per_task"] == "1" and summary(joblib_sweep / job)["slurm"] is None
        # folder -> SLURM job id -> its log folder .submitit/<array>_<task>/, which names the folder
        assert slurm["job_id"].endswith(f"_{job.split('_')[0]}")
        assert str(sweep / job) in (sweep / ".submitit" / slurm["job_id"] / f"{slurm['job_id']}_0_log.out").read_text()


def _table(sweep: Path, out: Path) -> list[list[str]]:
    """table.md of `python -m analysis sweep` as cells, timing columns (wall time: never equal) cut."""
    from analysis.__main__ import main

    assert main([str(sweep), "--out", str(out)]) in (0, None)
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in (out / "table.md").read_text().splitlines() if line.startswith("|")]
    keep = [i for i, head in enumerate(rows[0]) if "[s]" not in head and not head.startswith(("t_grad", "t_eval"))]
    assert len(keep) < len(rows[0])  # the timing columns were found and cut
    return [[row[i] for i in keep] for row in rows]


@needs_cluster
def test_analysis_of_the_slurm_sweep_gives_the_joblib_table(joblib_sweep, slurm_sweep, tmp_path):
    table = _table(slurm_sweep[0], tmp_path / "slurm")
    assert len(table) == 4 and table == _table(joblib_sweep, tmp_path / "joblib")  # header, rule, CMA-ES, SurGE


@needs_cluster
def test_killed_and_cancelled_jobs_are_reported_in_bounded_time_and_resume_reruns_only_them(joblib_sweep, tmp_path):
    sweep = tmp_path / "s"
    proc = start_sweep(sweep, tmp_path)
    # tasks 0 and 1 run first (2 CPUs) and are paused (SIGSTOP) as soon as they run, so 2 and 3 must wait
    killed, paused = sweep / "0_cmaes_sphere_s0", sweep / "1_cmaes_sphere_s1"
    pid = running_job(killed, time.time() + TIMEOUT)["heartbeat"]["pid"]
    os.kill(pid, signal.SIGSTOP)
    other = running_job(paused, time.time() + TIMEOUT, ended_ok=True)  # if it ended, task 2 runs beside job 0
    if other["status"] == "running":
        os.kill(other["heartbeat"]["pid"], signal.SIGSTOP)
    array = other["slurm"]["job_id"].split("_")[0]
    subprocess.run(["scancel", f"{array}_3"], check=True)  # still pending: cancelled before it starts
    os.kill(pid, signal.SIGKILL)  # the job's python process, on the (only) node
    kill_time = time.time()
    if other["status"] == "running":
        os.kill(other["heartbeat"]["pid"], signal.SIGCONT)
    while summary(killed)["status"] == "running" and time.time() < kill_time + 60:
        time.sleep(0.1)
    assert time.time() - kill_time < 60  # bounded: not submitit's wait for a result that never comes
    out, stderr = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 1, stderr
    assert "4 jobs: 2 complete (0 skipped as already complete), 1 failed, 1 without records" in stderr
    assert f"first failure {killed.name}: SLURM job {array}_0 ended FAILED" in stderr
    s = summary(killed)
    assert s["status"] == "failed" and s["slurm_state"].startswith("FAILED") and s["generations_done"] < 200
    lost = [line for line in out.splitlines() if f"3_surge_sphere_s1: SLURM job {array}_3 ended" in line]
    assert len(lost) == 1 and "while PENDING" in lost[0] and "never started" in lost[0], out[-800:]

    done = {job: (sweep / job / "summary.json").stat().st_mtime_ns for job in (paused.name, "2_surge_sphere_s0")}
    res = run_cli([*SWEEP, *SLURM, f"hydra.sweep.dir={sweep}", "resume=true"], cwd=tmp_path, timeout=TIMEOUT)
    assert res.returncode == 0, res.stderr
    assert "4 jobs: 4 complete (2 skipped as already complete), 0 failed, 0 without records" in res.stderr
    assert re.search(r"SLURM array \d+: 2 tasks", res.stdout)  # only the two lost jobs were submitted
    assert {job: (sweep / job / "summary.json").stat().st_mtime_ns for job in done} == done  # the others untouched
    for job in jobs(joblib_sweep):
        assert summary(sweep / job)["status"] == "complete"
        assert records(sweep / job) == records(joblib_sweep / job), job
    from analysis import load

    assert not load.load([sweep]).record_issues  # every planned job found, resumed or not


LONG = ["-m", "objective=sphere", "generations=1000000", "optimizer=cmaes,surge", "seed=0,1"]


def _two_running(sweep: Path) -> str:
    """The array id once two tasks are running (the test cluster's 2 CPUs; tasks 2 and 3 then pend)."""
    deadline = time.time() + TIMEOUT
    first = running_job(sweep / "0_cmaes_sphere_s0", deadline)
    running_job(sweep / "1_cmaes_sphere_s1", deadline)
    return first["slurm"]["job_id"].split("_")[0]


@needs_cluster
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_stopped_slurm_sweep_cancels_its_array_and_no_task_starts_after(signum, tmp_path):
    sweep = tmp_path / "s"
    proc = start_sweep(sweep, tmp_path, LONG)
    array = _two_running(sweep)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, err
    assert f"SLURM array {array}: 4 tasks cancelled (scancel)" in err, err[-1500:]
    assert "Traceback" not in err
    deadline = time.time() + 30
    while time.time() < deadline and queued(array):
        time.sleep(0.5)
    assert not queued(array)
    time.sleep(3)  # a pending task that still started would have its folder by now
    assert sorted(p.name for p in sweep.iterdir() if p.is_dir() and not p.name.startswith(".")) == \
        ["0_cmaes_sphere_s0", "1_cmaes_sphere_s1"]


def queued(array: str) -> list[str]:
    out = subprocess.run(["squeue", "-h", "-r", "-o", "%i", "-j", array], capture_output=True, text=True, timeout=30)
    return out.stdout.split() if out.returncode == 0 else []


@needs_cluster
def test_jobs_cancelled_by_slurm_are_counted_cancelled_not_failed(tmp_path):
    sweep = tmp_path / "s"
    proc = start_sweep(sweep, tmp_path, LONG)
    array = _two_running(sweep)
    subprocess.run(["scancel", array], check=True)  # from outside: the sweep goes on to its end
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 1, err
    assert "4 jobs: 0 complete (0 skipped as already complete), 0 failed, 2 cancelled by SLURM, 2 without records" in err
    for job in ("0_cmaes_sphere_s0", "1_cmaes_sphere_s1"):
        s = summary(sweep / job)
        assert s["status"] == "interrupted" and s["slurm_state"].startswith("CANCELLED"), s
    # every file of the cancelled sweep (records, .hydra/, logs, submitit's folder) is proven the harness's
    res = run_cli(["-m", "objective=sphere", "generations=2", "optimizer=cmaes", "seed=0", f"hydra.sweep.dir={sweep}",
                   "overwrite=true", "hydra.launcher.n_jobs=1"], cwd=tmp_path, timeout=TIMEOUT)
    assert res.returncode == 0, res.stderr
    assert not (sweep / ".submitit").exists() and jobs(sweep) == ["0_cmaes_sphere_s0"]
