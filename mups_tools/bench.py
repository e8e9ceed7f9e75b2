"""``python -m mups_tools.bench [objective=mups] [repeats=9] [threads=N]``: time of the MUPS
objective's `evaluate` against the mj_step floor, and a method against a baseline per generation.

The bench composes ``conf/`` like every other entry (``conf/bench.yaml``: the ``objective`` group,
two optimizer configs ``baseline`` and ``method``), so it times the problem a run solves: the
run's objective config (``objective=mups_slice``, ``objective.n_steps=...``, cost and simulator
settings) and, for the optimizers, its x0. One run measures, on the machine it runs on:

(a) the floor (:func:`floor_time`): one generation (``designs`` designs uniform in the objective's
    box × ``objective.n_steps`` control × 4 physics steps) of plain single-thread
    ``mujoco.mj_step`` calls on one MjData of the same model, replaying the controls of a real
    evaluate (PD targets and the spring command of each control step);
(b) ``evaluate`` on that batch with 1 thread and with ``threads`` (default: all cores), the
    minimum over ``repeats`` calls, timed in turns with the floor (floor, 1 thread, all cores, floor,
    ...) so that a slow spell of a shared machine hits the floor and the evaluate alike;
(c) their ratios to the floor, against the targets (single-thread ≤ 1.25 with the reference policy,
    ≤ 1.5 with the learned one; ≤ 0.9 multi-thread); ``policies=true`` also times the floor and the
    single-thread evaluate of the same designs with both policies, side by side (each pair in turns);
(d) designs per second of evaluate on a ``large``-design batch, 1 thread and all cores;
(e) a breakdown of one single-thread evaluate (``breakdown=true``): Batch.step alone, the compiled
    per-physics-step torque program (spring + motor clip), the compiled control program
    (policy), the cost, and the rest (bookkeeping), each timed on its own;
(f) ``method`` (default SurGE) vs ``baseline`` (default CMA-ES) per generation from the
    objective's x0, same seed, stepping alternately for ``generations`` generations.

It prints a table and writes everything as JSON to ``<run dir>/bench.json`` (the run dir is
``outputs/bench/<timestamp>`` unless ``hydra.run.dir`` says otherwise; ``out=FILE.json`` writes
there instead), with the machine's facts (cpu count, load average at start and end, versions,
git commit). Timings on a shared machine are noisy: the minimum of the repeats is reported, every
ratio's two timings are taken in turns, and the load average says how busy the machine was.

Speed targets are checked here, never by timed tests (tests/test_bench.py only checks the fields).
"""
from __future__ import annotations

import copy
import importlib.resources
import logging
import os
import platform
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf, open_dict

from objectives.mups import constants as C
from objectives.mups.formulas.actuation import pd_target
from objectives.mups.sim import NO_STAGE, VEL_STAGE, clipped_action
from objectives.space import ConfigError
from surge_bench.cli import hydra_entry
from surge_bench.provenance import git_commit, versions
from surge_bench.records import write_json
from surge_bench.run import instantiate_plugin
from surge_bench.seeding import generators

log = logging.getLogger("mups_tools.bench")

TARGET_RATIO_1 = 1.25  # evaluate / floor, one thread (a policy without its own target in conf/bench.yaml)
TARGET_RATIO_N = 0.9  # evaluate / floor, all cores (the 2-thread target)
TARGET_RATIO_METHOD = 1.3  # method / baseline per generation
PAPER_GPU_S = 0.58  # the paper's GPU time per generation


def bench_designs(space, n: int, seed: int) -> np.ndarray:
    """n normalised designs, uniform in the objective's box (for mups and seed 1: the survey's timing set)."""
    return np.random.default_rng(seed).uniform(space.lower, space.upper, size=(n, space.dim))


def _min_time(fn, repeats: int) -> float:
    return _round_robin_min({0: fn}, repeats)[0]


