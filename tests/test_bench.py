"""The evaluate benchmark (mups_tools.bench) and the fast evaluate path it measures.

No timing assertions here: speed targets are checked by `python -m mups_tools.bench`, never by
tests. What is tested: the bench writes every field; the compiled numpy programs of the simulator
give exactly the numbers of the formulas they are traced from (spring.spring_torque inside
sim.knee_command, policy.action); the compiled and the per-step loop give identical trajectories;
and a diverging candidate's MuJoCo warning goes to logging, not into a MUJOCO_LOG.TXT in the cwd.
"""
from __future__ import annotations

import json
import logging
import os

import mujoco
import numpy as np
import pytest
from conftest import compose_cfg, run_cli
from omegaconf import OmegaConf

from mups_tools import bench
from objectives.mups import constants as C
from objectives.mups import sim
from objectives.mups.formulas.actuation import pd_target
from objectives.mups.objective import MupsObjective
from objectives.mups.policy_api import ReferencePolicy
from objectives.mups.sim import clipped_action, knee_command
from objectives.mups.trajectory import Observation
from objectives.space import ConfigError

TINY = ["repeats=1", "designs=2", "large=3", "objective.n_steps=5", "threads=2", "generations=2", "env_envs=4",
        "env_steps=2"]
BROKEN = np.array([1.0, 1.0, 0.1, 1.0])  # l_r = 0.01 m: the spring's square root goes imaginary (diverges)


def _check_result(r: dict) -> None:
    assert r["machine"]["cpu_count"] >= 1 and len(r["machine"]["load_average_start"]) == 3
    assert {"numpy", "mujoco", "torch", "python"} <= set(r["machine"]["versions"])
    assert r["settings"] == {"repeats": 1, "threads": 2, "designs": 2, "large_designs": 3, "n_steps": 5,
                             "physics_per_control": C.DECIMATION, "seed": 1, "mj_step_calls": 2 * 5 * C.DECIMATION}
    assert r["floor_s"] > 0 and r["mj_step_us"] > 0
    for field in ("evaluate_s", "ratio_to_floor", "large_evaluate_s", "designs_per_s"):
        assert set(r[field]) == {"1", "2"} and all(v > 0 for v in r[field].values()), field
    assert set(r["met"]) == {"ratio_1", "ratio_multi"} and set(r["targets"]) >= {"ratio_1", "ratio_multi"}
    parts = r["breakdown_s"]
    assert set(parts) == {"step", "physics", "control", "cost", "bookkeeping", "evaluate"}
    assert all(parts[k] > 0 for k in ("step", "physics", "control", "cost", "evaluate"))
    pol = r["policies"]  # both policies side by side, each against its own target and floor
    assert set(pol) == {"reference", "learned"}
    assert (pol["reference"]["target"], pol["learned"]["target"]) == (1.25, 1.5)
    assert all(v["floor_s"] > 0 and v["ratio"] == v["evaluate_s"] / v["floor_s"] for v in pol.values())
    assert pol["reference"]["floor_s"] != pol["learned"]["floor_s"]  # each replays its own policy's controls
    o = r["optimizers"]  # SurGE vs CMA-ES per generation, same seed
    assert (o["baseline"], o["method"], o["generations"]) == ("cmaes", "surge", 2)
    assert o["baseline_generation_s"] > 0 and o["method_generation_s"] > 0 and o["method_grad_s"] > 0
    assert o["ratio"] == o["method_generation_s"] / o["baseline_generation_s"]
    # issue 20's keys, read by scripts: evaluate / C floor per policy and thread count, SurGE/CMA-ES, env steps/s
    c = r["evaluate_over_c_floor"]
    assert set(c) == {"reference", "learned"} and all(set(v) == {"1", "2"} for v in c.values())
    assert all(x > 0 for v in c.values() for x in v.values())
    assert r["surge_over_cmaes"] == o["ratio"] and r["env_steps_per_s"] > 0 and r["env"]["envs"] == 4


def test_bench_writes_all_fields(tmp_path, capsys):
    cfg = compose_cfg(TINY, config_name="bench")
    result = bench.bench(cfg, tmp_path, {"optimizer@baseline": "cmaes", "optimizer@method": "surge"})
    written = json.loads((tmp_path / "bench.json").read_text())
    _check_result(written)
    assert written["evaluate_s"] == result["evaluate_s"]
    printed = capsys.readouterr().out
    assert "| threads |" in printed and str(tmp_path / "bench.json") in printed
    assert "| reference |" in printed and "| learned |" in printed


