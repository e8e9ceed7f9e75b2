"""Every entry refuses bad input with one line naming the field and the allowed values.

The table goes through the same code the command lines run (compose the real config, then
``run`` / the tool function / ``analysis.__main__.main``); a few subprocess tests check the
command-line contract itself: exit code 2, one line on stderr, no traceback, and in a multirun
every bad job recorded as ``failed`` with one summary line at the end.
"""
from __future__ import annotations

import contextlib
import io
import json
import subprocess

import pytest
from conftest import compose_cfg, run_cli

from objectives.space import ConfigError

# (entry, overrides, expected fragment of the message); "run" cases get generations=1 first, so a
# case that is wrongly accepted costs one generation, not fifty.
RUN, LANDSCAPE, GRADQUALITY, RENDER = "run", "landscape", "gradquality", "render"
FOLDER, LAUNCHER = "folder", "launcher"  # the run-dir guard (a named folder set-up) and the launcher check
ANALYSIS, QUERY = "analysis", "analysis.query"  # command lines: argv, with TMP / FILE / RO placeholders
CASES = [
    (RUN, ["generations=0"], "generations: must be an integer >= 1"),
    (RUN, ["generations=abc"], "generations: must be an integer >= 1"),
    (RUN, ["generations=2.5"], "generations: must be an integer >= 1"),
    (RUN, ["budget=0"], "budget: must be null (generations decide) or an integer >= 1 (objective evaluations), got 0"),
    (RUN, ["budget=-16"], "budget: must be null (generations decide) or an integer >= 1"),
    (RUN, ["budget=160.5"], "budget: must be null (generations decide) or an integer >= 1"),
    (RUN, ["budget=abc"], "budget: must be null (generations decide) or an integer >= 1"),
    (RUN, ["budget=true"], "budget: must be null (generations decide) or an integer >= 1"),
    (RUN, ["optimizer=surge", "objective=sphere", "budget=16"],
     "budget: 16 evaluations buy no generation of optimizer 'surge' (17 evaluations per generation)"),
    (RUN, ["optimizer.popsize=1"], "optimizer.popsize: must be an integer >= 2"),
    (RUN, ["optimizer.sigma0=-1"], "optimizer.sigma0"),
    (RUN, ["optimizer.sigma0=nan"], "optimizer.sigma0"),
    (RUN, ["optimizer.eta0=-0.1"], "optimizer.eta0"),
    (RUN, ["optimizer.schedule=exp"], "optimizer.schedule: unknown schedule 'exp'; allowed"),
    (RUN, ["objective.cost.w_heat=nan"], "objective.cost.w_heat: must be a finite number >= 0, got nan"),
    (RUN, ["objective.cost.w_heat=inf"], "objective.cost.w_heat: must be a finite number >= 0, got inf"),
    (RUN, ["objective.cost.w_heat=-1"], "objective.cost.w_heat: must be a finite number >= 0"),
    (RUN, ["objective.cost.w_height=-5"], "objective.cost.w_height: must be a finite number >= 0"),
    (RUN, ["objective.cost.z_des=nan"], "objective.cost.z_des: must be a finite number, got nan"),
    (RUN, ["objective.cost.v_des=inf"], "objective.cost.v_des: must be a finite number"),
    (RUN, ["objective.cost.kp=-40"], "objective.cost.kp: must be a finite number >= 0"),
    (RUN, ["objective.cost.torque=foo"], "objective.cost.torque: expected one of ['surrogate_pd', 'sim_motor']"),
    (RUN, ["+objective.cost.w_foo=1"], "unknown key 'w_foo' for CostSettings; allowed: w_heat"),
    (RUN, ["objective/policy=reference", "+objective.policy.foo=1"], "unknown key 'foo' for PolicyParams; allowed: apex_height"),
    (RUN, ["+objective.policy.foo=1"], "objective.policy: unknown key 'foo' for LearnedPolicy.from_task; allowed: checkpoint"),
    (RUN, ["objective.policy=learned"], "the policy is a config group now: objective/policy=learned"),
    # issue 19 §2: a commanded speed the policy was not trained on (the shipped one: 0 only)
    (RUN, ["objective.cost.v_des=0.3"], "objective.cost.v_des: 0.3 m/s is outside the commands the policy"),
    (RUN, ["objective=mups_forward", "objective.cost.v_des=0.7"], "trained on ({0} ∪ [-0.5, -0.2] ∪ [0.2, 0.5] m/s)"),
    (RUN, ["objective=mups_forward", "objective.cost.v_des=0.1"], "objective.cost.v_des: 0.1 m/s is outside"),
    (RUN, ["objective.n_steps=abc"], "objective.n_steps: must be an integer >= 1, got 'abc'"),
    (RUN, ["objective.n_steps=1.5"], "objective.n_steps: must be an integer >= 1, got 1.5"),
    (RUN, ["objective.n_steps=0"], "objective.n_steps: must be an integer >= 1, got 0"),
    (RUN, ["objective.threads=0"], "objective.threads: must be an integer >= 1, got 0"),
    (RUN, ["objective.threads=1.5"], "objective.threads: must be an integer >= 1, got 1.5"),
    (RUN, ["objective.fall_penalty_per_step=nan"], "objective.fall_penalty_per_step: must be a finite number >= 0"),
    (RUN, ["objective.fall_penalty_per_step=-1"], "objective.fall_penalty_per_step: must be a finite number >= 0"),
    (RUN, ["objective.diverged_penalty=0"], "objective.diverged_penalty: must be a finite number > 0"),
    (RUN, ["objective=mups_slice", "objective.fixed={l_r: nan}"], "objective.fixed.l_r: must be a finite number > 0"),
    (RUN, ["objective=mups_slice", "objective.fixed={l_r: -0.1}"], "objective.fixed.l_r: must be a finite number > 0"),
    (RUN, ["objective=mups_slice", "objective.fixed=middle"], "objective.fixed: expected one of ['centre', 'nominal']"),
    (RUN, ["objective=mups_slice", "objective.fixed={l_x: 0.1}"], "objective.fixed: unknown parameter(s) ['l_x']"),
    (RUN, ["objective.x0_physical=[8000,0.11,0.07,0.02]"],
     "objective.x0_physical: start point outside the bounds; 'l_r' = 0.07 not in [0.08, 0.14] (physical units)"),
    (RUN, ["objective.x0_physical=[8000,0.11]"], "objective.x0_physical: expected 4 values"),
    (RUN, ["objective=mups_payload", "objective.payload.mass=-1"], "objective.payload.mass: expected a number in [0, 2], got -1"),
    (RUN, ["objective=mups_payload", "objective.payload.mass=abc"], "objective.payload.mass: expected a number in [0, 2]"),
    (RUN, ["objective=mups_payload", "objective.payload.x=0.5"], "objective.payload.x: expected a number in [-0.325, 0.325]"),
    (RUN, ["objective=mups_payload", "objective.payload.z=0.01"], "objective.payload.z: expected a number in [0.075, 0.2]"),
    (RUN, ["objective=mups_payload", "~objective.payload.z"], "objective.payload: expected a mapping with the keys ['mass', 'x', 'z']"),
    (RUN, ["objective=mups_leg", "objective.parameters=arm"], "objective.parameters: expected one of ['leg', 'spring'], got 'arm'"),
    (RUN, ["objective=mups_leg", "objective.active=[k_s,l_foot]"], "objective.active: expected distinct names from ['k_s', 'l_0', 'l_r', 'l_c', 'l_shank'"),
    (RUN, ["objective=mups_leg", "objective/policy=learned"], "was trained for designs of 4 parameters, the problem's have 8"),
    (RUN, ["objective.sim.gains=foo"], "objective.sim.gains: expected one of"),
    (RUN, ["objective.sim.integrator=rk5"], "objective.sim.integrator: expected one of"),
    (RUN, ["objective.sim.pitch_limit=0"], "objective.sim.pitch_limit: must be > 0 rad"),
    (RUN, ["objective=flat_basin", "objective.width=1e-200"], "objective.width: must be finite and > 1e-150"),
    (RUN, ["objective=flat_basin", "objective.width=0"], "objective.width: must be finite and >"),
    (RUN, ["objective=rastrigin", "objective.amplitude=nan"], "objective.amplitude"),
    (RUN, ["objective=ellipsoid", "objective.condition=0.5"], "objective.condition: must be finite and >= 1"),
    (RUN, ["objective=sphere", "objective.center=[1,2]"], "objective.center: expected a finite scalar or 4 values"),
    (RUN, ["objective=sphere", "objective.surrogate.kind=foo"], "objective.surrogate"),
    (RUN, ["objective=bbob", "optimizer=surge"], "needs a surrogate gradient, but objective 'bbob' has none"),
    (RUN, ["objective=sphere", "objective.dim=0"], "objective.dim: must be an integer >= 1"),
    (RUN, ["resume=maybe"], "resume: must be true or false"),
    (RUN, ["resume=true", "overwrite=true"], "resume, overwrite: choose one"),
    (RUN, ["overwrite=1"], "overwrite: must be true or false"),
    (LANDSCAPE, ["fd.step=0"], "fd.step: must be a finite number > 0, got 0"),
    (LANDSCAPE, ["fd.step=nan"], "fd.step: must be a finite number > 0"),
    (LANDSCAPE, ["fd.method=forward"], "fd.method: unknown method 'forward'; allowed: step, grid"),
    (LANDSCAPE, ["grid=2"], "grid: must be an integer >= 3"),
    (LANDSCAPE, ["batch=0"], "batch: must be an integer >= 1"),
    (LANDSCAPE, ["objective=mups"], "the landscape tool needs a 2-D objective"),
    (GRADQUALITY, ["step=0"], "step: must be a finite number > 0, got 0"),
    (GRADQUALITY, ["step=abc"], "step: must be a finite number > 0, got 'abc'"),
    (GRADQUALITY, ["compare_steps=[0.01,-1]"], "compare_steps: must be a finite number > 0, got -1"),
    (RENDER, ["width=4"], "width: must be an integer >= 16"),
    (RENDER, ["design=[1,2]"], "design: expected"),
    (RENDER, ["gl=vulkan"], "gl: unknown backend 'vulkan'"),
    # issue 31 D7: a design outside the box (or one MjSpec cannot compile) is one line, not MuJoCo's traceback
    (RENDER, ["objective=mups_leg", "design=[8000,0.11,0.13,0.02,0.0,0.02,0.252,0.30]"],
     "design: outside the box: l_shank = 0 not in [0.176, 0.264]"),
    (RENDER, ["design=[9100,0.11,0.1,0.03]"], "design: outside the box: k_s = 9100 not in [823, 9053]"),
    (RENDER, ["design=[9040,0.1196,0.1115,0.0401]"], "design: outside the box: l_c = 0.0401 not in [0.02, 0.04]"),
    # issue 21 part A: folders the harness must not write into or delete, and the launcher
    (FOLDER, ["dot", "overwrite"], "hydra.run.dir: '.' is the working directory"),
    (FOLDER, ["empty", "overwrite"], "hydra.run.dir: '.' is the working directory"),
    (FOLDER, ["cwd_absolute", "overwrite"], "is the working directory or a folder above it"),
    (FOLDER, ["parent_of_cwd", "overwrite"], "is the working directory or a folder above it"),
    (FOLDER, ["a_file", "none"], "is a file, not a folder; choose another hydra.run.dir"),
    (FOLDER, ["under_a_file", "none"], "is a file, not a folder; choose another hydra.run.dir"),
    (FOLDER, ["user_folder", "overwrite"], "was not written by surge-bench (no claim.json)"),
    (FOLDER, ["run_with_user_file", "overwrite"], "holds files surge-bench did not write (notes/thesis.tex and 1 more)"),
    (FOLDER, ["run_with_user_link", "overwrite"], "run/link is a link; surge-bench never follows a link inside a run folder"),
    (FOLDER, ["owner_alive", "overwrite"], "is being written by a live process (pid"),
    (FOLDER, ["owner_alive", "resume"], "is being written by a live process (pid"),
    (FOLDER, ["owner_alive", "none"], "is being written by a live process (pid"),
    (FOLDER, ["dead_run", "none"], "already holds a run (status interrupted)"),
    (FOLDER, ["user_folder", "resume"], "resume: "),
    # issue 31: ownership proven by the manifest, a run folder is a run folder, no link followed
    (FOLDER, ["look_alike_log", "overwrite"], "holds files surge-bench did not write (observations.log)"),
    (FOLDER, ["look_alike_outputs", "overwrite"], "holds files surge-bench did not write (checkpoints/model_9.pt and 5 more)"),
    (FOLDER, ["forged_claim", "overwrite"], "holds files surge-bench did not write (checkpoints/model_9.pt and 5 more)"),
    (FOLDER, ["replaced_record", "overwrite"], "holds files surge-bench did not write (summary.json)"),
    (FOLDER, ["parent_of_runs", "resume"], "holds no surge-bench run at its own top level"),
    (FOLDER, ["parent_of_runs", "overwrite"], "was not written by surge-bench (no claim.json)"),
    (FOLDER, ["home_like", "resume"], "records somewhere below do not count"),
    (FOLDER, ["linked_claim", "resume"], "run/claim.json is a link; surge-bench never follows a link"),
    (FOLDER, ["linked_hydra", "resume"], "run/.hydra is a link; surge-bench never follows a link"),
    (FOLDER, ["linked_job", "resume", "sweep"], "run/0_job is a link; surge-bench never follows a link"),
    (FOLDER, ["sweep", "resume"], "is a sweep folder (multirun.yaml); a single run never goes into it"),
    (FOLDER, ["sweep", "overwrite"], "is a sweep folder (multirun.yaml); a single run never goes into it"),
    (FOLDER, ["dead_run", "resume", "sweep"], "is a single run's folder (claim.json, summary.json at its top)"),
    (FOLDER, ["dead_run", "overwrite", "sweep"], "is a single run's folder"),
    (FOLDER, ["sweep_with_nested_run", "overwrite", "sweep"], "did not write (mine/claim.json and 2 more)"),
    (FOLDER, ["sweep_with_user_file", "overwrite", "sweep"], "did not write (0_job/observations.log)"),
    (FOLDER, ["old_sweep_with_user_folder", "overwrite", "sweep"], "did not write (notes/summary.json)"),
    (LAUNCHER, ["n_jobs=0"], "hydra.launcher.n_jobs: must be an integer >= 1 (or -1 for every core), got 0"),
    (LAUNCHER, ["n_jobs=abc"], "hydra.launcher.n_jobs: must be an integer >= 1 (or -1 for every core), got 'abc'"),
    (LAUNCHER, ["n_jobs=1.5"], "hydra.launcher.n_jobs: must be an integer >= 1"),
    (LAUNCHER, ["n_jobs=true"], "hydra.launcher.n_jobs: must be an integer >= 1"),
    # issue 21 part B: the run config's own keys, vector settings, analysis --out, analysis.query
    (RUN, ["+generation=3"], "generation: unknown key (did you mean 'generations'?); allowed: optimizer, objective, "
                             "seed, generations, budget, resume, overwrite, record, hydra"),
    (RUN, ["+foo=1"], "foo: unknown key; allowed: optimizer, objective, seed"),
    (RUN, ["+record.gradient_chek=true"], "record.gradient_chek: unknown key (did you mean 'gradient_check'?); "
                                          "allowed: gradient_check, gradient_check_step"),
    (RUN, ["record.gradient_check=maybe"], "record.gradient_check: must be true or false, got 'maybe'"),
    (RUN, ["record.gradient_check=1"], "record.gradient_check: must be true or false, got 1"),
    (RUN, ["record.gradient_check_step=0"], "record.gradient_check_step: must be a finite number > 0, got 0"),
    (RUN, ["record.gradient_check_step=nan"], "record.gradient_check_step: must be a finite number > 0, got nan"),
    (RUN, ["record.gradient_check_step=-0.1"], "record.gradient_check_step: must be a finite number > 0"),
    (RUN, ["objective=rosenbrock", "objective.x0=[0,0,0,abc]"],
     "objective.x0: expected a number or a list of numbers, got [0, 0, 0, 'abc']"),
    (RUN, ["objective=bbob", "optimizer=cmaes", "objective.x0=abc"], "objective.x0: expected a number or a list"),
    (RUN, ["objective=sphere", "objective.upper=[1,2,3,x]"], "objective.upper: expected a number or a list"),
    (RUN, ["objective=sphere", "objective.center=[0,0,0,abc]"], "objective.center: expected a number or a list"),
    (RUN, ["objective.x0_physical=[8000,0.11,0.1,abc]"], "objective.x0_physical: expected a number or a list"),
    (ANALYSIS, ["TMP", "--out", "RO"], "analysis: --out: cannot write the report into"),
    (ANALYSIS, ["TMP", "--out", "RO/new/report"], "is on a read-only filesystem"),
    (ANALYSIS, ["TMP", "--out", "FILE/report"], "FILE is a file, not a folder"),
    (QUERY, ["", "TMP"], "analysis.query: SQL error: the SQL is empty; give one statement"),
    (QUERY, ["   ", "TMP"], "analysis.query: SQL error: the SQL is empty"),
    (QUERY, ["-- only a comment", "TMP"], "the SQL returns no rows (only comments, or not a query)"),
    (QUERY, ["SELECT 1", "TMP", "--csv", "FILE/q.csv"], "--csv: cannot write"),
    (QUERY, ["SELECT 1", "TMP", "--csv", "TMP"], "is a folder; give a file name"),
    (QUERY, ["SELECT 1", "TMP", "--csv", "RO/q.csv"], "is on a read-only filesystem"),
    (QUERY, ["SELECT 1", "TMP", "--max-rows", "-1"], "--max-rows: must be an integer >= 0, got '-1'"),
    (QUERY, ["SELECT 1", "TMP", "--max-rows", "-5"], "--max-rows: must be an integer >= 0"),
    (QUERY, ["SELECT 1", "TMP", "--max-rows", "1.5"], "--max-rows: must be an integer >= 0, got '1.5'"),
    # issue 31: analysis.query only reads
    (QUERY, ["COPY runs TO '/tmp/surge_bench_never.csv'", "TMP"], "analysis.query is read-only: COPY statements are refused"),
    (QUERY, ["CREATE TABLE t AS SELECT 1", "TMP"], "analysis.query is read-only: CREATE statements are refused"),
    (QUERY, ["INSERT INTO runs SELECT * FROM runs", "TMP"], "analysis.query is read-only: INSERT statements are refused"),
    (QUERY, ["ATTACH 'other.db'", "TMP"], "analysis.query is read-only: ATTACH statements are refused"),
    (QUERY, ["SELECT * FROM read_csv('/etc/hostname')", "TMP"], "file system operations are disabled"),
]