def _round_robin_min(fns: dict, repeats: int) -> dict:
    """Minimum wall time of each callable over ``repeats`` rounds, the callables taking turns within
    every round, so a slow spell of a shared machine hits all of them alike (a ratio of two
    minimums taken minutes apart mostly measures the spells)."""
    best = {k: float("inf") for k in fns}
    for _ in range(max(1, repeats)):
        for k, fn in fns.items():
            start = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - start)
    return best


def floor_runner(obj, X: np.ndarray):
    """A callable that runs the single-thread mj_step floor of one evaluate of X: the steps of that
    evaluate, replaying a real rollout's controls (PD targets
    :func:`~objectives.mups.formulas.actuation.pd_target` of its actions and its spring commands) on one
    MjData of the objective's model."""
    tr = obj.rollout(X)
    model = obj.simulator.model
    data = mujoco.MjData(model)
    targets = np.asarray(pd_target(tr.action))
    spring = tr.tau_spring_sim

    def run():
        for p in range(X.shape[0]):
            mujoco.mj_resetData(model, data)
            data.qpos[:] = (*C.BASE0, *C.Q0)
            for k in range(tr.n_steps):
                data.ctrl[0:2] = targets[p, k]
                data.ctrl[2] = spring[p, k]
                for _ in range(C.DECIMATION):
                    mujoco.mj_step(model, data)

    return run


def floor_time(obj, X: np.ndarray, repeats: int = 1) -> float:
    """The minimum over ``repeats`` of :func:`floor_runner` (the one home of the floor:
    ``mups_tools.survey`` calls this too)."""
    return _min_time(floor_runner(obj, X), repeats)


def evaluate_runner(make_objective, X: np.ndarray, threads: int):
    """``evaluate(X)`` of a fresh objective with ``threads``, after one warm-up call."""
    obj = make_objective(threads)
    obj.evaluate(X)  # warm: batch creation, compiled programs
    return lambda: obj.evaluate(X)


def evaluate_time(make_objective, X: np.ndarray, threads: int, repeats: int) -> float:
    """Minimum wall time of ``evaluate(X)`` over repeats, after one warm-up call."""
    return _min_time(evaluate_runner(make_objective, X, threads), repeats)


def floor_and_evaluate(obj, make_objective, X: np.ndarray, repeats: int, threads: tuple = (1,)) -> dict:
    """The floor and ``evaluate`` with each of ``threads``, timed in turns (:func:`_round_robin_min`):
    {"floor": s, 1: s, ...}."""
    fns = {"floor": floor_runner(obj, X), **{t: evaluate_runner(make_objective, X, t) for t in threads}}
    return _round_robin_min(fns, repeats)


def c_floor_runner(obj, X: np.ndarray):
    """A callable that runs the C floor of one evaluate of X on ``obj`` (its threads): one
    ``mujoco.rollout`` replaying the controls (PD targets and spring command of every physics step)
    that the compiled loop applied, with the same per-design models, MjData, initial states, step
    count and thread count, and no callback (:meth:`compiled.CompiledBatch.replay`)."""
    from objectives.mups.starts import expand

    design, heights = expand(obj.model.physical(obj.space.check_batch(X)), obj.model.starts)
    rec, batch = obj.simulator.compiled_records(design, obj.policy, obj.n_steps, heights, record_ctrl=True)
    ctrl = np.ascontiguousarray(rec["ctrl"])
    return lambda: batch.replay(ctrl, heights)


C_FLOOR_THREADS = (1, 2)
TARGET_C_FLOOR = 1.2  # evaluate / C floor, both policies, 1 and 2 threads (issue 20)
TARGET_SURGE_OVER_CMAES = 1.15
TARGET_ENV_STEPS = 50_000  # training data collection, control steps/s on 2 cores


