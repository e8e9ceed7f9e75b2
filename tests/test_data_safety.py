"""Nothing a user points at is ever deleted; signals and filesystem faults leave consistent records.

The command-line contract (exit 2, one line, no traceback) is checked on the real entry point; the
disk-full and read-only cases run on a small tmpfs (skipped, with the reason, where this process
may not mount one).
"""
from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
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


# ---------------------------------------------------------------- issue 31: ownership proven, folders, links


def full_tree(root: Path) -> dict:
    """Every path under root, never following a link: a file's sha256 and size, a link's target, a folder."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in sorted(dirnames + filenames):
            path = Path(dirpath) / name
            rel = str(path.relative_to(root))
            if path.is_symlink():
                out[rel] = "-> " + os.readlink(path)
            elif path.is_file():
                out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
            else:
                out[rel] = "dir"
    return out


def outside(entries: dict, folder: str) -> dict:
    return {k: v for k, v in entries.items() if k != folder and not k.startswith(folder + "/")}


def plant(root: Path, names) -> None:
    for rel in names:
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(f"the user's {rel}\n")


def test_overwrite_and_resume_change_no_byte_outside_the_harness_s_own_files(tmp_path):
    """A tree of user files, links and nested runs around (and inside) a run folder: every refused
    overwrite / resume changes no byte of it; the accepted ones change only the run's own files."""
    base = ["objective=sphere", "optimizer=cmaes", "generations=2"]
    outs = tmp_path / "outs"
    for name in ("run", "runB"):
        assert run_cli([*base, f"hydra.run.dir=outs/{name}"], cwd=tmp_path, in_process=True).returncode == 0
    plant(tmp_path, [".bashrc", "docs/thesis.tex", "outs/observations.log", "outs/user_dir/keep.txt"])
    (outs / "user_link").symlink_to(tmp_path / "docs")
    inside = ["outs/run/observations.log", "outs/run/final_report.md", "outs/run/x/summary.json",
              "outs/run/mypolicy.pt", "outs/run/checkpoints/model_9.pt"]
    plant(tmp_path, inside)
    (outs / "run" / "link").symlink_to(outs / "user_dir")
    before = full_tree(tmp_path)
    refused = [("outs/run", "overwrite=true", "outs/run/link is a link; surge-bench never follows a link"),
               ("outs/run", "resume=true", "outs/run/link is a link; surge-bench never follows a link"),
               ("outs", "resume=true", "outs/run/link is a link"),  # the first link, sorted
               (str(tmp_path), "resume=true", "is the working directory or a folder above it")]
    for folder, switch, fragment in refused:
        res = run_cli([*base, f"hydra.run.dir={folder}", switch], cwd=tmp_path, in_process=True)
        assert res.returncode == 2 and fragment in one_line(res), (folder, switch, res.stderr)
        assert full_tree(tmp_path) == before, (folder, switch)
    (outs / "user_link").unlink()
    (outs / "run" / "link").unlink()
    before = full_tree(tmp_path)
    for folder, switch, fragment in [
            ("outs/run", "overwrite=true", "holds files surge-bench did not write (checkpoints/model_9.pt and 4 more)"),
            ("outs", "resume=true", "holds no surge-bench run at its own top level"),
            ("outs", "overwrite=true", "was not written by surge-bench (no claim.json)")]:
        res = run_cli([*base, f"hydra.run.dir={folder}", switch], cwd=tmp_path, in_process=True)
        assert res.returncode == 2 and fragment in one_line(res), (folder, switch, res.stderr)
        assert full_tree(tmp_path) == before, (folder, switch)
    # a run nested in the run folder is someone else's: overwrite refuses it
    for rel in inside:
        (tmp_path / rel).unlink()
    for empty in ("outs/run/x", "outs/run/checkpoints"):
        (tmp_path / empty).rmdir()
    assert run_cli([*base, "hydra.run.dir=outs/run/inner"], cwd=tmp_path, in_process=True).returncode == 0
    before = full_tree(tmp_path)
    res = run_cli([*base, "hydra.run.dir=outs/run", "overwrite=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "did not write (inner/.hydra/config.yaml and" in one_line(res)
    assert full_tree(tmp_path) == before
    shutil.rmtree(outs / "run" / "inner")
    # accepted: only the run's own files change, and the run folder then holds exactly a run
    before = full_tree(tmp_path)
    for switch in ("overwrite=true", "resume=true"):
        res = run_cli([*base, "hydra.run.dir=outs/run", switch, "optimizer.sigma0=0.4"], cwd=tmp_path, in_process=True)
        assert res.returncode == 0, res.stderr
        after = full_tree(tmp_path)
        assert outside(after, "outs/run") == outside(before, "outs/run"), switch
        assert sorted(k for k in after if k.startswith("outs/run/")) == sorted(k for k in before if k.startswith("outs/run/"))
    assert json.loads((outs / "run" / "summary.json").read_text())["config"]["optimizer.sigma0"] == 0.4


def test_a_sweep_and_a_single_run_never_go_into_each_other_s_folder(tmp_path):
    base = ["objective=sphere", "optimizer=cmaes", "generations=2"]
    assert run_cli([*base, "hydra.run.dir=single"], cwd=tmp_path, in_process=True).returncode == 0
    assert run_cli(["-m", *base, "seed=0,1", "hydra.sweep.dir=sweep", "hydra.launcher.n_jobs=1"], cwd=tmp_path,
                   in_process=True).returncode == 0
    before = full_tree(tmp_path)
    for args, fragment in [
            (["-m", *base, "seed=5,6", "hydra.sweep.dir=single"], "hydra.sweep.dir: single is a single run's folder"),
            ([*base, "hydra.run.dir=sweep"], "hydra.run.dir: sweep is a sweep folder (multirun.yaml)"),
            ([*base, "hydra.run.dir=sweep/0_cmaes_sphere_s0"], "holds no surge-bench run at its own top level")]:
        for switch in ("resume=true", "overwrite=true"):
            res = run_cli([*args, switch], cwd=tmp_path, in_process=True)
            assert res.returncode == 2, (args, switch, res.stderr)
            line = one_line(res)
            assert fragment in line or ("overwrite" in switch and "no claim.json" in line), (args, switch, line)
            assert full_tree(tmp_path) == before, (args, switch)
    # the sweep itself: overwrite removes exactly its files (a user file in a job folder is refused)
    plant(tmp_path, ["sweep/0_cmaes_sphere_s0/observations.log"])
    res = run_cli(["-m", *base, "seed=0,1", "hydra.sweep.dir=sweep", "overwrite=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "did not write (0_cmaes_sphere_s0/observations.log)" in one_line(res)
    (tmp_path / "sweep" / "0_cmaes_sphere_s0" / "observations.log").unlink()
    res = run_cli(["-m", *base, "seed=0,1", "hydra.sweep.dir=sweep", "overwrite=true", "hydra.launcher.n_jobs=1"],
                  cwd=tmp_path, in_process=True)
    assert res.returncode == 0, res.stderr


def test_resume_and_the_claim_never_write_through_a_link(tmp_path):
    user = tmp_path / "user.txt"
    user.write_text("mine\n")
    run = tmp_path / "run"
    run.mkdir()
    (run / "claim.json").symlink_to(user)
    with pytest.raises(OSError):
        claims.claim(run, exclusive=False)
    assert user.read_text() == "mine\n"
    from surge_bench.records.writing import Recorder

    (run / "generations.csv").symlink_to(user)
    with pytest.raises(OSError):
        Recorder._append(run / "generations.csv", None, [{"a": 1}])
    with pytest.raises(OSError):
        Recorder._append(run / "generations.csv", ["a"], [{"a": 1}])
    assert user.read_text() == "mine\n"


def test_an_old_run_without_a_manifest_resumes_and_overwrite_deletes_only_exact_names(tmp_path):
    """A run folder an older surge-bench wrote (claim.json, no manifest.json): resume works; overwrite
    deletes only the exact names it wrote and refuses a look-alike."""
    from surge_bench import manifest

    base = ["objective=sphere", "optimizer=cmaes", "generations=2", "hydra.run.dir=old"]
    assert run_cli(base, cwd=tmp_path, in_process=True).returncode == 0
    (tmp_path / "old" / manifest.NAME).unlink()
    res = run_cli([*base, "resume=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 0 and (tmp_path / "old" / manifest.NAME).is_file(), res.stderr
    (tmp_path / "old" / manifest.NAME).unlink()
    plant(tmp_path, ["old/my_notes.log"])
    res = run_cli([*base, "overwrite=true"], cwd=tmp_path, in_process=True)
    assert res.returncode == 2 and "did not write (my_notes.log)" in one_line(res)
    (tmp_path / "old" / "my_notes.log").unlink()
    assert run_cli([*base, "overwrite=true"], cwd=tmp_path, in_process=True).returncode == 0


# ---------------------------------------------------------------- issue 31 D6: a damaged numba cache


NUMBA_PROBE = ("import numpy as np\nfrom objectives.mups import trajectory as t\nout = np.zeros(3, np.int64)\n"
               "t.last_real_rows(np.array([-1, 2, 5]), np.array([False, True, False]), 10, out)\nprint(out.tolist())\n")


def _probe(cache: Path):
    return subprocess.run([sys.executable, "-c", NUMBA_PROBE], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, NUMBA_CACHE_DIR=str(cache)))


@pytest.fixture(scope="module")
def clean_numba_cache(tmp_path_factory):
    cache = tmp_path_factory.mktemp("numba_clean")
    res = _probe(cache)
    assert res.returncode == 0 and res.stdout.strip() == "[10, 2, 6]", res.stderr
    return cache


@pytest.mark.parametrize("damage", ["half", "random", "empty", "index_garbled"])
def test_a_damaged_numba_cache_is_recompiled_once_with_one_line(damage, clean_numba_cache, tmp_path):
    cache = tmp_path / "cache"
    shutil.copytree(clean_numba_cache, cache)
    files = sorted(cache.rglob("trajectory.last_real_rows-*.nb[ic]"))
    assert len(files) == 2
    for path in files:
        data = path.read_bytes()
        if damage == "half":
            path.write_bytes(data[: len(data) // 2])
        elif damage == "random":
            path.write_bytes(os.urandom(len(data)))
        elif damage == "empty":
            path.write_bytes(b"")
        elif path.suffix == ".nbi":  # only the index, garbled after its version header (numba's own pickle)
            with open(path, "rb") as fh:
                pickle.load(fh)
                head = fh.tell()
            path.write_bytes(data[:head] + bytes(b ^ 0x5A for b in data[head:]))
    res = _probe(cache)
    assert res.returncode == 0 and res.stdout.strip() == "[10, 2, 6]", res.stderr  # the result of a clean cache
    assert "Traceback" not in res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "numba cache: damaged entries dropped in" in lines[0] and "recompiling once" in lines[0]
    assert "last_real_rows" in lines[0]
    again = _probe(cache)  # the entry was written anew: a clean load, nothing said
    assert again.returncode == 0 and again.stderr.strip() == "", again.stderr
