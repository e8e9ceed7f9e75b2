"""`python -m mups_tools.train_policy [overrides]`: train the paper's design-conditioned policy.

Recipe (facts §9; every deviation is listed in the README's "Learned policy" section):
1. **Warm start by DAgger** from the reference controller (:mod:`objectives.mups.policy`) as the
   teacher, with its stance spring compensation set by ``expert.stance_spring_compensation`` (the
   reference cancels the whole spring torque, which makes the gait design-blind; a teacher that
   cancels only part of it lets the spring shape the gait). Each iteration rolls the envs out under
   a mixture of teacher and student (the teacher's share decays to 0), labels every visited state
   with the teacher's action and fits the student's mean action (MSE, Adam) on all data so far.
2. **PPO fine-tuning** with rsl-rl-lib's PPO and rollout storage on the paper's reward
   (:mod:`objectives.mups.learned.rewards`), starting from the warm-started actor with a small action
   std; the critic is trained alone for the first ``ppo.critic_warmup`` iterations.
The networks are those of facts §9.3 (:mod:`objectives.mups.learned.networks`); rsl-rl-lib's
``MLPModel`` wraps them with its Gaussian action distribution. The environment is
:class:`objectives.mups.learned.env.HopperEnv` on the objective's own simulator.

Writes into the run directory: ``progress.csv`` (one row per iteration), TensorBoard events
(``tb/``), ``checkpoints/model_<it>.pt`` (actor, critic, optimizer, iteration: ``resume=`` takes one)
``policy_warm_start.pt`` (the actor after the warm start) and ``policy.pt`` (the co-design
checkpoint, :mod:`objectives.mups.learned.checkpoint`). One progress
line per iteration on the console. The training loop is hand-written only where rsl-rl-lib's
``OnPolicyRunner`` does not fit (the warm start and the critic warm-up).
"""
from __future__ import annotations

import csv
import logging
import time
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from objectives.mups import policy as reference
from objectives.mups.formulas.frame import FRAME_SIZE, PRIVILEGED_SIZE
from objectives.mups.learned import checkpoint as ckpt
from objectives.mups.learned.commands import CommandSettings
from objectives.mups.learned.env import HopperEnv
from objectives.mups.learned.networks import PrivilegedActor
from objectives.mups.policy_api import ReferencePolicy
from objectives.mups.sim import SimSettings
from objectives.space import ConfigError
from surge_bench.cli import hydra_entry
from surge_bench.provenance import git_commit, versions

_LOG = logging.getLogger("mups_tools.train_policy")
ACTOR_NET = "objectives.mups.learned.networks:PrivilegedActor"
CRITIC_NET = "objectives.mups.learned.networks:Critic"


class Progress:
    """progress.csv + TensorBoard + one console line per iteration. The CSV's columns are the union
    of every phase's values (DAgger and PPO log different ones); it is rewritten whole, atomically,
    after each row (a few hundred rows), and a resumed run keeps the rows already there."""

    def __init__(self, out: Path, resume: bool):
        from torch.utils.tensorboard import SummaryWriter

        self.path = out / "progress.csv"
        self.tb = SummaryWriter(str(out / "tb"))
        self.start = time.perf_counter()
        self.rows: list[dict] = []
        if resume and self.path.exists():
            with open(self.path, newline="") as f:
                self.rows = list(csv.DictReader(f))
        self.fields: list[str] = list(self.rows[0]) if self.rows else []

    def row(self, phase: str, it: int, values: dict) -> None:
        values = {"phase": phase, "iteration": it, "wall_s": round(time.perf_counter() - self.start, 2), **values}
        self.rows.append(values)
        self.fields += [k for k in values if k not in self.fields]
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, self.fields, restval="")
            w.writeheader()
            w.writerows(self.rows)
        tmp.replace(self.path)
        for k, v in values.items():
            if isinstance(v, (int, float)) and k not in ("iteration",):
                self.tb.add_scalar(f"{phase}/{k}", v, it)
        shown = " ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}" for k, v in values.items()
                         if k not in ("phase",))
        _LOG.info("%s %s", phase, shown)


def _plain(node) -> dict:
    """A config mapping as a plain dict ({} for a missing or empty one)."""
    return OmegaConf.to_container(node, resolve=True) if node else {}


def make_env(cfg: DictConfig) -> HopperEnv:
    """The training environment with the reference controller as DAgger expert (facts §9)."""
    sim = SimSettings()
    kp, kd = sim.kp_kd
    params = reference.PolicyParams(kp=kp, kd=kd, **OmegaConf.to_container(cfg.expert))
    return HopperEnv(cfg.envs, episode_length=cfg.episode_length, seed=cfg.seed, sim=sim, threads=cfg.threads,
                     expert=ReferencePolicy(params), height_kernel=cfg.reward.height_kernel,
                     reward_scales=_plain(cfg.reward.get("scales")),
                     commands=CommandSettings(**_plain(cfg.get("commands"))), payload=payload_range(cfg), **leg_box(cfg))