def evaluate_over_c_floor(cfg: DictConfig, X: np.ndarray, repeats: int) -> dict:
    """evaluate / C floor for every policy of the objective/policy group at 1 and 2 threads, each pair timed in turns:
    {"ratios": {policy: {"1": r, "2": r}}, "times": {policy: {"1": {"floor_s", "evaluate_s"}, ...}}}."""
    ratios, times = {}, {}
    configured = OmegaConf.select(cfg, "objective.policy._target_")
    for name, policy_node in policy_configs(cfg.get("compared_policies")).items():
        variant = copy.deepcopy(cfg)
        if policy_node.get("_target_") != configured:  # another policy of the group, with its defaults
            with open_dict(variant):
                variant.objective.policy = policy_node
        make = objective_factory(variant)
        ratios[name], times[name] = {}, {}
        for t in C_FLOOR_THREADS:
            obj = make(t)
            obj.evaluate(X)  # warm: the compiled callback, the batch
            best = _round_robin_min({"floor": c_floor_runner(obj, X), "evaluate": lambda obj=obj: obj.evaluate(X)},
                                    repeats)
            ratios[name][str(t)] = best["evaluate"] / best["floor"]
            times[name][str(t)] = {"floor_s": best["floor"], "evaluate_s": best["evaluate"]}
    return {"ratios": ratios, "times": times}


def env_steps_per_s(cfg: DictConfig, envs: int, steps: int, threads: int) -> dict:
    """Control steps per second of the training environment (:class:`learned.env.HopperEnv`, the
    objective's simulator settings) stepping ``envs`` envs ``steps`` times with fixed random actions
    (the environment alone: the policy's forward is the trainer's), the best of three runs."""
    from objectives.mups.learned.env import HopperEnv
    from objectives.mups.sim import SimSettings

    node = OmegaConf.to_container(cfg.objective.get("sim", {}), resolve=True) or {}
    sim = SimSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in node.items()})
    env = HopperEnv(envs, seed=0, sim=sim, threads=threads)
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (envs, 2))
    env.step(actions)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        best = min(best, time.perf_counter() - start)
    return {"envs": envs, "steps": steps, "threads": threads, "seconds": best, "steps_per_s": envs * steps / best,
            "compiled": sim.compiled}


def profile_parts(simulator, design: np.ndarray, policy, n_steps: int = C.N_STEPS) -> dict:
    """Callables that each run one part of a rollout of these designs on its own, for the
    benchmark: 'step' (the Batch.step calls, replaying a rollout's controls),
    'physics' (the knee-command program, once per physics step) and 'control' (the controller
    program, once per control step), and 'reset' (the batch reset that 'step' starts with).
    Each leaves the batch in some state: rollout resets it."""
    design = np.ascontiguousarray(np.asarray(design, dtype=float).reshape(-1, 4))
    tr = simulator.rollout(design, policy, n_steps)
    ws = simulator.stepper(design.shape[0])
    ws.reset(design)
    control = ws.controller_program(policy)
    targets = pd_target(tr.action)
    N, b = tr.n_steps, ws.batch

    def step():
        ws.reset(design)
        for k in range(N):
            ws.ctrl_target[:] = targets[:, k]
            ws.ctrl_spring[:] = tr.tau_spring_sim[:, k]
            for sub in range(C.DECIMATION):
                b.step(stage=VEL_STAGE if sub == C.DECIMATION - 1 else NO_STAGE)

    def physics():
        run = ws.physics
        for _ in range(N * C.DECIMATION):
            run()

    def control_part():
        if control is None:
            obs = tr.observation(0)
            for k in range(N):
                clipped_action(lambda o, d: policy.act(o, d, k), obs, design)
        else:
            advance = ws.advance  # a compiled policy with memory (Policy.compiled_step)
            for k in range(N):
                if advance is not None:
                    advance(k, ws.action)
                control()

    return {"step": step, "physics": physics, "control": control_part, "reset": lambda: ws.reset(design)}


