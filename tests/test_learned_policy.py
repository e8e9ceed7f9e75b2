"""The learned-policy pipeline (facts §9): frame, privileged vector, rewards on hand-made states, the
training environment, a 2-iteration training run, the checkpoint, and the policy inside the
objective (state alignment, AD vs FD through the policy)."""
from __future__ import annotations

import math
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import torch

from objectives.mups import constants as C
from objectives.mups.formulas.frame import (
    FRAME_SIZE,
    History,
    frame,
    phase,
    privileged,
    stance_wanted,
)
from objectives.mups.learned import checkpoint as ckpt
from objectives.mups.learned import rewards as R
from objectives.mups.learned.env import HopperEnv
from objectives.mups.learned.networks import PrivilegedActor
from objectives.mups.learned.policy import LearnedPolicy
from objectives.mups.trajectory import Observation
from objectives.space import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def _obs(pitch=0.0, vx=0.0, vz=0.0, rate=0.0, z=0.5, q=(0.9, -1.8), qd=(0.0, 0.0)):
    a = lambda *v: np.array([v], dtype=float)
    return Observation(a(0.0, z, pitch), a(vx, vz, rate), a(*q), a(*qd), np.array([0.0]), np.array([0.0]),
                       a(0.0, 0.0))


def test_frame_layout_and_scales():
    f = frame(_obs(pitch=0.3, vx=1.0, vz=-0.5, rate=2.0, z=0.42, q=(1.0, -1.5), qd=(4.0, -8.0)),
              np.array([[0.5, -1.0]]), 7)[0]
    assert f.shape == (FRAME_SIZE,)
    s, c = math.sin(0.3), math.cos(0.3)
    assert f[0] == 0.42
    np.testing.assert_allclose(f[1:4], [2 * (1.0 * c + 0.5 * s), 0.0, 2 * (1.0 * s - 0.5 * c)])  # 2·v_base
    np.testing.assert_allclose(f[4:7], [0.0, 0.25 * 2.0, 0.0])
    np.testing.assert_allclose(f[7:10], [s, 0.0, -c])  # projected gravity (facts §1.5)
    np.testing.assert_allclose(f[10:13], 0.0)
    np.testing.assert_allclose(f[13:15], [0.1, 0.3])
    np.testing.assert_allclose(f[15:17], [0.2, -0.4])
    np.testing.assert_allclose(f[17:19], [0.5, -1.0])
    ph = ((7 * 0.02) % 0.4) / 0.4
    np.testing.assert_allclose(f[19:21], [math.sin(2 * math.pi * ph), math.cos(2 * math.pi * ph)])
    assert abs(phase(1) - 0.05) < 1e-12  # the first co-design observation (facts §10.10)


def test_frame_is_the_same_formula_in_torch():
    o = _obs(pitch=0.2, vx=0.3, vz=1.1, rate=-1.0, z=0.47, q=(0.8, -1.7), qd=(2.0, 3.0))
    last = np.array([[0.1, 0.2]])
    t = Observation(*(torch.as_tensor(np.asarray(getattr(o, f))) for f in Observation.__dataclass_fields__))
    np.testing.assert_allclose(frame(t, torch.as_tensor(last), 3).numpy(), frame(o, last, 3), rtol=0, atol=1e-15)


def test_frame_with_a_given_zero_and_clock_is_the_same_frame():
    """The compiled policy's frame (constants as a design-derived zero + c, the clock from a buffer)
    equals the plain frame of the step counter bit for bit."""
    from objectives.mups.formulas.frame import clock

    o = _obs(pitch=-0.1, vx=-0.4, vz=0.2, rate=0.5, z=0.33, q=(1.1, -1.4), qd=(-1.0, 6.0))
    last = np.array([[-0.3, 0.4]])
    s, c = clock(8)
    given = frame(o, last, None, clock_values=(np.array([s]), np.array([c])), zero=np.array([7.0]) * 0.0)
    assert given.tobytes() == frame(o, last, 8).tobytes()