def leg_box(cfg: DictConfig) -> dict:
    """The recipe's mups_leg design box (conf/recipe/leg.yaml: ``leg: true``, objectives/mups/leg.py) as
    HopperEnv arguments, or {} (the 4-D box of facts §4)."""
    leg = cfg.get("leg", False)
    if leg in (None, False):
        return {}
    if leg is not True:
        raise ConfigError(f"leg: expected true or false, got {leg!r}")
    from objectives.mups.parameters import parameter_set

    ps = parameter_set("leg")
    return {"design_low": ps.lower, "design_high": ps.upper, "leg": True}


def payload_range(cfg: DictConfig):
    """The recipe's per-env payload range (conf/recipe/payload.yaml, objectives/mups/payload.py), or None."""
    from objectives.mups.payload import PayloadRange

    return PayloadRange.from_config(_plain(cfg.get("payload")) or None, "payload")


def actor_input(obs) -> torch.Tensor:
    """The actor's input: current frame and privileged observation, concatenated."""
    return torch.cat([obs["frame"], obs["privileged"]], dim=-1)


def episode_stats(env: HopperEnv) -> dict:
    """Mean return and length of the episodes finished since the last call (then cleared)."""
    r, n = env.finished_returns, env.finished_lengths
    out = {"episodes": len(n), "episode_return": float(np.mean(r)) if r else float("nan"),
           "episode_length": float(np.mean(n)) if n else float("nan")}
    env.finished_returns, env.finished_lengths = [], []
    return out