def test_bench_times_the_problem_a_run_solves(tmp_path):
    """The bench composes conf/ like a run: objective=mups_slice times the 2-D slice from its x0."""
    cfg = compose_cfg([*TINY, "objective=mups_slice", "breakdown=false"], config_name="bench")
    run_cfg = compose_cfg(["objective=mups_slice"])
    r = bench.bench(cfg, tmp_path)
    assert r["objective"]["name"] == "mups_slice" and r["objective"]["params"] == ["k_s", "l_0"]
    assert r["objective"]["x0"] == pytest.approx(list(run_cfg.objective.x0_physical))
    assert {k: v for k, v in r["objective"]["config"].items() if k not in ("threads", "n_steps")} == {
        k: v for k, v in OmegaConf.to_container(run_cfg.objective).items() if k not in ("threads", "n_steps")}
    space = bench.objective_factory(cfg)(1).space
    X = bench.bench_designs(space, 8, 1)
    assert X.shape == (8, 2) and np.all((X >= space.lower) & (X <= space.upper))


def test_bench_cli_writes_under_outputs_bench_and_rejects_other_objectives(tmp_path):
    res = run_cli([*TINY, "breakdown=false"], cwd=tmp_path, module="mups_tools.bench", in_process=True)  # fresh process: test_entries
    assert res.returncode == 0, res.stderr
    assert os.listdir(tmp_path) == ["outputs"]  # nothing written into the cwd itself
    files = list((tmp_path / "outputs" / "bench").glob("*/bench.json"))
    assert len(files) == 1 and json.loads(files[0].read_text())["breakdown_s"] is None
    res = run_cli(["objective=sphere", "repeats=1"], cwd=tmp_path, module="mups_tools.bench", in_process=True)
    assert res.returncode == 2 and "config error: objective: the bench times MuJoCo rollouts" in res.stderr
    assert "Traceback" not in res.stderr


def test_compared_policies_select_the_group_and_refuse_unknown_names():
    assert list(bench.policy_configs(["learned", "reference"])) == ["learned", "reference"]
    assert {"reference", "learned", "learned_leg"} <= set(bench.policy_configs())
    with pytest.raises(ConfigError, match=r"^compared_policies: unknown \['nope'\]; allowed: \[") as err:
        bench.policy_configs(["reference", "nope"])
    assert "\n" not in str(err.value)


def test_floor_replays_the_rollout_controls():
    """The floor is one mj_step loop on the objective's model with the rollout's PD targets and
    spring commands: replayed untimed here, it reproduces the rollout's trajectory."""
    obj = MupsObjective(threads=1, n_steps=5)
    X = np.ones((1, 4))
    tr = obj.rollout(X)
    assert bench.floor_time(obj, X) > 0
    np.testing.assert_array_equal(np.asarray(pd_target(tr.action)), C.Q0 + C.ACTION_SCALE * tr.action)


# --- the fast evaluate path -------------------------------------------------------------------

@pytest.fixture(scope="module")
def objective():
    return MupsObjective(threads=1)


def _random_state(ws, rng, P):
    ws.qpos[:] = np.column_stack([rng.uniform(-0.5, 0.5, P), rng.uniform(0.2, 0.7, P), rng.uniform(-0.5, 0.5, P),
                                  rng.uniform(-0.6, 1.57, P), rng.uniform(-2.6, -1.3, P)])
    ws.qvel[:] = rng.normal(0.0, 3.0, (P, 5))
    ws.extras[:] = np.column_stack([rng.integers(0, 2, P), rng.normal(0, 0.1, P), rng.normal(0, 0.05, (P, 2))])


def test_compiled_programs_equal_the_formulas_bit_for_bit(objective):
    """The traced programs replay spring_torque + motor clip and the policy exactly, NaN included."""
    rng = np.random.default_rng(3)
    P = 64
    ws = objective.simulator._space(P)
    kp, kd = objective.sim_settings.kp_kd
    assert isinstance(ws.physics, sim.Program), "the knee command is no longer compiled (see objectives/mups/numpy_program.py)"
    for _ in range(3):
        design = objective.full_design(rng.uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, (P, 4)))
        design[0] = objective.full_design(BROKEN[None])[0]  # NaN spring torque
        ws.reset(design)
        _random_state(ws, rng, P)
        ws.ctrl_knee[:] = rng.uniform(-2.6, -1.3, P)
        with np.errstate(invalid="ignore"):
            ws.physics()
            expected = knee_command(ws.qpos[:, 4].copy(), ws.qvel[:, 4].copy(), ws.ctrl_knee.copy(), design.copy(),
                                    kp, kd, objective.sim_settings.spring)
        assert np.isnan(expected[0]) and np.isfinite(expected[1:]).all()
        assert ws.ctrl_spring.tobytes() == np.ascontiguousarray(expected).tobytes()

        with np.errstate(invalid="ignore"):
            program = ws.controller_program(objective.policy)
            assert program is not None, "policy.action is no longer compiled: it does something the tracer " \
                                        "does not replay (see 'Compiled numpy programs' in sim.py)"
            program()
            obs = Observation(*(np.array(getattr(ws.obs, f)) for f in Observation.__dataclass_fields__))
            expected = clipped_action(lambda o, d: objective.policy.act(o, d, None), obs, design.copy())
        assert ws.action.tobytes() == np.ascontiguousarray(expected).tobytes()