def test_numpy_elu_is_torch_elu():
    """The actor's numpy ELU (three passes) equals max(x, 0) + expm1(min(x, 0)) bit for bit and
    torch's ELU to rounding, over many scales, subnormals, ±0, ±inf and NaN."""
    from objectives.mups.formulas.actor import elu as _elu

    rng = np.random.default_rng(0)
    x = np.concatenate([rng.normal(size=20000) * s for s in (1e-12, 1e-6, 1e-2, 1.0, 30.0)]
                       + [-np.logspace(-320, 2, 20000), [0.0, -0.0, -5e-324, np.inf, -np.inf, np.nan]])
    y = _elu(x)
    ref = np.maximum(x, 0.0) + np.expm1(np.minimum(x, 0.0))
    assert y.tobytes() == ref.tobytes()
    np.testing.assert_allclose(y, torch.nn.functional.elu(torch.as_tensor(x)).numpy(), rtol=1e-15, atol=0)


def test_privileged_vector_ends_with_the_design():
    p = privileged(np.array([[1.5, 0.9, 1.1, 1.2]]))[0]
    assert p.shape == (13,)
    np.testing.assert_array_equal(p[:4], 0.0)
    assert p[4] == 1.0
    np.testing.assert_array_equal(p[5:9], 0.0)
    np.testing.assert_array_equal(p[9:], [1.5, 0.9, 1.1, 1.2])


def test_stance_window_is_0392_of_the_period():
    fine = np.arange(0, 20000) / 1000.0  # 1000 samples per control step over one period
    frac = stance_wanted(fine).mean()
    assert abs(frac - (math.pi - 2 * math.asin(1 / 3)) / (2 * math.pi)) < 1e-3
    assert stance_wanted(np.arange(20)).sum() == 7  # sampled at the 50 Hz control ticks: 7 of 20


def test_history_refills_then_shifts():
    h = History(1)
    f1, f2 = np.full((1, FRAME_SIZE), 1.0), np.full((1, FRAME_SIZE), 2.0)
    assert (h.block() == 0).all()  # the first observation after a reset has an all-zero history
    h.push(f1, np.array([1]))
    assert (h.buf == 1.0).all()  # counter ≤ 1: ten copies of the current frame
    h.push(f2, np.array([2]))
    assert (h.buf[0, :-1] == 1.0).all() and (h.buf[0, -1] == 2.0).all()


def _state(**kw):
    base = dict(z=np.array([0.5]), v_base=np.zeros((1, 3)), w_base=np.zeros((1, 3)), gravity=np.array([[0.0, 0.0, -1.0]]),
                commands=np.zeros((1, 3)), q=C.Q0[None].copy(), qd=np.zeros((1, 2)), last_qd=np.zeros((1, 2)),
                action=np.zeros((1, 2)), last_action=np.zeros((1, 2)), torque=np.zeros((1, 2)),
                last_torque=np.zeros((1, 2)), foot_contact=np.array([False]), foot_force=np.array([0.0]),
                body_forces=np.zeros((1, 5)), step=np.array([0]))
    base.update(kw)
    return R.RewardState(**base)


def test_each_reward_term_on_hand_made_states():
    assert R.tracking_target_height(_state(z=np.array([0.5])))[0] == 1.0
    assert abs(R.tracking_target_height(_state(z=np.array([0.0])))[0] - math.exp(-1.0)) < 1e-12
    assert abs(R.tracking_lin_vel(_state(v_base=np.array([[0.5, 0.0, 0.0]])))[0] - math.exp(-1.0)) < 1e-12
    assert R.tracking_ang_vel(_state())[0] == 1.0
    assert abs(R.orientation(_state(gravity=np.array([[0.6, 0.0, -0.8]])))[0] - 0.36) < 1e-12
    assert R.action_rate(_state(action=np.array([[1.0, 2.0]])))[0] == 5.0
    assert R.delta_torques(_state(torque=np.array([[3.0, 4.0]])))[0] == 25.0
    assert R.torques(_state(torque=np.array([[3.0, 4.0]])))[0] == 25.0
    assert abs(R.dof_acc(_state(qd=np.array([[0.02, 0.0]])))[0] - 1.0) < 1e-12
    assert abs(R.dof_error(_state(q=(C.Q0 + [0.1, 0.2])[None]))[0] - 0.05) < 1e-12
    assert R.collision(_state(body_forces=np.array([[0.0, 0.2, 5.0, 0.05, 0.0]])))[0] == 2.0
    assert R.lin_vel_z_up(_state(z=np.array([0.4]), v_base=np.array([[0, 0, 2.0]])))[0] == 4.0
    assert R.lin_vel_z_up(_state(z=np.array([0.6]), v_base=np.array([[0, 0, 2.0]])))[0] == 0.0
    # phase 0 (sin 0 = 0 > −1/3): flight wanted; in contact → −1, in the air → +1
    assert R.phase_contact_match(_state(foot_contact=np.array([True])))[0] == -1.0
    assert R.phase_contact_match(_state(foot_contact=np.array([False])))[0] == 1.0
    stance_step = np.array([int(0.75 * 20)])  # φ = 0.75: sin = −1, stance wanted
    assert R.phase_contact_match(_state(foot_contact=np.array([True]), step=stance_step))[0] == 1.0
    assert R.ang_vel_xy(_state(w_base=np.array([[0.0, 3.0, 0.0]])))[0] == 9.0
    assert R.feet_contact_forces(_state(foot_force=np.array([130.0])))[0] == 30.0
    total, terms = R.total_reward(_state(foot_contact=np.array([True])))
    assert set(terms) == {fn.__name__ for fn in R.SCALES} and total[0] >= 0.0


