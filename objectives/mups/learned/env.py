"""Vectorised, step-wise MUPS v2 training environment for the paper's policy (facts §9), on the
objective's own simulator: the same MJCF, gains, spring, PD clips and contact/failure rule, stepped
through :meth:`sim.Simulator.stepper` (no second copy of any of them).

Per env and episode (facts §9.5–9.7, deviations in the README):
- a design drawn uniformly from the 4-D normalised box at every reset (the paper's text; the code
  keeps one design per env), no domain randomisation; with ``leg`` (recipe leg) from mups_leg's 8-D
  box, each reset env stepping its design's own MjModel (objectives/mups/leg.py); with ``payload``
  (recipe payload) each env carries its own torso payload, drawn once (objectives/mups/payload.py),
  observed in the privileged vector's mass/CoM entries;
- commands (:mod:`learned.commands`): 0 (the co-design task, the default ``mode: zero``, which draws
  nothing and so is the environment before commands existed, bit for bit) or the original's training
  distribution (``mode: paper``, facts §9.5), drawn per env at resets and every 10 s; the frame
  observes them (entries 10–12, facts §9.1) and ``tracking_lin_vel`` / ``tracking_ang_vel`` reward
  tracking them (facts §9.7); the teacher (:meth:`expert_action`) is the reference controller at
  each env's commanded speed;
- partial resets: an env that fails (the objective's failure rule: termination contact, pitch
  limit, divergence) or times out is reset alone; the first episode of each env starts at a random
  step counter (the original's random initial episode lengths), which also randomises the clock;
- observation groups for rsl-rl-lib: ``frame`` (the current 21-value frame), ``privileged`` (13),
  ``history`` (the 10 frames before the update and the current one, 231) — actor = frame +
  privileged, critic = history + privileged (facts §9.3);
- reward: :mod:`learned.rewards`; time-outs are reported in ``extras["time_outs"]`` for bootstrapping.

``expert_action()`` gives the reference controller's action for the current state (the warm start's
teacher, :mod:`mups_tools.train_policy`).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch
from tensordict import TensorDict

from objectives.mups import constants as C
from objectives.mups.formulas.actuation import clip_action, pd_torque
from objectives.mups.formulas.frame import History, base_frame, frame, privileged
from objectives.mups.learned.commands import CommandSettings
from objectives.mups.learned.rewards import HEIGHT_KERNELS, RewardState, scales_with, total_reward
from objectives.mups.leg import LegModels
from objectives.mups.parameters import ParameterSet, nominal_of
from objectives.mups.payload import PayloadRange, payload_model, payload_models, privileged_entries
from objectives.mups.policy_api import Policy, ReferencePolicy
from objectives.mups.sim import SimSettings, Simulator
from objectives.mups.torch_threads import torch_single_thread
from objectives.mups.trajectory import Observation, failure_tests
from objectives.space import ConfigError


class HopperEnv:
    """B MUPS hoppers in lockstep (rsl-rl-lib VecEnv interface)."""

    num_actions = 2

    def __init__(self, num_envs: int, episode_length: int = 300, seed: int = 0, sim: SimSettings = SimSettings(),
                 threads: int = 1, expert: Policy | None = None, design_low=C.BOUNDS_LOWER, design_high=C.BOUNDS_UPPER,
                 height_kernel: str = "code", reward_scales: dict | None = None,
                 commands: CommandSettings = CommandSettings(), payload=None, leg: bool = False):
        self.num_envs = B = int(num_envs)
        self.max_episode_length = int(episode_length)
        self.device = "cpu"
        self.cfg = {"num_envs": B, "episode_length": self.max_episode_length}
        self.rng = np.random.default_rng(seed)
        self._low, self._high = np.asarray(design_low, float), np.asarray(design_high, float)
        self.leg = _leg_builder(sim, leg, self._low.size)
        self.sim, self.mass_com = _payload_simulator(sim, threads, payload, B, seed, self._low.size)
        self.ws = self.sim.stepper(B)
        if self.mass_com is not None:
            self.ws.set_models(self.sim.env_models)
        self.expert = expert
        if height_kernel not in HEIGHT_KERNELS:
            raise ConfigError(f"reward.height_kernel: expected one of {sorted(HEIGHT_KERNELS)}, got {height_kernel!r}")
        self.height_kernel = height_kernel
        self.reward_scales = scales_with(reward_scales)  # the facts' scales unless overridden (ablations)
        self.kp, self.kd = sim.kp_kd
        self.pitch_limit = sim.pitch_limit
        self.nominal = nominal_of(self._low.size)
        self.x = np.zeros((B, self._low.size))  # normalised designs (4, or 8 with the leg's morphology)
        self.last_action = np.zeros((B, 2))
        self.last_torque = np.zeros((B, 2))
        self.last_qd = np.zeros((B, 2))
        self.command_settings = commands
        self.commands = np.zeros((B, 3))  # (v_x, v_y, ω_yaw) per env
        self.command_x0 = np.zeros(B)  # hip x and step counter where each env's command was drawn
        self.command_k0 = np.zeros(B, dtype=np.int64)
        self.history = History(B)
        self.warn0 = np.zeros(B)
        self.counter = np.zeros(B, dtype=np.int64)
        self.episode_length_buf = torch.zeros(B, dtype=torch.long)
        self.episode_return = np.zeros(B)
        self.finished_returns: list[float] = []
        self.finished_lengths: list[int] = []
        self._reset(np.arange(B))
        self.counter[:] = self.rng.integers(0, self.max_episode_length, B)  # random initial episode lengths
        self.command_k0[:] = self.counter  # the teacher's moving position starts at the hip
        self._obs = self._observations()

    # ------------------------------------------------------------------ state

    def observation(self) -> Observation:
        """The live state as the objective's policies see it."""
        return self.ws.obs

    def _reset(self, ids: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=np.int64)
        if ids.size == 0:
            return
        self.x[ids] = self.rng.uniform(self._low, self._high, (ids.size, self._low.size))
        design = self.x[ids] * self.nominal
        self.ws.reset_rows(ids, design, None if self.leg is None else self._leg_models(ids, design))
        self.last_action[ids] = 0.0
        self.last_torque[ids] = 0.0
        self.last_qd[ids] = 0.0
        self.history.reset(ids)
        self._draw_commands(ids, 0)
        self.counter[ids] = 0
        self.warn0[ids] = self.ws.warning[ids, :, 0].sum(axis=1)
        self.episode_return[ids] = 0.0
        if self.expert is not None:
            self.expert.reset(self.ws.design)

    def _leg_models(self, ids: np.ndarray, design: np.ndarray) -> np.ndarray:
        """mups_leg: the reset envs' own models (leg.LegModels, one MjSpec compile each) set on the batch
        (the first reset is of every env); returns their start-height offsets (leg.start_offset)."""
        models = list(self.ws.models) if self.ws.models is not None else [None] * self.num_envs
        new, offsets = self.leg.models_and_offsets(design[:, ParameterSet.morphology])
        for i, m in zip(ids, new):
            models[int(i)] = m
        self.ws.set_models(models)
        return offsets

    def _draw_commands(self, ids: np.ndarray, k0) -> None:
        """New commands for envs ``ids`` (facts §9.5), remembering where each was drawn (hip x, counter)."""
        self.commands[ids] = self.command_settings.sample(self.rng, ids.size)
        self.command_x0[ids], self.command_k0[ids] = self.ws.qpos[ids, 0], k0

    def _frame_commands(self):
        """The frame's command entries: the co-design constants (0, 0, 0) in mode zero (the frame's own
        default, so its arithmetic is unchanged), else each env's (v_x, v_y, ω_yaw)."""
        if self.command_settings.mode == "zero":
            return (0.0, 0.0, 0.0)
        c = self.commands
        return (c[:, 0], c[:, 1], c[:, 2])

    @torch_single_thread()  # the history (B × 231) is above torch's grain; no pool left spinning (torch_threads.py)
    def _observations(self) -> TensorDict:
        obs = self.ws.obs
        current = frame(obs, self.last_action, self.counter, self._frame_commands())
        history = self.history.block()
        self.history.push(current, self.counter)
        priv = privileged(self.x, mass_com=self.mass_com)
        B = self.num_envs
        return TensorDict({"frame": torch.as_tensor(current, dtype=torch.float32),
                           "privileged": torch.as_tensor(priv, dtype=torch.float32),
                           "history": torch.as_tensor(np.concatenate([history, current], axis=1), dtype=torch.float32)},
                          batch_size=[B])

    def get_observations(self) -> TensorDict:
        return self._obs

    def expert_action(self) -> np.ndarray:
        """The teacher's (clipped) action for the current state of every env. With drawn commands it
        is the reference controller at each env's commanded speed (``PolicyParams.forward_speed`` = v_x),
        its position hold taken about the point x0 + v_x (t − t0) that moves at that speed from where
        the command was drawn (about the start, x = 0, it would pull the hopper back and cancel the
        command within ≈ 1 m: ``position_k``, ``max_drift_speed``)."""
        obs, expert = self.ws.obs, self.expert
        if self.command_settings.mode != "zero":
            v = self.commands[:, 0].copy()
            expert = ReferencePolicy(replace(expert.params, forward_speed=v))
            x_ref = self.command_x0 + v * (self.counter - self.command_k0) * C.CONTROL_DT
            obs = replace(obs, base=obs.base.copy())
            obs.base[:, 0] -= x_ref
        return clip_action(np.asarray(expert.act(obs, self.ws.design, None), dtype=float))

    # ------------------------------------------------------------------ step

    def step(self, actions) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        a = clip_action(np.asarray(actions.detach().cpu().numpy() if torch.is_tensor(actions) else actions, dtype=float))
        ws = self.ws
        q_before, qd_before = ws.qpos[:, 3:5].copy(), ws.qvel[:, 3:5].copy()
        np.copyto(ws.action, a)
        with np.errstate(invalid="ignore", over="ignore"):
            if self.sim.settings.compiled:
                ws.compiled_control_step()  # targets and knee command in MuJoCo's threads (compiled.py)
            else:
                ws.control_step()
        self.counter += 1
        torque = pd_torque(q_before, qd_before, a, self.kp, self.kd)  # the PD torque of this step
        failed, diverged, _, _ = failure_tests(ws.qpos[None], ws.qvel[None], ws.term[None],
                                               ws.warning[None, :, :, 0], self.warn0, self.pitch_limit)
        failed, diverged = failed[0], diverged[0]
        reward, terms = self._reward(a, torque, diverged)
        time_out = (self.counter >= self.max_episode_length) & ~failed
        done = failed | time_out
        self.episode_return += reward
        self.last_action, self.last_torque, self.last_qd = a, torque, ws.qvel[:, 3:5].copy()
        ids = np.flatnonzero(done)
        for i in ids:
            self.finished_returns.append(float(self.episode_return[i]))
            self.finished_lengths.append(int(self.counter[i]))
        self._reset(ids)
        if self.command_settings.mode != "zero":  # the 10 s resample of the envs that carry on
            due = np.flatnonzero(~done & (self.counter % self.command_settings.resample_steps == 0))
            self._draw_commands(due, self.counter[due])
        self._obs = self._observations()
        self.episode_length_buf = torch.as_tensor(self.counter)
        extras = {"time_outs": torch.as_tensor(time_out), "log": {f"/reward/{k}": float(v.mean()) for k, v in terms.items()}}
        extras["log"]["/episode/fell"] = float((failed & ~diverged).mean())
        return (self._obs, torch.as_tensor(reward, dtype=torch.float32), torch.as_tensor(done, dtype=torch.long),
                extras)

    def _reward(self, action, torque, diverged):
        ws = self.ws
        pitch, vx, vz, rate = ws.qpos[:, 2], ws.qvel[:, 0], ws.qvel[:, 1], ws.qvel[:, 2]
        (gx, gz), (bvx, bvz) = base_frame(pitch, vx, vz, np)
        zeros = np.zeros(self.num_envs)
        term = ws.term  # (B, bodies, 3) termination-body contact forces
        foot = ws.sensor[:, self.sim._foot_fz - 2:self.sim._foot_fz + 1]
        state = RewardState(
            z=ws.qpos[:, 1], v_base=np.stack([bvx, zeros, bvz], 1), w_base=np.stack([zeros, rate, zeros], 1),
            gravity=np.stack([gx, zeros, gz], 1), commands=self.commands, q=ws.qpos[:, 3:5], qd=ws.qvel[:, 3:5],
            last_qd=self.last_qd, action=action, last_action=self.last_action, torque=torque,
            last_torque=self.last_torque, foot_contact=ws.extras[:, 0] > 0.5,
            foot_force=np.sqrt((foot * foot).sum(1)), body_forces=np.sqrt((term * term).sum(2)), step=self.counter)
        with np.errstate(invalid="ignore", over="ignore"):
            reward, terms = total_reward(state, self.height_kernel, self.reward_scales)
        reward = np.where(diverged | ~np.isfinite(reward), 0.0, reward)
        return reward, terms