def breakdown(make_objective, X: np.ndarray, repeats: int) -> dict | None:
    """Parts of one single-thread evaluate through the Python loop (``objective.sim.compiled=false``),
    each timed alone (None if the simulator has no `profile_parts`, e.g. an older checkout)."""
    obj = make_objective(1, compiled=False)
    n_steps = obj.n_steps
    design = obj.full_design(X)
    obj.evaluate(X)
    total = _min_time(lambda: obj.evaluate(X), repeats)
    tr = obj.rollout(X)
    cost = _min_time(lambda: obj.evaluation_from(tr), repeats)
    fns = profile_parts(obj.simulator, design, obj.policy, n_steps)
    out = {"step": _min_time(fns["step"], repeats),  # the Batch.step calls (with one batch reset, ~µs)
           "physics": _min_time(fns["physics"], repeats),  # spring + motor clip, once per physics step
           "control": _min_time(fns["control"], repeats),  # the policy, once per control step
           "cost": cost}
    out["bookkeeping"] = total - sum(out.values())  # the rest: reset, tracing, records, failure flags, ...
    out["evaluate"] = total
    return out


def bench_optimizers(make_objective, make_optimizers, threads: int, generations: int) -> dict:
    """``method`` vs ``baseline`` time per generation on the objective, same seed, from its x0.

    The two optimizers step alternately, generation by generation, so a change in the machine's
    load hits both alike; medians over ``generations`` (every generation is a repeat). The
    method's parts: its gradient work (SurGE: one P = 1 rollout + one batched torch pass) and its
    candidate evaluation. The paper (GPU, IsaacGym): SurGE 1.27 s vs CMA-ES 0.58 s per iteration.
    """
    objective = make_objective(threads)
    (base_name, baseline), (method_name, method) = make_optimizers(objective)
    times = {"baseline": [], "method": [], "method_grad": [], "method_eval": []}
    for g in range(generations):
        for key, opt in (("baseline", baseline), ("method", method)):
            gen = opt.step(objective, g)
            times[key].append(sum(gen.timings.values()))
            if key == "method":
                times["method_grad"].append(gen.timings["grad_s"])
                times["method_eval"].append(gen.timings["eval_s"])
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"generations": generations, "threads": threads, "baseline": base_name, "method": method_name,
            "baseline_generation_s": med["baseline"], "method_generation_s": med["method"],
            "method_grad_s": med["method_grad"], "method_evaluate_s": med["method_eval"],
            "ratio": med["method"] / med["baseline"], "target_ratio": TARGET_RATIO_METHOD,
            "paper": {"cmaes_s": 0.58, "surge_s": 1.27, "ratio": 1.27 / 0.58}}


def machine_facts() -> dict:
    """CPU count and model, platform, load average, package versions and git commit of this machine."""
    model = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu_count": os.cpu_count(), "cpu_model": model, "platform": platform.platform(),
            "load_average_start": list(os.getloadavg()), "versions": versions(), "git_commit": git_commit()}


def _positive_int(cfg: DictConfig, key: str, allow_none: bool = False) -> int | None:
    value = cfg.get(key)
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{key}: must be an integer >= 1{' or null' if allow_none else ''}, got {value!r}")
    return int(value)


def objective_factory(cfg: DictConfig):
    """threads -> a fresh objective built from cfg.objective with ``threads`` set (ConfigError if
    the objective is not a MUPS one: the floor is MuJoCo's)."""
    def make(threads: int, compiled: bool | None = None):
        node = cfg.objective
        if "threads" in node:  # (a non-MUPS objective has none and is refused below)
            node = OmegaConf.merge(node, {"threads": int(threads)})
        if compiled is not None and "sim" in node:
            node = OmegaConf.merge(node, {"sim": {"compiled": bool(compiled)}})
        obj = instantiate_plugin(node, "objective", rng=generators(cfg.seed)["objective"])
        if not (hasattr(obj, "simulator") and hasattr(obj, "rollout")):
            raise ConfigError(f"objective: the bench times MuJoCo rollouts and needs a MUPS objective "
                              f"(mups, mups_slice), got {obj.name!r}")
        return obj

    return make


