"""What a numpy call costs right after ``mujoco.rollout`` against the same call warm (issue 20).

    python scripts/after_rollout_cost.py [--repeats 100]

The evaluate's Python after the rollout (records, failure rule, cost) runs on caches that hold the
simulator's data. This times, in thread CPU time (median of ``--repeats``), a few of those steps once
right after a C-floor replay of a 16-design evaluate (``mups_tools.bench.c_floor_runner``, the learned
policy, 1 thread) and once right after themselves (warm): a mask of the failure codes, an empty
Trajectory, and ``evaluation_from`` of the recorded rollout.
"""
from __future__ import annotations

import argparse
import time

import hydra.utils
import numpy as np

from mups_tools import bench
from objectives.mups.objective import MupsObjective
from objectives.mups.trajectory import empty_trajectory


def main() -> None:
    """Print the cold (after a replay) and warm medians of each step."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=100)
    args = ap.parse_args()
    node = bench.policy_configs(["learned"])["learned"]
    obj = MupsObjective(threads=1, policy=hydra.utils.instantiate(node))
    X = bench.bench_designs(obj.space, 16, 1)
    floor = bench.c_floor_runner(obj, X)
    tr = obj.rollout(X)
    codes = np.zeros((16, obj.n_steps), np.int64)
    design = obj.full_design(X)
    steps = {"(codes & 1) != 0 on 16 x N": lambda: (codes & 1) != 0,
             "empty_trajectory": lambda: empty_trajectory(design, obj.n_steps, (1.0, 0.1)),
             "evaluation_from": lambda: obj.evaluation_from(tr)}
    for label, fn in steps.items():
        cold, warm = [], []
        for _ in range(args.repeats):
            floor()
            t = time.thread_time_ns()
            fn()
            cold.append(time.thread_time_ns() - t)
            t = time.thread_time_ns()
            fn()
            warm.append(time.thread_time_ns() - t)
        print(f"{label}: after a rollout {np.median(cold) / 1e3:.1f} us, warm {np.median(warm) / 1e3:.1f} us")


if __name__ == "__main__":
    main()