def test_environment_steps_resets_partially_and_rewards_are_finite():
    env = HopperEnv(8, episode_length=20, seed=3)
    obs = env.get_observations()
    assert obs["frame"].shape == (8, 21) and obs["privileged"].shape == (8, 13) and obs["history"].shape == (8, 231)
    counters0 = env.counter.copy()
    crash = np.zeros((8, 2))
    crash[:4] = [6.0, -6.0]  # the first four collapse, the others stand
    seen_reset = False
    for _ in range(25):
        obs, rew, done, extras = env.step(torch.as_tensor(crash))
        assert torch.isfinite(rew).all() and (rew >= 0).all()
        assert torch.isfinite(obs["frame"]).all()
        seen_reset |= bool(done[:4].any())
    assert seen_reset
    assert not np.array_equal(env.counter, counters0)
    np.testing.assert_array_equal(obs["privileged"][:, 9:].numpy(), env.x.astype(np.float32))


def test_environment_observations_take_one_torch_thread_and_give_the_callers_count_back():
    """The env's observation tensors are built on one torch thread (torch_threads.py: a pool left
    spinning after the 256 × 231 history slowed the next batch step, 52 k -> 86 k steps/s), with the
    same numbers, and the caller's thread count is untouched."""
    before = torch.get_num_threads()
    out = {}
    try:
        for threads in (1, 2):
            torch.set_num_threads(threads)
            env = HopperEnv(4, episode_length=20, seed=5)
            obs = [env.step(np.full((4, 2), 0.3))[0] for _ in range(3)][-1]
            assert torch.get_num_threads() == threads
            out[threads] = {k: obs[k].numpy().copy() for k in ("frame", "privileged", "history")}
    finally:
        torch.set_num_threads(before)
    for k in out[1]:
        np.testing.assert_array_equal(out[1][k], out[2][k])


def test_two_iteration_training_run_writes_a_checkpoint_that_loads_and_acts(tmp_path):
    from hydra import compose, initialize_config_module

    from mups_tools.train_policy import train

    with initialize_config_module("surge_bench.conf", version_base="1.3"):
        cfg = compose("train_policy", overrides=["envs=8", "episode_length=30", "dagger.iterations=1",
                                                 "dagger.steps=10", "ppo.iterations=2", "ppo.steps_per_env=8",
                                                 "ppo.critic_warmup=1", "checkpoint_every=1", "eval_designs=2",
                                                 "ppo.bc.coef=0.5", "ppo.bc.updates=2"])
    path = train(cfg, tmp_path)
    assert path.is_file() and (tmp_path / "progress.csv").is_file() and (tmp_path / "checkpoints" / "model_1.pt").is_file()
    import pandas as pd

    progress = pd.read_csv(tmp_path / "progress.csv")
    assert list(progress.phase) == ["dagger", "ppo", "ppo"]  # one DAgger and two PPO iterations
    ppo = progress[progress.phase == "ppo"]
    assert ppo.bc_weight.tolist() == [0.5, 0.5]
    assert np.isnan(ppo.teacher_mse.iloc[0]) and np.isfinite(ppo.teacher_mse.iloc[1])  # no pull while the critic warms up
    assert ppo.value_loss.notna().all() and progress.bc_loss.iloc[:1].notna().all()  # both phases' columns kept
    from objectives.mups.objective import MupsObjective

    obj = MupsObjective(policy=partial(LearnedPolicy.from_task, checkpoint=str(path)), threads=1, n_steps=10)
    assert np.isfinite(obj.evaluate(np.ones((2, 4)))).all()
    final = ckpt.load_actor(tmp_path / "checkpoints" / "policy_1.pt")[0]  # each checkpoint's co-design file
    assert all(torch.equal(a, b) for a, b in zip(final.state_dict().values(), ckpt.load_actor(path)[0].state_dict().values()))