def optimizer_factory(cfg: DictConfig, choices: dict | None = None):
    """objective -> ((name, baseline), (name, method)) built from cfg.baseline / cfg.method."""
    choices = choices or {}

    def make(objective):
        out = []
        for key in ("baseline", "method"):
            node = cfg.get(key)
            if node is None:
                raise ConfigError(f"{key}: no optimizer config (e.g. optimizer@{key}=cmaes)")
            rng = generators(cfg.seed)["optimizer"]
            opt = instantiate_plugin(node, key, space=objective.space, rng=rng)
            opt.check_objective(objective)
            out.append((str(choices.get(f"optimizer@{key}") or node.get("name") or key), opt))
        return tuple(out)

    return make


def target_1(cfg: DictConfig, policy: str) -> float:
    """The single-thread evaluate / floor target of a policy (conf/bench.yaml ``policy_targets``)."""
    return float((cfg.get("policy_targets") or {}).get(policy, TARGET_RATIO_1))


def policy_configs(names=None) -> dict:
    """{name: config} of the project's policy group, conf/objective/policy/<name>.yaml; ``names``
    (conf/bench.yaml ``compared_policies``) selects and orders them, an unknown one is one line."""
    folder = importlib.resources.files("surge_bench.conf") / "objective" / "policy"
    group = {f.name.removesuffix(".yaml"): OmegaConf.create(f.read_text())
             for f in sorted(folder.iterdir(), key=lambda f: f.name) if f.name.endswith(".yaml")}
    if names is None:
        return group
    names = list(names)
    unknown = [n for n in names if n not in group]
    if unknown or not names:
        raise ConfigError(f"compared_policies: unknown {unknown or names}; allowed: {sorted(group)} (at least one)")
    return {n: group[n] for n in names}


def compare_policies(cfg: DictConfig, X: np.ndarray, repeats: int, current: tuple, policy: str) -> dict:
    """Floor and single-thread evaluate of the same designs with each policy of the objective/policy
    group (:func:`policy_configs`), so one bench run reports them side by side. ``current`` =
    (objective, floor, evaluate time) already measured for the configured ``policy``; any other
    policy is timed on the same objective config with its default settings."""
    probe, floor0, t0 = current
    out = {}
    for name, node in policy_configs(cfg.get("compared_policies")).items():
        if name == policy:
            floor, t1 = floor0, t0
        else:
            variant = copy.deepcopy(cfg)
            with open_dict(variant):
                variant.objective.policy = node
            make = objective_factory(variant)
            t = floor_and_evaluate(make(1), make, X, repeats)
            floor, t1 = t["floor"], t[1]
        out[name] = {"floor_s": floor, "evaluate_s": t1, "ratio": t1 / floor, "target": target_1(cfg, name),
                     "met": t1 / floor <= target_1(cfg, name)}
    return out