def _folder_case(name: str, tmp_path):
    """A named folder set-up for the run-dir guard; returns the hydra.run.dir value to guard."""
    from surge_bench import claims, manifest
    from surge_bench.records import write_json

    run = tmp_path / "run"
    if name in ("dot", "empty"):
        return {"dot": ".", "empty": ""}[name]
    if name == "cwd_absolute":
        return str(tmp_path)
    if name == "parent_of_cwd":
        return str(tmp_path.parent)
    if name in ("a_file", "under_a_file"):
        run.write_text("a file")
        return str(run / "sub") if name == "under_a_file" else str(run)
    run.mkdir()
    (run / "summary.json").write_text('{"status": "complete"}')
    if name == "user_folder":
        (run / "summary.json").unlink()
        (run / "notes").mkdir()
        (run / "notes" / "thesis.tex").write_text("\\chapter{}")
        return str(run)
    claims.claim(run)
    manifest.note(run, "summary.json")  # as the harness's Recorder does
    if name != "owner_alive":
        claims.release(run)
    if name == "run_with_user_file":
        (run / "precious.txt").write_text("mine")
        (run / "notes").mkdir()
        (run / "notes" / "thesis.tex").write_text("\\chapter{}")
    if name == "run_with_user_link":
        (run / "link").symlink_to(tmp_path)
    _issue31_case(name, run, tmp_path)
    if name == "dead_run":
        write_json(run / "summary.json", {"status": "running", "heartbeat": {"unix": 0.0, "pid": 2**22 + 7,
                                                                             "host": "elsewhere", "time": "then"}})
    return str(run)