def test_the_pull_towards_the_teacher_decays_linearly():
    from omegaconf import OmegaConf

    from mups_tools.train_policy import bc_coefficient

    bc = OmegaConf.create({"coef": 1.0, "final_coef": 0.2, "decay_iterations": 4})
    assert [bc_coefficient(bc, it) for it in range(6)] == pytest.approx([1.0, 0.8, 0.6, 0.4, 0.2, 0.2])
    assert bc_coefficient(OmegaConf.create({"coef": 0.0, "final_coef": 0.0, "decay_iterations": 0}), 3) == 0.0
    assert bc_coefficient(OmegaConf.create({"coef": 0.3, "final_coef": 0.0, "decay_iterations": 0}), 99) == 0.3


def test_missing_and_wrong_checkpoints_are_config_errors(tmp_path):
    from objectives.mups.objective import MupsObjective

    with pytest.raises(ConfigError, match="no such file"):
        MupsObjective(policy=partial(LearnedPolicy.from_task, checkpoint=str(tmp_path / "none.pt")))
    bad = tmp_path / "bad.pt"
    bad.write_text("not a checkpoint")
    with pytest.raises(ConfigError, match="not a policy checkpoint"):
        MupsObjective(policy=partial(LearnedPolicy.from_task, checkpoint=str(bad)))
    torch.save({"format": ckpt.FORMAT, "actor": {"w": torch.zeros(2)}}, tmp_path / "shape.pt")
    with pytest.raises(ConfigError, match="does not fit"):
        MupsObjective(policy=partial(LearnedPolicy.from_task, checkpoint=str(tmp_path / "shape.pt")))
    with pytest.raises(ConfigError, match="objective/policy=ppo"):  # the old flat key's spelling
        MupsObjective(policy="ppo")


@pytest.fixture(scope="module")
def random_checkpoint(tmp_path_factory):
    torch.manual_seed(0)
    actor = PrivilegedActor(34, 2)
    with torch.no_grad():
        actor.output_layer.weight.normal_(0.0, 0.3)  # a non-trivial, design-dependent policy
    path = tmp_path_factory.mktemp("ckpt") / "policy.pt"
    ckpt.save(path, actor, {"note": "random weights for tests"})
    return path


def test_state_alignment_and_ad_vs_fd_through_the_learned_policy(random_checkpoint):
    from objectives.mups.objective import MupsObjective
    from objectives.mups.surrogate import surrogate_pass

    obj = MupsObjective(policy=partial(LearnedPolicy.from_task, checkpoint=str(random_checkpoint)), threads=1, n_steps=30)
    X = np.array([[1.5, 0.9, 1.1, 1.2], [0.8, 1.0, 1.2, 1.6]])
    res, ev = obj.surrogate_batch_detailed(X)
    np.testing.assert_allclose(res.values, ev.fitness, rtol=1e-12)
    assert res.diagnostics["action_recompute_max_err"] < 1e-9
    assert np.abs(res.grad_paths["policy"]).max() > 0  # ∂a/∂d flows through the privileged encoder
    tr = obj.rollout(X)
    F = lambda Y: surrogate_pass(obj.model, tr, Y, anchor=X, backward=False).detach().numpy()
    g = surrogate_pass(obj.model, tr, X).grads
    h = 1e-6
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        fd = (F(X + e) - F(X - e)) / (2 * h)
        np.testing.assert_allclose(g[:, j], fd, rtol=1e-5, atol=1e-7)