def run_bench(cfg: DictConfig, choices: dict | None = None) -> dict:
    """Every measurement of the module docstring for the composed config ``cfg`` (conf/bench.yaml)."""
    repeats = _positive_int(cfg, "repeats")
    designs, large = _positive_int(cfg, "designs"), _positive_int(cfg, "large")
    generations = _positive_int(cfg, "generations")
    threads = _positive_int(cfg, "threads", allow_none=True) or os.cpu_count() or 1
    seed = cfg.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"seed: must be an integer >= 0, got {seed!r}")
    make_objective = objective_factory(cfg)
    probe = make_objective(1)
    make_optimizers = optimizer_factory(cfg, choices)
    make_optimizers(probe)  # config errors of the optimizers before anything is timed
    n_steps = probe.n_steps
    facts = machine_facts()
    X = bench_designs(probe.space, designs, seed)
    X_large = bench_designs(probe.space, large, seed + 1)
    t = floor_and_evaluate(probe, make_objective, X, repeats, tuple(dict.fromkeys((1, threads))))
    floor, t1, tn = t["floor"], t[1], t[threads]
    large_repeats = max(1, min(repeats, 3))
    t1_large = evaluate_time(make_objective, X_large, 1, large_repeats)
    tn_large = evaluate_time(make_objective, X_large, threads, large_repeats)
    parts = breakdown(make_objective, X, repeats) if cfg.get("breakdown", True) else None
    policy = (choices or {}).get("objective/policy") or probe.policy.name
    policies = compare_policies(cfg, X, repeats, (probe, floor, t1), policy) if cfg.get("policies", True) else None
    optimizers = bench_optimizers(make_objective, make_optimizers, threads, generations)
    c_floor = evaluate_over_c_floor(cfg, X, repeats) if cfg.get("c_floor", True) else None
    env = env_steps_per_s(cfg, _positive_int(cfg, "env_envs"), _positive_int(cfg, "env_steps"), threads) \
        if cfg.get("env", True) else None
    facts["load_average_end"] = list(os.getloadavg())
    return {
        "machine": facts,
        "settings": {"repeats": repeats, "threads": threads, "designs": designs, "large_designs": large,
                     "n_steps": n_steps, "physics_per_control": C.DECIMATION, "seed": seed,
                     "mj_step_calls": designs * n_steps * C.DECIMATION},
        "objective": {"name": probe.name, "params": list(probe.space.names),
                      "x0": probe.space.to_physical(probe.space.x0).tolist(),
                      "config": OmegaConf.to_container(cfg.objective, resolve=True)},
        "floor_s": floor,
        "mj_step_us": 1e6 * floor / (designs * n_steps * C.DECIMATION),
        "evaluate_s": {"1": t1, str(threads): tn},
        "ratio_to_floor": {"1": t1 / floor, str(threads): tn / floor},
        "targets": {"ratio_1": target_1(cfg, policy), "ratio_multi": TARGET_RATIO_N, "paper_gpu_generation_s": PAPER_GPU_S},
        "met": {"ratio_1": t1 / floor <= target_1(cfg, policy), "ratio_multi": tn / floor <= TARGET_RATIO_N},
        "large_evaluate_s": {"1": t1_large, str(threads): tn_large},
        "designs_per_s": {"1": large / t1_large, str(threads): large / tn_large},
        "breakdown_s": parts,
        "policies": policies,
        "optimizers": optimizers,
        "evaluate_over_c_floor": None if c_floor is None else c_floor["ratios"],
        "c_floor_s": None if c_floor is None else c_floor["times"],
        "surge_over_cmaes": optimizers["ratio"],
        "env_steps_per_s": None if env is None else env["steps_per_s"],
        "env": env,
        "bars": {"evaluate_over_c_floor": TARGET_C_FLOOR, "surge_over_cmaes": TARGET_SURGE_OVER_CMAES,
                 "env_steps_per_s": TARGET_ENV_STEPS},
    }