def _issue31_case(name: str, run, tmp_path) -> None:
    """The folder set-ups of issue 31 on a claimed run folder ``run`` (its summary.json listed)."""
    from surge_bench import claims, manifest
    from surge_bench.records import write_json

    def user_files(folder, names):
        for rel in names:
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)
            (folder / rel).write_text("the user's")

    looks_like = ["observations.log", "final_report.md", "x/summary.json", "mypolicy.pt",
                  "checkpoints/model_9.pt", "my_bench.json"]
    if name == "look_alike_log":
        user_files(run, ["observations.log"])
    elif name == "look_alike_outputs":
        user_files(run, looks_like)
    elif name == "forged_claim":  # a user folder with a claim.json of a dead pid and no manifest
        (run / manifest.NAME).unlink()
        user_files(run, looks_like)
    elif name == "replaced_record":
        (run / "summary.json").unlink()
        (run / "summary.json").write_text('{"mine": 1}')
    elif name in ("parent_of_runs", "home_like"):
        claims.release(run)
        for f in run.iterdir():
            f.unlink()
        run.rmdir()
        run.mkdir()
        for sub in (("runA", "runB") if name == "parent_of_runs" else ("old/outputs/r1",)):
            claims.claim(run / sub)
            claims.release(run / sub)
            write_json(run / sub / "summary.json", {"status": "complete"})
        if name == "home_like":
            user_files(run, [".bashrc", "docs/thesis.tex"])
    elif name == "linked_claim":
        (tmp_path / "user.txt").write_text("mine")
        (run / "claim.json").unlink()
        (run / "claim.json").symlink_to(tmp_path / "user.txt")
    elif name == "linked_hydra":
        (tmp_path / "user_dir").mkdir()
        (run / ".hydra").symlink_to(tmp_path / "user_dir")
    elif name == "old_sweep_with_user_folder":  # no manifest: an older surge-bench's sweep, exact names only
        (run / manifest.NAME).unlink()
        (run / "summary.json").unlink()
        (run / "multirun.yaml").write_text("hydra: {}\n")
        user_files(run, ["0_job/.hydra/overrides.yaml", "0_job/summary.json", "notes/summary.json"])
    elif name in ("sweep", "linked_job", "sweep_with_nested_run", "sweep_with_user_file"):
        (run / "summary.json").unlink()
        manifest.note(run, kind="sweep", declare=("multirun.yaml",))
        (run / "multirun.yaml").write_text("hydra: {}\n")
        job = run / "0_job"
        job.mkdir()
        manifest.note(job, kind="job", sweep=manifest.load(run)["id"])
        write_json(job / "summary.json", {"status": "complete"})
        if name == "linked_job":
            (tmp_path / "user_dir").mkdir()
            (run / "0_job").rename(tmp_path / "user_dir" / "0_job")
            (run / "0_job").symlink_to(tmp_path / "user_dir" / "0_job")
        if name == "sweep_with_nested_run":
            claims.claim(run / "mine")
            claims.release(run / "mine")
            write_json(run / "mine" / "summary.json", {"status": "complete"})
        if name == "sweep_with_user_file":
            user_files(job, ["observations.log"])


