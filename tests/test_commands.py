"""Velocity commands (objectives/mups/learned/commands.py, facts §9.5) and how the training env uses
them: drawn per env with the paper's statistics, observed in frame entries 10–12 (facts §9.1),
rewarded by tracking_lin_vel (facts §9.7), and the teacher hopping at each env's commanded speed;
mode zero draws nothing (the shipped policy's environment)."""
from __future__ import annotations

import numpy as np
import pytest

from objectives.mups.formulas.frame import COMMAND_SCALE
from objectives.mups.learned.commands import CommandSettings
from objectives.mups.learned.env import HopperEnv
from objectives.mups.learned.rewards import DT, TRACKING_SIGMA
from objectives.mups.policy import PolicyParams
from objectives.mups.policy_api import ReferencePolicy
from objectives.space import ConfigError

PAPER = CommandSettings(mode="paper")


def test_paper_commands_have_the_deadband_the_zero_share_and_the_range():
    c = PAPER.sample(np.random.default_rng(0), 200_000)
    vx = c[:, 0]
    assert np.all(c[:, 1:] == 0.0)  # v_y = ω_yaw = 0
    assert vx.min() >= -0.5 and vx.max() <= 0.5
    assert not np.any((vx != 0.0) & (np.abs(vx) < 0.2))  # the deadband
    # zero share: 20 % zeroed outright, plus the deadband's 0.4 of U[-0.5, 0.5] of the rest
    assert (vx == 0.0).mean() == pytest.approx(0.2 + 0.8 * 0.4, abs=0.005)
    moving = vx[vx != 0.0]
    assert (moving > 0).mean() == pytest.approx(0.5, abs=0.01)  # symmetric
    assert np.abs(moving).mean() == pytest.approx(0.35, abs=0.005)  # uniform on 0.2 <= |v| <= 0.5


def test_zero_mode_draws_no_random_number():
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    assert np.all(CommandSettings().sample(rng, 50) == 0.0)
    assert rng.bit_generator.state == before


def test_trained_speeds_and_the_one_line_error():
    assert PAPER.covers(0.0) and PAPER.covers(0.3) and PAPER.covers(-0.5)
    assert not PAPER.covers(0.1) and not PAPER.covers(0.6)
    assert CommandSettings().covers(0.0) and not CommandSettings().covers(0.3)
    assert CommandSettings.from_meta({}) == CommandSettings()  # a checkpoint without commands: zero
    assert CommandSettings.from_meta({"config": {"commands": {"mode": "paper"}}}) == PAPER
    with pytest.raises(ConfigError) as info:
        PAPER.check_speed(0.7, "p.pt")
    msg = str(info.value)
    assert msg.startswith("objective.cost.v_des: 0.7 m/s") and "[-0.5, -0.2] ∪ [0.2, 0.5] m/s" in msg and "\n" not in msg
    with pytest.raises(ConfigError, match=r"commands.mode: expected one of \['zero', 'paper'\]"):
        CommandSettings(mode="walk")
    with pytest.raises(ConfigError, match="commands.zero_probability"):
        CommandSettings(zero_probability=1.5)


def _env(commands, B=24, seed=1):
    return HopperEnv(B, episode_length=40, seed=seed, commands=commands,
                     expert=ReferencePolicy(PolicyParams(stance_spring_compensation=0.6)))


def test_env_observes_and_rewards_each_envs_command():
    env = _env(PAPER)
    assert np.all(env.commands[:, 1:] == 0.0) and np.any(env.commands[:, 0] != 0.0)
    for _ in range(45):  # past the 40-step episodes: every env has been reset (and redrawn) at least once
        obs, _, _, extras = env.step(env.expert_action())
        frame = obs["frame"].numpy()
        np.testing.assert_allclose(frame[:, 10:13], env.commands * COMMAND_SCALE, rtol=1e-6)  # float32 obs
        np.testing.assert_array_equal(obs["history"].numpy()[:, -21:], frame)
    # tracking_lin_vel reads the commands: recompute this step's term from the state
    c = env.commands.copy()
    a = env.expert_action()
    _, _, done, extras = env.step(a)
    pitch, vx, vz = env.ws.qpos[:, 2], env.ws.qvel[:, 0], env.ws.qvel[:, 1]
    bvx = vx * np.cos(pitch) - vz * np.sin(pitch)
    expected = DT * np.exp(-((c[:, 0] - bvx) ** 2) / TRACKING_SIGMA)
    keep = ~done.numpy().astype(bool)  # reset envs' states are the new episode's
    got = env._reward(a, env.last_torque, np.zeros(env.num_envs, bool))[1]["tracking_lin_vel"]
    np.testing.assert_allclose(got[keep], expected[keep], rtol=1e-12)


def test_teacher_hops_at_the_commanded_speed_and_zero_mode_is_the_co_design_task():
    env = _env(PAPER)
    v = env.commands[:, 0]
    zero_teacher = ReferencePolicy(env.expert.params)
    a_cmd, a_zero = env.expert_action(), np.clip(zero_teacher.act(env.ws.obs, env.ws.design), -6, 6)
    still = v == 0.0
    assert still.any() and (~still).any()
    np.testing.assert_array_equal(a_cmd[still], a_zero[still])  # hold point = the hip at the draw, here x = 0
    assert np.any(a_cmd[~still] != a_zero[~still])
    flat = _env(CommandSettings())
    assert np.all(flat.commands == 0.0) and np.all(flat.get_observations()["frame"].numpy()[:, 10:13] == 0.0)
