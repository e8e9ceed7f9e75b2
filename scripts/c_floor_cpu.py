"""evaluate / C floor at 1 thread in CPU time of the calling thread, for both policies.

    python scripts/c_floor_cpu.py [--designs 16] [--repeats 15]

On a shared, loaded machine the wall-time ratios of ``python -m mups_tools.bench`` swing with other
people's jobs; with one thread ``mujoco.rollout`` runs on the calling thread, so ``time.thread_time``
measures the work itself. Same designs (``bench.bench_designs``, seed 1), floor and evaluate in turns,
minimum over the repeats (``bench.c_floor_runner``: the C floor replaying the applied controls).
It also prints the part of the evaluate spent outside ``mujoco.rollout`` (the Python before and after it:
the policy's per-rollout rows, the records, the failure rule, the cost), which at 2 threads is not shared
by the two cores and so weighs twice as much in the ratio.
"""
from __future__ import annotations

import argparse
import time

import hydra.utils
import mujoco.rollout

from mups_tools import bench
from objectives.mups.objective import MupsObjective


def main() -> None:
    """Print evaluate, C floor and their ratio (CPU time, 1 thread) for each policy."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--designs", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    inside = [0.0]
    rollout = mujoco.rollout.Rollout.rollout

    def timed_rollout(self, *a, **k):  # the CPU time of the rollout call itself, for the "outside" column
        start = time.thread_time()
        try:
            return rollout(self, *a, **k)
        finally:
            inside[0] += time.thread_time() - start

    mujoco.rollout.Rollout.rollout = timed_rollout
    for policy, node in bench.policy_configs(["reference", "learned"]).items():  # conf/bench.yaml's compared_policies
        obj = MupsObjective(threads=1, policy=hydra.utils.instantiate(node))
        X = bench.bench_designs(obj.space, args.designs, 1)
        obj.evaluate(X)
        fns = {"floor": bench.c_floor_runner(obj, X), "evaluate": lambda obj=obj: obj.evaluate(X)}
        best = {k: float("inf") for k in fns}
        outside = float("inf")
        for _ in range(args.repeats):
            for k, fn in fns.items():
                inside[0] = 0.0
                start = time.thread_time()
                fn()
                spent = time.thread_time() - start
                best[k] = min(best[k], spent)
                if k == "evaluate":
                    outside = min(outside, spent - inside[0])
        print(f"{policy}: evaluate {1e3 * best['evaluate']:.1f} ms, C floor {1e3 * best['floor']:.1f} ms "
              f"(CPU time, 1 thread), ratio {best['evaluate'] / best['floor']:.3f}; "
              f"evaluate outside mujoco.rollout {1e3 * outside:.2f} ms")


if __name__ == "__main__":
    main()