@contextlib.contextmanager
def _read_only_folder(tmp_path):
    """A bind mount of an empty folder, read-only (root ignores permission bits, not a ro mount)."""
    src, dst = tmp_path / "ro_src", tmp_path / "RO"
    src.mkdir()
    dst.mkdir()
    res = subprocess.run(["mount", "--bind", "-o", "ro", str(src), str(dst)], capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot bind-mount a read-only folder here: {res.stderr.strip()}")
    try:
        yield dst
    finally:
        subprocess.run(["umount", str(dst)], check=True)


def _cli_exit_2(entry: str, argv: list[str], tmp_path):
    """Run the command line's main in process; its one stderr line as a ConfigError when it exits 2
    (the command-line form of a config error), a test failure otherwise."""
    from analysis.__main__ import main as analysis_main
    from analysis.query import main as query_main

    (tmp_path / "FILE").write_text("not a folder")
    with contextlib.ExitStack() as stack:
        if any(a.startswith("RO") for a in argv):
            stack.enter_context(_read_only_folder(tmp_path))
        argv = [str(tmp_path / a) if a.split("/")[0] in ("TMP", "FILE", "RO") else a for a in argv]
        argv = [a.replace(str(tmp_path / "TMP"), str(tmp_path)) for a in argv]
        err = io.StringIO()
        with contextlib.redirect_stderr(err):
            try:
                code = (analysis_main if entry == ANALYSIS else query_main)(argv)
            except SystemExit as exc:
                code = exc.code
    lines = [line for line in err.getvalue().splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err.getvalue(), (code, err.getvalue())
    raise ConfigError(lines[0])


def _raise_for(entry: str, overrides: list[str], tmp_path):
    if entry in (ANALYSIS, QUERY):
        _cli_exit_2(entry, overrides, tmp_path)
    elif entry == FOLDER:
        from surge_bench import claims
        from surge_bench.run_dir import guard_folder
        folder = _folder_case(overrides[0], tmp_path)
        before = _tree(tmp_path)
        kind = overrides[2] if len(overrides) > 2 else "run"
        field = "hydra.sweep.dir" if kind == "sweep" else "hydra.run.dir"
        try:
            guard_folder(field, folder, overrides[1] == "resume", overrides[1] == "overwrite", kind=kind)
        except ConfigError:
            assert _tree(tmp_path) == before  # a refused folder: not one byte changed
            raise
        finally:
            claims.release(tmp_path / "run")
    elif entry == LAUNCHER:
        from omegaconf import OmegaConf

        from surge_bench.run_dir import check_launcher
        key, value = overrides[0].split("=")
        check_launcher(OmegaConf.create({"hydra": {"launcher": {key: OmegaConf.create(f"v: {value}").v}}}))
    elif entry == RUN:
        from surge_bench.run import run
        run(compose_cfg(["generations=1", *overrides]), tmp_path / "run")
    elif entry == LANDSCAPE:
        from surge_bench.landscape import landscape
        landscape(compose_cfg(["grid=3", *overrides], config_name="landscape"), tmp_path / "land")
    elif entry == GRADQUALITY:
        from surge_bench.gradquality import gradquality
        gradquality(compose_cfg(["grid=2", *overrides], config_name="gradquality"), tmp_path / "gq")
    elif entry == RENDER:
        from mups_tools.render import render
        render(compose_cfg(overrides, config_name="render"), tmp_path / "render")


@pytest.mark.parametrize(("entry", "overrides", "fragment"), CASES, ids=[f"{e}:{' '.join(o)}" for e, o, _ in CASES])
def test_bad_setting_is_one_config_error_naming_the_field(entry, overrides, fragment, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as info:
        _raise_for(entry, overrides, tmp_path)
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message


@pytest.mark.parametrize(("old", "new"), [
    ("objective.policy_checkpoint=/p.pt", "now objective.policy.checkpoint=/p.pt"),
    ("+objective.policy_params.pitch_kp=8", "now +objective.policy.pitch_kp=8"),
    ("full.policy_checkpoint=x", "now full.policy.checkpoint=x"),
])
def test_the_old_policy_keys_fail_with_one_line_naming_the_new_spelling(old, new, capsys):
    from surge_bench.cli import renamed_override_exit

    renamed_override_exit(["objective=mups", "objective.policy.checkpoint=/p.pt", "-m"])  # the new spellings pass
    with pytest.raises(SystemExit) as info:
        renamed_override_exit(["objective=mups", old])
    assert info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("surge-bench: config error: ") and new in lines[0]


def _tree(root):
    """Every path under root with a checksum of its bytes (links by their target)."""
    import hashlib
    import os
    out = {}
    for path in sorted(root.rglob("*")):
        if path.is_symlink():
            out[str(path)] = "->" + os.readlink(path)
        elif path.is_file():
            out[str(path)] = hashlib.sha256(path.read_bytes()).hexdigest()
        else:
            out[str(path)] = "dir"
    return out


ANALYSIS_CASES = [
    (["--bootstrap", "0"], "--bootstrap: must be an integer >= 1, got 0"),
    (["--baseline", "nope"], "--baseline: unknown optimizer config 'nope'; allowed: cmaes"),
    (["--evals-axis", "cubic"], "--evals-axis: invalid choice: 'cubic'"),
    (["--bootstrap", "many"], "--bootstrap: invalid int value: 'many'"),
    (["--out", "FILE"], "--out: must be a folder (existing or new)"),
]


@pytest.mark.parametrize(("argv", "fragment"), ANALYSIS_CASES, ids=[" ".join(a) for a, _ in ANALYSIS_CASES])
def test_bad_analysis_option_exits_2_with_one_line(argv, fragment, tmp_path, capsys):
    from analysis.__main__ import main
    (tmp_path / "FILE").write_text("not a folder")
    argv = [str(tmp_path / "FILE") if a == "FILE" else a for a in argv]
    with pytest.raises(SystemExit) as info:
        main([str(tmp_path), *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert fragment in err and "Traceback" not in err


def test_analysis_of_a_missing_folder_is_exit_2(tmp_path, capsys):
    from analysis.__main__ import main
    assert main([str(tmp_path / "nope")]) == 2
    assert "analysis: not a folder" in capsys.readouterr().err


def test_table_covers_at_least_130_bad_inputs():
    assert len(CASES) + len(ANALYSIS_CASES) >= 130


# ---------------------------------------------------------------- the command lines themselves


def _one_line_no_traceback(res) -> str:
    assert "Traceback" not in res.stderr + res.stdout
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, res.stderr
    return lines[0]


@pytest.mark.parametrize(("module", "args", "fragment"), [
    ("surge_bench", ["+objective.cost.w_foo=1"], "unknown key 'w_foo' for CostSettings"),
    ("surge_bench", ["objective.n_steps=abc"], "objective.n_steps: must be an integer >= 1, got 'abc'"),
    ("surge_bench", ["objective=sphere", "budget=0"], "budget: must be null (generations decide) or an integer >= 1"),
    ("surge_bench", ["objective=sphere", "budget=1.5"], "budget: must be null (generations decide) or an integer >= 1"),
    ("surge_bench", ["objective=flat_basin", "objective.width=1e-200"], "objective.width"),
    ("surge_bench", ["objective=mups_forward", "objective.cost.v_des=0.7"], "objective.cost.v_des: 0.7 m/s is outside"),
    ("surge_bench.landscape", ["objective=sphere", "objective.dim=2", "fd.step=0", "grid=3"], "fd.step: must be"),
])
def test_cli_config_error_is_one_line_exit_2(module, args, fragment, tmp_path):
    res = run_cli([*args, f"hydra.run.dir={tmp_path / 'out'}"], cwd=tmp_path, module=module, in_process=True)
    assert res.returncode == 2
    line = _one_line_no_traceback(res)
    assert line.startswith("surge-bench: config error:") and fragment in line


def test_multirun_records_each_bad_job_as_failed_and_ends_with_one_line(tmp_path):
    sweep = tmp_path / "sweep"
    res = run_cli(["-m", "hydra/launcher=basic", "objective=rosenbrock", "generations=2",
                   "optimizer.sigma0=0.2,-1", "optimizer=cmaes,surge", f"hydra.sweep.dir={sweep}",
                   "hydra.job_logging.root.level=WARNING"], cwd=tmp_path)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr + res.stdout
    summaries = {p.parent.name: json.loads(p.read_text()) for p in sweep.glob("*/summary.json")}
    assert len(summaries) == 4
    assert sorted(s["status"] for s in summaries.values()) == ["complete", "complete", "failed", "failed"]
    assert all("optimizer.sigma0" in s["error"] for s in summaries.values() if s["status"] == "failed")
    end = [line for line in res.stderr.splitlines() if line.startswith("surge-bench: sweep")]
    assert len(end) == 1 and "4 jobs: 2 complete" in end[0] and "2 failed" in end[0]


@pytest.mark.parametrize("args, fragment", [
    (["optimizer=nope"], "Could not find 'optimizer/nope' Available options in 'optimizer': cmaes"),
    (["objective.foo=1"], "Could not override 'objective.foo'. To append to your config use +objective.foo=1"),
])
def test_hydra_composition_errors_are_one_line_and_exit_2(tmp_path, args, fragment):
    res = run_cli(args, cwd=tmp_path)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("surge-bench: config error: ") and fragment in lines[0]
    assert "Traceback" not in res.stderr and not (tmp_path / "outputs").exists()


@pytest.mark.parametrize("module", ["surge_bench.landscape", "surge_bench.gradquality", "mups_tools.render",
                                    "mups_tools.bench", "mups_tools.survey", "mups_tools.train_policy",
                                    "mups_tools.policy_report"])
def test_every_tool_entry_turns_hydra_errors_into_one_line(tmp_path, module):
    res = run_cli(["objective=nope"], cwd=tmp_path, module=module, in_process=True)  # each entry's process: test_entries
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("surge-bench: config error: ") and "objective" in lines[0]
    assert "Traceback" not in res.stderr


# ---------------------------------------------------------------- issue 21 part B


def test_allowed_top_level_keys_are_the_packaged_config_s():
    from surge_bench.config_check import RECORD_KEYS, TOP_LEVEL_KEYS
    cfg = compose_cfg()
    assert set(TOP_LEVEL_KEYS) == {*cfg.keys(), "hydra"}
    assert set(RECORD_KEYS) == set(cfg.record.keys())
    for experiment in ("paper_table", "paper_slice", "synthetic_bias", "ablation_eta0", "ablation_schedule"):
        assert set(compose_cfg([f"+experiment={experiment}"]).keys()) <= set(TOP_LEVEL_KEYS)


def test_bad_cli_case_leaves_nothing_behind(tmp_path):
    with pytest.raises(ConfigError):
        _raise_for(ANALYSIS, ["TMP", "--out", "FILE/report"], tmp_path)
    with pytest.raises(ConfigError):
        _raise_for(QUERY, ["SELECT 1", "TMP", "--csv", "TMP/new/q.csv", "--max-rows", "-1"], tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["FILE"]


# ---------------------------------------------------------------- issue 31: the objective API, render, MLflow


def test_the_objective_flags_a_candidate_it_cannot_evaluate_without_failing_the_batch():
    import numpy as np

    from objectives.mups import design_check
    from surge_bench.run import instantiate_plugin

    objective = instantiate_plugin(compose_cfg(["objective=mups_leg", "objective.n_steps=5"]).objective, "objective")
    space, names = objective.space, list(objective.space.names)
    x0 = space.x0.copy()
    nan, out = x0.copy(), x0.copy()
    nan[0] = np.nan
    out[names.index("l_shank")] = space.upper[names.index("l_shank")] * 1.01  # just outside the box
    ev = objective.evaluate_detailed(np.stack([x0, nan, out]))
    alone = objective.evaluate_detailed(x0[None])
    assert ev.fitness[0] == alone.fitness[0] and ev.flagged[0] == alone.flagged[0]
    assert list(ev.flagged[1:]) == [True, True] and list(ev.fitness[1:]) == [objective.penalty] * 2
    assert ev.reasons[1] == "non-finite design (k_s = nan)"
    assert ev.reasons[2].startswith("outside the box: l_shank = 0.26664 not in [0.176, 0.264]")
    # a morphology MjSpec cannot compile (a zero shank, outside the box too) is named as such
    bad = objective.space.to_normalised(np.array([8000, 0.11, 0.13, 0.02, 0.0, 0.02, 0.252, 0.30]))
    assert design_check._morphology_problem(objective, bad).startswith("invalid morphology: ")
    assert "must be positive" in design_check._morphology_problem(objective, bad)
    with pytest.raises(ValueError, match=r"surrogate: design 0 has non-finite values \(k_s = nan\)"):
        objective.surrogate(nan)


def test_render_of_a_design_outside_the_box_is_one_line_exit_2(tmp_path):
    res = run_cli(["objective=mups_leg", "design=[8000,0.11,0.13,0.02,0.0,0.02,0.252,0.30]",
                   f"hydra.run.dir={tmp_path / 'r'}"], cwd=tmp_path, module="mups_tools.render", in_process=True)
    assert res.returncode == 2
    line = _one_line_no_traceback(res)
    assert line.startswith("surge-bench: config error: design: outside the box: l_shank = 0 not in [0.176, 0.264]")


def test_mlflow_on_a_read_only_store_is_refused_before_the_sweep_in_one_line(tmp_path):
    import time

    pytest.importorskip("mlflow")
    with _read_only_folder(tmp_path) as ro:
        started = time.monotonic()
        res = run_cli(["-m", "hydra/callbacks=mlflow", "objective=sphere", "generations=1", "seed=0,1",
                       f"hydra.sweep.dir={tmp_path / 's'}", f"hydra.callbacks.mlflow.tracking_uri=sqlite:///{ro}/mlflow.db"],
                      cwd=tmp_path, in_process=True)
        took = time.monotonic() - started
    assert res.returncode == 2
    line = _one_line_no_traceback(res)
    assert "hydra.callbacks.mlflow.tracking_uri: cannot write" in line and "Read-only file system" in line
    assert not (tmp_path / "s").exists() and took < 30
