"""``python -m surge_bench.bench``: time of the MUPS objective's `evaluate` against the mj_step floor.

One run measures, on the machine it runs on:

(a) the floor: one generation (``--designs`` designs × ``--n-steps`` control × 4 physics steps) of
    plain single-thread ``mujoco.mj_step`` calls on one MjData of the same model, replaying the
    controls of a real evaluate (PD targets and the spring command of each control step);
(b) ``MupsObjective.evaluate`` on that batch with 1 thread and with ``--threads`` (default: all
    cores, ``os.cpu_count()``), the minimum over ``--repeats`` calls;
(c) their ratios to the floor, against the targets (≤ 1.25 single-thread, ≤ 0.9 multi-thread);
(d) designs per second of evaluate on a ``--large``-design batch, 1 thread and all cores;
(e) a breakdown of one single-thread evaluate: Batch.step alone, the compiled per-physics-step
    torque program (spring + motor clip), the compiled control program (policy), the cost, and the
    rest (bookkeeping), each timed on its own.

It prints a table and writes everything as JSON (default ``outputs/bench/<timestamp>.json``, never
the working directory itself; the path is printed), with the machine's facts (cpu count, load
average at start and end, versions, git commit). Timings on a shared machine are noisy: the
minimum of the repeats is reported, and the load average says how busy the machine was.

    python -m surge_bench.bench [--repeats 5] [--threads N] [--out FILE.json]

Speed targets are checked here, never by timed tests (tests/test_bench.py only checks the fields).
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from datetime import datetime
from pathlib import Path

import mujoco
import numpy as np

from objectives.mups import constants as C
from objectives.mups.objective import MupsObjective
from surge_bench.provenance import git_commit, versions
from surge_bench.records import write_json

TARGET_RATIO_1 = 1.25  # evaluate / floor, one thread
TARGET_RATIO_N = 0.9  # evaluate / floor, all cores (the 2-thread target)
PAPER_GPU_S = 0.58  # the paper's GPU time per generation


def bench_designs(n: int, seed: int) -> np.ndarray:
    """n normalised 4-D designs, uniform in the box (the survey's timing set for seed 1)."""
    return np.random.default_rng(seed).uniform(C.BOUNDS_LOWER, C.BOUNDS_UPPER, size=(n, 4))


def _min_time(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def floor_time(obj: MupsObjective, X: np.ndarray, repeats: int) -> float:
    """Single-thread mj_step time for the same steps, replaying a real rollout's controls."""
    tr = obj.rollout(X)
    model = obj.simulator.model
    data = mujoco.MjData(model)
    targets = C.Q0 + C.ACTION_SCALE * tr.action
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

    return _min_time(run, repeats)


def evaluate_time(X: np.ndarray, threads: int, repeats: int, n_steps: int) -> float:
    obj = MupsObjective(threads=threads, n_steps=n_steps)
    obj.evaluate(X)  # warm: batch creation, compiled programs
    return _min_time(lambda: obj.evaluate(X), repeats)


def breakdown(X: np.ndarray, repeats: int, n_steps: int) -> dict | None:
    """Parts of one single-thread evaluate, each timed alone (None if the simulator has no
    `profile_parts`, e.g. an older checkout)."""
    obj = MupsObjective(threads=1, n_steps=n_steps)
    parts = getattr(obj.simulator, "profile_parts", None)
    if parts is None:
        return None
    design = obj.full_design(X)
    obj.evaluate(X)
    total = _min_time(lambda: obj.evaluate(X), repeats)
    tr = obj.rollout(X)
    cost = _min_time(lambda: obj.evaluation_from(tr), repeats)
    fns = parts(design, obj.policy, n_steps)
    reset = _min_time(fns["reset"], repeats)
    out = {"step": _min_time(fns["step"], repeats) - reset,  # Batch.step alone (its reset removed)
           "physics": _min_time(fns["physics"], repeats),  # spring + motor clip, once per physics step
           "control": _min_time(fns["control"], repeats),  # the policy, once per control step
           "cost": cost}
    out["bookkeeping"] = total - sum(out.values())  # the rest: reset, tracing, records, failure flags, ...
    out["evaluate"] = total
    return out


def bench_optimizers(make_objective, threads: int, repeats: int, generations: int = 10, seed: int = 1) -> dict:
    """SurGE vs CMA-ES time per generation on the 4-D problem, same seed, same objective.

    The two optimizers step alternately, generation by generation, so a change in the machine's
    load hits both alike; medians over ``generations`` (repeats is unused: every generation is a
    repeat). SurGE's parts: the surrogate (one P = 1 rollout + one batched torch pass) and the
    16-candidate evaluation. The paper (GPU, IsaacGym): 1.27 s vs 0.58 s per iteration, ratio 2.19.
    """
    from optimizers.cmaes import CMAES
    from optimizers.surge import SurGE
    from surge_bench.seeding import generators

    objective = make_objective(threads)
    cma = CMAES(objective.space, generators(seed)["optimizer"])
    surge = SurGE(objective.space, generators(seed)["optimizer"], generations=generations)
    times = {"cmaes": [], "surge": [], "surge_grad": [], "surge_eval": []}
    for g in range(generations):
        for name, opt in (("cmaes", cma), ("surge", surge)):
            gen = opt.step(objective, g)
            times[name].append(sum(gen.timings.values()))
            if name == "surge":
                times["surge_grad"].append(gen.timings["grad_s"])
                times["surge_eval"].append(gen.timings["eval_s"])
    med = {k: float(np.median(v)) for k, v in times.items()}
    return {"generations": generations, "threads": threads, "cmaes_generation_s": med["cmaes"],
            "surge_generation_s": med["surge"], "surge_surrogate_s": med["surge_grad"],
            "surge_evaluate_s": med["surge_eval"], "ratio": med["surge"] / med["cmaes"], "target_ratio": 1.3,
            "paper": {"cmaes_s": 0.58, "surge_s": 1.27, "ratio": 1.27 / 0.58}}


def machine_facts() -> dict:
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


def run_bench(repeats: int = 5, threads: int | None = None, designs: int = 16, large: int = 256,
              n_steps: int = C.N_STEPS, seed: int = 1, with_breakdown: bool = True) -> dict:
    threads = int(threads or os.cpu_count() or 1)
    facts = machine_facts()
    X = bench_designs(designs, seed)
    X_large = bench_designs(large, seed + 1)
    floor = floor_time(MupsObjective(threads=1, n_steps=n_steps), X, repeats)
    t1 = evaluate_time(X, 1, repeats, n_steps)
    tn = evaluate_time(X, threads, repeats, n_steps)
    large_repeats = max(1, min(repeats, 3))
    t1_large = evaluate_time(X_large, 1, large_repeats, n_steps)
    tn_large = evaluate_time(X_large, threads, large_repeats, n_steps)
    parts = breakdown(X, repeats, n_steps) if with_breakdown else None
    facts["load_average_end"] = list(os.getloadavg())
    result = {
        "machine": facts,
        "settings": {"repeats": repeats, "threads": threads, "designs": designs, "large_designs": large,
                     "n_steps": n_steps, "physics_per_control": C.DECIMATION, "seed": seed,
                     "mj_step_calls": designs * n_steps * C.DECIMATION},
        "floor_s": floor,
        "mj_step_us": 1e6 * floor / (designs * n_steps * C.DECIMATION),
        "evaluate_s": {"1": t1, str(threads): tn},
        "ratio_to_floor": {"1": t1 / floor, str(threads): tn / floor},
        "targets": {"ratio_1": TARGET_RATIO_1, "ratio_multi": TARGET_RATIO_N, "paper_gpu_generation_s": PAPER_GPU_S},
        "met": {"ratio_1": t1 / floor <= TARGET_RATIO_1, "ratio_multi": tn / floor <= TARGET_RATIO_N},
        "large_evaluate_s": {"1": t1_large, str(threads): tn_large},
        "designs_per_s": {"1": large / t1_large, str(threads): large / tn_large},
        "breakdown_s": parts,
        "optimizers": bench_optimizers(lambda t: MupsObjective(threads=t, n_steps=n_steps), threads, repeats),
    }
    return result


def format_table(r: dict) -> str:
    s, m = r["settings"], r["machine"]
    n = str(s["threads"])
    load = ", ".join(f"{v:.2f}" for v in m["load_average_start"])
    lines = [
        f"evaluate of {s['designs']} designs × {s['n_steps']} control × {s['physics_per_control']} physics steps "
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
    o = r.get("optimizers")
    if o is not None:
        lines.append(f"SurGE vs CMA-ES on mups ({o['generations']} generations each, alternating, {o['threads']} thread(s)):")
        lines.append(f"  CMA-ES {o['cmaes_generation_s']:.4f} s/gen | SurGE {o['surge_generation_s']:.4f} s/gen "
                     f"(surrogate {o['surge_surrogate_s']:.4f} + evaluate {o['surge_evaluate_s']:.4f}) | "
                     f"ratio {o['ratio']:.2f} (target <= {o['target_ratio']}; paper GPU {o['paper']['ratio']:.2f})")
    return "\n".join(lines)


def default_out() -> Path:
    return Path("outputs") / "bench" / f"{datetime.now().strftime('%Y-%m-%d_%H-%M-%S')}.json"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed calls per measurement (the minimum is kept)")
    ap.add_argument("--threads", type=int, default=None, help="threads of the multi-thread runs (default: all cores)")
    ap.add_argument("--designs", type=int, default=16, help="designs of one generation")
    ap.add_argument("--large", type=int, default=256, help="designs of the throughput batch")
    ap.add_argument("--n-steps", type=int, default=C.N_STEPS, help="control steps per rollout")
    ap.add_argument("--seed", type=int, default=1, help="seed of the random designs")
    ap.add_argument("--no-breakdown", action="store_true")
    ap.add_argument("--out", type=Path, default=None, help="JSON file (default outputs/bench/<timestamp>.json)")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.designs < 1 or args.large < 1 or args.n_steps < 1:
        ap.error("--repeats, --designs, --large and --n-steps must be >= 1")
    if args.threads is not None and args.threads < 1:
        ap.error("--threads must be >= 1")
    result = run_bench(args.repeats, args.threads, args.designs, args.large, args.n_steps, args.seed,
                       with_breakdown=not args.no_breakdown)
    out = args.out or default_out()
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, result)
    print(format_table(result))
    print(f"wrote {out}")
    sys.stdout.flush()
    return result


if __name__ == "__main__":
    main()