def test_compiled_and_per_step_loops_give_identical_trajectories(objective):
    """The same controller, once compiled and once made untraceable (called per step as before)."""
    class Untraceable(ReferencePolicy):
        def act(self, obs, design, k=None):
            np.asarray(obs.q)  # a traced array refuses conversion: the simulator falls back to per-step calls
            return super().act(obs, design, k)

    untraceable = Untraceable(objective.policy.params)
    python_loop = MupsObjective(threads=1, sim={"compiled": False}).simulator  # (the C loop: tests/test_compiled.py)

    design = objective.full_design(np.stack([np.ones(4), [1.5, 0.9, 1.2, 1.5], BROKEN, [2.0, 0.75, 1.3, 1.0]]))
    assert python_loop._space(4).controller_program(untraceable) is None
    fast = python_loop.rollout(design, objective.policy, 40)
    slow = python_loop.rollout(design, untraceable, 40)
    assert fast.diverged.tolist() == [False, False, True, False] and fast.reason == slow.reason
    for field in ("base", "base_vel", "q", "qd", "contact", "angmom", "com", "action", "tau_motor_sim",
                  "tau_spring_sim", "fell", "diverged", "fail_step"):
        assert getattr(fast, field).tobytes() == getattr(slow, field).tobytes(), field


@pytest.mark.parametrize("threads", [1, 2])
def test_diverging_rollout_writes_nothing_into_the_cwd(tmp_path, monkeypatch, caplog, threads):
    monkeypatch.chdir(tmp_path)
    obj = MupsObjective(threads=threads, n_steps=10)
    with caplog.at_level(logging.WARNING, logger="objectives.mups.sim"):
        # both threads diverge one; the rollout itself (BROKEN is outside the box, which evaluate flags first)
        ev = obj.evaluation_from(obj.rollout(np.stack([BROKEN, np.ones(4), np.ones(4), BROKEN])))
    assert ev.flagged.tolist() == [True, False, False, True] and "MuJoCo warning" in ev.reasons[0]
    assert os.listdir(tmp_path) == []
    assert not mujoco.MjLogConfig.get().logto_file
    if mujoco.get_mju_user_warning() is sim._log_mujoco_warning:  # not replaced by another component
        assert any(r.getMessage().startswith("MuJoCo: Nan, Inf or huge value") for r in caplog.records)


def test_ratio_timings_take_turns():
    """The floor and the evaluates of a ratio are timed in turns, round by round, each keeping its minimum."""
    calls = []
    fns = {k: (lambda k=k: calls.append(k)) for k in ("floor", 1, 2)}
    best = bench._round_robin_min(fns, 3)
    assert calls == ["floor", 1, 2] * 3
    assert set(best) == {"floor", 1, 2} and all(0 <= v < 1 for v in best.values())


def test_compiled_matmul_and_concatenate_with_parts_fixed_per_rollout():
    """numpy_program replays x @ W and np.concatenate/np.stack; the design-only parts are written once
    in prepare() and stay right over many run() calls on changing inputs, and a new design re-prepares."""
    from objectives.mups.numpy_program import compile_formula

    rng = np.random.default_rng(0)
    W, b = rng.normal(size=(7, 3)), rng.normal(size=3)
    state, design, out = rng.normal(size=(5, 4)), rng.normal(size=(5, 2)), np.empty((5, 3))

    def formula(x, d):
        zero = d[:, 0] * 0.0
        fixed = np.stack([zero + 2.0, d[:, 1] * 3.0], axis=-1)  # design only: prepare()
        h = np.concatenate([np.maximum(x, -1.0), fixed, zero[:, None]], axis=1) @ W + b
        return np.maximum(h, np.expm1(np.minimum(h, 0.0)))

    prog = compile_formula(formula, [(state, 2), (design, 1)], out)
    assert prog is not None and prog.n_calls[0] >= 3
    for trial in range(3):
        if trial:
            design[:] = rng.normal(size=(5, 2))
        prog.prepare()
        for _ in range(4):
            state[:] = rng.normal(size=(5, 4))
            prog.run()
            assert out.tobytes() == formula(state, design).tobytes()