def format_table(r: dict) -> str:
    """The bench result as text: a header line and Markdown tables of times, ratios and targets."""
    s, m = r["settings"], r["machine"]
    n = str(s["threads"])
    load = ", ".join(f"{v:.2f}" for v in m["load_average_start"])
    lines = [
        f"{r['objective']['name']}: evaluate of {s['designs']} designs × {s['n_steps']} control × "
        f"{s['physics_per_control']} physics steps "
        f"(min of {s['repeats']}); {m['cpu_count']} CPUs, load average at start {load}",
        "| threads | evaluate (s) | mj_step floor, 1 thread (s) | ratio | target | met |",
        "|---|---|---|---|---|---|",
    ]
    for key, target in (("1", r["targets"]["ratio_1"]), (n, r["targets"]["ratio_multi"])):
        ratio = r["ratio_to_floor"][key]
        lines.append(f"| {key} | {r['evaluate_s'][key]:.4f} | {r['floor_s']:.4f} | {ratio:.2f} | ≤ {target} | "
                     f"{'yes' if ratio <= target else 'no'} |")
    lines.append(f"floor: {r['mj_step_us']:.2f} µs per mj_step; paper GPU: {r['targets']['paper_gpu_generation_s']} s "
                 f"per generation")
    lines.append(f"{s['large_designs']}-design batch: " + ", ".join(
        f"{k} thread{'s' if k != '1' else ''} {r['large_evaluate_s'][k]:.3f} s = {v:.0f} designs/s"
        for k, v in r["designs_per_s"].items()))
    if r.get("breakdown_s"):
        b = r["breakdown_s"]
        lines.append("breakdown of one single-thread evaluate (each part timed alone): " + ", ".join(
            f"{k} {1e3 * v:.1f} ms" for k, v in b.items()))
    if r.get("policies"):
        lines += ["both policies, 1 thread, same designs:", "| policy | evaluate (s) | floor (s) | ratio | target | met |",
                  "|---|---|---|---|---|---|"]
        lines += [f"| {k} | {v['evaluate_s']:.4f} | {v['floor_s']:.4f} | {v['ratio']:.2f} | ≤ {v['target']} | "
                  f"{'yes' if v['met'] else 'no'} |" for k, v in r["policies"].items()]
    o = r.get("optimizers")
    if o is not None:
        lines.append(f"{o['method']} vs {o['baseline']} on {r['objective']['name']} from its x0 "
                     f"({o['generations']} generations each, alternating, {o['threads']} thread(s)):")
        lines.append(f"  {o['baseline']} {o['baseline_generation_s']:.4f} s/gen | {o['method']} "
                     f"{o['method_generation_s']:.4f} s/gen (gradient {o['method_grad_s']:.4f} + evaluate "
                     f"{o['method_evaluate_s']:.4f}) | ratio {o['ratio']:.2f} (target <= {o['target_ratio']}; "
                     f"paper GPU SurGE/CMA-ES {o['paper']['ratio']:.2f})")
    if r.get("evaluate_over_c_floor"):
        lines += [f"evaluate / C floor (mujoco.rollout replaying the applied controls; bar <= {TARGET_C_FLOOR}):",
                  "| policy | threads | evaluate (s) | C floor (s) | ratio | met |", "|---|---|---|---|---|---|"]
        for pol, by_t in r["evaluate_over_c_floor"].items():
            for t, ratio in by_t.items():
                tt = r["c_floor_s"][pol][t]
                lines.append(f"| {pol} | {t} | {tt['evaluate_s']:.4f} | {tt['floor_s']:.4f} | {ratio:.2f} | "
                             f"{'yes' if ratio <= TARGET_C_FLOOR else 'no'} |")
    if o is not None:
        lines.append(f"SurGE/CMA-ES per generation: {r['surge_over_cmaes']:.2f} (bar <= {TARGET_SURGE_OVER_CMAES}: "
                     f"{'met' if r['surge_over_cmaes'] <= TARGET_SURGE_OVER_CMAES else 'not met'})")
    if r.get("env"):
        e = r["env"]
        lines.append(f"training env: {e['steps_per_s']:.0f} control steps/s ({e['envs']} envs x {e['steps']} steps, "
                     f"{e['threads']} thread(s), compiled={e['compiled']}; bar >= {TARGET_ENV_STEPS}: "
                     f"{'met' if e['steps_per_s'] >= TARGET_ENV_STEPS else 'not met'})")
    return "\n".join(lines)


def bench(cfg: DictConfig, run_dir: Path, choices: dict | None = None) -> dict:
    """Run the bench, write the JSON (``cfg.out`` or ``<run_dir>/bench.json``), print the table."""
    result = run_bench(cfg, choices)
    out = Path(cfg.out) if cfg.get("out") else Path(run_dir) / "bench.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, result)
    print(format_table(result))
    print(f"wrote {out}")
    sys.stdout.flush()
    return result


def bench_tool(cfg: DictConfig, run_dir: Path) -> dict:
    """:func:`bench` with the group choices of the running Hydra app (the optimizers' names)."""
    return bench(cfg, run_dir, dict(HydraConfig.get().runtime.choices))


cli = hydra_entry("bench", bench_tool, allocation_threads=False)  # the bench sets its own threads


if __name__ == "__main__":
    cli()