def _leg_builder(sim: SimSettings, leg: bool, ndesign: int):
    """leg.LegModels for a training env over mups_leg's 8-D box (``leg``), else None."""
    if not leg:
        if ndesign != 4:
            raise ConfigError(f"HopperEnv: a {ndesign}-D design box needs leg=True (the 4-D box of facts §4 otherwise)")
        return None
    if ndesign != 8:
        raise ConfigError(f"HopperEnv: leg=True needs the 8-D box of mups_leg, got {ndesign}-D")
    return LegModels(sim)


def _payload_simulator(sim: SimSettings, threads: int, payload, B: int, seed: int, ndesign: int = 4):
    """(Simulator, per-env privileged payload entries (B, 3) or None) for a training range
    (:class:`objectives.mups.payload.PayloadRange` or its config; None: no payload, the XML's model).
    Each env gets its own payload, drawn once at creation as the original's mass randomisation
    (facts §9.6), and its own model (``Simulator.env_models``); the draws use their own stream, so
    the design draws are those of a run without payload."""
    payload = payload if isinstance(payload, PayloadRange) or payload is None else PayloadRange.from_config(payload)
    if payload is None:
        return Simulator(sim, threads=threads, ndesign=ndesign), None
    drawn = payload.draw(np.random.default_rng([int(seed), 19]), B)
    simulator = Simulator(sim, threads=threads, model=payload_model(sim, payload.centre()))
    simulator.env_models = payload_models(sim, drawn)
    return simulator, np.array([privileged_entries(p) for p in drawn])