def dagger(env: HopperEnv, net: PrivilegedActor, cfg: DictConfig, progress: Progress, rng) -> None:
    """DAgger warm start of the student's mean action (module doc, step 1)."""
    d = cfg.dagger
    opt = torch.optim.Adam(net.parameters(), lr=d.lr)
    inputs, labels = [], []
    obs = env.get_observations()
    for it in range(d.iterations):
        share = max(0.0, 1.0 - it / max(1, d.expert_until))
        teacher_rows = rng.random(env.num_envs) < share
        rewards = []
        for _ in range(d.steps):
            x = actor_input(obs)
            label = env.expert_action()
            with torch.no_grad():
                student = net(x).numpy().astype(float)
            act = np.where(teacher_rows[:, None], label, student) + d.action_noise * rng.standard_normal(label.shape)
            inputs.append(x)
            labels.append(torch.as_tensor(label, dtype=torch.float32))
            obs, rew, done, _ = env.step(act)
            rewards.append(float(rew.mean()))
            reset = done.numpy().astype(bool)
            teacher_rows[reset] = rng.random(int(reset.sum())) < share
        X, Y = torch.cat(inputs), torch.cat(labels)
        losses = []
        for _ in range(d.updates):  # a fixed number of minibatch steps on the aggregate data
            idx = torch.from_numpy(rng.integers(0, len(X), d.batch_size))
            loss = ((net(X[idx]) - Y[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(loss.item())
        progress.row("dagger", it, {"teacher_share": share, "samples": len(X), "bc_loss": float(np.mean(losses[-50:])),
                                    "mean_reward": float(np.mean(rewards)), **episode_stats(env)})


def make_ppo(env: HopperEnv, cfg: DictConfig):
    """rsl-rl PPO with the actor, critic and rollout storage of the config (facts §9)."""
    from rsl_rl.algorithms import PPO
    from rsl_rl.models import MLPModel
    from rsl_rl.storage import RolloutStorage

    p = cfg.ppo
    obs = env.get_observations()
    groups = {"actor": ["frame", "privileged"], "critic": ["history", "privileged"]}
    actor = MLPModel(obs, groups, "actor", 2, network_cfg={"class_name": ACTOR_NET},
                     distribution_cfg={"class_name": "GaussianDistribution", "init_std": p.init_std,
                                       "std_range": [1e-3, 1.0]})
    critic = MLPModel(obs, groups, "critic", 1, network_cfg={"class_name": CRITIC_NET})
    storage = RolloutStorage("rl", env.num_envs, p.steps_per_env, obs, [2], "cpu")
    alg = PPO(actor, critic, storage, num_learning_epochs=p.epochs, num_mini_batches=p.mini_batches,
              clip_param=p.clip, gamma=p.gamma, lam=p.lam, value_loss_coef=p.value_coef,
              entropy_coef=p.entropy_coef, learning_rate=p.lr, max_grad_norm=p.max_grad_norm, schedule="fixed")
    return alg


def save_training(path: Path, alg, it: int, cfg: DictConfig) -> None:
    """Save actor, critic, optimizer state, iteration and config for resuming."""
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"actor": alg.actor.state_dict(), "critic": alg.critic.state_dict(),
                "optimizer": alg.optimizer.state_dict(), "iteration": it,
                "config": OmegaConf.to_container(cfg, resolve=True)}, path)


def bc_coefficient(bc: DictConfig, it: int) -> float:
    """Weight of the pull towards the teacher at PPO iteration ``it``: ``bc.coef`` decaying linearly
    to ``bc.final_coef`` over ``bc.decay_iterations`` (0: constant ``coef``)."""
    if bc.coef <= 0.0 and bc.final_coef <= 0.0:
        return 0.0
    if bc.decay_iterations <= 0:
        return float(bc.coef)
    frac = min(1.0, it / bc.decay_iterations)
    return float(bc.coef + frac * (bc.final_coef - bc.coef))


def bc_step(mlp: torch.nn.Module, opt, X: torch.Tensor, Y: torch.Tensor, weight: float, updates: int,
            batch_size: int, rng) -> float:
    """A few Adam steps on ‖μ(s) − a_teacher(s)‖² over this iteration's visited states, at PPO's learning
    rate × ``weight`` (the decaying pull towards the expert, taken as a separate step after PPO's
    update: Adam's steps are scale-free, so the weight sets their length, not the loss's scale)."""
    for group in opt.param_groups:
        group["lr"] = group["base_lr"] * weight
    losses = []
    for _ in range(updates):
        idx = torch.from_numpy(rng.integers(0, len(X), min(batch_size, len(X))))
        loss = ((mlp(X[idx]) - Y[idx]) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    return float(np.mean(losses))


def ppo(env: HopperEnv, net: PrivilegedActor, cfg: DictConfig, progress: Progress, out: Path,
        meta: dict | None = None, rng=None) -> object:
    """PPO fine-tuning (module doc, step 2); returns the algorithm (its actor's mlp is the policy)."""
    p = cfg.ppo
    meta = meta or {}
    rng = rng if rng is not None else np.random.default_rng(cfg.seed)
    alg = make_ppo(env, cfg)
    start = 0
    if cfg.resume:
        blob = torch.load(cfg.resume, map_location="cpu", weights_only=True)
        alg.actor.load_state_dict(blob["actor"])
        alg.critic.load_state_dict(blob["critic"])
        alg.optimizer.load_state_dict(blob["optimizer"])
        start = int(blob["iteration"]) + 1
    else:
        alg.actor.mlp.load_state_dict(net.state_dict())
    obs = env.get_observations()
    actor_params = list(alg.actor.parameters())
    bc_opt = None
    for it in range(start, p.iterations):
        warm = it < p.critic_warmup and not cfg.resume
        for q in actor_params:
            q.requires_grad_(not warm)
        alg.train_mode()
        rewards, bc_inputs, bc_labels = [], [], []
        bc_weight = bc_coefficient(p.bc, it)
        with torch.inference_mode():
            for _ in range(p.steps_per_env):
                if bc_weight > 0.0:
                    bc_inputs.append(actor_input(obs))
                    bc_labels.append(torch.as_tensor(env.expert_action(), dtype=torch.float32))
                actions = alg.act(obs)
                obs, rew, done, extras = env.step(actions)
                alg.process_env_step(obs, rew, done, extras)
                rewards.append(float(rew.mean()))
            alg.compute_returns(obs)
        losses, stats = alg.update()
        bc_loss = float("nan")
        if bc_weight > 0.0 and not warm:
            if bc_opt is None:
                bc_opt = torch.optim.Adam(alg.actor.mlp.parameters(), lr=p.lr)
                for group in bc_opt.param_groups:
                    group["base_lr"] = p.lr
            bc_loss = bc_step(alg.actor.mlp, bc_opt, torch.cat(bc_inputs), torch.cat(bc_labels), bc_weight,
                              p.bc.updates, p.bc.batch_size, rng)
        progress.row("ppo", it, {"mean_reward": float(np.mean(rewards)), "value_loss": losses["value"],
                                 "surrogate_loss": losses["surrogate"], "action_std": stats["Model/mean_policy_std"],
                                 "critic_only": int(warm), "bc_weight": bc_weight, "teacher_mse": bc_loss,
                                 **episode_stats(env)})
        if (it + 1) % cfg.checkpoint_every == 0 or it == p.iterations - 1:
            save_training(out / "checkpoints" / f"model_{it}.pt", alg, it, cfg)
            ckpt.save(out / "checkpoints" / f"policy_{it}.pt", alg.actor.mlp,  # co-design checkpoint of it
                      {**meta, "stage": "ppo", "iteration": it})
    return alg


def evaluate_policy(path: Path, n: int, seed: int, payload=None, leg: bool = False) -> dict:
    """Co-design rollouts (100 steps, no noise) of n uniform 4-D designs with the trained policy
    (``payload``: with that payload on the torso, objectives/mups/payload.py)."""
    from functools import partial

    from objectives.mups.learned.policy import LearnedPolicy
    from objectives.mups.objective import MupsObjective

    extra = {"payload": payload.as_dict()} if payload is not None else {}
    if leg:
        from objectives.mups.parameters import parameter_set

        extra = {"parameters": "leg", "active": list(parameter_set("leg").names)}
    obj = MupsObjective(policy=partial(LearnedPolicy.from_task, checkpoint=str(path)), threads=1, **extra)
    X = np.random.default_rng(seed).uniform(obj.space.lower, obj.space.upper, (n, len(obj.space.names)))
    tr = obj.rollout(X)
    touchdowns = (np.diff(tr.contact, axis=1) > 0).sum(axis=1)
    return {"survival": float(1.0 - tr.failed.mean()), "median_touchdowns": float(np.median(touchdowns)),
            "median_max_z": float(np.median(tr.base[:, :, 1].max(axis=1)))}


def plot_progress(progress_csv: Path, out_png: Path) -> Path:
    """The learning curve of a training run: the warm start's imitation loss and episode length, then
    PPO's mean reward per step and episode length, against wall time (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    df = pd.read_csv(progress_csv)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), constrained_layout=True)
    d, p = df[df.phase == "dagger"], df[df.phase == "ppo"]
    if len(d):
        axes[0].semilogy(d.wall_s / 60, d.bc_loss, "o-", ms=3, color="#0072B2")
        axes[0].set(title="warm start (DAgger): imitation MSE", xlabel="wall time (min)", ylabel="MSE (action²)")
    if len(p):
        axes[1].plot(p.wall_s / 60, p.mean_reward / 0.02, color="#D55E00")  # reward per second of the paper's terms
        axes[1].set(title="PPO: mean reward", xlabel="wall time (min)", ylabel="reward / s (facts §9.7)")
    for phase, frame, colour in (("DAgger", d, "#0072B2"), ("PPO", p, "#D55E00")):
        ok = frame.episode_length.notna()
        axes[2].plot(frame.wall_s[ok] / 60, frame.episode_length[ok], ".-", color=colour, label=phase)
    axes[2].set(title="episode length (control steps)", xlabel="wall time (min)", ylabel="steps before fall / time-out")
    axes[2].legend()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return Path(out_png)


def train(cfg: DictConfig, out: Path) -> Path:
    """Train the policy (DAgger warm start, then PPO), save policy.pt and its progress plot; returns its path."""
    try:
        import rsl_rl  # noqa: F401  (PPO and its rollout storage)
    except ImportError:
        raise ConfigError("train_policy: PPO needs rsl-rl-lib, the [train] extra: pip install -e '.[train]'") from None
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(int(cfg.torch_threads))
    rng = np.random.default_rng(cfg.seed)
    env = make_env(cfg)
    progress = Progress(out, resume=bool(cfg.resume))
    net = PrivilegedActor(FRAME_SIZE + PRIVILEGED_SIZE + (env.x.shape[1] - 4), 2)  # + mups_leg's morphology
    if cfg.get("init_policy"):  # start PPO from a trained actor (e.g. an earlier run's policy_warm_start.pt)
        net, _ = ckpt.load_actor(Path(cfg.init_policy))
    meta = {"config": OmegaConf.to_container(cfg, resolve=True), "commit": git_commit(), "versions": versions()}
    if not cfg.resume and not cfg.get("init_policy") and cfg.dagger.iterations > 0:
        dagger(env, net, cfg, progress, rng)
        ckpt.save(out / "policy_warm_start.pt", net, {**meta, "stage": "dagger"})
    if cfg.ppo.iterations > 0 or cfg.resume:
        net = ppo(env, net, cfg, progress, out, meta, rng).actor.mlp
    path = out / "policy.pt"
    ckpt.save(path, net, {**meta, "stage": "ppo" if cfg.ppo.iterations > 0 or cfg.resume else "dagger",
                          "wall_s": round(time.perf_counter() - progress.start, 1)})
    plot_progress(out / "progress.csv", out / "progress.png")
    payload = payload_range(cfg)
    result = evaluate_policy(path, cfg.eval_designs, cfg.seed + 1, None if payload is None else payload.centre(),
                             leg=bool(leg_box(cfg)))
    _LOG.info("trained policy %s: %s", path, result)
    return path


cli = hydra_entry("train_policy", train, allocation_threads=False)  # threads: conf/train_policy.yaml


if __name__ == "__main__":
    cli()