def test_shipped_checkpoint_loads_weights_only_and_hops():
    blob = torch.load(ckpt.SHIPPED, map_location="cpu", weights_only=True)  # plain tensors and metadata
    assert blob["format"] == ckpt.FORMAT and blob["meta"]["commit"] and "config" in blob["meta"]
    assert ckpt.SHIPPED.stat().st_size < 5 * 2 ** 20
    from objectives.mups.diagnostics.gait_metrics import hop_metrics
    from objectives.mups.objective import MupsObjective

    obj = MupsObjective(policy=LearnedPolicy.from_task, threads=1)
    X = np.random.default_rng(7).uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, (6, 4))
    m = hop_metrics(obj.rollout(X))
    assert not m["failed"].any() and (m["touchdowns"] >= 4).all()
    assert np.all((m["apex"] > 0.35) & (m["apex"] < 0.65))


def test_study_tables_report_every_checkpoint_of_a_training_run(tmp_path, capsys):
    """surge-bench-study, in process: ``checkpoints`` (one policy report per checkpoint, warm start = −1,
    a CSV and a table), ``policies`` (full reports of named policies side by side, with the bars met)
    and ``frontier`` (the checkpoints on two bars, counted and drawn); bad arguments: one line, exit 2."""
    import json

    import pandas as pd
    from hydra import compose, initialize_config_module

    from mups_tools.study.__main__ import main as study
    from mups_tools.train_policy import train

    with initialize_config_module("surge_bench.conf", version_base="1.3"):
        cfg = compose("train_policy", overrides=["envs=8", "episode_length=30", "dagger.iterations=1",
                                                 "dagger.steps=10", "ppo.iterations=1", "ppo.steps_per_env=8",
                                                 "ppo.critic_warmup=0", "checkpoint_every=1", "eval_designs=2"])
    train(cfg, tmp_path)
    tiny = ["random_designs=4", "slice_grid=2", "lhs_designs=6", "leakage_states=2", "roughness_grid=3",
            "gradquality_grid=0", "objective.n_steps=20"]

    def err(args) -> str:
        capsys.readouterr()
        assert study(args) == 2
        text = capsys.readouterr().err.strip()
        assert len(text.splitlines()) == 1 and "Traceback" not in text
        return text

    assert study(["checkpoints", str(tmp_path), *tiny]) == 0
    table = pd.read_csv(tmp_path / "checkpoint_table.csv")
    assert table.iteration.tolist() == [-1, 0]
    assert table.survival_4d.between(0, 1).all() and table.roughness.between(0, 1).all()
    assert {"flight_s", "liftoff_m", "flights_over_tick_limit"} <= set(table.columns)
    assert (tmp_path / "checkpoint_reports" / "0" / "report.json").is_file()
    assert (tmp_path / "checkpoint_table.md").read_text().startswith("| iteration |")
    empty = tmp_path / "empty"
    empty.mkdir()
    assert "no checkpoints" in err(["checkpoints", str(empty)])

    # the same reports side by side with the bars, the spread over learned policies
    specs = [f"warm={tmp_path / 'policy_warm_start.pt'}", f"ppo 0={tmp_path / 'checkpoints' / 'policy_0.pt'}",
             "ref=reference"]
    assert study(["policies", *specs, "--reports", str(tmp_path / "side"), *tiny]) == 0
    side = pd.read_csv(tmp_path / "side" / "policy_table.csv")
    assert side.policy.tolist() == ["warm", "ppo 0", "ref"]
    assert side.bars_met.str.fullmatch(r"\d+/10").all()
    warm = json.loads((tmp_path / "checkpoint_reports" / "-1" / "report.json").read_text())
    # the same report settings, the same numbers
    assert side.roughness[0] == pytest.approx(warm["roughness"]["fraction"])
    assert side.survival_4d[0] == pytest.approx(warm["survival"]["random_4d"])
    text = (tmp_path / "side" / "policy_table.md").read_text()
    assert "Over the learned policies" in text and "| std |" in text
    # the run's checkpoints on two bars, counted and drawn
    capsys.readouterr()
    assert study(["frontier", f"tiny={tmp_path}", "--figure", str(tmp_path / "f" / "fr.png")]) == 0
    assert capsys.readouterr().out.startswith("checkpoints 2 apex_m ")
    points = pd.read_csv(tmp_path / "f" / "fr.csv")
    assert points.iteration.tolist() == [-1, 0] and points.survival_4d[0] == pytest.approx(warm["survival"]["random_4d"])
    assert (tmp_path / "f" / "fr.png").stat().st_size > 10_000 and (tmp_path / "f" / "fr.pdf").is_file()
    for args, field in [([f"tiny={tmp_path}", "--x", "height"], "--x: unknown bar"), ([f"tiny={empty}"], "runs:")]:
        assert err(["frontier", *args]).startswith(f"surge-bench-study frontier: {field}")
    for spec in ["nolabel", "x=" + str(tmp_path / "missing.pt")]:
        assert err(["policies", spec, "--reports", str(tmp_path / "bad")]).startswith("surge-bench-study policies: policies:")
    assert "nokey" in err(["policies", "ref=reference", "--reports", str(tmp_path / "bad"), "nokey=1"])
    assert err(["nope"]).startswith("surge-bench-study: unknown subcommand 'nope'; allowed: checkpoints")


