"""Nothing a user points at is ever deleted; signals and filesystem faults leave consistent records.

The command-line contract (exit 2, one line, no traceback) is checked on the real entry point; the
disk-full and read-only cases run on a small tmpfs (skipped, with the reason, where this process
may not mount one).
"""
from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT, compose_cfg, run_cli

from surge_bench import claims, signals
from surge_bench.run import run

FAST = ["objective=rosenbrock", "generations=3"]


def tree(root: Path) -> dict:
    """Every path under root with a checksum of its bytes."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(root.rglob("*"))}


def one_line(res) -> str:
    assert "Traceback" not in res.stderr + res.stdout, res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, res.stderr
    return lines[0]


def test_overwrite_of_the_working_directory_or_a_user_folder_changes_no_byte(tmp_path):
    (tmp_path / "precious.txt").write_text("mine")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "thesis.tex").write_text("\\chapter{One}")
    before = tree(tmp_path)
    for target in (".", "notes"):  # the empty name is a table case (tests/test_bad_inputs.py)
        res = run_cli([*FAST, f"hydra.run.dir={target}", "overwrite=true"], cwd=tmp_path, in_process=True)
        assert res.returncode == 2
        assert "config error: hydra.run.dir" in one_line(res) or "config error: overwrite" in one_line(res)
        assert tree(tmp_path) == before, target
    # a harness run folder with a user's file in it: refused, untouched; without it: replaced
    assert run_cli([*FAST, "hydra.run.dir=run"], cwd=tmp_path, in_process=True).returncode == 0
    (tmp_path / "run" / "precious.txt").write_text("mine too")
    before = tree(tmp_path)
    res = run_cli([*FAST, "hydra.run.dir=run", "overwrite=true", "optimizer.sigma0=0.5"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "holds files surge-bench did not write (precious.txt)" in one_line(res)
    assert tree(tmp_path) == before
    (tmp_path / "run" / "precious.txt").unlink()
    res = run_cli([*FAST, "hydra.run.dir=run", "overwrite=true", "optimizer.sigma0=0.5"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["config"]["optimizer.sigma0"] == 0.5


HOLD_CLAIM = ("import sys, time; from pathlib import Path; from surge_bench import claims; "
              "claims.claim(Path(sys.argv[1])); print('claimed', flush=True); time.sleep(60)")


def test_a_folder_whose_owner_is_starting_up_is_never_taken_over(tmp_path):
    """A run that has written claim.json but nothing else yet (still building its objective) holds
    its folder: overwrite and resume are refused, and the second of two resumes too."""
    folder = tmp_path / "run"
    owner = subprocess.Popen([sys.executable, "-c", HOLD_CLAIM, str(folder)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert owner.stdout.readline().strip() == "claimed"
        before = tree(tmp_path)
        for switch in ("overwrite=true", "resume=true"):
            res = run_cli([*FAST, f"hydra.run.dir={folder}", switch], cwd=tmp_path, in_process=True)
            assert res.returncode == 2
            assert f"is being written by a live process (pid {owner.pid} on" in one_line(res)
            assert tree(tmp_path) == before
    finally:
        owner.kill()
        owner.wait()
    assert claims.claim_owner_alive(folder) is None  # the lock died with its owner


def test_sigterm_to_a_sweep_stops_its_workers_and_records_them_interrupted(tmp_path):
    sweep = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "surge_bench", "-m", "objective=rosenbrock", "generations=100000",
                             "hydra.launcher.n_jobs=2", "seed=0,1,2,3", f"hydra.sweep.dir={sweep}"], cwd=tmp_path,
                            env=dict(os.environ, PYTHONHASHSEED="0"), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(sweep.glob("*/generations.csv"))) < 2:
        time.sleep(0.05)
    workers = [p for p in signals.descendants(proc.pid) if not signals._is_resource_tracker(p)]
    assert len(workers) >= 2
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 128 + signal.SIGTERM
    assert f"surge-bench: sweep {sweep}: stopped by SIGTERM; 2 worker processes stopped" in err
    assert "Traceback" not in err
    assert not [p for p in workers if signals._alive(p)]  # no orphan goes on running jobs
    jobs = sorted(sweep.glob("*/summary.json"))
    assert len(jobs) == 2  # nothing started after the signal
    rows = {p: len((p.parent / "generations.csv").read_text().splitlines()) for p in jobs}
    time.sleep(1.0)
    for path in jobs:
        summary = json.loads(path.read_text())
        assert summary["status"] == "interrupted" and summary["error"] == "Interrupted: stopped by SIGTERM"
        lines = (path.parent / "generations.csv").read_text().splitlines()
        assert len(lines) == rows[path] == 1 + summary["generations_done"]  # whole rows, none after the signal
        population = (path.parent / "population.csv").read_text().splitlines()
        assert population[-1].split(",")[0] == lines[-1].split(",")[0]
    assert claims.claim_owner_alive(sweep) is None


def test_bad_worker_count_is_refused_before_anything_is_written(tmp_path):
    sweep = tmp_path / "sweep"
    args = ["-m", *FAST, "seed=0,1", f"hydra.sweep.dir={sweep}"]
    res = run_cli([*args, "hydra.launcher.n_jobs=0"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "hydra.launcher.n_jobs: must be an integer >= 1" in one_line(res)
    assert not sweep.exists()  # no claim.json, no multirun.yaml: the identical rerun is not refused
    assert run_cli([*args, "hydra.launcher.n_jobs=1"], cwd=tmp_path, in_process=True).returncode == 0


def test_unquoted_non_ascii_folder_gets_a_hint_to_quote_it(tmp_path):
    res = run_cli([*FAST, "hydra.run.dir=outputs/é"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "quote a value that holds non-ASCII" in one_line(res)
    res = run_cli([*FAST, "hydra.run.dir='outputs/é'"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "outputs" / "é" / "summary.json").is_file()


# ---------------------------------------------------------------- filesystem faults on a real tmpfs


@pytest.fixture
def small_disk(tmp_path):
    """A 192 KiB tmpfs at tmp_path/disk (root only); unmounted afterwards."""
    disk = tmp_path / "disk"
    disk.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=192k", "tmpfs", str(disk)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({res.stderr.strip() or 'mount failed'}): needs root")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], check=False)


def test_disk_full_ends_the_run_with_whole_rows_and_its_status(small_disk):
    run_dir = small_disk / "run"
    with pytest.raises(OSError) as info:
        run(compose_cfg(["objective=rosenbrock", "generations=100000", "optimizer=cmaes"]), run_dir)
    assert info.value.errno == 28  # ENOSPC
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "failed" and "No space left on device" in summary["error"]
    gens = (run_dir / "generations.csv").read_text().splitlines()
    population = (run_dir / "population.csv").read_text().splitlines()
    header = population[0].split(",")
    assert len(gens) == 1 + summary["generations_done"] > 2
    assert all(len(line.split(",")) == len(gens[0].split(",")) for line in gens)
    assert all(len(line.split(",")) == len(header) for line in population)  # no torn row
    assert population[-1].split(",")[0] == gens[-1].split(",")[0]  # both end at the same generation
    assert len(population) - 1 == 16 * summary["generations_done"]


def test_disk_full_on_the_command_line_is_one_line(small_disk, tmp_path):
    res = run_cli(["objective=rosenbrock", "generations=100000", f"hydra.run.dir={small_disk / 'run'}"], cwd=tmp_path)  # a fresh process: exit 2, one line
    assert res.returncode == 2
    assert one_line(res).startswith("surge-bench: filesystem error: cannot write") and "No space left" in res.stderr


def test_read_only_filesystem_is_one_line_and_nothing_is_written(small_disk, tmp_path):
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
    for args in ([*FAST, f"hydra.run.dir={small_disk / 'run'}"], ["-m", *FAST, "seed=0,1", f"hydra.sweep.dir={small_disk / 's'}"]):
        res = run_cli(args, cwd=tmp_path, in_process=True)
        assert res.returncode == 2
        assert "cannot write" in one_line(res) and "Read-only file system" in res.stderr
    assert list(small_disk.iterdir()) == []