def test_reward_scale_overrides_replace_one_term_and_name_bad_ones():
    s = R.RewardState(z=np.array([0.4]), v_base=np.zeros((1, 3)), w_base=np.zeros((1, 3)),
                      gravity=np.array([[0.0, 0.0, -1.0]]), commands=np.zeros((1, 3)), q=np.array([C.Q0]),
                      qd=np.zeros((1, 2)), last_qd=np.zeros((1, 2)), action=np.zeros((1, 2)),
                      last_action=np.zeros((1, 2)), torque=np.zeros((1, 2)), last_torque=np.zeros((1, 2)),
                      foot_contact=np.array([True]), foot_force=np.array([150.0]), body_forces=np.zeros((1, 3)),
                      step=np.array([14]))
    facts = R.reward_terms(s)
    assert facts["feet_contact_forces"][0] == pytest.approx(-10.0 * 50.0 * R.DT)
    ablated = R.reward_terms(s, scales=R.scales_with({"feet_contact_forces": -1.0}))
    assert ablated["feet_contact_forces"][0] == pytest.approx(-1.0 * 50.0 * R.DT)
    assert all(ablated[k] == facts[k] for k in facts if k != "feet_contact_forces")
    assert R.scales_with() == R.SCALES
    with pytest.raises(ConfigError, match=r"reward\.scales: unknown term"):
        R.scales_with({"feet_force": -1.0})
    with pytest.raises(ConfigError, match=r"reward\.scales\.torques"):
        R.scales_with({"torques": float("nan")})


def test_learned_policy_compiles_and_gives_the_per_step_trajectories():
    """The Python loop (objective.sim.compiled=false) compiles the learned policy's step
    (acceleration.compiled_step: frame, latent and actor traced) and the rollout is the per-step act's bit
    for bit, a diverging design (NaN spring) included. A subclass does not inherit its base's registered
    fast forms (acceleration's lookup is by the exact type), so it runs the per-step act. (The C loop:
    tests/test_compiled.py.)"""
    from objectives.mups.learned.policy import LearnedPolicy
    from objectives.mups.objective import MupsObjective

    class PerStep(LearnedPolicy):
        """The learned policy, unregistered: no compiled step, no kernel, no adjoint."""

    obj = MupsObjective(policy=LearnedPolicy.from_task, threads=1, sim={"compiled": False})
    per_step = PerStep(obj.policy.actor, obj.policy.source, obj.policy.meta)
    broken = [1.0, 1.0, 0.1, 1.0]  # l_r = 0.01 m: the spring's square root goes imaginary
    design = obj.full_design(np.array([np.ones(4), [1.5, 0.9, 1.2, 1.5], broken, [2.0, 0.75, 1.3, 1.0]]))
    ws = obj.simulator.stepper(4)
    fast = obj.simulator.rollout(design, obj.policy, 60)
    assert ws.advance is not None, "the learned policy is no longer compiled (see objectives/mups/numpy_program.py)"
    fast2 = obj.simulator.rollout(design, obj.policy, 60)  # the cached program, state buffers reset
    slow = obj.simulator.rollout(design, per_step, 60)
    assert ws.advance is None
    assert fast.diverged.tolist() == [False, False, True, False]
    for field in ("base", "base_vel", "q", "qd", "contact", "angmom", "com", "action", "tau_motor_sim",
                  "tau_spring_sim", "fell", "diverged", "fail_step"):
        assert getattr(fast, field).tobytes() == getattr(slow, field).tobytes() == getattr(fast2, field).tobytes(), field
